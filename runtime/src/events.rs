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

/// The code of the error a failed `assert` stops the run with.
pub const ASSERTION_FAILED: &str = "E0721";

/// More rounds than this at one instant means the model's events never settle.
const MAX_EVENT_ITERATIONS: usize = 20;
/// This many state events in a row, each closer than `CHATTER_SPAN` of the time
/// (at least of a millionth of the run) to the previous one, is chattering; a fast
/// cycle of a long run is not.
const CHATTER_EVENTS: usize = 200;
const CHATTER_SPAN: f64 = 1e-9;
/// A `when` branch whose intervals between firings each shrink by at least this
/// ratio, until the last is `ZENO_SHRINK` of the first, with their geometric sum
/// ending before the stop time, is an accumulation of events (a bouncing ball
/// coming to rest). Intervals that shrink slowly (an accelerating shaft, a
/// sawtooth of rising frequency) or only for a while (a ball with a rest
/// threshold) are not.
const ZENO_RATIO: f64 = 0.99;
const ZENO_SHRINK: f64 = 1e-6;

/// The firings of one `when` branch, for Zeno detection.
#[derive(Clone, Copy, Default)]
struct Firings {
    last: Option<f64>,
    /// The last interval, and the first of the run of ever shorter ones it ends.
    gap: f64,
    first_gap: f64,
    /// How many intervals that run has.
    shrinking: usize,
}

/// A `when` branch that re-initialized the solution at a located crossing: its
/// condition, and the relations that crossed, with the magnitude of their
/// function right after the event.
struct Exit {
    branch: usize,
    condition: usize,
    watched: Vec<(usize, f64)>,
}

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
    /// By condition branch, in declaration order over all `when`s.
    firings: Vec<Firings>,
    /// Branches whose `reinit` must take the solution out of their condition.
    exits: Vec<Exit>,
    assert_regs: Vec<f64>,
    assert_out: Vec<f64>,
    /// Set by a `terminate` that fired: the run ends after this event.
    pub terminated: Option<Terminated>,
    pub count: usize,
}

/// A run ended by `terminate("message")` in a `when` that fired at `time`.
#[derive(Clone, Debug, PartialEq)]
pub struct Terminated {
    pub message: String,
    pub time: f64,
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
        // The first tick at or after the start of the run; one a rounding before
        // it is at the start (2.1 s / 0.3 s is 7.000000000000001).
        let next_tick = clock_start
            .iter()
            .zip(&clock_period)
            .map(|(&s, &period)| {
                let k = if t0 <= s { 0 } else { ((t0 - s) / period).ceil() as u64 };
                let earlier = s + k.saturating_sub(1) as f64 * period;
                if k > 0 && ticks_at(earlier, t0, period) {
                    k - 1
                } else {
                    k
                }
            })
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
            firings: vec![Firings::default(); model.whens.iter().flatten().count()],
            exits: Vec::new(),
            assert_regs: model.asserts.scratch(),
            assert_out: vec![0.0; model.asserts.outputs.len()],
            terminated: None,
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
        (0..self.next_tick.len()).any(|c| self.due(c, t0))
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
        ticks_at(self.tick_time(c, self.next_tick[c]), t, self.clock_period[c])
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

