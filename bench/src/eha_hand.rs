//! The EHA inertia-load step written by hand as the minimal model a careful engineer
//! would code directly against `DaeSystem`: the physics of examples/eha/lib/eha.eham
//! and the standard-library components it uses, the same parameter values, the same
//! discrete controllers (DiscretePID at 2 kHz, the speed controller of the power
//! electronics at 2 kHz, three NoiseSources) and the same event logic as ehac's
//! event loop (clock ticks as IDA stop times, laminar/turbulent switches of the two
//! lines as root functions, `IDAReInit` + `IDACalcIC` after each event).
//!
//! The piston and the load are one rigid body (`(m_piston + m_load) v' = F`), so
//! the system is the 17 states alone, with no algebraic unknowns; ehac reaches the
//! same structure (17 states, 57 Jacobian nonzeros) by eliminating the algebraic
//! unknowns of the two masses. What remains different, on purpose: derived
//! parameters are computed once, and the Jacobian evaluates the 2-D Akima pump map
//! once for its value and both partial derivatives.
//!
//! Unknowns (all differential):
//! ```text
//!  0 x_f    filtered position        6 id     9 q_a   line A flow      13 s    piston position
//!  1 w_set_f filtered speed demand    7 iq    10 q_b   line B flow      14 p_ca chamber A
//!  2 w_f    filtered speed            8 w     11 p_va  pump volume A    15 p_cb chamber B
//!  3 xd     4 xq  current PI parts            12 p_vb  pump volume B    16 v    piston velocity
//!  5 phi    rotor angle
//! ```

// Index loops over the fixed state layout read like the equations; `max(..).min(..)`
// is kept (not `clamp`) because it is what ehac evaluates for `min(max(..))`.
#![allow(clippy::needless_range_loop, clippy::manual_clamp)]

use std::f64::consts::PI;

use ehac_solver::{DaeSystem, Ida, IdaOptions, SolverStats, Sparsity, StepOutcome};

/// Unknowns, all of them states.
const N: usize = 17;
const T_END: f64 = 0.5;
const INTERVAL: f64 = 0.5e-3;
const RTOL: f64 = 1e-6;

/// Every parameter, base values from eha.eham and the library defaults, derived
/// ones computed once.
#[derive(Clone, Debug)]
struct P {
    // control unit
    ts: f64,
    kp: f64,
    ki: f64,
    kd: f64,
    nd: f64,
    error_unit: f64,
    speed_unit: f64,
    u_max: f64,
    u_min: f64,
    w_filter: f64,
    x0: f64,
    step: f64,
    t_step: f64,
    noise_sigma: [f64; 3],
    noise_ts: [f64; 3],
    noise_seed: [f64; 3],
    // power electronics
    kp_w: f64,
    ki_w: f64,
    j_pe: f64,
    t_set: f64,
    t_act: f64,
    m_max: f64,
    i_max: f64,
    kp_d: f64,
    kp_q: f64,
    ki_c: f64,
    v_max: f64,
    pp_pe: f64,
    psi_pe: f64,
    ld_pe: f64,
    lq_pe: f64,
    ff: f64,
    // motor
    rs: f64,
    ld: f64,
    lq: f64,
    psi: f64,
    pp: f64,
    j: f64,
    tau_c: f64,
    tau_s: f64,
    w_s: f64,
    w_th: f64,
    d_rot: f64,
    // pump
    disp: f64,
    // lines: [a, b]
    line_area: [f64; 2],
    line_d: [f64; 2],
    line_nu: [f64; 2],
    re_crit: [f64; 2],
    inertance: [f64; 2],
    /// Laminar loss per flow: 32 rho nu L / d^2 / A.
    lam: [f64; 2],
    /// Blasius loss: dp = blasius |vel|^1.75 sgn(vel), vel = q/A.
    blasius: [f64; 2],
    /// Elbow loss: dp = bend K rho/2 vel |vel|, vel = q/A.
    bend: [f64; 2],
    bend_area: [f64; 2],
    // reservoir, check valves (both alike)
    p_tank: f64,
    p_crack: f64,
    p_open: f64,
    a_max: f64,
    a_leak: f64,
    cd: f64,
    rho_cv: f64,
    p_tr: f64,
    // pump-port volumes
    cap_v: f64,
    // cylinder
    area: f64,
    stroke: f64,
    v0_a: f64,
    v0_b: f64,
    beta: f64,
    p0: f64,
    mass: f64,
    f_c: f64,
    f_s: f64,
    v_s: f64,
    v_th: f64,
    d_tr: f64,
}

