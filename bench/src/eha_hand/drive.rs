//! The power electronics of the hand-written EHA below the speed controller: field
//! weakening, the shared current limit, and the dq current controllers with the
//! d-axis-priority voltage limit. Values for the residual; their partials by the
//! drive's states for the Jacobian, by the chain rule through each limit.

use super::P;

/// The states the drive reads: xd, xq, id, iq, w, id_fw.
pub(super) const COLS: [usize; 6] = [3, 4, 6, 7, 8, 17];

/// Partials by the states of [`COLS`], in that order.
pub(super) type Grad = [f64; 6];

/// The drive's intermediate values at one state.
pub(super) struct Drive {
    pub id_ref: f64,
    pub iq_max: f64,
    /// `M` over the torque per q ampere, before the current limit.
    pub iq_demand: f64,
    pub iq_ref: f64,
    /// The references' steady-state voltage, as its d and q parts.
    pub ed: f64,
    pub eq: f64,
    pub v_excess: f64,
    pub vd_u: f64,
    pub vq_u: f64,
    pub vd: f64,
    pub vq_max: f64,
    pub vq: f64,
}

/// Partials of the values of [`Drive`] that the residual reads.
pub(super) struct DriveGrad {
    pub id_ref: Grad,
    pub iq_ref: Grad,
    pub v_excess: Grad,
    pub vd_u: Grad,
    pub vq_u: Grad,
    pub vd: Grad,
    pub vq: Grad,
}

/// `min(max(x, -limit), limit)`, as the model writes it.
fn limit(x: f64, limit: f64) -> f64 {
    x.max(-limit).min(limit)
}

/// The drive at state `y` with demanded torque `m`.
pub(super) fn drive(p: &P, m: f64, y: &[f64]) -> Drive {
    let (xd, xq, id, iq, w, id_fw) = (y[3], y[4], y[6], y[7], y[8], y[17]);
    let id_ref = id_fw.min(0.0);
    let iq_max = (p.i_max * p.i_max - id_ref * id_ref).max(0.0).sqrt();
    let iq_demand = m / (1.5 * p.pp_pe * (p.psi_pe + (p.ld_pe - p.lq_pe) * id_ref));
    let iq_ref = limit(iq_demand, iq_max);
    let ed = p.rs_pe * id_ref - p.pp_pe * w * p.lq_pe * iq_ref;
    let eq = p.rs_pe * iq_ref + p.pp_pe * w * (p.ld_pe * id_ref + p.psi_pe);
    let v_excess = (ed * ed + eq * eq).sqrt() - p.m_fw * p.v_max;
    let vd_u = p.kp_d * (id_ref - id) + xd - p.ff * p.pp_pe * w * p.lq_pe * iq;
    let vq_u = p.kp_q * (iq_ref - iq) + xq + p.ff * p.pp_pe * w * (p.ld_pe * id + p.psi_pe);
    let vd = limit(vd_u, p.vd_max);
    let vq_max = (p.v_max * p.v_max - vd * vd).max(0.0).sqrt();
    Drive {
        id_ref,
        iq_max,
        iq_demand,
        iq_ref,
        ed,
        eq,
        v_excess,
        vd_u,
        vq_u,
        vd,
        vq_max,
        vq: limit(vq_u, vq_max),
    }
}

/// Partials of `limit(x, l)` from those of `x` and `l`.
fn limit_grad(x: f64, l: f64, dx: &Grad, dl: &Grad) -> Grad {
    let mut out = [0.0; 6];
    for k in 0..6 {
        out[k] = if x > l {
            dl[k]
        } else if x < -l {
            -dl[k]
        } else {
            dx[k]
        };
    }
    out
}

/// Partials of the drive `dr` at state `y` with demanded torque `m`.
pub(super) fn partials(p: &P, m: f64, y: &[f64], dr: &Drive) -> DriveGrad {
    let (id, iq, w, id_fw) = (y[6], y[7], y[8], y[17]);
    const ID_FW: usize = 5;
    const W: usize = 4;
    let only = |k: usize, v: f64| {
        let mut g = [0.0; 6];
        g[k] = v;
        g
    };
    let id_ref = only(ID_FW, if id_fw < 0.0 { 1.0 } else { 0.0 });
    let iq_max = if dr.iq_max > 0.0 {
        only(ID_FW, -dr.id_ref / dr.iq_max * id_ref[ID_FW])
    } else {
        [0.0; 6]
    };
    let k_t = 1.5 * p.pp_pe * (p.psi_pe + (p.ld_pe - p.lq_pe) * dr.id_ref);
    let demand = only(
        ID_FW,
        -m / (k_t * k_t) * 1.5 * p.pp_pe * (p.ld_pe - p.lq_pe) * id_ref[ID_FW],
    );
    let iq_ref = limit_grad(dr.iq_demand, dr.iq_max, &demand, &iq_max);
    // v_excess reads w and, through both references, id_fw.
    let norm = (dr.ed * dr.ed + dr.eq * dr.eq).sqrt();
    let mut v_excess = [0.0; 6];
    if norm > 0.0 {
        let ded_w = -p.pp_pe * p.lq_pe * dr.iq_ref;
        let deq_w = p.pp_pe * (p.ld_pe * dr.id_ref + p.psi_pe);
        let ded_fw = p.rs_pe * id_ref[ID_FW] - p.pp_pe * w * p.lq_pe * iq_ref[ID_FW];
        let deq_fw = p.rs_pe * iq_ref[ID_FW] + p.pp_pe * w * p.ld_pe * id_ref[ID_FW];
        v_excess[W] = (dr.ed * ded_w + dr.eq * deq_w) / norm;
        v_excess[ID_FW] = (dr.ed * ded_fw + dr.eq * deq_fw) / norm;
    }
    let ff = p.ff * p.pp_pe;
    let vd_u = [
        1.0,
        0.0,
        -p.kp_d,
        -ff * w * p.lq_pe,
        -ff * p.lq_pe * iq,
        p.kp_d * id_ref[ID_FW],
    ];
    let vq_u = [
        0.0,
        1.0,
        ff * w * p.ld_pe,
        -p.kp_q,
        ff * (p.ld_pe * id + p.psi_pe),
        p.kp_q * iq_ref[ID_FW],
    ];
    let vd = limit_grad(dr.vd_u, p.vd_max, &vd_u, &[0.0; 6]);
    let mut vq_max = [0.0; 6];
    if dr.vq_max > 0.0 {
        for k in 0..6 {
            vq_max[k] = -dr.vd / dr.vq_max * vd[k];
        }
    }
    DriveGrad {
        id_ref,
        iq_ref,
        v_excess,
        vd_u,
        vq_u,
        vd,
        vq: limit_grad(dr.vq_u, dr.vq_max, &vq_u, &vq_max),
    }
}
