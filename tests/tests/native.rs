//! Native code and the tape interpreter compute the same bits, so a whole run is
//! the same either way: every output column of every row, and the solver's
//! statistics. Checked on models that exercise tables, events, clocks, noise and
//! index reduction.

use std::path::{Path, PathBuf};

use ehac::{CompileOptions, Model, SimOptions};

fn examples() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples")
}

fn both(path: &Path, options: &SimOptions) {
    let compile = |interpreter| {
        let options = CompileOptions {
            interpreter,
            ..CompileOptions::default()
        };
        Model::compile_file(path, &options).unwrap_or_else(|e| panic!("{}", e.render()))
    };
    let (native, interpreted) = (compile(false), compile(true));
    assert!(native.is_native(), "this host should generate native code");
    assert!(!interpreted.is_native());
    let run = |m: &Model| m.simulate(options).unwrap_or_else(|e| panic!("{}", e.render()));
    let (a, b) = (run(&native), run(&interpreted));
    assert_eq!(a.names, b.names);
    assert_eq!(a.time, b.time, "{}: output times differ", path.display());
    for (j, name) in a.names.iter().enumerate() {
        for (k, (ra, rb)) in a.rows.iter().zip(&b.rows).enumerate() {
            assert!(
                ra[j].to_bits() == rb[j].to_bits(),
                "{}: `{name}` at t = {}: native {:e}, interpreter {:e}",
                path.display(),
                a.time[k],
                ra[j],
                rb[j]
            );
        }
    }
    assert_eq!(a.stats.steps, b.stats.steps);
    assert_eq!(a.stats.residual_evals, b.stats.residual_evals);
    assert_eq!(a.events, b.events);
}

#[test]
fn the_eha_runs_the_same_natively_and_interpreted() {
    // Pump map (2-D Akima table), 2 kHz clocks, noise, line regime events, and
    // the index-reduced piston and load.
    both(
        &examples().join("eha/inertia.eham"),
        &SimOptions {
            stop: Some(0.1),
            ..SimOptions::default()
        },
    );
}

#[test]
fn the_pid_loop_runs_the_same_natively_and_interpreted() {
    both(&examples().join("pid_loop.eham"), &SimOptions::default());
}
