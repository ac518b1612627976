//! The external-reference regression suite: each case is a model in
//! `tests/validation/<case>.eham` (user components in `tests/validation/lib`) and
//! published results in `tests/data/<case>/`. The comparison itself is
//! `ehac::compare`, the same code `ehac compare` runs.

use std::path::PathBuf;

use ehac::compare::{self, Band, Options, Point, Report, Signal, Table};
use ehac::{CompileOptions, Model, SimOptions};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Compiles and simulates a case with the experiment settings of its model,
/// recording only `outputs`.
pub fn simulate_case(case: &str, outputs: &[&str]) -> Table {
    let file = root().join("validation").join(format!("{case}.eham"));
    let options = CompileOptions {
        libraries: vec![root().join("validation").join("lib")],
        ..CompileOptions::default()
    };
    let model = Model::compile_file(&file, &options)
        .unwrap_or_else(|e| panic!("{case}: the model does not compile:\n{}", e.render()));
    let sim = SimOptions {
        outputs: outputs.iter().map(|s| s.to_string()).collect(),
        ..SimOptions::default()
    };
    let result = model
        .simulate(&sim)
        .unwrap_or_else(|e| panic!("{case}: the simulation failed:\n{}", e.render()));
    Table::from_result(&result)
}

/// A signal with the default band, `2e-3 x max |y_ref|`.
pub fn peak(name: &str) -> Signal {
    Signal::new(name, Band::Peak)
}

/// A signal compared by its variation about `offset`, for signals with a large
/// constant part.
pub fn around(name: &str, offset: f64) -> Signal {
    Signal::new(name, Band::Around(offset))
}

/// Simulates a case and compares `signals` with `tests/data/<case>/reference.csv`
/// by the band rule (2e-3); prints the report and panics with it if any signal is
/// outside its band.
pub fn check_trajectories(case: &str, signals: &[Signal]) -> Report {
    let reference =
        Table::read(&root().join("data").join(case).join("reference.csv")).unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<&str> = signals.iter().map(|s| s.result.as_str()).collect();
    let simulated = simulate_case(case, &names);
    let report = compare::compare(&simulated, &reference, signals, &Options::default());
    finish(case, report)
}

/// Simulates a case and compares its final values with published ones in the
/// Test Set format (`index,variable,t_end,value`) by `|dev| <= abs + rel |ref|`.
pub fn check_end_values(case: &str, file: &str, abs: f64, rel: f64) -> Report {
    let path = root().join("data").join(case).join(file);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("cannot read `{}`: {e}", path.display()));
    let points: Vec<Point> = text
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|line| {
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            let number = |s: &str| {
                s.parse::<f64>()
                    .unwrap_or_else(|_| panic!("{}: `{s}` in `{line}` is not a number", path.display()))
            };
            assert_eq!(
                f.len(),
                4,
                "{}: expected index,variable,t_end,value in `{line}`",
                path.display()
            );
            Point {
                name: f[1].to_string(),
                time: number(f[2]),
                value: number(f[3]),
            }
        })
        .collect();
    let names: Vec<&str> = points.iter().map(|p| p.name.as_str()).collect();
    let simulated = simulate_case(case, &names);
    let report = compare::compare_points(&simulated, &points, abs, rel);
    finish(case, report)
}

fn finish(case: &str, report: Report) -> Report {
    println!("{case}\n{report}");
    assert!(report.passed(), "{case} does not match its reference:\n{report}");
    report
}
