//! The ODE form of a compiled model, `x' = f(t, x)` for its differential unknowns
//! `x`: the residual `F(t, y, y') = 0` is solved for the states' derivatives and the
//! algebraic unknowns given `x`, by Newton's method on the native residual with the
//! Jacobian's two parts (`dF/dy'` on the differential columns, `dF/dy` on the
//! algebraic ones). The factorization is kept while Newton converges with it, so a
//! model whose matrix does not change pays one factorization per run.

use nalgebra::{DMatrix, DVector, Dyn, LU};

use ehac_compiler::CompiledModel;
use ehac_dsl::Diagnostic;
use ehac_solver::{DaeSystem, OdeSystem, Sparsity};

use crate::ode_jacobian::OdeJacobian;
use crate::sim::System;

/// Unknowns the dense factorization takes; a larger model needs a diagonal matrix
/// (each row gives one derivative) or IDA.
pub const DENSE_MAX: usize = 2000;
/// Newton iterations with one factorization before it is formed again.
const MAX_ITERATIONS: usize = 8;
/// A correction below this fraction of the unknown's tolerance ends Newton: the
/// right-hand side is then far more accurate than any step's error test.
const NEWTON_TOLERANCE: f64 = 1e-3;
/// Convergence slower than this rate forms the matrix again.
const SLOW_RATE: f64 = 0.3;

/// How the Newton matrix is solved.
enum Factor {
    /// The matrix is diagonal: one division per unknown.
    Diagonal(Vec<f64>),
    Dense(LU<f64, Dyn, Dyn>),
}

/// The model as an [`OdeSystem`] over its differential unknowns, owning the
/// [`System`] the event loop changes (relations, discrete values).
pub struct OdeForm<'m> {
    pub(crate) sys: System<'m>,
    /// The columns of `y` that are states, in the order of the ODE's unknowns.
    pub(crate) states: Vec<usize>,
    /// The point of the last solve: the warm start of the next, and the full `y`
    /// and `y'` the event loop and the outputs read.
    pub(crate) y: Vec<f64>,
    pub(crate) yp: Vec<f64>,
    /// Where the last solve was (time and states), so that roots at the same point
    /// reuse it.
    solved: Option<(f64, Vec<f64>)>,
    /// Per unknown of the solve (a derivative or an algebraic value), the absolute
    /// size of a correction that counts as converged, and the relative one.
    tolerance: Vec<f64>,
    rtol: f64,
    diagonal: bool,
    factor: Option<Factor>,
    residual: Vec<f64>,
    jac0: Vec<f64>,
    jac1: Vec<f64>,
    /// Why the last solve failed, for the run's error.
    pub(crate) failure: Option<String>,
    /// `df/dx` for the implicit solvers.
    jacobian: Option<OdeJacobian>,
}

impl<'m> OdeForm<'m> {
    /// The ODE form of `sys`, or why the model has only a DAE form. `rtol` and
    /// `atol` (per unknown) are the run's tolerances, `resolution` its time
    /// resolution (a derivative's absolute tolerance is its state's `atol / resolution`).
    pub fn new(sys: System<'m>, rtol: f64, atol: &[f64], resolution: f64) -> Result<Self, Diagnostic> {
        let model = sys.model;
        let n = model.size();
        admits(model)?;
        let tolerance = (0..n)
            .map(|c| {
                let a = atol[c] * NEWTON_TOLERANCE;
                if model.differential[c] {
                    a / resolution
                } else {
                    a
                }
            })
            .collect();
        let nnz = model.row_index.len();
        let states: Vec<usize> = (0..n).filter(|&c| model.differential[c]).collect();
        Ok(OdeForm {
            jacobian: OdeJacobian::new(model, &states),
            states,
            y: vec![0.0; n],
            yp: vec![0.0; n],
            solved: None,
            tolerance,
            rtol: rtol * NEWTON_TOLERANCE,
            diagonal: matrix_is_diagonal(model),
            factor: None,
            residual: vec![0.0; n],
            jac0: vec![0.0; nnz],
            jac1: vec![0.0; nnz],
            failure: None,
            sys,
        })
    }

    /// Starts the solves from a consistent point (`y`, `y'`), e.g. after IDA's
    /// initialization or an event.
    pub(crate) fn set_point(&mut self, y: &[f64], yp: &[f64]) {
        self.y.copy_from_slice(y);
        self.yp.copy_from_slice(yp);
        self.solved = None;
    }

    /// The states of the full `y`.
    pub(crate) fn states_of(&self, y: &[f64]) -> Vec<f64> {
        self.states.iter().map(|&c| y[c]).collect()
    }