    /// The `when` conditions with every relation as written at `t` (`time > 0` is
    /// false at `t = 0`), not the side the solution moves into: what the
    /// conditions are compared with at the start of a run, so that one which
    /// becomes true right after the start fires there and one already true at
    /// the start does not, as in Modelica.
    /// `initial()` is false there: before the start nothing is initial, so a
    /// `when initial()` fires at the initial event.
    pub fn literal_conditions<'m>(&mut self, ida: &mut impl Driver<'m>, t: f64) -> Vec<bool> {
        let (y, yp) = (ida.y().to_vec(), ida.yp().to_vec());
        let sys = ida.system_mut();
        let literal = sys.evaluate_relations(t, &y, &yp);
        let after = std::mem::replace(&mut sys.state.relations, literal);
        let flag = sys.model.initial_flag.map(|k| (k as usize, sys.state.d[k as usize]));
        if let Some((k, _)) = flag {
            sys.state.d[k] = 0.0;
        }
        let conditions = self.evaluate_conditions(ida, t);
        let sys = ida.system_mut();
        sys.state.relations = after;
        if let Some((k, value)) = flag {
            sys.state.d[k] = value;
        }
        conditions
    }

    /// The first `assert` that fails at `(t, y, y')`, if any.
    fn failing(&mut self, sys: &System, t: f64, y: &[f64], yp: &[f64]) -> Option<usize> {
        let asserts = &sys.model.asserts;
        asserts.eval(&sys.inputs(t, y, yp), &mut self.assert_regs, &mut self.assert_out);
        self.assert_out.iter().position(|&c| c == 0.0 || c.is_nan())
    }

    /// An `assert` that fails at the solver's current point (after a step from
    /// `since`, or an event, `since` its time): the time it first fails, found
    /// by bisection on the step's interpolating polynomial, and the error.
    pub fn failed_assert<'m>(
        &mut self,
        ida: &mut impl Driver<'m>,
        since: f64,
    ) -> Result<Option<(f64, Diagnostic)>, Diagnostic> {
        let model = ida.system().model;
        if model.assert_info.is_empty() {
            return Ok(None);
        }
        let (mut lo, mut hi) = (since, ida.t());
        let Some(mut k) = self.failing(ida.system(), hi, ida.y(), ida.yp()) else {
            return Ok(None);
        };
        let (mut y, mut yp) = (vec![0.0; model.size()], vec![0.0; model.size()]);
        while hi - lo > 4.0 * f64::EPSILON * hi.abs().max(lo.abs()).max(f64::MIN_POSITIVE) {
            let mid = 0.5 * (lo + hi);
            ida.solution_at(mid, &mut y, &mut yp)?;
            match self.failing(ida.system(), mid, &y, &yp) {
                Some(j) => (hi, k) = (mid, j),
                None => lo = mid,
            }
        }
        let info = &model.assert_info[k];
        let d = Diagnostic::error(
            ASSERTION_FAILED,
            format!("assertion failed at t = {hi} s: {}", info.message),
        )
        .at(info.span, "this assertion");
        Ok(Some((hi, d)))
    }

    /// Notes that condition branch `branch` fired at `t`; the accumulation point
    /// when its firings come ever faster and would pile up before `t_end`.
    fn accumulation(&mut self, branch: usize, t: f64, t_end: f64) -> Option<f64> {
        let f = &mut self.firings[branch];
        let last = f.last.replace(t)?;
        let gap = t - last;
        if f.shrinking > 0 && gap > 0.0 && gap < ZENO_RATIO * f.gap {
            f.shrinking += 1;
        } else if f.gap > 0.0 && gap > 0.0 && gap < ZENO_RATIO * f.gap {
            (f.first_gap, f.shrinking) = (f.gap, 1);
        } else {
            f.shrinking = 0;
        }
        f.gap = gap;
        if f.shrinking == 0 || !(gap < ZENO_SHRINK * f.first_gap) {
            return None;
        }
        let ratio = (gap / f.first_gap).powf(1.0 / f.shrinking as f64);
        let t_inf = t + gap * ratio / (1.0 - ratio);
        (t_inf <= t_end).then_some(t_inf)
    }

    /// After the first step past an event whose `reinit` left its `when`
    /// condition true: an error if the solution moved further into it. The `when`
    /// cannot fire again before its condition falls, so the state passes through
    /// the boundary the `reinit` keeps it from (a ball whose rebound speed is too
    /// small to lift it, a state reset onto a boundary it keeps crossing).
    pub fn check_exits<'m>(&mut self, ida: &mut impl Driver<'m>, t: f64) -> Result<(), Diagnostic> {
        if self.exits.is_empty() {
            return Ok(());
        }
        let exits = std::mem::take(&mut self.exits);
        let now = self.evaluate_conditions(ida, t);
        let (y, yp) = (ida.y().to_vec(), ida.yp().to_vec());
        let sys = ida.system_mut();
        let g = sys.relation_functions(t, &y, &yp);
        let model = sys.model;
        let deeper = |&(r, g0): &(usize, f64)| {
            compare(model.relations[r].op, g[r]) == sys.state.relations[r] && g[r].abs() > 2.0 * g0
        };
        let Some(exit) = exits.iter().find(|e| now[e.condition] && e.watched.iter().any(deeper)) else {
            return Ok(());
        };
        let mut d = Diagnostic::error(
            "E0712",
            format!("events accumulate: after its `reinit`, this `when`'s condition is still true and the solution moves further into it at t = {t:.9} s"),
        )
        .with_note("the `when` cannot fire again before its condition falls: the state would pass through the boundary the `reinit` keeps it from (Zeno behaviour, or a `reinit` onto a boundary the solution keeps crossing)");
        if let Some(b) = model.whens.iter().flatten().nth(exit.branch) {
            d = d.at(b.span, "its `reinit` does not take the solution out");
        }
        Err(d.with_help("give the model a state that ends the switching (e.g. a ball at rest once its rebound speed is below a threshold), or end the run before that time"))
    }
}

