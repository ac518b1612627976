//! One simulation run: the compiled model as an IDA problem, consistent
//! initialization, the step loop (scheduled time events and located state events,
//! handled in `events`) and the results, recorded at the output times by
//! interpolation so that the output grid never changes the steps taken.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use ehac_compiler::tape::{Inputs, Tape};
use ehac_compiler::CompiledModel;
use ehac_dsl::Diagnostic;
use ehac_jit::NativeTape;
use ehac_solver::{DaeSystem, LinearSolverKind, SolverError, SolverStats, Sparsity};

use crate::driver::{Driver, Solver};
pub use crate::events::Terminated;
use crate::params;
pub(crate) use crate::relations::compare;

/// Settings of one run; `None` takes the model's `experiment` value.
#[derive(Clone, Debug, Default)]
pub struct SimOptions {
    pub start: Option<f64>,
    pub stop: Option<f64>,
    pub interval: Option<f64>,
    pub tolerance: Option<f64>,
    /// Absolute tolerance, scaled per unknown by its `nominal` attribute; `None`
    /// takes the experiment's `atol`, else `tolerance * 1e-2`.
    pub atol: Option<f64>,
    /// Record at these times (ascending, within the run) instead of every
    /// `interval`; rows before and after events are then not added.
    pub times: Option<Vec<f64>>,
    pub linear_solver: LinearSolverKind,
    /// The integrator; `None` takes the experiment's, else IDA.
    pub solver: Option<Solver>,
    /// A fixed step for an explicit method; `None` takes the experiment's, else
    /// the method adapts its step.
    pub step: Option<f64>,
    /// Output name patterns (`*` matches any run of characters); empty: all outputs.
    pub outputs: Vec<String>,
    /// Set from elsewhere (a Ctrl-C handler) to stop the run; the rows recorded
    /// so far come back with the error.
    pub interrupt: Option<Arc<AtomicBool>>,
}

/// Sampled results: one row per output time, plus a row before and after each event.
#[derive(Clone, Debug)]
pub struct SimResult {
    pub names: Vec<String>,
    pub units: Vec<String>,
    pub time: Vec<f64>,
    /// `rows[k][j]` is output `j` at `time[k]`.
    pub rows: Vec<Vec<f64>>,
    pub stats: SolverStats,
    pub events: usize,
    /// Set when a `terminate` ended the run before its stop time.
    pub terminated: Option<Terminated>,
}

impl SimResult {
    pub fn column_index(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let j = self.column_index(name)?;
        Some(self.rows.iter().map(|r| r[j]).collect())
    }

    pub fn final_value(&self, name: &str) -> Option<f64> {
        let j = self.column_index(name)?;
        self.rows.last().map(|r| r[j])
    }

    /// Linear interpolation at `t`; at an event time, the value after the event.
    pub fn value_at(&self, name: &str, t: f64) -> Option<f64> {
        let j = self.column_index(name)?;
        let k = self.time.partition_point(|&x| x <= t);
        if k == 0 {
            return self.rows.first().map(|r| r[j]);
        }
        if k >= self.time.len() {
            return self.rows.last().map(|r| r[j]);
        }
        let (t0, t1) = (self.time[k - 1], self.time[k]);
        let (y0, y1) = (self.rows[k - 1][j], self.rows[k][j]);
        if t1 == t0 {
            return Some(y1);
        }
        Some(y0 + (y1 - y0) * (t - t0) / (t1 - t0))
    }
}

/// Values the tapes read besides `t`, `y` and `y'`.
#[derive(Clone)]
pub(crate) struct State {
    pub p: Vec<f64>,
    pub relations: Vec<bool>,
    pub d: Vec<f64>,
    pub pre: Vec<f64>,
}

impl State {
    pub fn inputs<'a>(&'a self, t: f64, y: &'a [f64], yp: &'a [f64]) -> Inputs<'a> {
        Inputs {
            t,
            y,
            yp,
            p: &self.p,
            relations: &self.relations,
            d: &self.d,
            pre: &self.pre,
            cj: 0.0,
        }
    }
}

