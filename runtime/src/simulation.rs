//! A run in progress, one step at a time: [`Simulation`] initializes the model,
//! advances to any time with time events, clock ticks, located state events and
//! their `reinit`s handled on the way, takes new parameter values between steps
//! (as an event at that instant), and reads the outputs where it stands. A whole
//! run ([`simulate`]) is one `advance_to` the stop time: there is one event loop.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use ehac_compiler::tape::Tape;
use ehac_compiler::CompiledModel;
use ehac_dsl::Diagnostic;
use ehac_solver::{Ida, IdaOptions, StepOutcome};

use crate::driver::{self, Driver, HostDriver};
use crate::events::{handle_event, Events, Moment, Terminated};
use crate::sim::{
    compare, matches, not_a_number, reached, resolution, solver_error, Grid, Native, Recorder, Settings, SimOptions,
    SimResult, System,
};
use crate::{init, limits, params};

/// The code of the error a run stops with when [`SimOptions::interrupt`] is set.
pub const INTERRUPTED: &str = "E0715";

/// A run that stopped early: why, and the rows it recorded before.
pub struct Stopped {
    pub diagnostic: Diagnostic,
    pub partial: Option<SimResult>,
}

/// Runs one simulation from its start to its stop time.
pub fn simulate(
    model: &CompiledModel,
    native: Option<&Native>,
    p: &[f64],
    options: &SimOptions,
) -> Result<SimResult, Stopped> {
    let mut sim = Simulation::new(model, native, p, options)?;
    let stop = sim.settings.t_end;
    match sim.advance_to(stop) {
        Ok(()) => Ok(sim.into_result()),
        Err(diagnostic) => Err(sim.stopped(diagnostic)),
    }
}

/// A relation that a return to a step's start switched and that crosses back
/// within this many of the redone step's length is a sliding mode.
const SLIDING_STEPS: f64 = 10.0;

/// This many steps in a row, each shorter than `STALL` of the time reached (or
/// of the run), is a run that does not advance, wherever its outputs are.
const MAX_STALLED_STEPS: u64 = 10_000;
const STALL: f64 = 1e-12;

/// A simulation between its steps: the solver at a consistent point, the
/// discrete-time bookkeeping, and the rows recorded so far. After an error the
/// run cannot go on; its rows stay readable.
pub struct Simulation<'m> {
    model: &'m CompiledModel,
    driver: Box<dyn Driver<'m> + 'm>,
    events: Events,
    settings: Settings,
    /// The absolute tolerance of each unknown.
    atol: Vec<f64>,
    rec: Recorder<'m>,
    interrupt: Option<Arc<AtomicBool>>,
    /// The parameter values the run reads now.
    p: Vec<f64>,
    tunable: Vec<bool>,
    /// The point the current step starts from.
    start: Point,
    /// Steps in a row that hardly advanced.
    stalled: u64,
    last_event: Option<f64>,
    /// The last step start the run returned to because a relation disagreed
    /// with its function after the step.
    returned_to: Option<f64>,
    /// The relation the last return switched, its value, when, and the step redone.
    switched_back: Option<(usize, bool, f64, f64)>,
    /// The whole output tape and its scratch, for [`Simulation::outputs`].
    reader: Option<(Tape, Vec<f64>, Vec<f64>)>,
}