impl P {
    fn new() -> P {
        let mm = 1e-3;
        let rpm = 2.0 * PI / 60.0;
        let bar = 1e5;
        let rho = 864.0;
        let nu = 46e-6;
        let line = |length: f64, elbows: f64| {
            let d = 2.0 * 9.0 * mm;
            let area = PI * d * d / 4.0;
            let lam = 32.0 * rho * nu * length / (d * d) / area;
            // 0.3164 / Re^0.25 * L/d * rho/2 * vel|vel| with Re = |vel| d / nu.
            let blasius = 0.3164 * (d / nu).powf(-0.25) * length / d * rho / 2.0;
            let k = 12.0 * elbows * 0.026;
            (area, d, lam, blasius, k * rho / 2.0, rho * length / area)
        };
        let (a_area, a_d, a_lam, a_bl, a_bend, a_i) = line(160.0 * mm, 1.0);
        let (b_area, b_d, b_lam, b_bl, b_bend, b_i) = line(420.0 * mm, 3.0);
        let n_max = 3000.0 * rpm;
        let speed_unit = rpm;
        let a_max = 11e-6;
        P {
            ts: 0.5e-3,
            kp: 13800.0,
            ki: 345.0,
            kd: 0.0007246,
            nd: 100.0,
            error_unit: mm,
            speed_unit,
            u_max: n_max / speed_unit,
            u_min: -n_max / speed_unit,
            w_filter: 2.0 * PI * 1000.0,
            x0: 50.0 * mm,
            step: 5.0 * mm,
            t_step: 0.0,
            noise_sigma: [0.01 * mm, 0.005 * mm, 0.003 * mm],
            noise_ts: [1.0 / 15.0, 1.0 / 200.0, 1.0 / 400.0],
            noise_seed: [1.0, 2.0, 3.0],
            kp_w: 1000.0,
            ki_w: 100.0,
            j_pe: 1566e-6,
            t_set: 0.63e-3,
            t_act: 1.23e-3,
            m_max: 90.0,
            i_max: 55.2,
            kp_d: 12.6,
            kp_q: 20.1,
            ki_c: 2320.0,
            v_max: 560.0 / 3f64.sqrt(),
            pp_pe: 5.0,
            psi_pe: 0.214,
            ld_pe: 10e-3,
            lq_pe: 16e-3,
            ff: 1.0,
            rs: 1.5,
            ld: 10e-3,
            lq: 16e-3,
            psi: 0.214,
            pp: 5.0,
            j: 1566e-6,
            tau_c: 0.5,
            tau_s: 0.5,
            w_s: 0.1,
            w_th: 0.001,
            d_rot: 0.005,
            disp: 4e-6 / (2.0 * PI),
            line_area: [a_area, b_area],
            line_d: [a_d, b_d],
            line_nu: [nu, nu],
            re_crit: [2320.0, 2320.0],
            inertance: [a_i, b_i],
            lam: [a_lam, b_lam],
            blasius: [a_bl, b_bl],
            bend: [a_bend, b_bend],
            bend_area: [a_area, b_area],
            p_tank: 2.0 * bar,
            p_crack: 0.05 * bar,
            p_open: 0.5 * bar,
            a_max,
            a_leak: 1e-6 * a_max,
            cd: 0.7,
            rho_cv: rho,
            p_tr: 0.01 * bar,
            cap_v: 5e-6 / 1.448e9,
            area: PI * ((50.0 * mm).powi(2) - (32.0 * mm).powi(2)) / 4.0,
            stroke: 100.0 * mm,
            v0_a: 2.9e-5,
            v0_b: 2.9e-5,
            beta: 1.448e9,
            p0: 2.0 * bar,
            mass: 4.19 + 11.83,
            f_c: 150.0,
            f_s: 150.0,
            v_s: 0.01,
            v_th: 1e-4,
            d_tr: 200.0,
        }
    }
}

/// The pump torque map: Akima along speed on every pressure grid line, then Akima
/// along pressure, extrapolated linearly (the algorithm of ehac's `table` module,
/// written without allocation).
#[derive(Clone, Debug)]
struct PumpMap {
    /// Speeds [rad/s], pressure rises [Pa], torques [N m] (`values[i * n2 + j]`).
    u1: Vec<f64>,
    u2: Vec<f64>,
    values: Vec<f64>,
    /// Akima node slopes along `u1` per grid line `j`: `slopes[j * n1 + i]`.
    slopes: Vec<f64>,
}

const MAX_GRID: usize = 32;

fn akima_slopes(x: &[f64], y: &[f64], out: &mut [f64]) {
    let n = x.len();
    let mut ext = [0.0; MAX_GRID + 3];
    for k in 0..n - 1 {
        ext[k + 2] = (y[k + 1] - y[k]) / (x[k + 1] - x[k]);
    }
    if n == 2 {
        out[0] = ext[2];
        out[1] = ext[2];
        return;
    }
    ext[1] = 2.0 * ext[2] - ext[3];
    ext[0] = 2.0 * ext[1] - ext[2];
    ext[n + 1] = 2.0 * ext[n] - ext[n - 1];
    ext[n + 2] = 2.0 * ext[n + 1] - ext[n];
    for i in 0..n {
        let (m0, m1, m2, m3) = (ext[i], ext[i + 1], ext[i + 2], ext[i + 3]);
        let (w1, w2) = ((m3 - m2).abs(), (m1 - m0).abs());
        out[i] = if w1 + w2 == 0.0 {
            0.5 * (m1 + m2)
        } else {
            (w1 * m1 + w2 * m2) / (w1 + w2)
        };
    }
}

