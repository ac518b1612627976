//! One simulation run: the compiled model as an IDA problem, consistent
//! initialization, the step loop (scheduled time events and located state events,
//! handled in `events`) and the results, recorded at the output times by
//! interpolation so that the output grid never changes the steps taken.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use ehac_compiler::tape::{Inputs, Tape};
use ehac_compiler::CompiledModel;
use ehac_dsl::Diagnostic;
use ehac_jit::NativeTape;
use ehac_solver::{DaeSystem, Ida, IdaOptions, LinearSolverKind, SolverError, SolverStats, Sparsity, StepOutcome};

use crate::driver::{Driver, Solver};
pub use crate::events::Terminated;
use crate::events::{handle_event, Events, Moment};
pub(crate) use crate::relations::compare;
use crate::{driver, init, params};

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
    /// A result read back from a CSV file (units unknown, no solver statistics).
    pub fn from_table(table: &crate::compare::Table) -> SimResult {
        let rows = (0..table.time.len())
            .map(|k| table.columns.iter().map(|c| c[k]).collect())
            .collect();
        SimResult {
            names: table.names.clone(),
            units: vec![String::new(); table.names.len()],
            time: table.time.clone(),
            rows,
            stats: SolverStats::default(),
            events: 0,
            terminated: None,
        }
    }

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
        match self.native {
            Some(code) => code.eval(inp, &mut self.scratch, out),
            None => self.tape.eval(inp, &mut self.scratch, out),
        }
    }

    /// The outputs, in the program's own buffer.
    pub(crate) fn eval(&mut self, inp: &Inputs) -> &[f64] {
        match self.native {
            Some(code) => code.eval(inp, &mut self.scratch, &mut self.out),
            None => self.tape.eval(inp, &mut self.scratch, &mut self.out),
        }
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
    pub(crate) fn new(model: &'m CompiledModel, native: Option<&'m Native>, p: Vec<f64>) -> Self {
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
    /// The output each value of `tape` is.
    selected: Vec<usize>,
    regs: Vec<f64>,
    values: Vec<f64>,
    y: Vec<f64>,
    yp: Vec<f64>,
    time: Vec<f64>,
    rows: Vec<Vec<f64>>,
}

impl Recorder<'_> {
    /// Records the solver's current state at `t`.
    pub fn record<'m>(&mut self, ida: &impl Driver<'m>, t: f64) -> Result<(), Diagnostic> {
        let inp = ida.system().inputs(t, ida.y(), ida.yp());
        self.tape.eval(&inp, &mut self.regs, &mut self.values);
        self.push(ida, t)
    }

    /// Records the solution at `t` inside the last step, interpolated by IDA.
    fn record_between<'m>(&mut self, ida: &mut impl Driver<'m>, t: f64) -> Result<(), Diagnostic> {
        ida.solution_at(t, &mut self.y, &mut self.yp)?;
        let inp = ida.system().inputs(t, &self.y, &self.yp);
        self.tape.eval(&inp, &mut self.regs, &mut self.values);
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

/// A variable that is NaN or infinite at `t`, with the equations whose residual
/// is not finite there either, else where it is `declared`.
fn not_a_number<'m>(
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
struct Grid {
    t0: f64,
    t_end: f64,
    interval: f64,
    times: Option<Vec<f64>>,
    next: usize,
}

impl Grid {
    /// The next output time still to record.
    fn peek(&self) -> Option<f64> {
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

    fn advance(&mut self) {
        self.next += 1;
    }

    /// Whether rows before and after each event are recorded.
    fn event_rows(&self) -> bool {
        self.times.is_none()
    }
}

/// The run's settings, checked.
struct Settings {
    t0: f64,
    t_end: f64,
    rtol: f64,
    atol: f64,
    linear_solver: LinearSolverKind,
    solver: Solver,
    step: Option<f64>,
    grid: Grid,
}

impl Settings {
    fn new(model: &CompiledModel, options: &SimOptions) -> Result<Settings, Diagnostic> {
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
    fn atol_vector(&self, model: &CompiledModel, p: &[f64]) -> Result<Option<Vec<f64>>, Diagnostic> {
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

/// The code of the error a run stops with when [`SimOptions::interrupt`] is set.
pub const INTERRUPTED: &str = "E0715";

/// A run that stopped early: why, and the rows it recorded before.
pub struct Stopped {
    pub diagnostic: Diagnostic,
    pub partial: Option<SimResult>,
}

pub fn simulate(
    model: &CompiledModel,
    native: Option<&Native>,
    p: &[f64],
    options: &SimOptions,
) -> Result<SimResult, Stopped> {
    let early = |diagnostic| Stopped {
        diagnostic,
        partial: None,
    };
    let mut settings = Settings::new(model, options).map_err(early)?;
    let selected: Vec<usize> = (0..model.outputs.len())
        .filter(|&j| {
            let out = &model.outputs[j];
            match out.hidden {
                false => options.outputs.is_empty() || options.outputs.iter().any(|pat| matches(pat, &out.name)),
                true => options.outputs.iter().any(|pat| *pat == out.name),
            }
        })
        .collect();
    if selected.is_empty() {
        return Err(early(
            Diagnostic::error("E0702", format!("no variable matches `{}`", options.outputs.join(",")))
                .with_help("patterns use `*` as a wildcard, e.g. `c.*` or `*.v`"),
        ));
    }
    let grid = &settings.grid;
    crate::limits::check_run(model, p, (grid.t0, grid.t_end, grid.interval), selected.len()).map_err(early)?;
    let tape = model.output_tape.restricted(&selected);
    let mut rec = Recorder {
        model,
        selected: selected.clone(),
        regs: tape.scratch(),
        values: vec![0.0; selected.len()],
        tape,
        y: vec![0.0; model.size()],
        yp: vec![0.0; model.size()],
        time: Vec::new(),
        rows: Vec::new(),
    };
    let mut stats = SolverStats::default();
    let mut events_count = 0;
    let mut terminated = None;
    let outcome = run(
        model,
        native,
        p,
        &mut settings,
        options.interrupt.as_deref(),
        &mut rec,
        &mut stats,
        (&mut events_count, &mut terminated),
    );
    let result = SimResult {
        names: selected.iter().map(|&j| model.outputs[j].name.clone()).collect(),
        units: selected.iter().map(|&j| model.outputs[j].dim.to_string()).collect(),
        time: rec.time,
        rows: rec.rows,
        stats,
        events: events_count,
        terminated,
    };
    match outcome {
        Ok(()) => Ok(result),
        Err(diagnostic) => Err(Stopped {
            diagnostic,
            partial: (!result.time.is_empty()).then_some(result),
        }),
    }
}

/// A relation that a return to a step's start switched and that crosses back
/// within this many of the redone step's length is a sliding mode.
const SLIDING_STEPS: f64 = 10.0;

/// This many steps in a row, each shorter than `STALL` of the time reached (or
/// of the run), is a run that does not advance, wherever its outputs are.
const MAX_STALLED_STEPS: u64 = 10_000;
const STALL: f64 = 1e-12;

/// Initializes and integrates to the stop time (or a `terminate`), recording
/// into `rec`; `stats`, the event count and the termination are kept current so
/// that a failed run still reports them.
#[allow(clippy::too_many_arguments)]
fn run(
    model: &CompiledModel,
    native: Option<&Native>,
    p: &[f64],
    settings: &mut Settings,
    interrupt: Option<&AtomicBool>,
    rec: &mut Recorder,
    stats: &mut SolverStats,
    (event_count, terminated): (&mut usize, &mut Option<Terminated>),
) -> Result<(), Diagnostic> {
    let (t0, t_end) = (settings.t0, settings.t_end);
    let scale = t_end - t0;
    let mut events = Events::new(model, p, t0)?;
    if let Some(h) = settings.step {
        events.check_step(model, h, t0)?;
    }
    let mut sys = System::new(model, native, p.to_vec());
    let (y0, yp0) = init::initial_guess(&mut sys, t0, scale)?;
    let atol_vector = settings.atol_vector(model, p)?;
    let ida_options = IdaOptions {
        rtol: settings.rtol,
        atol: settings.atol,
        atol_vector: atol_vector.clone(),
        linear_solver: settings.linear_solver,
        ..IdaOptions::default()
    };
    let mut ida = Ida::new(sys, t0, &y0, &yp0, &ida_options).map_err(|e| solver_error(model, e))?;
    // Every solver starts from IDA's consistent initialization.
    init::consistent(&mut ida, t0, scale)?;
    let atol = atol_vector.unwrap_or_else(|| vec![settings.atol; model.size()]);
    let result = match settings.solver.ode_method(settings.step, settings.linear_solver) {
        None => {
            let result = integrate(&mut ida, &mut events, settings, &atol, interrupt, rec);
            *stats = ida.stats();
            result
        }
        Some(method) => {
            let mut ode = driver::ode_driver(&ida, native, p, method, &ida_options, scale)?;
            drop(ida);
            let result = integrate(&mut ode, &mut events, settings, &atol, interrupt, rec);
            *stats = ode.stats();
            result
        }
    };
    *event_count = events.count;
    *terminated = events.terminated.take();
    result
}

/// Integrates from the consistent start to the stop time; `atol` is the absolute
/// tolerance of each unknown.
fn integrate<'m>(
    ida: &mut impl Driver<'m>,
    events: &mut Events,
    settings: &mut Settings,
    atol: &[f64],
    interrupt: Option<&AtomicBool>,
    rec: &mut Recorder,
) -> Result<(), Diagnostic> {
    let model = ida.system().model;
    let (t0, t_end) = (settings.t0, settings.t_end);
    let scale = t_end - t0;
    let grid = &mut settings.grid;
    events.conditions = events.literal_conditions(ida, t0);
    let event_rows = grid.event_rows();
    let after = events.evaluate_conditions(ida, t0);
    let rising = after.iter().zip(&events.conditions).any(|(&n, &o)| n && !o);
    if !rising {
        // A condition that falls right after the start fires when it next rises.
        events.conditions = after;
    }
    // Clocks that tick at the start, and conditions that become true right after
    // it, act before the first output, like an initial event.
    if events.ticks_at(t0) || rising {
        let at = Moment {
            t: t0,
            roots: None,
            scale,
            step: resolution(scale),
            t_end,
        };
        handle_event(ida, rec, events, &at, false, event_rows)?;
        if event_rows {
            grid.advance();
        }
    }
    record_through(ida, rec, grid, t0, true)?;
    checked(ida, events, rec, grid, t0)?;
    if events.terminated.is_some() {
        return Ok(());
    }
    let mut stalled = 0;
    let mut last_event: Option<f64> = None;
    // The point the current step starts from, and the last such point the run
    // returned to because a relation disagreed with its function after the step.
    let mut start = Point::of(ida, resolution(scale));
    let mut returned_to: Option<f64> = None;
    // The relation the last return switched, its value, when, and the step redone.
    let mut switched_back: Option<(usize, bool, f64, f64)> = None;
    loop {
        if interrupt.is_some_and(|flag| flag.load(Ordering::Relaxed)) {
            return Err(Diagnostic::error(
                INTERRUPTED,
                format!("interrupted at t = {} s", ida.t()),
            ));
        }
        // The next time event, or the stop time, is always armed as IDA's stop
        // time, so the integrator never steps past it.
        let stop = events
            .next_time_event(ida.system(), ida.t())
            .map_or(t_end, |te| te.min(t_end));
        ida.set_stop_time(stop)?;
        let outcome = ida.step_one(t_end)?;
        let mut located = vec![false; model.relations.len()];
        let mut restart = false;
        let (t, event) = match outcome {
            StepOutcome::Reached { t } => (t, None),
            StepOutcome::StopTime { t } => {
                let timed = events.is_time_event(ida.system(), t);
                (t, timed.then_some(None))
            }
            StepOutcome::Root { t, roots } => {
                for (&r, &dir) in ida.system().root_relations.iter().zip(&roots) {
                    located[r] = dir != 0;
                    // Crossing straight back to the side the return left: each
                    // side drives the solution into the other.
                    if let Some((back, value, at, h)) = switched_back {
                        let side = compare(model.relations[r].op, f64::from(dir));
                        if r == back && dir != 0 && side != value && t - at < SLIDING_STEPS * h {
                            return Err(sliding(model, t, &[(r, side)]));
                        }
                    }
                }
                // A crossing that confirms a value the relation already took (a
                // zero it was sitting on) restarts IDA once the step is recorded,
                // so IDA does not find the same zero again right after it.
                restart = !switches(ida.system(), &roots);
                (t, (!restart).then_some(Some(roots)))
            }
        };
        if let Some(k) = ida.y().iter().position(|v| !v.is_finite()) {
            return Err(not_a_number(ida, &model.column_names[k], ida.y()[k], t, None));
        }
        let end = Point::of(ida, t - start.t);
        let tol: Vec<f64> = end
            .y
            .iter()
            .zip(atol)
            .map(|(v, a)| settings.rtol * v.abs() + a)
            .collect();
        let wrong = ida
            .system_mut()
            .disagreeing(t, (&end.y, &end.yp), &located, end.step, &tol);
        if !wrong.is_empty() {
            // The solution left a relation's zero during this step without a sign
            // change IDA could see: the relation switches where the step started,
            // and the step is taken again from there.
            if returned_to == Some(start.t) {
                return Err(sliding(model, start.t, &wrong));
            }
            returned_to = Some(start.t);
            switched_back = wrong.first().map(|&(r, value)| (r, value, start.t, t - start.t));
            ida.reinit(start.t, &start.y, &start.yp)?;
            let roots: Vec<i32> = ida
                .system()
                .root_relations
                .iter()
                .map(|&r| match wrong.iter().find(|w| w.0 == r) {
                    Some(&(_, value)) if compare(model.relations[r].op, 1.0) == value => 1,
                    Some(_) => -1,
                    None => 0,
                })
                .collect();
            let at = Moment {
                t: start.t,
                roots: Some(&roots),
                scale,
                step: start.step,
                t_end,
            };
            // An event at that instant recorded its state after with the relation
            // on the wrong side: that row is replaced.
            if event_rows && last_event == Some(start.t) {
                rec.retract(start.t);
            }
            let before = event_rows && rec.last_time() != Some(start.t);
            handle_event(ida, rec, events, &at, before, event_rows)?;
            checked(ida, events, rec, grid, start.t)?;
            if events.terminated.is_some() {
                return Ok(());
            }
            last_event = Some(start.t);
            start = Point::of(ida, start.step);
            continue;
        }
        // A failed `assert` stops the run where it first fails, with the rows
        // before; one the event makes fail, at the event.
        checked(ida, events, rec, grid, start.t)?;
        let at_event = event.is_some();
        match event {
            None => {
                record_through(ida, rec, grid, t, true)?;
                if restart {
                    ida.reinit(t, &end.y, &end.yp)?;
                } else {
                    events.check_exits(ida, t)?;
                }
            }
            Some(roots) => {
                record_through(ida, rec, grid, t, false)?;
                let at = Moment {
                    t,
                    roots: roots.as_deref(),
                    scale,
                    step: (t - start.t).min(resolution(scale)),
                    t_end,
                };
                // A root a rounding after the last event is that event's relation
                // leaving the side it crossed to (a bounce), or a crossing due at
                // the same instant: its state after replaces that event's.
                let again = last_event.filter(|&last| reached(t, last));
                if let Some(last) = again.filter(|_| event_rows) {
                    rec.retract(last);
                }
                handle_event(ida, rec, events, &at, event_rows && again.is_none(), event_rows)?;
                if let Some(last) = again.filter(|_| event_rows) {
                    rec.restamp(last);
                }
                last_event = Some(t);
                if event_rows {
                    // The rows before and after the event stand for an output time
                    // that falls on it.
                    while grid.peek().is_some_and(|g| reached(g, t)) {
                        grid.advance();
                    }
                } else {
                    record_through(ida, rec, grid, t, true)?;
                }
            }
        }
        if at_event {
            checked(ida, events, rec, grid, t)?;
        }
        if reached(t, t_end) || events.terminated.is_some() {
            return Ok(());
        }
        let h = t - start.t;
        stalled = if h < STALL * t.abs().max(scale) { stalled + 1 } else { 0 };
        if stalled > MAX_STALLED_STEPS {
            return Err(Diagnostic::error(
                "E0703",
                format!("simulation failed at t = {t:.6e} s: {MAX_STALLED_STEPS} steps in a row, each shorter than {STALL:.0e} of the time"),
            )
            .with_help("the solution needs ever smaller steps here: check the model near that time, or loosen the tolerance"));
        }
        start = Point::of(ida, h.min(resolution(scale)));
    }
}

/// A point of the solution: where a step starts, with the size of the step that
/// reached it (the local time scale the event logic looks ahead on).
struct Point {
    t: f64,
    y: Vec<f64>,
    yp: Vec<f64>,
    step: f64,
}

impl Point {
    fn of<'m>(ida: &impl Driver<'m>, step: f64) -> Point {
        Point {
            t: ida.t(),
            y: ida.y().to_vec(),
            yp: ida.yp().to_vec(),
            step,
        }
    }
}

/// Relations that disagree with their functions again after the run switched
/// them to agree at the same instant: neither side holds (a sliding mode).
fn sliding(model: &CompiledModel, t: f64, wrong: &[(usize, bool)]) -> Diagnostic {
    let mut d = Diagnostic::error(
        "E0705",
        format!("chattering: a relation cannot stay on either side at t = {t} s"),
    )
    .with_note("each side of this condition drives the solution back to the other one");
    if let Some(span) = wrong
        .iter()
        .find_map(|&(r, _)| model.relation_spans.get(r).copied().flatten())
    {
        d = d.at(span, "this condition keeps switching");
    }
    d.with_help("the model has no consistent state on either side of this condition (a sliding mode): add hysteresis or a stick phase")
}

/// Stops the run where an `assert` fails after the step from `since` (or the
/// event at `since`), with the rows recorded before that time.
fn checked<'m>(
    ida: &mut impl Driver<'m>,
    events: &mut Events,
    rec: &mut Recorder,
    grid: &mut Grid,
    since: f64,
) -> Result<(), Diagnostic> {
    match events.failed_assert(ida, since)? {
        None => Ok(()),
        Some((t, failed)) => {
            record_through(ida, rec, grid, t, false)?;
            Err(failed)
        }
    }
}

/// Records every output time up to the solver's time `t` (through it when
/// `inclusive`, short of it otherwise) from the last step; whether any was.
fn record_through<'m>(
    ida: &mut impl Driver<'m>,
    rec: &mut Recorder,
    grid: &mut Grid,
    t: f64,
    inclusive: bool,
) -> Result<bool, Diagnostic> {
    let mut any = false;
    while let Some(g) = grid.peek() {
        if reached(g, t) {
            if !inclusive {
                break;
            }
            rec.record(ida, g)?;
        } else if g < t {
            rec.record_between(ida, g)?;
        } else {
            break;
        }
        grid.advance();
        any = true;
    }
    Ok(any)
}

/// Whether time `t` also stands for `t_out`: output times are `t0 + k interval`,
/// so one can differ from an event time such as `startTime + duration` by
/// rounding only.
fn reached(t: f64, t_out: f64) -> bool {
    (t_out - t).abs() <= 1e-12 * t.abs().max(t_out.abs())
}

/// Whether a root changes any relation's value.
fn switches(sys: &System, roots: &[i32]) -> bool {
    sys.root_relations
        .iter()
        .zip(roots)
        .any(|(&r, &dir)| dir != 0 && compare(sys.model.relations[r].op, f64::from(dir)) != sys.state.relations[r])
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
