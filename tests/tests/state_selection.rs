//! State selection keeps the variables the user gave start values as states, so
//! those start values are honoured (found with the translational oscillator case
//! of the validation suite).

use ehac_tests::{compile, simulate};

// The mass position and the damper length are tied by `damper.s_rel = 1 m -
// (mass.s + L/2)`, so index reduction must make one of the two derivatives a dummy.
// Only mass.s has a start value: it has to stay the state. A greedy matching used
// to make der(mass.s) the dummy, started the damper length at its default 0 and
// the mass at +0.5 m instead of -0.5 m, without a word.
const MASS_DAMPER: &str = r#"
model MassDamper
  mass = Mass(m = 1 kg, L = 1 m, s.start = -0.5 m, v.start = 1 m/s)
  damper = TranslationalDamper(d = 1 N*s/m)
  fixed = TranslationalFixed(s0 = 1 m)
connections
  connect(mass.flange_b, damper.flange_a)
  connect(damper.flange_b, fixed.flange)
experiment
  stop = 1 s, tolerance = 1e-8
end
"#;

#[test]
fn a_start_value_on_a_constrained_position_is_kept() {
    let result = simulate(&compile(MASS_DAMPER));
    let s0 = result.column("mass.s").expect("output mass.s")[0];
    let d0 = result.column("damper.s_rel").expect("output damper.s_rel")[0];
    assert!(
        (s0 + 0.5).abs() < 1e-9,
        "mass.s starts at {s0}, not at its start value -0.5"
    );
    assert!(
        (d0 - 1.0).abs() < 1e-9,
        "damper.s_rel starts at {d0}, not at 1 - (s + L/2) = 1"
    );
    // m v' = -d v: v = exp(-t), s = -0.5 + 1 - exp(-t).
    let s1 = result.final_value("mass.s").expect("output mass.s");
    assert!((s1 - (0.5 - (-1.0f64).exp())).abs() < 1e-6, "mass.s(1) = {s1}");
}

/// N masses joined by spring-dampers, the first spring tied to a fixed point, a
/// constant force on the last mass, every instance and `connect` written out and no
/// start values: `extra` goes into every spring-damper's modifiers.
fn plain_chain(n: usize, extra: &str) -> String {
    let mut text = String::from("model Chain\n  fixed = TranslationalFixed()\n");
    for i in 1..=n {
        text += &format!(
            "  m{i} = Mass(m = 1 kg)\n  sd{i} = TranslationalSpringDamper(c = 100 N/m, d = 20 N*s/m{extra})\n"
        );
    }
    text += "  force = ConstantForce(f = 1 N)\nconnections\n  connect(fixed.flange, sd1.flange_a)\n";
    for i in 1..=n {
        text += &format!("  connect(sd{i}.flange_b, m{i}.flange_a)\n");
        let next = if i < n {
            format!("sd{}.flange_a", i + 1)
        } else {
            "force.flange".into()
        };
        text += &format!("  connect(m{i}.flange_b, {next})\n");
    }
    text + "experiment\n  stop = 60 s, tolerance = 1e-8\nend\n"
}

/// At rest every spring carries the force: mass i sits at i F / c (springs of
/// zero length, point masses), whichever variables are the states.
fn assert_at_rest(model: &ehac::Model, n: usize) {
    let result = simulate(model);
    for i in 1..=n {
        let s = result.final_value(&format!("m{i}.s")).expect("output m.s");
        let exact = i as f64 * 1.0 / 100.0;
        assert!((s - exact).abs() < 1e-6, "m{i}.s at rest = {s}, expected {exact}");
    }
}

#[test]
fn a_plain_chain_integrates_the_masses_positions_and_speeds() {
    let n = 6;
    let model = compile(&plain_chain(n, ""));
    let r = &model.compiled().report;
    let mut states = r.states.clone();
    states.sort();
    let mut expected: Vec<String> = (1..=n).flat_map(|i| [format!("m{i}.s"), format!("m{i}.v")]).collect();
    expected.sort();
    assert_eq!(
        states, expected,
        "the bodies' absolute positions and speeds are the states"
    );
    assert!(r.algebraic.is_empty(), "nothing implicit is left: {:?}", r.algebraic);
    // Each mass's row reads its own and its neighbours' states only: 2 + 4 + 2 entries
    // per interior mass (link rows: 2), so the Jacobian stays banded.
    assert!(
        model.compiled().jac_entries.len() <= 2 * n + 6 * n,
        "{} Jacobian nonzeros for {n} masses",
        model.compiled().jac_entries.len()
    );
    assert_at_rest(&model, n);
}

