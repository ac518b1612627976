//! What happens at an event: relations take the side the solution moves into,
//! `when` branches fire, the solver restarts from a consistent point, and repeated
//! switching at one instant (chattering) or at ever shorter intervals (Zeno
//! behaviour) stops the run naming the condition.

use ehac_compiler::lower::BranchTrigger;
use ehac_compiler::CompiledModel;
use ehac_dsl::Diagnostic;

use crate::driver::Driver;
use crate::params;
use crate::sim::{compare, Recorder, System};

/// More rounds than this at one instant means the model's events never settle.
const MAX_EVENT_ITERATIONS: usize = 20;
/// This many state events in a row, each closer than `CHATTER_SPAN` of the run to
/// the previous one, is chattering.
const CHATTER_EVENTS: usize = 200;
const CHATTER_SPAN: f64 = 1e-9;
/// A `when` that fires this many times in a row, each interval shorter than the one
/// before, with the intervals' geometric sum ending before the stop time, is an
/// accumulation of events (the bouncing ball coming to rest).
const ZENO_EVENTS: usize = 20;

/// Discrete-time bookkeeping of a run: clocks, `when` conditions, chattering.
pub(crate) struct Events {
    /// Index of each clock's next tick.
    next_tick: Vec<u64>,
    clock_start: Vec<f64>,
    clock_period: Vec<f64>,
    /// Value of each `when` condition after the last event.
    pub conditions: Vec<bool>,
    condition_regs: Vec<f64>,
    condition_out: Vec<f64>,
    branch_regs: Vec<Vec<f64>>,
    branch_out: Vec<Vec<f64>>,
    close_events: usize,
    last_state_event: f64,
    /// The condition branch (in declaration order over all `when`s) that fired at
    /// the last events, and those events' times, for Zeno detection.
    accumulating: Option<usize>,
    firing_times: Vec<f64>,
    pub count: usize,
}

impl Events {
    pub fn new(model: &CompiledModel, p: &[f64], t0: f64) -> Result<Self, Diagnostic> {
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
            accumulating: None,
            firing_times: Vec::new(),
            count: 0,
        })
    }

    /// Refuses a fixed step `h` that does not put every clock tick from `t0` on a
    /// step boundary: a tick inside a step would cut it short and restart.
    pub fn check_step(&self, model: &CompiledModel, h: f64, t0: f64) -> Result<(), Diagnostic> {
        let whole = |v: f64| (v - v.round()).abs() <= 1e-9 * v.abs().max(1.0);
        for (c, (&start, &period)) in self.clock_start.iter().zip(&self.clock_period).enumerate() {
            if whole(period / h) && whole((start - t0) / h) {
                continue;
            }
            let mut d = Diagnostic::error(
                "E0719",
                format!("the fixed step {h} s does not divide the sample clock (start {start} s, period {period} s)"),
            )
            .with_note("with a fixed step, every sample time must be a step boundary");
            if let Some(b) = model
                .whens
                .iter()
                .flatten()
                .find(|b| b.trigger == BranchTrigger::Clock(c))
            {
                d = d.at(b.span, "this clock");
            }
            return Err(d.with_help(format!("choose a step of {period} s divided by a whole number")));
        }
        Ok(())
    }

    fn tick_time(&self, c: usize, k: u64) -> f64 {
        self.clock_start[c] + k as f64 * self.clock_period[c]
    }

    /// Whether a clock ticks at `t0`: such a tick acts before the first output,
    /// like an initial event.
    pub fn ticks_at(&self, t0: f64) -> bool {
        (0..self.next_tick.len()).any(|c| self.tick_time(c, self.next_tick[c]) == t0)
    }

    /// The next scheduled event after `t`: a relation with `time` or a clock tick.
    pub fn next_time_event(&self, sys: &System, t: f64) -> Option<f64> {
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

    /// Whether `t` is a scheduled event: a relation's time or a clock tick.
    pub fn is_time_event(&self, sys: &System, t: f64) -> bool {
        let relation = sys
            .model
            .relations
            .iter()
            .filter_map(|r| r.time_event.map(|(at, _)| params::eval(sys.model, at, &sys.state.p)))
            .any(|te| te == t);
        let tick = (0..self.next_tick.len()).any(|c| self.due(c, t));
        relation || tick
    }

    fn due(&self, c: usize, t: f64) -> bool {
        let due = self.tick_time(c, self.next_tick[c]);
        (due - t).abs() <= 1e-12 * t.abs().max(self.clock_period[c])
    }

    /// Clocks that tick at `t` (advancing them past it).
    fn ticking(&mut self, t: f64) -> Vec<bool> {
        (0..self.next_tick.len())
            .map(|c| {
                let hit = self.due(c, t);
                if hit {
                    self.next_tick[c] += 1;
                }
                hit
            })
            .collect()
    }

    pub fn evaluate_conditions<'m>(&mut self, ida: &impl Driver<'m>, t: f64) -> Vec<bool> {
        let sys = ida.system();
        sys.model.conditions.eval(
            &sys.inputs(t, ida.y(), ida.yp()),
            &mut self.condition_regs,
            &mut self.condition_out,
        );
        self.condition_out.iter().map(|&c| c != 0.0).collect()
    }

    /// Notes that condition branch `branch` fired at `t`; the accumulation point
    /// when its last firings come ever faster and would pile up before `t_end`.
    fn accumulation(&mut self, branch: usize, t: f64, t_end: f64) -> Option<f64> {
        if self.accumulating != Some(branch) {
            self.accumulating = Some(branch);
            self.firing_times.clear();
        }
        self.firing_times.push(t);
        if self.firing_times.len() > ZENO_EVENTS + 1 {
            self.firing_times.remove(0);
        }
        if self.firing_times.len() <= ZENO_EVENTS {
            return None;
        }
        let gaps: Vec<f64> = self.firing_times.windows(2).map(|w| w[1] - w[0]).collect();
        if gaps.windows(2).any(|g| !(g[1] < g[0])) || !(gaps[0] > 0.0) {
            return None;
        }
        let last = gaps[gaps.len() - 1];
        let ratio = (last / gaps[0]).powf(1.0 / (gaps.len() - 1) as f64);
        let t_inf = t + last * ratio / (1.0 - ratio);
        (ratio < 1.0 && t_inf <= t_end).then_some(t_inf)
    }
}