/// Value and derivative of the Hermite interpolant through `(x, y)` with node slopes `s`.
fn hermite(x: &[f64], y: &[f64], s: &[f64], xq: f64) -> (f64, f64) {
    let n = x.len();
    if xq <= x[0] {
        return (y[0] + s[0] * (xq - x[0]), s[0]);
    }
    if xq >= x[n - 1] {
        return (y[n - 1] + s[n - 1] * (xq - x[n - 1]), s[n - 1]);
    }
    let i = x.partition_point(|&v| v <= xq).saturating_sub(1).min(n - 2);
    let h = x[i + 1] - x[i];
    let t = (xq - x[i]) / h;
    let (s0, s1) = (s[i], s[i + 1]);
    let h00 = (1.0 + 2.0 * t) * (1.0 - t) * (1.0 - t);
    let h10 = t * (1.0 - t) * (1.0 - t);
    let h01 = t * t * (3.0 - 2.0 * t);
    let h11 = t * t * (t - 1.0);
    let value = h00 * y[i] + h10 * h * s0 + h01 * y[i + 1] + h11 * h * s1;
    let d00 = 6.0 * t * (t - 1.0) / h;
    let d10 = (1.0 - t) * (1.0 - 3.0 * t);
    let d11 = t * (3.0 * t - 2.0);
    (value, d00 * (y[i] - y[i + 1]) + d10 * s0 + d11 * s1)
}

impl PumpMap {
    fn load() -> Result<PumpMap, String> {
        let path = crate::eha::library_dir().join("pump_torque.csv");
        let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let rows: Vec<Vec<f64>> = text
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty() && !l.starts_with('#'))
            .map(|l| {
                l.split(',')
                    .map(|c| c.trim().parse::<f64>().unwrap_or(f64::NAN))
                    .collect::<Vec<f64>>()
            })
            .filter(|r| r.iter().any(|v| v.is_finite()))
            .collect();
        let (rpm, bar) = (2.0 * PI / 60.0, 1e5);
        let u2: Vec<f64> = rows[0][1..].iter().map(|v| v * bar).collect();
        let u1: Vec<f64> = rows[1..].iter().map(|r| r[0] * rpm).collect();
        let values: Vec<f64> = rows[1..].iter().flat_map(|r| r[1..].to_vec()).collect();
        let (n1, n2) = (u1.len(), u2.len());
        if n1 > MAX_GRID || n2 > MAX_GRID || values.len() != n1 * n2 {
            return Err("pump map: unexpected grid".into());
        }
        let mut slopes = vec![0.0; n1 * n2];
        let mut column = [0.0; MAX_GRID];
        for j in 0..n2 {
            for i in 0..n1 {
                column[i] = values[i * n2 + j];
            }
            akima_slopes(&u1, &column[..n1], &mut slopes[j * n1..(j + 1) * n1]);
        }
        Ok(PumpMap { u1, u2, values, slopes })
    }

    /// Along speed on every pressure grid line: values and speed derivatives.
    fn lines(&self, w: f64, along: &mut [f64], along_d: &mut [f64]) {
        let (n1, n2) = (self.u1.len(), self.u2.len());
        let mut column = [0.0; MAX_GRID];
        for j in 0..n2 {
            for i in 0..n1 {
                column[i] = self.values[i * n2 + j];
            }
            let (v, d) = hermite(&self.u1, &column[..n1], &self.slopes[j * n1..(j + 1) * n1], w);
            along[j] = v;
            along_d[j] = d;
        }
    }

    fn value(&self, w: f64, dp: f64) -> f64 {
        let n2 = self.u2.len();
        let (mut along, mut along_d, mut s) = ([0.0; MAX_GRID], [0.0; MAX_GRID], [0.0; MAX_GRID]);
        self.lines(w, &mut along, &mut along_d);
        akima_slopes(&self.u2, &along[..n2], &mut s);
        hermite(&self.u2, &along[..n2], &s[..n2], dp).0
    }

    /// Value, d/dw and d/d(dp).
    fn with_partials(&self, w: f64, dp: f64) -> (f64, f64, f64) {
        let n2 = self.u2.len();
        let (mut along, mut along_d, mut s) = ([0.0; MAX_GRID], [0.0; MAX_GRID], [0.0; MAX_GRID]);
        self.lines(w, &mut along, &mut along_d);
        akima_slopes(&self.u2, &along[..n2], &mut s);
        let (v, d_dp) = hermite(&self.u2, &along[..n2], &s[..n2], dp);
        akima_slopes(&self.u2, &along_d[..n2], &mut s);
        let (d_w, _) = hermite(&self.u2, &along_d[..n2], &s[..n2], dp);
        (v, d_w, d_dp)
    }
}

/// Discrete state of the controllers and noise sources.
#[derive(Clone, Copy, Debug, Default)]
struct Discrete {
    // DiscretePID
    e: f64,
    i: f64,
    d: f64,
    unlimited: f64,
    u: f64,
    // speed controller
    e_w: f64,
    i_w: f64,
    m_unlimited: f64,
    m: f64,
    // noise: samples drawn and held values
    k: [f64; 3],
    noise: [f64; 3],
}

pub struct HandEha {
    p: P,
    map: PumpMap,
    disc: Discrete,
    /// Laminar regime of each line (the held relation `Re < Re_crit`).
    laminar: [bool; 2],
    sparsity: Sparsity,
    /// Position of `(row, col)` in the CSC values.
    pos: [[usize; N]; N],
}