impl<'m> Simulation<'m> {
    /// Checks the settings, initializes the model consistently at the start time,
    /// handles the events due there and records the first row.
    pub fn new(
        model: &'m CompiledModel,
        native: Option<&'m Native>,
        p: &[f64],
        options: &SimOptions,
    ) -> Result<Simulation<'m>, Stopped> {
        Self::with_driver(model, native, p, options, false)
    }

    /// A run whose states the importer integrates (FMI Model Exchange): it sets
    /// the time and states ([`Simulation::set_continuous`]), reads derivatives and
    /// event indicators, and calls [`Simulation::event`] at events. The model
    /// needs an ODE form.
    pub fn exchange(
        model: &'m CompiledModel,
        native: Option<&'m Native>,
        p: &[f64],
        options: &SimOptions,
    ) -> Result<Simulation<'m>, Stopped> {
        Self::with_driver(model, native, p, options, true)
    }

    fn with_driver(
        model: &'m CompiledModel,
        native: Option<&'m Native>,
        p: &[f64],
        options: &SimOptions,
        host: bool,
    ) -> Result<Simulation<'m>, Stopped> {
        let early = |diagnostic| Stopped {
            diagnostic,
            partial: None,
        };
        let settings = Settings::new(model, options).map_err(early)?;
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
        limits::check_run(model, p, (grid.t0, grid.t_end, grid.interval), selected.len()).map_err(early)?;
        let rec = Recorder::new(model, selected, native.is_some());
        let (driver, events, atol) = start(model, native, p, &settings, host).map_err(early)?;
        let start = Point::of(&driver, resolution(settings.t_end - settings.t0));
        let mut sim = Simulation {
            model,
            driver,
            events,
            settings,
            atol,
            rec,
            interrupt: options.interrupt.clone(),
            p: p.to_vec(),
            tunable: params::tunable(model),
            start,
            stalled: 0,
            last_event: None,
            returned_to: None,
            switched_back: None,
            reader: None,
        };
        match sim.initial_events() {
            Ok(()) => Ok(sim),
            Err(diagnostic) => Err(sim.stopped(diagnostic)),
        }
    }

    /// The time the run stands at.
    pub fn time(&self) -> f64 {
        self.driver.t()
    }

    /// The stop time of the run's settings: `advance_to` goes no further.
    pub fn stop_time(&self) -> f64 {
        self.settings.t_end
    }

    /// Every output of the model (in the order of [`CompiledModel::outputs`]) at
    /// the current time, whichever the run records.
    pub fn outputs(&mut self) -> &[f64] {
        let model = self.model;
        let (tape, regs, out) = self.reader.get_or_insert_with(|| {
            let tape = model.output_tape.clone();
            let regs = tape.scratch();
            let out = vec![0.0; tape.outputs.len()];
            (tape, regs, out)
        });
        let d = &self.driver;
        tape.eval(&d.system().inputs(d.t(), d.y(), d.yp()), regs, out);
        out
    }

    /// The rows recorded so far, with the solver's statistics.
    pub fn result(&self) -> SimResult {
        SimResult {
            terminated: self.events.terminated.clone(),
            ..self.rec.result(self.driver.stats(), self.events.count)
        }
    }

    /// Set once a `terminate` ended the run: it advances no further.
    pub fn terminated(&self) -> Option<&Terminated> {
        self.events.terminated.as_ref()
    }

    fn into_result(mut self) -> SimResult {
        let terminated = self.events.terminated.take();
        SimResult {
            terminated,
            ..self.rec.into_result(self.driver.stats(), self.events.count)
        }
    }

    fn stopped(&self, diagnostic: Diagnostic) -> Stopped {
        let result = self.result();
        Stopped {
            diagnostic,
            partial: (!result.time.is_empty()).then_some(result),
        }
    }

    /// Takes new values of every parameter (derived ones evaluated) from now on:
    /// an event at the current time, so relations, `when` conditions and the
    /// algebraic unknowns follow them. A parameter that only acts at the start
    /// (a clock's timing, a start or nominal value) or that needs a new compile is
    /// refused.
    pub fn set_parameters(&mut self, p: &[f64]) -> Result<(), Diagnostic> {
        let model = self.model;
        if let Some(k) = (0..p.len()).find(|&k| p[k].to_bits() != self.p[k].to_bits() && !self.tunable[k]) {
            let info = &model.params[k];
            return Err(Diagnostic::error(
                "E0720",
                format!(
                    "`{}` cannot change during a run: it acts only when the run starts",
                    info.name
                ),
            )
            .at(info.span, "declared here")
            .with_note("it sets a clock's timing, a start or nominal value, or the model's structure")
            .with_help("set it before the run starts"));
        }
        self.p = p.to_vec();
        self.driver.system_mut().state.p = model.tape_parameters(p);
        let t = self.driver.t();
        let scale = self.settings.t_end - self.settings.t0;
        let at = Moment {
            t,
            roots: None,
            scale,
            step: self.start.step,
            t_end: self.settings.t_end,
        };
        let event_rows = self.settings.grid.event_rows();
        let before = event_rows && self.rec.last_time() != Some(t);
        handle_event(
            &mut self.driver,
            &mut self.rec,
            &mut self.events,
            &at,
            before,
            event_rows,
        )?;
        self.last_event = Some(t);
        self.start = Point::of(&self.driver, self.start.step);
        Ok(())
    }

    /// The importer's integrator, or an error for a run with a solver of its own.
    fn host(&mut self) -> Result<&mut HostDriver<'m>, Diagnostic> {
        self.driver
            .host()
            .ok_or_else(|| Diagnostic::error("E0701", "this run integrates with its own solver"))
    }

    /// The states the importer integrates, in the order of the model's
    /// differential columns.
    pub fn continuous_states(&mut self) -> Result<Vec<f64>, Diagnostic> {
        Ok(self.host()?.states().to_vec())
    }

    /// Moves the run to time `t` with the states `x` (given or kept), as the
    /// importer's integrator asks; the relations keep their values until the next
    /// [`Simulation::event`].
    pub fn set_continuous(&mut self, t: Option<f64>, x: Option<&[f64]>) -> Result<(), Diagnostic> {
        let host = self.host()?;
        if let Some(t) = t {
            host.set_time(t);
        }
        if let Some(x) = x {
            if x.len() != host.states().len() {
                return Err(Diagnostic::error(
                    "E0701",
                    format!("{} states given, the model has {}", x.len(), host.states().len()),
                ));
            }
            host.set_states(x);
        }
        Ok(())
    }

    /// The states' derivatives at the current time and states.
    pub fn derivatives(&mut self) -> Result<Vec<f64>, Diagnostic> {
        self.host()?.derivatives()
    }

    /// The zero-crossing functions there: a relation switches where one crosses zero.
    pub fn event_indicators(&mut self) -> Result<Vec<f64>, Diagnostic> {
        self.host()?.indicators()
    }

    /// After a step the importer accepted: a `reinit` that could not take the
    /// solution out of its `when` condition is found here (E0712), as after a
    /// step of ehac's own.
    pub fn completed_step(&mut self) -> Result<(), Diagnostic> {
        self.host()?.complete()?;
        let t = self.driver.t();
        self.events.check_exits(&mut self.driver, t)
    }

    /// An event at the current time, when a zero-crossing function is on the
    /// other side of its relation's value (the importer located its crossing), or
    /// a time event is due: relations switch,
    /// `when` branches fire and `reinit`s apply, as in a run of ehac's own. Whether
    /// the states changed, and the next time event.
    pub fn event(&mut self) -> Result<(bool, Option<f64>), Diagnostic> {
        let t = self.driver.t();
        let g = self.event_indicators()?;
        let sys = self.driver.system();
        let roots: Vec<i32> = sys
            .root_relations
            .iter()
            .zip(&g)
            .map(|(&r, &g)| {
                let crossed = compare(self.model.relations[r].op, g) != sys.state.relations[r];
                match crossed {
                    true if g > 0.0 => 1,
                    true if g < 0.0 => -1,
                    _ => 0,
                }
            })
            .collect();
        let crossed = roots.iter().any(|&r| r != 0);
        let timed = self.events.is_time_event(self.driver.system(), t);
        let x = self.continuous_states()?;
        if crossed || timed {
            let scale = self.settings.t_end - self.settings.t0;
            let at = Moment {
                t,
                roots: crossed.then_some(&roots[..]),
                scale,
                step: resolution(scale),
                t_end: self.settings.t_end,
            };
            handle_event(&mut self.driver, &mut self.rec, &mut self.events, &at, false, false)?;
        }
        let changed = self.continuous_states()? != x;
        let next = self.events.next_time_event(self.driver.system(), t);
        Ok((changed, next))
    }

    /// The events due at the start (clock ticks, conditions that become true
    /// right after it), like an initial event, then the first row.
    fn initial_events(&mut self) -> Result<(), Diagnostic> {
        let (t0, t_end) = (self.settings.t0, self.settings.t_end);
        let scale = t_end - t0;
        let ida = &mut self.driver;
        let events = &mut self.events;
        let grid = &mut self.settings.grid;
        let rec = &mut self.rec;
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
        self.start = Point::of(&self.driver, resolution(scale));
        Ok(())
    }

    /// Integrates to `until` (at most the stop time), recording the output times
    /// on the way; it stands at `until` after.
    pub fn advance_to(&mut self, until: f64) -> Result<(), Diagnostic> {
        let (t0, t_end) = (self.settings.t0, self.settings.t_end);
        let now = self.driver.t();
        if reached(now, until) || self.events.terminated.is_some() {
            return Ok(());
        }
        if !(until > now && (until <= t_end || reached(until, t_end))) {
            return Err(
                Diagnostic::error("E0701", format!("cannot advance from t = {now} s to t = {until} s"))
                    .with_help(format!("advance to a later time, up to the stop time ({t_end} s)")),
            );
        }
        let until = until.min(t_end);
        let scale = t_end - t0;
        let model = self.model;
        let event_rows = self.settings.grid.event_rows();
        let interrupt = self.interrupt.as_deref();
        let ida = &mut self.driver;
        let events = &mut self.events;
        let grid = &mut self.settings.grid;
        let rec = &mut self.rec;
        let rtol = self.settings.rtol;
        let atol = &self.atol;
        let start = &mut self.start;
        let returned_to = &mut self.returned_to;
        let switched_back = &mut self.switched_back;
        let last_event = &mut self.last_event;
        let stalled = &mut self.stalled;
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
                .map_or(until, |te| te.min(until));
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
                        if let Some((back, value, at, h)) = *switched_back {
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
            let tol: Vec<f64> = end.y.iter().zip(atol).map(|(v, a)| rtol * v.abs() + a).collect();
            let wrong = ida
                .system_mut()
                .disagreeing(t, (&end.y, &end.yp), &located, end.step, &tol);
            if !wrong.is_empty() {
                // The solution left a relation's zero during this step without a sign
                // change IDA could see: the relation switches where the step started,
                // and the step is taken again from there.
                if *returned_to == Some(start.t) {
                    return Err(sliding(model, start.t, &wrong));
                }
                *returned_to = Some(start.t);
                *switched_back = wrong.first().map(|&(r, value)| (r, value, start.t, t - start.t));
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
                if event_rows && *last_event == Some(start.t) {
                    rec.retract(start.t);
                }
                let before = event_rows && rec.last_time() != Some(start.t);
                handle_event(ida, rec, events, &at, before, event_rows)?;
                checked(ida, events, rec, grid, start.t)?;
                *last_event = Some(start.t);
                *start = Point::of(ida, start.step);
                if events.terminated.is_some() {
                    return Ok(());
                }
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
                    *last_event = Some(t);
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
            let h = t - start.t;
            if reached(t, until) || events.terminated.is_some() {
                *start = Point::of(ida, h.min(resolution(scale)));
                return Ok(());
            }
            *stalled = if h < STALL * t.abs().max(scale) {
                *stalled + 1
            } else {
                0
            };
            if *stalled > MAX_STALLED_STEPS {
                return Err(Diagnostic::error(
                "E0703",
                format!("simulation failed at t = {t:.6e} s: {MAX_STALLED_STEPS} steps in a row, each shorter than {STALL:.0e} of the time"),
            )
            .with_help("the solution needs ever smaller steps here: check the model near that time, or loosen the tolerance"));
            }
            *start = Point::of(ida, h.min(resolution(scale)));
        }
    }
}

