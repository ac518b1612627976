//! The FFI layer over SUNDIALS IDA (6.x API): owns every SUNDIALS object and turns
//! IDA's return flags and error messages into [`SolverError`]s.
#![allow(unsafe_code)]

use std::ffi::{c_int, c_long, c_void};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr;
use std::slice;

use sundials_sys as sys;

use crate::ffi::{
    argmax_abs, check_len, check_sparsity, counter, error_handler, fill_matrix, finite_flag, guarded, index, non_null,
    values, values_mut, FlagNamer, Shared, AUTO_DENSE_MAX,
};
use crate::DaeSystem;

/// Which SUNDIALS linear solver factors the Newton iteration matrix.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LinearSolverKind {
    /// `SUNLinSol_Dense` on a `SUNDenseMatrix`.
    Dense,
    /// `SUNLinSol_KLU` on a CSC `SUNSparseMatrix` with the system's sparsity.
    Klu,
    /// Dense for systems of at most 40 unknowns, KLU above.
    #[default]
    Auto,
}

/// Integrator settings, applied once in [`Ida::new`].
#[derive(Clone, Debug, PartialEq)]
pub struct IdaOptions {
    /// Scalar relative tolerance.
    pub rtol: f64,
    /// Scalar absolute tolerance.
    pub atol: f64,
    /// Absolute tolerance per unknown (`IDASVtolerances`), replacing `atol` when given.
    pub atol_vector: Option<Vec<f64>>,
    pub linear_solver: LinearSolverKind,
    /// Internal steps allowed in one [`Ida::step_to`] call (`IDASetMaxNumSteps`;
    /// 0 means IDA's default of 500).
    pub max_steps: usize,
    /// Upper bound on the step size; `None` leaves it unbounded.
    pub max_step: Option<f64>,
    /// First step size to try; `None` lets IDA estimate it.
    pub initial_step: Option<f64>,
}

impl Default for IdaOptions {
    fn default() -> Self {
        Self {
            rtol: 1e-6,
            atol: 1e-8,
            atol_vector: None,
            linear_solver: LinearSolverKind::Auto,
            max_steps: 100_000,
            max_step: None,
            initial_step: None,
        }
    }
}

/// Why [`Ida::step_to`] returned; the solution at `t` is in [`Ida::y`] and [`Ida::yp`].
#[derive(Clone, Debug, PartialEq)]
pub enum StepOutcome {
    /// The requested output time was reached.
    Reached { t: f64 },
    /// A root function changed sign at `t`: `roots[i]` is +1 (rising), -1 (falling)
    /// or 0 (no crossing) for root function `i`.
    Root { t: f64, roots: Vec<i32> },
    /// The stop time set by [`Ida::set_stop_time`] was reached; `t` equals it exactly.
    StopTime { t: f64 },
}

