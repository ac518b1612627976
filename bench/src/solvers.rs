//! The solvers' size series: the RC ladder and the translational spring–damper chain
//! of N = 10 … 100 000, each simulated by IDA and by the ODE solvers on the model's
//! ODE form (Dormand–Prince 5(4), ESDIRK and CVODE BDF, the implicit ones with the
//! ODE form's sparse Jacobian and KLU above 40 states), at the model's tolerance
//! (1e-6): time, steps and right-hand sides per solver, the ratio to IDA, and how far
//! each one's final values are from IDA's.
//!
//! ```text
//! cargo run --release -p ehac-bench -- --solvers [--sizes 10,1000]
//! ```

use ehac::{SimOptions, Solver};

use crate::measure::{median, time, Report};
use crate::{chain, rc};

/// The solvers of the series, as `--solver` spells them; IDA first, the reference.
const SOLVERS: [&str; 4] = ["ida", "dopri5", "esdirk", "cvode-bdf"];

/// A model of the series: its text and the two outputs compared (first and last stage).
fn model(kind: &str, n: usize) -> Result<(String, [String; 2]), String> {
    match kind {
        "rc" => Ok((rc::eham(n), ["c1.v".into(), format!("c{n}.v")])),
        "chain" => Ok((
            chain::eham(chain::Kind::Translational, n),
            ["m1.s".into(), format!("m{n}.s")],
        )),
        other => Err(format!("unknown series `{other}`")),
    }
}

/// `solvers-time KIND N REPS`: every solver on one compiled model, each run timed
/// `reps` times in turn (median), with its statistics and its deviation from IDA.
pub fn time_child(kind: &str, n: usize, reps: usize, r: &mut Report) -> Result<(), String> {
    let (text, outputs) = model(kind, n)?;
    let model =
        ehac::Model::compile_str("series.eham", &text, &ehac::CompileOptions::default()).map_err(|e| e.render())?;
    crate::compiled::report_sizes(&model, r);
    let mut finals: Vec<[f64; 2]> = Vec::new();
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); SOLVERS.len()];
    let mut results = vec![None; SOLVERS.len()];
    for _ in 0..reps {
        for (k, name) in SOLVERS.iter().enumerate() {
            let solver: Solver = name.parse()?;
            let options = SimOptions {
                outputs: outputs.to_vec(),
                solver: Some(solver),
                ..SimOptions::default()
            };
            let (t, result) = time(|| model.simulate(&options));
            times[k].push(t);
            results[k] = Some(result.map_err(|e| format!("{name}: {}", e.render()))?);
        }
    }
    for (k, name) in SOLVERS.iter().enumerate() {
        let result = results[k].take().ok_or("no repetitions")?;
        let last = [0, 1].map(|i| result.final_value(&outputs[i]).unwrap_or(f64::NAN));
        finals.push(last);
        r.set(&format!("{name}.time"), median(std::mem::take(&mut times[k])));
        crate::stats_into(r, name, &result.stats);
    }
    for (k, name) in SOLVERS.iter().enumerate().skip(1) {
        let deviation = (0..2).map(|i| (finals[k][i] - finals[0][i]).abs()).fold(0.0, f64::max);
        r.set(&format!("{name}.deviation"), deviation);
        r.set(&format!("{name}.ratio"), r.f(&format!("{name}.time")) / r.f("ida.time"));
    }
    Ok(())
}

/// Runs the children of every size and prints one table per model.
pub fn run(sizes: &[usize], reps: impl Fn(usize) -> usize) {
    for (kind, title) in [
        ("rc", "RC ladder (R = 1 kOhm, C = 1 uF per stage, 1 V step, 10 ms)"),
        (
            "chain",
            "spring-damper chain (1 kg, 1e4 N/m, 10 N s/m, wall at the first, 1 N 5 Hz on the last, 1 s)",
        ),
    ] {
        let mut rows = Vec::new();
        for &n in sizes {
            eprintln!("solvers: {kind} N = {n}");
            let r = crate::run_child(&["solvers-time".into(), kind.into(), n.to_string(), reps(n).to_string()]);
            rows.push((n, r));
        }
        println!();
        println!("== solvers on the {title}, tolerance 1e-6: time [ms] (ratio to IDA), steps; |dev| = largest final deviation from IDA ==");
        for (n, r) in &rows {
            crate::print_errors(&format!("N = {n}"), r);
        }
        print!("{:>7} {:>7}", "N", "states");
        for name in SOLVERS {
            print!(" {:>24}", name);
        }
        println!();
        for (n, r) in &rows {
            print!("{:>7} {:>7}", n, r.s("states"));
            for (k, name) in SOLVERS.iter().enumerate() {
                let cell = if k == 0 {
                    format!("{:.1} ({})", r.f("ida.time") * 1e3, r.s("ida.steps"))
                } else {
                    format!(
                        "{:.1} x{:.2} ({}) {:.0e}",
                        r.f(&format!("{name}.time")) * 1e3,
                        r.f(&format!("{name}.ratio")),
                        r.s(&format!("{name}.steps")),
                        r.f(&format!("{name}.deviation")),
                    )
                };
                print!(" {cell:>24}");
            }
            println!();
        }
    }
}
