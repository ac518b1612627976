//! The topology benchmark: chains of `n` bodies joined by spring-dampers, and
//! the other topologies of `topology.rs` (tree, hydraulic line, RC grid), each
//! against hand-written code.
//!
//! ```text
//!  fixed ─ sd1 ─ m1 ─ sd2 ─ m2 ─ ... ─ sdn ─ mn ─ force (Sine)
//! ```
//! As `.eham` text written plainly from the standard library, every instance and
//! `connect` spelled out and no start values: translational (`TranslationalFixed`,
//! `Mass`, `TranslationalSpringDamper`, `Sine` into a `ForceSource`) or rotational
//! (`RotationalFixed`, `Inertia`, `RotationalSpringDamper`, `TorqueSource`), the
//! same equations in other units; and by hand as the minimal ODE in
//! residual form: states are the masses' positions and speeds, interleaved
//! `(s_1, v_1, s_2, v_2, ...)`, `F_s = v - s'`, `F_v = m v' - (f_(i+1) - f_i)` with
//! `f_i = c (s_i - s_(i-1)) + d (v_i - v_(i-1))`, and the analytic Jacobian.

use std::f64::consts::PI;
use std::fmt::Write;

use ehac_solver::{DaeSystem, Ida, Sparsity, StepOutcome};

use crate::measure::{keep, median, time, vm_kib, Report};
use crate::rc::ida_options;
use crate::topology::{self, Linear};

pub const M: f64 = 1.0;
pub const C: f64 = 1e4;
pub const D: f64 = 10.0;
/// Amplitude [N] and frequency [Hz] of the force on the last mass.
pub const AMPLITUDE: f64 = 1.0;
pub const FREQUENCY: f64 = 5.0;
pub const STOP: f64 = 1.0;
pub const INTERVAL: f64 = 1e-2;
pub const TOLERANCE: f64 = 1e-6;

/// Which topology, and for a chain which library it is written from.
#[derive(Clone, Copy)]
pub enum Kind {
    Translational,
    Rotational,
    Tree,
    Line,
    Grid,
}

impl Kind {
    pub const ALL: [Kind; 5] = [
        Kind::Translational,
        Kind::Rotational,
        Kind::Tree,
        Kind::Line,
        Kind::Grid,
    ];

    pub fn parse(name: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == name)
            .ok_or_else(|| format!("unknown topology `{name}`"))
    }

    pub fn name(self) -> &'static str {
        match self {
            Kind::Translational => "translational",
            Kind::Rotational => "rotational",
            Kind::Tree => "tree",
            Kind::Line => "line",
            Kind::Grid => "grid",
        }
    }

    fn title(self) -> &'static str {
        match self {
            Kind::Translational => "mass chain: fixed flange, N x (spring-damper, mass), Sine force on the last",
            Kind::Rotational => "inertia chain: fixed flange, N x (rotational spring-damper, inertia), Sine torque on the last",
            Kind::Tree => "mass tree: N masses in a binary tree of spring-dampers from a fixed flange, Sine force on the last",
            Kind::Line => "hydraulic line: Sine pressure source, N x (FluidInertance, Volume), closed end",
            Kind::Grid => "RC grid: sqrt(N) x sqrt(N) capacitors to ground, resistors between neighbours, SineVoltage into the corner",
        }
    }

    /// The two variables recorded, as outputs name them, and their unknowns in the
    /// hand-written system.
    fn recorded(self, n: usize) -> [(String, usize); 2] {
        match self {
            Kind::Translational | Kind::Tree => [("m1.s".into(), 0), (format!("m{n}.s"), 2 * n - 2)],
            Kind::Rotational => [("m1.phi".into(), 0), (format!("m{n}.phi"), 2 * n - 2)],
            Kind::Line => [("vol1.p".into(), 1), (format!("vol{n}.p"), 2 * n - 1)],
            Kind::Grid => {
                let g = topology::grid_side(n);
                [("c1_1.v".into(), 0), (format!("c{g}_{g}.v"), g * g - 1)]
            }
        }
    }

    /// Component instances of the model text.
    fn instances(self, n: usize) -> usize {
        match self {
            Kind::Translational | Kind::Rotational | Kind::Tree => 2 * n + 3,
            Kind::Line => 2 * n + 2,
            Kind::Grid => {
                let g = topology::grid_side(n);
                g * g + 2 * g * (g - 1) + 3
            }
        }
    }

    fn stop_interval(self) -> (f64, f64) {
        match self {
            Kind::Grid => (topology::GRID_STOP, topology::GRID_INTERVAL),
            Kind::Line => (topology::LINE_STOP, topology::LINE_INTERVAL),
            _ => (STOP, INTERVAL),
        }
    }
}

