//! Hydraulic components of the standard library (`hydraulic/`): sources, sensors,
//! line losses, volumes, valves, the pump and the cylinders, against the
//! Darcy-Weisbach and orifice formulas, volume balances and kinematics.

mod lib_support;

use std::f64::consts::PI;

use lib_support::*;

/// Oil of the library defaults: ISO VG 32 near 40 °C.
const RHO: f64 = 850.0;
const NU: f64 = 32e-6;
const LPM: f64 = 1e-3 / 60.0;

/// Darcy-Weisbach with 64/Re below Re 2320 and Blasius above, for a smooth pipe.
fn darcy_weisbach(q: f64, l: f64, d: f64) -> f64 {
    let a = PI * d * d / 4.0;
    let v = q / a;
    let re = v.abs() * d / NU;
    if re < 2320.0 {
        // 64/Re (L/d) rho/2 v|v| = 32 rho nu L v/d^2, also at v = 0
        32.0 * RHO * NU * l * v / (d * d)
    } else {
        0.3164 / re.powf(0.25) * l / d * RHO / 2.0 * v * v.abs()
    }
}

/// Orifice flow with the library's laminar regularization below p_tr.
fn orifice(cd: f64, area: f64, dp: f64, p_tr: f64) -> f64 {
    cd * area * dp * (2.0 / (RHO * (dp * dp + p_tr * p_tr).sqrt())).sqrt()
}

const PIPE: &str = r#"
model PipeFlow
  src = ConstantFlow(q = 1 L/min)
  pipe = Pipe(L = 2 m, d = 18 mm)
  tank = ConstantPressure(p = 0 bar)
  gauge = PressureSensor()
connections
  connect(src.port, pipe.port_a, gauge.port)
  connect(pipe.port_b, tank.port)
experiment
  stop = 0.1 s, interval = 10 ms
end
"#;

#[test]
fn pipe_laminar_pressure_drop() {
    // 1 L/min in 18 mm: v = 0.0655 m/s, Re = 36.8, lambda = 64/Re = 1.737;
    // dp = 32 rho nu L v / d^2 = 351.90 Pa over 2 m.
    let r = run(PIPE);
    let dp = last(&r, "gauge.p");
    assert_rel(
        "laminar dp vs Darcy-Weisbach",
        dp,
        darcy_weisbach(LPM, 2.0, 0.018),
        1e-9,
        1.0,
    );
    assert_rel("laminar dp, hand value", dp, 351.90, 1e-4, 1.0);
    assert_rel("Reynolds number", last(&r, "pipe.Re"), 36.84, 1e-3, 1.0);
    assert_rel("velocity", last(&r, "pipe.v"), 0.065494, 1e-4, 1.0);
}

#[test]
fn pipe_turbulent_pressure_drop_and_reverse_flow() {
    // 100 L/min: v = 6.549 m/s, Re = 3684 > 2320, lambda = 0.3164/Re^0.25 = 0.04061;
    // dp = lambda (L/d) rho/2 v^2 = 0.82267 bar over 2 m.
    let mut m = compile(PIPE);
    set(&mut m, "src.q", 100.0 * LPM);
    let r = simulate(&m);
    let dp = last(&r, "gauge.p");
    assert_rel(
        "turbulent dp vs Darcy-Weisbach/Blasius",
        dp,
        darcy_weisbach(100.0 * LPM, 2.0, 0.018),
        1e-9,
        1.0,
    );
    assert_rel("turbulent dp, hand value", dp, 82267.0, 1e-4, 1.0);
    assert_rel("Reynolds number", last(&r, "pipe.Re"), 3684.0, 1e-3, 1.0);
    // Reverse flow: the same drop the other way.
    set(&mut m, "src.q", -100.0 * LPM);
    let r = simulate(&m);
    assert_rel(
        "reverse dp",
        last(&r, "gauge.p"),
        -darcy_weisbach(100.0 * LPM, 2.0, 0.018),
        1e-9,
        1.0,
    );
    assert_rel("flow from a to b", last(&r, "pipe.q"), -100.0 * LPM, 1e-12, 1.0);
}

