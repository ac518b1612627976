//! Linearization of a model about an operating point, on its ODE form: with the
//! states `x`, the unknowns `w` of the ODE form (the states' derivatives and the
//! algebraic variables) and the inputs `u`, `F(t, x, w(x, u)) = 0` gives by the
//! implicit function theorem `dw = -M⁻¹ (dF/dx dx + dF/du du)`, where `M` is the
//! ODE form's Newton matrix. The rows of `dw` that are derivatives are `A` and `B`,
//! the rows that are outputs `C` and `D`. Every matrix comes from the Jacobian
//! tape, exactly: nothing is differenced.
//!
//! The inputs and outputs are the variables the model declares `input` and
//! `output` itself, which compilation keeps as unknowns (`Interface`). An input is
//! perturbed through the equation that gives it, the one row that reads it alone
//! (`u = 0.5 N`, `u = sin(time)`): adding to its residual moves the input and
//! nothing else.

use faer::prelude::Solve;
use faer::{c64, Mat};

use ehac_compiler::CompiledModel;
use ehac_dsl::Diagnostic;
use ehac_solver::{DaeSystem, Ida, IdaOptions};

use crate::ode_form::OdeForm;
use crate::sim::{resolution, solver_error, Native, SimOptions, System};
use crate::simulation;

/// Where to linearize.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum OperatingPoint {
    /// At this time of a simulation from the start (at the start: the initialized point).
    At(f64),
    /// At a steady state (`x' = 0`) found by Newton's method from the initialized
    /// point at the start, with the inputs at their values there.
    Steady,
}

/// Tolerances of the solve for the derivatives and algebraic variables at the point:
/// far below any run's, so the matrices are those of the point itself.
const POINT_RTOL: f64 = 1e-10;
const POINT_ATOL: f64 = 1e-12;
/// Newton iterations on `x' = 0` before a steady state counts as not found.
const STEADY_ITERATIONS: usize = 50;

/// The linear model `dx' = A dx + B du`, `dy = C dx + D du` about an operating point.
#[derive(Clone, Debug)]
pub struct Linearization {
    pub time: f64,
    pub states: Vec<String>,
    pub inputs: Vec<String>,
    pub outputs: Vec<String>,
    /// The model declares no outputs: the outputs are the states (`C = I`).
    pub outputs_are_states: bool,
    /// The operating point: the states and the inputs.
    pub x: Vec<f64>,
    pub u: Vec<f64>,
    pub a: Mat<f64>,
    pub b: Mat<f64>,
    pub c: Mat<f64>,
    pub d: Mat<f64>,
}

/// One eigenvalue of `A` with its natural frequency `|λ|` (rad/s) and damping ratio
/// `-Re λ / |λ|` (none for `λ = 0`).
#[derive(Clone, Copy, Debug)]
pub struct Mode {
    pub eigenvalue: c64,
    pub natural_frequency: f64,
    pub damping: Option<f64>,
}

impl Linearization {
    /// The eigenvalues of `A` by increasing natural frequency, each complex pair
    /// once per sign of the imaginary part.
    pub fn modes(&self) -> Result<Vec<Mode>, String> {
        if self.a.nrows() == 0 {
            return Ok(Vec::new());
        }
        let eigenvalues = balanced(&self.a)
            .eigenvalues()
            .map_err(|e| format!("the eigenvalues of A did not converge: {e:?}"))?;
        let mut modes: Vec<Mode> = eigenvalues
            .into_iter()
            .map(|l| {
                let w = l.norm();
                Mode {
                    eigenvalue: l,
                    natural_frequency: w,
                    damping: (w > 0.0).then(|| -l.re / w),
                }
            })
            .collect();
        modes.sort_by(|p, q| {
            p.natural_frequency
                .total_cmp(&q.natural_frequency)
                .then(p.eigenvalue.im.total_cmp(&q.eigenvalue.im))
        });
        Ok(modes)
    }

