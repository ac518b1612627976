//! The EHA inertia-load step (examples/eha/inertia.eham): ehac against the same
//! physics written by hand in `eha_hand`, in two forms: the minimal rigid-body
//! model (`hand`) and ehac's own DAE with its 8 algebraic unknowns (`hand25`).

use std::path::PathBuf;

use ehac_solver::{DaeSystem, Ida};

use crate::eha_hand::Form;
use crate::measure::{keep, median, rate_pair, time, vm_kib, Report};
use crate::tapesys::TapeSystem;

pub const T_FIX: f64 = 0.25;

pub fn model_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/eha/inertia.eham")
}

pub fn library_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/eha/lib")
}

pub fn compile() -> Result<ehac::Model, String> {
    let options = ehac::CompileOptions {
        libraries: vec![library_dir()],
        ..Default::default()
    };
    ehac::Model::compile_file(&model_path(), &options).map_err(|e| e.render())
}

/// ehac's tapes at the solution of an ehac run at `T_FIX`: states, algebraic
/// unknowns and discrete values from the run's outputs, relations evaluated there,
/// then made consistent by `IDACalcIC`.
pub fn ehac_fixed_state(model: &ehac::Model) -> Result<Ida<TapeSystem<'_>>, String> {
    let res = model
        .simulate(&ehac::SimOptions {
            stop: Some(T_FIX),
            ..Default::default()
        })
        .map_err(|e| e.render())?;
    let compiled = model.compiled();
    let mut ts = TapeSystem::new(compiled, model.parameter_values());
    let (mut y, yp) = ts.start();
    for (k, name) in compiled.column_names.iter().enumerate() {
        if let Some(v) = res.final_value(name) {
            y[k] = v;
        }
    }
    for (k, (name, _)) in compiled.discrete.iter().enumerate() {
        if let Some(v) = res.final_value(name) {
            ts.d[k] = v;
            ts.pre[k] = v;
        }
    }
    ts.set_relations(T_FIX, &y, &yp);
    let mut ida = Ida::new(
        ts,
        T_FIX,
        &y,
        &yp,
        &crate::rc::ida_options(compiled.experiment.tolerance),
    )
    .map_err(|e| e.to_string())?;
    ida.calc_ic(T_FIX + 1e-6).map_err(|e| e.to_string())?;
    Ok(ida)
}