const PATTERN: &[(usize, &[usize])] = &[
    (0, &[0, 13]),
    (1, &[1]),
    (2, &[2, 8]),
    (3, &[3, 4, 6, 7, 8]),
    (4, &[3, 4, 6, 7, 8]),
    (5, &[5, 8]),
    (6, &[3, 4, 6, 7, 8]),
    (7, &[3, 4, 6, 7, 8]),
    (8, &[6, 7, 8, 11, 12]),
    (9, &[9, 11, 14]),
    (10, &[10, 12, 15]),
    (11, &[8, 9, 11]),
    (12, &[8, 10, 12]),
    (13, &[13, 16]),
    (14, &[9, 13, 14, 16]),
    (15, &[10, 13, 15, 16]),
    (16, &[14, 15, 16]),
];

/// Intermediate values of the power electronics shared by several rows.
struct Drive {
    /// Voltage commands before the limit, and their partials by (id, iq, w, xd, xq).
    a: f64,
    b: f64,
    scale: f64,
    vd: f64,
    vq: f64,
    iq_ref: f64,
}

impl HandEha {
    fn new() -> Result<HandEha, String> {
        let mut cells: Vec<(usize, usize)> = PATTERN
            .iter()
            .flat_map(|&(r, cols)| cols.iter().map(move |&c| (r, c)))
            .collect();
        cells.sort_by_key(|&(r, c)| (c, r));
        let mut col_start = vec![0; N + 1];
        let mut pos = [[usize::MAX; N]; N];
        for (k, &(r, c)) in cells.iter().enumerate() {
            col_start[c + 1] += 1;
            pos[r][c] = k;
        }
        for c in 0..N {
            col_start[c + 1] += col_start[c];
        }
        let row_index = cells.iter().map(|&(r, _)| r).collect();
        Ok(HandEha {
            p: P::new(),
            map: PumpMap::load()?,
            disc: Discrete::default(),
            laminar: [true; 2],
            sparsity: Sparsity { col_start, row_index },
            pos,
        })
    }

    fn start(&self) -> Vec<f64> {
        let mut y = vec![0.0; self.size()];
        y[11] = 2e5;
        y[12] = 2e5;
        y[13] = self.p.x0;
        y[14] = self.p.p0;
        y[15] = self.p.p0;
        y
    }

    fn drive(&self, y: &[f64]) -> Drive {
        let p = &self.p;
        let (xd, xq, id, iq, w) = (y[3], y[4], y[6], y[7], y[8]);
        let iq_ref = (self.disc.m / (1.5 * p.pp_pe * p.psi_pe)).max(-p.i_max).min(p.i_max);
        let a = p.kp_d * -id + xd - p.ff * p.pp_pe * w * p.lq_pe * iq;
        let b = p.kp_q * (iq_ref - iq) + xq + p.ff * p.pp_pe * w * (p.ld_pe * id + p.psi_pe);
        let scale = 1f64.min(p.v_max / (a * a + b * b + 1e-18).sqrt());
        Drive {
            a,
            b,
            scale,
            vd: scale * a,
            vq: scale * b,
            iq_ref,
        }
    }

    /// Darcy-Weisbach loss of line `l` at flow `q` and its derivative.
    fn pipe(&self, l: usize, q: f64) -> (f64, f64) {
        let p = &self.p;
        let vel = q / p.line_area[l];
        if self.laminar[l] {
            (p.lam[l] * q, p.lam[l])
        } else {
            let a = vel.abs();
            let f = p.blasius[l] * a.powf(0.75);
            (f * vel, 1.75 * f / p.line_area[l])
        }
    }

    fn elbow(&self, l: usize, q: f64) -> (f64, f64) {
        let vel = q / self.p.bend_area[l];
        (
            self.p.bend[l] * vel * vel.abs(),
            2.0 * self.p.bend[l] * vel.abs() / self.p.bend_area[l],
        )
    }

    /// Flow through a check valve from the tank into a line at pressure `pl`, and
    /// its derivative by `pl`.
    fn check(&self, pl: f64) -> (f64, f64) {
        let p = &self.p;
        let dp = p.p_tank - pl;
        let xr = (dp - p.p_crack) / (p.p_open - p.p_crack);
        let x = xr.max(0.0).min(1.0);
        let dx = if xr > 0.0 && xr < 1.0 {
            1.0 / (p.p_open - p.p_crack)
        } else {
            0.0
        };
        let area = p.a_leak + (p.a_max - p.a_leak) * x;
        let s = (dp * dp + p.p_tr * p.p_tr).sqrt();
        let g = (2.0 / (p.rho_cv * s)).sqrt();
        let q = p.cd * area * dp * g;
        let dg = -0.5 * g * dp / (s * s);
        let dq_ddp = p.cd * ((p.a_max - p.a_leak) * dx * dp * g + area * (g + dp * dg));
        (q, -dq_ddp)
    }

    fn rot_friction(&self, w: f64) -> (f64, f64) {
        let p = &self.p;
        let e = (-(w / p.w_s).powi(2)).exp();
        let level = p.tau_c + (p.tau_s - p.tau_c) * e;
        let th = (w / p.w_th).tanh();
        let d_level = (p.tau_s - p.tau_c) * e * (-2.0 * w / (p.w_s * p.w_s));
        (
            level * th + p.d_rot * w,
            d_level * th + level * (1.0 - th * th) / p.w_th + p.d_rot,
        )
    }