/// Everything that can go wrong; SUNDIALS failures never panic.
#[derive(Debug, thiserror::Error)]
pub enum SolverError {
    /// The problem handed to the solver is inconsistent (sizes, sparsity).
    #[error("invalid problem: {0}")]
    InvalidProblem(String),
    /// A SUNDIALS constructor returned null.
    #[error("SUNDIALS could not allocate {0}")]
    Allocation(&'static str),
    /// A SUNDIALS set-up or control call (not the integration itself) failed.
    #[error("{function} failed: {message}")]
    Call {
        function: &'static str,
        code: i32,
        message: String,
    },
    /// The integration failed; the solution is left at the last successful time `t`.
    #[error("{solver} failed at t = {t}: {message}")]
    Failed {
        /// The integrator: `IDA`, `ERKStep`, `ARKStep` or `CVODE`.
        solver: &'static str,
        t: f64,
        code: i32,
        /// The solver's flag name followed by the error text it reported.
        message: String,
        /// The unknown with the largest weighted local error estimate of the last
        /// attempted step: usually the one to blame.
        worst_component: Option<usize>,
        /// The last residual that came out NaN or infinite during the call, if any:
        /// the equation a repeated residual error comes from.
        non_finite_residual: Option<usize>,
    },
    /// `IDACalcIC` found no consistent initial condition; `y`/`yp` are unchanged.
    #[error("IDACalcIC failed at t = {t}: {message}")]
    InitialConditions {
        t: f64,
        code: i32,
        /// IDA's flag name followed by the error text it reported.
        message: String,
        /// The residual with the largest magnitude at the starting point (no step
        /// has been taken, so there is no local error estimate to rank by).
        worst_component: Option<usize>,
    },
}

/// Integration counters, summed over every [`Ida::reinit`] segment.
#[derive(Clone, Debug, Default)]
pub struct SolverStats {
    pub steps: u64,
    /// Residual evaluations under IDA, right-hand-side evaluations under the ODE solvers.
    pub residual_evals: u64,
    pub jacobian_evals: u64,
    pub linear_setups: u64,
    pub error_test_failures: u64,
    pub nonlinear_conv_failures: u64,
    pub root_evals: u64,
    /// Size of the last step taken.
    pub last_step: f64,
}

impl SolverStats {
    /// Adds a finished segment (the solvers reset their counters on reinitialization).
    pub(crate) fn absorb(&mut self, segment: &SolverStats) {
        self.steps += segment.steps;
        self.residual_evals += segment.residual_evals;
        self.jacobian_evals += segment.jacobian_evals;
        self.linear_setups += segment.linear_setups;
        self.error_test_failures += segment.error_test_failures;
        self.nonlinear_conv_failures += segment.nonlinear_conv_failures;
        self.root_evals += segment.root_evals;
        if segment.steps > 0 {
            self.last_step = segment.last_step;
        }
    }
}
/// A SUNDIALS IDA integrator for one [`DaeSystem`].
///
/// Typical use: [`Ida::new`], [`Ida::calc_ic`], then [`Ida::step_to`] each output
/// time; after a root or stop time that changes the state, [`Ida::reinit`].
pub struct Ida<S: DaeSystem> {
    ctx: sys::SUNContext,
    mem: *mut c_void,
    yy: sys::N_Vector,
    yp: sys::N_Vector,
    matrix: sys::SUNMatrix,
    linsol: sys::SUNLinearSolver,
    shared: *mut Shared<S>,
    n: usize,
    t: f64,
    /// The stop time IDA still holds, mirrored because 6.x lacks `IDAClearStopTime`.
    stop_time: Option<f64>,
    /// Counters of the segments before the last `reinit`.
    finished: SolverStats,
    /// Counters of the current segment, read after each IDA call.
    segment: SolverStats,
}

// SAFETY: all SUNDIALS memory is owned exclusively by the `Ida` value and SUNDIALS
// keeps no thread-local state, so moving it to another thread is sound when the
// system itself may move.
unsafe impl<S: DaeSystem + Send> Send for Ida<S> {}

impl<S: DaeSystem> Ida<S> {
    /// Sets IDA up at `(t0, y0, yp0)`; call [`Ida::calc_ic`] if they are not consistent.
    pub fn new(system: S, t0: f64, y0: &[f64], yp0: &[f64], options: &IdaOptions) -> Result<Self, SolverError> {
        let n = system.size();
        if n == 0 {
            return Err(SolverError::InvalidProblem("the system has no unknowns".into()));
        }
        check_len("y0", y0, n)?;
        check_len("yp0", yp0, n)?;
        let differential = system.differential();
        if differential.len() != n {
            return Err(SolverError::InvalidProblem(format!(
                "differential() has {} entries for {n} unknowns",
                differential.len()
            )));
        }
        let sparsity = system.jacobian_sparsity().clone();
        check_sparsity(&sparsity, n)?;
        let root_count = system.root_count();
        let root_count_c = c_int::try_from(root_count)
            .map_err(|_| SolverError::InvalidProblem(format!("{root_count} root functions")))?;
        let n_c = index(n)?;
        let sparse = match options.linear_solver {
            LinearSolverKind::Dense => false,
            LinearSolverKind::Klu => true,
            LinearSolverKind::Auto => n > AUTO_DENSE_MAX,
        };

        let shared = Box::into_raw(Box::new(Shared {
            system,
            n,
            root_count,
            jac_values: vec![0.0; sparsity.nnz()],
            sparsity,
            sparse,
            messages: String::new(),
            panic: None,
            non_finite: None,
        }));
        // From here on, `Drop` frees whatever has been created if a step fails.
        let mut ida = Ida {
            ctx: ptr::null_mut(),
            mem: ptr::null_mut(),
            yy: ptr::null_mut(),
            yp: ptr::null_mut(),
            matrix: ptr::null_mut(),
            linsol: ptr::null_mut(),
            shared,
            n,
            t: t0,
            stop_time: None,
            finished: SolverStats::default(),
            segment: SolverStats::default(),
        };

        // SAFETY: every pointer passed below was just created and checked for null;
        // vectors have length `n`, and `shared` outlives the IDA memory (see `Drop`).
        unsafe {
            let flag = sys::SUNContext_Create(ptr::null_mut(), &mut ida.ctx);
            if flag != 0 || ida.ctx.is_null() {
                return Err(SolverError::Allocation("a SUNContext"));
            }
            ida.yy = non_null(sys::N_VNew_Serial(n_c, ida.ctx), "the y vector")?;
            ida.yp = non_null(sys::N_VNew_Serial(n_c, ida.ctx), "the y' vector")?;
            ida.y_mut().copy_from_slice(y0);
            ida.yp_mut().copy_from_slice(yp0);
            ida.mem = non_null(sys::IDACreate(ida.ctx), "the IDA memory")?;

            let data = shared.cast::<c_void>();
            ida.check(
                "IDASetErrHandlerFn",
                sys::IDASetErrHandlerFn(ida.mem, Some(error_handler::<S>), data),
            )?;
            ida.check(
                "IDAInit",
                sys::IDAInit(ida.mem, Some(residual_callback::<S>), t0, ida.yy, ida.yp),
            )?;
            match &options.atol_vector {
                Some(atol) => {
                    check_len("atol_vector", atol, n)?;
                    let v = non_null(sys::N_VClone(ida.yy), "the tolerance vector")?;
                    slice::from_raw_parts_mut(sys::N_VGetArrayPointer(v), n).copy_from_slice(atol);
                    // IDASVtolerances copies the vector.
                    let flag = sys::IDASVtolerances(ida.mem, options.rtol, v);
                    sys::N_VDestroy(v);
                    ida.check("IDASVtolerances", flag)?;
                }
                None => ida.check(
                    "IDASStolerances",
                    sys::IDASStolerances(ida.mem, options.rtol, options.atol),
                )?,
            }
            ida.check("IDASetUserData", sys::IDASetUserData(ida.mem, data))?;

            let id = non_null(sys::N_VClone(ida.yy), "the id vector")?;
            let id_values = slice::from_raw_parts_mut(sys::N_VGetArrayPointer(id), n);
            for (value, &is_differential) in id_values.iter_mut().zip(&differential) {
                *value = if is_differential { 1.0 } else { 0.0 };
            }
            // IDASetId copies the vector.
            let flag = sys::IDASetId(ida.mem, id);
            sys::N_VDestroy(id);
            ida.check("IDASetId", flag)?;

            let max_steps = c_long::try_from(options.max_steps).unwrap_or(c_long::MAX);
            ida.check("IDASetMaxNumSteps", sys::IDASetMaxNumSteps(ida.mem, max_steps))?;
            if let Some(h) = options.max_step {
                ida.check("IDASetMaxStep", sys::IDASetMaxStep(ida.mem, h))?;
            }
            if let Some(h) = options.initial_step {
                ida.check("IDASetInitStep", sys::IDASetInitStep(ida.mem, h))?;
            }
            if root_count > 0 {
                ida.check(
                    "IDARootInit",
                    sys::IDARootInit(ida.mem, root_count_c, Some(root_callback::<S>)),
                )?;
            }

            if sparse {
                // A zero-capacity matrix is not portable; one spare slot is harmless.
                let capacity = index((*shared).sparsity.nnz().max(1))?;
                let csc = sys::CSC_MAT as c_int;
                ida.matrix = non_null(
                    sys::SUNSparseMatrix(n_c, n_c, capacity, csc, ida.ctx),
                    "the sparse matrix",
                )?;
                ida.linsol = non_null(sys::SUNLinSol_KLU(ida.yy, ida.matrix, ida.ctx), "the KLU linear solver")?;
            } else {
                ida.matrix = non_null(sys::SUNDenseMatrix(n_c, n_c, ida.ctx), "the dense matrix")?;
                ida.linsol = non_null(
                    sys::SUNLinSol_Dense(ida.yy, ida.matrix, ida.ctx),
                    "the dense linear solver",
                )?;
            }
            ida.check_ls(
                "IDASetLinearSolver",
                sys::IDASetLinearSolver(ida.mem, ida.linsol, ida.matrix),
            )?;
            ida.check_ls("IDASetJacFn", sys::IDASetJacFn(ida.mem, Some(jacobian_callback::<S>)))?;
        }
        Ok(ida)
    }

