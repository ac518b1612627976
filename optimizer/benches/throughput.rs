//! Simulations per second of a whole study (Ziegler–Nichols and the paper's three
//! loops) on the PID loop of `examples/pid_loop.eham`, on 1 and 2 threads.
//!
//! `cargo bench -p ehac-optimize` (release build); the output directory is a
//! temporary one. Same seed on both thread counts: the tables must agree.

use std::path::Path;
use std::time::Instant;

use ehac_optimize::{run, RunOptions, Study};

fn main() {
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/pid_loop.eham");
    let dir = std::env::temp_dir().join(format!("ehac-optimize-bench-{}", std::process::id()));
    let text = format!(
        r#"
model = "{}"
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
population = 64
generations = 10
"#,
        model.display()
    );
    let study = match Study::parse(&dir.join("bench.toml"), text) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    };
    println!("| threads | simulations | wall time [s] | simulations/s |");
    println!("|---|---|---|---|");
    let mut tables = Vec::new();
    for threads in [1, 2] {
        let started = Instant::now();
        let report = match run(
            &study,
            &RunOptions {
                threads: Some(threads),
                output: Some(dir.join(format!("t{threads}"))),
                ..RunOptions::default()
            },
        ) {
            Ok(r) => r,
            Err(e) => panic!("{e}"),
        };
        let wall = started.elapsed().as_secs_f64();
        println!(
            "| {threads} | {} | {wall:.2} | {:.0} |",
            report.simulations,
            report.simulations as f64 / wall
        );
        tables.push(report.csv());
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(tables[0], tables[1], "1 and 2 threads disagree");
}
