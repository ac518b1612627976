//! Compile once, simulate twice with different parameters: the results follow the
//! new values, and nothing is compiled again. The only test in this binary, because
//! `ehac::compilations()` counts for the whole process and tests run in parallel.

use ehac_tests::{compile, max_error, simulate};

const RC: &str = r#"
model RCStep
  source = StepVoltage(V = 5 V, startTime = 1 ms)
  r = Resistor(R = 1 kOhm)
  c = Capacitor(C = 1 uF, v.start = 0 V)
  gnd = Ground()
connections
  connect(source.p, r.p)
  connect(r.n, c.p)
  connect(c.n, source.n, gnd.p)
experiment
  stop = 10 ms, tolerance = 1e-10, interval = 10 us
end
"#;

fn charging(tau: f64) -> impl Fn(f64) -> f64 {
    move |t: f64| {
        if t < 1e-3 {
            0.0
        } else {
            5.0 * (1.0 - (-(t - 1e-3) / tau).exp())
        }
    }
}

#[test]
fn second_run_with_new_resistance_needs_no_compile() {
    let before = ehac::compilations();
    let mut model = compile(RC);

    let first = simulate(&model);
    let (err, at) = max_error(&first, "c.v", 5.0, charging(1e-3));
    assert!(err < 1e-6, "first run (tau = 1 ms) off by {err:e} at t = {at}");

    model.set("r.R", 2e3).unwrap_or_else(|e| panic!("{}", e.render()));
    assert_eq!(model.parameter("r.R"), Some(2e3));
    let second = simulate(&model);
    let (err, at) = max_error(&second, "c.v", 5.0, charging(2e-3));
    assert!(err < 1e-6, "second run (tau = 2 ms) off by {err:e} at t = {at}");
    // The runs really differ: one time constant after the step the first is at
    // 1 - 1/e, the second only at 1 - 1/sqrt(e).
    let (a, b) = (
        first.value_at("c.v", 2e-3).unwrap_or(f64::NAN),
        second.value_at("c.v", 2e-3).unwrap_or(f64::NAN),
    );
    assert!(
        (a - 5.0 * (1.0 - (-1.0_f64).exp())).abs() < 1e-6,
        "first run at 2 ms: {a}"
    );
    assert!(
        (b - 5.0 * (1.0 - (-0.5_f64).exp())).abs() < 1e-6,
        "second run at 2 ms: {b}"
    );

    // A third run with a new capacitance and a unit-checked text value.
    model
        .set_text("c.C", "500 nF")
        .unwrap_or_else(|e| panic!("{}", e.render()));
    let third = simulate(&model);
    let (err, at) = max_error(&third, "c.v", 5.0, charging(1e-3));
    assert!(
        err < 1e-6,
        "third run (2 kOhm, 500 nF: tau = 1 ms) off by {err:e} at t = {at}"
    );

    // Back to the source's values.
    model.reset();
    let fourth = simulate(&model);
    let (err, _) = max_error(&fourth, "c.v", 5.0, charging(1e-3));
    assert!(err < 1e-6, "after reset the run is off by {err:e}");

    assert_eq!(ehac::compilations() - before, 1, "set/simulate must not compile again");
}
