//! The EHA's drive (examples/eha/lib: `PowerElectronics` on `ElectricMotor`) run
//! up from standstill at full demand into a large inertia, so that the run passes
//! slowly through the torque-limited, field-weakening and voltage-limited regions:
//! the torque reaches the current limit's torque, falls where the DC link's voltage
//! says by hand calculation, the d current is never driven positive, and the energy
//! balances.

use std::path::PathBuf;

use ehac::{CompileOptions, Model, SimOptions, SimResult};

/// Motor and drive constants of the Appendix, as in `eha.eham`.
const RS: f64 = 1.5;
const LD: f64 = 10e-3;
const LQ: f64 = 16e-3;
const PSI: f64 = 0.214;
const P: f64 = 5.0;
const I_MAX: f64 = 55.2;
const M_MAX: f64 = 90.0;
const V_MAX: f64 = 560.0 / 1.732_050_807_568_877_2;

/// 3000 rpm demanded from standstill; the 0.1 kg m^2 load makes the run-up take
/// about 0.5 s, slow against the current loop, so each instant is nearly a steady state.
const RUN_UP: &str = r#"
model DriveRunUp
  pe = PowerElectronics()
  em = ElectricMotor()
  load = Inertia(J = 0.1 kg*m^2)
  variable E_in: Energy(start = 0 J) "electrical energy into the stator"
  variable E_mech: Energy(start = 0 J) "work of the electromagnetic torque"
  variable E_cu: Energy(start = 0 J) "copper losses"
  variable E_fric: Energy(start = 0 J) "work done on the motor friction"
equations
  pe.n_set = 3000 rpm
  der(E_in) = 3 / 2 * (pe.vd * em.id + pe.vq * em.iq)
  der(E_mech) = em.pmsm.tau * em.w
  der(E_cu) = 3 / 2 * 1.5 Ohm * (em.id^2 + em.iq^2)
  der(E_fric) = em.friction.tau * em.friction.w_rel
connections
  connect(em.w, pe.w)
  connect(em.id, pe.id)
  connect(em.iq, pe.iq)
  connect(pe.vd, em.vd)
  connect(pe.vq, em.vq)
  connect(em.shaft, load.flange_a)
experiment
  stop = 0.6 s, tolerance = 1e-8, interval = 0.1 ms
end
"#;

fn run_up(params: &[(&str, f64)]) -> SimResult {
    let lib = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/eha/lib");
    let options = CompileOptions {
        libraries: vec![lib],
        ..CompileOptions::default()
    };
    let mut m = Model::compile_str("run_up.eham", RUN_UP, &options).unwrap_or_else(|e| panic!("{}", e.render()));
    for &(name, value) in params {
        m.set(name, value).unwrap_or_else(|e| panic!("{}", e.render()));
    }
    m.simulate(&SimOptions::default())
        .unwrap_or_else(|e| panic!("{}", e.render()))
}

fn col(r: &SimResult, name: &str) -> Vec<f64> {
    r.column(name).unwrap_or_else(|| panic!("no output `{name}`"))
}

/// Speed (rad/s) at which the torque first falls below `fraction` of `level` after
/// having reached it above the speed `from` (past the current loop's start-up).
fn speed_where_torque_falls(r: &SimResult, level: f64, fraction: f64, from: f64) -> f64 {
    let (tau, w) = (col(r, "em.pmsm.tau"), col(r, "em.w"));
    let reached = (0..tau.len())
        .position(|i| w[i] > from && tau[i] >= fraction * level)
        .expect("torque never reached its limit");
    let fall = (reached..tau.len())
        .find(|&i| tau[i] < fraction * level)
        .expect("torque never fell");
    w[fall]
}

/// Positive root of a w^2 + b w + c = 0.
fn positive_root(a: f64, b: f64, c: f64) -> f64 {
    (-b + (b * b - 4.0 * a * c).sqrt()) / (2.0 * a)
}

#[test]
fn torque_reaches_the_current_limit_torque_from_standstill() {
    let r = run_up(&[]);
    // id = 0 below base speed, so the current limit gives 3/2 p psi i_max = 88.6 N m,
    // just under M_max (from 20 ms, when the current loop has settled on the limit).
    let limit = M_MAX.min(1.5 * P * PSI * I_MAX);
    let (t, tau, w) = (&r.time, col(&r, "em.pmsm.tau"), col(&r, "em.w"));
    let held: Vec<f64> = (0..t.len())
        .filter(|&i| t[i] > 20e-3 && w[i] < 60.0)
        .map(|i| tau[i])
        .collect();
    assert!(held.len() > 100, "too few samples below base speed");
    for &v in &held {
        assert!(
            (v - limit).abs() < 5e-3 * limit,
            "torque {v} N m below base speed, limit {limit}"
        );
    }
}