/// Native code for the programs IDA calls at every step (residual, Jacobian, zero
/// crossings), generated once per compilation and shared by every run.
pub struct Native {
    residual: NativeTape,
    jacobian: NativeTape,
    roots: NativeTape,
}

impl Native {
    pub fn compile(model: &CompiledModel) -> Result<Native, String> {
        let mut tapes = NativeTape::compile_all(&[&model.residual, &model.jacobian, &model.roots])?.into_iter();
        let mut next = || tapes.next().ok_or("native code for three tapes");
        Ok(Native {
            residual: next()?,
            jacobian: next()?,
            roots: next()?,
        })
    }
}

/// One program with its scratch space: native code where it was generated, the
/// tape interpreter otherwise. Both compute the same bits.
pub(crate) struct Program<'m> {
    tape: &'m Tape,
    native: Option<&'m NativeTape>,
    scratch: Vec<f64>,
    out: Vec<f64>,
}

impl<'m> Program<'m> {
    fn new(tape: &'m Tape, native: Option<&'m NativeTape>) -> Self {
        Program {
            tape,
            native,
            scratch: native.map_or_else(|| tape.scratch(), NativeTape::scratch),
            out: vec![0.0; tape.outputs.len()],
        }
    }

    fn eval_into(&mut self, inp: &Inputs, out: &mut [f64]) {
        evaluate(self.tape, self.native, inp, &mut self.scratch, out);
    }

    /// The outputs, in the program's own buffer.
    pub(crate) fn eval(&mut self, inp: &Inputs) -> &[f64] {
        evaluate(self.tape, self.native, inp, &mut self.scratch, &mut self.out);
        &self.out
    }
}

/// The compiled model as IDA sees it, with scratch space so evaluations allocate
/// nothing.
pub struct System<'m> {
    pub(crate) model: &'m CompiledModel,
    pub(crate) state: State,
    residual: Program<'m>,
    jacobian: Program<'m>,
    pub(crate) roots: Program<'m>,
    /// The relation behind each root function.
    pub(crate) root_relations: Vec<usize>,
    sparsity: Sparsity,
}

impl<'m> System<'m> {
    pub fn new(model: &'m CompiledModel, native: Option<&'m Native>, p: Vec<f64>) -> Self {
        let root_relations = model
            .relations
            .iter()
            .enumerate()
            .filter(|(_, r)| r.root.is_some())
            .map(|(i, _)| i)
            .collect();
        let d: Vec<f64> = model
            .discrete
            .iter()
            .map(|(_, start)| start.map_or(0.0, |e| params::eval(model, e, &p)))
            .collect();
        let p = model.tape_parameters(&p);
        System {
            model,
            state: State {
                relations: vec![false; model.relations.len()],
                pre: d.clone(),
                d,
                p,
            },
            residual: Program::new(&model.residual, native.map(|n| &n.residual)),
            jacobian: Program::new(&model.jacobian, native.map(|n| &n.jacobian)),
            roots: Program::new(&model.roots, native.map(|n| &n.roots)),
            root_relations,
            sparsity: Sparsity {
                col_start: model.col_start.clone(),
                row_index: model.row_index.clone(),
            },
        }
    }

    pub(crate) fn inputs<'a>(&'a self, t: f64, y: &'a [f64], yp: &'a [f64]) -> Inputs<'a> {
        self.state.inputs(t, y, yp)
    }

    /// Start values (0 where none) as `y`, zeros as `y'`: a state to evaluate at.
    pub fn start(&self) -> (Vec<f64>, Vec<f64>) {
        let y: Vec<f64> = self
            .model
            .start
            .iter()
            .map(|(s, _)| s.map_or(0.0, |e| params::eval(self.model, e, &self.state.p)))
            .collect();
        let yp = vec![0.0; y.len()];
        (y, yp)
    }

    /// Sets the discrete variables (and their values before the event) to `values`,
    /// in the order of [`CompiledModel::discrete`].
    pub fn set_discrete(&mut self, values: &[f64]) {
        self.state.d.copy_from_slice(values);
        self.state.pre.copy_from_slice(values);
    }

    /// Sets every relation to its value at `(t, y, y')`, as a run does at its start.
    pub fn set_relations(&mut self, t: f64, y: &[f64], yp: &[f64]) {
        self.state.relations = self.evaluate_relations(t, y, yp);
    }
}

