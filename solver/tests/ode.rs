//! Integration tests of the ODE integrators (ERKStep, ARKStep ESDIRK, CVODE) on small
//! systems with known solutions.

use ehac_solver::{
    DaeSystem, Ida, IdaOptions, Integrator, LinearSolverKind, Multistep, OdeMethod, OdeOptions, OdeSolver, OdeSystem,
    SolverError, Sparsity, StepOutcome, ERK_TABLES,
};

/// CSC pattern from the row lists of each column.
fn csc(columns: &[&[usize]]) -> Sparsity {
    let mut col_start = vec![0];
    let mut row_index = Vec::new();
    for rows in columns {
        row_index.extend_from_slice(rows);
        col_start.push(row_index.len());
    }
    Sparsity { col_start, row_index }
}

fn options(method: OdeMethod, rtol: f64, atol: f64) -> OdeOptions {
    OdeOptions {
        method,
        rtol,
        atol,
        ..OdeOptions::default()
    }
}

fn explicit(table: &str) -> OdeMethod {
    OdeMethod::Explicit {
        table: table.into(),
        fixed_step: None,
    }
}

/// Every adaptive method the crate offers, with its name for failure messages: the
/// explicit tables with an embedded error estimate, ESDIRK and CVODE with dense and KLU.
fn adaptive_methods() -> Vec<(String, OdeMethod)> {
    let mut methods: Vec<(String, OdeMethod)> = ERK_TABLES
        .iter()
        // Knoth–Wolke has no embedding, so it runs only with a fixed step. The
        // embedded estimates of Sayfy–Aburub and ARK3(2)4L[2]SA undershoot on these
        // linear problems (global errors 1e3 to 1e5 times rtol), see `ERK_TABLES`.
        .filter(|&&table| !["KNOTH_WOLKE_3_3", "SAYFY_ABURUB_6_3_4", "ARK324L2SA_ERK_4_2_3"].contains(&table))
        .map(|&table| (table.to_owned(), explicit(table)))
        .collect();
    for linear_solver in [LinearSolverKind::Dense, LinearSolverKind::Klu] {
        methods.push((format!("ESDIRK {linear_solver:?}"), OdeMethod::esdirk(linear_solver)));
        for family in [Multistep::Bdf, Multistep::Adams] {
            methods.push((
                format!("CVODE {family:?} {linear_solver:?}"),
                OdeMethod::Multistep { family, linear_solver },
            ));
        }
    }
    methods
}

/// `y' = -k y`.
struct Decay {
    k: f64,
    sparsity: Sparsity,
}

impl Decay {
    fn new(k: f64) -> Self {
        Decay {
            k,
            sparsity: csc(&[&[0]]),
        }
    }
}

impl OdeSystem for Decay {
    fn size(&self) -> usize {
        1
    }
    fn rhs(&mut self, _t: f64, y: &[f64], ydot: &mut [f64]) {
        ydot[0] = -self.k * y[0];
    }
    fn jacobian_sparsity(&self) -> Option<&Sparsity> {
        Some(&self.sparsity)
    }
    fn jacobian(&mut self, _t: f64, _y: &[f64], values: &mut [f64]) {
        values[0] = -self.k;
    }
}

/// `x'' = -w^2 x` as `[x, v]`; from `x = 1, v = 0`, `x = cos(w t)`.
struct Oscillator {
    w: f64,
    sparsity: Sparsity,
}

impl Oscillator {
    fn new(w: f64) -> Self {
        // df0/dv in column 1, df1/dx in column 0.
        Oscillator {
            w,
            sparsity: csc(&[&[1], &[0]]),
        }
    }
}

impl OdeSystem for Oscillator {
    fn size(&self) -> usize {
        2
    }
    fn rhs(&mut self, _t: f64, y: &[f64], ydot: &mut [f64]) {
        ydot[0] = y[1];
        ydot[1] = -self.w * self.w * y[0];
    }
    fn jacobian_sparsity(&self) -> Option<&Sparsity> {
        Some(&self.sparsity)
    }
    fn jacobian(&mut self, _t: f64, _y: &[f64], values: &mut [f64]) {
        values[0] = -self.w * self.w;
        values[1] = 1.0;
    }
}

