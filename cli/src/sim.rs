//! One simulation run: the compiled model as an IDA problem, consistent
//! initialization, the event loop (scheduled time events and located state events)
//! and the sampled results.

use ehac_compiler::expr::CmpOp;
use ehac_compiler::tape::Inputs;
use ehac_compiler::CompiledModel;
use ehac_dsl::Diagnostic;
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

/// The compiled model seen by IDA, with scratch space so evaluations allocate nothing.
pub(crate) struct System<'m> {
    pub model: &'m CompiledModel,
    pub p: Vec<f64>,
    pub relations: Vec<bool>,
    residual_regs: Vec<f64>,
    jacobian_regs: Vec<f64>,
    root_regs: Vec<f64>,
    /// Registers of `dF/dy` and `dF/dy'` per nonzero (`u32::MAX`: absent).
    jac_regs: Vec<(u32, u32)>,
    /// Root tape output per root function, and the relation it belongs to.
    root_relations: Vec<usize>,
    sparsity: Sparsity,
}

impl<'m> System<'m> {
    pub fn new(model: &'m CompiledModel, p: Vec<f64>) -> Self {
        let out = |o: Option<u32>| o.map_or(u32::MAX, |k| model.jacobian.outputs[k as usize]);
        let jac_regs = model.jac_entries.iter().map(|e| (out(e.dy), out(e.dyp))).collect();
        let root_relations = model.relations.iter().enumerate().filter(|(_, r)| r.root.is_some()).map(|(i, _)| i).collect();
        System {
            model,
            p,
            relations: vec![false; model.relations.len()],
            residual_regs: model.residual.scratch(),
            jacobian_regs: model.jacobian.scratch(),
            root_regs: model.roots.scratch(),
            jac_regs,
            root_relations,
            sparsity: Sparsity { col_start: model.col_start.clone(), row_index: model.row_index.clone() },
        }
    }

