//! Checkpoints: an interrupted study resumed (on another thread count) ends where an
//! uninterrupted one does, and resuming a finished study redoes no PSO work.

use std::path::Path;
use std::sync::atomic::Ordering;
use std::time::Duration;

use ehac_optimize::{run, RunOptions, Study};

fn study(dir: &Path) -> Study {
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
[ziegler_nichols]
ku = 3.0
tu = 2.2214
[pso]
population = 16
generations = 12
seed = 9
"#,
        model.display()
    );
    Study::parse(&dir.join("pid.toml"), text).unwrap_or_else(|e| panic!("{e}"))
}

fn csv(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("pid-results/results.csv")).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn interrupted_and_resumed_equals_uninterrupted() {
    let straight = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let s = study(straight.path());
    let full = run(
        &s,
        &RunOptions {
            threads: Some(1),
            ..RunOptions::default()
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(!full.interrupted && full.stages.len() == 4);

    let broken = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let s = study(broken.path());
    let options = RunOptions {
        threads: Some(2),
        ..RunOptions::default()
    };
    // Cancel once the second loop has checkpointed a generation.
    let checkpoint = broken.path().join("pid-results/checkpoint.toml");
    let cancel = options.cancel.clone();
    let watcher = std::thread::spawn(move || {
        for _ in 0..20_000 {
            let text = std::fs::read_to_string(&checkpoint).unwrap_or_default();
            if text.matches("[[finished]]").count() == 1 && text.contains("[current") {
                cancel.store(true, Ordering::SeqCst);
                return true;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        false
    });
    let partial = run(&s, &options).unwrap_or_else(|e| panic!("{e}"));
    assert!(watcher.join().unwrap_or(false), "the watcher never saw the second loop");
    assert!(partial.interrupted);
    let last = partial.stages.last().unwrap_or_else(|| panic!("no stages"));
    assert!(
        !last.complete && last.name == "rise time",
        "{:?}",
        partial.stages.iter().map(|s| &s.name).collect::<Vec<_>>()
    );
    // The best so far is written like a finished study's.
    assert!(csv(broken.path())
        .lines()
        .last()
        .unwrap_or_default()
        .ends_with(",interrupted"));

    options.cancel.store(false, Ordering::SeqCst);
    let resumed = run(
        &s,
        &RunOptions {
            resume: true,
            ..options
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(resumed.resumed && !resumed.interrupted);
    assert_eq!(csv(broken.path()), csv(straight.path()));
    assert!(resumed.simulations < full.simulations);
}

#[test]
fn resuming_a_finished_study_only_redraws_it() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let s = study(dir.path());
    let first = run(&s, &RunOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let table = csv(dir.path());
    let again = run(
        &s,
        &RunOptions {
            resume: true,
            ..RunOptions::default()
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    // One simulation per table row; Ziegler–Nichols was given (ku, tu), so none for it.
    assert_eq!((first.simulations, again.simulations), (4 + 3 * 16 * 12, 4));
    assert_eq!(csv(dir.path()), table);
    // A changed study refuses the checkpoint.
    let changed = Study::parse(&dir.path().join("pid.toml"), s.text.replace("seed = 9", "seed = 10"))
        .unwrap_or_else(|e| panic!("{e}"));
    let err = run(
        &changed,
        &RunOptions {
            resume: true,
            ..RunOptions::default()
        },
    )
    .err()
    .map(|e| e.to_string())
    .unwrap_or_default();
    assert!(err.contains("written for another version of the study"), "{err}");
}
