//! Translational components of the standard library (`translational/`):
//! spring-damper, friction, end stops, signal-driven sources and sensors, against
//! analytical motions and their sign conventions.

mod lib_support;

use std::f64::consts::PI;

use lib_support::*;

#[test]
fn spring_damper_oscillator() {
    // m x'' + d x' + c x = 0 with x(0) = 0.1 m: x = 0.1 e^{-delta t}(cos wd t + delta/wd sin wd t).
    let r = run(r#"
model Oscillator
  fixed = TranslationalFixed()
  sd = TranslationalSpringDamper(c = 400 N/m, d = 2 N*s/m)
  mass = Mass(m = 1 kg, s.start = 0.1 m)
  pos = PositionSensor()
  vel = VelocitySensor()
connections
  connect(fixed.flange, sd.flange_a)
  connect(sd.flange_b, mass.flange_a, pos.flange, vel.flange)
experiment
  stop = 2 s, interval = 1 ms, tolerance = 1e-10
end
"#);
    let (m, c, d) = (1.0f64, 400.0f64, 2.0f64);
    let delta = d / (2.0 * m);
    let wd = (c / m - delta * delta).sqrt();
    let x = |t: f64| 0.1 * (-delta * t).exp() * ((wd * t).cos() + delta / wd * (wd * t).sin());
    let v = |t: f64| -0.1 * (c / m) / wd * (-delta * t).exp() * (wd * t).sin();
    assert_follows(&r, "pos.s", 0.1, 1e-6, x);
    assert_follows(&r, "vel.v", 2.0, 1e-6, v);
    assert_follows(&r, "sd.f", 40.0, 1e-6, |t| c * x(t) + d * v(t));
}

#[test]
fn spring_damper_rest_length() {
    // 10 N pulls against c = 1000 N/m with rest length 0.2 m: s = 0.2 + 0.01 m.
    let r = run(r#"
model Hang
  fixed = TranslationalFixed()
  sd = TranslationalSpringDamper(c = 1000 N/m, d = 20 N*s/m, s_rel0 = 0.2 m)
  mass = Mass(m = 0.5 kg, s.start = 0.2 m)
  pull = ConstantForce(f = 10 N)
connections
  connect(fixed.flange, sd.flange_a)
  connect(sd.flange_b, mass.flange_a)
  connect(mass.flange_b, pull.flange)
experiment
  stop = 2 s, interval = 1 ms, tolerance = 1e-10
end
"#);
    assert_rel("rest position", last(&r, "mass.s"), 0.21, 1e-6, 1.0);
    assert_rel("spring force", last(&r, "sd.f"), 10.0, 1e-6, 1.0);
}

#[test]
fn force_source_pushes_forward_and_force_sensor_reads_it() {
    // f_ref = 4 N on 2 kg: v = 2 t, s = t^2; the sensor between source and mass
    // reads the force passed from a (source) to b (mass).
    let r = run(r#"
model Push
  c = Constant(k = 4)
  src = ForceSource()
  fs = ForceSensor()
  mass = Mass(m = 2 kg)
connections
  connect(c.y, src.f_ref)
  connect(src.flange, fs.flange_a)
  connect(fs.flange_b, mass.flange_a)
experiment
  stop = 1 s, interval = 10 ms, tolerance = 1e-10
end
"#);
    assert_follows(&r, "mass.v", 2.0, 1e-8, |t| 2.0 * t);
    assert_follows(&r, "mass.s", 1.0, 1e-8, |t| t * t);
    assert_follows(&r, "fs.f", 4.0, 1e-9, |_| 4.0);
}

#[test]
fn position_source_shakes_a_mass() {
    // s_ref = 0.01 sin(2 pi 5 t): the source delivers f = m s'' = -m 0.01 (10 pi)^2 sin(10 pi t).
    let r = run(r#"
model Shaker
  s = Sine(amplitude = 0.01, f = 5 Hz)
  src = PositionSource()
  fs = ForceSensor()
  mass = Mass(m = 3 kg)
connections
  connect(s.y, src.s_ref)
  connect(src.flange, fs.flange_a)
  connect(fs.flange_b, mass.flange_a)
experiment
  stop = 0.5 s, interval = 1 ms, tolerance = 1e-10
end
"#);
    let w = 10.0 * PI;
    assert_follows(&r, "mass.s", 0.01, 1e-8, |t| 0.01 * (w * t).sin());
    assert_follows(&r, "mass.v", 0.01 * w, 1e-7, |t| 0.01 * w * (w * t).cos());
    let amp = 3.0 * 0.01 * w * w;
    assert_follows(&r, "fs.f", amp, 1e-6, |t| -amp * (w * t).sin());
}

const FRICTION: &str = r#"
model Sliding
  fixed = TranslationalFixed()
  fr = TranslationalFriction(f_c = 5 N, f_s = 8 N, v_s = 0.05 m/s, v_th = 1e-4 m/s, d = 20 N*s/m)
  fs = ForceSensor()
  src = PositionSource()
  ramp = Ramp(height = 0.2, duration = 1 s)
connections
  connect(fixed.flange, fr.flange_a)
  connect(fr.flange_b, fs.flange_b)
  connect(fs.flange_a, src.flange)
  connect(ramp.y, src.s_ref)
experiment
  stop = 0.5 s, interval = 10 ms, tolerance = 1e-8
end
"#;

#[test]
fn friction_force_law_and_sign() {
    // Pulled at constant v (a position ramp): f = (f_c + (f_s - f_c) exp(-(v/v_s)^2)) tanh(v/v_th) + d v,
    // i.e. sgn(v)(F_C + f_v |v|) plus the Stribeck peak, opposing the motion.
    let mut m = compile(FRICTION);
    for v in [0.2f64, -0.2, 0.03, -0.01, 1.5] {
        set(&mut m, "ramp.height", v);
        let r = simulate(&m);
        let exact = (5.0 + 3.0 * (-(v / 0.05).powi(2)).exp()) * (v / 1e-4).tanh() + 20.0 * v;
        assert_rel(
            &format!("friction force at {v} m/s"),
            at(&r, "fs.f", 0.4),
            exact,
            1e-6,
            1.0,
        );
        assert_eq!(
            at(&r, "fs.f", 0.4).signum(),
            v.signum(),
            "friction must oppose the motion"
        );
    }
}

#[test]
fn friction_creep_below_the_coulomb_force() {
    // 3 N against f_c = 5 N (no Stribeck, no viscous part): creep at v_th atanh(3/5).
    let r = run(r#"
model Creep
  fixed = TranslationalFixed()
  fr = TranslationalFriction(f_c = 5 N, v_th = 1e-4 m/s)
  mass = Mass(m = 1 kg)
  push = ConstantForce(f = 3 N)
connections
  connect(fixed.flange, fr.flange_a)
  connect(fr.flange_b, mass.flange_a)
  connect(mass.flange_b, push.flange)
experiment
  stop = 1 s, interval = 10 ms, tolerance = 1e-10
end
"#);
    assert_rel("creep velocity", last(&r, "mass.v"), 1e-4 * 0.6f64.atanh(), 1e-6, 1e-4);
}

const STOPS: &str = r#"
model Stopped
  fixed = TranslationalFixed()
  stops = TranslationalEndStops(s_min = -0.05 m, s_max = 0.1 m, c = 1e6 N/m, d = 2000 N*s/m)
  mass = Mass(m = 2 kg)
  push = ConstantForce(f = 50 N)
connections
  connect(fixed.flange, stops.flange_a)
  connect(stops.flange_b, mass.flange_a)
  connect(mass.flange_b, push.flange)
experiment
  stop = 1 s, interval = 1 ms, tolerance = 1e-9
end
"#;

#[test]
fn end_stop_free_travel_then_contact() {
    // Free flight under 50 N on 2 kg: s = 12.5 t^2 until s = 0.1 m at t = sqrt(0.008) s;
    // then the stop holds the mass at 0.1 + 50/1e6 m, pushing back with 50 N.
    let r = run(STOPS);
    let t_hit = (0.1f64 / 12.5).sqrt();
    for t in [0.02, 0.05, 0.08] {
        assert_rel(
            &format!("free travel at {t} s"),
            at(&r, "mass.s", t),
            12.5 * t * t,
            1e-6,
            1e-3,
        );
        assert_eq!(at(&r, "stops.f", t), 0.0, "force in the free range");
    }
    assert!(t_hit < 0.09);
    assert_rel("resting penetration", last(&r, "mass.s"), 0.1 + 50.0 / 1e6, 1e-6, 1.0);
    assert_rel("contact force", last(&r, "stops.f"), 50.0, 1e-5, 1.0);
    assert!(r.events >= 1, "contact is an event");
}

#[test]
fn end_stop_lower_side_and_no_pulling() {
    // Pushed the other way the mass rests on the lower stop: s = -0.05 - 50/1e6.
    let mut m = compile(STOPS);
    set(&mut m, "push.f", -50.0);
    let r = simulate(&m);
    assert_rel(
        "resting on the lower stop",
        last(&r, "mass.s"),
        -0.05 - 50.0 / 1e6,
        1e-6,
        1.0,
    );
    assert_rel("contact force", last(&r, "stops.f"), -50.0, 1e-5, 1.0);
    // A free mass thrown at the upper stop bounces back: the stop only ever pushes
    // (f >= 0 at the upper stop), and the mass leaves with less speed than it came.
    let r = run(r#"
model Bounce
  fixed = TranslationalFixed()
  stops = TranslationalEndStops(s_min = -1 m, s_max = 0.1 m, c = 1e5 N/m, d = 50 N*s/m)
  mass = Mass(m = 1 kg, v.start = 1 m/s)
connections
  connect(fixed.flange, stops.flange_a)
  connect(stops.flange_b, mass.flange_a)
experiment
  stop = 0.5 s, interval = 0.1 ms, tolerance = 1e-9
end
"#);
    // The release is a state event located to the solver's precision, so the row
    // recorded at it may show a force of zero within rounding of the peak force.
    let f = col(&r, "stops.f");
    let peak = f.iter().fold(0.0f64, |a, &b| a.max(b));
    let least = f.iter().fold(f64::MAX, |a, &b| a.min(b));
    assert!(peak > 100.0, "no contact force");
    assert!(
        least >= -1e-9 * peak,
        "the upper stop pulled: min force {least} N (peak {peak} N)"
    );
    let v_end = last(&r, "mass.v");
    assert!(
        v_end < 0.0 && v_end > -1.0,
        "rebound velocity {v_end} must be negative and smaller than the impact speed"
    );
    // Linear spring-damper contact, released when the force would pull: the rebound
    // speed is below the undamped 1 m/s and above the pure-viscous estimate
    // exp(-zeta pi / sqrt(1 - zeta^2)).
    let zeta = 50.0 / (2.0 * (1e5f64 * 1.0).sqrt());
    let e_lin = (-zeta * PI / (1.0 - zeta * zeta).sqrt()).exp();
    println!("rebound {:.4} m/s, linear-contact restitution {e_lin:.4}", -v_end);
    assert!(-v_end > e_lin && -v_end < 1.0);
    assert!(last(&r, "mass.s") < 0.1, "the mass left the stop");
}

#[test]
fn velocity_source_drags_a_damped_mass() {
    // v_ref = 0.3 m/s drags a 1 kg mass through a damper of 10 N s/m: the mass
    // follows with v = 0.3 (1 - exp(-t d/m)); the source moves as s = 0.3 t.
    let r = run(r#"
model Dragged
  c = Constant(k = 0.3)
  src = VelocitySource()
  damper = TranslationalDamper(d = 10 N*s/m)
  mass = Mass(m = 1 kg)
connections
  connect(c.y, src.v_ref)
  connect(src.flange, damper.flange_a)
  connect(damper.flange_b, mass.flange_a)
experiment
  stop = 1 s, interval = 1 ms, tolerance = 1e-10
end
"#);
    assert_follows(&r, "src.s", 0.3, 1e-8, |t| 0.3 * t);
    assert_follows(&r, "mass.v", 0.3, 1e-7, |t| 0.3 * (1.0 - (-10.0 * t).exp()));
    assert_follows(&r, "damper.f", 3.0, 1e-6, |t| -10.0 * 0.3 * (-10.0 * t).exp());
}
