//! One FMU instance: the model compiled from `resources/`, its parameters, and
//! the simulation once initialization has started. A parameter set before the
//! run is fixed is applied to the model (a new start follows); during the run,
//! to the simulation, as an event at the current time.

use std::path::Path;

use ehac::fmu::{self, Kind, Manifest, Variable};
use ehac::{Model, SimOptions, Simulation};

/// Where the instance is in FMI's state machine, as far as it matters here.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    Instantiated,
    Initializing,
    Stepping,
    Terminated,
    /// A step or initialization failed: only reading, reset and freeing remain.
    Failed,
}

pub struct Instance {
    /// Borrows `*model`: declared first, so dropped first (see [`Instance::start`]).
    sim: Option<Simulation<'static>>,
    model: Box<Model>,
    /// The model as instantiated, for `fmi2Reset`.
    instantiated: Model,
    variables: Vec<Variable>,
    options: SimOptions,
    pub phase: Phase,
    /// Model Exchange: the importer integrates the states.
    exchange: bool,
}

impl Instance {
    /// Compiles the FMU's model from `resources` (the directory, decoded from
    /// the location URI) and checks that it is the one `guid` names.
    pub fn new(resources: &Path, guid: &str, exchange: bool) -> Result<Instance, String> {
        let path = resources.join(fmu::MANIFEST);
        let text = std::fs::read_to_string(&path).map_err(|e| format!("cannot read `{}`: {e}", path.display()))?;
        let manifest = Manifest::parse(&text)?;
        if manifest.guid != guid {
            return Err(format!(
                "the FMU's GUID is {}, the importer asked for {guid}",
                manifest.guid
            ));
        }
        let model = manifest.load(resources).map_err(|e| e.render())?;
        if let (true, Err(why)) = (exchange, model.solvers()) {
            return Err(format!(
                "Model Exchange needs the model's ODE form, and this model has none ({why}): use the FMU for Co-Simulation"
            ));
        }
        let variables = fmu::layout(&model);
        Ok(Instance {
            sim: None,
            instantiated: model.clone(),
            model: Box::new(model),
            variables,
            options: SimOptions::default(),
            phase: Phase::Instantiated,
            exchange,
        })
    }

    pub fn setup(&mut self, tolerance: Option<f64>, start: f64, stop: Option<f64>) {
        self.sim = None;
        self.options = SimOptions {
            tolerance,
            start: Some(start),
            stop,
            // The importer reads values where the run stands; no rows are kept
            // but the first.
            times: Some(vec![start]),
            ..SimOptions::default()
        };
    }

