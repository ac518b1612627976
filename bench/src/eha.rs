//! The EHA inertia-load step (examples/eha/inertia.eham): ehac, on native code and
//! on the tape interpreter (`interp`), against the same physics written by hand in
//! `eha_hand` (`hand`). All three reach IDA as 17 states with 57 Jacobian nonzeros.

use std::path::PathBuf;

use ehac_solver::{DaeSystem, Ida};

use crate::compiled::{compare_runs, compile_both, report_sizes};
use crate::measure::{evaluation_rates, keep, simulation_rounds, vm_kib, AtPoint, Report};

pub const T_FIX: f64 = 0.25;

/// The signals every run records and compares.
const OUTPUTS: [&str; 4] = ["eha.x", "eha.n", "eha.p_a", "eha.p_b"];

pub fn model_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/eha/inertia.eham")
}

pub fn library_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/eha/lib")
}

/// The model with native code, or for the tape interpreter.
pub fn compile(interpreter: bool) -> Result<ehac::Model, String> {
    let options = ehac::CompileOptions {
        libraries: vec![library_dir()],
        interpreter,
        ..Default::default()
    };
    ehac::Model::compile_file(&model_path(), &options).map_err(|e| e.render())
}

fn sim_options() -> ehac::SimOptions {
    ehac::SimOptions {
        outputs: OUTPUTS.iter().map(|s| s.to_string()).collect(),
        ..Default::default()
    }
}

/// ehac's system at the solution of an ehac run at `T_FIX`: states, algebraic
/// unknowns and discrete values from the run's outputs, relations evaluated there,
/// then made consistent by `IDACalcIC`.
pub fn ehac_fixed_state(model: &ehac::Model) -> Result<Ida<ehac::System<'_>>, String> {
    let res = model
        .simulate(&ehac::SimOptions {
            stop: Some(T_FIX),
            ..Default::default()
        })
        .map_err(|e| e.render())?;
    let compiled = model.compiled();
    let mut sys = model.system();
    let (mut y, yp) = sys.start();
    for (k, name) in compiled.column_names.iter().enumerate() {
        if let Some(v) = res.final_value(name) {
            y[k] = v;
        }
    }
    let discrete = compiled
        .discrete
        .iter()
        .map(|(name, _)| {
            res.final_value(name)
                .ok_or_else(|| format!("discrete `{name}` is not among the outputs"))
        })
        .collect::<Result<Vec<f64>, String>>()?;
    sys.set_discrete(&discrete);
    sys.set_relations(T_FIX, &y, &yp);
    let mut ida = Ida::new(
        sys,
        T_FIX,
        &y,
        &yp,
        &crate::rc::ida_options(compiled.experiment.tolerance),
    )
    .map_err(|e| e.to_string())?;
    ida.calc_ic(T_FIX + 1e-6).map_err(|e| e.to_string())?;
    Ok(ida)
}

/// Evaluation rates of the three at their fixed states, each timed in alternation
/// with `hand`: `res.ehac`, `res.hand`, `res.ratio` (ehac / hand), `res.interp`,
/// `res.ratio.interp` (interp / hand), the same for `jac`.
fn rates(model: &ehac::Model, interp: &ehac::Model, r: &mut Report) -> Result<(), String> {
    let mut ida_e = ehac_fixed_state(model)?;
    let mut ida_i = ehac_fixed_state(interp)?;
    let mut ida_h = crate::eha_hand::fixed_state(T_FIX)?;
    let (te, ye, ype) = (ida_e.t(), ida_e.y().to_vec(), ida_e.yp().to_vec());
    let (ti, yi, ypi) = (ida_i.t(), ida_i.y().to_vec(), ida_i.yp().to_vec());
    let (th, yh, yph) = (ida_h.t(), ida_h.y().to_vec(), ida_h.yp().to_vec());
    let (se, si, sh) = (ida_e.system_mut(), ida_i.system_mut(), ida_h.system_mut());
    r.set("hand.unknowns", sh.size());
    r.set("hand.states", sh.differential().iter().filter(|&&d| d).count());
    r.set("hand.nnz", sh.jacobian_sparsity().nnz());
    evaluation_rates(
        r,
        vec![
            (
                "ehac",
                AtPoint {
                    sys: se,
                    t: te,
                    y: &ye,
                    yp: &ype,
                },
            ),
            (
                "interp",
                AtPoint {
                    sys: si,
                    t: ti,
                    y: &yi,
                    yp: &ypi,
                },
            ),
        ],
        AtPoint {
            sys: sh,
            t: th,
            y: &yh,
            yp: &yph,
        },
        1e4,
        0.05,
        9,
    );
    Ok(())
}

