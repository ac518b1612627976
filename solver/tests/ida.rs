//! Integration tests of the IDA wrapper on small DAEs with known solutions.

use ehac_solver::{DaeSystem, Ida, IdaOptions, LinearSolverKind, SolverError, Sparsity, StepOutcome};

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

fn options(linear_solver: LinearSolverKind, rtol: f64, atol: f64) -> IdaOptions {
    IdaOptions {
        rtol,
        atol,
        linear_solver,
        ..IdaOptions::default()
    }
}

fn assert_rel(actual: f64, expected: f64, tol: f64) {
    let rel = ((actual - expected) / expected).abs();
    assert!(rel < tol, "{actual} vs {expected}: relative error {rel:e} >= {tol:e}");
}

/// `y' = -y` written as the residual `y' + y`, optionally misbehaving on purpose.
struct Decay {
    sparsity: Sparsity,
    calls: usize,
    /// Residual call (1-based) that returns NaN, to exercise recoverable errors.
    nan_at_call: Option<usize>,
    /// Return NaN on every call.
    always_nan: bool,
    panic_in_residual: bool,
}

impl Decay {
    fn new() -> Self {
        Decay {
            sparsity: csc(&[&[0]]),
            calls: 0,
            nan_at_call: None,
            always_nan: false,
            panic_in_residual: false,
        }
    }
}

impl DaeSystem for Decay {
    fn size(&self) -> usize {
        1
    }
    fn differential(&self) -> Vec<bool> {
        vec![true]
    }
    fn residual(&mut self, _t: f64, y: &[f64], yp: &[f64], out: &mut [f64]) {
        self.calls += 1;
        assert!(!self.panic_in_residual, "residual exploded");
        out[0] = if self.always_nan || self.nan_at_call == Some(self.calls) {
            f64::NAN
        } else {
            yp[0] + y[0]
        };
    }
    fn jacobian_sparsity(&self) -> &Sparsity {
        &self.sparsity
    }
    fn jacobian(&mut self, _t: f64, _y: &[f64], _yp: &[f64], cj: f64, values: &mut [f64]) {
        values[0] = 1.0 + cj;
    }
}

fn decay_solver(linear_solver: LinearSolverKind) -> Ida<Decay> {
    Ida::new(
        Decay::new(),
        0.0,
        &[1.0],
        &[-1.0],
        &options(linear_solver, 1e-10, 1e-12),
    )
    .expect("setup")
}

#[test]
fn exponential_decay_dense_and_klu() {
    for kind in [LinearSolverKind::Dense, LinearSolverKind::Klu] {
        let mut ida = decay_solver(kind);
        assert_eq!(ida.step_to(1.0).expect("solve"), StepOutcome::Reached { t: 1.0 });
        assert_eq!(ida.t(), 1.0);
        assert_rel(ida.y()[0], (-1.0f64).exp(), 1e-7);
        assert_rel(ida.yp()[0], -(-1.0f64).exp(), 1e-5);
        let stats = ida.stats();
        assert!(stats.steps > 0 && stats.jacobian_evals > 0, "{stats:?}");
        assert!(stats.residual_evals >= stats.steps && stats.last_step > 0.0);
    }
}

/// Robertson's chemical kinetics, as in SUNDIALS's `idaRoberts_dns`, with roots
/// `y1 - 0.9` and `y3 - 0.01`.
struct Robertson {
    sparsity: Sparsity,
}

impl Robertson {
    fn new() -> Self {
        Robertson {
            sparsity: csc(&[&[0, 1, 2], &[0, 1, 2], &[0, 1, 2]]),
        }
    }
}

