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
    same_runs(path, &compile(false), &compile(true), options);
}

fn same_runs(path: &Path, native: &Model, interpreted: &Model, options: &SimOptions) {
    assert!(native.is_native(), "this host should generate native code");
    assert!(!interpreted.is_native());
    let run = |m: &Model| m.simulate(options).unwrap_or_else(|e| panic!("{}", e.render()));
    let (a, b) = (run(native), run(interpreted));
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

#[test]
fn a_ladder_of_identical_stages_runs_as_a_loop_and_the_same_as_interpreted() {
    // 1 500 RC stages: the residual repeats one pattern per stage, which the
    // native code runs as a loop; the ends of the ladder are straight-line code.
    let n = 1500;
    let mut text = String::from("model Ladder\n  source = ConstantVoltage(V = 1 V)\n  gnd = Ground()\n");
    for k in 1..=n {
        text += &format!(
            "  r{k} = Resistor(R = {} Ohm)\n  c{k} = Capacitor(C = 1 uF)\n",
            100 + k % 7
        );
    }
    text += "connections\n  connect(source.p, r1.p)\n  connect(source.n, gnd.p)\n";
    for k in 1..=n {
        let next = if k < n {
            format!(", r{}.p", k + 1)
        } else {
            String::new()
        };
        text += &format!("  connect(r{k}.n, c{k}.p{next})\n  connect(c{k}.n, gnd.p)\n");
    }
    text += "experiment\n  stop = 2 ms, interval = 0.1 ms\nend\n";
    let compile = |interpreter| {
        let options = CompileOptions {
            interpreter,
            ..CompileOptions::default()
        };
        Model::compile_str("ladder.eham", &text, &options).unwrap_or_else(|e| panic!("{}", e.render()))
    };
    let native = compile(false);
    let residual = ehac_jit::NativeTape::compile(&native.compiled().residual).expect("a Cranelift backend");
    assert_eq!(residual.loops(), 1, "the stages' residual rows run as one loop");
    same_runs(
        Path::new("ladder.eham"),
        &native,
        &compile(true),
        &SimOptions::default(),
    );
}
