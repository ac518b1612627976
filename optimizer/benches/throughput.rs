//! Simulations per second of whole studies (Ziegler–Nichols and the paper's three
//! loops), on 1 and 2 threads, and the wall time of the paper's study on the EHA.
//!
//! ```text
//! cargo bench -p ehac-optimize                   # examples/pid_loop.toml, and the reduced EHA studies (25 x 5)
//! cargo bench -p ehac-optimize -- --full         # + the paper's study on both EHA loads (125 x 10)
//! ```
//! Output directories are temporary. Every study runs with the same seed on both
//! thread counts, so their tables must agree; the bench checks that.

use std::path::{Path, PathBuf};
use std::time::Instant;

use ehac_optimize::{run, RunOptions, Study};

fn main() {
    let full = std::env::args().any(|a| a == "--full");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = std::env::temp_dir().join(format!("ehac-optimize-bench-{}", std::process::id()));
    let pid = load_study(&root.join("examples/pid_loop.toml"));
    let eha = root.join("examples/eha");
    let mut cases: Vec<(String, Study, Vec<usize>)> = vec![("PID loop, 125 x 10".into(), pid, vec![1, 2])];
    for load in ["inertia", "spring"] {
        let reduced = load_study(&eha.join(format!("study-{load}-reduced.toml")));
        cases.push((format!("EHA {load}, 25 x 5"), reduced, vec![1, 2]));
    }
    if full {
        for load in ["inertia", "spring"] {
            let study = load_study(&eha.join(format!("study-{load}.toml")));
            cases.push((format!("EHA {load}, 125 x 10 (paper)"), study, vec![2]));
        }
    }
    println!("| study | threads | simulations | wall time [s] | simulations/s | s per simulation and thread |");
    println!("|---|---|---|---|---|---|");
    let mut paper_wall = 0.0;
    for (k, (name, study, threads)) in cases.iter().enumerate() {
        let mut tables = Vec::new();
        for &t in threads {
            let (simulations, wall, csv) = timed_run(study, t, dir.join(format!("study{k}-t{t}")));
            println!(
                "| {name} | {t} | {simulations} | {wall:.1} | {:.2} | {:.3} |",
                simulations as f64 / wall,
                wall * t as f64 / simulations as f64
            );
            if name.contains("paper") {
                paper_wall += wall;
            }
            tables.push(csv);
        }
        assert!(
            tables.windows(2).all(|w| w[0] == w[1]),
            "{name}: thread counts disagree"
        );
    }
    if full {
        println!("\nthe paper's study on both loads, 2 threads: {paper_wall:.0} s wall");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn timed_run(study: &Study, threads: usize, output: PathBuf) -> (usize, f64, String) {
    let started = Instant::now();
    let report = run(
        study,
        &RunOptions {
            threads: Some(threads),
            output: Some(output),
            ..RunOptions::default()
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    (report.simulations, started.elapsed().as_secs_f64(), report.csv())
}

fn load_study(path: &Path) -> Study {
    Study::load(path).unwrap_or_else(|e| panic!("{e}"))
}
