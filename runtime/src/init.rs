//! Consistent initial values: start values fix the states, IDA's `IDACalcIC`
//! completes algebraic variables and derivatives; with initial equations, a damped
//! Newton iteration solves the DAE, the initial equations and the remaining start
//! values together for `y` and the states' `y'`.

use nalgebra::{DMatrix, DVector};

use ehac_dsl::Diagnostic;
use ehac_solver::Ida;

use crate::params;
use crate::sim::{resolution, solver_error, System};

/// Start values (0 where none is given) and zero derivatives; relations evaluated
/// there (`span` is the run's length).
pub fn initial_guess(sys: &mut System, t0: f64, span: f64) -> Result<(Vec<f64>, Vec<f64>), Diagnostic> {
    let model = sys.model;
    let y: Vec<f64> = model
        .start
        .iter()
        .map(|(s, _)| s.map_or(0.0, |e| params::eval(model, e, &sys.state.p)))
        .collect();
    let yp = vec![0.0; y.len()];
    if let Some(k) = y.iter().position(|v| !v.is_finite()) {
        return Err(Diagnostic::error(
            "E0706",
            format!("the start value of `{}` is not a finite number", model.column_names[k]),
        )
        .with_help("check the parameters it is computed from"));
    }
    let none = vec![false; model.relations.len()];
    sys.state.relations = sys.evaluate_relations(t0, &y, &yp);
    sys.state.relations = sys.relations_after(t0, &y, &yp, &none, resolution(span));
    Ok((y, yp))
}

/// Makes the solver's current point consistent at `t0`, re-evaluating relations
/// until they agree with the values found: a relation at its zero takes the side
/// the consistent solution moves into, which may change that solution in turn.
/// Depends on the run's `span`, never on the output times.
pub fn consistent(ida: &mut Ida<System>, t0: f64, span: f64) -> Result<(), Diagnostic> {
    let model = ida.system().model;
    let none = vec![false; model.relations.len()];
    for _ in 0..5 {
        if model.initial.outputs.is_empty() && model.start.iter().all(|(_, fixed)| *fixed != Some(false)) {
            ida.calc_ic(t0 + resolution(span)).map_err(|e| solver_error(model, e))?;
        } else {
            newton(ida, t0)?;
        }
        let (y, yp) = (ida.y().to_vec(), ida.yp().to_vec());
        let sys = ida.system_mut();
        let now = sys.relations_after(t0, &y, &yp, &none, resolution(span));
        if now == sys.state.relations {
            return algebraic_derivatives(ida, t0, span);
        }
        sys.state.relations = now;
    }
    Err(Diagnostic::error(
        "E0705",
        "relations keep switching during initialization",
    ))
}

/// Re-initializes after an event at `t`: states keep their values, algebraic
/// variables and derivatives are recomputed.
pub fn after_event(ida: &mut Ida<System>, t: f64, span: f64) -> Result<(), Diagnostic> {
    let model = ida.system().model;
    let (y, yp) = (ida.y().to_vec(), ida.yp().to_vec());
    ida.reinit(t, &y, &yp).map_err(|e| solver_error(model, e))?;
    let dt = resolution(span);
    let step = dt.min(1e-3 * dt.max(t.abs()).max(1e-9)).max(1e-12);
    ida.calc_ic(t + step).map_err(|e| solver_error(model, e))?;
    algebraic_derivatives(ida, t, span)
}

/// `IDACalcIC` leaves the derivatives of algebraic variables at their guess, which
/// IDA's predictor then trusts: the first step's error test on algebraic variables
/// fails for any step size when they move. They are found here by a forward
/// difference: a second consistent point a tiny `delta` later, states advanced
/// along their derivatives. The result is handed to IDA as the restart point.
fn algebraic_derivatives(ida: &mut Ida<System>, t: f64, span: f64) -> Result<(), Diagnostic> {
    let model = ida.system().model;
    if model.differential.iter().all(|&d| d) {
        return Ok(());
    }
    let (y, yp) = (ida.y().to_vec(), ida.yp().to_vec());
    let dt = resolution(span);
    let delta = (1e-7 * dt.max(1e-9)).max(1e-10 * t.abs());
    let ahead: Vec<f64> = y
        .iter()
        .zip(&yp)
        .zip(&model.differential)
        .map(|((v, d), &diff)| if diff { v + delta * d } else { *v })
        .collect();
    ida.reinit(t + delta, &ahead, &yp).map_err(|e| solver_error(model, e))?;
    let moved = ida.calc_ic(t + delta + dt.min(1e-3)).map(|()| ida.y().to_vec());
    let mut yp = yp;
    if let Ok(later) = moved {
        for (k, &diff) in model.differential.iter().enumerate() {
            if !diff {
                yp[k] = (later[k] - y[k]) / delta;
            }
        }
    }
    ida.reinit(t, &y, &yp).map_err(|e| solver_error(model, e))
}

