//! Helpers shared by the standard-library tests (`lib_*.rs`).

#![allow(dead_code)]

pub use ehac_tests::{compile, max_error, simulate};

use ehac::SimResult;

/// Compiles and simulates model text with its experiment settings.
pub fn run(text: &str) -> SimResult {
    simulate(&compile(text))
}

/// `value` of `name` at time `t` (linear interpolation; after an event at `t`).
pub fn at(result: &SimResult, name: &str, t: f64) -> f64 {
    result
        .value_at(name, t)
        .unwrap_or_else(|| panic!("no output `{name}`; outputs are {:?}", result.names))
}

/// The last value of `name`.
pub fn last(result: &SimResult, name: &str) -> f64 {
    result
        .final_value(name)
        .unwrap_or_else(|| panic!("no output `{name}`; outputs are {:?}", result.names))
}

/// Every value of `name`.
pub fn col(result: &SimResult, name: &str) -> Vec<f64> {
    result
        .column(name)
        .unwrap_or_else(|| panic!("no output `{name}`; outputs are {:?}", result.names))
}

/// Asserts `|actual - expected| <= tol * max(|expected|, floor)`.
#[track_caller]
pub fn assert_rel(what: &str, actual: f64, expected: f64, tol: f64, floor: f64) {
    let scale = expected.abs().max(floor);
    let err = (actual - expected).abs() / scale;
    assert!(
        err <= tol,
        "{what}: got {actual:e}, expected {expected:e} (relative error {err:e} > {tol:e})"
    );
}

/// Asserts that `name` follows `exact(t)` within `tol` relative to `scale` at every output row.
#[track_caller]
pub fn assert_follows(result: &SimResult, name: &str, scale: f64, tol: f64, exact: impl Fn(f64) -> f64) {
    let (err, t) = max_error(result, name, scale, exact);
    assert!(
        err <= tol,
        "`{name}` deviates by {err:e} (relative to {scale:e}) at t = {t}, more than {tol:e}"
    );
}

/// Sets a parameter for the next simulations; panics if there is no such parameter.
#[track_caller]
pub fn set(model: &mut ehac::Model, name: &str, value: f64) {
    if let Err(e) = model.set(name, value) {
        panic!("cannot set `{name}`:\n{}", e.render());
    }
}

/// The current value of a parameter; panics if there is no such parameter.
#[track_caller]
pub fn param(model: &ehac::Model, name: &str) -> f64 {
    model.parameter(name).unwrap_or_else(|| panic!("no parameter `{name}`"))
}
