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

#[test]
fn a_start_value_index_reduction_cannot_use_is_a_warning() {
    // Two capacitors in parallel: only one voltage can be a state.
    let m = compile(
        r#"
model ParallelCapacitors
  src = ConstantVoltage(V = 1 V)
  r = Resistor(R = 1 kOhm)
  c1 = Capacitor(C = 1 uF, v.start = 0.5 V)
  c2 = Capacitor(C = 2 uF, v.start = 0.5 V)
  gnd = Ground()
connections
  connect(src.p, r.p)
  connect(r.n, c1.p, c2.p)
  connect(c1.n, c2.n, src.n, gnd.p)
experiment
  stop = 10 ms
end
"#,
    );
    let warnings = m.warnings();
    assert!(
        warnings.contains("W0501") && warnings.contains("is not used"),
        "{warnings}"
    );
    assert!(
        warnings.contains("test.eham:5:") || warnings.contains("test.eham:6:"),
        "points at a capacitor: {warnings}"
    );
    // The run still works, from the state's start value: v(t) = 1 - 0.5 exp(-t / (R (C1 + C2))).
    let r = simulate(&m);
    let v = r.value_at("c1.v", 3e-3).unwrap_or_default();
    assert!((v - (1.0 - 0.5 * (-1.0f64).exp())).abs() < 1e-5, "{v}");
}
