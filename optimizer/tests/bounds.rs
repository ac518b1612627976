//! A user bound (part of f3) on a user-defined extreme steers a loop: the derivative
//! kick of the Ziegler–Nichols set exceeds `max |u|`, the loop's result does not,
//! even at a slightly worse ITSE.

use std::path::Path;

use ehac_optimize::{run, RunOptions, Study};

#[test]
fn a_bound_on_max_abs_u_is_respected() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/pid_loop.eham");
    let text = format!(
        r#"
model = "{}"
stop = 20.0
[step]
time = 1.0
to = 1.0
[signals]
output = "y"
control = "u"
[[parameter]]
name = "Kp"
role = "kp"
[[parameter]]
name = "Ki"
role = "ki"
[[parameter]]
name = "Kd"
role = "kd"
[criteria]
extreme = [{{ name = "umax", signal = "u", stat = "max_abs" }}]
[[bound]]
criterion = "umax"
max = 8.0
alpha = 1000.0
[ziegler_nichols]
ku = 3.0
tu = 2.2214
[pso]
population = 20
generations = 6
[[loop]]
name = "ITSE with max |u| <= 8"
main = "itse"
secondary = {{}}
"#,
        model.display()
    );
    let study = Study::parse(&dir.path().join("bounded.toml"), text).unwrap_or_else(|e| panic!("{e}"));
    let report = run(&study, &RunOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let umax = report
        .criteria_names
        .iter()
        .position(|n| n == "umax")
        .unwrap_or_else(|| panic!("no umax column"));
    let (start, result) = (&report.stages[0], &report.stages[1]);
    // Kp + Kd/Tf: the proportional and derivative kick at the step.
    assert!(
        (start.criteria[umax] - (1.8 + 0.075 * 3.0 * 2.2214 / 0.05)).abs() < 1e-6,
        "{}",
        start.criteria[umax]
    );
    assert!(
        result.criteria[umax] <= 8.0,
        "max |u| = {} with {:?}",
        result.criteria[umax],
        result.parameters
    );
    // The start's own cost is the bound's penalty alone: α (u - max)/max.
    let penalty = 1000.0 * (start.criteria[umax] - 8.0) / 8.0;
    assert!(
        result.ln_cost.is_some_and(|c| c < penalty),
        "ln F {:?} vs the start's {penalty}",
        result.ln_cost
    );
}
