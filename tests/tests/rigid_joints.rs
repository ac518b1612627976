//! Bodies joined rigidly (index-3 constraints between their positions) and driven by
//! a constant torque or force: every body accelerates at the load over the total
//! inertia, and the compiler reports the index reduction that made it solvable.

use ehac::Model;
use ehac_tests::{compile, max_error, simulate};

/// Index reduction must have happened: equations differentiated and dummy
/// derivatives chosen, at least one of each per body beyond the first (each joint
/// removes one degree of freedom), leaving one position and one speed as states.
/// The joint forces and the dummy accelerations are then eliminated inside their
/// block, so IDA integrates the two states and nothing else, as a hand-written
/// model of one body with the summed inertia would.
fn assert_index_reduced(model: &Model, bodies: usize) {
    let r = &model.compiled().report;
    println!(
        "differentiated {:?}, dummies {:?}, states {:?}",
        r.differentiated, r.dummy_derivatives, r.states
    );
    assert!(
        r.differentiated.len() >= bodies - 1,
        "too few equations differentiated; report: {r:?}"
    );
    assert!(
        r.dummy_derivatives.len() >= bodies - 1,
        "too few dummy derivatives; report: {r:?}"
    );
    assert_eq!(
        r.states.len(),
        2,
        "rigidly joined bodies have one position and one speed state, found {:?}",
        r.states
    );
    assert!(
        r.algebraic.is_empty(),
        "joint forces and dummy accelerations should be eliminated, found {:?}",
        r.algebraic
    );
}

const TWO_INERTIAS: &str = r#"
model TwoInertias
  torque = ConstantTorque(tau = 3 N*m)
  j1 = Inertia(J = 1 kg*m^2, phi.start = 0 rad, w.start = 0 rad/s)
  j2 = Inertia(J = 2 kg*m^2)
connections
  connect(torque.flange, j1.flange_a)
  connect(j1.flange_b, j2.flange_a)
experiment
  stop = 2 s, tolerance = 1e-10, interval = 10 ms
end
"#;

#[test]
fn two_rigidly_joined_inertias_accelerate_together() {
    let model = compile(TWO_INERTIAS);
    assert_index_reduced(&model, 2);
    let result = simulate(&model);
    let a = 3.0 / (1.0 + 2.0);
    for j in ["j1", "j2"] {
        let (err, at) = max_error(&result, &format!("{j}.a"), a, |_| a);
        assert!(err < 1e-8, "{j}.a off by {err:e} at t = {at}");
        let (err, at) = max_error(&result, &format!("{j}.w"), 2.0 * a, |t| a * t);
        assert!(err < 1e-8, "{j}.w off by {err:e} at t = {at}");
        let (err, at) = max_error(&result, &format!("{j}.phi"), 2.0 * a, |t| a * t * t / 2.0);
        assert!(err < 1e-8, "{j}.phi off by {err:e} at t = {at}");
    }
    // The joint passes exactly the torque that accelerates j2.
    let (err, at) = max_error(&result, "j2.flange_a.tau", 1.0, |_| 2.0 * a);
    assert!(err < 1e-8, "joint torque off by {err:e} at t = {at}");
}

// The start values sit on the second inertia: state selection must keep its speed
// as the state (not j1.w, which has none), or w.start is silently dropped and the
// rotors start at rest.
const STARTS_ON_THE_SECOND: &str = r#"
model StartsOnTheSecond
  torque = ConstantTorque(tau = 3 N*m)
  j1 = Inertia(J = 1 kg*m^2)
  j2 = Inertia(J = 2 kg*m^2, phi.start = 1 rad, w.start = 2 rad/s)
connections
  connect(torque.flange, j1.flange_a)
  connect(j1.flange_b, j2.flange_a)
experiment
  stop = 2 s, tolerance = 1e-10, interval = 10 ms
end
"#;

#[test]
fn start_values_on_the_second_inertia_are_kept() {
    let model = compile(STARTS_ON_THE_SECOND);
    assert_index_reduced(&model, 2);
    let result = simulate(&model);
    let (a, phi0, w0) = (1.0, 1.0, 2.0);
    for j in ["j1", "j2"] {
        let (err, at) = max_error(&result, &format!("{j}.w"), w0 + 2.0 * a, |t| w0 + a * t);
        assert!(err < 1e-8, "{j}.w off by {err:e} at t = {at}");
        let (err, at) = max_error(&result, &format!("{j}.phi"), phi0 + 2.0 * w0 + 2.0 * a, |t| {
            phi0 + w0 * t + a * t * t / 2.0
        });
        assert!(err < 1e-8, "{j}.phi off by {err:e} at t = {at}");
    }
}

const THREE_INERTIAS: &str = r#"
model ThreeInertias
  torque = ConstantTorque(tau = 12 N*m)
  j1 = Inertia(J = 1 kg*m^2, w.start = 0 rad/s)
  j2 = Inertia(J = 2 kg*m^2)
  j3 = Inertia(J = 3 kg*m^2)
