//! Structural parameters are folded at compile time (they can switch parts of a
//! model off), Boolean parameters are conditions, and setting a structural one
//! on a compiled model is refused.

use ehac_tests::{compile, simulate};

const SWITCHABLE: &str = r#"
model Switchable "a first-order lag whose inertia term a structural flag can remove"
  structural parameter dynamic: Boolean = true
  parameter T: Time = 0.1 s
  variable x: Real(start = 0)
equations
  (if dynamic then T else 0 s) * der(x) = 1 - x
experiment
  stop = 0.3 s, interval = 0.1 s, tolerance = 1e-8
end
"#;

#[test]
fn a_structural_flag_selects_the_equation_at_compile_time() {
    let dynamic = compile(SWITCHABLE);
    assert_eq!(dynamic.compiled().report.states.len(), 1);
    let r = simulate(&dynamic);
    let x = r.final_value("x").unwrap_or_default();
    assert!((x - (1.0 - (-3.0f64).exp())).abs() < 1e-6, "lag: {x}");
    // With the flag off the term is gone: x is algebraic, x = 1 at once.
    let algebraic = compile(&SWITCHABLE.replace("dynamic: Boolean = true", "dynamic: Boolean = false"));
    assert!(algebraic.compiled().report.states.is_empty(), "no states left");
    assert_eq!(simulate(&algebraic).final_value("x"), Some(1.0));
}

#[test]
fn setting_a_structural_parameter_says_to_compile_again() {
    let mut m = compile(SWITCHABLE);
    let err = m.set("dynamic", 0.0).err().expect("refused");
    let text = err.render();
    assert!(text.contains("structural") && text.contains("compile"), "{text}");
}

#[test]
fn boolean_parameters_are_conditions() {
    let mut m = compile(
        r#"
model Flag
  parameter on: Boolean = true
  variable y: Real
equations
  y = if on then 2 else 3
experiment
  stop = 1 s
end
"#,
    );
    assert_eq!(simulate(&m).final_value("y"), Some(2.0));
    m.set("on", 0.0).unwrap_or_else(|e| panic!("{}", e.render()));
    assert_eq!(simulate(&m).final_value("y"), Some(3.0));
}
