//! The EHA inertia-load step written by hand as the minimal model a careful engineer
//! would code directly against `DaeSystem`: the physics of examples/eha/lib/eha.eham
//! and the standard-library components it uses, the same parameter values, the same
//! discrete controllers (DiscretePID at 2 kHz, the speed controller of the power
//! electronics at 2 kHz, three NoiseSources) and the same event logic as ehac's
//! event loop (clock ticks as IDA stop times; the laminar/turbulent switches of the
//! two lines and the four relations of the field weakening as root functions;
//! `IDAReInit` + `IDACalcIC` after each event, and relations taking the side ehac
//! gives them there).
//!
//! The piston and the load are one rigid body (`(m_piston + m_load) v' = F`), so
//! the system is the 18 states alone, with no algebraic unknowns; ehac reaches the
//! same structure (18 states, 61 Jacobian nonzeros) by eliminating the algebraic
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
//!  5 phi    rotor angle                                                 17 id_fw field weakening
//! ```

// Index loops over the fixed state layout read like the equations; `max(..).min(..)`
// is kept (not `clamp`) because it is what ehac evaluates for `min(max(..))`.
#![allow(clippy::needless_range_loop, clippy::manual_clamp)]

use std::f64::consts::PI;

use ehac_solver::{DaeSystem, Ida, IdaOptions, SolverStats, Sparsity, StepOutcome};

mod drive;
mod pump_map;

use drive::{Drive, Grad, COLS};
use pump_map::PumpMap;

/// Unknowns, all of them states.
const N: usize = 18;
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
    /// `v_max sqrt(1 - q_reserve^2)`.
    vd_max: f64,
    rs_pe: f64,
    k_fw: f64,
    m_fw: f64,
    id_fw_max: f64,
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
        let l_eq = 12.0;
        let line = |length: f64, elbows: f64| {
            let d = 2.0 * 9.0 * mm;
            let area = PI * d * d / 4.0;
            let lam = 32.0 * rho * nu * length / (d * d) / area;
            // 0.3164 / Re^0.25 * L/d * rho/2 * vel|vel| with Re = |vel| d / nu.
            let blasius = 0.3164 * (d / nu).powf(-0.25) * length / d * rho / 2.0;
            let k = l_eq * elbows * 0.026;
            (area, d, lam, blasius, k * rho / 2.0, rho * length / area)
        };
        let (a_area, a_d, a_lam, a_bl, a_bend, a_i) = line(160.0 * mm, 1.0);
        let (b_area, b_d, b_lam, b_bl, b_bend, b_i) = line(420.0 * mm, 3.0);
        let n_max = 3000.0 * rpm;
        let v_max = 560.0 / 3f64.sqrt();
        let q_reserve: f64 = 0.1;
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
            t_set: 0.63e-6,
            t_act: 1.23e-6,
            m_max: 90.0,
            i_max: 55.2,
            kp_d: 12.6,
            kp_q: 20.1,
            ki_c: 2320.0,
            v_max,
            vd_max: v_max * (1.0 - q_reserve * q_reserve).sqrt(),
            rs_pe: 1.5,
            k_fw: 200.0,
            m_fw: 0.95,
            // psi / Ld
            id_fw_max: 0.214 / 10e-3,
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
    /// The held value of each relation of [`RELATIONS`].
    relations: [bool; RELATIONS.len()],
    sparsity: Sparsity,
    /// Position of `(row, col)` in the CSC values.
    pos: [[usize; N]; N],
}

const PATTERN: &[(usize, &[usize])] = &[
    (0, &[0, 13]),
    (1, &[1]),
    (2, &[2, 8]),
    (3, &[3, 6, 7, 8, 17]),
    (4, &[3, 4, 6, 7, 8, 17]),
    (5, &[5, 8]),
    (6, &[3, 6, 7, 8, 17]),
    (7, &[3, 4, 6, 7, 8, 17]),
    (8, &[6, 7, 8, 11, 12]),
    (9, &[9, 11, 14]),
    (10, &[10, 12, 15]),
    (11, &[8, 9, 11]),
    (12, &[8, 10, 12]),
    (13, &[13, 16]),
    (14, &[9, 13, 14, 16]),
    (15, &[10, 13, 15, 16]),
    (16, &[14, 15, 16]),
    (17, &[8, 17]),
];

