//! A run of a [`Model`] one step at a time, for a host that drives the time
//! (a co-simulation master, a notebook): advance to a time, set parameters
//! between steps, read outputs where the run stands. It is the runtime's
//! [`ehac_runtime::Simulation`], the event loop of every whole run, with the
//! model's names and diagnostics.

use crate::{params, Error, Model, SimOptions, SimResult};

/// A simulation between its steps. After an error it cannot go on; its rows
/// stay readable through [`Simulation::result`].
pub struct Simulation<'a> {
    model: &'a Model,
    overrides: Vec<Option<f64>>,
    run: ehac_runtime::Simulation<'a>,
}

/// A constructor of the runtime's simulation.
type Start<'a> = fn(
    &'a ehac_compiler::CompiledModel,
    Option<&'a ehac_runtime::Native>,
    &[f64],
    &SimOptions,
) -> Result<ehac_runtime::Simulation<'a>, ehac_runtime::Stopped>;

impl Model {
    /// Initializes a run with the current parameters, standing at its start time
    /// with the events due there handled.
    pub fn start(&self, options: &SimOptions) -> Result<Simulation<'_>, Error> {
        self.begin(options, ehac_runtime::Simulation::new)
    }

    /// Initializes a run whose states the caller integrates (FMI Model
    /// Exchange): see [`Simulation::set_continuous`] and [`Simulation::event`].
    /// The model needs an ODE form ([`Model::solvers`]).
    pub fn exchange(&self, options: &SimOptions) -> Result<Simulation<'_>, Error> {
        self.begin(options, ehac_runtime::Simulation::exchange)
    }

    fn begin<'a>(&'a self, options: &SimOptions, new: Start<'a>) -> Result<Simulation<'a>, Error> {
        let p = self.parameter_values();
        let run = new(&self.compiled, self.native.as_deref(), &p, options).map_err(|stopped| Error {
            partial: stopped.partial.map(Box::new),
            ..self.error(stopped.diagnostic)
        })?;
        Ok(Simulation {
            model: self,
            overrides: self.overrides.clone(),
            run,
        })
    }
}

impl Simulation<'_> {
    pub fn time(&self) -> f64 {
        self.run.time()
    }

    pub fn stop_time(&self) -> f64 {
        self.run.stop_time()
    }

    /// Integrates to `t` (after the current time, at most the stop time), with
    /// every event on the way handled as in a whole run.
    pub fn advance_to(&mut self, t: f64) -> Result<(), Error> {
        self.run.advance_to(t).map_err(|d| self.model.error(d))
    }

    /// Sets a parameter from now on (SI units): an event at the current time.
    /// Structural parameters and those that act only at the start are refused.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), Error> {
        let model = self.model;
        let index = params::lookup(&model.compiled, name).map_err(|d| model.error(d))?;
        let mut overrides = self.overrides.clone();
        overrides[index] = Some(value);
        let p = params::values(&model.compiled, &overrides);
        self.run.set_parameters(&p).map_err(|d| model.error(d))?;
        self.overrides = overrides;
        Ok(())
    }

    /// Whether [`Simulation::set`] can change parameter `name` during the run.
    pub fn is_tunable(&self, name: &str) -> bool {
        let compiled = &self.model.compiled;
        compiled
            .param_index(name)
            .is_some_and(|i| params::tunable(compiled)[i.0 as usize])
    }

    /// Every parameter's value in this run, derived ones evaluated.
    pub fn parameter_values(&self) -> Vec<f64> {
        params::values(&self.model.compiled, &self.overrides)
    }

    /// The value of output `name` at the current time.
    pub fn value(&mut self, name: &str) -> Option<f64> {
        let j = self.model.compiled.outputs.iter().position(|o| o.name == name)?;
        Some(self.run.outputs()[j])
    }

    /// Every output at the current time, in the order of the compiled model's
    /// `outputs`.
    pub fn outputs(&mut self) -> &[f64] {
        self.run.outputs()
    }

    /// The states the caller integrates (a run from [`Model::exchange`]).
    pub fn continuous_states(&mut self) -> Result<Vec<f64>, Error> {
        self.run.continuous_states().map_err(|d| self.model.error(d))
    }

    /// Moves the run to time `t` and states `x` (each when given).
    pub fn set_continuous(&mut self, t: Option<f64>, x: Option<&[f64]>) -> Result<(), Error> {
        self.run.set_continuous(t, x).map_err(|d| self.model.error(d))
    }

    pub fn derivatives(&mut self) -> Result<Vec<f64>, Error> {
        self.run.derivatives().map_err(|d| self.model.error(d))
    }

    pub fn event_indicators(&mut self) -> Result<Vec<f64>, Error> {
        self.run.event_indicators().map_err(|d| self.model.error(d))
    }

    pub fn completed_step(&mut self) -> Result<(), Error> {
        self.run.completed_step().map_err(|d| self.model.error(d))
    }

    /// An event at the current time where one is due; whether the states
    /// changed, and the next time event.
    pub fn event(&mut self) -> Result<(bool, Option<f64>), Error> {
        self.run.event().map_err(|d| self.model.error(d))
    }

    /// The rows recorded so far (as the options' output grid asks).
    pub fn result(&self) -> SimResult {
        self.run.result()
    }
}