    fn tr_friction(&self, v: f64) -> (f64, f64) {
        let p = &self.p;
        let e = (-(v / p.v_s).powi(2)).exp();
        let level = p.f_c + (p.f_s - p.f_c) * e;
        let th = (v / p.v_th).tanh();
        let d_level = (p.f_s - p.f_c) * e * (-2.0 * v / (p.v_s * p.v_s));
        (
            level * th + p.d_tr * v,
            d_level * th + level * (1.0 - th * th) / p.v_th + p.d_tr,
        )
    }

    /// Root function of line `l`: `Re - Re_crit`.
    fn reynolds_margin(&self, l: usize, y: &[f64]) -> f64 {
        let p = &self.p;
        (y[9 + l] / p.line_area[l]).abs() * p.line_d[l] / p.line_nu[l] - p.re_crit[l]
    }

    /// The clocked updates at `t`: `pid` for the 2 kHz controllers, `noise[i]` per source.
    fn tick(&mut self, t: f64, y: &[f64], pid: bool, noise: [bool; 3]) {
        let p = self.p.clone();
        let pre = self.disc;
        let d = &mut self.disc;
        if pid {
            let x_set = if t >= p.t_step { p.step } else { 0.0 };
            let e = x_set / p.error_unit - y[0] / p.error_unit;
            d.e = e;
            d.d = (pre.d + p.kd * p.nd * (e - pre.e)) / (1.0 + p.nd * p.ts);
            d.i = if (pre.unlimited > p.u_max && e > 0.0) || (pre.unlimited < p.u_min && e < 0.0) {
                pre.i
            } else {
                pre.i + p.ki * p.ts * e
            };
            d.unlimited = p.kp * e + d.i + d.d;
            d.u = d.unlimited.max(p.u_min).min(p.u_max);
            let e_w = y[1] - y[2];
            d.e_w = e_w;
            d.i_w = if (pre.m_unlimited > p.m_max && e_w > 0.0) || (pre.m_unlimited < -p.m_max && e_w < 0.0) {
                pre.i_w
            } else {
                pre.i_w + p.ki_w * p.ts * e_w
            };
            d.m_unlimited = p.j_pe * (p.kp_w * e_w + d.i_w);
            d.m = d.m_unlimited.max(-p.m_max).min(p.m_max);
        }
        for s in 0..3 {
            if noise[s] {
                d.k[s] = pre.k[s] + 1.0;
                d.noise[s] = p.noise_sigma[s] * gaussian(p.noise_seed[s], d.k[s]);
            }
        }
    }
}