/// A run's driver, its events and the absolute tolerance of each unknown.
type Started<'m> = (Box<dyn Driver<'m> + 'm>, Events, Vec<f64>);

/// The solver of a run at its consistent start, with the run's events and the
/// absolute tolerance of each unknown. Every solver starts from IDA's
/// initialization; an ODE solver, or the importer's (`host`), then takes over
/// from its point.
fn start<'m>(
    model: &'m CompiledModel,
    native: Option<&'m Native>,
    p: &[f64],
    settings: &Settings,
    host: bool,
) -> Result<Started<'m>, Diagnostic> {
    let (t0, t_end) = (settings.t0, settings.t_end);
    let scale = t_end - t0;
    let events = Events::new(model, p, t0)?;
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
    init::consistent(&mut ida, t0, scale)?;
    let atol = atol_vector.unwrap_or_else(|| vec![settings.atol; model.size()]);
    let driver: Box<dyn Driver<'m> + 'm> = match settings.solver.ode_method(settings.step, settings.linear_solver) {
        _ if host => Box::new(HostDriver::new(&ida, native, p, &ida_options, scale)?),
        None => Box::new(ida),
        Some(method) => Box::new(driver::ode_driver(&ida, native, p, method, &ida_options, scale)?),
    };
    Ok((driver, events, atol))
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

/// Whether a root changes any relation's value.
fn switches(sys: &System, roots: &[i32]) -> bool {
    sys.root_relations
        .iter()
        .zip(roots)
        .any(|(&r, &dir)| dir != 0 && compare(sys.model.relations[r].op, f64::from(dir)) != sys.state.relations[r])
}