impl DaeSystem for Robertson {
    fn size(&self) -> usize {
        3
    }
    fn differential(&self) -> Vec<bool> {
        vec![true, true, false]
    }
    fn residual(&mut self, _t: f64, y: &[f64], yp: &[f64], out: &mut [f64]) {
        out[0] = yp[0] + 0.04 * y[0] - 1e4 * y[1] * y[2];
        out[1] = yp[1] - 0.04 * y[0] + 1e4 * y[1] * y[2] + 3e7 * y[1] * y[1];
        out[2] = y[0] + y[1] + y[2] - 1.0;
    }
    fn jacobian_sparsity(&self) -> &Sparsity {
        &self.sparsity
    }
    fn jacobian(&mut self, _t: f64, y: &[f64], _yp: &[f64], cj: f64, v: &mut [f64]) {
        v.copy_from_slice(&[
            0.04 + cj,
            -0.04,
            1.0,
            -1e4 * y[2],
            1e4 * y[2] + 6e7 * y[1] + cj,
            1.0,
            -1e4 * y[1],
            1e4 * y[1],
            1.0,
        ]);
    }
    fn root_count(&self) -> usize {
        2
    }
    fn roots(&mut self, _t: f64, y: &[f64], _yp: &[f64], out: &mut [f64]) {
        out[0] = y[0] - 0.9;
        out[1] = y[2] - 0.01;
    }
}

#[test]
fn robertson_matches_published_values_and_finds_roots() {
    for kind in [LinearSolverKind::Auto, LinearSolverKind::Klu] {
        let mut ida = Ida::new(
            Robertson::new(),
            0.0,
            &[1.0, 0.0, 0.0],
            &[-0.04, 0.04, 0.0],
            &options(kind, 1e-8, 1e-12),
        )
        .expect("setup");

        // idaRoberts_dns reports y3 = 0.01 at t = 2.6402e-01, y = (9.8997e-01,
        // 3.4706e-05, 1.0000e-02).
        match ida.step_to(0.4).expect("solve") {
            StepOutcome::Root { t, roots } => {
                assert_eq!(roots, vec![0, 1]);
                assert_rel(t, 2.6402e-01, 1e-4);
                let y = ida.y();
                assert_rel(y[0], 9.8997e-01, 1e-4);
                assert_rel(y[1], 3.4706e-05, 1e-4);
                assert_rel(y[2], 0.01, 1e-6);
            }
            other => panic!("expected the y3 root, got {other:?}"),
        }

        assert_eq!(ida.step_to(0.4).expect("solve"), StepOutcome::Reached { t: 0.4 });
        let y = ida.y();
        assert_rel(y[0], 9.8517e-01, 1e-4);
        assert_rel(y[1], 3.3864e-05, 1e-4);
        assert_rel(y[2], 1.4794e-02, 1e-4);

        // y1 falls through 0.9 between the published outputs at t = 4 (9.0553e-01)
        // and t = 40 (7.1579e-01).
        match ida.step_to(40.0).expect("solve") {
            StepOutcome::Root { t, roots } => {
                assert_eq!(roots, vec![-1, 0]);
                assert!(t > 4.0 && t < 40.0, "root at {t}");
                assert_rel(t, 4.3771, 1e-4);
                assert_rel(ida.y()[0], 0.9, 1e-6);
            }
            other => panic!("expected the y1 root, got {other:?}"),
        }
    }
}

/// The linear chain `y0' = -y0`, `y_i' = y_{i-1} - y_i`, whose solution from
/// `y(0) = e_0` is `y_i(t) = t^i e^-t / i!`. Its 50 unknowns make `Auto` pick KLU.
struct Chain {
    sparsity: Sparsity,
}

const CHAIN: usize = 50;

impl Chain {
    fn new() -> Self {
        let columns: Vec<Vec<usize>> = (0..CHAIN)
            .map(|j| if j + 1 < CHAIN { vec![j, j + 1] } else { vec![j] })
            .collect();
        let columns: Vec<&[usize]> = columns.iter().map(Vec::as_slice).collect();
        Chain {
            sparsity: csc(&columns),
        }
    }
}

impl DaeSystem for Chain {
    fn size(&self) -> usize {
        CHAIN
    }
    fn differential(&self) -> Vec<bool> {
        vec![true; CHAIN]
    }
    fn residual(&mut self, _t: f64, y: &[f64], yp: &[f64], out: &mut [f64]) {
        for i in 0..CHAIN {
            let inflow = if i == 0 { 0.0 } else { y[i - 1] };
            out[i] = yp[i] + y[i] - inflow;
        }
    }
    fn jacobian_sparsity(&self) -> &Sparsity {
        &self.sparsity
    }
    fn jacobian(&mut self, _t: f64, _y: &[f64], _yp: &[f64], cj: f64, values: &mut [f64]) {
        for j in 0..CHAIN {
            values[2 * j] = 1.0 + cj;
            if j + 1 < CHAIN {
                values[2 * j + 1] = -1.0;
            }
        }
    }
}

