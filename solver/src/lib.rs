//! The solver layer: safe wrappers over SUNDIALS for a DAE `F(t, y, y') = 0` (IDA) and
//! an ODE `y' = f(t, y)` (ARKODE's ERKStep and ARKStep, CVODE).
//!
//! The solver knows nothing of the DSL or the compiler: a problem is anything that
//! implements [`DaeSystem`] or [`OdeSystem`]. The crate's `unsafe` lives in its private
//! FFI modules (`ffi`, `ida`, `ode`, `erk`, `esdirk`, `cvode`).

mod cvode;
mod erk;
mod esdirk;
mod ffi;
mod ida;
mod ode;

pub use erk::ERK_TABLES;
pub use esdirk::DIRK_TABLES;
pub use ida::{Ida, IdaOptions, LinearSolverKind, SolverError, SolverStats, StepOutcome};
pub use ode::{Multistep, OdeMethod, OdeOptions, OdeSolver};

/// Column-compressed sparsity of a Jacobian (`dF/dy + cj dF/dy'` for a DAE, `df/dy`
/// for an ODE): for column `j`, the rows `row_index[col_start[j]..col_start[j+1]]`,
/// ascending. `col_start.len() == n + 1`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Sparsity {
    pub col_start: Vec<usize>,
    pub row_index: Vec<usize>,
}

impl Sparsity {
    /// Number of structural nonzeros.
    pub fn nnz(&self) -> usize {
        self.row_index.len()
    }
}

/// A DAE `F(t, y, y') = 0` in residual form, with an analytic sparse Jacobian and
/// root (zero-crossing) functions.
pub trait DaeSystem {
    /// Number of unknowns and of residuals.
    fn size(&self) -> usize;

    /// `true` for components of `y` whose derivative appears (differential), `false`
    /// for algebraic ones; IDA uses it for `IDACalcIC` and error control.
    fn differential(&self) -> Vec<bool>;

    /// `out = F(t, y, yp)`.
    fn residual(&mut self, t: f64, y: &[f64], yp: &[f64], out: &mut [f64]);

    /// The pattern of the iteration matrix; fixed for the system's life.
    fn jacobian_sparsity(&self) -> &Sparsity;

    /// Values of `dF/dy + cj * dF/dy'` in the order of [`DaeSystem::jacobian_sparsity`].
    fn jacobian(&mut self, t: f64, y: &[f64], yp: &[f64], cj: f64, values: &mut [f64]);

    /// Number of root functions.
    fn root_count(&self) -> usize {
        0
    }

    /// `out = g(t, y, yp)`; IDA locates sign changes of each component.
    fn roots(&mut self, _t: f64, _y: &[f64], _yp: &[f64], _out: &mut [f64]) {}
}

/// An explicit ODE `y' = f(t, y)`, with an optional analytic sparse Jacobian `df/dy`
/// (the implicit methods difference it densely without one) and root functions.
pub trait OdeSystem {
    /// Number of states.
    fn size(&self) -> usize;

    /// `ydot = f(t, y)`.
    fn rhs(&mut self, t: f64, y: &[f64], ydot: &mut [f64]);

    /// The pattern of `df/dy`, fixed for the system's life; `None` if the system has
    /// no analytic Jacobian.
    fn jacobian_sparsity(&self) -> Option<&Sparsity> {
        None
    }

    /// Values of `df/dy` in the order of [`OdeSystem::jacobian_sparsity`]; called
    /// only when that is `Some`.
    fn jacobian(&mut self, _t: f64, _y: &[f64], _values: &mut [f64]) {}

    /// Number of root functions.
    fn root_count(&self) -> usize {
        0
    }

    /// `out = g(t, y)`; the solver locates sign changes of each component.
    fn roots(&mut self, _t: f64, _y: &[f64], _out: &mut [f64]) {}
}

/// What an event loop needs of any integrator, so one driver can run [`Ida`] and
/// [`OdeSolver`] alike. Restarting after an event differs (IDA also needs `y'`), so
/// `reinit` stays on each type.
pub trait Integrator {
    /// Time of the current solution.
    fn t(&self) -> f64;
    /// The current solution `y(t)`.
    fn y(&self) -> &[f64];
    /// Integrates towards `tout`, stopping early at a root or at the stop time.
    fn step_to(&mut self, tout: f64) -> Result<StepOutcome, SolverError>;
    /// Makes the integrator stop exactly at `t_stop`; reported once as [`StepOutcome::StopTime`].
    fn set_stop_time(&mut self, t_stop: f64) -> Result<(), SolverError>;
    /// Removes a pending stop time.
    fn clear_stop_time(&mut self);
    /// Counters since creation, across reinitializations.
    fn stats(&self) -> SolverStats;
}

impl<S: DaeSystem> Integrator for Ida<S> {
    fn t(&self) -> f64 {
        Ida::t(self)
    }
    fn y(&self) -> &[f64] {
        Ida::y(self)
    }
    fn step_to(&mut self, tout: f64) -> Result<StepOutcome, SolverError> {
        Ida::step_to(self, tout)
    }
    fn set_stop_time(&mut self, t_stop: f64) -> Result<(), SolverError> {
        Ida::set_stop_time(self, t_stop)
    }
    fn clear_stop_time(&mut self) {
        Ida::clear_stop_time(self);
    }
    fn stats(&self) -> SolverStats {
        Ida::stats(self)
    }
}

impl<S: OdeSystem> Integrator for OdeSolver<S> {
    fn t(&self) -> f64 {
        OdeSolver::t(self)
    }
    fn y(&self) -> &[f64] {
        OdeSolver::y(self)
    }
    fn step_to(&mut self, tout: f64) -> Result<StepOutcome, SolverError> {
        OdeSolver::step_to(self, tout)
    }
    fn set_stop_time(&mut self, t_stop: f64) -> Result<(), SolverError> {
        OdeSolver::set_stop_time(self, t_stop)
    }
    fn clear_stop_time(&mut self) {
        OdeSolver::clear_stop_time(self);
    }
    fn stats(&self) -> SolverStats {
        OdeSolver::stats(self)
    }
}
