//! The EHA inertia step written by hand (placeholder until the baseline exists).

use ehac_solver::{DaeSystem, Ida, SolverStats, Sparsity};

pub const AVAILABLE: bool = false;

pub struct HandEha {
    sparsity: Sparsity,
}

impl DaeSystem for HandEha {
    fn size(&self) -> usize {
        1
    }
    fn differential(&self) -> Vec<bool> {
        vec![true]
    }
    fn residual(&mut self, _t: f64, _y: &[f64], yp: &[f64], out: &mut [f64]) {
        out[0] = yp[0];
    }
    fn jacobian_sparsity(&self) -> &Sparsity {
        &self.sparsity
    }
    fn jacobian(&mut self, _t: f64, _y: &[f64], _yp: &[f64], cj: f64, values: &mut [f64]) {
        values[0] = cj;
    }
}

pub struct HandResult {
    pub stats: SolverStats,
    pub events: usize,
    pub finals: Vec<(String, f64)>,
}

pub fn fixed_state(_t: f64) -> Result<Ida<HandEha>, String> {
    Err("the hand-written EHA baseline is missing".into())
}

pub fn simulate() -> Result<HandResult, String> {
    Err("the hand-written EHA baseline is missing".into())
}