    /// Solves `F(t, y, y') = 0` for the derivatives and algebraic unknowns with the
    /// states at `x`, from the last point, into `self.y` and `self.yp`.
    pub(crate) fn solve(&mut self, t: f64, x: &[f64]) -> Result<(), String> {
        if self.solved.as_ref().is_some_and(|(ts, xs)| *ts == t && xs == x) {
            return Ok(());
        }
        for (&c, &v) in self.states.iter().zip(x) {
            self.y[c] = v;
        }
        // With the kept factorization first; if that does not converge, from the
        // same start with a fresh one.
        let fresh = self.factor.is_none();
        let (y0, yp0) = (self.y.clone(), self.yp.clone());
        if fresh {
            self.factorize(t)?;
        }
        let mut converged = self.iterate(t)?;
        if !converged && !fresh {
            self.y.copy_from_slice(&y0);
            self.yp.copy_from_slice(&yp0);
            self.factorize(t)?;
            converged = self.iterate(t)?;
        }
        if !converged {
            return Err(format!(
                "Newton's method on the equations did not converge at t = {t:.6e} s"
            ));
        }
        self.solved = Some((t, x.to_vec()));
        Ok(())
    }

    /// Newton iterations with the current factorization; whether they converged.
    fn iterate(&mut self, t: f64) -> Result<bool, String> {
        let model = self.sys.model;
        let mut previous = f64::INFINITY;
        for _ in 0..MAX_ITERATIONS {
            DaeSystem::residual(&mut self.sys, t, &self.y, &self.yp, &mut self.residual);
            if let Some(row) = self.residual.iter().position(|r| !r.is_finite()) {
                return Err(format!(
                    "equation {} of the model is not finite at t = {t:.6e} s",
                    row + 1
                ));
            }
            let mut dz = DVector::from_iterator(self.residual.len(), self.residual.iter().map(|r| -r));
            let Some(factor) = self.factor.as_ref() else {
                return Ok(false);
            };
            match factor {
                Factor::Diagonal(d) => dz.iter_mut().zip(d).for_each(|(v, d)| *v /= d),
                Factor::Dense(lu) => {
                    if !lu.solve_mut(&mut dz) {
                        return Err("the Newton matrix is singular".into());
                    }
                }
            }
            let mut norm: f64 = 0.0;
            for (c, &step) in dz.iter().enumerate() {
                let z = if model.differential[c] {
                    &mut self.yp[c]
                } else {
                    &mut self.y[c]
                };
                *z += step;
                norm = norm.max(step.abs() / (self.tolerance[c] + self.rtol * z.abs()));
            }
            if !norm.is_finite() {
                return Err(format!("Newton's method diverged at t = {t:.6e} s"));
            }
            if norm <= 1.0 {
                return Ok(true);
            }
            if norm > SLOW_RATE * previous {
                return Ok(false);
            }
            previous = norm;
        }
        Ok(false)
    }

    /// Forms and factorizes the Newton matrix at the current point: the Jacobian
    /// tape evaluated at `cj = 0` gives `dF/dy`, at `cj = 1` also `dF/dy'`.
    fn factorize(&mut self, t: f64) -> Result<(), String> {
        let model = self.sys.model;
        let n = model.size();
        DaeSystem::jacobian(&mut self.sys, t, &self.y, &self.yp, 0.0, &mut self.jac0);
        DaeSystem::jacobian(&mut self.sys, t, &self.y, &self.yp, 1.0, &mut self.jac1);
        let entry = |c: usize, k: usize| {
            if model.differential[c] {
                self.jac1[k] - self.jac0[k]
            } else {
                self.jac0[k]
            }
        };
        let factor = if self.diagonal {
            let diagonal = |c: usize| {
                (model.col_start[c]..model.col_start[c + 1])
                    .find(|&k| model.row_index[k] == c)
                    .map_or(0.0, |k| entry(c, k))
            };
            let d: Vec<f64> = (0..n).map(diagonal).collect();
            if let Some(c) = d.iter().position(|v| *v == 0.0 || !v.is_finite()) {
                return Err(format!("nothing determines `{}` at t = {t:.6e} s", describe(model, c)));
            }
            Factor::Diagonal(d)
        } else {
            let mut m = DMatrix::<f64>::zeros(n, n);
            for c in 0..n {
                for k in model.col_start[c]..model.col_start[c + 1] {
                    m[(model.row_index[k], c)] = entry(c, k);
                }
            }
            if m.iter().any(|v| !v.is_finite()) {
                return Err(format!("the Jacobian is not finite at t = {t:.6e} s"));
            }
            let lu = m.lu();
            if !lu.is_invertible() {
                return Err(format!(
                    "the equations cannot be solved for the derivatives and algebraic variables at t = {t:.6e} s (singular matrix)"
                ));
            }
            Factor::Dense(lu)
        };
        self.factor = Some(factor);
        Ok(())
    }
}

