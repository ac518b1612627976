//! RC step response against the analytical solution.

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

#[test]
fn rc_step_follows_the_exponential() {
    let result = simulate(&compile(RC));
    let tau = 1e-3;
    let exact = |t: f64| {
        if t < 1e-3 {
            0.0
        } else {
            5.0 * (1.0 - (-(t - 1e-3) / tau).exp())
        }
    };
    let (err, at) = max_error(&result, "c.v", 5.0, exact);
    assert!(err < 1e-6, "capacitor voltage off by {err:e} (relative) at t = {at}");
    // The current jumps to V/R at the step: both sides of the event are recorded.
    let i = result.column("r.i").unwrap_or_default();
    let k = result
        .time
        .iter()
        .position(|&t| t == 1e-3)
        .expect("an output row at the step");
    assert_eq!(i[k], 0.0);
    assert!((i[k + 1] - 5e-3).abs() < 1e-9, "current after the step is {}", i[k + 1]);
    assert_eq!(result.events, 1);
}