#[test]
fn every_method_matches_exponential_decay_and_the_oscillator() {
    for (name, method) in adaptive_methods() {
        let mut decay = OdeSolver::new(Decay::new(2.0), 0.0, &[3.0], &options(method.clone(), 1e-9, 1e-12))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        for k in 1..=10 {
            let t = 0.25 * f64::from(k);
            let outcome = decay.step_to(t).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(outcome, StepOutcome::Reached { t }, "{name}");
            let exact = 3.0 * (-2.0 * t).exp();
            let error = (decay.y()[0] - exact).abs() / exact;
            assert!(error < 1e-6, "{name}: decay at t = {t}: relative error {error:e}");
        }

        let w = 2.0 * std::f64::consts::PI;
        let mut oscillator = OdeSolver::new(Oscillator::new(w), 0.0, &[1.0, 0.0], &options(method, 1e-9, 1e-11))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        for k in 1..=12 {
            let t = 0.25 * f64::from(k);
            oscillator.step_to(t).unwrap_or_else(|e| panic!("{name}: {e}"));
            let (x, v) = ((w * t).cos(), -w * (w * t).sin());
            let y = oscillator.y();
            let error = (y[0] - x).abs().max((y[1] - v).abs() / w);
            assert!(error < 1e-6, "{name}: oscillator at t = {t}: error {error:e}");
        }
        let stats = oscillator.stats();
        assert!(
            stats.steps > 0 && stats.residual_evals >= stats.steps,
            "{name}: {stats:?}"
        );
    }
}

/// The error of fixed-step Dormand–Prince on the oscillator over three periods.
fn dopri5_fixed_error(h: f64) -> (f64, u64) {
    let w = 1.0;
    let t_end = 6.0 * std::f64::consts::PI;
    let mut solver = OdeSolver::new(
        Oscillator::new(w),
        0.0,
        &[1.0, 0.0],
        &options(OdeMethod::dopri5_fixed(h), 1e-6, 1e-8),
    )
    .expect("solver");
    solver.step_to(t_end).expect("integration");
    let error = (solver.y()[0] - (w * t_end).cos()).abs();
    (error, solver.stats().steps)
}

#[test]
fn fixed_step_dopri5_converges_at_fifth_order() {
    let t_end = 6.0 * std::f64::consts::PI;
    let mut previous: Option<f64> = None;
    for h in [0.2, 0.1, 0.05] {
        let (error, steps) = dopri5_fixed_error(h);
        // Fixed steps: no error control, one step per h (the last one lands on t_end).
        assert_eq!(steps, (t_end / h).ceil() as u64, "h = {h}");
        if let Some(previous) = previous {
            let ratio = previous / error;
            assert!(
                (25.0..40.0).contains(&ratio),
                "h = {h}: error ratio {ratio} (expected about 32)"
            );
        }
        previous = Some(error);
    }
}

/// A ball dropped from `h0` under gravity: `[height, velocity]`, one root at the floor.
struct Ball {
    g: f64,
    /// `d height' / d velocity = 1`, the only nonzero of the Jacobian.
    sparsity: Sparsity,
}

impl Ball {
    fn new(g: f64) -> Self {
        Ball {
            g,
            sparsity: csc(&[&[], &[0]]),
        }
    }
}

impl OdeSystem for Ball {
    fn size(&self) -> usize {
        2
    }
    fn rhs(&mut self, _t: f64, y: &[f64], ydot: &mut [f64]) {
        ydot[0] = y[1];
        ydot[1] = -self.g;
    }
    fn jacobian_sparsity(&self) -> Option<&Sparsity> {
        Some(&self.sparsity)
    }
    fn jacobian(&mut self, _t: f64, _y: &[f64], values: &mut [f64]) {
        values[0] = 1.0;
    }
    fn root_count(&self) -> usize {
        1
    }
    fn roots(&mut self, _t: f64, y: &[f64], out: &mut [f64]) {
        out[0] = y[0];
    }
}