impl OdeSystem for OdeForm<'_> {
    fn size(&self) -> usize {
        self.states.len()
    }

    fn rhs(&mut self, t: f64, x: &[f64], xdot: &mut [f64]) {
        match self.solve(t, x) {
            Ok(()) => {
                for (o, &c) in xdot.iter_mut().zip(&self.states) {
                    *o = self.yp[c];
                }
            }
            Err(message) => {
                // A value that is not finite makes the solver fail and name the step.
                self.failure = Some(message);
                xdot.fill(f64::NAN);
            }
        }
    }

    fn jacobian_sparsity(&self) -> Option<&Sparsity> {
        self.jacobian.as_ref().map(|j| &j.sparsity)
    }

    fn jacobian(&mut self, t: f64, x: &[f64], values: &mut [f64]) {
        let filled = self.solve(t, x).and_then(|()| {
            DaeSystem::jacobian(&mut self.sys, t, &self.y, &self.yp, 0.0, &mut self.jac0);
            DaeSystem::jacobian(&mut self.sys, t, &self.y, &self.yp, 1.0, &mut self.jac1);
            let jacobian = self.jacobian.as_ref().ok_or("the ODE form has no Jacobian")?;
            jacobian.values(self.sys.model, &self.states, &self.jac0, &self.jac1, values)
        });
        if let Err(message) = filled {
            self.failure = Some(message);
            values.fill(f64::NAN);
        }
    }

    fn root_count(&self) -> usize {
        DaeSystem::root_count(&self.sys)
    }

    fn roots(&mut self, t: f64, x: &[f64], out: &mut [f64]) {
        match self.solve(t, x) {
            Ok(()) => DaeSystem::roots(&mut self.sys, t, &self.y, &self.yp, out),
            Err(message) => {
                self.failure = Some(message);
                out.fill(f64::NAN);
            }
        }
    }
}

/// Whether the model has an ODE form the ODE solvers can run, or why not.
pub fn admits(model: &CompiledModel) -> Result<(), Diagnostic> {
    let n = model.size();
    if !model.differential.contains(&true) {
        return Err(
            Diagnostic::error("E0718", "this model has no states for an ODE solver to integrate")
                .with_help("run this model with `--solver ida`"),
        );
    }
    if !matrix_is_diagonal(model) && n > DENSE_MAX {
        return Err(Diagnostic::error(
            "E0718",
            format!("the ODE form solves its {n} unknowns with a dense factorization, at most {DENSE_MAX}"),
        )
        .with_help("run this model with `--solver ida`"));
    }
    if let Err(unmatched) = matching(model) {
        return Err(Diagnostic::error(
                "E0718",
                format!(
                    "this model has only a DAE form: its equations cannot be solved for the derivatives and algebraic variables (nothing determines `{}`)",
                    describe(model, unmatched)
                ),
            )
            .with_help("run this model with `--solver ida`"));
    }
    Ok(())
}

/// The name of an unknown of the solve: `der(x)` for a state, else the variable.
fn describe(model: &CompiledModel, c: usize) -> String {
    let name = &model.column_names[c];
    if model.differential[c] {
        format!("der({name})")
    } else {
        name.clone()
    }
}

/// Whether an entry of the Jacobian's pattern is part of the Newton matrix: the
/// `dF/dy'` part on a state's column, the `dF/dy` part on an algebraic one.
pub(crate) fn in_matrix(model: &CompiledModel, e: &ehac_compiler::lower::JacEntry) -> bool {
    if model.differential[e.col as usize] {
        e.dyp.is_some()
    } else {
        e.dy.is_some()
    }
}

/// Whether the Newton matrix has one entry per column, on the diagonal.
pub(crate) fn matrix_is_diagonal(model: &CompiledModel) -> bool {
    let mut count = vec![0usize; model.size()];
    for e in model.jac_entries.iter().filter(|e| in_matrix(model, e)) {
        if e.row != e.col {
            return false;
        }
        count[e.col as usize] += 1;
    }
    count.iter().all(|&k| k == 1)
}

/// The unknown of the solve each row is matched to in the Newton matrix's pattern,
/// or an unknown no row can be matched to: the model then cannot be solved for its
/// derivatives (augmenting paths, run only on models the dense factorization takes
/// or diagonal ones).
pub(crate) fn matching(model: &CompiledModel) -> Result<Vec<usize>, usize> {
    let n = model.size();
    let mut rows_of = vec![Vec::new(); n];
    for e in model.jac_entries.iter().filter(|e| in_matrix(model, e)) {
        rows_of[e.col as usize].push(e.row as usize);
    }
    let mut row_match = vec![usize::MAX; n];
    for c in 0..n {
        // Depth-first search for an augmenting path from column `c`, iteratively.
        let mut visited = vec![false; n];
        let mut stack: Vec<(usize, usize)> = vec![(c, 0)];
        let mut path: Vec<usize> = Vec::new();
        let mut found = false;
        while let Some(&mut (col, ref mut next)) = stack.last_mut() {
            let Some(&row) = rows_of[col].get(*next) else {
                stack.pop();
                path.pop();
                continue;
            };
            *next += 1;
            if visited[row] {
                continue;
            }
            visited[row] = true;
            path.push(row);
            if row_match[row] == usize::MAX {
                found = true;
                break;
            }
            stack.push((row_match[row], 0));
        }
        if !found {
            return Err(c);
        }
        // Flip the path: each row on it takes the column that reached it.
        for (&(col, _), &row) in stack.iter().zip(&path) {
            row_match[row] = col;
        }
    }
    Ok(row_match)
}