    /// Starts the simulation if it is not running: initialization at the start
    /// time with the current parameters.
    fn start(&mut self) -> Result<&mut Simulation<'static>, String> {
        if self.sim.is_none() {
            let model: &Model = &self.model;
            // SAFETY: the simulation borrows the boxed model, whose heap address
            // never changes; the model is not changed or dropped while `sim` is
            // `Some` (every change first sets `sim` to `None`), and `sim` is
            // declared before `model`, so it is dropped first.
            let model: &'static Model = unsafe { &*(model as *const Model) };
            let sim = if self.exchange {
                model.exchange(&self.options)
            } else {
                model.start(&self.options)
            };
            let sim = sim.map_err(|e| e.render())?;
            self.sim = Some(sim);
        }
        self.sim
            .as_mut()
            .ok_or_else(|| "the simulation did not start".to_string())
    }

    pub fn exit_initialization(&mut self) -> Result<(), String> {
        match self.start() {
            Ok(_) => {
                self.phase = Phase::Stepping;
                Ok(())
            }
            Err(e) => {
                self.phase = Phase::Failed;
                Err(e)
            }
        }
    }

    fn variable(&self, vr: u32) -> Result<&Variable, String> {
        self.variables
            .get(vr as usize)
            .ok_or_else(|| format!("no variable has value reference {vr}"))
    }

    pub fn get_real(&mut self, vr: u32) -> Result<f64, String> {
        let variable = self.variable(vr)?.clone();
        match variable.kind {
            Kind::Output { index, .. } => {
                if self.exchange {
                    // The outputs read the point solved for the time and states set.
                    self.derivatives()?;
                }
                Ok(self.start()?.outputs()[index])
            }
            Kind::Parameter { index, .. } => Ok(match &self.sim {
                Some(sim) => sim.parameter_values()[index],
                None => self.model.parameter_values()[index],
            }),
            Kind::State { index } => Ok(self.states()?[index]),
            Kind::Derivative { index, .. } => Ok(self.derivatives()?[index]),
        }
    }

    pub fn set_real(&mut self, vr: u32, value: f64) -> Result<(), String> {
        let variable = self.variable(vr)?.clone();
        let name = &variable.name;
        match variable.kind {
            Kind::Output { .. } => Err(format!("`{name}` is an output: it cannot be set")),
            Kind::State { .. } | Kind::Derivative { .. } => Err(format!(
                "`{name}` is a state or its derivative: states are set by fmi2SetContinuousStates"
            )),
            Kind::Parameter { structural: true, .. } => {
                Err(format!("`{name}` is structural: it is fixed when the FMU is exported"))
            }
            Kind::Parameter { derived: true, .. } => {
                Err(format!("`{name}` is calculated from other parameters: set those"))
            }
            Kind::Parameter { .. } if self.phase == Phase::Stepping => {
                let sim = self.start()?;
                sim.set(name, value).map_err(|e| e.render())
            }
            Kind::Parameter { .. } => {
                // Before the run: the model takes the value, the run starts anew.
                self.sim = None;
                self.model.set(name, value).map_err(|e| e.render())
            }
        }
    }

    /// Advances from `t` by `h`; `t` must be where the simulation stands.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), String> {
        if self.phase != Phase::Stepping {
            return Err(format!(
                "fmi2DoStep in phase {:?}: initialize the FMU first",
                self.phase
            ));
        }
        let sim = self.start()?;
        let now = sim.time();
        if (t - now).abs() > 1e-9 * now.abs().max(h.abs()).max(1e-300) {
            return Err(format!(
                "the communication point {t} s is not where the FMU stands ({now} s)"
            ));
        }
        match sim.advance_to(now + h) {
            Ok(()) => Ok(()),
            Err(e) => {
                self.phase = Phase::Failed;
                Err(e.render())
            }
        }
    }

    /// Model Exchange: the states, in the order of the `Derivatives` list.
    pub fn states(&mut self) -> Result<Vec<f64>, String> {
        self.start()?.continuous_states().map_err(|e| e.render())
    }

    pub fn derivatives(&mut self) -> Result<Vec<f64>, String> {
        self.start()?.derivatives().map_err(|e| e.render())
    }

    pub fn event_indicators(&mut self) -> Result<Vec<f64>, String> {
        self.start()?.event_indicators().map_err(|e| e.render())
    }

    pub fn set_continuous(&mut self, t: Option<f64>, x: Option<&[f64]>) -> Result<(), String> {
        self.start()?.set_continuous(t, x).map_err(|e| e.render())
    }

    pub fn completed_step(&mut self) -> Result<(), String> {
        let done = self.start()?.completed_step();
        self.fail_on(done)
    }

    /// An event at the current time; whether the states changed, and the next
    /// time event.
    pub fn event(&mut self) -> Result<(bool, Option<f64>), String> {
        let done = self.start()?.event();
        self.fail_on(done)
    }

    /// A failure of the run stops the instance.
    fn fail_on<T>(&mut self, done: Result<T, ehac::Error>) -> Result<T, String> {
        done.map_err(|e| {
            self.phase = Phase::Failed;
            e.render()
        })
    }

    /// The time the simulation stands at, once it runs.
    pub fn time(&self) -> Option<f64> {
        self.sim.as_ref().map(Simulation::time)
    }

    /// Back to the state after instantiation (`fmi2Reset`).
    pub fn reset(&mut self) {
        self.sim = None;
        *self.model = self.instantiated.clone();
        self.options = SimOptions::default();
        self.phase = Phase::Instantiated;
    }
}
