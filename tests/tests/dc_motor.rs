//! A DC motor (electrical and rotational domains joined by EMF) spun up from rest:
//! the steady state against w = k V / (k^2 + R d), i = d w / k, and the start-up
//! transient against the closed-form solution of its linear second-order ODE.

use ehac_tests::{compile, max_error, simulate};

const MOTOR: &str = r#"
model MotorSpinUp
  source = ConstantVoltage(V = 12 V)
  r = Resistor(R = 2 Ohm)
  l = Inductor(L = 50 mH, i.start = 0 A)
  emf = EMF(k = 0.5 N*m/A)
  rotor = Inertia(J = 0.01 kg*m^2, w.start = 0 rad/s)
  friction = RotationalDamper(d = 0.1 N*m*s/rad)
  housing = RotationalFixed()
  gnd = Ground()
connections
  connect(source.p, r.p)
  connect(r.n, l.p)
  connect(l.n, emf.p)
  connect(emf.n, source.n, gnd.p)
  connect(emf.flange, rotor.flange_a)
  connect(rotor.flange_b, friction.flange_a)
  connect(friction.flange_b, housing.flange)
experiment
  stop = 3 s, tolerance = 1e-10, interval = 1 ms
end
"#;

const V: f64 = 12.0;
const R: f64 = 2.0;
const L: f64 = 0.05;
const K: f64 = 0.5;
const J: f64 = 0.01;
const D: f64 = 0.1;

#[test]
fn motor_settles_at_the_analytical_speed_and_current() {
    let result = simulate(&compile(MOTOR));
    // Slowest time constant is about J / (d + k^2/R) = 44 ms: 3 s is ~70 of them.
    let w = K * V / (K * K + R * D);
    let i = D * w / K;
    let w_end = result.final_value("rotor.w").unwrap_or(f64::NAN);
    let i_end = result.final_value("l.i").unwrap_or(f64::NAN);
    println!("w = {w_end} (exact {w}), i = {i_end} (exact {i})");
    assert!((w_end - w).abs() / w < 1e-8, "steady speed {w_end}, expected {w}");
    assert!((i_end - i).abs() / i < 1e-8, "steady current {i_end}, expected {i}");
    // Both sides of the converter agree: the shaft turns at the EMF's speed, the
    // back-EMF is k w, and the torque on the rotor balances friction.
    let emf_w = result.final_value("emf.w").unwrap_or(f64::NAN);
    assert!((emf_w - w).abs() / w < 1e-8, "emf.w = {emf_w}");
    let emf_v = result.final_value("emf.v").unwrap_or(f64::NAN);
    assert!((emf_v - K * w).abs() / V < 1e-8, "emf.v = {emf_v}");
    // The damper's flange_a is on the rotor, so phi_rel = -phi and its torque is -d w,
    // equal in size to the motor torque k i.
    let tau = result.final_value("friction.tau").unwrap_or(f64::NAN);
    assert!(
        (tau + D * w).abs() / (K * i) < 1e-8,
        "friction torque {tau}, expected {}",
        -D * w
    );
}

#[test]
fn start_up_follows_the_linear_ode() {
    let result = simulate(&compile(MOTOR));
    // L i' = V - R i - k w, J w' = k i - d w, i(0) = w(0) = 0. The characteristic
    // polynomial s^2 + (R/L + d/J) s + (R d + k^2)/(L J) has complex roots
    // -sigma +- j wd here: an underdamped start-up that overshoots.
    let sigma = (R / L + D / J) / 2.0;
    let w0_sq = (R * D + K * K) / (L * J);
    assert!(w0_sq > sigma * sigma, "these parameters give complex roots");
    let wd = (w0_sq - sigma * sigma).sqrt();
    let w_inf = K * V / (K * K + R * D);
    // w(0) = 0 and w'(0) = (k i(0) - d w(0)) / J = 0.
    let w = |t: f64| w_inf * (1.0 - (-sigma * t).exp() * ((wd * t).cos() + sigma / wd * (wd * t).sin()));
    let dw = |t: f64| w_inf * w0_sq / wd * (-sigma * t).exp() * (wd * t).sin();
    // i from the mechanical equation: i = (J w' + d w) / k.
    let i = |t: f64| (J * dw(t) + D * w(t)) / K;
    let (err, at) = max_error(&result, "rotor.w", w_inf, w);
    println!("rotor.w: max relative error {err:e} at t = {at}");
    assert!(err < 1e-6, "speed off by {err:e} of the final speed at t = {at}");
    let (err, at) = max_error(&result, "l.i", V / R, i);
    println!("l.i: max relative error {err:e} at t = {at}");
    assert!(err < 1e-6, "current off by {err:e} of V/R at t = {at}");
}
