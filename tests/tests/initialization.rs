//! Initial equations: steady-state initialization solves the DAE and `der(x) = 0`
//! together; too many initial conditions are an error naming them.

use ehac_tests::{compile, simulate};

#[test]
fn steady_state_initialization_starts_at_equilibrium() {
    // A driven RL circuit initialized in steady state: i(0) = V / R, flat from then on.
    let m = compile(
        r#"
model SteadyRL
  src = ConstantVoltage(V = 12 V)
  r = Resistor(R = 4 Ohm)
  l = Inductor(L = 10 mH)
  gnd = Ground()
connections
  connect(src.p, r.p)
  connect(r.n, l.p)
  connect(l.n, src.n, gnd.p)
initial equations
  der(l.i) = 0
experiment
  stop = 10 ms, tolerance = 1e-9
end
"#,
    );
    let r = simulate(&m);
    let i = r.column("l.i").unwrap_or_default();
    assert!(
        i.iter().all(|&x| (x - 3.0).abs() < 1e-9),
        "current stays at V/R = 3 A: {:?}",
        &i[..3]
    );
}

#[test]
fn an_initial_value_given_by_an_equation_is_reached() {
    // Mass on a spring starting 2 cm from rest with v = 0 by initial equations.
    let m = compile(
        r#"
model Released
  mass = Mass(m = 1 kg)
  spring = TranslationalSpring(c = 100 N/m)
  wall = TranslationalFixed()
connections
  connect(wall.flange, spring.flange_a)
  connect(spring.flange_b, mass.flange_a)
initial equations
  mass.s = 0.02 m
  mass.v = 0
experiment
  stop = 0.5 s, tolerance = 1e-10, interval = 1 ms
end
"#,
    );
    let r = simulate(&m);
    let w: f64 = 10.0;
    for t in [0.0, 0.1, 0.37] {
        let s = r.value_at("mass.s", t).unwrap_or_default();
        assert!((s - 0.02 * (w * t).cos()).abs() < 1e-6, "s({t}) = {s}");
    }
}

#[test]
fn too_many_initial_conditions_are_an_error() {
    let m = compile(
        r#"
model Overdetermined
  variable x: Real(start = 1, fixed = true)
equations
  der(x) * 1 s = -x
initial equations
  x = 2
experiment
  stop = 1 s
end
"#,
    );
    let err = m
        .simulate(&Default::default())
        .err()
        .expect("over-determined initialization");
    let text = err.render();
    assert!(text.contains("over-determined"), "{text}");
}