    /// The system being integrated.
    pub fn system(&self) -> &S {
        &self.shared().system
    }

    /// The system, e.g. to change a discrete state; follow a change that makes the
    /// solution jump with [`Ida::reinit`].
    pub fn system_mut(&mut self) -> &mut S {
        &mut self.shared_mut().system
    }

    /// Time of the current solution.
    pub fn t(&self) -> f64 {
        self.t
    }

    /// The current solution `y(t)`.
    pub fn y(&self) -> &[f64] {
        // SAFETY: `yy` is a live serial vector of length `n`, only written by IDA
        // during `&mut self` calls.
        unsafe { slice::from_raw_parts(sys::N_VGetArrayPointer(self.yy), self.n) }
    }

    /// The current derivative `y'(t)`.
    pub fn yp(&self) -> &[f64] {
        // SAFETY: as in `y`.
        unsafe { slice::from_raw_parts(sys::N_VGetArrayPointer(self.yp), self.n) }
    }

    /// Makes `(y, y')` consistent at the current time: IDA computes the algebraic
    /// components of `y` and the derivatives of the differential ones, keeping the
    /// differential `y` fixed. `t_first_output` only tells IDA the direction and scale
    /// of the integration.
    pub fn calc_ic(&mut self, t_first_output: f64) -> Result<(), SolverError> {
        self.begin_call();
        // SAFETY: `mem` is a live IDA memory.
        let flag = unsafe { sys::IDACalcIC(self.mem, sys::IDA_YA_YDP_INIT, t_first_output) };
        self.read_segment_stats();
        if flag < 0 {
            return Err(SolverError::InitialConditions {
                t: self.t,
                code: flag,
                message: self.failure_message(flag, sys::IDAGetReturnFlagName),
                worst_component: self.largest_residual(),
            });
        }
        // SAFETY: `yy`/`yp` have the length IDA was set up with.
        let flag = unsafe { sys::IDAGetConsistentIC(self.mem, self.yy, self.yp) };
        self.check("IDAGetConsistentIC", flag)
    }

