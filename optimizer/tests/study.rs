//! End to end: Ziegler–Nichols and the paper's three loops on a PID loop written in
//! .eham, compiled once for the whole study.

use std::path::Path;

use ehac_optimize::{run, RunOptions, Study};

const STUDY: &str = r#"
model = "MODEL"
stop = 20.0

[step]
time = 1.0
to = 1.0

[signals]
output = "y"
setpoint = "r"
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

[pso]
population = 40
generations = 10
seed = 3
"#;

fn criterion(report: &ehac_optimize::Report, stage: usize, name: &str) -> f64 {
    let k = report
        .criteria_names
        .iter()
        .position(|n| n == name)
        .unwrap_or_else(|| panic!("no criterion {name}"));
    report.stages[stage].criteria[k]
}

#[test]
fn ziegler_nichols_and_three_loops_compile_once() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/pid_loop.eham");
    let path = dir.path().join("pid.toml");
    let text = STUDY.replace("MODEL", &model.display().to_string());
    let study = Study::parse(&path, text).unwrap_or_else(|e| panic!("{e}"));
    let compiled_before = ehac::compilations();
    let report = run(&study, &RunOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        ehac::compilations() - compiled_before,
        1,
        "the study compiles its model exactly once"
    );
    println!("{}", report.markdown());
    println!("{} simulations in {:.2} s", report.simulations, report.seconds);

    // The loop's ultimate gain is 3, its period π/√2 s.
    let u = report
        .ultimate
        .clone()
        .unwrap_or_else(|| panic!("no Ziegler–Nichols result"));
    assert!((u.ku - 3.0).abs() < 0.03, "Ku = {}", u.ku);
    assert!(
        (u.tu - std::f64::consts::PI / 2f64.sqrt()).abs() < 0.01,
        "Tu = {}",
        u.tu
    );
    let zn = &report.stages[0].parameters;
    assert!(
        (zn[0] - 0.6 * u.ku).abs() < 1e-12
            && (zn[1] - 1.2 * u.ku / u.tu).abs() < 1e-12
            && (zn[2] - 0.075 * u.ku * u.tu).abs() < 1e-12
    );

    let names: Vec<&str> = report.stages.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["Ziegler–Nichols", "characterization", "rise time", "overshoot"]);
    assert!(report.stages.iter().all(|s| s.complete && s.stable));
    assert!(report.stages[1..].iter().all(|s| s.evaluations == 400));
    let itse = |k| criterion(&report, k, "itse");
    assert!(
        itse(1) < itse(0),
        "characterization ITSE {} vs Ziegler–Nichols {}",
        itse(1),
        itse(0)
    );
    let rise = |k| criterion(&report, k, "rise_time");
    assert!(
        rise(2) < rise(1),
        "rise-time loop {} vs characterization {}",
        rise(2),
        rise(1)
    );
    let overshoot = |k| criterion(&report, k, "overshoot");
    assert!(
        overshoot(3) < overshoot(2),
        "overshoot loop {} vs rise-time loop {}",
        overshoot(3),
        overshoot(2)
    );

    for file in ["results.csv", "results.md", "step-responses.svg", "checkpoint.toml"] {
        assert!(
            dir.path().join("pid-results").join(file).is_file(),
            "{file} was not written"
        );
    }
    let csv = std::fs::read_to_string(dir.path().join("pid-results/results.csv")).unwrap_or_default();
    assert_eq!(csv.lines().count(), 5);
    assert!(
        csv.starts_with(
            "stage,Kp,Ki,Kd,itse,rise_time,settling_time,overshoot,noise,ln_cost,evaluations,failed,status\n"
        ),
        "{csv}"
    );
}
