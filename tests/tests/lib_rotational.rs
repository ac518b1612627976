//! Rotational components of the standard library (`rotational/`): spring-damper,
//! gear, friction, signal-driven sources and sensors, against analytical motions
//! and their sign conventions.

mod lib_support;

use lib_support::*;

#[test]
fn spring_damper_rings_down_as_a_damped_oscillator() {
    // J phi'' + d phi' + c phi = 0 with phi(0) = 1 rad, phi'(0) = 0:
    // phi = e^{-delta t} (cos(wd t) + delta/wd sin(wd t)), delta = d/(2J), wd = sqrt(c/J - delta^2).
    let r = run(r#"
model Torsion
  fixed = RotationalFixed()
  sd = RotationalSpringDamper(c = 100 N*m/rad, d = 0.4 N*m*s/rad)
  rotor = Inertia(J = 0.01 kg*m^2, phi.start = 1 rad)
  angle = AngleSensor()
  speed = SpeedSensor()
connections
  connect(fixed.flange, sd.flange_a)
  connect(sd.flange_b, rotor.flange_a, angle.flange, speed.flange)
experiment
  stop = 1 s, interval = 1 ms, tolerance = 1e-10
end
"#);
    let (j, c, d) = (0.01f64, 100.0f64, 0.4f64);
    let delta = d / (2.0 * j);
    let wd = (c / j - delta * delta).sqrt();
    let phi = |t: f64| (-delta * t).exp() * ((wd * t).cos() + delta / wd * (wd * t).sin());
    let w = |t: f64| -(c / j) / wd * (-delta * t).exp() * (wd * t).sin();
    assert_follows(&r, "rotor.phi", 1.0, 1e-6, phi);
    assert_follows(&r, "angle.phi", 1.0, 1e-6, phi);
    assert_follows(&r, "speed.w", c / j / wd, 1e-6, w);
    // The element torque is c phi_rel + d w_rel, phi_rel = rotor - fixed.
    assert_follows(&r, "sd.tau", c, 1e-6, |t| c * phi(t) + d * w(t));
}

#[test]
fn spring_damper_rest_angle() {
    // A constant torque of 2 N m against c = 50 N m/rad with phi_rel0 = 0.1 rad:
    // the rotor settles at 0.1 + 2/50 = 0.14 rad.
    let r = run(r#"
model Twist
  fixed = RotationalFixed()
  sd = RotationalSpringDamper(c = 50 N*m/rad, d = 2 N*m*s/rad, phi_rel0 = 0.1 rad)
  rotor = Inertia(J = 0.01 kg*m^2)
  drive = ConstantTorque(tau = 2 N*m)
connections
  connect(fixed.flange, sd.flange_a)
  connect(sd.flange_b, rotor.flange_a)
  connect(rotor.flange_b, drive.flange)
experiment
  stop = 2 s, interval = 1 ms, tolerance = 1e-10
end
"#);
    assert_rel("rest angle", last(&r, "rotor.phi"), 0.14, 1e-6, 1.0);
    assert_rel("spring torque", last(&r, "sd.tau"), 2.0, 1e-6, 1.0);
}

#[test]
fn ideal_gear_scales_speed_and_torque() {
    // ratio 4: flange_b turns 4 times slower and passes 4 times the torque. A torque
    // of 1.5 N m on flange_a accelerates J_b = 0.2 kg m^2 behind the gear:
    // J_b w_b' = 4 * 1.5, so w_b = 30 t and w_a = 120 t.
    let r = run(r#"
model Gear
  motor = TorqueSource()
  t = Constant(k = 1.5)
  gear = IdealGear(ratio = 4)
  load = Inertia(J = 0.2 kg*m^2)
  ta = TorqueSensor()
  tb = TorqueSensor()
  wa = SpeedSensor()
connections
  connect(t.y, motor.tau_ref)
  connect(motor.flange, ta.flange_a)
  connect(ta.flange_b, gear.flange_a, wa.flange)
  connect(gear.flange_b, tb.flange_a)
  connect(tb.flange_b, load.flange_a)
experiment
  stop = 1 s, interval = 10 ms, tolerance = 1e-10
end
"#);
    assert_follows(&r, "load.w", 30.0, 1e-8, |t| 30.0 * t);
    assert_follows(&r, "wa.w", 120.0, 1e-8, |t| 120.0 * t);
    assert_rel("input torque", last(&r, "ta.tau"), 1.5, 1e-9, 1.0);
    assert_rel("output torque", last(&r, "tb.tau"), 6.0, 1e-9, 1.0);
    // Lossless: power in equals power out.
    assert_rel(
        "power",
        last(&r, "ta.tau") * last(&r, "wa.w"),
        last(&r, "tb.tau") * last(&r, "load.w"),
        1e-9,
        1.0,
    );
    assert_rel(
        "angle ratio",
        last(&r, "gear.flange_a.phi"),
        4.0 * last(&r, "gear.flange_b.phi"),
        1e-9,
        1.0,
    );
}

#[test]
fn torque_source_accelerates_forward() {
    // tau_ref = 3 N m on J = 0.5 kg m^2: w = 6 t, phi = 3 t^2.
    let r = run(r#"
model Spin
  c = Constant(k = 3)
  src = TorqueSource()
  rotor = Inertia(J = 0.5 kg*m^2)
  angle = AngleSensor()
connections
  connect(c.y, src.tau_ref)
  connect(src.flange, rotor.flange_a, angle.flange)
experiment
  stop = 1 s, interval = 10 ms, tolerance = 1e-10
end
"#);
    assert_follows(&r, "rotor.w", 6.0, 1e-8, |t| 6.0 * t);
    assert_follows(&r, "angle.phi", 3.0, 1e-8, |t| 3.0 * t * t);
}

#[test]
fn speed_source_imposes_speed_and_delivers_the_torque() {
    // w_ref a sine of amplitude 10 rad/s at 2 Hz on J = 0.05 kg m^2: the source
    // delivers tau = J dw/dt = 0.05 * 10 * 4 pi cos(4 pi t), measured between
    // source (flange_a) and rotor (flange_b).
    let r = run(r#"
model Driven
  s = Sine(amplitude = 10, f = 2 Hz)
  src = SpeedSource()
  torque = TorqueSensor()
  rotor = Inertia(J = 0.05 kg*m^2)
connections
  connect(s.y, src.w_ref)
  connect(src.flange, torque.flange_a)
  connect(torque.flange_b, rotor.flange_a)
experiment
  stop = 1 s, interval = 1 ms, tolerance = 1e-10
end
"#);
    let wf = 4.0 * std::f64::consts::PI;
    assert_follows(&r, "rotor.w", 10.0, 1e-7, |t| 10.0 * (wf * t).sin());
    assert_follows(&r, "src.phi", 10.0 / wf, 1e-7, |t| 10.0 / wf * (1.0 - (wf * t).cos()));
    assert_follows(&r, "torque.tau", 0.05 * 10.0 * wf, 1e-6, |t| {
        0.05 * 10.0 * wf * (wf * t).cos()
    });
}

const FRICTION: &str = r#"
model Friction
  fixed = RotationalFixed()
  fr = RotationalFriction(tau_c = 2 N*m, tau_s = 3 N*m, w_s = 0.5 rad/s, w_th = 1e-3 rad/s, d = 0.1 N*m*s/rad)
  torque = TorqueSensor()
  src = SpeedSource()
  w = Constant(k = 1)
connections
  connect(fixed.flange, fr.flange_a)
  connect(fr.flange_b, torque.flange_b)
  connect(torque.flange_a, src.flange)
  connect(w.y, src.w_ref)
experiment
  stop = 0.1 s, interval = 10 ms, tolerance = 1e-10
end
"#;

#[test]
fn friction_torque_law_and_sign() {
    // Sliding at w: tau = (tau_c + (tau_s - tau_c) exp(-(w/w_s)^2)) tanh(w/w_th) + d w,
    // the torque it takes to turn the flange, opposite to the motion.
    let mut m = compile(FRICTION);
    for w in [-3.0f64, -0.2, 0.05, 0.5, 1.0, 4.0] {
        set(&mut m, "w.k", w);
        let r = simulate(&m);
        let exact = (2.0 + (3.0 - 2.0) * (-(w / 0.5).powi(2)).exp()) * (w / 1e-3).tanh() + 0.1 * w;
        assert_rel(
            &format!("friction torque at {w} rad/s"),
            last(&r, "torque.tau"),
            exact,
            1e-9,
            1.0,
        );
        assert_eq!(
            last(&r, "torque.tau").signum(),
            w.signum(),
            "friction must oppose the motion"
        );
    }
    // Near standstill the breakaway torque tau_s is the peak: at w = 10 w_th it is within 0.1 % of it.
    set(&mut m, "w.k", 1e-2);
    let r = simulate(&m);
    assert_rel("breakaway", last(&r, "torque.tau"), 3.0, 1e-3, 1.0);
}

#[test]
fn friction_holds_a_torque_below_breakaway_with_a_creep_speed() {
    // A torque of 1 N m below tau_c = 2 N m (no Stribeck peak, no viscous part): the
    // regularized law holds the rotor at the creep speed w = w_th atanh(1/2),
    // 0.549 mrad/s, instead of sticking exactly.
    let r = run(r#"
model Creep
  fixed = RotationalFixed()
  fr = RotationalFriction(tau_c = 2 N*m, w_th = 1e-3 rad/s)
  rotor = Inertia(J = 0.01 kg*m^2)
  drive = ConstantTorque(tau = 1 N*m)
connections
  connect(fixed.flange, fr.flange_a)
  connect(fr.flange_b, rotor.flange_a)
  connect(rotor.flange_b, drive.flange)
experiment
  stop = 1 s, interval = 10 ms, tolerance = 1e-10
end
"#);
    assert_rel("creep speed", last(&r, "rotor.w"), 1e-3 * 0.5f64.atanh(), 1e-6, 1e-3);
    // Above tau_c the rotor breaks loose: 2.5 N m accelerates it at (2.5 - 2)/J.
    let mut m = compile(
        r#"
model Slip
  fixed = RotationalFixed()
  fr = RotationalFriction(tau_c = 2 N*m, w_th = 1e-3 rad/s)
  rotor = Inertia(J = 0.01 kg*m^2)
  drive = ConstantTorque(tau = 2.5 N*m)
connections
  connect(fixed.flange, fr.flange_a)
  connect(fr.flange_b, rotor.flange_a)
  connect(rotor.flange_b, drive.flange)
experiment
  stop = 1 s, interval = 10 ms, tolerance = 1e-10
end
"#,
    );
    let r = simulate(&m);
    assert_rel(
        "sliding acceleration",
        (at(&r, "rotor.w", 1.0) - at(&r, "rotor.w", 0.5)) / 0.5,
        0.5 / 0.01,
        1e-6,
        1.0,
    );
    set(&mut m, "drive.tau", -2.5);
    let r = simulate(&m);
    assert!(last(&r, "rotor.w") < -40.0, "friction does not act symmetrically");
}

#[test]
fn sensors_read_without_loading() {
    // Sensors on a freely spinning rotor change nothing: w stays at its start value.
    let r = run(r#"
model Free
  rotor = Inertia(J = 1 kg*m^2, w.start = 2 rad/s)
  angle = AngleSensor()
  speed = SpeedSensor()
connections
  connect(rotor.flange_a, angle.flange, speed.flange)
experiment
  stop = 1 s, interval = 10 ms, tolerance = 1e-10
end
"#);
    assert_follows(&r, "speed.w", 2.0, 1e-9, |_| 2.0);
    assert_follows(&r, "angle.phi", 2.0, 1e-9, |t| 2.0 * t);
    assert!(col(&r, "angle.flange.tau").iter().all(|&t| t == 0.0));
}

#[test]
fn spring_and_damper_alone() {
    // RotationalSpring: J phi'' = -c phi, phi = cos(sqrt(c/J) t).
    // RotationalDamper: J w' = -d w, w = w0 exp(-d t/J).
    let r = run(r#"
model Parts
  f1 = RotationalFixed()
  spring = RotationalSpring(c = 4 N*m/rad)
  j1 = Inertia(J = 1 kg*m^2, phi.start = 1 rad)
  f2 = RotationalFixed()
  damper = RotationalDamper(d = 0.5 N*m*s/rad)
  j2 = Inertia(J = 2 kg*m^2, w.start = 3 rad/s)
connections
  connect(f1.flange, spring.flange_a)
  connect(spring.flange_b, j1.flange_a)
  connect(f2.flange, damper.flange_a)
  connect(damper.flange_b, j2.flange_a)
experiment
  stop = 5 s, interval = 10 ms, tolerance = 1e-10
end
"#);
    assert_follows(&r, "j1.phi", 1.0, 1e-6, |t| (2.0 * t).cos());
    assert_follows(&r, "spring.tau", 4.0, 1e-6, |t| 4.0 * (2.0 * t).cos());
    assert_follows(&r, "j2.w", 3.0, 1e-6, |t| 3.0 * (-0.25 * t).exp());
    assert_follows(&r, "damper.tau", 1.5, 1e-6, |t| 1.5 * (-0.25 * t).exp());
}

#[test]
fn angle_source_positions_a_rotor() {
    // phi_ref = 0.5 sin(2 pi t) on J = 0.2 kg m^2: the source delivers J phi''.
    let r = run(r#"
model Positioned
  s = Sine(amplitude = 0.5, f = 1 Hz)
  src = AngleSource()
  torque = TorqueSensor()
  rotor = Inertia(J = 0.2 kg*m^2)
connections
  connect(s.y, src.phi_ref)
  connect(src.flange, torque.flange_a)
  connect(torque.flange_b, rotor.flange_a)
experiment
  stop = 1 s, interval = 1 ms, tolerance = 1e-10
end
"#);
    let w = 2.0 * std::f64::consts::PI;
    assert_follows(&r, "rotor.phi", 0.5, 1e-8, |t| 0.5 * (w * t).sin());
    assert_follows(&r, "rotor.w", 0.5 * w, 1e-7, |t| 0.5 * w * (w * t).cos());
    assert_follows(&r, "torque.tau", 0.2 * 0.5 * w * w, 1e-6, |t| {
        -0.2 * 0.5 * w * w * (w * t).sin()
    });
}
