//! The scale benchmark: an RC ladder of `n` stages.
//!
//! ```text
//!  source.p ─ r1 ─┬─ r2 ─┬─ ... ─ rn ─┬
//!                 c1     c2           cn
//!  source.n ──────┴──────┴────────────┴── gnd
//! ```
//! As `.eham` text for ehac (standard library `ConstantVoltage`, `Resistor`,
//! `Capacitor`, `Ground`), and by hand as the minimal ODE in residual form:
//! states are the capacitor voltages, `F_k = C_k v_k' - (v_{k-1} - v_k) G_k + (v_k - v_{k+1}) G_{k+1}`
//! with `v_0 = V`, conductances `G_k = 1 / R_k` computed once, and the analytic
//! tridiagonal Jacobian.

use std::fmt::Write;

use ehac_solver::{DaeSystem, Ida, IdaOptions, LinearSolverKind, SolverStats, Sparsity, StepOutcome};

/// Source voltage, stage resistance and capacitance (RC = 1 ms).
pub const V: f64 = 1.0;
pub const R: f64 = 1e3;
pub const C: f64 = 1e-6;
/// Run settings, the same for every `n` (the charging front only reaches the first
/// few dozen stages, so the number of steps hardly depends on `n`).
pub const STOP: f64 = 10e-3;
pub const INTERVAL: f64 = 0.1e-3;
pub const TOLERANCE: f64 = 1e-6;

pub fn eham(n: usize) -> String {
    let mut s = String::with_capacity(120 * n + 400);
    let _ = writeln!(s, "model RCLadder{n} \"RC ladder of {n} stages\"");
    let _ = writeln!(s, "  source = ConstantVoltage(V = 1 V)");
    let _ = writeln!(s, "  gnd = Ground()");
    for k in 1..=n {
        let _ = writeln!(s, "  r{k} = Resistor(R = 1 kOhm)");
        let _ = writeln!(s, "  c{k} = Capacitor(C = 1 uF, v.start = 0 V)");
    }
    let _ = writeln!(s, "connections");
    let _ = writeln!(s, "  connect(source.p, r1.p)");
    let _ = writeln!(s, "  connect(source.n, gnd.p)");
    for k in 1..=n {
        if k < n {
            let _ = writeln!(s, "  connect(r{k}.n, c{k}.p, r{}.p)", k + 1);
        } else {
            let _ = writeln!(s, "  connect(r{k}.n, c{k}.p)");
        }
        let _ = writeln!(s, "  connect(c{k}.n, gnd.p)");
    }
    let _ = writeln!(s, "experiment");
    let _ = writeln!(
        s,
        "  stop = {} ms, tolerance = {TOLERANCE:e}, interval = {} us",
        STOP * 1e3,
        INTERVAL * 1e6
    );
    let _ = writeln!(s, "end");
    s
}

/// The hand-written ladder.
pub struct Ladder {
    v_source: f64,
    /// `g[k]` is the conductance of the resistor feeding stage `k`.
    g: Vec<f64>,
    c: Vec<f64>,
    sparsity: Sparsity,
}

impl Ladder {
    pub fn new(n: usize) -> Self {
        // Column j holds rows j-1, j, j+1 (where they exist).
        let mut col_start = Vec::with_capacity(n + 1);
        let mut row_index = Vec::with_capacity(3 * n);
        col_start.push(0);
        for j in 0..n {
            if j > 0 {
                row_index.push(j - 1);
            }
            row_index.push(j);
            if j + 1 < n {
                row_index.push(j + 1);
            }
            col_start.push(row_index.len());
        }
        Ladder {
            v_source: V,
            g: vec![1.0 / R; n],
            c: vec![C; n],
            sparsity: Sparsity { col_start, row_index },
        }
    }
}

impl DaeSystem for Ladder {
    fn size(&self) -> usize {
        self.g.len()
    }

    fn differential(&self) -> Vec<bool> {
        vec![true; self.g.len()]
    }

    fn residual(&mut self, _t: f64, y: &[f64], yp: &[f64], out: &mut [f64]) {
        let n = self.g.len();
        let (g, c) = (&self.g[..n], &self.c[..n]);
        let (y, yp, out) = (&y[..n], &yp[..n], &mut out[..n]);
        let mut prev = self.v_source;
        for k in 0..n {
            let i_in = (prev - y[k]) * g[k];
            let i_out = if k + 1 < n { (y[k] - y[k + 1]) * g[k + 1] } else { 0.0 };
            out[k] = c[k] * yp[k] - i_in + i_out;
            prev = y[k];
        }
    }

    fn jacobian_sparsity(&self) -> &Sparsity {
        &self.sparsity
    }

    fn jacobian(&mut self, _t: f64, _y: &[f64], _yp: &[f64], cj: f64, values: &mut [f64]) {
        let n = self.g.len();
        let mut k = 0;
        for j in 0..n {
            let g_right = if j + 1 < n { self.g[j + 1] } else { 0.0 };
            if j > 0 {
                values[k] = -self.g[j]; // dF[j-1]/dv[j]
                k += 1;
            }
            values[k] = self.g[j] + g_right + cj * self.c[j];
            k += 1;
            if j + 1 < n {
                values[k] = -g_right; // dF[j+1]/dv[j]
                k += 1;
            }
        }
    }
}

/// What a hand-written run returns.
pub struct HandRun {
    pub stats: SolverStats,
    pub time: Vec<f64>,
    /// Recorded signals per output row: `v_1` and `v_n`.
    pub rows: Vec<[f64; 2]>,
}

/// The options `ehac_runtime::simulate` passes to IDA (its default linear solver
/// choice, `Auto`). ehac no longer suppresses algebraic components in the error
/// test; the hand-written systems are all differential, so that setting would not
/// change them anyway.
pub fn ida_options(rtol: f64) -> IdaOptions {
    IdaOptions {
        rtol,
        atol: rtol * 1e-2,
        linear_solver: LinearSolverKind::Auto,
        ..IdaOptions::default()
    }
}

/// Simulates the hand-written ladder as ehac runs a model: consistent start with
/// `IDACalcIC`, then `step_to` each output time, recording `v_1` and `v_n`.
pub fn simulate_hand(n: usize) -> Result<HandRun, String> {
    let sys = Ladder::new(n);
    let (y0, yp0) = (vec![0.0; n], vec![0.0; n]);
    let mut ida = Ida::new(sys, 0.0, &y0, &yp0, &ida_options(TOLERANCE)).map_err(|e| e.to_string())?;
    ida.calc_ic(INTERVAL.min(STOP)).map_err(|e| e.to_string())?;
    let mut run = HandRun {
        stats: SolverStats::default(),
        time: Vec::new(),
        rows: Vec::new(),
    };
    let record = |ida: &Ida<Ladder>, run: &mut HandRun| {
        run.time.push(ida.t());
        run.rows.push([ida.y()[0], ida.y()[n - 1]]);
    };
    record(&ida, &mut run);
    let steps = (STOP / INTERVAL).round() as usize;
    for k in 1..=steps {
        let t_out = if k == steps { STOP } else { INTERVAL * k as f64 };
        match ida.step_to(t_out).map_err(|e| e.to_string())? {
            StepOutcome::Reached { .. } => record(&ida, &mut run),
            other => return Err(format!("unexpected {other:?}")),
        }
    }
    run.stats = ida.stats();
    Ok(run)
}
