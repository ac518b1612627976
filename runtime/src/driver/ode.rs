//! An ODE solver (ARKODE ERKStep/ARKStep, CVODE) on the model's ODE form
//! (`crate::ode_form`), started from the point IDA's initialization reached.

use ehac_compiler::CompiledModel;
use ehac_dsl::Diagnostic;
use ehac_solver::{
    Ida, IdaOptions, Integrator, OdeMethod, OdeOptions, OdeSolver, SolverError, SolverStats, StepOutcome,
};

use super::Driver;
use crate::ode_form::OdeForm;
use crate::sim::{resolution, solver_error, Native, System};

/// The ODE solver `method` at the point IDA's initialization reached, on a system
/// of its own in the same discrete state; `span` is the run's length.
pub(crate) fn ode_driver<'m>(
    ida: &Ida<System<'m>>,
    native: Option<&'m Native>,
    p: &[f64],
    method: OdeMethod,
    ida_options: &IdaOptions,
    span: f64,
) -> Result<OdeDriver<'m>, Diagnostic> {
    let model = ida.system().model;
    let (form, atol) = ode_form(ida, native, p, ida_options, span)?;
    let x0 = form.states_of(ida.y());
    let options = OdeOptions {
        method,
        rtol: ida_options.rtol,
        atol: ida_options.atol,
        atol_per_component: Some(form.states_of(&atol)),
        ..OdeOptions::default()
    };
    let solver = OdeSolver::new(form, ida.t(), &x0, &options).map_err(|e| solver_error(model, e))?;
    Ok(OdeDriver::new(solver, ida.y(), ida.yp()))
}

/// The model's ODE form at the point IDA's initialization reached, on a system
/// of its own in the same discrete state, with the absolute tolerance of each
/// unknown.
pub(crate) fn ode_form<'m>(
    ida: &Ida<System<'m>>,
    native: Option<&'m Native>,
    p: &[f64],
    ida_options: &IdaOptions,
    span: f64,
) -> Result<(OdeForm<'m>, Vec<f64>), Diagnostic> {
    let model = ida.system().model;
    let mut sys = System::new(model, native, p.to_vec());
    sys.state = ida.system().state.clone();
    let atol = ida_options
        .atol_vector
        .clone()
        .unwrap_or_else(|| vec![ida_options.atol; model.size()]);
    let mut form = OdeForm::new(sys, ida_options.rtol, &atol, resolution(span))?;
    form.set_point(ida.y(), ida.yp());
    Ok((form, atol))
}

/// An ODE solver on the model's ODE form, with the full `y` and `y'` at its
/// current time.
pub(crate) struct OdeDriver<'m> {
    pub(crate) solver: OdeSolver<OdeForm<'m>>,
    y: Vec<f64>,
    yp: Vec<f64>,
    /// Scratch for the interpolated states.
    x: Vec<f64>,
}

impl<'m> OdeDriver<'m> {
    /// The solver at a consistent point `(t0, y, y')`.
    pub(crate) fn new(solver: OdeSolver<OdeForm<'m>>, y: &[f64], yp: &[f64]) -> Self {
        let x = vec![0.0; solver.system().states.len()];
        OdeDriver {
            solver,
            y: y.to_vec(),
            yp: yp.to_vec(),
            x,
        }
    }

    fn model(&self) -> &'m CompiledModel {
        self.solver.system().sys.model
    }

    /// The full point at the solver's current time, from the form's solve.
    fn complete(&mut self, t: f64) -> Result<(), Diagnostic> {
        let x = self.solver.y().to_vec();
        let form = self.solver.system_mut();
        form.solve(t, &x).map_err(|m| newton_error(t, m))?;
        self.y.copy_from_slice(&form.y);
        self.yp.copy_from_slice(&form.yp);
        Ok(())
    }

    /// A solver failure in the model's terms: the component is a state's column,
    /// and a failed solve of the form says why.
    fn error(&mut self, e: SolverError) -> Diagnostic {
        let form = self.solver.system_mut();
        let failure = form.failure.take();
        let states = form.states.clone();
        let e = match e {
            SolverError::Failed {
                solver,
                t,
                code,
                message,
                worst_component,
                ..
            } => SolverError::Failed {
                solver,
                t,
                code,
                message: match failure {
                    Some(why) => format!("{message}: {why}"),
                    None => message,
                },
                worst_component: worst_component.and_then(|k| states.get(k).copied()),
                non_finite_residual: None,
            },
            other => other,
        };
        solver_error(self.model(), e)
    }
}

/// A solve of the ODE form that failed outside a step (at an output or an event).
pub(crate) fn newton_error(t: f64, message: String) -> Diagnostic {
    Diagnostic::error("E0703", format!("simulation failed at t = {t:.6e} s: {message}"))
        .with_help("the equations have no solution for the algebraic variables near this point: check the model near that time, or run it with `--solver ida`")
}

impl<'m> Driver<'m> for OdeDriver<'m> {
    fn system(&self) -> &System<'m> {
        &self.solver.system().sys
    }
    fn system_mut(&mut self) -> &mut System<'m> {
        &mut self.solver.system_mut().sys
    }
    fn t(&self) -> f64 {
        self.solver.t()
    }
    fn y(&self) -> &[f64] {
        &self.y
    }
    fn yp(&self) -> &[f64] {
        &self.yp
    }
    fn step_one(&mut self, tout: f64) -> Result<StepOutcome, Diagnostic> {
        let outcome = self.solver.step_one(tout).map_err(|e| self.error(e))?;
        self.complete(self.solver.t())?;
        Ok(outcome)
    }
    fn set_stop_time(&mut self, t_stop: f64) -> Result<(), Diagnostic> {
        Integrator::set_stop_time(&mut self.solver, t_stop).map_err(|e| self.error(e))
    }
    fn solution_at(&mut self, t: f64, y: &mut [f64], yp: &mut [f64]) -> Result<(), Diagnostic> {
        let mut x = std::mem::take(&mut self.x);
        let got = self.solver.solution_at(t, &mut x);
        self.x = x;
        got.map_err(|e| self.error(e))?;
        let form = self.solver.system_mut();
        form.solve(t, &self.x).map_err(|m| newton_error(t, m))?;
        y.copy_from_slice(&form.y);
        yp.copy_from_slice(&form.yp);
        Ok(())
    }
    fn reinit(&mut self, t: f64, y: &[f64], yp: &[f64]) -> Result<(), Diagnostic> {
        let form = self.solver.system_mut();
        form.set_point(y, yp);
        let x = form.states_of(y);
        self.solver.reinit(t, &x).map_err(|e| self.error(e))?;
        self.y.copy_from_slice(y);
        self.yp.copy_from_slice(yp);
        Ok(())
    }
    fn after_event(&mut self, t: f64, _span: f64) -> Result<(), Diagnostic> {
        let form = self.solver.system_mut();
        form.set_point(&self.y, &self.yp);
        let x = form.states_of(&self.y);
        form.solve(t, &x).map_err(|m| newton_error(t, m))?;
        self.y.copy_from_slice(&form.y);
        self.yp.copy_from_slice(&form.yp);
        self.solver.reinit(t, &x).map_err(|e| self.error(e))
    }
    fn stats(&self) -> SolverStats {
        self.solver.stats()
    }
}