    /// `G(jω) = C (jω I - A)⁻¹ B + D` from input `input` to output `output` at each
    /// angular frequency of `omegas` (rad/s).
    pub fn frequency_response(&self, input: usize, output: usize, omegas: &[f64]) -> Vec<c64> {
        let n = self.a.nrows();
        omegas
            .iter()
            .map(|&w| {
                let m = Mat::<c64>::from_fn(n, n, |i, j| {
                    let diagonal = if i == j { c64::new(0.0, w) } else { c64::new(0.0, 0.0) };
                    diagonal - c64::new(self.a[(i, j)], 0.0)
                });
                let rhs = Mat::<c64>::from_fn(n, 1, |i, _| c64::new(self.b[(i, input)], 0.0));
                let z = m.partial_piv_lu().solve(&rhs);
                let mut g = c64::new(self.d[(output, input)], 0.0);
                for i in 0..n {
                    g += c64::new(self.c[(output, i)], 0.0) * z[(i, 0)];
                }
                g
            })
            .collect()
    }

    /// The Bode diagram from input `input` to output `output` at the frequencies `hz`:
    /// each frequency with the gain in dB and the phase in degrees, unwrapped along
    /// the frequencies (starting in (-180°, 180°]).
    pub fn bode(&self, input: usize, output: usize, hz: &[f64]) -> Vec<(f64, f64, f64)> {
        let omegas: Vec<f64> = hz.iter().map(|f| f * std::f64::consts::TAU).collect();
        let mut previous: Option<f64> = None;
        self.frequency_response(input, output, &omegas)
            .into_iter()
            .zip(hz)
            .map(|(g, &f)| {
                let mut phase = g.arg().to_degrees();
                if let Some(p) = previous {
                    phase -= 360.0 * ((phase - p) / 360.0).round();
                }
                previous = Some(phase);
                (f, 20.0 * g.norm().log10(), phase)
            })
            .collect()
    }
}

/// `D⁻¹ A D` for a diagonal `D` of powers of two that makes each row and its column
/// about equally large (Parlett and Reinsch's balancing): the same eigenvalues, but
/// the QR iterations then see entries of one scale. A model's `A` mixes scales by
/// many orders (`β/V` of an oil volume next to `1/m`), and unbalanced, its
/// eigenvalues come out wrong by far more than a rounding.
fn balanced(a: &Mat<f64>) -> Mat<f64> {
    let n = a.nrows();
    let mut b = a.clone();
    let mut converged = false;
    while !converged {
        converged = true;
        for i in 0..n {
            let c: f64 = (0..n).filter(|&k| k != i).map(|k| b[(k, i)].abs()).sum();
            let r: f64 = (0..n).filter(|&k| k != i).map(|k| b[(i, k)].abs()).sum();
            if c == 0.0 || r == 0.0 {
                continue;
            }
            // The power of two f with c f about r / f.
            let f = 2f64.powi(((r / c).log2() / 2.0).round() as i32);
            if (c * f + r / f) < 0.95 * (c + r) {
                converged = false;
                for k in 0..n {
                    b[(i, k)] /= f;
                    b[(k, i)] *= f;
                }
            }
        }
    }
    b
}