#[test]
fn sparse_chain_auto_and_dense_agree_with_the_exact_solution() {
    let mut y0 = vec![0.0; CHAIN];
    y0[0] = 1.0;
    let mut yp0 = vec![0.0; CHAIN];
    yp0[0] = -1.0;
    yp0[1] = 1.0;
    for kind in [LinearSolverKind::Auto, LinearSolverKind::Dense] {
        let mut ida = Ida::new(Chain::new(), 0.0, &y0, &yp0, &options(kind, 1e-9, 1e-14)).expect("setup");
        ida.step_to(2.0).expect("solve");
        let mut exact = (-2.0f64).exp();
        for (i, &y) in ida.y().iter().enumerate().take(8) {
            assert_rel(y, exact, 1e-5);
            exact *= 2.0 / (i + 1) as f64;
        }
    }
}

/// `x' = z, 0 = z + x`: index 1, so `x = e^-t`, `z = -e^-t` from `x(0) = 1`.
struct SemiExplicit {
    sparsity: Sparsity,
}

impl DaeSystem for SemiExplicit {
    fn size(&self) -> usize {
        2
    }
    fn differential(&self) -> Vec<bool> {
        vec![true, false]
    }
    fn residual(&mut self, _t: f64, y: &[f64], yp: &[f64], out: &mut [f64]) {
        out[0] = yp[0] - y[1];
        out[1] = y[1] + y[0];
    }
    fn jacobian_sparsity(&self) -> &Sparsity {
        &self.sparsity
    }
    fn jacobian(&mut self, _t: f64, _y: &[f64], _yp: &[f64], cj: f64, values: &mut [f64]) {
        values.copy_from_slice(&[cj, 1.0, -1.0, 1.0]);
    }
}

#[test]
fn calc_ic_repairs_an_inconsistent_algebraic_start() {
    let system = SemiExplicit {
        sparsity: csc(&[&[0, 1], &[0, 1]]),
    };
    let opts = options(LinearSolverKind::Dense, 1e-10, 1e-12);
    let mut ida = Ida::new(system, 0.0, &[1.0, 0.0], &[0.0, 0.0], &opts).expect("setup");
    ida.calc_ic(0.1).expect("calc_ic");
    assert_eq!(ida.t(), 0.0);
    assert_eq!(ida.y()[0], 1.0, "differential component kept");
    assert!((ida.y()[1] + 1.0).abs() < 1e-8, "z = {}", ida.y()[1]);
    assert!((ida.yp()[0] + 1.0).abs() < 1e-8, "x' = {}", ida.yp()[0]);

    ida.step_to(1.0).expect("solve");
    assert_rel(ida.y()[0], (-1.0f64).exp(), 1e-7);
    assert_rel(ida.y()[1], -(-1.0f64).exp(), 1e-7);
}

#[test]
fn stop_time_is_hit_exactly_and_only_once() {
    let mut ida = decay_solver(LinearSolverKind::Dense);
    ida.set_stop_time(0.3).expect("stop time");
    assert_eq!(ida.step_to(1.0).expect("solve"), StepOutcome::StopTime { t: 0.3 });
    assert_eq!(ida.t(), 0.3);
    assert_rel(ida.y()[0], (-0.3f64).exp(), 1e-7);

    // A stop time equal to the output time is still a stop, reported once.
    ida.set_stop_time(0.5).expect("stop time");
    assert_eq!(ida.step_to(0.5).expect("solve"), StepOutcome::StopTime { t: 0.5 });
    assert_eq!(ida.step_to(1.0).expect("solve"), StepOutcome::Reached { t: 1.0 });

    // A cleared stop time no longer stops the integration.
    ida.set_stop_time(1.5).expect("stop time");
    ida.clear_stop_time();
    assert_eq!(ida.step_to(2.0).expect("solve"), StepOutcome::Reached { t: 2.0 });
    assert_rel(ida.y()[0], (-2.0f64).exp(), 1e-7);

    assert!(matches!(
        ida.set_stop_time(1.0),
        Err(SolverError::Call {
            function: "IDASetStopTime",
            ..
        })
    ));
}

