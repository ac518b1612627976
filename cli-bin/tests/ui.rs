//! UI tests, as rustc keeps them: each bad input in `tests/ui/` beside the exact
//! text `ehac` must print for it. `NAME.eham` is checked (`ehac check NAME.eham`)
//! unless `NAME.args` gives the command line (`{}` stands for `NAME.eham`); the
//! expected standard error is `NAME.stderr`, and the exit status must be non-zero.
//! Files the cases read besides (a valid model, parameter files, CSVs) are in
//! `tests/ui/data/`. `EHAC_BLESS=1 cargo test --release -p ehac-cli --test ui`
//! rewrites the `.stderr` files from what `ehac` prints now; review the diff.

use std::path::{Path, PathBuf};
use std::process::Command;

fn corpus() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/ui")
}

/// The test names: stems of the `.eham` and `.args` files, sorted, once each.
fn cases(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == "eham" || e == "args"))
        .filter_map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .collect();
    names.sort();
    names.dedup();
    names
}

fn arguments(dir: &Path, name: &str) -> Vec<String> {
    let file = format!("{name}.eham");
    match std::fs::read_to_string(dir.join(format!("{name}.args"))) {
        Ok(line) => line.split_whitespace().map(|a| a.replace("{}", &file)).collect(),
        Err(_) => vec!["check".into(), file],
    }
}

#[test]
fn every_bad_input_prints_its_expected_diagnostic() {
    let dir = corpus();
    let bless = std::env::var_os("EHAC_BLESS").is_some();
    let mut failures = Vec::new();
    let names = cases(&dir);
    assert!(names.len() >= 30, "the corpus has only {} cases", names.len());
    for name in &names {
        let args = arguments(&dir, name);
        let out = Command::new(env!("CARGO_BIN_EXE_ehac"))
            .args(&args)
            .current_dir(&dir)
            .env_remove("EHAC_LIBRARY_PATH")
            .env_remove("EHAC_MAX_INPUT_BYTES")
            .env_remove("EHAC_MAX_INSTANCES")
            .env_remove("EHAC_MAX_VALUES")
            .env_remove("EHAC_MAX_TICKS")
            .output()
            .unwrap_or_else(|e| panic!("cannot run ehac: {e}"));
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        let expected_path = dir.join(format!("{name}.stderr"));
        if bless {
            std::fs::write(&expected_path, &stderr).unwrap_or_else(|e| panic!("cannot write {name}.stderr: {e}"));
        }
        let expected = std::fs::read_to_string(&expected_path).unwrap_or_default();
        if out.status.success() || out.status.code().is_none() {
            failures.push(format!("{name}: `ehac {}` ended with {}", args.join(" "), out.status));
        }
        if stderr.contains("panicked") {
            failures.push(format!("{name}: panicked:\n{stderr}"));
        }
        if stderr != expected {
            failures.push(format!(
                "{name}: `ehac {}` printed\n{stderr}\n--- instead of ---\n{expected}",
                args.join(" ")
            ));
        }
    }
    // Files the run leaves behind (a result of a refused run, a temporary file).
    let mut stray: Vec<String> = std::fs::read_dir(&dir)
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != "data" && !(n.ends_with(".eham") || n.ends_with(".args") || n.ends_with(".stderr")))
        .collect();
    stray.sort();
    assert!(stray.is_empty(), "refused runs left files behind: {stray:?}");
    assert!(
        failures.is_empty(),
        "{} of {} UI tests failed (EHAC_BLESS=1 updates them):\n\n{}",
        failures.len(),
        names.len(),
        failures.join("\n\n")
    );
}