/// Linearizes `model` with parameters `p` about `point`; `options` are the run's to
/// reach it (stop time, tolerances, solver).
pub fn linearize(
    model: &CompiledModel,
    native: Option<&Native>,
    p: &[f64],
    point: OperatingPoint,
    options: &SimOptions,
) -> Result<Linearization, Diagnostic> {
    crate::ode_form::admits(model)?;
    // The matrices are dense over the unknowns: bounded before any is allocated.
    if model.size() > crate::ode_form::DENSE_MAX {
        return Err(Diagnostic::error(
            "E0750",
            format!(
                "linearization forms dense matrices of the model's {} unknowns, at most {}",
                model.size(),
                crate::ode_form::DENSE_MAX
            ),
        ));
    }
    let t0 = options.start.unwrap_or(model.experiment.start);
    let (t, y, yp, discrete) = match point {
        OperatingPoint::At(t) if !t.is_finite() || t < t0 => {
            return Err(Diagnostic::error(
                "E0750",
                format!("cannot linearize at {t} s: the point must be a time from the start ({t0} s) on"),
            ))
        }
        OperatingPoint::At(t) if t > t0 => simulated_point(model, native, p, t, options)?,
        _ => initial_point(model, native, p, t0, options)?,
    };
    let mut sys = System::new(model, native, p.to_vec());
    sys.set_discrete(&discrete);
    let atol = vec![POINT_ATOL; model.size()];
    let span = options.stop.unwrap_or(model.experiment.stop) - t0;
    let mut form = OdeForm::new(sys, POINT_RTOL, &atol, resolution(span.abs().max(f64::MIN_POSITIVE)))?;
    let interface = Interface::of(model, &form.states)?;
    let mut x = form.states_of(&y);
    point_at(&mut form, t, &x, &y, &yp)?;
    let mut jacobians = jacobians_of(&mut form, t)?;
    if point == OperatingPoint::Steady {
        x = steady(&mut form, &mut jacobians, t, x, options)?;
    }
    let dw_x = state_responses(&form.states, &jacobians);
    let (ns, ni, no) = (form.states.len(), interface.inputs.len(), interface.outputs.len());
    let outputs_are_states = interface.outputs.is_empty();
    let n_out = if outputs_are_states { ns } else { no };
    let a = Mat::<f64>::from_fn(ns, ns, |i, j| dw_x[(form.states[i], j)]);
    let c = Mat::<f64>::from_fn(n_out, ns, |k, j| match interface.outputs.get(k) {
        None => f64::from(u8::from(k == j)),
        Some(Output::State(i)) => f64::from(u8::from(*i == j)),
        Some(Output::Algebraic(o)) => dw_x[(*o, j)],
    });
    // Column i of B and D: the response to a unit change of input i, made by the
    // residual of its defining row, `dF_r/du du = 1 · dF_r/du`.
    let dfdu = Mat::<f64>::from_fn(model.size(), ni, |r, i| {
        let (col, row) = interface.inputs[i];
        if r == row {
            jacobians.dfdy[(row, col)]
        } else {
            0.0
        }
    });
    let dw_u = jacobians.m.partial_piv_lu().solve(&dfdu);
    let b = Mat::<f64>::from_fn(ns, ni, |k, i| dw_u[(form.states[k], i)]);
    let d = Mat::<f64>::from_fn(n_out, ni, |k, i| match interface.outputs.get(k) {
        Some(Output::Algebraic(o)) => dw_u[(*o, i)],
        _ => 0.0,
    });
    let matrices = [&a, &b, &c, &d];
    if matrices
        .iter()
        .any(|m| m.col_iter().flat_map(|c| c.iter()).any(|v| !v.is_finite()))
    {
        return Err(Diagnostic::error(
            "E0750",
            format!("the linearization at t = {t} s is not finite"),
        ));
    }
    Ok(Linearization {
        time: t,
        states: form.states.iter().map(|&c| model.column_names[c].clone()).collect(),
        inputs: model.interface.inputs.clone(),
        outputs: if outputs_are_states {
            form.states.iter().map(|&c| model.column_names[c].clone()).collect()
        } else {
            model.interface.outputs.clone()
        },
        outputs_are_states,
        u: interface.inputs.iter().map(|&(col, _)| form.y[col]).collect(),
        x,
        a,
        b,
        c,
        d,
    })
}

/// The point a simulation to `t` reaches: its last row (after an event at `t`)
/// gives every unknown the model records and the discrete values.
fn simulated_point(
    model: &CompiledModel,
    native: Option<&Native>,
    p: &[f64],
    t: f64,
    options: &SimOptions,
) -> Result<(f64, Vec<f64>, Vec<f64>, Vec<f64>), Diagnostic> {
    let run = SimOptions {
        stop: Some(t),
        times: Some(vec![t]),
        outputs: Vec::new(),
        ..options.clone()
    };
    let result = simulation::simulate(model, native, p, &run).map_err(|stopped| stopped.diagnostic)?;
    let row = result.rows.last().ok_or_else(|| {
        Diagnostic::error(
            "E0750",
            format!("the simulation to {t} s recorded no point to linearize at"),
        )
    })?;
    let value = |name: &str| result.column_index(name).map(|k| row[k]);
    let y = model.column_names.iter().map(|n| value(n).unwrap_or(0.0)).collect();
    let discrete = model
        .discrete
        .iter()
        .map(|(name, _)| {
            value(name)
                .ok_or_else(|| Diagnostic::error("E0750", format!("the simulation recorded no value of `{name}`")))
        })
        .collect::<Result<_, _>>()?;
    Ok((t, y, vec![0.0; model.size()], discrete))
}