    /// Makes the integrator stop exactly at `t_stop` (a time event) instead of
    /// stepping past it; reported once as [`StepOutcome::StopTime`].
    pub fn set_stop_time(&mut self, t_stop: f64) -> Result<(), SolverError> {
        self.begin_call();
        // SAFETY: `mem` is a live IDA memory.
        let flag = unsafe { sys::IDASetStopTime(self.mem, t_stop) };
        self.check("IDASetStopTime", flag)?;
        self.stop_time = Some(t_stop);
        Ok(())
    }

    /// Removes a pending stop time.
    pub fn clear_stop_time(&mut self) {
        if self.stop_time.take().is_some() {
            // SUNDIALS 6.4 has no IDAClearStopTime; a stop time at +inf never
            // triggers when integrating forward (backward, IDA refuses it and the old
            // stop time stays armed: the project only integrates forward).
            // SAFETY: `mem` is a live IDA memory.
            unsafe { sys::IDASetStopTime(self.mem, f64::INFINITY) };
        }
    }

    /// Integrates towards `tout` (`IDA_NORMAL`), stopping early at a root or at the
    /// stop time.
    pub fn step_to(&mut self, tout: f64) -> Result<StepOutcome, SolverError> {
        self.solve(tout, sys::IDA_NORMAL)
    }

