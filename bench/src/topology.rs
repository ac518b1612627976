//! The topology suite beyond the chains: a binary tree of masses, a hydraulic
//! line and a 2-D RC grid, each as `.eham` text written plainly from the standard
//! library (every instance and `connect` spelled out), and by hand as the linear
//! DAE `M y' + K y = b(t)` in sparse form, states as a hand-written model takes
//! them:
//!
//! - **tree**: masses `m1 .. mN` in heap order, `sd1` ties `m1` to a
//!   `TranslationalFixed`, `sdk` joins `m(k/2).flange_b` to `mk.flange_a`, the
//!   `Sine` force acts on `mN`. States `s_k, v_k`: `v_k - s_k' = 0`,
//!   `m v_k' = sum_children f_j - f_k + F(t)` with `f_k = c (s_k - s_p) + d (v_k - v_p)`.
//! - **line**: a `PressureSource` fed by a `Sine`, then N times a
//!   `FluidInertance` and a `Volume`, the far end closed. States `q_k, p_k`:
//!   `I q_k' = p_(k-1) - p_k` (`p_0` the source), `(V/beta) p_k' = q_k - q_(k+1)`.
//! - **grid**: `g x g` nodes (`g = round(sqrt N)`), a `Capacitor` from each to one
//!   `Ground`, a `Resistor` between neighbours, a `SineVoltage` behind a resistor
//!   into the corner. States the node voltages: `C v' + sum (v - v_nbr) / R = 0`.
//!
//! The hand-written code forms the residual in one pass over the columns of `M`
//! and `K` and the iteration matrix `K + cj M` from their values, as a program
//! on a sparse-matrix library would.

use std::f64::consts::PI;
use std::fmt::Write;

use ehac_solver::{DaeSystem, Sparsity};

use crate::chain;

/// Grid settings, the RC ladder's (`rc.rs`): R C = 1 ms, a 100 Hz sine.
pub const GRID_R: f64 = 1e3;
pub const GRID_C: f64 = 1e-6;
pub const GRID_F: f64 = 100.0;
pub const GRID_STOP: f64 = 10e-3;
pub const GRID_INTERVAL: f64 = 0.1e-3;

/// Hydraulic line: the library's defaults (1 m of 18 mm line, 1 L volumes, oil),
/// and a 1 bar, 5 Hz pressure sine.
const LINE_RHO: f64 = 850.0;
const LINE_L: f64 = 1.0;
const LINE_D: f64 = 18e-3;
const LINE_V: f64 = 1e-3;
const LINE_BETA: f64 = 1.5e9;
pub const LINE_AMPLITUDE: f64 = 1e5;
/// The lossless line rings (about 7 500 steps a second at tolerance 1e-6), so it
/// runs a tenth of the chains' time.
pub const LINE_STOP: f64 = 0.1;
pub const LINE_INTERVAL: f64 = 1e-3;

/// The side of the grid standing for `n` components of each kind.
pub fn grid_side(n: usize) -> usize {
    ((n as f64).sqrt().round() as usize).max(2)
}

pub fn tree_eham(n: usize) -> String {
    let mut s = String::with_capacity(160 * n + 400);
    let _ = writeln!(s, "model Tree{n} \"{n} masses in a binary tree of spring-dampers\"");
    let _ = writeln!(s, "  fixed = TranslationalFixed()");
    for k in 1..=n {
        let _ = writeln!(s, "  m{k} = Mass(m = {} kg)", chain::M);
        let _ = writeln!(
            s,
            "  sd{k} = TranslationalSpringDamper(c = {} N/m, d = {} N*s/m)",
            chain::C,
            chain::D
        );
    }
    let _ = writeln!(
        s,
        "  source = Sine(amplitude = {}, f = {} Hz)",
        chain::AMPLITUDE,
        chain::FREQUENCY
    );
    let _ = writeln!(s, "  force = ForceSource()");
    let _ = writeln!(s, "connections");
    let _ = writeln!(s, "  connect(fixed.flange, sd1.flange_a)");
    for k in 1..=n {
        if k > 1 {
            let _ = writeln!(s, "  connect(m{}.flange_b, sd{k}.flange_a)", k / 2);
        }
        let _ = writeln!(s, "  connect(sd{k}.flange_b, m{k}.flange_a)");
    }
    let _ = writeln!(s, "  connect(m{n}.flange_b, force.flange)");
    let _ = writeln!(s, "  connect(source.y, force.f_ref)");
    experiment(&mut s, chain::STOP, chain::INTERVAL);
    s
}