impl DaeSystem for System<'_> {
    fn size(&self) -> usize {
        self.model.size()
    }

    fn differential(&self) -> Vec<bool> {
        self.model.differential.clone()
    }

    fn residual(&mut self, t: f64, y: &[f64], yp: &[f64], out: &mut [f64]) {
        self.residual.eval_into(&self.state.inputs(t, y, yp), out);
    }

    fn jacobian_sparsity(&self) -> &Sparsity {
        &self.sparsity
    }

    fn jacobian(&mut self, t: f64, y: &[f64], yp: &[f64], cj: f64, values: &mut [f64]) {
        let inp = Inputs {
            cj,
            ..self.state.inputs(t, y, yp)
        };
        self.jacobian.eval_into(&inp, values);
    }

    fn root_count(&self) -> usize {
        self.root_relations.len()
    }

    fn roots(&mut self, t: f64, y: &[f64], yp: &[f64], out: &mut [f64]) {
        let g = self.roots.eval(&self.state.inputs(t, y, yp));
        for (o, &r) in out.iter_mut().zip(&self.root_relations) {
            *o = g[self.model.relations[r].root.unwrap_or_default()];
        }
    }
}

/// Simple glob: `*` matches any run of characters; several patterns separated by commas.
pub fn matches(pattern: &str, name: &str) -> bool {
    let parts: Vec<&str> = pattern.split('*').collect();
    if parts.len() == 1 {
        return pattern == name;
    }
    let mut rest = name;
    for (i, part) in parts.iter().enumerate() {
        if i == 0 {
            let Some(r) = rest.strip_prefix(part) else { return false };
            rest = r;
        } else if i == parts.len() - 1 {
            return rest.ends_with(part);
        } else {
            let Some(pos) = rest.find(part) else { return false };
            rest = &rest[pos + part.len()..];
        }
    }
    true
}

/// The rows of a run, computed from the solver's state by the output tape cut
/// to the selected outputs; a value that is not a number stops the run.
pub(crate) struct Recorder<'m> {
    model: &'m CompiledModel,
    /// The output tape cut to the selected outputs and what they read.
    tape: Tape,
    /// Native code for `tape` when the model runs on native code: the same bits.
    native: Option<NativeTape>,
    /// The output each value of `tape` is.
    selected: Vec<usize>,
    regs: Vec<f64>,
    values: Vec<f64>,
    y: Vec<f64>,
    yp: Vec<f64>,
    time: Vec<f64>,
    rows: Vec<Vec<f64>>,
}

impl<'r> Recorder<'r> {
    /// Records the `selected` outputs (indices into [`CompiledModel::outputs`]).
    /// With `native`, the cut tape runs on native code too (where none can be
    /// made the interpreter computes the same bits).
    pub fn new(model: &'r CompiledModel, selected: Vec<usize>, native: bool) -> Self {
        let tape = model.output_tape.restricted(&selected);
        let native = native.then(|| NativeTape::compile(&tape).ok()).flatten();
        Recorder {
            model,
            regs: native.as_ref().map_or_else(|| tape.scratch(), NativeTape::scratch),
            values: vec![0.0; selected.len()],
            selected,
            tape,
            native,
            y: vec![0.0; model.size()],
            yp: vec![0.0; model.size()],
            time: Vec::new(),
            rows: Vec::new(),
        }
    }