connections
  connect(torque.flange, j1.flange_a)
  connect(j1.flange_b, j2.flange_a)
  connect(j2.flange_b, j3.flange_a)
experiment
  stop = 2 s, tolerance = 1e-10, interval = 10 ms
end
"#;

#[test]
fn three_inertias_in_a_row_accelerate_together() {
    let model = compile(THREE_INERTIAS);
    assert_index_reduced(&model, 3);
    let result = simulate(&model);
    let a = 12.0 / (1.0 + 2.0 + 3.0);
    for j in ["j1", "j2", "j3"] {
        let (err, at) = max_error(&result, &format!("{j}.a"), a, |_| a);
        assert!(err < 1e-8, "{j}.a off by {err:e} at t = {at}");
        let (err, at) = max_error(&result, &format!("{j}.w"), 2.0 * a, |t| a * t);
        assert!(err < 1e-8, "{j}.w off by {err:e} at t = {at}");
    }
    // Each joint carries the torque for the inertia behind it.
    let (err, _) = max_error(&result, "j2.flange_a.tau", 1.0, |_| (2.0 + 3.0) * a);
    assert!(err < 1e-8, "torque into j2 off by {err:e}");
    let (err, _) = max_error(&result, "j3.flange_a.tau", 1.0, |_| 3.0 * a);
    assert!(err < 1e-8, "torque into j3 off by {err:e}");
}

// The masses have lengths, so the rigid joint also fixes an offset between centers:
// m2.s = m1.s + L1/2 + L2/2.
const TWO_MASSES: &str = r#"
model TwoMasses
  force = ConstantForce(f = 8 N)
  m1 = Mass(m = 1 kg, L = 0.5 m, s.start = 2 m, v.start = 0 m/s)
  m2 = Mass(m = 3 kg, L = 0.3 m)
connections
  connect(force.flange, m1.flange_a)
  connect(m1.flange_b, m2.flange_a)
experiment
  stop = 2 s, tolerance = 1e-10, interval = 10 ms
end
"#;

#[test]
fn two_rigidly_joined_masses_accelerate_together() {
    let model = compile(TWO_MASSES);
    assert_index_reduced(&model, 2);
    let result = simulate(&model);
    let a = 8.0 / (1.0 + 3.0);
    for (m, s0) in [("m1", 2.0), ("m2", 2.0 + 0.25 + 0.15)] {
        let (err, at) = max_error(&result, &format!("{m}.a"), a, |_| a);
        assert!(err < 1e-8, "{m}.a off by {err:e} at t = {at}");
        let (err, at) = max_error(&result, &format!("{m}.v"), 2.0 * a, |t| a * t);
        assert!(err < 1e-8, "{m}.v off by {err:e} at t = {at}");
        let (err, at) = max_error(&result, &format!("{m}.s"), 2.0 * a, |t| s0 + a * t * t / 2.0);
        assert!(err < 1e-8, "{m}.s off by {err:e} at t = {at}");
    }
    let (err, _) = max_error(&result, "m2.flange_a.f", 1.0, |_| 3.0 * a);
    assert!(err < 1e-8, "joint force off by {err:e}");
}

// The initial equation reads the acceleration of the second mass, a dummy
// derivative that elimination removes from the DAE: it must still mean that
// acceleration (here: start in equilibrium, spring force = applied force).
const MASSES_IN_EQUILIBRIUM: &str = r#"
model MassesInEquilibrium
  force = ConstantForce(f = 8 N)
  m1 = Mass(m = 1 kg, v.start = 0 m/s)
  m2 = Mass(m = 3 kg)
  spring = TranslationalSpring(c = 100 N/m, s_rel0 = 0.5 m)
  wall = TranslationalFixed(s0 = 1 m)
connections
  connect(force.flange, m1.flange_a)
  connect(m1.flange_b, m2.flange_a)
  connect(m2.flange_b, spring.flange_a)
  connect(spring.flange_b, wall.flange)
initial equations
  der(m2.v) = 0
experiment
  stop = 1 s, tolerance = 1e-10, interval = 10 ms
end
"#;

#[test]
fn an_initial_equation_on_an_eliminated_acceleration_holds() {
    let model = compile(MASSES_IN_EQUILIBRIUM);
    assert_index_reduced(&model, 2);
    let result = simulate(&model);
    // The spring pushes back 8 N when compressed by 8 cm: s_rel = 0.5 - 0.08 m.
    let s = 1.0 - (0.5 - 0.08);
    for m in ["m1", "m2"] {
        let (err, at) = max_error(&result, &format!("{m}.s"), 1.0, |_| s);
        assert!(err < 1e-8, "{m}.s off by {err:e} at t = {at}");
        let (err, at) = max_error(&result, &format!("{m}.a"), 1.0, |_| 0.0);
        assert!(err < 1e-8, "{m}.a off by {err:e} at t = {at}");
    }
}
