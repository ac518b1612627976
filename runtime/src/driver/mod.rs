//! The integrators the event loop drives: IDA on the residual, or an ODE solver
//! (ARKODE, CVODE) on the model's ODE form. The loop (`sim`, `events`) sees only
//! [`Driver`]; a solver is one implementation of it, a module of its own (`ida`,
//! `ode`), so that adding a solver is one new module.

mod host;
mod ida;
mod ode;

use std::str::FromStr;

use ehac_dsl::Diagnostic;
use ehac_solver::{LinearSolverKind, Multistep, OdeMethod, SolverStats, StepOutcome, ERK_TABLES};

use crate::sim::System;
pub(crate) use host::HostDriver;
pub(crate) use ode::ode_driver;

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
    /// The importer's integrator, when the run has no solver of its own (FMI
    /// Model Exchange).
    fn host(&mut self) -> Option<&mut HostDriver<'m>> {
        None
    }
}

/// A run holds its driver boxed, whichever solver it is.
impl<'m> Driver<'m> for Box<dyn Driver<'m> + 'm> {
    fn system(&self) -> &System<'m> {
        self.as_ref().system()
    }
    fn system_mut(&mut self) -> &mut System<'m> {
        self.as_mut().system_mut()
    }
    fn t(&self) -> f64 {
        self.as_ref().t()
    }
    fn y(&self) -> &[f64] {
        self.as_ref().y()
    }
    fn yp(&self) -> &[f64] {
        self.as_ref().yp()
    }
    fn step_one(&mut self, tout: f64) -> Result<StepOutcome, Diagnostic> {
        self.as_mut().step_one(tout)
    }
    fn set_stop_time(&mut self, t_stop: f64) -> Result<(), Diagnostic> {
        self.as_mut().set_stop_time(t_stop)
    }
    fn solution_at(&mut self, t: f64, y: &mut [f64], yp: &mut [f64]) -> Result<(), Diagnostic> {
        self.as_mut().solution_at(t, y, yp)
    }
    fn reinit(&mut self, t: f64, y: &[f64], yp: &[f64]) -> Result<(), Diagnostic> {
        self.as_mut().reinit(t, y, yp)
    }
    fn after_event(&mut self, t: f64, span: f64) -> Result<(), Diagnostic> {
        self.as_mut().after_event(t, span)
    }
    fn stats(&self) -> SolverStats {
        self.as_ref().stats()
    }
    fn host(&mut self) -> Option<&mut HostDriver<'m>> {
        self.as_mut().host()
    }
}