/// Which states keep their start value when initial equations determine the rest:
/// `fixed = true` first, then those with a start value, then the others.
fn fixed_states(sys: &System) -> Result<Vec<usize>, Diagnostic> {
    let model = sys.model;
    let states: Vec<usize> = (0..model.size()).filter(|&c| model.differential[c]).collect();
    let initial = model.initial.outputs.len();
    let Some(needed) = states.len().checked_sub(initial) else {
        let span = model.initial_spans[0];
        return Err(Diagnostic::error(
            "E0707",
            format!(
                "initialization is over-determined: {initial} initial equations for {} states",
                states.len()
            ),
        )
        .at(span, "initial equations start here"));
    };
    let rank = |c: usize| match model.start[c] {
        (_, Some(true)) => 0,
        (Some(_), None) => 1,
        (None, None) => 2,
        (_, Some(false)) => 3,
    };
    let mut ordered = states.clone();
    ordered.sort_by_key(|&c| rank(c));
    let forced = ordered.iter().filter(|&&c| rank(c) == 0).count();
    if forced > needed {
        return Err(Diagnostic::error(
            "E0707",
            format!("initialization is over-determined: {forced} states have `fixed = true` and {initial} initial equations, for {} states", states.len()),
        ));
    }
    let chosen: Vec<usize> = ordered.into_iter().take(needed).collect();
    if let Some(&c) = chosen.iter().find(|&&c| rank(c) == 3) {
        return Err(Diagnostic::error(
            "E0707",
            format!(
                "initialization is under-determined: `{}` has `fixed = false` but no initial equation determines it",
                model.column_names[c]
            ),
        ));
    }
    Ok(chosen)
}

/// Damped Newton on `F(t0, y, y') = 0`, the initial equations and the fixed start
/// values, for `y` and the states' `y'`.
fn newton(ida: &mut Ida<System>, t0: f64) -> Result<(), Diagnostic> {
    let model = ida.system().model;
    let n = model.size();
    let states: Vec<usize> = (0..n).filter(|&c| model.differential[c]).collect();
    let mut yp_slot = vec![usize::MAX; n];
    for (i, &c) in states.iter().enumerate() {
        yp_slot[c] = n + i;
    }
    let fixed = fixed_states(ida.system())?;
    let p = ida.system().state.p.clone();
    let targets: Vec<f64> = fixed
        .iter()
        .map(|&c| model.start[c].0.map_or(0.0, |e| params::eval(model, e, &p)))
        .collect();
    let unknowns = n + states.len();
    let (mut y, mut yp) = (ida.y().to_vec(), ida.yp().to_vec());
    let mut init_regs = model.initial.scratch();
    // Both Jacobian tapes run in the interpreter: their registers hold the parts.
    let mut jac_regs = model.jacobian.scratch();
    let mut init_jac_regs = model.initial_jac_tape.scratch();
    let mut f = vec![0.0; n];
    let mut g = vec![0.0; model.initial.outputs.len()];
    let residual = |ida: &mut Ida<System>,
                    y: &[f64],
                    yp: &[f64],
                    f: &mut [f64],
                    g: &mut [f64],
                    regs: &mut [f64]|
     -> DVector<f64> {
        let sys = ida.system_mut();
        ehac_solver::DaeSystem::residual(sys, t0, y, yp, f);
        let inp = sys.inputs(t0, y, yp);
        model.initial.eval(&inp, regs, g);
        let fixes = fixed.iter().zip(&targets).map(|(&c, &s)| y[c] - s);
        DVector::from_iterator(unknowns, f.iter().copied().chain(g.iter().copied()).chain(fixes))
    };
    let mut r = residual(ida, &y, &yp, &mut f, &mut g, &mut init_regs);
    for _ in 0..50 {
        let norm = r.amax();
        if norm < 1e-10 {
            break;
        }
        let mut jac = DMatrix::<f64>::zeros(unknowns, unknowns);
        {
            let sys = ida.system();
            let inp = sys.inputs(t0, &y, &yp);
            model.jacobian.run(&inp, &mut jac_regs);
            model.initial_jac_tape.run(&inp, &mut init_jac_regs);
        }
        let blocks = [
            (0, &model.jac_entries, &jac_regs),
            (n, &model.initial_jac, &init_jac_regs),
        ];
        for (first_row, entries, regs) in blocks {
            let reg = |o: Option<u32>| o.map_or(0.0, |k| regs[k as usize]);
            for e in entries {
                let (row, col) = (first_row + e.row as usize, e.col as usize);
                jac[(row, col)] += reg(e.dy);
                if yp_slot[col] != usize::MAX {
                    jac[(row, yp_slot[col])] += reg(e.dyp);
                }
            }
        }
        for (i, &c) in fixed.iter().enumerate() {
            jac[(n + g.len() + i, c)] = 1.0;
        }
        let Some(step) = jac.lu().solve(&(-&r)) else {
            return Err(
                Diagnostic::error("E0708", "the initialization problem is singular").with_help(
                    "the initial equations and fixed start values do not determine the states; change which are given",
                ),
            );
        };
        let mut lambda = 1.0;
        loop {
            let (mut y_try, mut yp_try) = (y.clone(), yp.clone());
            for c in 0..n {
                y_try[c] += lambda * step[c];
                if yp_slot[c] != usize::MAX {
                    yp_try[c] += lambda * step[yp_slot[c]];
                }
            }
            let r_try = residual(ida, &y_try, &yp_try, &mut f, &mut g, &mut init_regs);
            if r_try.amax() < norm || lambda < 1e-4 {
                (y, yp, r) = (y_try, yp_try, r_try);
                break;
            }
            lambda *= 0.5;
        }
    }
    let worst = r.iamax();
    if r[worst].abs() >= 1e-8 || !r[worst].is_finite() {
        let mut d = Diagnostic::error(
            "E0709",
            format!("initialization did not converge (largest residual {:.3e})", r[worst]),
        );
        if worst < n {
            d = d.at(model.row_spans[worst], "this equation is not satisfied");
        } else if worst < n + g.len() {
            d = d.at(model.initial_spans[worst - n], "this initial equation is not satisfied");
        }
        return Err(d.with_help("give start values closer to a solution"));
    }
    ida.reinit(t0, &y, &yp).map_err(|e| solver_error(model, e))
}