/// The relations of one event and the run's time scale, which sets how far the
/// solution is followed to see the side a relation at its zero moves into.
pub(crate) struct Moment<'a> {
    pub t: f64,
    /// IDA's root information (+1 rising, -1 falling, 0 none), for a state event.
    pub roots: Option<&'a [i32]>,
    /// The run's span.
    pub scale: f64,
    /// The time scale the solution is resolved on here: the last step.
    pub step: f64,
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
    // A located root is a rounding on the far side of its zero: a branch guarded
    // by the relation (`if dp > 0 then sqrt(dp)`) may have no value there, and
    // the state before is then recorded with the relations it crossed switched.
    let mut before = record_before.then(|| rec.record(ida, t));
    if let (Some(Err(_)), Some(roots)) = (&before, at.roots) {
        let sys = ida.system_mut();
        let saved = sys.state.relations.clone();
        for (&r, &dir) in sys.root_relations.iter().zip(roots) {
            if dir != 0 {
                sys.state.relations[r] = compare(sys.model.relations[r].op, f64::from(dir));
            }
        }
        before = Some(rec.record(ida, t));
        ida.system_mut().state.relations = saved;
    }
    before.transpose()?;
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
    let mut reinitialized = Vec::new();
    let mut last_changed: Vec<usize> = Vec::new();
    for _ in 0..MAX_EVENT_ITERATIONS {
        let now = events.evaluate_conditions(ida, t);
        let fired = fire_branches(ida, events, &now, if first { &ticking } else { &[] })?;
        events.conditions = now;
        for &k in &fired {
            if first {
                zeno(model, events, k, at)?;
            }
            if !model
                .whens
                .iter()
                .flatten()
                .nth(k)
                .is_some_and(|b| b.reinits.is_empty())
            {
                reinitialized.push(k);
            }
        }
        first = false;
        ida.after_event(t, at.scale)?;
        let (y, yp) = (ida.y().to_vec(), ida.yp().to_vec());
        let sys = ida.system_mut();
        // The next round reads this round's discrete values as `pre`, and so do
        // the relations on them, whose functions are piecewise constant: IDA
        // never reports their change.
        let discrete_changed = sys.state.pre != sys.state.d;
        sys.state.pre = sys.state.d.clone();
        let settled = sys.relations_after(t, &y, &yp, &crossed, at.step);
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
        if !changed && !rising && !discrete_changed {
            watch_exits(ida, events, &reinitialized, &crossed);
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

/// Notes the branches that re-initialized the solution at this event's crossings
/// while their condition stays true, for [`Events::check_exits`] after the next
/// step; forgets those whose condition has fallen.
fn watch_exits<'m>(ida: &mut impl Driver<'m>, events: &mut Events, reinitialized: &[usize], crossed: &[bool]) {
    let model = ida.system().model;
    events.exits.retain(|e| events.conditions[e.condition]);
    let (t, y, yp) = (ida.t(), ida.y().to_vec(), ida.yp().to_vec());
    let g = ida.system_mut().relation_functions(t, &y, &yp);
    let watched: Vec<(usize, f64)> = (0..crossed.len())
        .filter(|&r| crossed[r])
        .map(|r| (r, g[r].abs()))
        .collect();
    if watched.is_empty() {
        return;
    }
    let branches: Vec<_> = model.whens.iter().flatten().collect();
    for &k in reinitialized {
        if let BranchTrigger::Condition(o) = branches[k].trigger {
            if events.conditions[o] {
                events.exits.push(Exit {
                    branch: k,
                    condition: o,
                    watched: watched.clone(),
                });
            }
        }
    }
}

/// Reports a relation that fires again and again at nearly the same instant.
fn chattering(events: &mut Events, sys: &System, at: &Moment) -> Result<(), Diagnostic> {
    let t = at.t;
    let close = CHATTER_SPAN * t.abs().max(1e-6 * at.scale);
    if t - events.last_state_event < close {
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
            close * CHATTER_EVENTS as f64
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
            "events accumulate: this `when` fires at ever shorter intervals, the last at t = {:.9} s; they pile up at t = {t_inf:.9} s",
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
/// state. Returns the condition branches that fired (their index over all `when`s).
fn fire_branches<'m>(
    ida: &mut impl Driver<'m>,
    events: &mut Events,
    now: &[bool],
    ticking: &[bool],
) -> Result<Vec<usize>, Diagnostic> {
    let model = ida.system().model;
    let t = ida.t();
    let mut acted = false;
    let mut condition_branches = Vec::new();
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
                condition_branches.push(k);
            }
            if let Some((message, _)) = &branch.terminate {
                events.terminated.get_or_insert(Terminated {
                    message: message.clone(),
                    time: t,
                });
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
    Ok(condition_branches)
}

/// Whether a clock's tick at `tick` is at `t`, up to roundoff in the tick's time.
fn ticks_at(tick: f64, t: f64, period: f64) -> bool {
    (tick - t).abs() <= 1e-12 * t.abs().max(period)
}