pub fn line_eham(n: usize) -> String {
    let mut s = String::with_capacity(120 * n + 400);
    let _ = writeln!(s, "model Line{n} \"hydraulic line of {n} segments\"");
    let _ = writeln!(
        s,
        "  source = Sine(amplitude = {LINE_AMPLITUDE}, f = {} Hz)",
        chain::FREQUENCY
    );
    let _ = writeln!(s, "  supply = PressureSource()");
    for k in 1..=n {
        let _ = writeln!(s, "  in{k} = FluidInertance()");
        let _ = writeln!(s, "  vol{k} = Volume()");
    }
    let _ = writeln!(s, "connections");
    let _ = writeln!(s, "  connect(source.y, supply.p_ref)");
    let _ = writeln!(s, "  connect(supply.port, in1.port_a)");
    for k in 1..=n {
        if k < n {
            let _ = writeln!(s, "  connect(in{k}.port_b, vol{k}.port, in{}.port_a)", k + 1);
        } else {
            let _ = writeln!(s, "  connect(in{k}.port_b, vol{k}.port)");
        }
    }
    experiment(&mut s, LINE_STOP, LINE_INTERVAL);
    s
}

pub fn grid_eham(n: usize) -> String {
    let g = grid_side(n);
    let node = |i: usize, j: usize| format!("c{i}_{j}");
    let mut s = String::with_capacity(250 * g * g + 400);
    let _ = writeln!(s, "model Grid{g}x{g} \"RC grid of {g} x {g} nodes\"");
    let _ = writeln!(s, "  source = SineVoltage(V = 1 V, f = {GRID_F} Hz)");
    let _ = writeln!(s, "  r0 = Resistor(R = 1 kOhm)");
    let _ = writeln!(s, "  gnd = Ground()");
    for i in 1..=g {
        for j in 1..=g {
            let _ = writeln!(s, "  {} = Capacitor(C = 1 uF)", node(i, j));
            if j < g {
                let _ = writeln!(s, "  rh{i}_{j} = Resistor(R = 1 kOhm)");
            }
            if i < g {
                let _ = writeln!(s, "  rv{i}_{j} = Resistor(R = 1 kOhm)");
            }
        }
    }
    let _ = writeln!(s, "connections");
    let _ = writeln!(s, "  connect(source.p, r0.p)");
    let _ = writeln!(s, "  connect(source.n, gnd.p)");
    let _ = writeln!(s, "  connect(r0.n, c1_1.p)");
    for i in 1..=g {
        for j in 1..=g {
            let c = node(i, j);
            let _ = writeln!(s, "  connect({c}.n, gnd.p)");
            if j < g {
                let _ = writeln!(s, "  connect({c}.p, rh{i}_{j}.p)");
                let _ = writeln!(s, "  connect(rh{i}_{j}.n, {}.p)", node(i, j + 1));
            }
            if i < g {
                let _ = writeln!(s, "  connect({c}.p, rv{i}_{j}.p)");
                let _ = writeln!(s, "  connect(rv{i}_{j}.n, {}.p)", node(i + 1, j));
            }
        }
    }
    experiment(&mut s, GRID_STOP, GRID_INTERVAL);
    s
}

fn experiment(s: &mut String, stop: f64, interval: f64) {
    let _ = writeln!(s, "experiment");
    let _ = writeln!(
        s,
        "  stop = {stop} s, tolerance = {:e}, interval = {interval} s",
        chain::TOLERANCE
    );
    let _ = writeln!(s, "end");
}

/// `M y' + K y = amplitude sin(2 pi f t)` on one row: the hand-written form of
/// every linear topology, `M` and `K` on one sparsity pattern.
pub struct Linear {
    n: usize,
    sparsity: Sparsity,
    m: Vec<f64>,
    k: Vec<f64>,
    drive_row: usize,
    amplitude: f64,
    omega: f64,
    differential: Vec<bool>,
}

/// Entries `(row, column, M, K)` of a [`Linear`] system; repeated ones add up.
#[derive(Default)]
struct Entries(Vec<(usize, usize, f64, f64)>);

impl Entries {
    fn add(&mut self, row: usize, col: usize, m: f64, k: f64) {
        self.0.push((row, col, m, k));
    }

    fn into_system(mut self, n: usize, drive_row: usize, amplitude: f64, f: f64) -> Linear {
        self.0.sort_by_key(|&(row, col, _, _)| (col, row));
        let (mut col_start, mut row_index, mut m, mut k) = (vec![0], Vec::new(), Vec::new(), Vec::new());
        let mut differential = vec![false; n];
        let mut entries = self.0.into_iter().peekable();
        for col in 0..n {
            while let Some((row, _, dm, dk)) = entries.next_if(|e| e.1 == col) {
                differential[col] |= dm != 0.0;
                if row_index.len() > col_start[col] && row_index.last() == Some(&row) {
                    *m.last_mut().expect("an entry") += dm;
                    *k.last_mut().expect("an entry") += dk;
                } else {
                    row_index.push(row);
                    m.push(dm);
                    k.push(dk);
                }
            }
            col_start.push(row_index.len());
        }
        Linear {
            n,
            sparsity: Sparsity { col_start, row_index },
            m,
            k,
            drive_row,
            amplitude,
            omega: 2.0 * PI * f,
            differential,
        }
    }
}