#[test]
fn roots_find_the_impact_and_reinit_continues_the_bounce() {
    let (g, h0, e): (f64, f64, f64) = (9.81, 2.0, 0.8);
    let impact = (2.0 * h0 / g).sqrt();
    let v_impact = g * impact;
    // After the bounce at speed e * v_impact, the ball lands again 2 e v / g later.
    let second = impact + 2.0 * e * v_impact / g;
    let mut methods = adaptive_methods();
    methods.push(("dopri5 fixed".into(), OdeMethod::dopri5_fixed(1e-3)));
    for (name, method) in methods {
        let mut solver = OdeSolver::new(Ball::new(g), 0.0, &[h0, 0.0], &options(method, 1e-8, 1e-10))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let StepOutcome::Root { t, roots } = solver.step_to(5.0).unwrap_or_else(|e| panic!("{name}: {e}")) else {
            panic!("{name}: no impact found");
        };
        assert_eq!(roots, vec![-1], "{name}: the height falls through zero");
        assert!((t - impact).abs() < 1e-7, "{name}: impact at {t}, expected {impact}");
        let v = solver.y()[1];
        solver
            .reinit(t, &[0.0, -e * v])
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let outcome = solver.step_to(5.0).unwrap_or_else(|e| panic!("{name}: {e}"));
        let StepOutcome::Root { t, roots } = outcome else {
            panic!("{name}: no second impact: {outcome:?}");
        };
        assert_eq!(roots, vec![-1], "{name}");
        assert!(
            (t - second).abs() < 1e-6,
            "{name}: second impact at {t}, expected {second}"
        );
    }
}

#[test]
fn stop_times_are_hit_exactly_once_and_survive_reinit() {
    let mut methods = adaptive_methods();
    methods.push(("dopri5 fixed".into(), OdeMethod::dopri5_fixed(0.03)));
    for (name, method) in methods {
        let mut solver = OdeSolver::new(Decay::new(1.0), 0.0, &[1.0], &options(method, 1e-8, 1e-10))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        solver.set_stop_time(0.3).expect("stop time");
        assert_eq!(
            solver.step_to(1.0).expect("step"),
            StepOutcome::StopTime { t: 0.3 },
            "{name}"
        );
        assert!((solver.y()[0] - (-0.3f64).exp()).abs() < 1e-6, "{name}");
        // A stop time equal to the output time is reported as the stop, once.
        solver.set_stop_time(0.6).expect("stop time");
        assert_eq!(
            solver.step_to(0.6).expect("step"),
            StepOutcome::StopTime { t: 0.6 },
            "{name}"
        );
        // A pending stop time is kept across a restart.
        solver.set_stop_time(0.8).expect("stop time");
        solver.reinit(0.6, &[2.0]).expect("reinit");
        assert_eq!(
            solver.step_to(1.0).expect("step"),
            StepOutcome::StopTime { t: 0.8 },
            "{name}"
        );
        assert_eq!(
            solver.step_to(1.0).expect("step"),
            StepOutcome::Reached { t: 1.0 },
            "{name}"
        );
        assert!((solver.y()[0] - 2.0 * (-0.4f64).exp()).abs() < 1e-6, "{name}");
    }
}

