//! Every solver of `--solver` on the analytical cases the IDA tests check: the RC
//! step, a damped mass–spring–damper, the bouncing ball's impact times and the
//! 2 kHz discrete PID against its hand recursion, to the accuracy IDA reaches;
//! a fixed step of Dormand–Prince, and the fixed steps and models it refuses.

use ehac::{SimOptions, SimResult, Solver};
use ehac_tests::sampled_pid::{check_pid, PID};
use ehac_tests::{compile, max_error, simulate_with, BALL};

/// The ODE solvers, adaptive, each run at the model's tolerance.
const SOLVERS: [&str; 5] = ["dopri5", "erk:VERNER_8_5_6", "esdirk", "cvode-bdf", "cvode-adams"];

fn with(solver: &str) -> SimOptions {
    SimOptions {
        solver: Some(solver.parse().unwrap_or_else(|e: String| panic!("{e}"))),
        ..SimOptions::default()
    }
}

const RC: &str = r#"
model RCStep
  source = StepVoltage(V = 5 V, startTime = 1 ms)
  r = Resistor(R = 1 kOhm)
  c = Capacitor(C = 1 uF, v.start = 0 V)
  gnd = Ground()
connections
  connect(source.p, r.p)
  connect(r.n, c.p)
  connect(c.n, source.n, gnd.p)
experiment
  stop = 10 ms, tolerance = 1e-10, interval = 10 us
end
"#;

fn check_rc(result: &SimResult, what: &str, bound: f64) {
    let exact = |t: f64| {
        if t < 1e-3 {
            0.0
        } else {
            5.0 * (1.0 - (-(t - 1e-3) / 1e-3).exp())
        }
    };
    let (err, at) = max_error(result, "c.v", 5.0, exact);
    assert!(err < bound, "{what}: capacitor voltage off by {err:e} at t = {at}");
    // The algebraic current jumps to V/R at the step; both sides are recorded.
    let i = result.column("r.i").unwrap_or_default();
    let k = result.time.iter().position(|&t| t == 1e-3).expect("a row at the step");
    assert!(i[k].abs() < 1e-12, "{what}: current before the step is {}", i[k]);
    assert!(
        (i[k + 1] - 5e-3).abs() < 1e-9,
        "{what}: current after the step is {}",
        i[k + 1]
    );
    assert_eq!(result.events, 1, "{what}");
}

#[test]
fn every_solver_follows_the_rc_exponential() {
    let model = compile(RC);
    for solver in SOLVERS {
        check_rc(&simulate_with(&model, &with(solver)), solver, 1e-6);
    }
    // The paper's solver: Dormand–Prince 5 with a fixed step, 100 steps per time constant.
    let fixed = SimOptions {
        step: Some(10e-6),
        ..with("dopri5")
    };
    let result = simulate_with(&model, &fixed);
    check_rc(&result, "dopri5 fixed", 1e-8);
    assert_eq!(result.stats.steps, 1000, "fixed steps of 10 us over 10 ms");
}

const MSD: &str = r#"
model MSD
  mass = Mass(m = 1 kg, L = 0.2 m, s.start = 1.7 m, v.start = 0 m/s)
  spring = TranslationalSpring(c = 100 N/m, s_rel0 = 1 m)
  damper = TranslationalDamper(d = 2 N*s/m)
  fixed = TranslationalFixed(s0 = 0.5 m)
connections
  connect(fixed.flange, spring.flange_a, damper.flange_a)
  connect(spring.flange_b, damper.flange_b, mass.flange_a)
experiment
  stop = 3 s, tolerance = 1e-10, interval = 1 ms
end
"#;

#[test]
fn every_solver_follows_the_underdamped_oscillation() {
    let model = compile(MSD);
    let (m, c, d, x0): (f64, f64, f64, f64) = (1.0, 100.0, 2.0, 0.1);
    let omega = (c / m).sqrt();
    let zeta = d / (2.0 * (c * m).sqrt());
    let omega_d = omega * (1.0 - zeta * zeta).sqrt();
    let x = |t: f64| {
        (-zeta * omega * t).exp() * (x0 * (omega_d * t).cos() + zeta * omega * x0 / omega_d * (omega_d * t).sin())
    };
    let v = |t: f64| -(-zeta * omega * t).exp() * omega * omega * x0 / omega_d * (omega_d * t).sin();
    for solver in SOLVERS {
        let result = simulate_with(&model, &with(solver));
        let (err, at) = max_error(&result, "mass.s", x0, |t| 1.6 + x(t));
        assert!(
            err < 1e-5,
            "{solver}: position off by {err:e} of the amplitude at t = {at}"
        );
        let (err, at) = max_error(&result, "damper.f", d * omega * x0, |t| d * v(t));
        assert!(err < 1e-5, "{solver}: damper force off by {err:e} at t = {at}");
    }
}

