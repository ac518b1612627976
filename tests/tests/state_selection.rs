//! State selection keeps the variables the user gave start values as states, so
//! those start values are honoured (found with the translational oscillator case
//! of the validation suite).

use ehac_tests::{compile, simulate};

// The mass position and the damper length are tied by `damper.s_rel = 1 m -
// (mass.s + L/2)`, so index reduction must make one of the two derivatives a dummy.
// Only mass.s has a start value: it has to stay the state. A greedy matching used
// to make der(mass.s) the dummy, started the damper length at its default 0 and
// the mass at +0.5 m instead of -0.5 m, without a word.
const MASS_DAMPER: &str = r#"
model MassDamper
  mass = Mass(m = 1 kg, L = 1 m, s.start = -0.5 m, v.start = 1 m/s)
  damper = TranslationalDamper(d = 1 N*s/m)
  fixed = TranslationalFixed(s0 = 1 m)
connections
  connect(mass.flange_b, damper.flange_a)
  connect(damper.flange_b, fixed.flange)
experiment
  stop = 1 s, tolerance = 1e-8
end
"#;

#[test]
fn a_start_value_on_a_constrained_position_is_kept() {
    let result = simulate(&compile(MASS_DAMPER));
    let s0 = result.column("mass.s").expect("output mass.s")[0];
    let d0 = result.column("damper.s_rel").expect("output damper.s_rel")[0];
    assert!(
        (s0 + 0.5).abs() < 1e-9,
        "mass.s starts at {s0}, not at its start value -0.5"
    );
    assert!(
        (d0 - 1.0).abs() < 1e-9,
        "damper.s_rel starts at {d0}, not at 1 - (s + L/2) = 1"
    );
    // m v' = -d v: v = exp(-t), s = -0.5 + 1 - exp(-t).
    let s1 = result.final_value("mass.s").expect("output mass.s");
    assert!((s1 - (0.5 - (-1.0f64).exp())).abs() < 1e-6, "mass.s(1) = {s1}");
}
