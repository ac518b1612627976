//! The solver layer: a safe wrapper over SUNDIALS IDA for `F(t, y, y') = 0`.
//!
//! The solver knows nothing of the DSL or the compiler: a problem is anything that
//! implements [`DaeSystem`]. The only `unsafe` of the project lives in the private `ida` module.

mod ida;

pub use ida::{Ida, IdaOptions, LinearSolverKind, SolverError, SolverStats, StepOutcome};

/// Column-compressed sparsity of `dF/dy + cj dF/dy'`: for column `j`, the rows
/// `row_index[col_start[j]..col_start[j+1]]`, ascending. `col_start.len() == n + 1`.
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