#[test]
fn fixed_step_dopri5_puts_its_steps_on_the_sample_clock() {
    // A 2 kHz clock and five steps per period: every sample instant is a step boundary,
    // so sampling costs no extra step.
    let period = 0.5e-3;
    let steps_per_period = 5;
    let h = period / f64::from(steps_per_period);
    let k = 200.0;
    let mut solver = OdeSolver::new(
        Decay::new(k),
        0.0,
        &[1.0],
        &options(OdeMethod::dopri5_fixed(h), 1e-6, 1e-8),
    )
    .expect("solver");
    for tick in 1..=200u32 {
        if tick == 101 {
            // A restart (as after an event) keeps the fixed step and the clock.
            let (t, y) = (solver.t(), solver.y().to_vec());
            solver.reinit(t, &y).expect("reinit");
        }
        let t_sample = f64::from(tick) * period;
        solver.set_stop_time(t_sample).expect("stop time");
        let outcome = solver.step_to(t_sample).expect("step");
        assert_eq!(outcome, StepOutcome::StopTime { t: t_sample });
        assert_eq!(solver.stats().steps, u64::from(tick * steps_per_period), "tick {tick}");
        let exact = (-k * t_sample).exp();
        // Local error of DP5 on k h = 0.02: (k h)^6 / 720 per step, far below this.
        assert!((solver.y()[0] - exact).abs() < 1e-9 * exact.max(1e-3), "tick {tick}");
    }
    let last = solver.stats().last_step;
    assert!((last - h).abs() < 1e-12, "last step {last}, expected {h}");
}

/// Robertson's stiff chemical kinetics.
struct Robertson {
    sparsity: Sparsity,
}

impl OdeSystem for Robertson {
    fn size(&self) -> usize {
        3
    }
    fn rhs(&mut self, _t: f64, y: &[f64], ydot: &mut [f64]) {
        let slow = 0.04 * y[0] - 1e4 * y[1] * y[2];
        ydot[0] = -slow;
        ydot[1] = slow - 3e7 * y[1] * y[1];
        ydot[2] = 3e7 * y[1] * y[1];
    }
    fn jacobian_sparsity(&self) -> Option<&Sparsity> {
        Some(&self.sparsity)
    }
    fn jacobian(&mut self, _t: f64, y: &[f64], values: &mut [f64]) {
        // Column y1: rows 0, 1. Column y2: rows 0, 1, 2. Column y3: rows 0, 1.
        values.copy_from_slice(&[
            -0.04,
            0.04,
            1e4 * y[2],
            -1e4 * y[2] - 6e7 * y[1],
            6e7 * y[1],
            1e4 * y[1],
            -1e4 * y[1],
        ]);
    }
}

#[test]
fn robertson_matches_published_values_with_esdirk_and_bdf() {
    let mut methods = Vec::new();
    for linear_solver in [LinearSolverKind::Dense, LinearSolverKind::Klu] {
        methods.push((format!("ESDIRK {linear_solver:?}"), OdeMethod::esdirk(linear_solver)));
        let family = Multistep::Bdf;
        methods.push((
            format!("BDF {linear_solver:?}"),
            OdeMethod::Multistep { family, linear_solver },
        ));
    }
    for (name, method) in methods {
        let system = Robertson {
            sparsity: csc(&[&[0, 1], &[0, 1, 2], &[0, 1]]),
        };
        let options = OdeOptions {
            atol_per_component: Some(vec![1e-10, 1e-16, 1e-8]),
            ..options(method, 1e-6, 0.0)
        };
        let mut solver = OdeSolver::new(system, 0.0, &[1.0, 0.0, 0.0], &options).expect("solver");
        assert_eq!(solver.step_to(40.0).expect(&name), StepOutcome::Reached { t: 40.0 });
        let y = solver.y();
        for (value, reference, what) in [(y[0], 0.7158, "y1"), (y[1], 9.185e-6, "y2"), (y[2], 0.2842, "y3")] {
            let rel = ((value - reference) / reference).abs();
            assert!(rel < 1e-3, "{name}: {what} = {value}, reference {reference}");
        }
        let stats = solver.stats();
        assert!(stats.jacobian_evals > 0 && stats.linear_setups > 0, "{name}: {stats:?}");
        // Stiff: an explicit method would need tens of thousands of steps.
        assert!(stats.steps < 2000, "{name}: {} steps", stats.steps);
    }
}

/// `y' = y` that panics or returns NaN on demand.
struct Faulty {
    panic: bool,
}

impl OdeSystem for Faulty {
    fn size(&self) -> usize {
        1
    }
    fn rhs(&mut self, _t: f64, y: &[f64], ydot: &mut [f64]) {
        assert!(!self.panic, "deliberate");
        ydot[0] = if y[0] > 2.0 { f64::NAN } else { y[0] };
    }
}