pub fn time_child(reps: usize, r: &mut Report) -> Result<(), String> {
    let (model, interp) = compile_both(reps.max(5), compile, r)?;
    report_sizes(&model, r);
    if let Some(table) = model.compiled().pool.tables().first() {
        let (e, h, diff) = crate::eha_hand::table_timing(table)?;
        r.set("table.ehac_ns", e);
        r.set("table.hand_ns", h);
        r.set("table.difference", diff);
    }
    rates(&model, &interp, r)?;

    // Whole simulations, the three in turn; ratios to hand per round.
    let options = sim_options();
    let (res_e, res_i, h) = simulation_rounds(r, reps, &model, &interp, &options, crate::eha_hand::simulate)?;
    compare_runs(&res_e, &res_i, r);
    for (key, res) in [("ehac", &res_e), ("interp", &res_i)] {
        crate::stats_into(r, key, &res.stats);
        r.set(&format!("{key}.events"), res.events);
        r.set(&format!("{key}.rows"), res.time.len());
    }
    crate::stats_into(r, "hand", &h.stats);
    r.set("hand.events", h.events);
    r.set("hand.rows", h.rows);
    let mut text = Vec::new();
    for (name, value) in &h.finals {
        let e = res_e.final_value(name).unwrap_or(f64::NAN);
        text.push(format!("{name} ehac {e:.6e} hand {value:.6e}"));
    }
    r.set("agreement", text.join("; "));
    // Over the whole run: the largest deviation of each signal relative to its peak,
    // on rows with the same time stamp (both record the same rows).
    if res_e.time.len() == h.time.len() {
        let mut worst = Vec::new();
        for (j, (name, _)) in h.finals.iter().enumerate() {
            let Some(col) = res_e.column(name) else { continue };
            let peak = h.signals.iter().map(|s| s[j].abs()).fold(0.0, f64::max);
            let dev = col
                .iter()
                .zip(&h.signals)
                .map(|(e, s)| (e - s[j]).abs())
                .fold(0.0, f64::max);
            worst.push(format!("{name} {:.1e}", dev / peak));
        }
        r.set("trajectory_deviation", worst.join(", "));
    } else {
        r.set(
            "trajectory_deviation",
            format!("rows differ: ehac {}, hand {}", res_e.time.len(), h.time.len()),
        );
    }
    Ok(())
}

/// `eha-mem ehac|interp|hand`: one compilation (for ehac) and one simulation.
pub fn mem_child(which: &str, r: &mut Report) -> Result<(), String> {
    r.set("base_kib", vm_kib("VmHWM"));
    match which {
        "ehac" | "interp" => {
            let model = compile(which == "interp")?;
            keep(&model.simulate(&sim_options()).map_err(|e| e.render())?);
        }
        "hand" => {
            keep(&crate::eha_hand::simulate()?.finals);
        }
        other => return Err(format!("eha-mem: unknown `{other}`")),
    }
    r.set("hwm_kib", vm_kib("VmHWM"));
    Ok(())
}

/// `eval eha ehac|interp|hand`: `iters` evaluations at the fixed state.
pub fn eval_child(which: &str, kind: &str, iters: usize) -> Result<(), String> {
    match which {
        "ehac" | "interp" => {
            let model = compile(which == "interp")?;
            crate::eval_loop(&mut ehac_fixed_state(&model)?, kind, 1e4, iters);
        }
        "hand" => crate::eval_loop(&mut crate::eha_hand::fixed_state(T_FIX)?, kind, 1e4, iters),
        other => return Err(format!("eval eha: `{other}` not available")),
    }
    Ok(())
}