impl Linear {
    /// Unknowns `2k` = `s_(k+1)`, `2k + 1` = `v_(k+1)`; rows alike.
    pub fn tree(n: usize) -> Self {
        let mut e = Entries::default();
        let (s, v) = (|k: usize| 2 * k, |k: usize| 2 * k + 1);
        for k in 0..n {
            e.add(s(k), v(k), 0.0, 1.0);
            e.add(s(k), s(k), -1.0, 0.0);
            e.add(v(k), v(k), chain::M, 0.0);
            // Element k + 1 pulls mass k back and its parent forward.
            let parent = (k > 0).then(|| (k + 1) / 2 - 1);
            for (row, sign) in std::iter::once((k, 1.0)).chain(parent.map(|p| (p, -1.0))) {
                e.add(v(row), s(k), 0.0, sign * chain::C);
                e.add(v(row), v(k), 0.0, sign * chain::D);
                if let Some(p) = parent {
                    e.add(v(row), s(p), 0.0, -sign * chain::C);
                    e.add(v(row), v(p), 0.0, -sign * chain::D);
                }
            }
        }
        e.into_system(2 * n, v(n - 1), chain::AMPLITUDE, chain::FREQUENCY)
    }

    /// Unknowns `2k` = `q_(k+1)`, `2k + 1` = `p_(k+1)`; the source drives row 0.
    pub fn line(n: usize) -> Self {
        let inertance = LINE_RHO * LINE_L / (PI * LINE_D * LINE_D / 4.0);
        let capacitance = LINE_V / LINE_BETA;
        let mut e = Entries::default();
        let (q, p) = (|k: usize| 2 * k, |k: usize| 2 * k + 1);
        for k in 0..n {
            // I q_k' - p_(k-1) + p_k = 0, with p_0 the source on the right side.
            e.add(q(k), q(k), inertance, 0.0);
            e.add(q(k), p(k), 0.0, 1.0);
            if k > 0 {
                e.add(q(k), p(k - 1), 0.0, -1.0);
            }
            // C p_k' - q_k + q_(k+1) = 0.
            e.add(p(k), p(k), capacitance, 0.0);
            e.add(p(k), q(k), 0.0, -1.0);
            if k + 1 < n {
                e.add(p(k), q(k + 1), 0.0, 1.0);
            }
        }
        e.into_system(2 * n, q(0), LINE_AMPLITUDE, chain::FREQUENCY)
    }

    /// Unknown `i g + j` = the voltage of node `(i, j)`; the source drives node 0.
    pub fn grid(n: usize) -> Self {
        let g = grid_side(n);
        let conductance = 1.0 / GRID_R;
        let mut e = Entries::default();
        let mut resistor = |a: usize, b: usize| {
            for (row, other) in [(a, b), (b, a)] {
                e.add(row, row, 0.0, conductance);
                e.add(row, other, 0.0, -conductance);
            }
        };
        for i in 0..g {
            for j in 0..g {
                if j + 1 < g {
                    resistor(i * g + j, i * g + j + 1);
                }
                if i + 1 < g {
                    resistor(i * g + j, (i + 1) * g + j);
                }
            }
        }
        for node in 0..g * g {
            e.add(node, node, GRID_C, 0.0);
        }
        // The source's resistor: (v_0 - u(t)) / R, u(t) moved to the right side.
        e.add(0, 0, 0.0, conductance);
        e.into_system(g * g, 0, conductance, GRID_F)
    }
}

impl DaeSystem for Linear {
    fn size(&self) -> usize {
        self.n
    }

    fn differential(&self) -> Vec<bool> {
        self.differential.clone()
    }

    fn residual(&mut self, t: f64, y: &[f64], yp: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        let cols = self.sparsity.col_start.windows(2);
        for (col, range) in cols.enumerate() {
            let (y, yp) = (y[col], yp[col]);
            for e in range[0]..range[1] {
                out[self.sparsity.row_index[e]] += self.m[e] * yp + self.k[e] * y;
            }
        }
        out[self.drive_row] -= self.amplitude * (self.omega * t).sin();
    }

    fn jacobian_sparsity(&self) -> &Sparsity {
        &self.sparsity
    }

    fn jacobian(&mut self, _t: f64, _y: &[f64], _yp: &[f64], cj: f64, values: &mut [f64]) {
        for ((v, k), m) in values.iter_mut().zip(&self.k).zip(&self.m) {
            *v = k + cj * m;
        }
    }
}
