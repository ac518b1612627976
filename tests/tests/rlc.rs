//! Series RLC circuits against their analytical solutions: the underdamped step
//! response and the overdamped free discharge of a charged capacitor.

use ehac_tests::{compile, max_error, simulate};

// R = 10 Ohm, L = 10 mH, C = 100 uF: w0 = 1/sqrt(LC) = 1000 rad/s,
// alpha = R/(2L) = 500 1/s, underdamped. The step comes at 1 ms so the solution
// before it (all zero) is checked too.
const STEP: &str = r#"
model RLCStep
  source = StepVoltage(V = 10 V, startTime = 1 ms)
  r = Resistor(R = 10 Ohm)
  l = Inductor(L = 10 mH, i.start = 0 A)
  c = Capacitor(C = 100 uF, v.start = 0 V)
  gnd = Ground()
connections
  connect(source.p, r.p)
  connect(r.n, l.p)
  connect(l.n, c.p)
  connect(c.n, source.n, gnd.p)
experiment
  stop = 20 ms, tolerance = 1e-10, interval = 10 us
end
"#;

#[test]
fn step_response_is_the_underdamped_second_order_solution() {
    let result = simulate(&compile(STEP));
    let (v, r, l, c, t0) = (10.0_f64, 10.0_f64, 10e-3_f64, 100e-6_f64, 1e-3);
    let alpha = r / (2.0 * l);
    let w0 = 1.0 / (l * c).sqrt();
    let wd = (w0 * w0 - alpha * alpha).sqrt();
    let vc = |t: f64| {
        let s = t - t0;
        if s < 0.0 {
            0.0
        } else {
            v * (1.0 - (-alpha * s).exp() * ((wd * s).cos() + alpha / wd * (wd * s).sin()))
        }
    };
    let i = |t: f64| {
        let s = t - t0;
        if s < 0.0 {
            0.0
        } else {
            v / (l * wd) * (-alpha * s).exp() * (wd * s).sin()
        }
    };
    let (err, at) = max_error(&result, "c.v", v, vc);
    println!("c.v: max relative error {err:e} at t = {at}");
    assert!(err < 1e-6, "capacitor voltage off by {err:e} of V at t = {at}");
    // The same current flows through every element of the series loop.
    let i_peak = v / (l * wd);
    for name in ["l.i", "c.i", "r.i"] {
        let (err, at) = max_error(&result, name, i_peak, i);
        println!("{name}: max relative error {err:e} at t = {at}");
        assert!(err < 1e-6, "{name} off by {err:e} of the peak current at t = {at}");
    }
    // It overshoots: the first maximum of v_c is V (1 + exp(-alpha pi / wd)).
    let peak = result
        .column("c.v")
        .unwrap_or_default()
        .into_iter()
        .fold(f64::MIN, f64::max);
    let expected = v * (1.0 + (-alpha * std::f64::consts::PI / wd).exp());
    assert!(
        (peak - expected).abs() < 1e-3 * v,
        "overshoot peak {peak}, expected {expected}"
    );
    assert_eq!(result.events, 1);
}

// R = 50 Ohm: alpha = 2500 1/s > w0 = 1000 rad/s, overdamped. No source: the
// capacitor charged to 5 V drives the loop current out of its p pin through r.
const DISCHARGE: &str = r#"
model RLCDischarge
  r = Resistor(R = 50 Ohm)
  l = Inductor(L = 10 mH, i.start = 0 A)
  c = Capacitor(C = 100 uF, v.start = 5 V)
  gnd = Ground()
connections
  connect(c.p, r.p)
  connect(r.n, l.p)
  connect(l.n, c.n, gnd.p)
experiment
  stop = 30 ms, tolerance = 1e-10, interval = 10 us
end
"#;

#[test]
fn charged_capacitor_discharges_overdamped() {
    let result = simulate(&compile(DISCHARGE));
    let (v0, r, l, c) = (5.0_f64, 50.0_f64, 10e-3_f64, 100e-6_f64);
    let alpha = r / (2.0 * l);
    let w0 = 1.0 / (l * c).sqrt();
    let root = (alpha * alpha - w0 * w0).sqrt();
    let (s1, s2) = (-alpha + root, -alpha - root);
    // LC v'' + RC v' + v = 0 with v(0) = v0, v'(0) = 0 (no current in the inductor).
    let vc = |t: f64| v0 * (s2 * (s1 * t).exp() - s1 * (s2 * t).exp()) / (s2 - s1);
    // Loop current, positive from c.p into r.p: i = -C v_c'.
    let i = |t: f64| -v0 / l * ((s1 * t).exp() - (s2 * t).exp()) / (s2 - s1);
    let (err, at) = max_error(&result, "c.v", v0, vc);
    println!("c.v: max relative error {err:e} at t = {at}");
    assert!(err < 1e-6, "capacitor voltage off by {err:e} of v0 at t = {at}");
    let i_scale = v0 / r;
    for (name, sign) in [("r.i", 1.0), ("l.i", 1.0), ("c.i", -1.0)] {
        let (err, at) = max_error(&result, name, i_scale, |t| sign * i(t));
        println!("{name}: max relative error {err:e} at t = {at}");
        assert!(err < 1e-6, "{name} off by {err:e} of v0/R at t = {at}");
    }
    // The inductor voltage jumps to v0 at once: the start is consistent, not smoothed.
    let vl = result.value_at("l.v", 0.0).unwrap_or(f64::NAN);
    assert!((vl - v0).abs() < 1e-8, "inductor voltage at t = 0 is {vl}");
    assert_eq!(result.events, 0);
}