/// The point initialization reaches at the start.
fn initial_point(
    model: &CompiledModel,
    native: Option<&Native>,
    p: &[f64],
    t0: f64,
    options: &SimOptions,
) -> Result<(f64, Vec<f64>, Vec<f64>, Vec<f64>), Diagnostic> {
    let span = options.stop.unwrap_or(model.experiment.stop) - t0;
    let mut sys = System::new(model, native, p.to_vec());
    let (y0, yp0) = crate::init::initial_guess(&mut sys, t0, span)?;
    let rtol = options.tolerance.unwrap_or(model.experiment.tolerance);
    let ida_options = IdaOptions {
        rtol,
        atol: options.atol.or(model.experiment.atol).unwrap_or(rtol * 1e-2),
        ..IdaOptions::default()
    };
    let mut ida = Ida::new(sys, t0, &y0, &yp0, &ida_options).map_err(|e| solver_error(model, e))?;
    crate::init::consistent(&mut ida, t0, span)?;
    Ok((t0, ida.y().to_vec(), ida.yp().to_vec(), ida.system().state.d.clone()))
}

/// Solves the ODE form at `(t, x)` from the guess `(y, y')`, with the relations
/// taken at the guess and again at the solution.
fn point_at(form: &mut OdeForm, t: f64, x: &[f64], y: &[f64], yp: &[f64]) -> Result<(), Diagnostic> {
    let failed = |why: String| Diagnostic::error("E0750", format!("no operating point at t = {t} s: {why}"));
    form.sys.set_relations(t, y, yp);
    form.set_point(y, yp);
    form.solve(t, x).map_err(failed)?;
    let (y, yp) = (form.y.clone(), form.yp.clone());
    form.sys.set_relations(t, &y, &yp);
    form.set_point(&y, &yp);
    form.solve(t, x).map_err(failed)
}

/// The Newton matrix of the ODE form and `dF/dy`, dense, at its current point.
struct Jacobians {
    m: Mat<f64>,
    dfdy: Mat<f64>,
}

fn jacobians_of(form: &mut OdeForm, t: f64) -> Result<Jacobians, Diagnostic> {
    let model = form.sys.model;
    let n = model.size();
    let nnz = model.row_index.len();
    let (y, yp) = (form.y.clone(), form.yp.clone());
    let (mut j0, mut j1) = (vec![0.0; nnz], vec![0.0; nnz]);
    DaeSystem::jacobian(&mut form.sys, t, &y, &yp, 0.0, &mut j0);
    DaeSystem::jacobian(&mut form.sys, t, &y, &yp, 1.0, &mut j1);
    let mut m = Mat::<f64>::zeros(n, n);
    let mut dfdy = Mat::<f64>::zeros(n, n);
    for c in 0..n {
        for k in model.col_start[c]..model.col_start[c + 1] {
            let r = model.row_index[k];
            dfdy[(r, c)] = j0[k];
            m[(r, c)] = if model.differential[c] { j1[k] - j0[k] } else { j0[k] };
        }
    }
    if m.col_iter().flat_map(|c| c.iter()).any(|v| !v.is_finite()) {
        return Err(Diagnostic::error(
            "E0750",
            format!("the Jacobian is not finite at t = {t} s"),
        ));
    }
    Ok(Jacobians { m, dfdy })
}