#[test]
fn every_solver_finds_the_bounces_at_the_analytical_times() {
    let model = compile(BALL);
    let (g, e, h0): (f64, f64, f64) = (9.81, 0.8, 1.0);
    let v1 = (2.0 * g * h0).sqrt();
    let mut expected = vec![(2.0 * h0 / g).sqrt()];
    for k in 1..6 {
        let last = expected[k - 1];
        expected.push(last + 2.0 * e.powi(k as i32) * v1 / g);
    }
    expected.retain(|&t| t < 3.0);
    for solver in SOLVERS {
        let result = simulate_with(&model, &with(solver));
        // A bounce is an event whose rows show the speed reversed; the relation
        // `h < 0` switching back a rounding later is an event without one.
        let v = result.column("v").expect("v is recorded");
        let seen: Vec<f64> = (1..result.time.len())
            .filter(|&k| result.time[k] == result.time[k - 1] && v[k - 1] < 0.0 && v[k] > 0.0)
            .map(|k| result.time[k])
            .collect();
        assert_eq!(
            seen.len(),
            expected.len(),
            "{solver}: bounces at {seen:?}, expected {expected:?}"
        );
        for (s, x) in seen.iter().zip(&expected) {
            assert!((s - x).abs() < 1e-8, "{solver}: bounce at {s}, expected {x}");
        }
        let vs = result.column("v").unwrap_or_default();
        let k = result.time.iter().position(|&t| t == seen[0]).unwrap_or_default();
        assert!(
            (vs[k + 1] + e * vs[k]).abs() < 1e-9,
            "{solver}: v before {} after {}",
            vs[k],
            vs[k + 1]
        );
    }
}

#[test]
fn every_solver_runs_the_discrete_pid_as_its_recursion() {
    let model = compile(PID);
    for solver in SOLVERS {
        check_pid(&simulate_with(&model, &with(solver)), solver, 1e-7);
    }
    // A fixed step that divides the sample period: the ticks are step boundaries,
    // 20 steps per sample and no step cut short.
    let fixed = SimOptions {
        step: Some(25e-6),
        ..with("dopri5")
    };
    let result = simulate_with(&model, &fixed);
    check_pid(&result, "dopri5 fixed", 1e-7);
    assert_eq!(result.stats.steps, 800);
}

#[test]
fn a_fixed_step_that_does_not_divide_a_sample_period_is_refused() {
    let model = compile(PID);
    let options = SimOptions {
        step: Some(0.3e-3),
        ..with("dopri5")
    };
    let err = model.simulate(&options).err().expect("a refusal");
    assert_eq!(err.codes(), ["E0719"], "{}", err.render());
    assert!(
        err.render().contains("does not divide the sample clock"),
        "{}",
        err.render()
    );
    // A fixed step is for an explicit method only.
    let options = SimOptions {
        step: Some(25e-6),
        ..with("esdirk")
    };
    let err = model.simulate(&options).err().expect("a refusal");
    assert_eq!(err.codes(), ["E0701"], "{}", err.render());
}

#[test]
fn solver_names_parse_and_unknown_ones_are_refused() {
    assert_eq!("ida".parse::<Solver>(), Ok(Solver::Ida));
    assert_eq!("dopri5".parse::<Solver>().map(|s| s.to_string()), Ok("dopri5".into()));
    let bad = "erk:NOPE".parse::<Solver>().err().unwrap_or_default();
    assert!(bad.contains("DORMAND_PRINCE_7_4_5"), "{bad}");
    let bad = "rk4".parse::<Solver>().err().unwrap_or_default();
    assert!(bad.contains("unknown solver `rk4`"), "{bad}");
}

#[test]
fn the_experiment_chooses_the_solver_and_its_step() {
    let text = PID.replace("interval = 0.5 ms", "interval = 0.5 ms, solver = dopri5, step = 25 us");
    let result = ehac_tests::simulate(&compile(&text));
    check_pid(&result, "experiment dopri5 fixed", 1e-7);
    assert_eq!(result.stats.steps, 800, "the experiment's fixed step");
    // The command line's solver wins, and runs without the explicit method's step.
    let result = simulate_with(&compile(&text), &with("cvode-bdf"));
    check_pid(&result, "cvode-bdf over the experiment", 1e-7);
    let err = model_error(&PID.replace("interval = 0.5 ms", "interval = 0.5 ms, solver = rk4"));
    assert_eq!(err.codes(), ["E0701"], "{}", err.render());
    assert!(err.render().contains("unknown solver `rk4`"), "{}", err.render());
}

/// The error of a model that compiles but does not run.
fn model_error(text: &str) -> ehac::Error {
    compile(text)
        .simulate(&SimOptions::default())
        .err()
        .expect("a refused run")
}

#[test]
fn a_model_without_an_ode_form_keeps_ida_and_says_why() {
    let text = r#"
model Implicit "one algebraic unknown, no states"
  variable x: Real(start = 0)
equations
  x^3 + x = time / (1 s)
experiment
  stop = 1 s, tolerance = 1e-8
end
"#;
    let model = compile(text);
    let why = model.solvers().err().expect("no ODE form");
    assert!(why.contains("no states"), "{why}");
    let err = model.simulate(&with("dopri5")).err().expect("a refused run");
    assert_eq!(err.codes(), ["E0718"], "{}", err.render());
    // IDA runs it: x^3 + x = 1 at t = 1 has the real root 0.6823278038...
    let x = ehac_tests::simulate(&model).final_value("x").unwrap_or(f64::NAN);
    assert!((x - 0.682_327_803_828_019_3).abs() < 1e-7, "x(1) = {x}");
    assert_eq!(compile(RC).solvers(), Ok(()));
}