    /// The rows so far as a result, with the run's statistics.
    pub fn result(&self, stats: SolverStats, events: usize) -> SimResult {
        self.shaped(self.time.clone(), self.rows.clone(), stats, events)
    }

    /// The rows as a result, moved out.
    pub fn into_result(mut self, stats: SolverStats, events: usize) -> SimResult {
        let (time, rows) = (std::mem::take(&mut self.time), std::mem::take(&mut self.rows));
        self.shaped(time, rows, stats, events)
    }

    fn shaped(&self, time: Vec<f64>, rows: Vec<Vec<f64>>, stats: SolverStats, events: usize) -> SimResult {
        let outputs = &self.model.outputs;
        SimResult {
            names: self.selected.iter().map(|&j| outputs[j].name.clone()).collect(),
            units: self.selected.iter().map(|&j| outputs[j].dim.to_string()).collect(),
            time,
            rows,
            stats,
            events,
            terminated: None,
        }
    }

    /// Records the solver's current state at `t`.
    pub fn record<'m>(&mut self, ida: &impl Driver<'m>, t: f64) -> Result<(), Diagnostic> {
        let inp = ida.system().inputs(t, ida.y(), ida.yp());
        self.eval(&inp);
        self.push(ida, t)
    }

    fn eval(&mut self, inp: &Inputs) {
        evaluate(&self.tape, self.native.as_ref(), inp, &mut self.regs, &mut self.values);
    }

    /// Records the solution at `t` inside the last step, interpolated by IDA.
    pub fn record_between<'m>(&mut self, ida: &mut impl Driver<'m>, t: f64) -> Result<(), Diagnostic> {
        ida.solution_at(t, &mut self.y, &mut self.yp)?;
        let inp = ida.system().inputs(t, &self.y, &self.yp);
        evaluate(&self.tape, self.native.as_ref(), &inp, &mut self.regs, &mut self.values);
        self.push(ida, t)
    }

    /// The time of the last row.
    pub fn last_time(&self) -> Option<f64> {
        self.time.last().copied()
    }

    /// Drops the last row if it is at `t`: a state after an event that the run
    /// corrected at the same instant.
    pub fn retract(&mut self, t: f64) {
        if self.last_time() == Some(t) {
            self.time.pop();
            self.rows.pop();
        }
    }

    /// Gives the last row the time `t`: a state after an event recorded a
    /// rounding after it stands for that instant.
    pub fn restamp(&mut self, t: f64) {
        if let Some(last) = self.time.last_mut() {
            *last = t;
        }
    }

    fn push<'m>(&mut self, ida: &impl Driver<'m>, t: f64) -> Result<(), Diagnostic> {
        if let Some(k) = self.values.iter().position(|v| !v.is_finite()) {
            let output = &self.model.outputs[self.selected[k]];
            return Err(not_a_number(ida, &output.name, self.values[k], t, Some(output.span)));
        }
        self.time.push(t);
        self.rows.push(self.values.clone());
        Ok(())
    }
}

/// Runs `tape` on its native code where there is some: the same bits either way.
fn evaluate(tape: &Tape, native: Option<&NativeTape>, inp: &Inputs, scratch: &mut [f64], out: &mut [f64]) {
    match native {
        Some(code) => code.eval(inp, scratch, out),
        None => tape.eval(inp, scratch, out),
    }
}

/// A variable that is NaN or infinite at `t`, with the equations whose residual
/// is not finite there either, else where it is `declared`.
pub(crate) fn not_a_number<'m>(
    ida: &impl Driver<'m>,
    name: &str,
    value: f64,
    t: f64,
    declared: Option<ehac_dsl::Span>,
) -> Diagnostic {
    let model = ida.system().model;
    let mut d = Diagnostic::error("E0714", format!("`{name}` is {value} at t = {t} s"));
    let mut residual = vec![0.0; model.size()];
    let inp = ida.system().inputs(t, ida.y(), ida.yp());
    let mut regs = model.residual.scratch();
    model.residual.eval(&inp, &mut regs, &mut residual);
    let bad = residual.iter().enumerate().filter(|(_, r)| !r.is_finite()).take(3);
    for (n, (row, value)) in bad.enumerate() {
        d = if n == 0 {
            d.at(model.row_spans[row], format!("this equation is {value} there"))
        } else {
            d.with_label(model.row_spans[row], "and this one")
        };
    }
    if let Some(span) = declared.filter(|_| d.primary.is_none()) {
        d = d.at(span, "declared here");
    }
    d.with_help("a division by zero or a function outside its domain (`sqrt` or `log` of a negative value): check the operands at that time")
}