#[test]
fn state_select_prefer_keeps_relative_positions_as_states() {
    let n = 4;
    let model = compile(&plain_chain(n, ", s_rel.stateSelect = prefer"));
    let r = &model.compiled().report;
    for i in 1..=n {
        assert!(
            r.states.iter().any(|s| s.starts_with(&format!("sd{i}.s_rel"))),
            "sd{i}.s_rel should be a state, states: {:?}",
            r.states
        );
        assert!(!r.states.contains(&format!("m{i}.s")), "states: {:?}", r.states);
    }
    assert_at_rest(&model, n);
}

#[test]
fn state_select_always_that_cannot_hold_is_an_error() {
    // The rigid joint leaves one position free: both cannot be states.
    let text = r#"
model Joined
  a = Mass(m = 1 kg, s.stateSelect = always)
  b = Mass(m = 1 kg, s.stateSelect = StateSelect.always)
  f = ConstantForce(f = 1 N)
connections
  connect(a.flange_b, b.flange_a)
  connect(b.flange_b, f.flange)
end
"#;
    let message = ehac_tests::compile_error(text).render();
    assert!(
        message.contains("E0510") && message.contains("`stateSelect = always`"),
        "{message}"
    );
}

#[test]
fn an_unknown_state_select_is_an_error() {
    let text = plain_chain(1, ", s_rel.stateSelect = sometimes");
    let message = ehac_tests::compile_error(&text).render();
    assert!(message.contains("E0233") && message.contains("sometimes"), "{message}");
}

#[test]
fn state_select_never_that_cannot_hold_is_a_warning() {
    // One free mass: its position is the only variable that can be integrated.
    let text = r#"
model Free
  a = Mass(m = 1 kg, s.stateSelect = never)
  f = ConstantForce(f = 1 N)
connections
  connect(a.flange_b, f.flange)
experiment
  stop = 1 s, tolerance = 1e-8
end
"#;
    let model = compile(text);
    let warnings = model.warnings();
    assert!(warnings.contains("W0510") && warnings.contains("`a.s`"), "{warnings}");
    // Still the right physics: s = t^2 / 2 under 1 N on 1 kg.
    let s = simulate(&model).final_value("a.s").expect("output a.s");
    assert!((s - 0.5).abs() < 1e-6, "a.s(1) = {s}");
}

/// A chain between two fixed points with the springs' lengths asked for as states:
/// one length is then the distance between the walls minus all the others, and
/// explicit elimination, substituting position into position, would write that as
/// one row summing the whole chain (1 600 characters here, growing with N). The
/// chain of solutions is cut into algebraic unknowns instead, so every row stays
/// short, and the physics is the same: at rest under a force F on the last mass
/// every spring of the chain carries F / (N + 1), mass i sits at i F / ((N + 1) c).
#[test]
fn eliminating_a_long_chain_keeps_every_row_short() {
    let n = 40;
    let mut text = String::from(
        "model Loop\n  fixed = TranslationalFixed()\n  wall = TranslationalFixed()\n  force = ConstantForce(f = 1 N)\n",
    );
    for i in 1..=n + 1 {
        if i <= n {
            text += &format!("  m{i} = Mass(m = 1 kg)\n");
        }
        text +=
            &format!("  sd{i} = TranslationalSpringDamper(c = 100 N/m, d = 200 N*s/m, s_rel.stateSelect = prefer)\n");
    }
    text += "connections\n  connect(fixed.flange, sd1.flange_a)\n";
    for i in 1..=n {
        text += &format!("  connect(sd{i}.flange_b, m{i}.flange_a)\n");
        let next = if i < n {
            format!("sd{}.flange_a", i + 1)
        } else {
            format!("sd{}.flange_a, force.flange", n + 1)
        };
        text += &format!("  connect(m{i}.flange_b, {next})\n");
    }
    text += &format!(
        "  connect(sd{}.flange_b, wall.flange)\nexperiment\n  stop = 60 s, tolerance = 1e-8\nend\n",
        n + 1
    );
    let model = compile(&text);
    let longest = model
        .compiled()
        .report
        .equations
        .iter()
        .map(String::len)
        .max()
        .unwrap_or(0);
    assert!(longest < 600, "a row of {longest} characters");
    let result = simulate(&model);
    for i in [1, n / 2, n] {
        let s = result.final_value(&format!("m{i}.s")).expect("output m.s");
        let exact = i as f64 / ((n + 1) as f64 * 100.0);
        assert!((s - exact).abs() < 1e-7, "m{i}.s at rest = {s}, expected {exact}");
    }
}
