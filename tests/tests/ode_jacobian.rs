//! The implicit ODE solvers with the ODE form's sparse Jacobian and KLU give the
//! runs of the dense factorization, and both follow IDA: on an RC ladder of 60
//! stages and a chain of 30 masses (60 states, above the 40 where `Auto` takes KLU).

use std::fmt::Write;

use ehac::{LinearSolverKind, SimOptions, Solver};
use ehac_tests::{compile, simulate_with};

fn ladder(n: usize) -> String {
    let mut s = format!("model Ladder\n  source = StepVoltage(V = 1 V, startTime = 0.1 ms)\n  gnd = Ground()\n");
    for k in 1..=n {
        let _ = writeln!(
            s,
            "  r{k} = Resistor(R = 1 kOhm)\n  c{k} = Capacitor(C = 1 uF, v.start = 0 V)"
        );
    }
    s.push_str("connections\n  connect(source.p, r1.p)\n  connect(source.n, gnd.p)\n");
    for k in 1..=n {
        let next = if k < n {
            format!(", r{}.p", k + 1)
        } else {
            String::new()
        };
        let _ = writeln!(s, "  connect(r{k}.n, c{k}.p{next})\n  connect(c{k}.n, gnd.p)");
    }
    s.push_str("experiment\n  stop = 10 ms, tolerance = 1e-8, interval = 0.5 ms\nend\n");
    s
}

fn chain(n: usize) -> String {
    let mut s = String::from("model Chain\n  fixed = TranslationalFixed()\n");
    for k in 1..=n {
        let _ = writeln!(
            s,
            "  m{k} = Mass(m = 1 kg)\n  sd{k} = TranslationalSpringDamper(c = 1e4 N/m, d = 10 N*s/m)"
        );
    }
    s.push_str("  source = Sine(amplitude = 1, f = 5 Hz)\n  force = ForceSource()\nconnections\n  connect(fixed.flange, sd1.flange_a)\n");
    for k in 1..=n {
        let _ = writeln!(s, "  connect(sd{k}.flange_b, m{k}.flange_a)");
        if k < n {
            let _ = writeln!(s, "  connect(m{k}.flange_b, sd{}.flange_a)", k + 1);
        }
    }
    let _ = writeln!(
        s,
        "  connect(m{n}.flange_b, force.flange)\n  connect(source.y, force.f_ref)"
    );
    s.push_str("experiment\n  stop = 0.5 s, tolerance = 1e-8, interval = 0.01 s\nend\n");
    s
}

/// Every output row of the run with `solver` and `linear_solver` within `bound` of
/// the same row of `reference`.
fn agree(text: &str, signals: &[&str], scale: f64, bound: f64) {
    let model = compile(text);
    let run = |solver: Solver, linear_solver| {
        let options = SimOptions {
            solver: Some(solver),
            linear_solver,
            outputs: signals.iter().map(|s| s.to_string()).collect(),
            ..SimOptions::default()
        };
        simulate_with(&model, &options)
    };
    let ida = run(Solver::Ida, LinearSolverKind::Auto);
    for solver in [Solver::Esdirk, "cvode-bdf".parse().expect("a solver")] {
        let dense = run(solver.clone(), LinearSolverKind::Dense);
        let klu = run(solver.clone(), LinearSolverKind::Klu);
        for signal in signals {
            let (d, k, i) = (dense.column(signal), klu.column(signal), ida.column(signal));
            let (d, k, i) = (d.expect("dense"), k.expect("klu"), i.expect("ida"));
            assert_eq!(d.len(), k.len(), "{solver}: rows");
            let sparse_vs_dense = d.iter().zip(&k).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            // The grid rows are the same times under every solver.
            let vs_ida = dense
                .time
                .iter()
                .zip(&d)
                .filter_map(|(t, v)| ida.value_at(signal, *t).map(|r| (v - r).abs()))
                .fold(0.0, f64::max);
            println!("{solver} {signal}: KLU - dense {sparse_vs_dense:e}, dense - IDA {vs_ida:e}");
            assert!(
                sparse_vs_dense <= bound * scale,
                "{solver} {signal}: KLU and dense differ by {sparse_vs_dense:e}"
            );
            assert!(vs_ida <= 10.0 * bound * scale, "{solver} {signal}: {vs_ida:e} from IDA");
            assert!(i.iter().any(|v| v.abs() > 0.01 * scale), "{signal} moves");
        }
        assert!(klu.stats.jacobian_evals > 0, "{solver}: the analytic Jacobian is used");
    }
}

#[test]
fn ladder_runs_the_same_with_klu_and_dense() {
    agree(&ladder(60), &["c1.v", "c2.v", "c5.v"], 1.0, 1e-6);
}

#[test]
fn chain_runs_the_same_with_klu_and_dense() {
    // The static deflection of the last mass under 1 N is 30 / 1e4 m.
    agree(&chain(30), &["m1.s", "m30.s"], 3e-3, 1e-5);
}
