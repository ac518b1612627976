//! Shared helpers for the end-to-end tests: compile inline model text, simulate,
//! and compare trajectories with analytical solutions.

pub mod sampled_pid;
pub mod validation;

use ehac::{CompileOptions, Model, SimOptions, SimResult};

/// Compiles model text (named `test.eham` in messages); panics with the rendered
/// diagnostics if it does not compile, which is what a test wants.
pub fn compile(text: &str) -> Model {
    match Model::compile_str("test.eham", text, &CompileOptions::default()) {
        Ok(m) => m,
        Err(e) => panic!("model did not compile:\n{}", e.render()),
    }
}

/// The rendered error of text that must not compile.
pub fn compile_error(text: &str) -> ehac::Error {
    match Model::compile_str("test.eham", text, &CompileOptions::default()) {
        Ok(_) => panic!("model compiled but should not have"),
        Err(e) => e,
    }
}

/// Simulates with the model's experiment settings.
pub fn simulate(model: &Model) -> SimResult {
    simulate_with(model, &SimOptions::default())
}

pub fn simulate_with(model: &Model, options: &SimOptions) -> SimResult {
    match model.simulate(options) {
        Ok(r) => r,
        Err(e) => panic!("simulation failed:\n{}", e.render()),
    }
}

/// Largest deviation of `name` from `exact(t)` over all output rows, relative to
/// `scale`, and the time where it happens.
pub fn max_error(result: &SimResult, name: &str, scale: f64, exact: impl Fn(f64) -> f64) -> (f64, f64) {
    let values = result
        .column(name)
        .unwrap_or_else(|| panic!("no output `{name}`; outputs are {:?}", result.names));
    let mut worst = (0.0, 0.0);
    for (&t, &v) in result.time.iter().zip(&values) {
        let e = (v - exact(t)).abs() / scale;
        if e > worst.0 {
            worst = (e, t);
        }
    }
    worst
}

/// A ball dropped from 1 m, restitution 0.8: its bounces have closed-form times,
/// for the event tests of every solver.
pub const BALL: &str = r#"
model BouncingBall
  parameter g: Acceleration = 9.81 m/s^2
  parameter e: Real = 0.8 "coefficient of restitution"
  variable h: Length(start = 1 m)
  variable v: Velocity(start = 0 m/s)
equations
  der(h) = v
  der(v) = -g
  when h < 0 then
    reinit(v, -e * pre(v))
  end
experiment
  stop = 3 s, tolerance = 1e-10, interval = 1 ms
end
"#;