#[test]
fn reinit_continues_from_a_changed_state() {
    for kind in [LinearSolverKind::Dense, LinearSolverKind::Klu] {
        let mut ida = decay_solver(kind);
        ida.step_to(0.5).expect("solve");
        let steps_before = ida.stats().steps;
        let y = 2.0 * ida.y()[0];
        ida.reinit(0.5, &[y], &[-y]).expect("reinit");
        assert_eq!((ida.t(), ida.y()[0], ida.yp()[0]), (0.5, y, -y));
        ida.step_to(1.0).expect("solve");
        assert_rel(ida.y()[0], 2.0 * (-1.0f64).exp(), 1e-7);
        assert!(ida.stats().steps > steps_before, "stats span the reinit");
    }
}

#[test]
fn a_transient_nan_residual_only_cuts_the_step() {
    let mut system = Decay::new();
    system.nan_at_call = Some(6);
    let opts = options(LinearSolverKind::Dense, 1e-10, 1e-12);
    let mut ida = Ida::new(system, 0.0, &[1.0], &[-1.0], &opts).expect("setup");
    ida.step_to(1.0).expect("recovered");
    assert_rel(ida.y()[0], (-1.0f64).exp(), 1e-7);
    assert!(ida.stats().nonlinear_conv_failures >= 1);
}

#[test]
fn persistent_nan_and_panics_become_errors() {
    let mut nan = Decay::new();
    nan.always_nan = true;
    let opts = options(LinearSolverKind::Dense, 1e-6, 1e-8);
    let mut ida = Ida::new(nan, 0.0, &[1.0], &[-1.0], &opts).expect("setup");
    match ida.step_to(1.0) {
        Err(SolverError::Failed { code, message, .. }) => {
            assert!(code < 0);
            assert!(message.starts_with("IDA_"), "{message}");
        }
        other => panic!("expected a failure, got {other:?}"),
    }

    let mut panicky = Decay::new();
    panicky.panic_in_residual = true;
    let mut ida = Ida::new(panicky, 0.0, &[1.0], &[-1.0], &opts).expect("setup");
    match ida.step_to(1.0) {
        Err(SolverError::Failed { message, .. }) => {
            assert!(message.contains("residual panicked: residual exploded"), "{message}");
        }
        other => panic!("expected a failure, got {other:?}"),
    }
    // The solver stays usable once the system behaves.
    ida.system_mut().panic_in_residual = false;
    ida.reinit(0.0, &[1.0], &[-1.0]).expect("reinit");
    ida.step_to(1.0).expect("solve");
}

#[test]
fn too_much_work_reports_ida_text_and_the_worst_component() {
    // Component 1 follows a fast oscillation, component 0 a slow decay.
    struct Stiff {
        sparsity: Sparsity,
    }
    impl DaeSystem for Stiff {
        fn size(&self) -> usize {
            2
        }
        fn differential(&self) -> Vec<bool> {
            vec![true, true]
        }
        fn residual(&mut self, t: f64, y: &[f64], yp: &[f64], out: &mut [f64]) {
            out[0] = yp[0] + y[0];
            out[1] = yp[1] - (1e4 * t).sin();
        }
        fn jacobian_sparsity(&self) -> &Sparsity {
            &self.sparsity
        }
        fn jacobian(&mut self, _t: f64, _y: &[f64], _yp: &[f64], cj: f64, v: &mut [f64]) {
            v.copy_from_slice(&[1.0 + cj, cj]);
        }
    }
    let system = Stiff {
        sparsity: csc(&[&[0], &[1]]),
    };
    let opts = IdaOptions {
        max_steps: 50,
        ..options(LinearSolverKind::Dense, 1e-8, 1e-10)
    };
    let mut ida = Ida::new(system, 0.0, &[1.0, 0.0], &[-1.0, 0.0], &opts).expect("setup");
    match ida.step_to(10.0) {
        Err(SolverError::Failed {
            solver,
            t,
            code,
            message,
            worst_component,
            non_finite_residual,
        }) => {
            assert_eq!(solver, "IDA");
            assert_eq!(code, -1);
            assert_eq!(non_finite_residual, None, "every residual was a number");
            assert!(message.starts_with("IDA_TOO_MUCH_WORK: IDASolve: "), "{message}");
            assert!(message.contains("mxstep"), "{message}");
            assert!(t > 0.0 && t < 10.0 && ida.t() == t);
            assert_eq!(worst_component, Some(1));
        }
        other => panic!("expected too much work, got {other:?}"),
    }
}

