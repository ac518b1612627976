//! The EHA inertia-load step (examples/eha/inertia.eham): ehac, on native code and
//! on the tape interpreter (`interp`), against the same physics written by hand in
//! `eha_hand` (`hand`). All three reach IDA as 18 states with 61 Jacobian nonzeros.

use std::path::PathBuf;

use ehac_solver::{DaeSystem, Ida};

use crate::compiled::{compare_runs, compile_both, report_sizes};
use crate::measure::{evaluation_rates, keep, simulation_rounds, vm_kib, AtPoint, Report};

pub const T_FIX: f64 = 0.25;

/// The signals every run records and compares.
const OUTPUTS: [&str; 4] = ["eha.x", "eha.n", "eha.p_a", "eha.p_b"];

/// Up to this time the hand-written run must follow ehac's to `AGREE_TOL` of each
/// signal's peak. From about 0.05 s on, the closed loop hunts about the setpoint in
/// a limit cycle whose phase the integration error sets: ehac against itself at a
/// tenfold tighter tolerance differs by 1e-4 of the peak at 0.05 s and by 3e-2 at
/// 0.1 s, and at t = 0.5 s not even the sign of the speed is determined. Past the
/// window the deviation is printed beside that reference, not checked.
pub const AGREE_UNTIL: f64 = 0.1;
pub const AGREE_TOL: f64 = 1e-4;

/// The compared signals of an ehac run, row by row.
fn signals(res: &ehac::SimResult) -> Result<Vec<[f64; 4]>, String> {
    let cols = OUTPUTS
        .iter()
        .map(|n| res.column(n).ok_or_else(|| format!("`{n}` is not among the outputs")))
        .collect::<Result<Vec<_>, String>>()?;
    Ok((0..res.time.len())
        .map(|i| [cols[0][i], cols[1][i], cols[2][i], cols[3][i]])
        .collect())
}

/// Largest deviation of each signal between two runs, relative to its peak, over
/// the time stamps both recorded up to `until`; where a run has two rows at one
/// time (before and after an event), the one after. State events, located by each
/// run's own root finding, are not shared time stamps.
fn deviations(a: (&[f64], &[[f64; 4]]), b: (&[f64], &[[f64; 4]]), peaks: &[f64], until: f64) -> Vec<f64> {
    let after = |time: &[f64]| {
        let mut last = std::collections::HashMap::new();
        for (i, t) in time.iter().enumerate() {
            last.insert(t.to_bits(), i);
        }
        last
    };
    let in_b = after(b.0);
    let mut worst = vec![0.0; peaks.len()];
    for (&bits, &i) in &after(a.0) {
        let Some(&k) = in_b.get(&bits) else { continue };
        if f64::from_bits(bits) > until {
            continue;
        }
        for (j, w) in worst.iter_mut().enumerate() {
            *w = f64::max(*w, (a.1[i][j] - b.1[k][j]).abs() / peaks[j]);
        }
    }
    worst
}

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
    // What the tolerance itself determines: ehac against ehac at a tenfold tighter one.
    let tight = model
        .simulate(&ehac::SimOptions {
            tolerance: Some(model.compiled().experiment.tolerance / 10.0),
            ..sim_options()
        })
        .map_err(|e| e.render())?;
    let (e_rows, t_rows) = (signals(&res_e)?, signals(&tight)?);
    let peaks: Vec<f64> = (0..OUTPUTS.len())
        .map(|j| h.signals.iter().map(|s| s[j].abs()).fold(0.0, f64::max))
        .collect();
    let text = |dev: &[f64]| {
        let parts: Vec<String> = OUTPUTS.iter().zip(dev).map(|(n, d)| format!("{n} {d:.1e}")).collect();
        parts.join(", ")
    };
    let hand = (&h.time[..], &h.signals[..]);
    let window = deviations((&res_e.time, &e_rows), hand, &peaks, AGREE_UNTIL);
    r.set("agreement.window", text(&window));
    r.set(
        "agreement.tolerance_window",
        text(&deviations(
            (&res_e.time, &e_rows),
            (&tight.time, &t_rows),
            &peaks,
            AGREE_UNTIL,
        )),
    );
    r.set(
        "trajectory_deviation",
        text(&deviations((&res_e.time, &e_rows), hand, &peaks, f64::INFINITY)),
    );
    r.set(
        "trajectory_deviation.tolerance",
        text(&deviations(
            (&res_e.time, &e_rows),
            (&tight.time, &t_rows),
            &peaks,
            f64::INFINITY,
        )),
    );
    if !window.iter().all(|&d| d <= AGREE_TOL) {
        r.set(
            "error.agreement",
            format!("the hand-written run leaves ehac's by more than {AGREE_TOL:.0e} of a signal's peak before t = {AGREE_UNTIL} s"),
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