/// The run's time resolution: its default output interval. Steps the event logic
/// takes off a point are scaled by it, so they depend on the run's span, never on
/// where its results are recorded.
pub(crate) fn resolution(span: f64) -> f64 {
    span / 500.0
}

/// The output times: every `interval` from the start and the stop time, or the
/// times asked for.
pub(crate) struct Grid {
    pub t0: f64,
    pub t_end: f64,
    pub interval: f64,
    times: Option<Vec<f64>>,
    next: usize,
}

impl Grid {
    /// The next output time still to record.
    pub(crate) fn peek(&self) -> Option<f64> {
        if let Some(times) = &self.times {
            return times.get(self.next).copied();
        }
        let t = self.t0 + self.interval * self.next as f64;
        if t < self.t_end && !reached(t, self.t_end) {
            return Some(t);
        }
        // The stop time once, when the last grid point falls short of it.
        let last = self.t0 + self.interval * (self.next as f64 - 1.0);
        (self.next == 0 || last < self.t_end && !reached(last, self.t_end)).then_some(self.t_end)
    }

    pub(crate) fn advance(&mut self) {
        self.next += 1;
    }

    /// Whether rows before and after each event are recorded.
    pub(crate) fn event_rows(&self) -> bool {
        self.times.is_none()
    }
}

/// The run's settings, checked.
pub(crate) struct Settings {
    pub t0: f64,
    pub t_end: f64,
    pub rtol: f64,
    pub atol: f64,
    pub linear_solver: LinearSolverKind,
    pub solver: Solver,
    pub step: Option<f64>,
    pub grid: Grid,
}

impl Settings {
    pub fn new(model: &CompiledModel, options: &SimOptions) -> Result<Settings, Diagnostic> {
        let exp = &model.experiment;
        let t0 = options.start.unwrap_or(exp.start);
        let t_end = options.stop.unwrap_or(exp.stop);
        let interval = options.interval.or(exp.interval).unwrap_or((t_end - t0) / 500.0);
        let rtol = options.tolerance.unwrap_or(exp.tolerance);
        let atol = options.atol.or(exp.atol).unwrap_or(rtol * 1e-2);
        if !(t_end > t0) || !(interval > 0.0) || !(rtol > 0.0) || !(atol > 0.0) {
            return Err(Diagnostic::error(
                "E0701",
                format!("bad run settings: start {t0} s, stop {t_end} s, interval {interval} s, tolerance {rtol}, atol {atol}"),
            )
            .with_help("stop must be after start, and interval and tolerances positive"));
        }
        let solver = match (&options.solver, &exp.solver) {
            (Some(solver), _) => solver.clone(),
            (None, Some((name, span))) => name
                .parse()
                .map_err(|why: String| Diagnostic::error("E0701", why).at(*span, "in the experiment"))?,
            (None, None) => Solver::Ida,
        };
        // The experiment's step goes with an explicit method only, so that another
        // solver chosen on the command line runs without it.
        let step = options
            .step
            .or(exp.step.filter(|_| matches!(solver, Solver::Explicit(_))));
        if let Some(h) = step {
            if !(h > 0.0 && h.is_finite()) || !matches!(solver, Solver::Explicit(_)) {
                return Err(
                    Diagnostic::error("E0701", format!("bad fixed step {h} s for solver `{solver}`"))
                        .with_help("a fixed step is a positive time, for an explicit method: dopri5 or erk:<TABLE>"),
                );
            }
        }
        if let Some(times) = &options.times {
            let ordered = times.windows(2).all(|w| w[0] < w[1]);
            let inside = times.iter().all(|&t| t >= t0 && t <= t_end);
            if times.is_empty() || !ordered || !inside {
                return Err(Diagnostic::error("E0701", "bad output times").with_help(format!(
                    "give ascending times between the start ({t0} s) and the stop ({t_end} s)"
                )));
            }
        }
        Ok(Settings {
            t0,
            t_end,
            rtol,
            atol,
            linear_solver: options.linear_solver,
            solver,
            step,
            grid: Grid {
                t0,
                t_end,
                interval,
                times: options.times.clone(),
                next: 0,
            },
        })
    }

