//! A study whose PSO simulations run through a [`Batch`] (as on a cluster) ends
//! exactly where the same study on threads does, and the batch sees every PSO
//! evaluation.

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use ehac::{Model, SimResult};
use ehac_optimize::{run, Batch, RunOptions, Study};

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
population = 8
generations = 4
seed = 3
"#,
        model.display()
    );
    Study::parse(&dir.join("pid.toml"), text).unwrap_or_else(|e| panic!("{e}"))
}

/// A batch that compiles the study's model from its text, as a remote worker does,
/// and runs the points one after the other.
struct Remote {
    points: AtomicUsize,
}

impl Batch for Remote {
    fn simulate(&self, study: &Study, points: &[Vec<f64>]) -> Result<Vec<Option<SimResult>>, String> {
        let text = std::fs::read_to_string(&study.model).unwrap_or_else(|e| panic!("{e}"));
        let name = study.model.display().to_string();
        let model = Model::compile_str(&name, &text, &study.compile).unwrap_or_else(|e| panic!("{e}"));
        self.points.fetch_add(points.len(), Ordering::Relaxed);
        let runs = points.iter().map(|x| {
            let mut m = model.clone();
            for (p, &v) in study.parameters.iter().zip(x) {
                m.set(&p.name, v).ok()?;
            }
            m.simulate(&study.sim).ok()
        });
        Ok(runs.collect())
    }
}

#[test]
fn batch_ends_where_threads_end() {
    let here = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let s = study(here.path());
    let threads = run(
        &s,
        &RunOptions {
            threads: Some(2),
            ..RunOptions::default()
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));

    let away = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let s = study(away.path());
    let remote = Arc::new(Remote {
        points: AtomicUsize::new(0),
    });
    let batched = run(
        &s,
        &RunOptions {
            batch: Some(remote.clone()),
            ..RunOptions::default()
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));

    // Three loops of 8 particles over 4 generations.
    assert_eq!(remote.points.load(Ordering::Relaxed), 3 * 8 * 4);
    assert_eq!(threads.stages.len(), 4);
    for (a, b) in threads.stages.iter().zip(&batched.stages) {
        assert_eq!(a.parameters, b.parameters, "{}", a.name);
        assert_eq!(a.criteria, b.criteria, "{}", a.name);
        assert_eq!(a.ln_cost, b.ln_cost, "{}", a.name);
    }
    assert_eq!(threads.simulations, batched.simulations);
}

/// A cluster that goes away: the study stops with its message instead of counting
/// every run as failed.
struct Lost;

impl Batch for Lost {
    fn simulate(&self, _: &Study, _: &[Vec<f64>]) -> Result<Vec<Option<SimResult>>, String> {
        Err("the scheduler is gone".to_string())
    }
}

#[test]
fn a_failed_batch_stops_the_study() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let s = study(dir.path());
    let options = RunOptions {
        batch: Some(Arc::new(Lost)),
        ..RunOptions::default()
    };
    let Err(e) = run(&s, &options) else {
        panic!("a study without its cluster finished");
    };
    assert!(e.to_string().contains("the scheduler is gone"), "{e}");
    assert!(dir.path().join("pid-results/checkpoint.toml").exists());
}