/// How a relation compares its root function with zero.
#[derive(Clone, Copy, Debug)]
enum Cmp {
    Lt,
    Le,
    Ge,
    Gt,
}

impl Cmp {
    fn holds(self, g: f64) -> bool {
        match self {
            Cmp::Lt => g < 0.0,
            Cmp::Le => g <= 0.0,
            Cmp::Ge => g >= 0.0,
            Cmp::Gt => g > 0.0,
        }
    }
}

/// The root functions (see [`HandEha::root_values`]).
const ROOTS: usize = 5;

/// The relations of the model's `if` conditions, which change only at events, as
/// (root function, comparison): `Re < Re_crit` of line A and of line B; the field
/// weakening's `id_fw >= 0`, `v_excess < 0`, `id_fw <= -id_fw_max`, `v_excess > 0`.
const RELATIONS: [(usize, Cmp); 6] = [
    (0, Cmp::Lt),
    (1, Cmp::Lt),
    (2, Cmp::Ge),
    (3, Cmp::Lt),
    (4, Cmp::Le),
    (3, Cmp::Gt),
];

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
            relations: [false; RELATIONS.len()],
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
        drive::drive(&self.p, self.disc.m, y)
    }

    /// The field weakening's `if`: `id_fw` held at either end of its range.
    fn field_held(&self) -> bool {
        let r = &self.relations;
        (r[2] && r[3]) || (r[4] && r[5])
    }

    /// Darcy-Weisbach loss of line `l` at flow `q` and its derivative.
    fn pipe(&self, l: usize, q: f64) -> (f64, f64) {
        let p = &self.p;
        let vel = q / p.line_area[l];
        if self.relations[l] {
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
    /// The root functions of [`RELATIONS`]: `Re - Re_crit` of both lines, `id_fw`,
    /// `v_excess`, `id_fw + id_fw_max`.
    fn root_values(&self, y: &[f64]) -> [f64; ROOTS] {
        let p = &self.p;
        let margin = |l: usize| (y[9 + l] / p.line_area[l]).abs() * p.line_d[l] / p.line_nu[l] - p.re_crit[l];
        [margin(0), margin(1), y[17], self.drive(y).v_excess, y[17] + p.id_fw_max]
    }

    /// The value each relation takes just after `(t, y, y')`, by ehac's rule
    /// (`System::relations_after`): one that `crossed` its zero here keeps its side
    /// unless its function is on the other side and heads further into it; one
    /// exactly at zero takes the side the tangent moves into, or keeps its value;
    /// any other has the sign of its function.
    fn relations_after(&self, t: f64, y: &[f64], yp: &[f64], crossed: &[bool]) -> [bool; RELATIONS.len()] {
        let dt = (1e-6 * T_END / 500.0).max(1e-9 * t.abs());
        let ahead: Vec<f64> = y.iter().zip(yp).map(|(a, b)| a + dt * b).collect();
        let (g0, g1) = (self.root_values(y), self.root_values(&ahead));
        let mut out = self.relations;
        for (r, &(k, op)) in RELATIONS.iter().enumerate() {
            let (now, ahead, current) = (g0[k], g1[k], self.relations[r]);
            out[r] = if crossed[r] {
                let (side, heading) = (op.holds(now), op.holds(ahead));
                if now != 0.0 && side != current && heading == side {
                    side
                } else {
                    current
                }
            } else if now == 0.0 && ahead != 0.0 {
                op.holds(ahead)
            } else if now == 0.0 {
                current
            } else {
                op.holds(now)
            };
        }
        out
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
        f[3] = yp[3] - (p.ki_c * (dr.id_ref - id) + p.ki_c / p.kp_d * (dr.vd - dr.vd_u));
        f[4] = yp[4] - (p.ki_c * (dr.iq_ref - iq) + p.ki_c / p.kp_q * (dr.vq - dr.vq_u));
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
        let id_fw_rate = if self.field_held() { 0.0 } else { -p.k_fw * dr.v_excess };
        f[17] = yp[17] - id_fw_rate;
    }

    fn jacobian_sparsity(&self) -> &Sparsity {
        &self.sparsity
    }

    fn jacobian(&mut self, _t: f64, y: &[f64], yp: &[f64], cj: f64, values: &mut [f64]) {
        let p = &self.p;
        let pos = &self.pos;
        let (id, iq, w) = (y[6], y[7], y[8]);
        let (q_a, q_b, p_va, p_vb) = (y[9], y[10], y[11], y[12]);
        let (s, v) = (y[13], y[16]);
        // The drive, by the chain rule through its limits (columns `COLS`).
        let dr = self.drive(y);
        let g = drive::partials(p, self.disc.m, y, &dr);
        let (kd, kq) = (p.ki_c / p.kp_d, p.ki_c / p.kp_q);
        let mut row = |r: usize, grad: Grad| {
            for (k, &c) in COLS.iter().enumerate() {
                if pos[r][c] != usize::MAX {
                    values[pos[r][c]] = grad[k];
                }
            }
        };
        let (mut r3, mut r4, mut r6, mut r7) = ([0.0; 6], [0.0; 6], [0.0; 6], [0.0; 6]);
        for k in 0..6 {
            r3[k] = -p.ki_c * g.id_ref[k] - kd * (g.vd[k] - g.vd_u[k]);
            r4[k] = -p.ki_c * g.iq_ref[k] - kq * (g.vq[k] - g.vq_u[k]);
            r6[k] = g.vd[k];
            r7[k] = g.vq[k];
        }
        // The terms of the states themselves (xd, xq, id, iq, w = COLS[0..5]).
        r3[0] += cj;
        r4[1] += cj;
        r3[2] += p.ki_c;
        r4[3] += p.ki_c;
        r6[2] -= p.rs + p.ld * cj;
        r6[3] += p.pp * w * p.lq;
        r6[4] += p.pp * p.lq * iq;
        r7[2] -= p.pp * w * p.ld;
        r7[3] -= p.rs + p.lq * cj;
        r7[4] -= p.pp * (p.ld * id + p.psi);
        let mut r17 = [0.0; 6];
        if !self.field_held() {
            for k in 0..6 {
                r17[k] = p.k_fw * g.v_excess[k];
            }
        }
        r17[5] += cj;
        row(3, r3);
        row(4, r4);
        row(6, r6);
        row(7, r7);
        row(17, r17);
        let mut set = |r: usize, c: usize, v: f64| values[pos[r][c]] = v;
        // Filters.
        set(0, 0, cj + p.w_filter);
        set(0, 13, -p.w_filter);
        set(1, 1, cj * p.t_set + 1.0);
        set(2, 2, cj * p.t_act + 1.0);
        set(2, 8, -1.0);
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
        ROOTS
    }

    fn roots(&mut self, _t: f64, y: &[f64], _yp: &[f64], out: &mut [f64]) {
        out.copy_from_slice(&self.root_values(y));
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

    /// Settles the relations at `t` after a restart; whether any changed.
    fn settle(&mut self, t: f64, crossed: &[bool]) -> bool {
        let (y, yp) = (self.ida.y().to_vec(), self.ida.yp().to_vec());
        let settled = self.ida.system().relations_after(t, &y, &yp, crossed);
        let sys = self.ida.system_mut();
        let changed = settled != sys.relations;
        sys.relations = settled;
        changed
    }

    /// One event at `t`, recording the state before and after it as asked.
    fn handle_event(&mut self, t: f64, roots: Option<&[i32]>, before: bool, after: bool) -> Result<(), String> {
        if before {
            self.record();
        }
        self.events += 1;
        let mut crossed = [false; RELATIONS.len()];
        if let Some(roots) = roots {
            let sys = self.ida.system_mut();
            for (r, &(k, op)) in RELATIONS.iter().enumerate() {
                if roots[k] != 0 {
                    // The side the crossing goes to.
                    crossed[r] = true;
                    sys.relations[r] = op.holds(f64::from(roots[k]));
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
            let dt = T_END / 500.0;
            let step = dt.min(1e-3 * dt.max(t.abs()).max(1e-9)).max(1e-12);
            self.ida.calc_ic(t + step).map_err(err)?;
            if !self.settle(t, &crossed) {
                if after {
                    self.record();
                }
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
    let g = r.ida.system().root_values(&y0);
    r.ida.system_mut().relations = RELATIONS.map(|(k, op)| op.holds(g[k]));
    for _ in 0..5 {
        r.ida.calc_ic(INTERVAL.min(t_end)).map_err(err)?;
        if !r.settle(0.0, &[false; RELATIONS.len()]) {
            break;
        }
    }
    // Every clock ticks at the start: an initial event.
    r.handle_event(0.0, None, false, true)?;
    let steps = (t_end / INTERVAL).round().max(1.0) as usize;
    let reached = |t: f64, t_out: f64| t_out - t <= 1e-12 * t.abs().max(t_out.abs());
    // A root a rounding after the last event is that instant again: no rows of its own.
    let mut last_event = 0.0;
    let same_instant = |t: f64, last: f64| (t - last).abs() <= 1e-12 * t.abs().max(last.abs());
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
                let rows = !same_instant(t, last_event);
                r.handle_event(t, None, rows, rows)?;
                last_event = t;
                r.arm(t, t_end)?;
                if reached(t, t_out) {
                    k += 1;
                }
            }
            StepOutcome::Root { t, roots } => {
                let held = r.ida.system().relations;
                let switches = RELATIONS
                    .iter()
                    .zip(held)
                    .any(|(&(k, op), value)| roots[k] != 0 && op.holds(f64::from(roots[k])) != value);
                if switches {
                    let rows = !same_instant(t, last_event);
                    r.handle_event(t, Some(&roots), rows, rows)?;
                    last_event = t;
                } else {
                    // A zero the relation already stands for: restart past it, as ehac does.
                    let (y, yp) = (r.ida.y().to_vec(), r.ida.yp().to_vec());
                    r.ida.reinit(t, &y, &yp).map_err(err)?;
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

/// Largest relative deviation of the analytic Jacobian from forward differences
/// of the residual at the state of `t`, with the (row, col) where it occurs.
/// Forward, because at a kink (`min(id_fw, 0)` with `id_fw` held at 0) the analytic
/// partial is the one of the side `y + h` lies on, where a central difference
/// would average both. Differences below 1e-6 of the row's largest partial are
/// rounding (a residual of terms near 1e5 differenced over a small step), not counted.
pub fn check_jacobian(t: f64) -> Result<(f64, usize, usize, f64, f64), String> {
    let mut ida = fixed_state(t)?;
    let n = ida.system().size();
    let (t, y, yp) = (ida.t(), ida.y().to_vec(), ida.yp().to_vec());
    let sys = ida.system_mut();
    let cj = 1e4;
    let mut jac = vec![0.0; sys.sparsity.nnz()];
    sys.jacobian(t, &y, &yp, cj, &mut jac);
    let pos = sys.pos;
    let analytic = |r: usize, c: usize| if pos[r][c] == usize::MAX { 0.0 } else { jac[pos[r][c]] };
    let row_max: Vec<f64> = (0..n)
        .map(|r| (0..n).map(|c| analytic(r, c).abs()).fold(0.0, f64::max))
        .collect();
    let mut worst = (0.0, 0, 0, 0.0, 0.0);
    let (mut f0, mut fp) = (vec![0.0; n], vec![0.0; n]);
    sys.residual(t, &y, &yp, &mut f0);
    for c in 0..n {
        let h = 1e-5 * y[c].abs().max(1e-3);
        let (mut yu, mut ypu) = (y.clone(), yp.clone());
        yu[c] += h;
        ypu[c] += cj * h;
        sys.residual(t, &yu, &ypu, &mut fp);
        for r in 0..n {
            let fd = (fp[r] - f0[r]) / h;
            let an = analytic(r, c);
            let dev = (fd - an).abs() / (fd.abs().max(an.abs()).max(1e-6));
            if dev > worst.0 && (fd - an).abs() > 1e-6 * row_max[r] {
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