#[test]
fn calc_ic_failure_names_the_worst_residual() {
    // 0 = z^2 + 1 has no real solution.
    struct Impossible {
        sparsity: Sparsity,
    }
    impl DaeSystem for Impossible {
        fn size(&self) -> usize {
            2
        }
        fn differential(&self) -> Vec<bool> {
            vec![true, false]
        }
        fn residual(&mut self, _t: f64, y: &[f64], yp: &[f64], out: &mut [f64]) {
            out[0] = yp[0] + y[0];
            out[1] = y[1] * y[1] + 1.0;
        }
        fn jacobian_sparsity(&self) -> &Sparsity {
            &self.sparsity
        }
        fn jacobian(&mut self, _t: f64, y: &[f64], _yp: &[f64], cj: f64, v: &mut [f64]) {
            v.copy_from_slice(&[1.0 + cj, 2.0 * y[1]]);
        }
    }
    let system = Impossible {
        sparsity: csc(&[&[0], &[1]]),
    };
    let opts = options(LinearSolverKind::Dense, 1e-6, 1e-8);
    let mut ida = Ida::new(system, 0.0, &[1.0, 0.5], &[-1.0, 0.0], &opts).expect("setup");
    match ida.calc_ic(1.0) {
        Err(SolverError::InitialConditions {
            t,
            code,
            message,
            worst_component,
        }) => {
            assert_eq!(t, 0.0);
            assert!(code < 0);
            assert!(
                message.starts_with("IDA_") && message.contains("IDACalcIC"),
                "{message}"
            );
            assert_eq!(worst_component, Some(1));
        }
        other => panic!("expected a calc_ic failure, got {other:?}"),
    }
    assert_eq!(ida.y(), &[1.0, 0.5]);
}

#[test]
fn bad_sizes_and_sparsity_are_rejected() {
    let opts = IdaOptions::default();
    let short = Ida::new(Decay::new(), 0.0, &[], &[0.0], &opts);
    assert!(matches!(short, Err(SolverError::InvalidProblem(_))));

    let mut out_of_range = Decay::new();
    out_of_range.sparsity = csc(&[&[1]]);
    let bad = Ida::new(out_of_range, 0.0, &[1.0], &[-1.0], &opts);
    assert!(matches!(bad, Err(SolverError::InvalidProblem(m)) if m.contains("out of range")));

    let mut too_few_columns = Decay::new();
    too_few_columns.sparsity = Sparsity {
        col_start: vec![0],
        row_index: vec![],
    };
    let bad = Ida::new(too_few_columns, 0.0, &[1.0], &[-1.0], &opts);
    assert!(matches!(bad, Err(SolverError::InvalidProblem(_))));

    let mut ida = decay_solver(LinearSolverKind::Dense);
    assert!(matches!(
        ida.reinit(0.0, &[1.0, 2.0], &[0.0]),
        Err(SolverError::InvalidProblem(_))
    ));
}

#[test]
fn invalid_options_surface_ida_messages() {
    let opts = IdaOptions {
        rtol: -1.0,
        ..IdaOptions::default()
    };
    match Ida::new(Decay::new(), 0.0, &[1.0], &[-1.0], &opts) {
        Err(SolverError::Call { function, message, .. }) => {
            assert_eq!(function, "IDASStolerances");
            assert!(message.starts_with("IDA_ILL_INPUT: IDASStolerances: "), "{message}");
        }
        Err(other) => panic!("unexpected error {other}"),
        Ok(_) => panic!("negative rtol accepted"),
    }
}