pub fn time_child(reps: usize, r: &mut Report) -> Result<(), String> {
    let mut compile_times = Vec::new();
    let mut model = None;
    for _ in 0..reps.max(5) {
        drop(model.take());
        let (t, m) = time(compile);
        compile_times.push(t);
        model = Some(m?);
    }
    let model = model.ok_or("no repetitions")?;
    r.set("compile", median(compile_times));
    let compiled = model.compiled();
    r.set("unknowns", compiled.size());
    r.set("states", compiled.differential.iter().filter(|&&d| d).count());
    r.set("nnz", compiled.jac_entries.len());
    r.set("residual_ops", compiled.residual.ops.len());
    r.set("jacobian_ops", compiled.jacobian.ops.len());
    r.set("residual_mix", crate::tapesys::op_mix(&compiled.residual));
    r.set("jacobian_mix", crate::tapesys::op_mix(&compiled.jacobian));

    if let Some(table) = compiled.pool.tables().first() {
        let (e, h, diff) = crate::eha_hand::table_timing(table)?;
        r.set("table.ehac_ns", e);
        r.set("table.hand_ns", h);
        r.set("table.difference", diff);
    }
    let mut ida_e = ehac_fixed_state(&model)?;
    let (te, ye, ype) = (ida_e.t(), ida_e.y().to_vec(), ida_e.yp().to_vec());
    let n = ye.len();
    let nnz = compiled.jac_entries.len();
    let (mut fe, mut je) = (vec![0.0; n], vec![0.0; nnz]);
    let cj = 1e4;
    let se = ida_e.system_mut();
    let mut ida_h = crate::eha_hand::fixed_state(Form::Rigid, T_FIX)?;
    let mut ida_d = crate::eha_hand::fixed_state(Form::Ehac, T_FIX)?;
    let (th, yh, yph) = (ida_h.t(), ida_h.y().to_vec(), ida_h.yp().to_vec());
    let (td, yd, ypd) = (ida_d.t(), ida_d.y().to_vec(), ida_d.yp().to_vec());
    let (sh, sd) = (ida_h.system_mut(), ida_d.system_mut());
    for (key, sys) in [("hand", &*sh), ("hand25", &*sd)] {
        r.set(&format!("{key}.unknowns"), sys.size());
        r.set(
            &format!("{key}.states"),
            sys.differential().iter().filter(|&&d| d).count(),
        );
        r.set(&format!("{key}.nnz"), sys.jacobian_sparsity().nnz());
    }
    let (mut fh, mut jh) = (vec![0.0; yh.len()], vec![0.0; sh.jacobian_sparsity().nnz()]);
    let (mut fd, mut jd) = (vec![0.0; yd.len()], vec![0.0; sd.jacobian_sparsity().nnz()]);
    let (a, b, ratio) = rate_pair(
        || {
            se.residual(te, &ye, &ype, &mut fe);
            keep(&fe);
        },
        || {
            sh.residual(th, &yh, &yph, &mut fh);
            keep(&fh);
        },
        0.05,
        9,
    );
    r.set("res.ehac", a);
    r.set("res.hand", b);
    r.set("res.ratio", ratio);
    let (a, _, ratio) = rate_pair(
        || {
            sd.residual(td, &yd, &ypd, &mut fd);
            keep(&fd);
        },
        || {
            sh.residual(th, &yh, &yph, &mut fh);
            keep(&fh);
        },
        0.05,
        9,
    );
    r.set("res.hand25", a);
    r.set("res.ratio25", ratio);
    let (a, b, ratio) = rate_pair(
        || {
            se.jacobian(te, &ye, &ype, cj, &mut je);
            keep(&je);
        },
        || {
            sh.jacobian(th, &yh, &yph, cj, &mut jh);
            keep(&jh);
        },
        0.05,
        9,
    );
    r.set("jac.ehac", a);
    r.set("jac.hand", b);
    r.set("jac.ratio", ratio);
    let (a, _, ratio) = rate_pair(
        || {
            sd.jacobian(td, &yd, &ypd, cj, &mut jd);
            keep(&jd);
        },
        || {
            sh.jacobian(th, &yh, &yph, cj, &mut jh);
            keep(&jh);
        },
        0.05,
        9,
    );
    r.set("jac.hand25", a);
    r.set("jac.ratio25", ratio);
    drop(ida_e);
    drop(ida_h);
    drop(ida_d);

    // Whole simulations, the three in turn; ratios per round.
    let options = ehac::SimOptions {
        outputs: vec!["eha.x".into(), "eha.n".into(), "eha.p_a".into(), "eha.p_b".into()],
        ..Default::default()
    };
    let (mut t_e, mut t_h, mut t_d, mut ratios, mut ratios_d) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut last_e, mut last_h, mut last_d) = (None, None, None);
    for _ in 0..reps {
        let (a, res) = time(|| model.simulate(&options));
        last_e = Some(res.map_err(|e| e.render())?);
        let (b, res) = time(|| crate::eha_hand::simulate(Form::Rigid));
        last_h = Some(res?);
        let (c, res) = time(|| crate::eha_hand::simulate(Form::Ehac));
        last_d = Some(res?);
        t_e.push(a);
        t_h.push(b);
        t_d.push(c);
        ratios.push(a / b);
        ratios_d.push(a / c);
    }
    r.set("sim.ehac", median(t_e));
    r.set("sim.hand", median(t_h));
    r.set("sim.hand25", median(t_d));
    r.set("sim.ratio", median(ratios));
    r.set("sim.ratio25", median(ratios_d));
    let (res_e, h, d) = (
        last_e.ok_or("no repetitions")?,
        last_h.ok_or("no repetitions")?,
        last_d.ok_or("no repetitions")?,
    );
    crate::stats_into(r, "ehac", &res_e.stats);
    r.set("ehac.events", res_e.events);
    r.set("ehac.rows", res_e.time.len());
    for (key, run) in [("hand", &h), ("hand25", &d)] {
        crate::stats_into(r, key, &run.stats);
        r.set(&format!("{key}.events"), run.events);
        r.set(&format!("{key}.rows"), run.rows);
    }
    let mut text = Vec::new();
    for (name, value) in &h.finals {
        let e = res_e.final_value(name).unwrap_or(f64::NAN);
        text.push(format!("{name} ehac {e:.6e} hand {value:.6e}"));
    }
    r.set("agreement", text.join("; "));
    // Over the whole run: the largest deviation of each signal relative to its peak,
    // on rows with the same time stamp (all record the same rows).
    for (key, run) in [("trajectory_deviation", &h), ("trajectory_deviation25", &d)] {
        let mut worst = Vec::new();
        if res_e.time.len() == run.time.len() {
            for (j, (name, _)) in run.finals.iter().enumerate() {
                let Some(col) = res_e.column(name) else { continue };
                let peak = run.signals.iter().map(|s| s[j].abs()).fold(0.0, f64::max);
                let dev = col
                    .iter()
                    .zip(&run.signals)
                    .map(|(e, s)| (e - s[j]).abs())
                    .fold(0.0, f64::max);
                worst.push(format!("{name} {:.1e}", dev / peak));
            }
            r.set(key, worst.join(", "));
        } else {
            r.set(
                key,
                format!("rows differ: ehac {}, hand {}", res_e.time.len(), run.time.len()),
            );
        }
    }
    Ok(())
}