pub fn eham(kind: Kind, n: usize) -> String {
    match kind {
        Kind::Translational | Kind::Rotational => chain_eham(kind, n),
        Kind::Tree => topology::tree_eham(n),
        Kind::Line => topology::line_eham(n),
        Kind::Grid => topology::grid_eham(n),
    }
}

fn chain_eham(kind: Kind, n: usize) -> String {
    let (fixed, body, element, source, input) = match kind {
        Kind::Translational => (
            "TranslationalFixed()".to_string(),
            format!("Mass(m = {M} kg)"),
            format!("TranslationalSpringDamper(c = {C} N/m, d = {D} N*s/m)"),
            "ForceSource()",
            "f_ref",
        ),
        Kind::Rotational => (
            "RotationalFixed()".to_string(),
            format!("Inertia(J = {M} kg*m^2)"),
            format!("RotationalSpringDamper(c = {C} N*m/rad, d = {D} N*m*s/rad)"),
            "TorqueSource()",
            "tau_ref",
        ),
        _ => unreachable!("not a chain"),
    };
    let mut s = String::with_capacity(160 * n + 400);
    let _ = writeln!(s, "model Chain{n} \"{n} bodies joined by spring-dampers\"");
    let _ = writeln!(s, "  fixed = {fixed}");
    for k in 1..=n {
        let _ = writeln!(s, "  m{k} = {body}");
        let _ = writeln!(s, "  sd{k} = {element}");
    }
    let _ = writeln!(s, "  source = Sine(amplitude = {AMPLITUDE}, f = {FREQUENCY} Hz)");
    let _ = writeln!(s, "  force = {source}");
    let _ = writeln!(s, "connections");
    let _ = writeln!(s, "  connect(fixed.flange, sd1.flange_a)");
    for k in 1..=n {
        let _ = writeln!(s, "  connect(sd{k}.flange_b, m{k}.flange_a)");
        if k < n {
            let _ = writeln!(s, "  connect(m{k}.flange_b, sd{}.flange_a)", k + 1);
        }
    }
    let _ = writeln!(s, "  connect(m{n}.flange_b, force.flange)");
    let _ = writeln!(s, "  connect(source.y, force.{input})");
    let _ = writeln!(s, "experiment");
    let _ = writeln!(
        s,
        "  stop = {STOP} s, tolerance = {TOLERANCE:e}, interval = {INTERVAL} s"
    );
    let _ = writeln!(s, "end");
    s
}

/// The hand-written chain.
pub struct Chain {
    n: usize,
    sparsity: Sparsity,
}

impl Chain {
    pub fn new(n: usize) -> Self {
        // Column of s_j or v_j: rows F_v(j-1), F_s(j), F_v(j), F_v(j+1) where they exist.
        let mut col_start = vec![0];
        let mut row_index = Vec::with_capacity(8 * n);
        for j in 0..n {
            for _ in 0..2 {
                if j > 0 {
                    row_index.push(2 * j - 1);
                }
                row_index.extend([2 * j, 2 * j + 1]);
                if j + 1 < n {
                    row_index.push(2 * j + 3);
                }
                col_start.push(row_index.len());
            }
        }
        Chain {
            n,
            sparsity: Sparsity { col_start, row_index },
        }
    }
}

impl DaeSystem for Chain {
    fn size(&self) -> usize {
        2 * self.n
    }

    fn differential(&self) -> Vec<bool> {
        vec![true; 2 * self.n]
    }

    fn residual(&mut self, t: f64, y: &[f64], yp: &[f64], out: &mut [f64]) {
        let n = self.n;
        let force = |i: usize| {
            let (s0, v0) = if i == 0 {
                (0.0, 0.0)
            } else {
                (y[2 * i - 2], y[2 * i - 1])
            };
            C * (y[2 * i] - s0) + D * (y[2 * i + 1] - v0)
        };
        let mut f_in = force(0);
        for i in 0..n {
            let f_out = if i + 1 < n {
                force(i + 1)
            } else {
                AMPLITUDE * (2.0 * PI * FREQUENCY * t).sin()
            };
            out[2 * i] = y[2 * i + 1] - yp[2 * i];
            out[2 * i + 1] = M * yp[2 * i + 1] - (f_out - f_in);
            f_in = f_out;
        }
    }

    fn jacobian_sparsity(&self) -> &Sparsity {
        &self.sparsity
    }