#[test]
fn failures_are_typed_errors_with_the_solver_and_time() {
    let cases = [
        ("ERKStep", OdeMethod::dopri5()),
        ("ARKStep", OdeMethod::esdirk(LinearSolverKind::Dense)),
        (
            "CVODE",
            OdeMethod::Multistep {
                family: Multistep::Bdf,
                linear_solver: LinearSolverKind::Dense,
            },
        ),
    ];
    for (expected, method) in cases {
        // A persistent NaN past y = 2 (t = ln 2) stops the integration there.
        let mut solver = OdeSolver::new(
            Faulty { panic: false },
            0.0,
            &[1.0],
            &options(method.clone(), 1e-6, 1e-8),
        )
        .expect("solver");
        assert_eq!(solver.solver_name(), expected);
        match solver.step_to(5.0) {
            Err(SolverError::Failed { solver, t, .. }) => {
                assert_eq!(solver, expected);
                let ln2 = std::f64::consts::LN_2;
                assert!((t - ln2).abs() < 0.1, "{expected}: failed at {t}, y = 2 at {ln2}");
            }
            other => panic!("{expected}: {other:?}"),
        }
        // A panic in the right-hand side is an error, not an abort.
        let error = OdeSolver::new(
            Faulty { panic: true },
            0.0,
            &[1.0],
            &options(method.clone(), 1e-6, 1e-8),
        )
        .and_then(|mut s| s.step_to(1.0));
        let text = error.expect_err("panic").to_string();
        assert!(text.contains("deliberate"), "{expected}: {text}");
        // Too little work allowed.
        let options = OdeOptions {
            max_steps: 3,
            ..options(method, 1e-10, 1e-12)
        };
        let mut solver = OdeSolver::new(Decay::new(1.0), 0.0, &[1.0], &options).expect("solver");
        let error = solver.step_to(100.0).expect_err("too much work");
        assert!(
            matches!(error, SolverError::Failed { t, .. } if t > 0.0 && t < 100.0),
            "{error}"
        );
    }
}

#[test]
fn bad_methods_and_sizes_are_rejected() {
    let bad = |method: OdeMethod, y0: &[f64]| {
        OdeSolver::new(Decay::new(1.0), 0.0, y0, &options(method, 1e-6, 1e-8))
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    };
    assert!(bad(explicit("RK4_CLASSIC"), &[1.0]).contains("DORMAND_PRINCE_7_4_5"));
    let implicit = OdeMethod::Implicit {
        table: "DORMAND_PRINCE_7_4_5".into(),
        linear_solver: LinearSolverKind::Dense,
    };
    assert!(bad(implicit, &[1.0]).contains("unknown implicit"));
    assert!(bad(OdeMethod::dopri5_fixed(-1.0), &[1.0]).contains("not positive"));
    assert!(bad(OdeMethod::dopri5(), &[1.0, 2.0]).contains("2 entries"));
    // KLU needs a sparsity pattern; `Faulty` has none.
    let klu = OdeOptions {
        method: OdeMethod::esdirk(LinearSolverKind::Klu),
        ..OdeOptions::default()
    };
    let error = OdeSolver::new(Faulty { panic: false }, 0.0, &[1.0], &klu)
        .err()
        .expect("rejected");
    assert!(error.to_string().contains("KLU"), "{error}");
}

/// The decay as a DAE residual `y' + y = 0`, for IDA.
struct DaeDecay {
    sparsity: Sparsity,
}

impl DaeSystem for DaeDecay {
    fn size(&self) -> usize {
        1
    }
    fn differential(&self) -> Vec<bool> {
        vec![true]
    }
    fn residual(&mut self, _t: f64, y: &[f64], yp: &[f64], out: &mut [f64]) {
        out[0] = yp[0] + y[0];
    }
    fn jacobian_sparsity(&self) -> &Sparsity {
        &self.sparsity
    }
    fn jacobian(&mut self, _t: f64, _y: &[f64], _yp: &[f64], cj: f64, values: &mut [f64]) {
        values[0] = 1.0 + cj;
    }
}