    /// Absolute tolerances: `atol` scaled by each unknown's `nominal` magnitude.
    pub fn atol_vector(&self, model: &CompiledModel, p: &[f64]) -> Result<Option<Vec<f64>>, Diagnostic> {
        if model.nominal.iter().all(Option::is_none) {
            return Ok(None);
        }
        let mut atol = Vec::with_capacity(model.size());
        for (k, nominal) in model.nominal.iter().enumerate() {
            let scale = nominal.map_or(1.0, |e| params::eval(model, e, p).abs());
            if !(scale > 0.0 && scale.is_finite()) {
                return Err(Diagnostic::error(
                    "E0701",
                    format!("the nominal value of `{}` is {scale}", model.column_names[k]),
                )
                .with_help("a nominal value is the variable's typical magnitude: a positive number"));
            }
            atol.push(self.atol * scale);
        }
        Ok(Some(atol))
    }
}

/// Whether time `t` also stands for `t_out`: output times are `t0 + k interval`,
/// so one can differ from an event time such as `startTime + duration` by
/// rounding only.
pub(crate) fn reached(t: f64, t_out: f64) -> bool {
    (t_out - t).abs() <= 1e-12 * t.abs().max(t_out.abs())
}

/// A solver failure as a diagnostic naming the time and the variable to blame.
pub fn solver_error(model: &CompiledModel, e: SolverError) -> Diagnostic {
    let name = |k: Option<usize>| k.and_then(|k| model.column_names.get(k)).cloned();
    match e {
        SolverError::Failed {
            t,
            message,
            worst_component,
            non_finite_residual,
            ..
        } => {
            let mut d = Diagnostic::error("E0703", format!("simulation failed at t = {t:.6e} s: {message}"));
            if let Some(&span) = non_finite_residual.and_then(|row| model.row_spans.get(row)) {
                d = d.at(span, "this equation evaluates to NaN or infinity there");
            }
            if let Some(v) = name(worst_component) {
                d = d.with_note(format!("the largest local error is in `{v}`"));
            }
            let help = if non_finite_residual.is_some() {
                "a division by zero or a function outside its domain (`sqrt` or `log` of a negative value) in this equation: check the values it reads near that time"
            } else if message.starts_with("IDA_TOO_MUCH_WORK") {
                "the solution needs ever smaller steps here: check the model near that time, or loosen the tolerance"
            } else {
                "the solution changes faster than the steps can follow near that variable: a jump without an event, a singular point, or start values far from a solution; a tighter tolerance can help stiff models"
            };
            d.with_help(help)
        }
        SolverError::InitialConditions {
            t,
            message,
            worst_component,
            ..
        } => {
            let mut d = Diagnostic::error("E0704", format!("no consistent initial values at t = {t} s: {message}"));
            if let Some(k) = worst_component {
                if let Some(&span) = model.row_spans.get(k) {
                    d = d.at(span, "this equation has the largest residual");
                }
            }
            d.with_help("give start values closer to a solution, or add initial equations")
        }
        other => Diagnostic::error("E0700", format!("solver set-up failed: {other}")),
    }
}
