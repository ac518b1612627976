//! `df/dx` of the ODE form `x' = f(t, x)`, exactly from the Jacobian tape, for the
//! implicit ODE solvers (ESDIRK, CVODE BDF) and their KLU factorization. With `w`
//! the unknowns of the ODE form's solve and `M` its Newton matrix, `F(t, x, w) = 0`
//! gives `dw/dx = -M⁻¹ dF/dx`; `df/dx` is its rows of the states' derivatives.
//!
//! The pattern is structural: `f_i` reads `x_j` when a chain of matched rows leads
//! from an equation reading `x_j` to the row giving `der(x_i)` (each row, matched to
//! the unknown it solves, passes a change on to the rows that read that unknown).
//! Where `M` is diagonal (each row gives one unknown, as in an RC ladder or a chain
//! of masses), the chain is one row long, and each nonzero is one entry of `dF/dx`
//! over the diagonal: the Jacobian is as sparse as the model, and costs one pass.
//! Otherwise `M` is dense-factorized (at most `DENSE_MAX` unknowns, as the ODE form
//! itself) and solved once per state.

use nalgebra::{DMatrix, DVector};

use ehac_compiler::CompiledModel;
use ehac_solver::Sparsity;

use crate::ode_form::{in_matrix, matching, matrix_is_diagonal};

/// An entry of the pattern that `dF/dx` does not have: the diagonal, which the
/// pattern always holds so that the solvers' `I - γ J` keeps the pattern of `J`
/// (SUNDIALS otherwise rebuilds the sparse matrix, and KLU its analysis, at every
/// setup).
const NONE: usize = usize::MAX;

/// How the values of the nonzeros are formed.
enum Values {
    /// `M` is diagonal: per nonzero, the entry of `dF/dx` it is, and per state the
    /// entry of its row's diagonal.
    Diagonal { entry: Vec<usize>, diagonal: Vec<usize> },
    /// `M` is solved densely, per state column.
    Dense,
}

/// The pattern of `df/dx` over the ODE's states, and how to fill it.
pub(crate) struct OdeJacobian {
    pub(crate) sparsity: Sparsity,
    values: Values,
}

impl OdeJacobian {
    /// The Jacobian of the ODE form of `model` whose states are the columns `states`;
    /// `None` where the Newton matrix is structurally singular (no ODE form).
    pub(crate) fn new(model: &CompiledModel, states: &[usize]) -> Option<OdeJacobian> {
        let n = model.size();
        let mut state_of = vec![usize::MAX; n];
        for (i, &c) in states.iter().enumerate() {
            state_of[c] = i;
        }
        // Entries of dF/dx: on a state's column, the `dF/dy` part.
        let reads_state =
            |k: usize| model.differential[model.jac_entries[k].col as usize] && model.jac_entries[k].dy.is_some();
        let mut col_start = vec![0];
        let mut row_index = Vec::new();
        if matrix_is_diagonal(model) {
            let mut entry = Vec::new();
            let diagonal = states
                .iter()
                .map(|&c| (model.col_start[c]..model.col_start[c + 1]).find(|&k| model.row_index[k] == c))
                .collect::<Option<Vec<usize>>>()?;
            for (j, &c) in states.iter().enumerate() {
                let mut column: Vec<(usize, usize)> = (model.col_start[c]..model.col_start[c + 1])
                    .filter(|&k| reads_state(k) && state_of[model.row_index[k]] != usize::MAX)
                    .map(|k| (state_of[model.row_index[k]], k))
                    .collect();
                if !column.iter().any(|&(i, _)| i == j) {
                    column.push((j, NONE));
                }
                column.sort_unstable();
                row_index.extend(column.iter().map(|&(i, _)| i));
                entry.extend(column.iter().map(|&(_, k)| k));
                col_start.push(row_index.len());
            }
            return Some(OdeJacobian {
                sparsity: Sparsity { col_start, row_index },
                values: Values::Diagonal { entry, diagonal },
            });
        }
        let unknown_of_row = matching(model).ok()?;
        // Per unknown, the rows whose Newton-matrix entries read it.
        let readers: Vec<Vec<usize>> = (0..n)
            .map(|c| {
                (model.col_start[c]..model.col_start[c + 1])
                    .filter(|&k| in_matrix(model, &model.jac_entries[k]))
                    .map(|k| model.row_index[k])
                    .collect()
            })
            .collect();
        let mut seen = vec![usize::MAX; n];
        for (j, &c) in states.iter().enumerate() {
            let mut stack: Vec<usize> = (model.col_start[c]..model.col_start[c + 1])
                .filter(|&k| reads_state(k))
                .map(|k| unknown_of_row[model.row_index[k]])
                .collect();
            let mut column = Vec::new();
            while let Some(u) = stack.pop() {
                if seen[u] == j {
                    continue;
                }
                seen[u] = j;
                if state_of[u] != usize::MAX {
                    column.push(state_of[u]);
                }
                stack.extend(readers[u].iter().map(|&r| unknown_of_row[r]).filter(|&v| seen[v] != j));
            }
            column.push(j);
            column.sort_unstable();
            column.dedup();
            row_index.extend(column);
            col_start.push(row_index.len());
        }
        Some(OdeJacobian {
            sparsity: Sparsity { col_start, row_index },
            values: Values::Dense,
        })
    }

