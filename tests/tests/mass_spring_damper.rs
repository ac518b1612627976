//! Damped mass–spring–damper free oscillation against the analytical underdamped
//! solution. The mass's start position must survive state selection (the damper's
//! length is tied to it); `state_selection.rs` has the minimal case.

use ehac_tests::{compile, max_error, simulate};

// The fixed point, the unstretched spring length and the mass length are all
// nonzero, so the equilibrium is not at 0 and a sign or offset error shows.
// Equilibrium of the center: s0 + s_rel0 + L/2 = 0.5 + 1 + 0.1 = 1.6 m.
const MSD: &str = r#"
model MSD
  mass = Mass(m = 1 kg, L = 0.2 m, s.start = 1.7 m, v.start = 0 m/s)
  spring = TranslationalSpring(c = 100 N/m, s_rel0 = 1 m)
  damper = TranslationalDamper(d = 2 N*s/m)
  fixed = TranslationalFixed(s0 = 0.5 m)
connections
  connect(fixed.flange, spring.flange_a, damper.flange_a)
  connect(spring.flange_b, damper.flange_b, mass.flange_a)
experiment
  stop = 3 s, tolerance = 1e-10, interval = 1 ms
end
"#;

#[test]
fn free_oscillation_follows_the_underdamped_solution() {
    let model = compile(MSD);
    let result = simulate(&model);
    let (m, c, d) = (1.0_f64, 100.0_f64, 2.0_f64);
    let (equilibrium, x0) = (1.6, 0.1);
    let omega = (c / m).sqrt();
    let zeta = d / (2.0 * (c * m).sqrt());
    let omega_d = omega * (1.0 - zeta * zeta).sqrt();
    let x = |t: f64| {
        (-zeta * omega * t).exp() * (x0 * (omega_d * t).cos() + zeta * omega * x0 / omega_d * (omega_d * t).sin())
    };
    let v = |t: f64| -(-zeta * omega * t).exp() * omega * omega * x0 / omega_d * (omega_d * t).sin();

    // About five periods, decaying to ~5 % of the amplitude: errors in phase and in
    // damping both accumulate over that span.
    assert!(*result.time.last().unwrap_or(&0.0) >= 3.0);
    let (err, at) = max_error(&result, "mass.s", x0, |t| equilibrium + x(t));
    println!("mass.s: max relative error {err:e} at t = {at}");
    assert!(err < 1e-5, "position off by {err:e} of the amplitude at t = {at}");
    let (err, at) = max_error(&result, "mass.v", omega * x0, v);
    println!("mass.v: max relative error {err:e} at t = {at}");
    assert!(err < 1e-5, "velocity off by {err:e} of the peak speed at t = {at}");
    // The spring sees the stretch relative to its own rest length.
    let (err, at) = max_error(&result, "spring.f", c * x0, |t| c * x(t));
    assert!(err < 1e-5, "spring force off by {err:e} at t = {at}");
    // The damper's other end is fixed: its force is d times the mass's speed.
    let (err, at) = max_error(&result, "damper.f", d * omega * x0, |t| d * v(t));
    assert!(err < 1e-5, "damper force off by {err:e} at t = {at}");
}
