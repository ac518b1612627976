//! Parameters through the API: derived parameters follow what they are computed
//! from or can be set themselves; unknown and structural parameters are refused
//! with a clear error.

use ehac_tests::{compile, max_error, simulate};

// `tau` is derived from R0 and C; `r.R` is derived from R0 by a modifier.
const DERIVED: &str = r#"
model Derived
  parameter R0: Resistance = 1 kOhm
  parameter C: Capacitance = 1 uF
  parameter tau: Time = R0 * C
  structural parameter n: Integer = 3
  variable x: Real(start = 1)
  source = ConstantVoltage(V = 1 V)
  r = Resistor(R = R0)
  gnd = Ground()
equations
  der(x) = -x / tau
connections
  connect(source.p, r.p)
  connect(source.n, r.n, gnd.p)
experiment
  stop = 5 ms, tolerance = 1e-10, interval = 10 us
end
"#;

fn decay(tau: f64) -> impl Fn(f64) -> f64 {
    move |t: f64| (-t / tau).exp()
}

#[test]
fn derived_parameters_follow_their_inputs() {
    let mut model = compile(DERIVED);
    assert_eq!(model.parameter("tau"), Some(1e-3));
    let (err, at) = max_error(&simulate(&model), "x", 1.0, decay(1e-3));
    assert!(err < 1e-6, "default run off by {err:e} at t = {at}");

    model.set("R0", 2e3).unwrap_or_else(|e| panic!("{}", e.render()));
    assert_eq!(model.parameter("tau"), Some(2e-3), "tau = R0 C is recomputed");
    assert_eq!(model.parameter("r.R"), Some(2e3), "the modifier r.R = R0 is recomputed");
    let result = simulate(&model);
    let (err, at) = max_error(&result, "x", 1.0, decay(2e-3));
    assert!(err < 1e-6, "run with R0 = 2 kOhm off by {err:e} at t = {at}");
    // The resistor sees the new value too: i = 1 V / 2 kOhm.
    let (err, _) = max_error(&result, "r.i", 1.0, |_| 0.5e-3);
    assert!(err < 1e-12, "resistor current off by {err:e}");
}

#[test]
fn a_derived_parameter_can_be_set_directly() {
    let mut model = compile(DERIVED);
    model.set("tau", 0.5e-3).unwrap_or_else(|e| panic!("{}", e.render()));
    assert_eq!(model.parameter("tau"), Some(0.5e-3));
    let (err, at) = max_error(&simulate(&model), "x", 1.0, decay(0.5e-3));
    assert!(err < 1e-6, "run with tau = 0.5 ms off by {err:e} at t = {at}");
    // Setting R0 afterwards does not undo the explicit value.
    model.set("R0", 4e3).unwrap_or_else(|e| panic!("{}", e.render()));
    assert_eq!(model.parameter("tau"), Some(0.5e-3));
    assert_eq!(model.parameter("r.R"), Some(4e3));
}

#[test]
fn unknown_parameter_is_an_error_naming_it() {
    let mut model = compile(DERIVED);
    let err = model.set("r.X", 1.0).expect_err("r.X does not exist");
    assert_eq!(err.codes(), ["E0602"]);
    let text = err.render();
    assert!(text.contains("`r.X`"), "{text}");
    // A name that only differs in its instance gets a suggestion.
    let err = model.set("q.R", 1.0).expect_err("q.R does not exist");
    assert!(err.render().contains("r.R"), "{}", err.render());
    // So does a typo in the last part.
    let err = model.set("r.Q", 1.0).expect_err("r.Q does not exist");
    assert!(err.render().contains("did you mean `r.R`?"), "{}", err.render());
    // The model is unchanged.
    assert_eq!(model.parameter("r.R"), Some(1e3));
}

#[test]
fn structural_parameter_is_refused_and_says_to_compile_again() {
    let mut model = compile(DERIVED);
    let err = model.set("n", 4.0).expect_err("n is structural");
    assert_eq!(err.codes(), ["E0603"]);
    let text = err.render();
    assert!(text.contains("structural") && text.contains("compile"), "{text}");
    // It points at the declaration in the model text.
    assert!(text.contains("test.eham:6:"), "{text}");
    assert!(text.contains('^'), "{text}");
    assert_eq!(model.parameter("n"), Some(3.0));
}

#[test]
fn text_values_are_unit_checked() {
    let mut model = compile(DERIVED);
    model.set_text("C", "2 uF").unwrap_or_else(|e| panic!("{}", e.render()));
    assert_eq!(model.parameter("C"), Some(2e-6));
    assert!((model.parameter("tau").unwrap_or(f64::NAN) - 2e-3).abs() < 1e-18);
    let err = model.set_text("C", "2 V").expect_err("a voltage is not a capacitance");
    assert_eq!(err.codes(), ["E0604"]);
    let err = model.set_text("C", "two").expect_err("not a number");
    assert_eq!(err.codes(), ["E0604"]);
    assert_eq!(model.parameter("C"), Some(2e-6), "a refused value changes nothing");
}