    fn jacobian(&mut self, _t: f64, _y: &[f64], _yp: &[f64], cj: f64, values: &mut [f64]) {
        let n = self.n;
        let mut k = 0;
        for j in 0..n {
            let inner = if j + 1 < n { 2.0 } else { 1.0 };
            // (dF/ds_j, dF/dv_j) for F_v(j-1), F_s(j), F_v(j), F_v(j+1).
            for (own, k_el, cj_own) in [(-cj, C, 0.0), (1.0, D, cj * M)] {
                if j > 0 {
                    values[k] = -k_el;
                    k += 1;
                }
                values[k] = own;
                values[k + 1] = inner * k_el + cj_own;
                k += 2;
                if j + 1 < n {
                    values[k] = -k_el;
                    k += 1;
                }
            }
        }
    }
}

/// Simulates the hand-written model as ehac runs one, recording the two
/// variables of [`Kind::recorded`].
pub fn simulate_hand(kind: Kind, n: usize) -> Result<(ehac_solver::SolverStats, Vec<[f64; 2]>), String> {
    let picked = kind.recorded(n).map(|(_, unknown)| unknown);
    match kind {
        Kind::Translational | Kind::Rotational => simulate(Chain::new(n), kind, picked),
        Kind::Tree => simulate(Linear::tree(n), kind, picked),
        Kind::Line => simulate(Linear::line(n), kind, picked),
        Kind::Grid => simulate(Linear::grid(n), kind, picked),
    }
}

fn simulate<S: DaeSystem>(
    sys: S,
    kind: Kind,
    picked: [usize; 2],
) -> Result<(ehac_solver::SolverStats, Vec<[f64; 2]>), String> {
    let (stop, interval) = kind.stop_interval();
    let size = sys.size();
    let (y0, yp0) = (vec![0.0; size], vec![0.0; size]);
    let mut ida = Ida::new(sys, 0.0, &y0, &yp0, &ida_options(TOLERANCE)).map_err(|e| e.to_string())?;
    ida.calc_ic(interval.min(stop)).map_err(|e| e.to_string())?;
    let row = |y: &[f64]| [y[picked[0]], y[picked[1]]];
    let mut rows = vec![row(ida.y())];
    let steps = (stop / interval).round() as usize;
    for k in 1..=steps {
        let t_out = if k == steps { stop } else { interval * k as f64 };
        match ida.step_to(t_out).map_err(|e| e.to_string())? {
            StepOutcome::Reached { .. } => rows.push(row(ida.y())),
            other => return Err(format!("unexpected {other:?}")),
        }
    }
    Ok((ida.stats(), rows))
}

fn compile(kind: Kind, n: usize) -> Result<ehac::Model, String> {
    ehac::Model::compile_str("chain.eham", &eham(kind, n), &ehac::CompileOptions::default()).map_err(|e| e.render())
}

fn options(kind: Kind, n: usize) -> ehac::SimOptions {
    ehac::SimOptions {
        outputs: kind.recorded(n).map(|(name, _)| name).into(),
        ..Default::default()
    }
}