/// The relations of one event and the run's time scale, which sets how far the
/// solution is followed to see the side a relation at its zero moves into.
pub(crate) struct Moment<'a> {
    pub t: f64,
    /// IDA's root information (+1 rising, -1 falling, 0 none), for a state event.
    pub roots: Option<&'a [i32]>,
    pub scale: f64,
    pub t_end: f64,
}

/// Handles one event: records the state before (`record_before`), switches
/// relations, fires `when` branches (clock ticks, conditions that became true),
/// re-initializes, and repeats while relations or conditions keep changing; then
/// records the state after (`record_after`).
pub(crate) fn handle_event<'m>(
    ida: &mut impl Driver<'m>,
    rec: &mut Recorder,
    events: &mut Events,
    at: &Moment,
    record_before: bool,
    record_after: bool,
) -> Result<(), Diagnostic> {
    let t = at.t;
    if record_before {
        rec.record(ida, t)?;
    }
    events.count += 1;
    if at.roots.is_some() {
        chattering(events, ida.system(), at)?;
    }
    let model = ida.system().model;
    // The relations whose zero IDA located at this event.
    let mut crossed = vec![false; model.relations.len()];
    {
        let sys = ida.system_mut();
        // A fired state relation takes the side its crossing goes to (its function is
        // about zero here, so its sign says nothing); time events the side after `t`.
        if let Some(roots) = at.roots {
            for (&r, &dir) in sys.root_relations.iter().zip(roots) {
                if dir != 0 {
                    crossed[r] = true;
                    sys.state.relations[r] = compare(model.relations[r].op, f64::from(dir));
                }
            }
        }
        let time_relations = sys.time_relations(t);
        for (r, value) in time_relations {
            sys.state.relations[r] = value;
        }
    }
    let ticking = events.ticking(t);
    ida.system_mut().state.pre = ida.system().state.d.clone();
    let mut first = true;
    let mut last_changed: Vec<usize> = Vec::new();
    for _ in 0..MAX_EVENT_ITERATIONS {
        let now = events.evaluate_conditions(ida, t);
        let branch = fire_branches(ida, events, &now, if first { &ticking } else { &[] })?;
        events.conditions = now;
        if let Some(k) = branch.filter(|_| first) {
            zeno(model, events, k, at)?;
        }
        first = false;
        ida.after_event(t, at.scale)?;
        let (y, yp) = (ida.y().to_vec(), ida.yp().to_vec());
        let sys = ida.system_mut();
        let settled = sys.relations_after(t, &y, &yp, &crossed, at.scale);
        let mut changed_relations = Vec::new();
        for (r, rel) in model.relations.iter().enumerate() {
            if rel.root.is_some() && settled[r] != sys.state.relations[r] {
                sys.state.relations[r] = settled[r];
                changed_relations.push(r);
            }
        }
        let rising = events
            .evaluate_conditions(ida, t)
            .iter()
            .zip(&events.conditions)
            .any(|(&n, &o)| n && !o);
        let changed = !changed_relations.is_empty();
        last_changed = changed_relations;
        if !changed && !rising {
            let sys = ida.system_mut();
            sys.state.pre = sys.state.d.clone();
            if record_after {
                rec.record(ida, t)?;
            }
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

/// Reports a relation that fires again and again at nearly the same instant.
fn chattering(events: &mut Events, sys: &System, at: &Moment) -> Result<(), Diagnostic> {
    let t = at.t;
    if t - events.last_state_event < CHATTER_SPAN * at.scale {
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
        .zip(at.roots.unwrap_or_default())
        .find(|(_, &d)| d != 0)
        .map(|(&r, _)| r);
    let mut d = Diagnostic::error(
        "E0710",
        format!(
            "chattering: {CHATTER_EVENTS} events within {:.1e} s near t = {t:.9} s",
            CHATTER_SPAN * at.scale * CHATTER_EVENTS as f64
        ),
    );
    if let Some(span) = fired.and_then(|r| sys.model.relation_spans.get(r).copied().flatten()) {
        d = d.at(span, "this condition keeps switching");
    }
    Err(d.with_help("the model switches back and forth without time passing: add hysteresis, a stick phase, or wrap a smooth expression in `noEvent`"))
}

/// Stops a run whose `when` branch fires at ever shorter intervals that add up to
/// a finite time before the stop: past that point the model has no solution.
fn zeno(model: &CompiledModel, events: &mut Events, branch: usize, at: &Moment) -> Result<(), Diagnostic> {
    let Some(t_inf) = events.accumulation(branch, at.t, at.t_end) else {
        return Ok(());
    };
    let span = model.whens.iter().flatten().nth(branch).map(|b| b.span);
    let mut d = Diagnostic::error(
        "E0712",
        format!(
            "events accumulate: this `when` fired {ZENO_EVENTS} times at ever shorter intervals, the last at t = {:.9} s; they pile up at t = {t_inf:.9} s",
            at.t
        ),
    )
    .with_note("past an accumulation point (Zeno behaviour) the model has no solution to integrate");
    if let Some(span) = span {
        d = d.at(span, "fires ever faster");
    }
    Err(d.with_help("end the run before that time, or give the model a state that ends the switching (e.g. a ball at rest once its rebound speed is below a threshold)"))
}

/// Runs the `when` branches that fire: for each `when`, the first branch whose clock
/// ticks or whose condition has just become true; `reinit`s go into the solver's
/// state. Returns the last condition branch that fired (its index over all `when`s).
fn fire_branches<'m>(
    ida: &mut impl Driver<'m>,
    events: &mut Events,
    now: &[bool],
    ticking: &[bool],
) -> Result<Option<usize>, Diagnostic> {
    let model = ida.system().model;
    let t = ida.t();
    let mut acted = false;
    let mut condition_branch = None;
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
            if matches!(branch.trigger, BranchTrigger::Condition(_)) {
                condition_branch = Some(k);
            }
            let sys = ida.system_mut();
            branch.tape.eval(
                &sys.state.inputs(t, &y, &yp),
                &mut events.branch_regs[k],
                &mut events.branch_out[k],
            );
            let out = &events.branch_out[k];
            let names = branch
                .assigns
                .iter()
                .map(|&slot| model.discrete[slot as usize].0.clone())
                .chain(
                    branch
                        .reinits
                        .iter()
                        .map(|&(col, _)| model.column_names[col as usize].clone()),
                );
            if let Some((value, name)) = out.iter().zip(names).find(|(v, _)| !v.is_finite()) {
                return Err(Diagnostic::error(
                    "E0713",
                    format!("`{name}` becomes {value} at t = {t} s"),
                )
                .at(branch.span, "assigned in this `when`")
                .with_help("a division by zero or a function outside its domain: check the assignment's operands at that time"));
            }
            for (i, &slot) in branch.assigns.iter().enumerate() {
                sys.state.d[slot as usize] = out[i];
            }
            for (i, &(col, sign)) in branch.reinits.iter().enumerate() {
                y[col as usize] = sign * out[branch.assigns.len() + i];
            }
        }
    }
    if acted {
        ida.reinit(t, &y, &yp)?;
    }
    Ok(condition_branch)
}