#[test]
fn torque_falls_at_the_base_speed_of_the_voltage_limit() {
    // Without field weakening (id = 0), at i_max the steady-state voltage is
    // vd = -we Lq i_max, vq = Rs i_max + we psi; it reaches v_dc/sqrt(3) at the
    // electrical speed we solving (Lq^2 i^2 + psi^2) we^2 + 2 Rs i psi we + (Rs i)^2 - v^2 = 0.
    let i = I_MAX;
    let we = positive_root(
        LQ * LQ * i * i + PSI * PSI,
        2.0 * RS * i * PSI,
        (RS * i).powi(2) - V_MAX * V_MAX,
    );
    let base = we / P;
    let r = run_up(&[("pe.K_fw", 0.0)]);
    let fall = speed_where_torque_falls(&r, 1.5 * P * PSI * I_MAX, 0.998, 10.0);
    assert!(
        (fall - base).abs() < 0.02 * base,
        "torque falls at {fall} rad/s, hand calculation {base} rad/s"
    );
    assert!(
        col(&r, "em.id").iter().all(|&id| id.abs() < 0.2),
        "id left 0 without field weakening"
    );

    // With field weakening the d current cancels the magnet flux at most (id = -psi/Ld);
    // the q current for M_max is then M_max / (3/2 p (psi + (Ld - Lq) id)), and the
    // torque can be held until vd = Rs id - we Lq iq and vq = Rs iq use up v_dc/sqrt(3).
    let id = -PSI / LD;
    let iq = M_MAX / (1.5 * P * (PSI + (LD - LQ) * id));
    assert!(
        id.hypot(iq) < I_MAX,
        "the hand calculation assumes the current limit is not reached"
    );
    let we_fw = ((V_MAX * V_MAX - (RS * iq).powi(2)).sqrt() + RS * id) / (LQ * iq);
    let corner = we_fw / P;
    let r = run_up(&[]);
    let fall = speed_where_torque_falls(&r, M_MAX, 0.99, base);
    assert!(
        (fall - corner).abs() < 0.03 * corner,
        "field-weakened torque falls at {fall} rad/s, hand calculation {corner} rad/s"
    );
    assert!(corner > 1.5 * base, "field weakening extends the constant-torque range");
}

#[test]
fn d_current_is_never_driven_positive() {
    let r = run_up(&[]);
    let id = col(&r, "em.id");
    let highest = id.iter().cloned().fold(f64::MIN, f64::max);
    assert!(highest < 0.1, "id reached {highest} A");
    // ... and is negative only where the voltage needs it: at 3000 rpm the back-EMF
    // we psi = 336 V alone exceeds v_dc/sqrt(3) = 323 V.
    let lowest = id.iter().cloned().fold(f64::MAX, f64::min);
    assert!(
        (lowest + PSI / LD).abs() < 0.1,
        "deepest field weakening {lowest} A, expected -psi/Ld"
    );
    let w_end = *col(&r, "em.w").last().unwrap();
    assert!(P * w_end * PSI > V_MAX, "the run ends in field weakening");
    assert!(*id.last().unwrap() < -0.1, "id {} A at the end", id.last().unwrap());
}

#[test]
fn drive_energy_balances() {
    // Electrical energy in = work of the torque + copper losses + the magnetic energy
    // left in the inductances; the work of the torque is the kinetic energy of motor
    // and load plus the friction's.
    let r = run_up(&[]);
    let last = |name: &str| r.final_value(name).unwrap_or_else(|| panic!("no output `{name}`"));
    let (id, iq, w) = (last("em.id"), last("em.iq"), last("em.w"));
    let magnetic = 1.5 * (LD * id * id + LQ * iq * iq) / 2.0;
    let e_in = last("E_in");
    let out = last("E_mech") + last("E_cu") + magnetic;
    assert!((e_in - out).abs() < 1e-3 * e_in, "in {e_in} J, out {out} J");
    let kinetic = 0.5 * (1566e-6 + 0.1) * w * w;
    let work = last("E_mech") - last("E_fric");
    assert!(
        (work - kinetic).abs() < 1e-3 * kinetic,
        "torque work less friction {work} J, kinetic {kinetic} J"
    );
    assert!(
        last("E_cu") > 0.05 * e_in,
        "copper losses are a real part of the balance"
    );
}