    pub fn inputs<'a>(&'a self, t: f64, y: &'a [f64], yp: &'a [f64]) -> Inputs<'a> {
        Inputs { t, y, yp, p: &self.p, relations: &self.relations }
    }

    /// `dF/dy` (with `cj = 0`) and `dF/dy'` values per nonzero, for initialization.
    pub fn jacobian_parts(&mut self, t: f64, y: &[f64], yp: &[f64], dy: &mut [f64], dyp: &mut [f64]) {
        let inp = Inputs { t, y, yp, p: &self.p, relations: &self.relations };
        self.model.jacobian.run(&inp, &mut self.jacobian_regs);
        for (k, &(a, b)) in self.jac_regs.iter().enumerate() {
            dy[k] = if a == u32::MAX { 0.0 } else { self.jacobian_regs[a as usize] };
            dyp[k] = if b == u32::MAX { 0.0 } else { self.jacobian_regs[b as usize] };
        }
    }

    /// The value each relation has at this point, from its zero-crossing function
    /// (state events) or the clock (time events).
    pub fn evaluate_relations(&mut self, t: f64, y: &[f64], yp: &[f64]) -> Vec<bool> {
        let inp = Inputs { t, y, yp, p: &self.p, relations: &self.relations };
        self.model.roots.run(&inp, &mut self.root_regs);
        self.model
            .relations
            .iter()
            .map(|rel| {
                let g = match (rel.root, rel.time_event) {
                    (Some(k), _) => self.root_regs[self.model.roots.outputs[k] as usize],
                    (None, Some((at, rising))) => {
                        let t_event = params::eval(self.model, at, &self.p);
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
        let inp = Inputs { t, y, yp, p: &self.p, relations: &self.relations };
        self.model.residual.eval(&inp, &mut self.residual_regs, out);
    }

    fn jacobian_sparsity(&self) -> &Sparsity {
        &self.sparsity
    }

    fn jacobian(&mut self, t: f64, y: &[f64], yp: &[f64], cj: f64, values: &mut [f64]) {
        let inp = Inputs { t, y, yp, p: &self.p, relations: &self.relations };
        self.model.jacobian.run(&inp, &mut self.jacobian_regs);
        let regs = &self.jacobian_regs;
        for (v, &(a, b)) in values.iter_mut().zip(&self.jac_regs) {
            let dy = if a == u32::MAX { 0.0 } else { regs[a as usize] };
            let dyp = if b == u32::MAX { 0.0 } else { regs[b as usize] };
            *v = dy + cj * dyp;
        }
    }

    fn root_count(&self) -> usize {
        self.root_relations.len()
    }

    fn roots(&mut self, t: f64, y: &[f64], yp: &[f64], out: &mut [f64]) {
        let inp = Inputs { t, y, yp, p: &self.p, relations: &self.relations };
        self.model.roots.run(&inp, &mut self.root_regs);
        for (o, &r) in out.iter_mut().zip(&self.root_relations) {
            let k = self.model.relations[r].root.unwrap_or_default();
            *o = self.root_regs[self.model.roots.outputs[k] as usize];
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

struct Recorder<'m> {
    model: &'m CompiledModel,
    selected: Vec<usize>,
    regs: Vec<f64>,
    all: Vec<f64>,
    time: Vec<f64>,
    rows: Vec<Vec<f64>>,
}

impl Recorder<'_> {
    fn record(&mut self, sys: &System, t: f64, y: &[f64], yp: &[f64]) {
        let inp = sys.inputs(t, y, yp);
        self.model.output_tape.eval(&inp, &mut self.regs, &mut self.all);
        self.time.push(t);
        self.rows.push(self.selected.iter().map(|&j| self.all[j]).collect());
    }
}

/// More events than this at one instant means the model chatters.
const MAX_EVENT_ITERATIONS: usize = 20;

pub fn simulate(model: &CompiledModel, p: &[f64], options: &SimOptions) -> Result<SimResult, Diagnostic> {
    let exp = &model.experiment;
    let t0 = options.start.unwrap_or(exp.start);
    let t_end = options.stop.unwrap_or(exp.stop);
    let interval = options.interval.or(exp.interval).unwrap_or((t_end - t0) / 500.0);
    let rtol = options.tolerance.unwrap_or(exp.tolerance);
    if !(t_end > t0) || !(interval > 0.0) || !(rtol > 0.0) {
        return Err(Diagnostic::error("E0701", format!("bad run settings: start {t0} s, stop {t_end} s, interval {interval} s, tolerance {rtol}"))
            .with_help("stop must be after start, and interval and tolerance positive"));
    }
    let selected: Vec<usize> = (0..model.outputs.len())
        .filter(|&j| options.outputs.is_empty() || options.outputs.iter().any(|pat| matches(pat, &model.outputs[j].name)))
        .collect();
    if selected.is_empty() {
        return Err(Diagnostic::error("E0702", format!("no variable matches `{}`", options.outputs.join(",")))
            .with_help("patterns use `*` as a wildcard, e.g. `c.*` or `*.v`"));
    }
    let mut sys = System::new(model, p.to_vec());
    let (y0, yp0) = init::initial_guess(&mut sys, t0)?;
    let ida_options = IdaOptions { rtol, atol: rtol * 1e-2, linear_solver: options.linear_solver, ..IdaOptions::default() };
    let mut ida = Ida::new(sys, t0, &y0, &yp0, &ida_options).map_err(|e| solver_error(model, e))?;
    init::consistent(&mut ida, t0, interval.min(t_end - t0))?;

    let mut rec = Recorder {
        model,
        selected: selected.clone(),
        regs: model.output_tape.scratch(),
        all: vec![0.0; model.outputs.len()],
        time: Vec::new(),
        rows: Vec::new(),
    };
    let snapshot = |ida: &Ida<System>| (ida.y().to_vec(), ida.yp().to_vec());
    let (y, yp) = snapshot(&ida);
    rec.record(ida.system(), t0, &y, &yp);

    let mut events = 0;
    let steps = ((t_end - t0) / interval).round().max(1.0) as usize;
    let mut k = 1;
    // The next time event is always armed as IDA's stop time, so the integrator
    // never steps past it.
    let arm = |ida: &mut Ida<System>, after: f64| -> Result<(), Diagnostic> {
        match next_time_event(ida.system(), after) {
            Some(te) if te <= t_end => ida.set_stop_time(te).map_err(|e| solver_error(model, e)),
            _ => {
                ida.clear_stop_time();
                Ok(())
            }
        }
    };
    arm(&mut ida, t0)?;
    while k <= steps {
        let t_out = if k == steps { t_end } else { t0 + interval * k as f64 };
        match ida.step_to(t_out).map_err(|e| solver_error(model, e))? {
            StepOutcome::Reached { t } => {
                let (y, yp) = snapshot(&ida);
                rec.record(ida.system(), t, &y, &yp);
                k += 1;
            }
            StepOutcome::StopTime { t } => {
                events += handle_event(&mut ida, &mut rec, t, None, interval)?;
                arm(&mut ida, t)?;
                if t >= t_out {
                    k += 1;
                }
            }
            StepOutcome::Root { t, roots } => {
                events += handle_event(&mut ida, &mut rec, t, Some(&roots), interval)?;
                if t >= t_out {
                    k += 1;
                }
            }
        }
    }
    let names = selected.iter().map(|&j| model.outputs[j].name.clone()).collect();
    let units = selected.iter().map(|&j| model.outputs[j].dim.to_string()).collect();
    let stats = ida.stats();
    Ok(SimResult { names, units, time: rec.time, rows: rec.rows, stats, events })
}

fn next_time_event(sys: &System, t: f64) -> Option<f64> {
    sys.model
        .relations
        .iter()
        .filter_map(|r| r.time_event.map(|(at, _)| params::eval(sys.model, at, &sys.p)))
        .filter(|&te| te > t)
        .fold(None, |acc: Option<f64>, te| Some(acc.map_or(te, |a| a.min(te))))
}

/// Records the state before the event, switches relations, finds consistent values
/// after it, records them, and repeats (event iteration) while relations that did
/// not fire change their value because of the jump.
fn handle_event(
    ida: &mut Ida<System>,
    rec: &mut Recorder,
    t: f64,
    roots: Option<&[i32]>,
    interval: f64,
) -> Result<usize, Diagnostic> {
    let (y, yp) = (ida.y().to_vec(), ida.yp().to_vec());
    rec.record(ida.system(), t, &y, &yp);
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
                    sys.relations[r] = compare(model.relations[r].op, f64::from(dir));
                }
            }
        }
        for (r, rel) in model.relations.iter().enumerate() {
            if let Some((at, rising)) = rel.time_event {
                let te = params::eval(model, at, &sys.p);
                let after = if rising { 1.0 } else { -1.0 };
                let g = if t == te { after } else if rising { t - te } else { te - t };
                sys.relations[r] = compare(rel.op, g);
            }
        }
    }
    for _ in 0..MAX_EVENT_ITERATIONS {
        init::after_event(ida, t, interval)?;
        let (y, yp) = (ida.y().to_vec(), ida.yp().to_vec());
        let sys = ida.system_mut();
        let now = sys.evaluate_relations(t, &y, &yp);
        let mut changed = false;
        for (r, rel) in model.relations.iter().enumerate() {
            if rel.root.is_some() && !fired[r] && now[r] != sys.relations[r] {
                sys.relations[r] = now[r];
                changed = true;
            }
        }
        if !changed {
            let (y, yp) = (ida.y().to_vec(), ida.yp().to_vec());
            rec.record(ida.system(), t, &y, &yp);
            return Ok(1);
        }
    }
    Err(Diagnostic::error("E0705", format!("event iteration does not settle at t = {t} s"))
        .with_note("relations keep switching each other at the same instant"))
}

/// A solver failure as a diagnostic naming the time and the variable to blame.
pub fn solver_error(model: &CompiledModel, e: SolverError) -> Diagnostic {
    let name = |k: Option<usize>| k.and_then(|k| model.column_names.get(k)).cloned();
    match e {
        SolverError::Failed { t, message, worst_component, .. } => {
            let mut d = Diagnostic::error("E0703", format!("simulation failed at t = {t:.6e} s: {message}"));
            if let Some(v) = name(worst_component) {
                d = d.with_note(format!("the largest local error is in `{v}`"));
            }
            d.with_help("check parameters and start values near that variable; a tighter tolerance can help stiff models")
        }
        SolverError::InitialConditions { t, message, worst_component, .. } => {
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