pub fn mem_child(which: &str, r: &mut Report) -> Result<(), String> {
    r.set("base_kib", vm_kib("VmHWM"));
    match which {
        "ehac" => {
            let model = compile()?;
            let res = model.simulate(&ehac::SimOptions {
                outputs: vec!["eha.x".into(), "eha.n".into(), "eha.p_a".into(), "eha.p_b".into()],
                ..Default::default()
            });
            keep(&res.map_err(|e| e.render())?);
        }
        "hand" => {
            keep(&crate::eha_hand::simulate(Form::Rigid)?.finals);
        }
        "hand25" => {
            keep(&crate::eha_hand::simulate(Form::Ehac)?.finals);
        }
        other => return Err(format!("eha-mem: unknown `{other}`")),
    }
    r.set("hwm_kib", vm_kib("VmHWM"));
    Ok(())
}

pub fn eval_child(which: &str, kind: &str, iters: usize, _r: &mut Report) -> Result<(), String> {
    fn run<S: DaeSystem>(ida: &mut Ida<S>, kind: &str, iters: usize) {
        let (t, y, yp) = (ida.t(), ida.y().to_vec(), ida.yp().to_vec());
        let sys = ida.system_mut();
        let mut f = vec![0.0; y.len()];
        let mut j = vec![0.0; sys.jacobian_sparsity().nnz()];
        for _ in 0..iters {
            if kind == "jac" {
                sys.jacobian(t, &y, &yp, 1e4, &mut j);
                keep(&j);
            } else {
                sys.residual(t, &y, &yp, &mut f);
                keep(&f);
            }
        }
    }
    match which {
        "ehac" => {
            let model = compile()?;
            let mut ida = ehac_fixed_state(&model)?;
            run(&mut ida, kind, iters);
        }
        "hand" => {
            let mut ida = crate::eha_hand::fixed_state(Form::Rigid, T_FIX)?;
            run(&mut ida, kind, iters);
        }
        "hand25" => {
            let mut ida = crate::eha_hand::fixed_state(Form::Ehac, T_FIX)?;
            run(&mut ida, kind, iters);
        }
        other => return Err(format!("eval eha: `{other}` not available")),
    }
    Ok(())
}