    /// Takes one internal step (`IDA_ONE_STEP`), towards `tout`, which only gives
    /// the direction and the scale of the first step after a (re)start; a step ends
    /// at a root or the stop time if it would pass them. [`StepOutcome::Reached`]
    /// carries the time the step reached; [`Ida::solution_at`] interpolates within it.
    pub fn step_one(&mut self, tout: f64) -> Result<StepOutcome, SolverError> {
        self.solve(tout, sys::IDA_ONE_STEP)
    }

    fn solve(&mut self, tout: f64, mode: c_int) -> Result<StepOutcome, SolverError> {
        self.begin_call();
        let mut t = self.t;
        // SAFETY: `mem`, `yy` and `yp` are live and sized as IDA was set up.
        let flag = unsafe { sys::IDASolve(self.mem, tout, &mut t, self.yy, self.yp, mode) };
        self.t = t;
        self.read_segment_stats();
        match flag {
            sys::IDA_TSTOP_RETURN => {
                self.stop_time = None;
                Ok(StepOutcome::StopTime { t })
            }
            sys::IDA_ROOT_RETURN => {
                let mut roots = vec![0 as c_int; self.shared().root_count];
                // SAFETY: IDA writes one entry per root function.
                let info = unsafe { sys::IDAGetRootInfo(self.mem, roots.as_mut_ptr()) };
                self.check("IDAGetRootInfo", info)?;
                Ok(StepOutcome::Root { t, roots })
            }
            // SUNDIALS 6.4 returns IDA_SUCCESS, keeping the stop time armed, when
            // tout equals the stop time: report it as the stop it is, and disarm it
            // so it is not reported a second time.
            _ if flag >= 0 && self.stop_time == Some(t) => {
                self.clear_stop_time();
                Ok(StepOutcome::StopTime { t })
            }
            _ if flag >= 0 => Ok(StepOutcome::Reached { t }),
            _ => Err(SolverError::Failed {
                solver: "IDA",
                t,
                code: flag,
                message: self.failure_message(flag, sys::IDAGetReturnFlagName),
                worst_component: self.worst_local_error(),
                non_finite_residual: self.shared().non_finite,
            }),
        }
    }

    /// The solution and its derivative at `t` within the last step (IDA's
    /// interpolating polynomial, `IDAGetDky`), into `y` and `yp`.
    pub fn solution_at(&mut self, t: f64, y: &mut [f64], yp: &mut [f64]) -> Result<(), SolverError> {
        check_len("y", y, self.n)?;
        check_len("yp", yp, self.n)?;
        self.begin_call();
        for (k, out) in [(0, y), (1, yp)] {
            // SAFETY: the clone has the layout of `yy` and is destroyed before return.
            let flag = unsafe {
                let v = non_null(sys::N_VClone(self.yy), "an output vector")?;
                let flag = sys::IDAGetDky(self.mem, t, k, v);
                if flag == sys::IDA_SUCCESS {
                    out.copy_from_slice(slice::from_raw_parts(sys::N_VGetArrayPointer(v), self.n));
                }
                sys::N_VDestroy(v);
                flag
            };
            self.check("IDAGetDky", flag)?;
        }
        Ok(())
    }