#[test]
fn pipe_regime_change_is_an_event() {
    // A flow ramp 0 -> 100 L/min over 1 s crosses Re = 2320 at 62.97 L/min, where
    // lambda jumps from 64/2320 = 0.0276 to 0.3164/2320^0.25 = 0.0456.
    let r = run(r#"
model PipeRamp
  ramp = Ramp(height = 100 * 1e-3 / 60, duration = 1 s)
  src = FlowSource()
  pipe = Pipe(L = 2 m, d = 18 mm)
  tank = ConstantPressure(p = 0 bar)
connections
  connect(ramp.y, src.q_ref)
  connect(src.port, pipe.port_a)
  connect(pipe.port_b, tank.port)
experiment
  stop = 1 s, interval = 5 ms, tolerance = 1e-8
end
"#);
    let q_switch = 2320.0 * NU * (PI * 0.018 * 0.018 / 4.0) / 0.018;
    let t_switch = q_switch / (100.0 * LPM);
    assert_rel("switch time", t_switch, 0.6297, 1e-3, 1.0);
    let (t, q, dp) = (&r.time, col(&r, "pipe.q"), col(&r, "pipe.dp"));
    for k in 0..t.len() {
        if (t[k] - t_switch).abs() > 1e-6 {
            assert_rel(
                &format!("dp at {} s", t[k]),
                dp[k],
                darcy_weisbach(q[k], 2.0, 0.018),
                1e-6,
                1.0,
            );
        }
    }
    // Both sides of the jump are recorded at the switching instant.
    let k = t
        .iter()
        .position(|&x| (x - t_switch).abs() < 1e-6)
        .expect("a row at the regime change");
    assert_eq!(t[k], t[k + 1]);
    assert_rel(
        "jump ratio",
        dp[k + 1] / dp[k],
        (0.3164 / 2320f64.powf(0.25)) / (64.0 / 2320.0),
        1e-5,
        1.0,
    );
}

#[test]
fn inertial_pipe_start_up() {
    // A 100 Pa step across a laminar InertialPipe: I dq/dt + R q = dp with
    // R = 32 rho nu L/(d^2 A) and I = rho L/A, so q = dp/R (1 - exp(-t/tau)) with
    // tau = I/R = d^2/(32 nu) = 0.3164 s.
    let r = run(r#"
model PipeStart
  src = ConstantPressure(p = 100 Pa)
  pipe = InertialPipe(L = 2 m, d = 18 mm)
  tank = ConstantPressure(p = 0 Pa)
connections
  connect(src.port, pipe.port_a)
  connect(pipe.port_b, tank.port)
experiment
  stop = 2 s, interval = 5 ms, tolerance = 1e-10
end
"#);
    let (l, d) = (2.0, 0.018);
    let a = PI * d * d / 4.0;
    let res = 32.0 * RHO * NU * l / (d * d * a);
    let tau = d * d / (32.0 * NU);
    assert_rel("time constant", tau, 0.31641, 1e-4, 1.0);
    assert_follows(&r, "pipe.q", 100.0 / res, 1e-6, |t| {
        100.0 / res * (1.0 - (-t / tau).exp())
    });
    assert!(last(&r, "pipe.friction.Re") < 2320.0, "stays laminar");
}

#[test]
fn fluid_inertance_accelerates_the_column() {
    // 1 bar across the inertance of 1 m of 18 mm line: dq/dt = dp A/(rho L).
    let r = run(r#"
model Column
  src = ConstantPressure(p = 1 bar)
  col = FluidInertance(L = 1 m, d = 18 mm)
  tank = ConstantPressure(p = 0 bar)
connections
  connect(src.port, col.port_a)
  connect(col.port_b, tank.port)
experiment
  stop = 0.1 s, interval = 1 ms, tolerance = 1e-10
end
"#);
    let a = PI * 0.018 * 0.018 / 4.0;
    let rate = 1e5 * a / (RHO * 1.0);
    assert_follows(&r, "col.q", rate * 0.1, 1e-8, |t| rate * t);
}

#[test]
fn elbow_local_loss() {
    // 20 L/min through an 18 mm bend with r/d = 2 (n = 12), fT = 0.026: K = 0.312,
    // v = 1.310 m/s, dp = K rho/2 v^2 = 227.53 Pa; reverse flow reverses it.
    let mut m = compile(
        r#"
model Bend
  src = ConstantFlow(q = 20 L/min)
  elbow = Elbow()
  tank = ConstantPressure(p = 0 bar)
connections
  connect(src.port, elbow.port_a)
  connect(elbow.port_b, tank.port)
experiment
  stop = 0.1 s
end
"#,
    );
    let r = simulate(&m);
    let v = 20.0 * LPM / (PI * 0.018 * 0.018 / 4.0);
    assert_rel("K = n fT", param(&m, "elbow.K"), 0.312, 1e-12, 1.0);
    assert_rel("elbow dp", last(&r, "elbow.dp"), 0.312 * RHO / 2.0 * v * v, 1e-9, 1.0);
    assert_rel("elbow dp, hand value", last(&r, "elbow.dp"), 227.53, 1e-4, 1.0);
    // A tighter bend, r/d = 1: n = 20.
    set(&mut m, "elbow.n", 20.0);
    set(&mut m, "src.q", -20.0 * LPM);
    let r = simulate(&m);
    assert_rel(
        "reverse, r/d = 1",
        last(&r, "elbow.dp"),
        -20.0 * 0.026 * RHO / 2.0 * v * v,
        1e-9,
        1.0,
    );
}

#[test]
fn orifice_flow_law() {
    // dp sweeps -5 .. 5 bar: q = Cd A dp sqrt(2/(rho sqrt(dp^2 + p_tr^2))), which is the
    // turbulent orifice sign(dp) Cd A sqrt(2|dp|/rho) away from dp = 0.
    let r = run(r#"
model Orif
  ramp = Ramp(height = 10e5, duration = 1 s, offset = -5e5)
  src = PressureSource()
  orifice = Orifice(A = 2 mm^2, Cd = 0.6)
  tank = ConstantPressure(p = 0 bar)
  meter = FlowSensor()
connections
  connect(ramp.y, src.p_ref)
  connect(src.port, orifice.port_a)
  connect(orifice.port_b, meter.port_a)
  connect(meter.port_b, tank.port)
experiment
  stop = 1 s, interval = 5 ms, tolerance = 1e-8
end
"#);
    let dp = |t: f64| -5e5 + 1e6 * t;
    assert_follows(&r, "meter.q", 1e-4, 1e-6, |t| orifice(0.6, 2e-6, dp(t), 1e3));
    let q5 = last(&r, "meter.q");
    assert_rel(
        "turbulent limit at 5 bar",
        q5,
        0.6 * 2e-6 * (2.0 * 5e5 / RHO).sqrt(),
        1e-5,
        1.0,
    );
}

#[test]
fn volume_pressure_rises_with_the_inflow() {
    // 1 L/min into 1 L of oil (beta = 1.5 GPa): dp/dt = beta q/V = 250 bar/s.
    let r = run(r#"
model Fill
  src = ConstantFlow(q = 1 L/min)
  vol = Volume(V = 1 L, p.start = 2 bar)
connections
  connect(src.port, vol.port)
experiment
  stop = 0.1 s, interval = 1 ms, tolerance = 1e-10
end
"#);
    assert_follows(&r, "vol.p", 27e5, 1e-9, |t| 2e5 + 1.5e9 * LPM / 1e-3 * t);
}

const CHECK: &str = r#"
model Check
  ramp = Ramp(height = 10e5, duration = 1 s, offset = -5e5)
  src = PressureSource()
  valve = CheckValve(A_max = 10 mm^2)
  tank = ConstantPressure(p = 0 bar)
connections
  connect(ramp.y, src.p_ref)
  connect(src.port, valve.port_a)
  connect(valve.port_b, tank.port)
experiment
  stop = 1 s, interval = 5 ms, tolerance = 1e-8
end
"#;

#[test]
fn check_valve_opens_forward_and_blocks_reverse() {
    // dp sweeps -5 .. 5 bar across a check valve (cracking 0.5 bar, fully open
    // 1.5 bar, 10 mm^2, Cd 0.7, leakage 1e-6 of the area).
    let r = run(CHECK);
    let (a_max, a_leak) = (10e-6, 1e-11);
    let q = |dp: f64| {
        let x = ((dp - 0.5e5) / 1e5).clamp(0.0, 1.0);
        orifice(0.7, a_leak + (a_max - a_leak) * x, dp, 1e3)
    };
    let dp = |t: f64| -5e5 + 1e6 * t;
    assert_follows(&r, "valve.q", 3e-4, 1e-6, |t| q(dp(t)));
    // Closed: reverse 5 bar passes only the leakage, about 1e-6 of the open flow.
    let closed = at(&r, "valve.q", 0.0);
    let open = last(&r, "valve.q");
    assert!(
        closed < 0.0 && closed.abs() < 2e-6 * open,
        "closed valve passes {closed} m^3/s (open {open})"
    );
    assert_rel(
        "fully open at 5 bar",
        open,
        0.7 * a_max * (2.0 * 5e5 / RHO).sqrt(),
        1e-4,
        1.0,
    );
    // Half open at dp = 1 bar.
    assert_rel("opening at 1 bar", at(&r, "valve.x", 0.6), 0.5, 1e-9, 1.0);
    // The opening law makes no events: there are as many as with a plain orifice
    // (those of the ramp).
    let plain = run(&CHECK.replace("CheckValve(A_max = 10 mm^2)", "Orifice(A = 10 mm^2)"));
    assert_eq!(r.events, plain.events, "the check valve adds events");
}

#[test]
fn poppet_valve_opening_law() {
    // The generic PoppetValve (cracking 2 bar, full open 6 bar, 4 mm^2): opening
    // x = (dp - 2 bar)/(4 bar) between, leakage only below, A_max above.
    let mut m = compile(
        r#"
model Poppet
  src = ConstantPressure(p = 3 bar)
  valve = PoppetValve(p_crack = 2 bar, p_open = 6 bar, A_max = 4 mm^2, Cd = 0.65)
  tank = ConstantPressure(p = 0 bar)
connections
  connect(src.port, valve.port_a)
  connect(valve.port_b, tank.port)
experiment
  stop = 0.1 s
end
"#,
    );
    for (p, x) in [(1e5, 0.0), (3e5, 0.25), (5e5, 0.75), (8e5, 1.0)] {
        set(&mut m, "src.p", p);
        let r = simulate(&m);
        let area = 4e-12 + (4e-6 - 4e-12) * x;
        assert_rel(&format!("opening at {p} Pa"), last(&r, "valve.x"), x, 1e-12, 1.0);
        assert_rel(
            &format!("flow at {p} Pa"),
            last(&r, "valve.q"),
            orifice(0.65, area, p, 1e3),
            1e-9,
            1.0,
        );
    }
}

#[test]
fn relief_valve_limits_the_pressure() {
    // A 10 L/min pump (flow source) fills 1 L against a relief valve set to 100 bar
    // (fully open at 110 bar): the pressure first rises at beta q/V = 2500 bar/s,
    // then settles where the valve passes the whole flow.
    let r = run(r#"
model Relief
  pump = ConstantFlow(q = 10 L/min)
  vol = Volume(V = 1 L)
  relief = PressureReliefValve()
  tank = ConstantPressure(p = 0 bar)
connections
  connect(pump.port, vol.port, relief.port_a)
  connect(relief.port_b, tank.port)
experiment
  stop = 0.5 s, interval = 1 ms, tolerance = 1e-9
end
"#);
    let q = 10.0 * LPM;
    assert_rel(
        "rise below cracking",
        at(&r, "vol.p", 0.02),
        1.5e9 * q / 1e-3 * 0.02,
        1e-5,
        1.0,
    );
    // Steady state: solve q = Cd A(p) p sqrt(2/(rho sqrt(p^2 + p_tr^2))) by bisection.
    let (a_max, a_leak) = (20e-6, 20e-12);
    let flow = |p: f64| {
        let x = ((p - 100e5) / 10e5).clamp(0.0, 1.0);
        orifice(0.7, a_leak + (a_max - a_leak) * x, p, 1e3)
    };
    let (mut lo, mut hi) = (100e5, 110e5);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if flow(mid) < q {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    println!(
        "relief pressure {:.4} bar, expected {:.4} bar",
        last(&r, "vol.p") / 1e5,
        lo / 1e5
    );
    assert_rel("regulated pressure", last(&r, "vol.p"), lo, 1e-6, 1.0);
    assert_rel("valve passes the pump flow", last(&r, "relief.q"), q, 1e-6, 1.0);
}

const PUMP: &str = r#"
model PumpRig
  w = Constant(k = 1500 * 2 * pi / 60)
  motor = SpeedSource()
  torque = TorqueSensor()
  pump = FixedDisplacementPump(V_rev = 10 cm^3)
  suction = ConstantPressure(p = 0 bar)
  meter = FlowSensor()
  load = ConstantPressure(p = 100 bar)
connections
  connect(w.y, motor.w_ref)
  connect(motor.flange, torque.flange_a)
  connect(torque.flange_b, pump.flange)
  connect(suction.port, pump.port_a)
  connect(pump.port_b, meter.port_a)
  connect(meter.port_b, load.port)
experiment
  stop = 0.1 s, interval = 1 ms
end
"#;

#[test]
fn pump_flow_and_torque() {
    // 10 cm^3/rev at 1500 rpm: q = 15 L/min; torque D dp = 10e-6/(2 pi) * 1e7 = 15.92 N m.
    let m = compile(PUMP);
    assert_rel("D per radian", param(&m, "pump.D"), 10e-6 / (2.0 * PI), 1e-12, 1.0);
    let r = simulate(&m);
    assert_rel("delivered flow", last(&r, "meter.q"), 15.0 * LPM, 1e-9, 1.0);
    assert_rel("q = D w", last(&r, "pump.q"), 10e-6 / (2.0 * PI) * 50.0 * PI, 1e-9, 1.0);
    assert_rel(
        "shaft torque",
        last(&r, "torque.tau"),
        10e-6 / (2.0 * PI) * 1e7,
        1e-9,
        1.0,
    );
    assert_rel("shaft torque, hand value", last(&r, "torque.tau"), 15.915, 1e-4, 1.0);
    // Mechanical power in = hydraulic power out.
    assert_rel(
        "power",
        last(&r, "torque.tau") * last(&r, "pump.w"),
        last(&r, "meter.q") * 1e7,
        1e-9,
        1.0,
    );
}

#[test]
fn pump_runs_as_a_motor_backwards() {
    // Turned backwards against the pressure, the machine is a motor: the flow runs
    // from the high-pressure port back to the suction and the shaft gives power.
    let mut m = compile(PUMP);
    set(&mut m, "w.k", -100.0);
    let r = simulate(&m);
    assert!(last(&r, "meter.q") < 0.0, "flow from port_b into the machine");
    assert!(
        last(&r, "torque.tau") * last(&r, "pump.w") < 0.0,
        "the shaft receives power"
    );
    assert_rel(
        "power",
        last(&r, "torque.tau") * last(&r, "pump.w"),
        last(&r, "meter.q") * 1e7,
        1e-9,
        1.0,
    );
}

#[test]
fn cylinder_chamber_pressure_rise() {
    // Rod held at x = 0: chamber A (10 cm^3 dead volume) takes 0.1 L/min, chamber B
    // (10 cm^3 + A_b * stroke) 0.2 L/min; each pressure rises at beta q/V, and the
    // rod pushes with p_a A_a - p_b A_b.
    let r = run(r#"
model Blocked
  qa = ConstantFlow(q = 0.1 L/min)
  qb = ConstantFlow(q = 0.2 L/min)
  cyl = DoubleActingCylinder(d_piston = 50 mm, d_rod = 25 mm, stroke = 0.2 m, V0_a = 10 cm^3, V0_b = 10 cm^3)
  fs = ForceSensor()
  fixed = TranslationalFixed()
connections
  connect(qa.port, cyl.port_a)
  connect(qb.port, cyl.port_b)
  connect(cyl.flange, fs.flange_a)
  connect(fs.flange_b, fixed.flange)
experiment
  stop = 20 ms, interval = 0.1 ms, tolerance = 1e-10
end
"#);
    let (a_a, a_b) = (
        PI * 0.05f64.powi(2) / 4.0,
        PI * (0.05f64.powi(2) - 0.025f64.powi(2)) / 4.0,
    );
    let (v_a, v_b) = (10e-6, 10e-6 + a_b * 0.2);
    let rate_a = 1.5e9 * 0.1 * LPM / v_a;
    let rate_b = 1.5e9 * 0.2 * LPM / v_b;
    assert_follows(&r, "cyl.p_a", rate_a * 0.02, 1e-8, |t| rate_a * t);
    assert_follows(&r, "cyl.p_b", rate_b * 0.02, 1e-8, |t| rate_b * t);
    assert_rel("pressure after 20 ms, hand value", last(&r, "cyl.p_a"), 50e5, 1e-9, 1.0);
    // The rod force, passed from the cylinder (a) to the fixed point (b).
    assert_follows(&r, "fs.f", rate_a * 0.02 * a_a, 1e-8, |t| {
        rate_a * t * a_a - rate_b * t * a_b
    });
    assert_rel("areas", a_a / a_b, 4.0 / 3.0, 1e-12, 1.0);
}

const EXTEND: &str = r#"
model Extend
  pump = ConstantFlow(q = 10 L/min)
  cyl = DoubleActingCylinder(d_piston = 50 mm, d_rod = 25 mm)
  tank = ConstantPressure(p = 0 bar)
  meter = FlowSensor()
  load = Mass(m = 10 kg)
  damper = TranslationalDamper(d = 5e4 N*s/m)
  fixed = TranslationalFixed()
connections
  connect(pump.port, cyl.port_a)
  connect(cyl.port_b, meter.port_a)
  connect(meter.port_b, tank.port)
  connect(cyl.flange, load.flange_a)
  connect(load.flange_b, damper.flange_b)
  connect(damper.flange_a, fixed.flange)
experiment
  stop = 1 s, interval = 1 ms, tolerance = 1e-9
end
"#;

#[test]
fn cylinder_extends_at_flow_over_area() {
    // 10 L/min into chamber A: the rod extends at v = q/A_a = 0.0849 m/s against a
    // damper of 5e4 N s/m, so p_a = d v/A_a = 21.6 bar; chamber B returns A_b v.
    let r = run(EXTEND);
    let (a_a, a_b) = (
        PI * 0.05f64.powi(2) / 4.0,
        PI * (0.05f64.powi(2) - 0.025f64.powi(2)) / 4.0,
    );
    let v = 10.0 * LPM / a_a;
    assert_rel("rod speed", last(&r, "cyl.v"), v, 1e-6, 1.0);
    assert_rel("rod speed, hand value", last(&r, "cyl.v"), 0.084883, 1e-4, 1.0);
    assert_rel("chamber A pressure", last(&r, "cyl.p_a"), 5e4 * v / a_a, 1e-6, 1.0);
    assert_rel("return flow", last(&r, "meter.q"), a_b * v, 1e-6, 1.0);
    assert!(
        last(&r, "cyl.x") > 0.0 && last(&r, "cyl.x") < 0.2,
        "extending within the stroke"
    );
}

#[test]
fn double_rod_cylinder_is_symmetric() {
    // Equal areas: the return flow equals the supply, and the force is (p_a - p_b) A.
    let r = run(&EXTEND.replace(
        "cyl = DoubleActingCylinder(d_piston = 50 mm, d_rod = 25 mm)",
        "cyl = DoubleRodCylinder(d_piston = 50 mm, d_rod = 25 mm)",
    ));
    let a = PI * (0.05f64.powi(2) - 0.025f64.powi(2)) / 4.0;
    let v = 10.0 * LPM / a;
    assert_rel("rod speed", last(&r, "cyl.v"), v, 1e-6, 1.0);
    assert_rel("return flow = supply", last(&r, "meter.q"), 10.0 * LPM, 1e-6, 1.0);
    assert_rel(
        "force",
        last(&r, "cyl.f"),
        (last(&r, "cyl.p_a") - last(&r, "cyl.p_b")) * a,
        1e-12,
        1.0,
    );
    assert_rel("force holds the damper", last(&r, "cyl.f"), 5e4 * v, 1e-6, 1.0);
}

#[test]
fn cylinder_given_by_areas_retracts_with_flow_into_b() {
    // The generic HydraulicCylinder: flow into B retracts the rod (negative v),
    // and chamber A returns A_a |v| to the tank.
    let r = run(r#"
model Retract
  pump = ConstantFlow(q = 6 L/min)
  cyl = HydraulicCylinder(A_a = 20 cm^2, A_b = 12 cm^2, stroke = 0.5 m)
  tank = ConstantPressure(p = 0 bar)
  meter = FlowSensor()
  load = Mass(m = 5 kg, s.start = 0.4 m)
  damper = TranslationalDamper(d = 2e4 N*s/m)
  fixed = TranslationalFixed()
connections
  connect(pump.port, cyl.port_b)
  connect(cyl.port_a, meter.port_a)
  connect(meter.port_b, tank.port)
  connect(cyl.flange, load.flange_a)
  connect(load.flange_b, damper.flange_b)
  connect(damper.flange_a, fixed.flange)
experiment
  stop = 1 s, interval = 1 ms, tolerance = 1e-9
end
"#);
    let v = -6.0 * LPM / 12e-4;
    assert_rel("rod speed", last(&r, "cyl.v"), v, 1e-6, 1.0);
    assert_rel("return from A", last(&r, "meter.q"), 20e-4 * v.abs(), 1e-6, 1.0);
    assert!(last(&r, "cyl.f") < 0.0, "pulling the rod in");
}
