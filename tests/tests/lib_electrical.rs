//! Electrical components of the standard library (`electrical/`): controlled
//! sources, sensors, the DC motor, the PMSM and the drive electronics, against
//! circuit laws, steady states and power balances.

mod lib_support;

use std::f64::consts::PI;

use lib_support::*;

#[test]
fn voltage_source_follows_its_input_and_sensors_read_it() {
    // v_ref = 3 sin(2 pi 50 t) across R = 10 Ohm: i = v/R. The voltmeter draws no
    // current, the ammeter in series reads the resistor current with its sign.
    let r = run(r#"
model VSource
  s = Sine(amplitude = 3, f = 50 Hz)
  src = VoltageSource()
  am = CurrentSensor()
  res = Resistor(R = 10 Ohm)
  vm = VoltageSensor()
  gnd = Ground()
connections
  connect(s.y, src.v_ref)
  connect(src.p, am.p)
  connect(am.n, res.p, vm.p)
  connect(res.n, src.n, vm.n, gnd.p)
experiment
  stop = 40 ms, interval = 0.1 ms, tolerance = 1e-10
end
"#);
    let v = |t: f64| 3.0 * (2.0 * PI * 50.0 * t).sin();
    assert_follows(&r, "src.v", 3.0, 1e-8, v);
    assert_follows(&r, "vm.v", 3.0, 1e-8, v);
    assert_follows(&r, "am.i", 0.3, 1e-8, |t| v(t) / 10.0);
    assert_follows(&r, "res.i", 0.3, 1e-8, |t| v(t) / 10.0);
    // The source delivers the current: it flows through the source from n to p.
    assert_follows(&r, "src.i", 0.3, 1e-8, |t| -v(t) / 10.0);
    assert!(col(&r, "vm.p.i").iter().all(|&i| i == 0.0), "voltmeter draws current");
}

#[test]
fn current_source_drives_its_current_through_the_circuit() {
    // i_ref = 2 A flows from p through the source to n, out of n into R = 5 Ohm:
    // the resistor sees +10 V from its p (at src.n) to its n (at ground).
    let r = run(r#"
model ISource
  c = Constant(k = 2)
  src = CurrentSource()
  res = Resistor(R = 5 Ohm)
  vm = VoltageSensor()
  am = CurrentSensor()
  gnd = Ground()
connections
  connect(c.y, src.i_ref)
  connect(src.n, am.p)
  connect(am.n, res.p, vm.p)
  connect(res.n, src.p, vm.n, gnd.p)
experiment
  stop = 1 ms
end
"#);
    assert_rel("source current", last(&r, "src.i"), 2.0, 1e-12, 1.0);
    assert_rel("ammeter", last(&r, "am.i"), 2.0, 1e-12, 1.0);
    assert_rel("resistor voltage", last(&r, "vm.v"), 10.0, 1e-12, 1.0);
    assert_rel("source voltage p - n", last(&r, "src.v"), -10.0, 1e-12, 1.0);
}

#[test]
fn current_sensor_has_no_voltage_drop() {
    // A sensor in series changes nothing: the RC charge curve stays exact.
    let r = run(r#"
model RCSensed
  src = ConstantVoltage(V = 2 V)
  am = CurrentSensor()
  res = Resistor(R = 1 kOhm)
  cap = Capacitor(C = 1 uF, v.start = 0 V)
  gnd = Ground()
connections
  connect(src.p, am.p)
  connect(am.n, res.p)
  connect(res.n, cap.p)
  connect(cap.n, src.n, gnd.p)
experiment
  stop = 5 ms, interval = 10 us, tolerance = 1e-10
end
"#);
    assert_follows(&r, "cap.v", 2.0, 1e-6, |t| 2.0 * (1.0 - (-t / 1e-3).exp()));
    assert_follows(&r, "am.i", 2e-3, 1e-5, |t| 2e-3 * (-t / 1e-3).exp());
    assert!(
        col(&r, "am.p.v").iter().zip(col(&r, "am.n.v")).all(|(a, b)| *a == b),
        "voltage drop across the ammeter"
    );
}

const DC_MOTOR: &str = r#"
model Motor
  src = ConstantVoltage(V = 12 V)
  gnd = Ground()
  motor = DCMotor(R = 0.5 Ohm, L = 1 mH, k = 0.05 N*m/A, J = 2e-5 kg*m^2)
  load = ConstantTorque(tau = -0.1 N*m)
  speed = SpeedSensor()
connections
  connect(src.p, motor.p)
  connect(motor.n, src.n, gnd.p)
  connect(motor.flange, load.flange, speed.flange)
experiment
  stop = 0.5 s, interval = 1 ms, tolerance = 1e-9
end
"#;

#[test]
fn dc_motor_steady_state_under_load() {
    // A braking load of 0.1 N m: k i = 0.1 N m, so i = 2 A, and v = R i + k w gives
    // w = (12 - 0.5 * 2)/0.05 = 220 rad/s.
    let r = run(DC_MOTOR);
    assert_rel("armature current", last(&r, "motor.i"), 2.0, 1e-6, 1.0);
    assert_rel("speed", last(&r, "motor.w"), 220.0, 1e-6, 1.0);
    assert_rel("speed sensor", last(&r, "speed.w"), 220.0, 1e-6, 1.0);
    // The supply delivers R i^2 + tau w: 12 V * 2 A = 2 W + 22 W.
    assert_rel(
        "power balance",
        12.0 * last(&r, "motor.i"),
        0.5 * 4.0 + 0.1 * 220.0,
        1e-6,
        1.0,
    );
}

#[test]
fn dc_motor_no_load_start() {
    // No load: the speed rises to V/k = 240 rad/s, as the second-order system with
    // the characteristic polynomial L J s^2 + R J s + k^2; with L = 0.1 mH its roots
    // are real (electrical time constant L/R = 0.2 ms, mechanical R J/k^2 = 4 ms).
    let mut m = compile(DC_MOTOR);
    set(&mut m, "load.tau", 0.0);
    set(&mut m, "motor.L", 1e-4);
    let r = simulate(&m);
    let (res, l, k, j, v) = (0.5f64, 1e-4f64, 0.05f64, 2e-5f64, 12.0f64);
    let disc = (res * j).powi(2) - 4.0 * l * j * k * k;
    let s1 = (-res * j + disc.sqrt()) / (2.0 * l * j);
    let s2 = (-res * j - disc.sqrt()) / (2.0 * l * j);
    // w(0) = 0, w'(0) = 0 (no current yet): w = W (1 + (s2 e^{s1 t} - s1 e^{s2 t})/(s1 - s2)).
    let w_end = v / k;
    let exact = |t: f64| w_end * (1.0 + (s2 * (s1 * t).exp() - s1 * (s2 * t).exp()) / (s1 - s2));
    assert_follows(&r, "motor.w", w_end, 1e-6, exact);
    assert_rel("no-load speed", last(&r, "motor.w"), 240.0, 1e-6, 1.0);
}

const PMSM: &str = r#"
model PMSMSteady
  vd = Constant(k = -20)
  vq = Constant(k = 150)
  pmsm = PMSM(Rs = 0.2 Ohm, Ld = 2 mH, Lq = 3 mH, psi = 0.1 Wb, p = 3, J = 1e-3 kg*m^2)
  w = Constant(k = 300)
  drive = SpeedSource()
  torque = TorqueSensor()
connections
  connect(vd.y, pmsm.vd)
  connect(vq.y, pmsm.vq)
  connect(w.y, drive.w_ref)
  connect(drive.flange, torque.flange_a)
  connect(torque.flange_b, pmsm.flange)
experiment
  stop = 0.2 s, interval = 1 ms, tolerance = 1e-10
end
"#;

#[test]
fn pmsm_steady_state_at_fixed_speed() {
    // At we = p w = 900 rad/s the currents settle where
    //   vd = Rs id - we Lq iq,  vq = Rs iq + we (Ld id + psi).
    let r = run(PMSM);
    let (rs, ld, lq, psi, p, w) = (0.2, 2e-3, 3e-3, 0.1, 3.0, 300.0);
    let (vd, vq) = (-20.0, 150.0);
    let we = p * w;
    // [rs, -we lq; we ld, rs] [id; iq] = [vd; vq - we psi]
    let (a, b, c, d) = (rs, -we * lq, we * ld, rs);
    let (e, f) = (vd, vq - we * psi);
    let det = a * d - b * c;
    let id = (e * d - b * f) / det;
    let iq = (a * f - c * e) / det;
    println!("id = {id} A, iq = {iq} A");
    assert_rel("id", last(&r, "pmsm.id"), id, 1e-6, 1.0);
    assert_rel("iq", last(&r, "pmsm.iq"), iq, 1e-6, 1.0);
    assert_rel("electrical speed", last(&r, "pmsm.we"), we, 1e-9, 1.0);
    // Torque with the reluctance part: 3/2 p (psi iq + (Ld - Lq) id iq).
    let tau = 1.5 * p * (psi * iq + (ld - lq) * id * iq);
    assert_rel("electromagnetic torque", last(&r, "pmsm.tau"), tau, 1e-6, 1.0);
    // At constant speed the rotor passes its torque to the speed source, through
    // the sensor from flange_b to flange_a: the sensor reads -tau.
    assert_rel("shaft torque", last(&r, "torque.tau"), -tau, 1e-6, 1.0);
    // Power: 3/2 (vd id + vq iq) = 3/2 Rs (id^2 + iq^2) + tau w.
    let p_in = 1.5 * (vd * id + vq * iq);
    assert_rel(
        "power balance",
        p_in,
        1.5 * rs * (id * id + iq * iq) + tau * w,
        1e-9,
        1.0,
    );
    assert_rel(
        "simulated power balance",
        1.5 * (vd * last(&r, "pmsm.id") + vq * last(&r, "pmsm.iq")),
        1.5 * rs * (last(&r, "pmsm.id").powi(2) + last(&r, "pmsm.iq").powi(2)) + last(&r, "pmsm.tau") * w,
        1e-6,
        1.0,
    );
}

#[test]
fn pmsm_positive_iq_drives_forward() {
    // Standstill (a locked rotor), vq = 1 V: iq = vq/Rs = 5 A, id = 0, torque
    // 3/2 p psi iq = 2.25 N m on the rotor, in the positive direction, held by the lock.
    let r = run(r#"
model Locked
  vd = Constant(k = 0)
  vq = Constant(k = 1)
  pmsm = PMSM(Rs = 0.2 Ohm, Ld = 2 mH, Lq = 3 mH, psi = 0.1 Wb, p = 3)
  torque = TorqueSensor()
  lock = RotationalFixed()
connections
  connect(vd.y, pmsm.vd)
  connect(vq.y, pmsm.vq)
  connect(pmsm.flange, torque.flange_a)
  connect(torque.flange_b, lock.flange)
experiment
  stop = 0.2 s, interval = 1 ms, tolerance = 1e-10
end
"#);
    // iq rises with the time constant Lq/Rs = 15 ms.
    assert_follows(&r, "pmsm.iq", 5.0, 1e-6, |t| 5.0 * (1.0 - (-t / 0.015).exp()));
    assert_rel("id", last(&r, "pmsm.id"), 0.0, 1e-9, 1.0);
    let settled = 1.0 - (-0.2f64 / 0.015).exp();
    assert_rel(
        "torque",
        last(&r, "pmsm.tau"),
        1.5 * 3.0 * 0.1 * 5.0 * settled,
        1e-6,
        1.0,
    );
    // The rotor pushes the lock forward: the torque passed from a (rotor) to b.
    assert_rel(
        "torque into the lock",
        last(&r, "torque.tau"),
        2.25 * settled,
        1e-6,
        1.0,
    );
}

const INVERTER: &str = r#"
model Inv
  dc = ConstantVoltage(V = 300 V)
  gnd = Ground()
  dc_sensor = CurrentSensor()
  inv = Inverter()
  vd = Constant(k = -20)
  vq = Constant(k = 150)
  pmsm = PMSM(Rs = 0.2 Ohm, Ld = 2 mH, Lq = 3 mH, psi = 0.1 Wb, p = 3)
  w = Constant(k = 300)
  drive = SpeedSource()
connections
  connect(dc.p, dc_sensor.p)
  connect(dc_sensor.n, inv.p)
  connect(inv.n, dc.n, gnd.p)
  connect(vd.y, inv.vd_ref)
  connect(vq.y, inv.vq_ref)
  connect(inv.vd, pmsm.vd)
  connect(inv.vq, pmsm.vq)
  connect(pmsm.id, inv.id)
  connect(pmsm.iq, inv.iq)
  connect(w.y, drive.w_ref)
  connect(drive.flange, pmsm.flange)
experiment
  stop = 0.2 s, interval = 1 ms, tolerance = 1e-10
end
"#;

#[test]
fn inverter_passes_feasible_voltages_and_balances_power() {
    // |v_ref| = 151.3 V < 300 V/sqrt(3) = 173.2 V: applied as commanded. The DC
    // link supplies the machine's power: 300 V idc = 3/2 (vd id + vq iq).
    let r = run(INVERTER);
    assert_rel("vd", last(&r, "inv.vd"), -20.0, 1e-9, 1.0);
    assert_rel("vq", last(&r, "inv.vq"), 150.0, 1e-9, 1.0);
    assert_rel("v_max", last(&r, "inv.v_max"), 300.0 / 3f64.sqrt(), 1e-9, 1.0);
    let p_ac = 1.5 * (-20.0 * last(&r, "pmsm.id") + 150.0 * last(&r, "pmsm.iq"));
    assert_rel("DC current", last(&r, "dc_sensor.i"), p_ac / 300.0, 1e-9, 1.0);
    assert!(p_ac > 0.0, "motoring");
}

#[test]
fn inverter_limits_the_voltage_vector_to_the_dc_link() {
    // With 200 V DC the limit is 115.5 V: the command (-20, 150) V is scaled down
    // to that length keeping its direction.
    let mut m = compile(INVERTER);
    set(&mut m, "dc.V", 200.0);
    let r = simulate(&m);
    let limit = 200.0 / 3f64.sqrt();
    let scale = limit / (20.0f64 * 20.0 + 150.0 * 150.0).sqrt();
    assert_rel("vd", last(&r, "inv.vd"), -20.0 * scale, 1e-9, 1.0);
    assert_rel("vq", last(&r, "inv.vq"), 150.0 * scale, 1e-9, 1.0);
    let p_ac = 1.5 * (last(&r, "inv.vd") * last(&r, "pmsm.id") + last(&r, "inv.vq") * last(&r, "pmsm.iq"));
    assert_rel("DC current", last(&r, "dc_sensor.i"), p_ac / 200.0, 1e-9, 1.0);
    // A lower modulation limit lowers the voltage further.
    set(&mut m, "inv.m_max", 0.5);
    let r = simulate(&m);
    let v = (last(&r, "inv.vd").powi(2) + last(&r, "inv.vq").powi(2)).sqrt();
    assert_rel("|v| at m_max = 0.5", v, 0.5 * limit, 1e-9, 1.0);
}

const CURRENT_LOOP: &str = r#"
model CurrentLoop
  dc = ConstantVoltage(V = 300 V)
  gnd = Ground()
  inv = Inverter()
  ctrl = CurrentController(k = 3 Ohm, T = 15 ms, i_max = 20 A)
  id_ref = Constant(k = -5)
  iq_ref = Constant(k = 12)
  pmsm = PMSM(Rs = 0.2 Ohm, Ld = 2 mH, Lq = 3 mH, psi = 0.1 Wb, p = 3)
  w = Constant(k = 200)
  drive = SpeedSource()
connections
  connect(dc.p, inv.p)
  connect(inv.n, dc.n, gnd.p)
  connect(id_ref.y, ctrl.id_ref)
  connect(iq_ref.y, ctrl.iq_ref)
  connect(ctrl.vd_ref, inv.vd_ref)
  connect(ctrl.vq_ref, inv.vq_ref)
  connect(inv.vd, pmsm.vd, ctrl.vd)
  connect(inv.vq, pmsm.vq, ctrl.vq)
  connect(pmsm.id, inv.id, ctrl.id)
  connect(pmsm.iq, inv.iq, ctrl.iq)
  connect(w.y, drive.w_ref)
  connect(drive.flange, pmsm.flange)
experiment
  stop = 0.3 s, interval = 1 ms, tolerance = 1e-9
end
"#;

#[test]
fn current_controller_reaches_its_references() {
    let r = run(CURRENT_LOOP);
    assert_rel("id", last(&r, "pmsm.id"), -5.0, 1e-6, 1.0);
    assert_rel("iq", last(&r, "pmsm.iq"), 12.0, 1e-6, 1.0);
    // In steady state the voltages are those of the machine equations.
    let we = 3.0 * 200.0;
    assert_rel("vd", last(&r, "inv.vd"), 0.2 * -5.0 - we * 3e-3 * 12.0, 1e-6, 1.0);
    assert_rel(
        "vq",
        last(&r, "inv.vq"),
        0.2 * 12.0 + we * (2e-3 * -5.0 + 0.1),
        1e-6,
        1.0,
    );
}

#[test]
fn current_controller_limits_the_current_vector() {
    // i_max = 10 A against the reference (-5, 12) A of length 13 A: scaled by 10/13
    // keeping its direction.
    let mut m = compile(CURRENT_LOOP);
    set(&mut m, "ctrl.i_max", 10.0);
    let r = simulate(&m);
    assert_rel("id", last(&r, "pmsm.id"), -50.0 / 13.0, 1e-6, 1.0);
    assert_rel("iq", last(&r, "pmsm.iq"), 120.0 / 13.0, 1e-6, 1.0);
    assert_rel("limited reference", last(&r, "ctrl.iq_lim"), 120.0 / 13.0, 1e-9, 1.0);
    // Changing references: a d-axis step to -12 A at 0.3 s, all at the limit 4 A.
    let text = CURRENT_LOOP
        .replace(
            "id_ref = Constant(k = -5)",
            "id_ref = Step(height = -12, startTime = 0.3 s)",
        )
        .replace("stop = 0.3 s", "stop = 0.6 s");
    let mut m = compile(&text);
    set(&mut m, "ctrl.i_max", 4.0);
    let r = simulate(&m);
    assert_rel("iq alone, limited", at(&r, "pmsm.iq", 0.3), 4.0, 1e-6, 1.0);
    assert_rel(
        "id after the step",
        last(&r, "pmsm.id"),
        -12.0 * 4.0 / 12f64.hypot(12.0),
        1e-6,
        1.0,
    );
    assert_rel(
        "iq after the step",
        last(&r, "pmsm.iq"),
        12.0 * 4.0 / 12f64.hypot(12.0),
        1e-6,
        1.0,
    );
}

#[test]
fn current_controller_anti_windup_at_the_voltage_limit() {
    // 60 V DC allows 34.6 V, not enough for iq = 12 A at this speed (vq would be
    // 56 V): the voltage saturates, iq stays short of its reference, and the
    // integral parts stay bounded instead of winding up.
    let mut m = compile(CURRENT_LOOP);
    set(&mut m, "dc.V", 60.0);
    let r = simulate(&m);
    let v = (last(&r, "inv.vd").powi(2) + last(&r, "inv.vq").powi(2)).sqrt();
    assert_rel("voltage at the limit", v, 60.0 / 3f64.sqrt(), 1e-9, 1.0);
    assert!(
        last(&r, "pmsm.iq") < 11.0,
        "iq = {} reached its reference without voltage",
        last(&r, "pmsm.iq")
    );
    let xq = col(&r, "ctrl.xq");
    let (mid, end) = (xq[xq.len() / 2], xq[xq.len() - 1]);
    assert!(
        (end - mid).abs() < 1e-3 * end.abs().max(1.0),
        "integral part keeps changing: {mid} -> {end}"
    );
}

#[test]
fn constant_current_and_sine_voltage_sources() {
    // ConstantCurrent 3 mA into 1 kOhm (flowing out of n into the resistor): 3 V.
    // SineVoltage 2 V at 50 Hz with 0.5 V offset, starting at 5 ms with phase pi/2.
    let r = run(r#"
model Sources
  cs = ConstantCurrent(I = 3 mA)
  r1 = Resistor(R = 1 kOhm)
  sv = SineVoltage(V = 2 V, f = 50 Hz, phase = 90 deg, offset = 0.5 V, startTime = 5 ms)
  r2 = Resistor(R = 100 Ohm)
  gnd = Ground()
connections
  connect(cs.n, r1.p)
  connect(sv.p, r2.p)
  connect(cs.p, r1.n, sv.n, r2.n, gnd.p)
experiment
  stop = 40 ms, interval = 0.1 ms, tolerance = 1e-10
end
"#);
    assert_rel("resistor voltage", last(&r, "r1.v"), 3.0, 1e-12, 1.0);
    assert_rel("source voltage p - n", last(&r, "cs.v"), -3.0, 1e-12, 1.0);
    assert_rel("before the start", at(&r, "sv.v", 4e-3), 0.5, 1e-12, 1.0);
    for t in [6e-3, 13e-3, 27.5e-3, 40e-3] {
        let v = 0.5 + 2.0 * (2.0 * PI * 50.0 * (t - 5e-3) + PI / 2.0).sin();
        assert_rel(&format!("sine at {t}"), at(&r, "sv.v", t), v, 1e-8, 1.0);
        assert_rel(&format!("r2 current at {t}"), at(&r, "r2.i", t), v / 100.0, 1e-8, 1.0);
    }
}