    /// Restarts the integration at `(t, y, yp)` after a discrete change, keeping the
    /// linear solver, root functions, options and any pending stop time.
    pub fn reinit(&mut self, t: f64, y: &[f64], yp: &[f64]) -> Result<(), SolverError> {
        check_len("y", y, self.n)?;
        check_len("yp", yp, self.n)?;
        self.y_mut().copy_from_slice(y);
        self.yp_mut().copy_from_slice(yp);
        self.begin_call();
        // SAFETY: `mem`, `yy` and `yp` are live and sized as IDA was set up.
        let flag = unsafe { sys::IDAReInit(self.mem, t, self.yy, self.yp) };
        self.check("IDAReInit", flag)?;
        self.t = t;
        self.finished.absorb(&self.segment);
        self.segment = SolverStats::default();
        Ok(())
    }

    /// Counters since [`Ida::new`], across reinitializations.
    pub fn stats(&self) -> SolverStats {
        let mut total = self.finished.clone();
        total.absorb(&self.segment);
        total
    }

    fn shared(&self) -> &Shared<S> {
        // SAFETY: `shared` comes from `Box::into_raw` and is freed only in `Drop`;
        // IDA touches it only inside `&mut self` calls.
        unsafe { &*self.shared }
    }

    fn shared_mut(&mut self) -> &mut Shared<S> {
        // SAFETY: as in `shared`, and `&mut self` excludes any other access.
        unsafe { &mut *self.shared }
    }

    fn y_mut(&mut self) -> &mut [f64] {
        // SAFETY: as in `y`, and `&mut self` excludes any other access.
        unsafe { slice::from_raw_parts_mut(sys::N_VGetArrayPointer(self.yy), self.n) }
    }

    fn yp_mut(&mut self) -> &mut [f64] {
        // SAFETY: as in `y_mut`.
        unsafe { slice::from_raw_parts_mut(sys::N_VGetArrayPointer(self.yp), self.n) }
    }

    fn begin_call(&mut self) {
        self.shared_mut().begin_call();
    }

    fn failure_message(&mut self, flag: c_int, name: FlagNamer) -> String {
        self.shared_mut().failure_message(flag, name)
    }

    /// Turns a negative flag of an IDA call into an error.
    fn check(&mut self, function: &'static str, flag: c_int) -> Result<(), SolverError> {
        self.check_with(function, flag, sys::IDAGetReturnFlagName)
    }

    /// As [`Ida::check`], for calls of the IDALS interface, whose flags differ.
    fn check_ls(&mut self, function: &'static str, flag: c_int) -> Result<(), SolverError> {
        self.check_with(function, flag, sys::IDAGetLinReturnFlagName)
    }

    fn check_with(&mut self, function: &'static str, flag: c_int, name: FlagNamer) -> Result<(), SolverError> {
        if flag >= 0 {
            return Ok(());
        }
        Err(SolverError::Call {
            function,
            code: flag,
            message: self.failure_message(flag, name),
        })
    }

    fn read_segment_stats(&mut self) {
        let mem = self.mem;
        let mut last_step = 0.0;
        // SAFETY: `mem` is a live IDA memory; a failing getter leaves the value 0.
        unsafe { sys::IDAGetLastStep(mem, &mut last_step) };
        self.segment = SolverStats {
            steps: counter(mem, sys::IDAGetNumSteps),
            residual_evals: counter(mem, sys::IDAGetNumResEvals),
            jacobian_evals: counter(mem, sys::IDAGetNumJacEvals),
            linear_setups: counter(mem, sys::IDAGetNumLinSolvSetups),
            error_test_failures: counter(mem, sys::IDAGetNumErrTestFails),
            nonlinear_conv_failures: counter(mem, sys::IDAGetNumNonlinSolvConvFails),
            root_evals: counter(mem, sys::IDAGetNumGEvals),
            last_step,
        };
    }