/// One driver over [`Integrator`] runs any of the solvers.
fn sample<I: Integrator>(solver: &mut I, times: &[f64]) -> Vec<f64> {
    times
        .iter()
        .map(|&t| {
            solver.step_to(t).expect("step");
            solver.y()[0]
        })
        .collect()
}

#[test]
fn one_generic_driver_runs_every_method_and_ida() {
    let times = [0.5, 1.0, 1.5];
    for (name, method) in adaptive_methods() {
        let mut solver = OdeSolver::new(Decay::new(1.0), 0.0, &[1.0], &options(method, 1e-9, 1e-12)).expect("solver");
        for (value, t) in sample(&mut solver, &times).into_iter().zip(times) {
            assert!((value - (-t).exp()).abs() < 1e-7, "{name} at {t}");
        }
    }
    let system = DaeDecay { sparsity: csc(&[&[0]]) };
    let ida_options = IdaOptions {
        rtol: 1e-9,
        atol: 1e-12,
        ..IdaOptions::default()
    };
    let mut ida = Ida::new(system, 0.0, &[1.0], &[-1.0], &ida_options).expect("IDA");
    for (value, t) in sample(&mut ida, &times).into_iter().zip(times) {
        assert!((value - (-t).exp()).abs() < 1e-7, "IDA at {t}");
    }
}

/// `y' = -a y + u` with `u` held between the ticks of a sampled controller.
struct Plant {
    a: f64,
    u: f64,
    sparsity: Sparsity,
}

impl OdeSystem for Plant {
    fn size(&self) -> usize {
        1
    }
    fn rhs(&mut self, _t: f64, y: &[f64], ydot: &mut [f64]) {
        ydot[0] = -self.a * y[0] + self.u;
    }
    fn jacobian_sparsity(&self) -> Option<&Sparsity> {
        Some(&self.sparsity)
    }
    fn jacobian(&mut self, _t: f64, _y: &[f64], values: &mut [f64]) {
        values[0] = -self.a;
    }
}

#[test]
fn a_sampled_controller_matches_its_exact_discrete_recursion() {
    // A proportional controller at 2 kHz on a first-order plant, restarted at each tick:
    // over one period the held input gives y+ = e^(-aT) y + (1 - e^(-aT)) u / a exactly.
    let (a, gain, reference, period): (f64, f64, f64, f64) = (50.0, 20.0, 1.0, 0.5e-3);
    let decay = (-a * period).exp();
    let mut methods = adaptive_methods();
    methods.push(("dopri5 fixed".into(), OdeMethod::dopri5_fixed(period / 5.0)));
    for (name, method) in methods {
        let plant = Plant {
            a,
            u: 0.0,
            sparsity: csc(&[&[0]]),
        };
        let mut solver = OdeSolver::new(plant, 0.0, &[0.0], &options(method, 1e-8, 1e-10)).expect("solver");
        let mut exact = 0.0;
        for tick in 1..=400u32 {
            let u = gain * (reference - solver.y()[0]);
            solver.system_mut().u = u;
            let (t, y) = (solver.t(), solver.y().to_vec());
            solver.reinit(t, &y).expect("reinit");
            exact = decay * exact + (1.0 - decay) * u / a;
            let t_sample = f64::from(tick) * period;
            solver.set_stop_time(t_sample).expect("stop time");
            assert_eq!(
                solver.step_to(t_sample).expect("step"),
                StepOutcome::StopTime { t: t_sample }
            );
            // BDF and Adams restart at order 1 at every tick, the one-step methods at full
            // order; both stay within 100 times the tolerance.
            let error = (solver.y()[0] - exact).abs() / exact;
            assert!(error < 1e-6, "{name}: tick {tick}: {} vs {exact}", solver.y()[0]);
        }
        // The loop settles at K r / (a + K) from the recursion's fixed point.
        let settled = gain * reference / (a + gain);
        assert!((exact - settled).abs() < 1e-3, "{name}: {exact} vs {settled}");
    }
}