/// ehac's `gaussian(seed, k)` (SplitMix64 and Box-Muller), so both draw the same noise.
fn gaussian(seed: f64, index: f64) -> f64 {
    let mix = |mut z: u64| {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    let key = mix((seed as i64 as u64) ^ mix(index as i64 as u64));
    let unit = |bits: u64| ((bits >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
    let (u1, u2) = (unit(key), unit(mix(key)));
    (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
}

impl DaeSystem for HandEha {
    fn size(&self) -> usize {
        N
    }

    fn differential(&self) -> Vec<bool> {
        vec![true; N]
    }

    fn residual(&mut self, _t: f64, y: &[f64], yp: &[f64], f: &mut [f64]) {
        let p = &self.p;
        let dc = &self.disc;
        let (x_f, w_set_f, w_f) = (y[0], y[1], y[2]);
        let (id, iq, w) = (y[6], y[7], y[8]);
        let (q_a, q_b, p_va, p_vb) = (y[9], y[10], y[11], y[12]);
        let (s, p_ca, p_cb, v) = (y[13], y[14], y[15], y[16]);
        let dr = self.drive(y);
        let noise = dc.noise[0] + dc.noise[1] + dc.noise[2];
        f[0] = yp[0] - p.w_filter * (s - p.x0 + noise - x_f);
        f[1] = p.t_set * yp[1] - (dc.u * p.speed_unit - w_set_f);
        f[2] = p.t_act * yp[2] - (w - w_f);
        f[3] = yp[3] - (p.ki_c * -id + p.ki_c / p.kp_d * (dr.vd - dr.a));
        f[4] = yp[4] - (p.ki_c * (dr.iq_ref - iq) + p.ki_c / p.kp_q * (dr.vq - dr.b));
        f[5] = w - yp[5];
        f[6] = dr.vd - (p.rs * id + p.ld * yp[6] - p.pp * w * p.lq * iq);
        f[7] = dr.vq - (p.rs * iq + p.lq * yp[7] + p.pp * w * (p.ld * id + p.psi));
        let tau_pump = self.map.value(w, p_va - p_vb);
        let (tau_f, _) = self.rot_friction(w);
        f[8] = p.j * yp[8] - (1.5 * p.pp * (p.psi * iq + (p.ld - p.lq) * id * iq) - (tau_pump + tau_f));
        let (loss_a, _) = self.pipe(0, q_a);
        let (bend_a, _) = self.elbow(0, q_a);
        f[9] = p.inertance[0] * yp[9] - (p_va - loss_a - bend_a - p_ca);
        let (loss_b, _) = self.pipe(1, q_b);
        let (bend_b, _) = self.elbow(1, q_b);
        f[10] = p.inertance[1] * yp[10] - (p_vb - loss_b - bend_b - p_cb);
        let (check_a, _) = self.check(p_va);
        let (check_b, _) = self.check(p_vb);
        f[11] = p.cap_v * yp[11] - p.disp * w + q_a - check_a;
        f[12] = p.cap_v * yp[12] + p.disp * w + q_b - check_b;
        f[13] = v - yp[13];
        f[14] = (p.v0_a + p.area * s) * yp[14] - p.beta * (q_a - p.area * v);
        f[15] = (p.v0_b + p.area * (p.stroke - s)) * yp[15] - p.beta * (q_b + p.area * v);
        let (fr, _) = self.tr_friction(v);
        f[16] = p.mass * yp[16] - (p_ca * p.area - p_cb * p.area - fr);
    }

    fn jacobian_sparsity(&self) -> &Sparsity {
        &self.sparsity
    }

    fn jacobian(&mut self, _t: f64, y: &[f64], yp: &[f64], cj: f64, values: &mut [f64]) {
        let p = &self.p;
        let pos = &self.pos;
        let mut set = |r: usize, c: usize, v: f64| values[pos[r][c]] = v;
        let (id, iq, w) = (y[6], y[7], y[8]);
        let (q_a, q_b, p_va, p_vb) = (y[9], y[10], y[11], y[12]);
        let (s, v) = (y[13], y[16]);
        // x_f
        set(0, 0, cj + p.w_filter);
        set(0, 13, -p.w_filter);
        set(1, 1, cj * p.t_set + 1.0);
        set(2, 2, cj * p.t_act + 1.0);
        set(2, 8, -1.0);
        // The drive: partials of a, b over (xd, xq, id, iq, w) = columns 3, 4, 6, 7, 8.
        let dr = self.drive(y);
        let cols = [3usize, 4, 6, 7, 8];
        let da = [
            1.0,
            0.0,
            -p.kp_d,
            -p.ff * p.pp_pe * w * p.lq_pe,
            -p.ff * p.pp_pe * p.lq_pe * iq,
        ];
        let db = [
            0.0,
            1.0,
            p.ff * p.pp_pe * w * p.ld_pe,
            -p.kp_q,
            p.ff * p.pp_pe * (p.ld_pe * id + p.psi_pe),
        ];
        let rho2 = dr.a * dr.a + dr.b * dr.b + 1e-18;
        let rho = rho2.sqrt();
        let limited = p.v_max / rho < 1.0;
        let (ds_da, ds_db) = if limited {
            (-p.v_max * dr.a / (rho2 * rho), -p.v_max * dr.b / (rho2 * rho))
        } else {
            (0.0, 0.0)
        };
        let (kd, kq) = (p.ki_c / p.kp_d, p.ki_c / p.kp_q);
        for k in 0..5 {
            let ds = ds_da * da[k] + ds_db * db[k];
            let dvd = dr.scale * da[k] + dr.a * ds;
            let dvq = dr.scale * db[k] + dr.b * ds;
            let c = cols[k];
            let mut r3 = -kd * (dvd - da[k]);
            let mut r4 = -kq * (dvq - db[k]);
            let mut r6 = dvd;
            let mut r7 = dvq;
            match c {
                3 => r3 += cj,
                4 => r4 += cj,
                6 => {
                    r3 += p.ki_c;
                    r6 -= p.rs + p.ld * cj;
                    r7 -= p.pp * w * p.ld;
                }
                7 => {
                    r4 += p.ki_c;
                    r6 += p.pp * w * p.lq;
                    r7 -= p.rs + p.lq * cj;
                }
                _ => {
                    r6 += p.pp * p.lq * iq;
                    r7 -= p.pp * (p.ld * id + p.psi);
                }
            }
            set(3, c, r3);
            set(4, c, r4);
            set(6, c, r6);
            set(7, c, r7);
        }
        set(5, 5, -cj);
        set(5, 8, 1.0);
        // Rotor.
        let (_, t_w, t_dp) = self.map.with_partials(w, p_va - p_vb);
        let (_, dfr) = self.rot_friction(w);
        set(8, 8, cj * p.j + t_w + dfr);
        set(8, 6, -1.5 * p.pp * (p.ld - p.lq) * iq);
        set(8, 7, -1.5 * p.pp * (p.psi + (p.ld - p.lq) * id));
        set(8, 11, t_dp);
        set(8, 12, -t_dp);
        // Lines.
        let (_, dla) = self.pipe(0, q_a);
        let (_, dba) = self.elbow(0, q_a);
        set(9, 9, cj * p.inertance[0] + dla + dba);
        set(9, 11, -1.0);
        set(9, 14, 1.0);
        let (_, dlb) = self.pipe(1, q_b);
        let (_, dbb) = self.elbow(1, q_b);
        set(10, 10, cj * p.inertance[1] + dlb + dbb);
        set(10, 12, -1.0);
        set(10, 15, 1.0);
        // Pump-port volumes.
        let (_, dca) = self.check(p_va);
        let (_, dcb) = self.check(p_vb);
        set(11, 11, cj * p.cap_v - dca);
        set(11, 8, -p.disp);
        set(11, 9, 1.0);
        set(12, 12, cj * p.cap_v - dcb);
        set(12, 8, p.disp);
        set(12, 10, 1.0);
        // Cylinder and moving mass.
        set(13, 13, -cj);
        set(13, 16, 1.0);
        set(14, 14, cj * (p.v0_a + p.area * s));
        set(14, 13, p.area * yp[14]);
        set(14, 9, -p.beta);
        set(14, 16, p.beta * p.area);
        set(15, 15, cj * (p.v0_b + p.area * (p.stroke - s)));
        set(15, 13, -p.area * yp[15]);
        set(15, 10, -p.beta);
        set(15, 16, -p.beta * p.area);
        let (_, dfv) = self.tr_friction(v);
        set(16, 14, -p.area);
        set(16, 15, p.area);
        set(16, 16, cj * p.mass + dfv);
    }

    fn root_count(&self) -> usize {
        2
    }

    fn roots(&mut self, _t: f64, y: &[f64], _yp: &[f64], out: &mut [f64]) {
        out[0] = self.reynolds_margin(0, y);
        out[1] = self.reynolds_margin(1, y);
    }
}

pub struct HandResult {
    pub stats: SolverStats,
    pub events: usize,
    pub finals: Vec<(String, f64)>,
    pub rows: usize,
    /// Recorded rows: time and (eha.x, eha.n, eha.p_a, eha.p_b).
    pub time: Vec<f64>,
    pub signals: Vec<[f64; 4]>,
}

fn options() -> IdaOptions {
    crate::rc::ida_options(RTOL)
}

struct Clock {
    period: f64,
    next: u64,
}

impl Clock {
    fn due(&self) -> f64 {
        self.next as f64 * self.period
    }
}

/// The run, as ehac's event loop does it (see the module comment).
struct Run {
    ida: Ida<HandEha>,
    /// The 2 kHz clock, then the three noise clocks (all start at 0).
    clocks: [Clock; 4],
    events: usize,
    time: Vec<f64>,
    rows: Vec<[f64; 4]>,
}

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

impl Run {
    fn record(&mut self) {
        let (y, x0) = (self.ida.y(), self.ida.system().p.x0);
        self.time.push(self.ida.t());
        self.rows.push([y[13] - x0, y[8], y[14], y[15]]);
    }

    fn next_time_event(&self, after: f64) -> Option<f64> {
        self.clocks
            .iter()
            .map(Clock::due)
            .filter(|&t| t > after)
            .fold(None, |acc: Option<f64>, t| Some(acc.map_or(t, |a| a.min(t))))
    }

    fn arm(&mut self, after: f64, t_end: f64) -> Result<(), String> {
        match self.next_time_event(after) {
            Some(te) if te <= t_end => self.ida.set_stop_time(te).map_err(err),
            _ => {
                self.ida.clear_stop_time();
                Ok(())
            }
        }
    }

    fn relations_at(&self, y: &[f64]) -> [bool; 2] {
        let sys = self.ida.system();
        [sys.reynolds_margin(0, y) < 0.0, sys.reynolds_margin(1, y) < 0.0]
    }

    fn handle_event(&mut self, t: f64, roots: Option<&[i32]>, record_before: bool) -> Result<(), String> {
        if record_before {
            self.record();
        }
        self.events += 1;
        let mut fired = [false; 2];
        if let Some(roots) = roots {
            for l in 0..2 {
                if roots[l] != 0 {
                    fired[l] = true;
                    // `Re < Re_crit` on the side the crossing goes to.
                    self.ida.system_mut().laminar[l] = f64::from(roots[l]) < 0.0;
                }
            }
        }
        let mut ticking = [false; 4];
        for (c, clock) in self.clocks.iter_mut().enumerate() {
            let due = clock.due();
            if (due - t).abs() <= 1e-12 * t.abs().max(clock.period) {
                clock.next += 1;
                ticking[c] = true;
            }
        }
        if ticking.iter().any(|&x| x) {
            let y = self.ida.y().to_vec();
            self.ida
                .system_mut()
                .tick(t, &y, ticking[0], [ticking[1], ticking[2], ticking[3]]);
        }
        for _ in 0..20 {
            let (y, yp) = (self.ida.y().to_vec(), self.ida.yp().to_vec());
            self.ida.reinit(t, &y, &yp).map_err(err)?;
            let step = INTERVAL.min(1e-3 * INTERVAL.max(t.abs()).max(1e-9)).max(1e-12);
            self.ida.calc_ic(t + step).map_err(err)?;
            let (y, yp) = (self.ida.y().to_vec(), self.ida.yp().to_vec());
            let now = self.relations_at(&y);
            let h = 1e-6 * INTERVAL;
            let ahead: Vec<f64> = y.iter().zip(&yp).map(|(a, b)| a + h * b).collect();
            let ahead = self.relations_at(&ahead);
            let mut changed = false;
            for l in 0..2 {
                let value = if fired[l] { ahead[l] } else { now[l] };
                if value != self.ida.system().laminar[l] {
                    self.ida.system_mut().laminar[l] = value;
                    changed = true;
                }
            }
            if !changed {
                self.record();
                return Ok(());
            }
        }
        Err(format!("events do not settle at t = {t}"))
    }
}

fn run(t_end: f64) -> Result<Run, String> {
    let sys = HandEha::new()?;
    let y0 = sys.start();
    let yp0 = vec![0.0; y0.len()];
    let p = sys.p.clone();
    let mut r = Run {
        ida: Ida::new(sys, 0.0, &y0, &yp0, &options()).map_err(err)?,
        clocks: [
            Clock { period: p.ts, next: 0 },
            Clock {
                period: p.noise_ts[0],
                next: 0,
            },
            Clock {
                period: p.noise_ts[1],
                next: 0,
            },
            Clock {
                period: p.noise_ts[2],
                next: 0,
            },
        ],
        events: 0,
        time: Vec::new(),
        rows: Vec::new(),
    };
    let laminar = r.relations_at(&y0);
    r.ida.system_mut().laminar = laminar;
    for _ in 0..5 {
        r.ida.calc_ic(INTERVAL.min(t_end)).map_err(err)?;
        let y = r.ida.y().to_vec();
        let now = r.relations_at(&y);
        if now == r.ida.system().laminar {
            break;
        }
        r.ida.system_mut().laminar = now;
    }
    // Every clock ticks at the start: an initial event.
    r.handle_event(0.0, None, false)?;
    let steps = (t_end / INTERVAL).round().max(1.0) as usize;
    let reached = |t: f64, t_out: f64| t_out - t <= 1e-12 * t.abs().max(t_out.abs());
    let mut k = 1;
    r.arm(0.0, t_end)?;
    while k <= steps {
        let t_out = if k == steps { t_end } else { INTERVAL * k as f64 };
        match r.ida.step_to(t_out).map_err(err)? {
            StepOutcome::Reached { .. } => {
                r.record();
                k += 1;
            }
            StepOutcome::StopTime { t } => {
                r.handle_event(t, None, true)?;
                r.arm(t, t_end)?;
                if reached(t, t_out) {
                    k += 1;
                }
            }
            StepOutcome::Root { t, roots } => {
                let sys = r.ida.system();
                let switches = (0..2).any(|l| roots[l] != 0 && (f64::from(roots[l]) < 0.0) != sys.laminar[l]);
                if switches {
                    r.handle_event(t, Some(&roots), true)?;
                }
                if reached(t, t_out) {
                    k += 1;
                }
            }
        }
    }
    Ok(r)
}

pub fn simulate() -> Result<HandResult, String> {
    let r = run(T_END)?;
    let last = r.rows.last().copied().unwrap_or([f64::NAN; 4]);
    let finals = ["eha.x", "eha.n", "eha.p_a", "eha.p_b"]
        .iter()
        .zip(last)
        .map(|(n, v)| (n.to_string(), v))
        .collect();
    Ok(HandResult {
        stats: r.ida.stats(),
        events: r.events,
        finals,
        rows: r.rows.len(),
        time: r.time,
        signals: r.rows,
    })
}

/// The integrator at `t`, after the event there, for evaluation loops.
pub fn fixed_state(t: f64) -> Result<Ida<HandEha>, String> {
    Ok(run(t)?.ida)
}

/// Largest relative deviation of the analytic Jacobian from central differences
/// of the residual at the state of `t`, with the (row, col) where it occurs.
pub fn check_jacobian(t: f64) -> Result<(f64, usize, usize, f64, f64), String> {
    let mut ida = fixed_state(t)?;
    let n = ida.system().size();
    let (t, y, yp) = (ida.t(), ida.y().to_vec(), ida.yp().to_vec());
    let sys = ida.system_mut();
    let cj = 1e4;
    let mut jac = vec![0.0; sys.sparsity.nnz()];
    sys.jacobian(t, &y, &yp, cj, &mut jac);
    let mut worst = (0.0, 0, 0, 0.0, 0.0);
    let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
    for c in 0..n {
        let h = 1e-7 * y[c].abs().max(1e-3);
        let (mut yu, mut ypu) = (y.clone(), yp.clone());
        yu[c] += h;
        ypu[c] += cj * h;
        sys.residual(t, &yu, &ypu, &mut fp);
        yu[c] -= 2.0 * h;
        ypu[c] -= 2.0 * cj * h;
        sys.residual(t, &yu, &ypu, &mut fm);
        for r in 0..n {
            let fd = (fp[r] - fm[r]) / (2.0 * h);
            let an = if sys.pos[r][c] == usize::MAX {
                0.0
            } else {
                jac[sys.pos[r][c]]
            };
            let dev = (fd - an).abs() / (fd.abs().max(an.abs()).max(1e-6));
            if dev > worst.0 && (fd - an).abs() > 1e-9 {
                worst = (dev, r, c, fd, an);
            }
        }
    }
    Ok(worst)
}

/// Nanoseconds per value of the pump map: ehac's `Table::eval` (the table the
/// compiled model holds) and the allocation-free evaluation here, timed in
/// alternation at the same point; also the largest difference of the two values.
pub fn table_timing(table: &ehac_compiler::table::Table) -> Result<(f64, f64, f64), String> {
    let map = PumpMap::load()?;
    let (w, dp) = (157.3, 3.1e6);
    let (a, b) = (table.eval(w, dp, 0), map.value(w, dp));
    let (ra, rb, _) = crate::measure::rate_pair(
        || {
            crate::measure::keep(table.eval(crate::measure::keep(w), dp, 0));
        },
        || {
            crate::measure::keep(map.value(crate::measure::keep(w), dp));
        },
        0.02,
        7,
    );
    Ok((1e9 / ra, 1e9 / rb, (a - b).abs()))
}
