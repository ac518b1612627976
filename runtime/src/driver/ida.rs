//! IDA on the residual `F(t, y, y') = 0`: the driver of every model, and the one
//! that initializes a run for the others.

use ehac_dsl::Diagnostic;
use ehac_solver::{Ida, SolverStats, StepOutcome};

use super::Driver;
use crate::sim::{solver_error, System};

impl<'m> Driver<'m> for Ida<System<'m>> {
    fn system(&self) -> &System<'m> {
        Ida::system(self)
    }
    fn system_mut(&mut self) -> &mut System<'m> {
        Ida::system_mut(self)
    }
    fn t(&self) -> f64 {
        Ida::t(self)
    }
    fn y(&self) -> &[f64] {
        Ida::y(self)
    }
    fn yp(&self) -> &[f64] {
        Ida::yp(self)
    }
    fn step_one(&mut self, tout: f64) -> Result<StepOutcome, Diagnostic> {
        let model = Ida::system(self).model;
        Ida::step_one(self, tout).map_err(|e| solver_error(model, e))
    }
    fn set_stop_time(&mut self, t_stop: f64) -> Result<(), Diagnostic> {
        let model = Ida::system(self).model;
        Ida::set_stop_time(self, t_stop).map_err(|e| solver_error(model, e))
    }
    fn solution_at(&mut self, t: f64, y: &mut [f64], yp: &mut [f64]) -> Result<(), Diagnostic> {
        let model = Ida::system(self).model;
        Ida::solution_at(self, t, y, yp).map_err(|e| solver_error(model, e))
    }
    fn reinit(&mut self, t: f64, y: &[f64], yp: &[f64]) -> Result<(), Diagnostic> {
        let model = Ida::system(self).model;
        Ida::reinit(self, t, y, yp).map_err(|e| solver_error(model, e))
    }
    fn after_event(&mut self, t: f64, span: f64) -> Result<(), Diagnostic> {
        crate::init::after_event(self, t, span)
    }
    fn stats(&self) -> SolverStats {
        Ida::stats(self)
    }
}
