//! Simulations per second of whole studies (Ziegler–Nichols and the paper's three
//! loops), on 1 and 2 threads, and the wall time of the paper's study on the EHA.
//!
//! ```text
//! cargo bench -p ehac-optimize                   # examples/pid_loop.toml, and the reduced EHA studies (25 x 5)
//! cargo bench -p ehac-optimize -- --full         # + the paper's study on both EHA loads (125 x 10)
//! cargo bench -p ehac-optimize -- --solvers      # only the reduced EHA studies on 2 threads, per solver
//! cargo bench -p ehac-optimize -- --solvers --full   # the paper's study on both loads, per solver
//! ```
//! Output directories are temporary. Every study runs with the same seed on both
//! thread counts, so their tables must agree; the bench checks that.

use std::path::{Path, PathBuf};
use std::time::Instant;

use ehac_optimize::{run, RunOptions, Study};

/// The solvers `--solvers` times the studies with, as a study's `solver` key names
/// them (IDA first, the reference).
const SOLVERS: [&str; 4] = ["ida", "dopri5", "cvode-bdf", "esdirk"];

fn main() {
    let full = std::env::args().any(|a| a == "--full");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = std::env::temp_dir().join(format!("ehac-optimize-bench-{}", std::process::id()));
    if std::env::args().any(|a| a == "--solvers") {
        per_solver(&root.join("examples/eha"), full, &dir);
        let _ = std::fs::remove_dir_all(&dir);
        return;
    }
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

/// The EHA studies (reduced, or the paper's with `full`) on 2 threads with each
/// solver at the study's tolerance: wall time, simulations, and the tuned gains'
/// final cost, so a faster solver that tunes to other gains shows it.
fn per_solver(eha: &Path, full: bool, dir: &Path) {
    println!("| study | solver | simulations | wall time [s] | simulations/s | s per simulation and thread | the last loop's best (name, gains, criteria, ln cost, evaluations, failures, status) |");
    println!("|---|---|---|---|---|---|---|");
    let mut totals = vec![0.0; SOLVERS.len()];
    for load in ["inertia", "spring"] {
        let file = if full {
            format!("study-{load}.toml")
        } else {
            format!("study-{load}-reduced.toml")
        };
        let base = load_study(&eha.join(&file));
        for (k, solver) in SOLVERS.iter().enumerate() {
            let mut study = base.clone();
            study.sim.solver = Some(solver.parse().unwrap_or_else(|e: String| panic!("{e}")));
            let (simulations, wall, csv) = timed_run(&study, 2, dir.join(format!("{load}-{solver}")));
            totals[k] += wall;
            let best = csv.lines().last().unwrap_or("").to_string();
            println!(
                "| EHA {load} ({file}) | {solver} | {simulations} | {wall:.1} | {:.2} | {:.3} | {best} |",
                simulations as f64 / wall,
                wall * 2.0 / simulations as f64
            );
        }
    }
    for (solver, total) in SOLVERS.iter().zip(totals) {
        println!("both loads with {solver}, 2 threads: {total:.0} s wall");
    }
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