/// Newton's method on `x' = f(x) = 0` with `A` as its matrix, from `x`; the steady
/// states, with `form` and `jacobians` at that point.
fn steady(
    form: &mut OdeForm,
    jacobians: &mut Jacobians,
    t: f64,
    mut x: Vec<f64>,
    options: &SimOptions,
) -> Result<Vec<f64>, Diagnostic> {
    let model = form.sys.model;
    let rtol = options.tolerance.unwrap_or(model.experiment.tolerance);
    let atol = options.atol.or(model.experiment.atol).unwrap_or(rtol * 1e-2);
    for _ in 0..STEADY_ITERATIONS {
        let dw_x = state_responses(&form.states, jacobians);
        let ns = form.states.len();
        let a = Mat::<f64>::from_fn(ns, ns, |i, j| dw_x[(form.states[i], j)]);
        let f = Mat::<f64>::from_fn(ns, 1, |i, _| form.yp[form.states[i]]);
        let dx = a.partial_piv_lu().solve(&f);
        if (0..ns).any(|i| !dx[(i, 0)].is_finite()) {
            return Err(Diagnostic::error(
                "E0750",
                "no isolated steady state: A is singular there (a free integrator or rigid-body motion)",
            )
            .with_help("linearize at a time instead: `--at TIME`"));
        }
        let mut norm: f64 = 0.0;
        for (i, xi) in x.iter_mut().enumerate() {
            *xi -= dx[(i, 0)];
            norm = norm.max(dx[(i, 0)].abs() / (rtol * xi.abs() + atol));
        }
        let (y, yp) = (form.y.clone(), form.yp.clone());
        point_at(form, t, &x, &y, &yp)?;
        *jacobians = jacobians_of(form, t)?;
        if norm <= 1e-3 {
            return Ok(x);
        }
    }
    Err(Diagnostic::error(
        "E0750",
        format!("Newton's method found no steady state in {STEADY_ITERATIONS} iterations"),
    )
    .with_help("start it nearer one with `initial equations der(x) = 0`, or linearize at a time: `--at TIME`"))
}

/// `dw/dx`: column `j` is the response of every unknown of the ODE form to a unit
/// change of state `j`, `-M⁻¹ dF/dx_j`.
fn state_responses(states: &[usize], jacobians: &Jacobians) -> Mat<f64> {
    let n = jacobians.m.nrows();
    let rhs = Mat::<f64>::from_fn(n, states.len(), |r, j| -jacobians.dfdy[(r, states[j])]);
    jacobians.m.partial_piv_lu().solve(&rhs)
}

/// An output of the linear model: a state, or an algebraic column of the ODE form.
enum Output {
    State(usize),
    Algebraic(usize),
}

/// The model's inputs (each its column and defining row) and outputs.
struct Interface {
    inputs: Vec<(usize, usize)>,
    outputs: Vec<Output>,
}

impl Interface {
    fn of(model: &CompiledModel, states: &[usize]) -> Result<Interface, Diagnostic> {
        // Errors point at the declaration.
        let declared = |d: Diagnostic, name: &str| match model.outputs.iter().find(|o| o.name == name) {
            Some(o) => d.at(o.span, "declared here"),
            None => d,
        };
        let column = |name: &str, kind: &str| {
            model.column_names.iter().position(|c| c == name).ok_or_else(|| {
                let d = Diagnostic::error(
                    "E0750",
                    format!("{kind} `{name}` changes only at events (a discrete variable): it has no linearization"),
                );
                declared(d, name)
            })
        };
        // Entries per row, to find the rows that read one unknown only.
        let mut per_row = vec![0usize; model.size()];
        for &r in &model.row_index {
            per_row[r] += 1;
        }
        let inputs = model
            .interface
            .inputs
            .iter()
            .map(|name| {
                let col = column(name, "input")?;
                if model.differential[col] {
                    let d = Diagnostic::error(
                        "E0750",
                        format!("input `{name}` is a state of the model: its derivative appears in the equations"),
                    );
                    return Err(declared(d, name));
                }
                let row = (model.col_start[col]..model.col_start[col + 1])
                    .map(|k| model.row_index[k])
                    .find(|&r| per_row[r] == 1)
                    .ok_or_else(|| {
                        let d = Diagnostic::error(
                            "E0750",
                            format!("input `{name}` is not given by an equation of time and parameters alone"),
                        )
                        .with_help(
                            "an input for linearization is set by one equation such as `u = 0` or `u = sin(time)`",
                        );
                        declared(d, name)
                    })?;
                Ok((col, row))
            })
            .collect::<Result<_, _>>()?;
        let outputs = model
            .interface
            .outputs
            .iter()
            .map(|name| {
                let col = column(name, "output")?;
                Ok(match states.iter().position(|&s| s == col) {
                    Some(i) => Output::State(i),
                    None => Output::Algebraic(col),
                })
            })
            .collect::<Result<_, _>>()?;
        Ok(Interface { inputs, outputs })
    }
}
