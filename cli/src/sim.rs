//! One simulation run: the compiled model as an IDA problem, consistent
//! initialization, the event loop (scheduled time events and located state events)
//! and the sampled results.

use ehac_compiler::expr::CmpOp;
use ehac_compiler::lower::BranchTrigger;
use ehac_compiler::tape::{Inputs, Tape};
use ehac_compiler::CompiledModel;
use ehac_dsl::Diagnostic;
use ehac_jit::NativeTape;
use ehac_solver::{DaeSystem, Ida, IdaOptions, LinearSolverKind, SolverError, SolverStats, Sparsity, StepOutcome};

use crate::{init, params};

/// Settings of one run; `None` takes the model's `experiment` value.
#[derive(Clone, Debug, Default)]
pub struct SimOptions {
    pub start: Option<f64>,
    pub stop: Option<f64>,
    pub interval: Option<f64>,
    pub tolerance: Option<f64>,
    pub linear_solver: LinearSolverKind,
    /// Output name patterns (`*` matches any run of characters); empty: all outputs.
    pub outputs: Vec<String>,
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
struct Program<'m> {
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
    fn eval(&mut self, inp: &Inputs) -> &[f64] {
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
    roots: Program<'m>,
    /// The relation behind each root function.
    root_relations: Vec<usize>,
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

    /// The value each relation has at this point, from its zero-crossing function
    /// (state events) or the clock (time events).
    pub(crate) fn evaluate_relations(&mut self, t: f64, y: &[f64], yp: &[f64]) -> Vec<bool> {
        let g = self.roots.eval(&self.state.inputs(t, y, yp));
        self.model
            .relations
            .iter()
            .map(|rel| {
                let g = match (rel.root, rel.time_event) {
                    (Some(k), _) => g[k],
                    (None, Some((at, rising))) => {
                        let t_event = params::eval(self.model, at, &self.state.p);
                        if rising {
                            t - t_event
                        } else {
                            t_event - t
                        }
                    }
                    (None, None) => 0.0,
                };
                compare(rel.op, g)
            })
            .collect()
    }
}

fn compare(op: CmpOp, g: f64) -> bool {
    op.apply(g, 0.0)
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

struct Recorder {
    /// The output tape cut to the selected outputs and what they read.
    tape: Tape,
    regs: Vec<f64>,
    values: Vec<f64>,
    time: Vec<f64>,
    rows: Vec<Vec<f64>>,
}

impl Recorder {
    fn record(&mut self, ida: &Ida<System>, t: f64) {
        let inp = ida.system().inputs(t, ida.y(), ida.yp());
        self.tape.eval(&inp, &mut self.regs, &mut self.values);
        self.time.push(t);
        self.rows.push(self.values.clone());
    }
}

/// More rounds than this at one instant means the model's events never settle.
const MAX_EVENT_ITERATIONS: usize = 20;
/// This many state events in a row, each closer than `CHATTER_SPAN` of the run to
/// the previous one, is chattering.
const CHATTER_EVENTS: usize = 200;
const CHATTER_SPAN: f64 = 1e-9;

/// Discrete-time bookkeeping of a run: clocks, `when` conditions, chattering.
struct Events {
    /// Index of each clock's next tick.
    next_tick: Vec<u64>,
    clock_start: Vec<f64>,
    clock_period: Vec<f64>,
    /// Value of each `when` condition after the last event.
    conditions: Vec<bool>,
    condition_regs: Vec<f64>,
    condition_out: Vec<f64>,
    branch_regs: Vec<Vec<f64>>,
    branch_out: Vec<Vec<f64>>,
    close_events: usize,
    last_state_event: f64,
    count: usize,
}

impl Events {
    fn new(model: &CompiledModel, p: &[f64], t0: f64) -> Result<Self, Diagnostic> {
        let clock_start: Vec<f64> = model.clocks.iter().map(|c| params::eval(model, c.start, p)).collect();
        let clock_period: Vec<f64> = model.clocks.iter().map(|c| params::eval(model, c.period, p)).collect();
        if let Some(bad) = clock_period.iter().position(|&period| !(period > 0.0)) {
            let span = model
                .whens
                .iter()
                .flatten()
                .find(|b| b.trigger == BranchTrigger::Clock(bad))
                .map(|b| b.span);
            let mut d = Diagnostic::error(
                "E0711",
                format!(
                    "a `sample` period must be positive, this one is {} s",
                    clock_period[bad]
                ),
            );
            if let Some(span) = span {
                d = d.at(span, "in this `when`");
            }
            return Err(d);
        }
        // The first tick at or after the start of the run.
        let next_tick = clock_start
            .iter()
            .zip(&clock_period)
            .map(|(&s, &period)| if t0 <= s { 0 } else { ((t0 - s) / period).ceil() as u64 })
            .collect();
        Ok(Events {
            next_tick,
            clock_start,
            clock_period,
            conditions: vec![false; model.conditions.outputs.len()],
            condition_regs: model.conditions.scratch(),
            condition_out: vec![0.0; model.conditions.outputs.len()],
            branch_regs: model.whens.iter().flatten().map(|b| b.tape.scratch()).collect(),
            branch_out: model
                .whens
                .iter()
                .flatten()
                .map(|b| vec![0.0; b.tape.outputs.len()])
                .collect(),
            close_events: 0,
            last_state_event: f64::NEG_INFINITY,
            count: 0,
        })
    }

    fn tick_time(&self, c: usize, k: u64) -> f64 {
        self.clock_start[c] + k as f64 * self.clock_period[c]
    }

    /// The next scheduled event after `t`: a relation with `time` or a clock tick.
    fn next_time_event(&self, sys: &System, t: f64) -> Option<f64> {
        let relations = sys
            .model
            .relations
            .iter()
            .filter_map(|r| r.time_event.map(|(at, _)| params::eval(sys.model, at, &sys.state.p)));
        let ticks = (0..self.next_tick.len()).map(|c| self.tick_time(c, self.next_tick[c]));
        relations
            .chain(ticks)
            .filter(|&te| te > t)
            .fold(None, |acc: Option<f64>, te| Some(acc.map_or(te, |a| a.min(te))))
    }

    /// Clocks that tick at `t` (advancing them past it).
    fn ticking(&mut self, t: f64) -> Vec<bool> {
        (0..self.next_tick.len())
            .map(|c| {
                let due = self.tick_time(c, self.next_tick[c]);
                let hit = (due - t).abs() <= 1e-12 * t.abs().max(self.clock_period[c]);
                if hit {
                    self.next_tick[c] += 1;
                }
                hit
            })
            .collect()
    }

    fn evaluate_conditions(&mut self, ida: &Ida<System>, t: f64) -> Vec<bool> {
        let sys = ida.system();
        sys.model.conditions.eval(
            &sys.inputs(t, ida.y(), ida.yp()),
            &mut self.condition_regs,
            &mut self.condition_out,
        );
        self.condition_out.iter().map(|&c| c != 0.0).collect()
    }
}

pub fn simulate(
    model: &CompiledModel,
    native: Option<&Native>,
    p: &[f64],
    options: &SimOptions,
) -> Result<SimResult, Diagnostic> {
    let exp = &model.experiment;
    let t0 = options.start.unwrap_or(exp.start);
    let t_end = options.stop.unwrap_or(exp.stop);
    let interval = options.interval.or(exp.interval).unwrap_or((t_end - t0) / 500.0);
    let rtol = options.tolerance.unwrap_or(exp.tolerance);
    if !(t_end > t0) || !(interval > 0.0) || !(rtol > 0.0) {
        return Err(Diagnostic::error(
            "E0701",
            format!("bad run settings: start {t0} s, stop {t_end} s, interval {interval} s, tolerance {rtol}"),
        )
        .with_help("stop must be after start, and interval and tolerance positive"));
    }
    let selected: Vec<usize> = (0..model.outputs.len())
        .filter(|&j| {
            options.outputs.is_empty() || options.outputs.iter().any(|pat| matches(pat, &model.outputs[j].name))
        })
        .collect();
    if selected.is_empty() {
        return Err(
            Diagnostic::error("E0702", format!("no variable matches `{}`", options.outputs.join(",")))
                .with_help("patterns use `*` as a wildcard, e.g. `c.*` or `*.v`"),
        );
    }
    crate::limits::check_run(model, p, (t0, t_end, interval), selected.len())?;
    let mut events = Events::new(model, p, t0)?;
    let mut sys = System::new(model, native, p.to_vec());
    let (y0, yp0) = init::initial_guess(&mut sys, t0)?;
    let ida_options = IdaOptions {
        rtol,
        atol: rtol * 1e-2,
        linear_solver: options.linear_solver,
        ..IdaOptions::default()
    };
    let mut ida = Ida::new(sys, t0, &y0, &yp0, &ida_options).map_err(|e| solver_error(model, e))?;
    init::consistent(&mut ida, t0, interval.min(t_end - t0))?;
    events.conditions = events.evaluate_conditions(&ida, t0);

    let tape = model.output_tape.restricted(&selected);
    let mut rec = Recorder {
        regs: tape.scratch(),
        values: vec![0.0; selected.len()],
        tape,
        time: Vec::new(),
        rows: Vec::new(),
    };
    // Clocks that tick at the start act before the first output, like an initial event.
    if events
        .next_tick
        .iter()
        .enumerate()
        .any(|(c, &k)| events.tick_time(c, k) == t0)
    {
        handle_event(&mut ida, &mut rec, &mut events, t0, None, interval, false)?;
    } else {
        rec.record(&ida, t0);
    }
    let steps = ((t_end - t0) / interval).round().max(1.0) as usize;
    let mut k = 1;
    // The next time event is always armed as IDA's stop time, so the integrator
    // never steps past it.
    let arm = |ida: &mut Ida<System>, events: &Events, after: f64| -> Result<(), Diagnostic> {
        match events.next_time_event(ida.system(), after) {
            Some(te) if te <= t_end => ida.set_stop_time(te).map_err(|e| solver_error(model, e)),
            _ => {
                ida.clear_stop_time();
                Ok(())
            }
        }
    };
    arm(&mut ida, &events, t0)?;
    while k <= steps {
        let t_out = if k == steps { t_end } else { t0 + interval * k as f64 };
        match ida.step_to(t_out).map_err(|e| solver_error(model, e))? {
            StepOutcome::Reached { t } => {
                rec.record(&ida, t);
                k += 1;
            }
            StepOutcome::StopTime { t } => {
                handle_event(&mut ida, &mut rec, &mut events, t, None, interval, true)?;
                arm(&mut ida, &events, t)?;
                if reached(t, t_out) {
                    k += 1;
                }
            }
            StepOutcome::Root { t, roots } if !switches(ida.system(), &roots) => {
                // The crossing confirms a value the relation already took at the last
                // event (a zero it was sitting on): nothing happens here.
                if reached(t, t_out) {
                    k += 1;
                }
            }
            StepOutcome::Root { t, roots } => {
                chattering(model, &mut events, t, t_end - t0, &roots, ida.system())?;
                handle_event(&mut ida, &mut rec, &mut events, t, Some(&roots), interval, true)?;
                if reached(t, t_out) {
                    k += 1;
                }
            }
        }
    }
    let names = selected.iter().map(|&j| model.outputs[j].name.clone()).collect();
    let units = selected.iter().map(|&j| model.outputs[j].dim.to_string()).collect();
    let stats = ida.stats();
    Ok(SimResult {
        names,
        units,
        time: rec.time,
        rows: rec.rows,
        stats,
        events: events.count,
    })
}

/// Whether an event at `t` also completes the output step to `t_out`: output times
/// are `t0 + k interval`, so one can differ from an event time such as
/// `startTime + duration` by rounding only, and IDA refuses to step that little.
fn reached(t: f64, t_out: f64) -> bool {
    t_out - t <= 1e-12 * t.abs().max(t_out.abs())
}

/// Whether a root changes any relation's value.
fn switches(sys: &System, roots: &[i32]) -> bool {
    sys.root_relations
        .iter()
        .zip(roots)
        .any(|(&r, &dir)| dir != 0 && compare(sys.model.relations[r].op, f64::from(dir)) != sys.state.relations[r])
}

/// Reports a relation that fires again and again at nearly the same instant.
fn chattering(
    model: &CompiledModel,
    events: &mut Events,
    t: f64,
    span: f64,
    roots: &[i32],
    sys: &System,
) -> Result<(), Diagnostic> {
    if t - events.last_state_event < CHATTER_SPAN * span {
        events.close_events += 1;
    } else {
        events.close_events = 0;
    }
    events.last_state_event = t;
    if events.close_events < CHATTER_EVENTS {
        return Ok(());
    }
    let fired = sys
        .root_relations
        .iter()
        .zip(roots)
        .find(|(_, &d)| d != 0)
        .map(|(&r, _)| r);
    let mut d = Diagnostic::error(
        "E0710",
        format!(
            "chattering: {CHATTER_EVENTS} events within {:.1e} s near t = {t:.9} s",
            CHATTER_SPAN * span * CHATTER_EVENTS as f64
        ),
    );
    if let Some(span) = fired.and_then(|r| model.relation_spans.get(r).copied().flatten()) {
        d = d.at(span, "this condition keeps switching");
    }
    Err(d.with_help("the model switches back and forth without time passing: add hysteresis, a stick phase, or wrap a smooth expression in `noEvent`"))
}

/// Handles one event at `t`: records the state before (`record_before`), switches
/// relations, fires `when` branches (clock ticks, conditions that became true),
/// re-initializes, and repeats while relations or conditions keep changing; then
/// records the state after.
fn handle_event(
    ida: &mut Ida<System>,
    rec: &mut Recorder,
    events: &mut Events,
    t: f64,
    roots: Option<&[i32]>,
    interval: f64,
    record_before: bool,
) -> Result<(), Diagnostic> {
    if record_before {
        rec.record(ida, t);
    }
    events.count += 1;
    let model = ida.system().model;
    let mut fired = vec![false; model.relations.len()];
    {
        let sys = ida.system_mut();
        // A fired state relation takes the side its crossing goes to (its function is
        // about zero here, so its sign says nothing); a time event the value just after `t`.
        if let Some(roots) = roots {
            for (&r, &dir) in sys.root_relations.iter().zip(roots) {
                if dir != 0 {
                    fired[r] = true;
                    sys.state.relations[r] = compare(model.relations[r].op, f64::from(dir));
                }
            }
        }
        for (r, rel) in model.relations.iter().enumerate() {
            if let Some((at, rising)) = rel.time_event {
                let te = params::eval(model, at, &sys.state.p);
                let after = if rising { 1.0 } else { -1.0 };
                let g = if t == te {
                    after
                } else if rising {
                    t - te
                } else {
                    te - t
                };
                sys.state.relations[r] = compare(rel.op, g);
            }
        }
    }
    let ticking = events.ticking(t);
    ida.system_mut().state.pre = ida.system().state.d.clone();
    let mut first = true;
    let mut last_changed: Vec<usize> = Vec::new();
    for _ in 0..MAX_EVENT_ITERATIONS {
        let now = events.evaluate_conditions(ida, t);
        fire_branches(ida, events, &now, if first { &ticking } else { &[] })?;
        events.conditions = now;
        first = false;
        init::after_event(ida, t, interval)?;
        let (y, yp) = (ida.y().to_vec(), ida.yp().to_vec());
        let sys = ida.system_mut();
        let relations_now = sys.evaluate_relations(t, &y, &yp);
        // A relation that just fired sits at its zero, where IDA will not see it
        // leave: judge it by where the solution is heading instead.
        let h = 1e-6 * interval;
        let y_ahead: Vec<f64> = y.iter().zip(&yp).map(|(a, b)| a + h * b).collect();
        let relations_ahead = sys.evaluate_relations(t + h, &y_ahead, &yp);
        let mut changed = false;
        let mut changed_relations = Vec::new();
        for (r, rel) in model.relations.iter().enumerate() {
            let value = if fired[r] { relations_ahead[r] } else { relations_now[r] };
            if rel.root.is_some() && value != sys.state.relations[r] {
                sys.state.relations[r] = value;
                changed = true;
                changed_relations.push(r);
            }
        }
        let rising = events
            .evaluate_conditions(ida, t)
            .iter()
            .zip(&events.conditions)
            .any(|(&n, &o)| n && !o);
        last_changed = changed_relations;
        if !changed && !rising {
            let sys = ida.system_mut();
            sys.state.pre = sys.state.d.clone();
            rec.record(ida, t);
            return Ok(());
        }
    }
    let mut d = Diagnostic::error("E0705", format!("chattering: events do not settle at t = {t} s"))
        .with_note("relations or `when` conditions keep switching each other at the same instant");
    for (k, span) in last_changed
        .iter()
        .filter_map(|&r| model.relation_spans.get(r).copied().flatten())
        .enumerate()
    {
        d = if k == 0 {
            d.at(span, "this condition keeps switching")
        } else {
            d.with_label(span, "and this one")
        };
    }
    Err(d.with_help("the model has no consistent state on either side of this condition (a sliding mode): add hysteresis or a stick phase"))
}

/// Runs the `when` branches that fire: for each `when`, the first branch whose clock
/// ticks or whose condition has just become true; `reinit`s go into the solver's
/// state. Returns whether any acted.
fn fire_branches(
    ida: &mut Ida<System>,
    events: &mut Events,
    now: &[bool],
    ticking: &[bool],
) -> Result<bool, Diagnostic> {
    let model = ida.system().model;
    let t = ida.t();
    let mut acted = false;
    let mut index = 0;
    let mut y = ida.y().to_vec();
    let yp = ida.yp().to_vec();
    for when in &model.whens {
        let mut done = false;
        for branch in when {
            let k = index;
            index += 1;
            let fires = match branch.trigger {
                BranchTrigger::Clock(c) => ticking.get(c).copied().unwrap_or(false),
                BranchTrigger::Condition(o) => now[o] && !events.conditions[o],
            };
            if done || !fires {
                continue;
            }
            done = true;
            acted = true;
            let sys = ida.system_mut();
            branch.tape.eval(
                &sys.state.inputs(t, &y, &yp),
                &mut events.branch_regs[k],
                &mut events.branch_out[k],
            );
            let out = &events.branch_out[k];
            for (i, &slot) in branch.assigns.iter().enumerate() {
                sys.state.d[slot as usize] = out[i];
            }
            for (i, &(col, sign)) in branch.reinits.iter().enumerate() {
                y[col as usize] = sign * out[branch.assigns.len() + i];
            }
        }
    }
    if acted {
        ida.reinit(t, &y, &yp).map_err(|e| solver_error(model, e))?;
    }
    Ok(acted)
}

/// A solver failure as a diagnostic naming the time and the variable to blame.
pub fn solver_error(model: &CompiledModel, e: SolverError) -> Diagnostic {
    let name = |k: Option<usize>| k.and_then(|k| model.column_names.get(k)).cloned();
    match e {
        SolverError::Failed {
            t,
            message,
            worst_component,
            ..
        } => {
            let mut d = Diagnostic::error("E0703", format!("simulation failed at t = {t:.6e} s: {message}"));
            if let Some(v) = name(worst_component) {
                d = d.with_note(format!("the largest local error is in `{v}`"));
            }
            d.with_help(
                "check parameters and start values near that variable; a tighter tolerance can help stiff models",
            )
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
