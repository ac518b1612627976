//! The importer's integrator (FMI Model Exchange): the importer sets the time
//! and the states, the model's ODE form gives their derivatives and the zero
//! crossings there, and the event loop's events run on that point.

use ehac_dsl::Diagnostic;
use ehac_solver::{Ida, IdaOptions, OdeSystem, SolverStats, StepOutcome};

use super::ode::{newton_error, ode_form};
use super::Driver;
use crate::ode_form::OdeForm;
use crate::sim::{Native, System};

pub(crate) struct HostDriver<'m> {
    form: OdeForm<'m>,
    t: f64,
    x: Vec<f64>,
    y: Vec<f64>,
    yp: Vec<f64>,
    /// Whether `y` and `y'` are solved for the current `t` and `x`.
    solved: bool,
}

impl<'m> HostDriver<'m> {
    /// The ODE form at the point IDA's initialization reached.
    pub(crate) fn new(
        ida: &Ida<System<'m>>,
        native: Option<&'m Native>,
        p: &[f64],
        ida_options: &IdaOptions,
        span: f64,
    ) -> Result<Self, Diagnostic> {
        let (form, _) = ode_form(ida, native, p, ida_options, span)?;
        Ok(HostDriver {
            x: form.states_of(ida.y()),
            form,
            t: ida.t(),
            y: ida.y().to_vec(),
            yp: ida.yp().to_vec(),
            solved: true,
        })
    }

    pub(crate) fn states(&self) -> &[f64] {
        &self.x
    }

    pub(crate) fn set_time(&mut self, t: f64) {
        self.solved &= t == self.t;
        self.t = t;
    }

    pub(crate) fn set_states(&mut self, x: &[f64]) {
        self.solved &= x == self.x;
        self.x.copy_from_slice(x);
    }

    /// Solves for the derivatives and algebraic unknowns at the time and states set.
    pub(crate) fn complete(&mut self) -> Result<(), Diagnostic> {
        if !self.solved {
            self.form.solve(self.t, &self.x).map_err(|m| newton_error(self.t, m))?;
            self.y.copy_from_slice(&self.form.y);
            self.yp.copy_from_slice(&self.form.yp);
            self.solved = true;
        }
        Ok(())
    }

    pub(crate) fn derivatives(&mut self) -> Result<Vec<f64>, Diagnostic> {
        self.complete()?;
        Ok(self.form.states.iter().map(|&c| self.yp[c]).collect())
    }

    /// The zero-crossing functions (FMI's event indicators).
    pub(crate) fn indicators(&mut self) -> Result<Vec<f64>, Diagnostic> {
        self.complete()?;
        let mut g = vec![0.0; self.form.root_count()];
        self.form.roots(self.t, &self.x, &mut g);
        match self.form.failure.take() {
            Some(m) => Err(newton_error(self.t, m)),
            None => Ok(g),
        }
    }
}

impl<'m> Driver<'m> for HostDriver<'m> {
    fn system(&self) -> &System<'m> {
        &self.form.sys
    }
    fn system_mut(&mut self) -> &mut System<'m> {
        &mut self.form.sys
    }
    fn t(&self) -> f64 {
        self.t
    }
    fn y(&self) -> &[f64] {
        &self.y
    }
    fn yp(&self) -> &[f64] {
        &self.yp
    }
    fn step_one(&mut self, _tout: f64) -> Result<StepOutcome, Diagnostic> {
        Err(Diagnostic::error(
            "E0701",
            "the importer integrates this model (FMI Model Exchange): it takes no steps of its own",
        ))
    }
    fn set_stop_time(&mut self, _t_stop: f64) -> Result<(), Diagnostic> {
        Ok(())
    }
    /// The importer keeps no steps to interpolate in: only the current point.
    fn solution_at(&mut self, t: f64, y: &mut [f64], yp: &mut [f64]) -> Result<(), Diagnostic> {
        if t != self.t {
            return Err(Diagnostic::error(
                "E0701",
                format!(
                    "no values at t = {t} s: the importer's integrator stands at {} s",
                    self.t
                ),
            ));
        }
        self.complete()?;
        y.copy_from_slice(&self.y);
        yp.copy_from_slice(&self.yp);
        Ok(())
    }
    fn reinit(&mut self, t: f64, y: &[f64], yp: &[f64]) -> Result<(), Diagnostic> {
        self.form.set_point(y, yp);
        self.t = t;
        self.x = self.form.states_of(y);
        self.y.copy_from_slice(y);
        self.yp.copy_from_slice(yp);
        self.solved = true;
        Ok(())
    }
    fn after_event(&mut self, t: f64, _span: f64) -> Result<(), Diagnostic> {
        self.form.set_point(&self.y, &self.yp);
        self.t = t;
        self.x = self.form.states_of(&self.y);
        self.solved = false;
        self.complete()
    }
    fn stats(&self) -> SolverStats {
        SolverStats::default()
    }
    fn host(&mut self) -> Option<&mut HostDriver<'m>> {
        Some(self)
    }
}