    /// The component maximizing `|ewt_i * ele_i|` after a failed `IDASolve`.
    fn worst_local_error(&self) -> Option<usize> {
        // SAFETY: the clones have the layout of `yy`; both are destroyed before return.
        unsafe {
            let weights = sys::N_VClone(self.yy);
            let errors = sys::N_VClone(self.yy);
            let mut worst = None;
            if !weights.is_null()
                && !errors.is_null()
                && sys::IDAGetErrWeights(self.mem, weights) == sys::IDA_SUCCESS
                && sys::IDAGetEstLocalErrors(self.mem, errors) == sys::IDA_SUCCESS
            {
                let w = slice::from_raw_parts(sys::N_VGetArrayPointer(weights), self.n);
                let e = slice::from_raw_parts(sys::N_VGetArrayPointer(errors), self.n);
                worst = argmax_abs(w.iter().zip(e).map(|(w, e)| w * e));
            }
            for v in [weights, errors] {
                if !v.is_null() {
                    sys::N_VDestroy(v);
                }
            }
            worst
        }
    }

    /// The residual with the largest magnitude at the current `(t, y, yp)`.
    fn largest_residual(&mut self) -> Option<usize> {
        let (t, y, yp) = (self.t, self.y().to_vec(), self.yp().to_vec());
        let mut out = vec![0.0; self.n];
        let system = &mut self.shared_mut().system;
        catch_unwind(AssertUnwindSafe(|| system.residual(t, &y, &yp, &mut out))).ok()?;
        argmax_abs(out.into_iter())
    }
}

impl<S: DaeSystem> Drop for Ida<S> {
    fn drop(&mut self) {
        // SAFETY: each pointer is either null or owned by `self` and freed once, the
        // IDA memory first so no callback can run afterwards, the context last.
        unsafe {
            if !self.mem.is_null() {
                sys::IDAFree(&mut self.mem);
            }
            if !self.linsol.is_null() {
                sys::SUNLinSolFree(self.linsol);
            }
            if !self.matrix.is_null() {
                sys::SUNMatDestroy(self.matrix);
            }
            for v in [self.yy, self.yp] {
                if !v.is_null() {
                    sys::N_VDestroy(v);
                }
            }
            if !self.ctx.is_null() {
                sys::SUNContext_Free(&mut self.ctx);
            }
            drop(Box::from_raw(self.shared));
        }
    }
}
unsafe extern "C" fn residual_callback<S: DaeSystem>(
    t: f64,
    yy: sys::N_Vector,
    yp: sys::N_Vector,
    rr: sys::N_Vector,
    data: *mut c_void,
) -> c_int {
    guarded::<S>(data, "residual", |shared| {
        let n = shared.n;
        let out = values_mut(rr, n);
        shared.system.residual(t, values(yy, n), values(yp, n), out);
        shared.note_non_finite(out)
    })
}
unsafe extern "C" fn jacobian_callback<S: DaeSystem>(
    t: f64,
    cj: f64,
    yy: sys::N_Vector,
    yp: sys::N_Vector,
    _rr: sys::N_Vector,
    jac: sys::SUNMatrix,
    data: *mut c_void,
    _tmp1: sys::N_Vector,
    _tmp2: sys::N_Vector,
    _tmp3: sys::N_Vector,
) -> c_int {
    guarded::<S>(data, "jacobian", |shared| {
        let n = shared.n;
        let Shared {
            system,
            sparsity,
            jac_values,
            sparse,
            ..
        } = shared;
        system.jacobian(t, values(yy, n), values(yp, n), cj, jac_values);
        if finite_flag(jac_values) != 0 {
            return 1;
        }
        fill_matrix(jac, *sparse, n, sparsity, jac_values);
        0
    })
}
unsafe extern "C" fn root_callback<S: DaeSystem>(
    t: f64,
    yy: sys::N_Vector,
    yp: sys::N_Vector,
    gout: *mut f64,
    data: *mut c_void,
) -> c_int {
    guarded::<S>(data, "root function", |shared| {
        let n = shared.n;
        let out = slice::from_raw_parts_mut(gout, shared.root_count);
        shared.system.roots(t, values(yy, n), values(yp, n), out);
        0
    })
}