    /// The nonzeros of `df/dx`, from the Jacobian tape's values at the solved point
    /// at `cj = 0` (`jac0 = dF/dy`) and `cj = 1` (`jac1 = dF/dy + dF/dy'`), into
    /// `out`; an error where `M` is singular.
    pub(crate) fn values(
        &self,
        model: &CompiledModel,
        states: &[usize],
        jac0: &[f64],
        jac1: &[f64],
        out: &mut [f64],
    ) -> Result<(), String> {
        let m_entry = |k: usize| {
            if model.differential[model.jac_entries[k].col as usize] {
                jac1[k] - jac0[k]
            } else {
                jac0[k]
            }
        };
        match &self.values {
            Values::Diagonal { entry, diagonal } => {
                for ((o, &k), &i) in out.iter_mut().zip(entry).zip(&self.sparsity.row_index) {
                    *o = if k == NONE {
                        0.0
                    } else {
                        -jac0[k] / m_entry(diagonal[i])
                    };
                }
                Ok(())
            }
            Values::Dense => {
                let n = model.size();
                let mut m = DMatrix::<f64>::zeros(n, n);
                for c in 0..n {
                    for k in model.col_start[c]..model.col_start[c + 1] {
                        if in_matrix(model, &model.jac_entries[k]) {
                            m[(model.row_index[k], c)] = m_entry(k);
                        }
                    }
                }
                let lu = m.lu();
                for (j, &c) in states.iter().enumerate() {
                    let mut rhs = DVector::<f64>::zeros(n);
                    for k in model.col_start[c]..model.col_start[c + 1] {
                        if model.jac_entries[k].dy.is_some() {
                            rhs[model.row_index[k]] = -jac0[k];
                        }
                    }
                    if !lu.solve_mut(&mut rhs) {
                        return Err("the Newton matrix is singular".into());
                    }
                    for p in self.sparsity.col_start[j]..self.sparsity.col_start[j + 1] {
                        out[p] = rhs[states[self.sparsity.row_index[p]]];
                    }
                }
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use ehac_solver::OdeSystem;

    use ehac_compiler::Library;

    use crate::ode_form::OdeForm;
    use crate::{params, System};

    /// `df/dx` against central differences of `f` at the start, every entry the
    /// differences see inside the pattern, and the pattern of `nnz` entries.
    fn check(text: &str, nnz: usize) {
        let file = ehac_dsl::parse_file(ehac_dsl::FileId(0), text).unwrap_or_else(|d| panic!("{d:?}"));
        let name = file.items.iter().find_map(|item| match item {
            ehac_dsl::ast::Item::Component(c) => Some(c.name.name.clone()),
            _ => None,
        });
        let mut library = Library::new();
        library.add_file(file).unwrap_or_else(|d| panic!("{d:?}"));
        let model = ehac_compiler::compile(library, &name.expect("a model")).unwrap_or_else(|d| panic!("{d:?}"));
        let sys = System::new(&model, None, params::values(&model, &vec![None; model.params.len()]));
        let (y, yp) = sys.start();
        let n = model.size();
        let mut form = OdeForm::new(sys, 1e-12, &vec![1e-14; n], 1.0).expect("an ODE form");
        form.set_point(&y, &yp);
        let x = form.states_of(&y);
        let ns = x.len();
        let sparsity = form.jacobian_sparsity().expect("a pattern").clone();
        assert_eq!(sparsity.nnz(), nnz, "pattern {sparsity:?}");
        let mut values = vec![0.0; sparsity.nnz()];
        form.jacobian(0.0, &x, &mut values);
        assert!(form.failure.is_none(), "{:?}", form.failure);
        let mut analytic = vec![vec![0.0; ns]; ns];
        for j in 0..ns {
            for p in sparsity.col_start[j]..sparsity.col_start[j + 1] {
                analytic[sparsity.row_index[p]][j] = values[p];
            }
        }
        for j in 0..ns {
            let h = 1e-6 * x[j].abs().max(1.0);
            let (mut up, mut down) = (x.clone(), x.clone());
            up[j] += h;
            down[j] -= h;
            let (mut f_up, mut f_down) = (vec![0.0; ns], vec![0.0; ns]);
            form.rhs(0.0, &up, &mut f_up);
            form.rhs(0.0, &down, &mut f_down);
            for i in 0..ns {
                let fd = (f_up[i] - f_down[i]) / (2.0 * h);
                let a = analytic[i][j];
                assert!(
                    (fd - a).abs() <= 1e-6 * fd.abs().max(1.0),
                    "df{i}/dx{j}: differences {fd:e}, analytic {a:e}"
                );
            }
        }
    }

    #[test]
    fn a_diagonal_newton_matrix_gives_the_model_s_own_pattern() {
        check(
            "model Ladder\n  parameter R1: Resistance = 1 kOhm\n  parameter R2: Resistance = 2 kOhm\n  parameter C1: Capacitance = 1 uF\n  parameter C2: Capacitance = 3 uF\n  variable v1: Voltage(start = 0.3 V, fixed = true)\n  variable v2: Voltage(start = 0.1 V, fixed = true)\n  variable i1: Current\n  variable i2: Current\nequations\n  i1 = (1 V - v1) / R1\n  i2 = (v1 - v2) / R2\n  C1 * der(v1) = i1 - i2\n  C2 * der(v2) = i2\nend\n",
            4,
        );
    }

    #[test]
    fn an_implicit_nonlinear_solve_gives_the_chained_pattern() {
        check(
            "model Loop\n  variable x: Real(start = 0.5, fixed = true)\n  variable y: Real(start = 0.2, fixed = true)\n  variable u: Real(start = 0.7, fixed = true)\n  variable z: Real(start = 0.1)\nequations\n  der(x) = (-x + z) / 1 s\n  z + 0.3 * sin(z) = y * x\n  der(y) = -2 * y * z / 1 s + der(x)\n  der(u) = -u / 1 s\nend\n",
            5,
        );
    }
}
