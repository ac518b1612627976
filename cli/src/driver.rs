//! The integrators the event loop drives: IDA on the residual, or an ODE solver
//! (ARKODE, CVODE) on the model's ODE form. The loop (`sim`, `events`) sees only
//! [`Driver`]; a solver is one implementation of it.

use std::str::FromStr;

use ehac_compiler::CompiledModel;
use ehac_dsl::Diagnostic;
use ehac_solver::{
    Ida, IdaOptions, Integrator, LinearSolverKind, Multistep, OdeMethod, OdeOptions, OdeSolver, SolverError,
    SolverStats, StepOutcome, ERK_TABLES,
};

use crate::ode_form::OdeForm;
use crate::sim::{resolution, solver_error, Native, System};

/// The integrator of a run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Solver {
    /// IDA on the residual `F(t, y, y') = 0`: every model, the default.
    Ida,
    /// ARKODE ERKStep with Dormand–Prince 5(4), or the explicit table named.
    Explicit(String),
    /// ARKODE ARKStep with the ESDIRK 4(3) of Kennedy and Carpenter.
    Esdirk,
    /// CVODE with BDF or Adams.
    Cvode(Multistep),
}

impl FromStr for Solver {
    type Err = String;

    /// `ida`, `dopri5`, `erk:<TABLE>`, `esdirk`, `cvode-bdf` or `cvode-adams`.
    fn from_str(name: &str) -> Result<Self, String> {
        match name {
            "ida" => Ok(Solver::Ida),
            "dopri5" => Ok(Solver::Explicit("DORMAND_PRINCE_7_4_5".into())),
            "esdirk" => Ok(Solver::Esdirk),
            "cvode-bdf" => Ok(Solver::Cvode(Multistep::Bdf)),
            "cvode-adams" => Ok(Solver::Cvode(Multistep::Adams)),
            _ => match name.strip_prefix("erk:") {
                Some(table) if ERK_TABLES.contains(&table) => Ok(Solver::Explicit(table.into())),
                Some(table) => Err(format!(
                    "unknown explicit Runge-Kutta table `{table}`; the tables are {}",
                    ERK_TABLES.join(", ")
                )),
                None => Err(format!(
                    "unknown solver `{name}`; the solvers are ida, dopri5, erk:<TABLE>, esdirk, cvode-bdf and cvode-adams"
                )),
            },
        }
    }
}

impl std::fmt::Display for Solver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Solver::Ida => write!(f, "ida"),
            Solver::Explicit(table) if table == "DORMAND_PRINCE_7_4_5" => write!(f, "dopri5"),
            Solver::Explicit(table) => write!(f, "erk:{table}"),
            Solver::Esdirk => write!(f, "esdirk"),
            Solver::Cvode(Multistep::Bdf) => write!(f, "cvode-bdf"),
            Solver::Cvode(Multistep::Adams) => write!(f, "cvode-adams"),
        }
    }
}

impl Solver {
    /// The SUNDIALS method of an ODE solver (`None` for IDA); `step` fixes the step
    /// of an explicit method.
    pub(crate) fn ode_method(&self, step: Option<f64>, linear_solver: LinearSolverKind) -> Option<OdeMethod> {
        match self {
            Solver::Ida => None,
            Solver::Explicit(table) => Some(OdeMethod::Explicit {
                table: table.clone(),
                fixed_step: step,
            }),
            Solver::Esdirk => Some(OdeMethod::esdirk(linear_solver)),
            Solver::Cvode(family) => Some(OdeMethod::Multistep {
                family: *family,
                linear_solver,
            }),
        }
    }
}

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
    let mut sys = System::new(model, native, p.to_vec());
    sys.state = ida.system().state.clone();
    let atol = ida_options
        .atol_vector
        .clone()
        .unwrap_or_else(|| vec![ida_options.atol; model.size()]);
    let mut form = OdeForm::new(sys, ida_options.rtol, &atol, resolution(span))?;
    form.set_point(ida.y(), ida.yp());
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

/// What the event loop needs of an integrator over the compiled model: the full
/// `y` and `y'` (states and algebraic unknowns), one step at a time, interpolation
/// inside the step, and a restart after an event.
pub(crate) trait Driver<'m> {
    fn system(&self) -> &System<'m>;
    fn system_mut(&mut self) -> &mut System<'m>;
    fn t(&self) -> f64;
    fn y(&self) -> &[f64];
    fn yp(&self) -> &[f64];
    /// Takes one step towards `tout`, ending early at a root or the stop time.
    fn step_one(&mut self, tout: f64) -> Result<StepOutcome, Diagnostic>;
    fn set_stop_time(&mut self, t_stop: f64) -> Result<(), Diagnostic>;
    /// The solution and its derivative at `t` inside the last step.
    fn solution_at(&mut self, t: f64, y: &mut [f64], yp: &mut [f64]) -> Result<(), Diagnostic>;
    /// Restarts at `(t, y, y')` as given (a root that switched nothing, new states).
    fn reinit(&mut self, t: f64, y: &[f64], yp: &[f64]) -> Result<(), Diagnostic>;
    /// Restarts after an event at `t`: the states keep their values, the algebraic
    /// unknowns and derivatives are found again.
    fn after_event(&mut self, t: f64, span: f64) -> Result<(), Diagnostic>;
    fn stats(&self) -> SolverStats;
}

impl<'m> Driver<'m> for Ida<System<'m>> {
    fn system(&self) -> &System<'m> {
        Ida::system(self)
    }
    fn system_mut(&mut self) -> &mut System<'m> {
        Ida::system_mut(self)
    }
    fn t(&self) -> f64 {
        Ida::t(self)
    }
    fn y(&self) -> &[f64] {
        Ida::y(self)
    }
    fn yp(&self) -> &[f64] {
        Ida::yp(self)
    }
    fn step_one(&mut self, tout: f64) -> Result<StepOutcome, Diagnostic> {
        let model = Ida::system(self).model;
        Ida::step_one(self, tout).map_err(|e| solver_error(model, e))
    }
    fn set_stop_time(&mut self, t_stop: f64) -> Result<(), Diagnostic> {
        let model = Ida::system(self).model;
        Ida::set_stop_time(self, t_stop).map_err(|e| solver_error(model, e))
    }
    fn solution_at(&mut self, t: f64, y: &mut [f64], yp: &mut [f64]) -> Result<(), Diagnostic> {
        let model = Ida::system(self).model;
        Ida::solution_at(self, t, y, yp).map_err(|e| solver_error(model, e))
    }
    fn reinit(&mut self, t: f64, y: &[f64], yp: &[f64]) -> Result<(), Diagnostic> {
        let model = Ida::system(self).model;
        Ida::reinit(self, t, y, yp).map_err(|e| solver_error(model, e))
    }
    fn after_event(&mut self, t: f64, span: f64) -> Result<(), Diagnostic> {
        crate::init::after_event(self, t, span)
    }
    fn stats(&self) -> SolverStats {
        Ida::stats(self)
    }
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
fn newton_error(t: f64, message: String) -> Diagnostic {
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