/// `chain-time KIND N REPS`: compile time, system size, and whole simulations of
/// ehac and the hand-written chain in alternation.
pub fn time_child(kind: Kind, n: usize, reps: usize, r: &mut Report) -> Result<(), String> {
    let compile_reps = if n >= 100_000 { 1 } else { reps };
    let mut compiles = Vec::new();
    let mut model = None;
    for _ in 0..compile_reps {
        drop(model.take());
        let (t, m) = time(|| compile(kind, n));
        compiles.push(t);
        model = Some(m?);
    }
    let model = model.ok_or("no repetitions")?;
    r.set("compile", median(compiles));
    crate::compiled::report_sizes(&model, r);
    let options = options(kind, n);
    let (mut t_e, mut t_h, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    let mut last = None;
    for _ in 0..reps {
        let (a, res) = time(|| model.simulate(&options));
        let res = res.map_err(|e| e.render())?;
        let (b, hand) = time(|| simulate_hand(kind, n));
        let hand = hand?;
        t_e.push(a);
        t_h.push(b);
        ratios.push(a / b);
        last = Some((res, hand));
    }
    let (res, (stats_h, rows_h)) = last.ok_or("no repetitions")?;
    r.set("sim.ehac", median(t_e));
    r.set("sim.hand", median(t_h));
    r.set("sim.ratio", median(ratios));
    crate::stats_into(r, "ehac", &res.stats);
    crate::stats_into(r, "hand", &stats_h);
    let last_h = rows_h.last().copied().unwrap_or([f64::NAN; 2]);
    let [(first, _), (last, _)] = kind.recorded(n);
    let s1 = res.final_value(&first).unwrap_or(f64::NAN);
    let sn = res.final_value(&last).unwrap_or(f64::NAN);
    r.set("final_deviation", (s1 - last_h[0]).abs().max((sn - last_h[1]).abs()));
    r.set("final_scale", s1.abs().max(sn.abs()));
    r.set("final_sn", sn);
    Ok(())
}

/// `chain-mem KIND ehac|hand N`: peak memory of one compilation and simulation.
pub fn mem_child(kind: Kind, which: &str, n: usize, r: &mut Report) -> Result<(), String> {
    r.set("base_kib", vm_kib("VmHWM"));
    match which {
        "ehac" => {
            let model = compile(kind, n)?;
            r.set("after_compile_kib", vm_kib("VmHWM"));
            keep(&model.simulate(&options(kind, n)).map_err(|e| e.render())?);
        }
        "hand" => {
            keep(&simulate_hand(kind, n)?.1);
        }
        other => return Err(format!("chain-mem: unknown `{other}`")),
    }
    r.set("hwm_kib", vm_kib("VmHWM"));
    Ok(())
}

/// Runs the children of every size and prints the chain's table: system size,
/// compile time, whole simulations against the hand-written chain, peak memory,
/// and the log-log slope of compile time and memory between neighbouring sizes.
pub fn run(kind: Kind, sizes: &[usize], reps: impl Fn(usize) -> usize) {
    let mut rows = Vec::new();
    let k = kind.name().to_string();
    for &n in sizes {
        eprintln!("{k} N = {n}");
        let ns = n.to_string();
        let mut r = crate::run_child(&["chain-time".into(), k.clone(), ns.clone(), reps(n).to_string()]);
        for which in ["ehac", "hand"] {
            let m = crate::run_child(&["chain-mem".into(), k.clone(), which.into(), ns.clone()]);
            r.set(&format!("mem.{which}.hwm_kib"), m.s("hwm_kib"));
            r.set(&format!("mem.{which}.base_kib"), m.s("base_kib"));
            r.set(&format!("mem.{which}.compile_kib"), m.s("after_compile_kib"));
        }
        rows.push((n, r));
    }
    println!();
    let (stop, interval) = kind.stop_interval();
    println!("== {k}: ehac vs hand-written (ratio = ehac / hand; > 1: slower than hand) ==");
    println!(
        "   model: {}; stop {stop} s, interval {interval} s, tolerance {TOLERANCE:e}",
        kind.title()
    );
    println!("   dev: largest difference of the two recorded final values over the larger of them; KiB/inst: peak memory of the compile over the instances");
    for (n, r) in &rows {
        crate::print_errors(&format!("N = {n}"), r);
    }
    println!(
        "{:>7} {:>8} {:>8} {:>7} {:>12} {:>10} {:>10} {:>6} {:>6} {:>6} {:>9} {:>9} {:>9} {:>9}",
        "N",
        "unknowns",
        "states",
        "nnz",
        "compile [s]",
        "ehac [ms]",
        "hand [ms]",
        "ratio",
        "steps",
        "steps h",
        "dev",
        "ehac MiB",
        "hand MiB",
        "KiB/inst"
    );
    for (n, r) in &rows {
        let kib = r.f("mem.ehac.compile_kib") - r.f("mem.ehac.base_kib");
        println!(
            "{:>7} {:>8} {:>8} {:>7} {:>12.3} {:>10.1} {:>10.1} {:>6.2} {:>6} {:>6} {:>9.1e} {:>9.1} {:>9.1} {:>9.2}",
            n,
            r.s("unknowns"),
            r.s("states"),
            r.s("nnz"),
            r.f("compile"),
            r.f("sim.ehac") * 1e3,
            r.f("sim.hand") * 1e3,
            r.f("sim.ratio"),
            r.s("ehac.steps"),
            r.s("hand.steps"),
            r.f("final_deviation") / r.f("final_scale"),
            r.f("mem.ehac.hwm_kib") / 1024.0,
            r.f("mem.hand.hwm_kib") / 1024.0,
            kib / kind.instances(*n) as f64,
        );
    }
    for pair in rows.windows(2) {
        let ((n0, r0), (n1, r1)) = (&pair[0], &pair[1]);
        let slope = |key: &str| (r1.f(key) / r0.f(key)).ln() / (*n1 as f64 / *n0 as f64).ln();
        println!(
            "   slope {n0}->{n1}: compile {:.2}, simulation {:.2}, memory {:.2}",
            slope("compile"),
            slope("sim.ehac"),
            slope("mem.ehac.hwm_kib")
        );
    }
}
