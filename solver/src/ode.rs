//! The FFI core shared by the ODE integrators (ARKODE's ERKStep and ARKStep, CVODE):
//! one owner of the SUNDIALS objects, one `step_to`/`reinit`/stop-time logic, and the
//! C callbacks. Each integrator module fills in a [`Backend`] of its C functions, which
//! have the same signatures across the three packages.
#![allow(unsafe_code)]

use std::ffi::{c_int, c_long, c_void};
use std::ptr;
use std::slice;

use sundials_sys as sys;

use crate::ffi::{
    argmax_abs, check_len, check_sparsity, error_handler, fill_matrix, finite_flag, guarded, index, non_null, values,
    values_mut, FlagNamer, Shared, AUTO_DENSE_MAX,
};
use crate::{LinearSolverKind, OdeSystem, SolverError, SolverStats, Sparsity, StepOutcome};

/// The C callback types; ARKODE's are declared with CVODE's (identical) signatures.
pub(crate) type RhsFn = sys::CVRhsFn;
pub(crate) type RootFn = sys::CVRootFn;
pub(crate) type JacFn = sys::CVLsJacFn;
pub(crate) type ErrHandlerFn = sys::CVErrHandlerFn;

pub(crate) type Mem = *mut c_void;

/// `ARK_NORMAL` of `arkode.h` (CVODE's `CV_NORMAL` has the same value): evolve to
/// the output time and interpolate there.
pub(crate) const ARK_NORMAL: c_int = 1;
/// `ARK_ONE_STEP` (CVODE's `CV_ONE_STEP`): take one internal step and return.
pub(crate) const ARK_ONE_STEP: c_int = 2;

/// The C functions of one integrator package that the shared core calls.
pub(crate) struct Backend {
    /// The package's name in errors: `ERKStep`, `ARKStep` or `CVODE`.
    pub(crate) name: &'static str,
    /// One `*Evolve`/`CVode` call in the given mode ([`ARK_NORMAL`], [`ARK_ONE_STEP`]).
    pub(crate) evolve: unsafe fn(Mem, f64, sys::N_Vector, *mut f64, c_int) -> c_int,
    /// `*GetDky`: the `k`-th derivative of the interpolant at a time in the last step.
    pub(crate) get_dky: unsafe extern "C" fn(Mem, f64, c_int, sys::N_Vector) -> c_int,
    /// Restart at `(t, y)`, keeping every setting; the packages ask for the rhs again.
    pub(crate) reinit: unsafe fn(Mem, Rhs, f64, sys::N_Vector) -> c_int,
    pub(crate) read_stats: unsafe fn(Mem) -> SolverStats,
    pub(crate) ss_tolerances: unsafe extern "C" fn(Mem, f64, f64) -> c_int,
    pub(crate) sv_tolerances: unsafe extern "C" fn(Mem, f64, sys::N_Vector) -> c_int,
    pub(crate) set_user_data: unsafe extern "C" fn(Mem, *mut c_void) -> c_int,
    pub(crate) set_err_handler: unsafe extern "C" fn(Mem, ErrHandlerFn, *mut c_void) -> c_int,
    pub(crate) set_max_num_steps: unsafe extern "C" fn(Mem, c_long) -> c_int,
    pub(crate) set_max_step: unsafe extern "C" fn(Mem, f64) -> c_int,
    pub(crate) set_init_step: unsafe extern "C" fn(Mem, f64) -> c_int,
    pub(crate) set_stop_time: unsafe extern "C" fn(Mem, f64) -> c_int,
    pub(crate) root_init: unsafe extern "C" fn(Mem, c_int, RootFn) -> c_int,
    pub(crate) root_info: unsafe extern "C" fn(Mem, *mut c_int) -> c_int,
    pub(crate) err_weights: unsafe extern "C" fn(Mem, sys::N_Vector) -> c_int,
    pub(crate) local_errors: unsafe extern "C" fn(Mem, sys::N_Vector) -> c_int,
    /// `None` for explicit methods, which solve no linear systems.
    pub(crate) linear: Option<LinearApi>,
    pub(crate) flag_name: FlagNamer,
    pub(crate) free: unsafe extern "C" fn(*mut Mem),
}

/// The linear-solver interface of an implicit package.
pub(crate) struct LinearApi {
    pub(crate) set_linear_solver: unsafe extern "C" fn(Mem, sys::SUNLinearSolver, sys::SUNMatrix) -> c_int,
    pub(crate) set_jac_fn: unsafe extern "C" fn(Mem, JacFn) -> c_int,
    pub(crate) flag_name: FlagNamer,
}

/// CVODE's linear multistep families.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Multistep {
    /// Backward differentiation formulas, orders 1–5: for stiff systems.
    Bdf,
    /// Adams–Moulton, orders 1–12: for smooth non-stiff systems.
    Adams,
}

/// The integration method, and with it the SUNDIALS package.
#[derive(Clone, Debug, PartialEq)]
pub enum OdeMethod {
    /// ARKODE ERKStep with the explicit table named in [`crate::ERK_TABLES`]; with
    /// `fixed_step`, every step has that size (no error control), except where a stop
    /// time cuts one short.
    Explicit { table: String, fixed_step: Option<f64> },
    /// ARKODE ARKStep, fully implicit, with the diagonally implicit table named in
    /// [`crate::DIRK_TABLES`], adaptive.
    Implicit {
        table: String,
        linear_solver: LinearSolverKind,
    },
    /// CVODE with variable order and step.
    Multistep {
        family: Multistep,
        linear_solver: LinearSolverKind,
    },
}

impl OdeMethod {
    /// Adaptive Dormand–Prince 5(4).
    pub fn dopri5() -> Self {
        OdeMethod::Explicit {
            table: "DORMAND_PRINCE_7_4_5".into(),
            fixed_step: None,
        }
    }

    /// Dormand–Prince 5 with every step of size `h`.
    pub fn dopri5_fixed(h: f64) -> Self {
        OdeMethod::Explicit {
            table: "DORMAND_PRINCE_7_4_5".into(),
            fixed_step: Some(h),
        }
    }

    /// The stiffly accurate, L-stable ESDIRK 4(3) of Kennedy and Carpenter.
    pub fn esdirk(linear_solver: LinearSolverKind) -> Self {
        OdeMethod::Implicit {
            table: "ESDIRK436L2SA_6_3_4".into(),
            linear_solver,
        }
    }
}

/// Integrator settings, applied once in [`OdeSolver::new`].
#[derive(Clone, Debug, PartialEq)]
pub struct OdeOptions {
    pub method: OdeMethod,
    /// Scalar relative tolerance.
    pub rtol: f64,
    /// Scalar absolute tolerance, used when `atol_per_component` is `None`.
    pub atol: f64,
    /// One absolute tolerance per state.
    pub atol_per_component: Option<Vec<f64>>,
    /// Internal steps allowed in one [`OdeSolver::step_to`] call.
    pub max_steps: usize,
    /// Upper bound on the step size; `None` leaves it unbounded.
    pub max_step: Option<f64>,
    /// First step size to try; `None` lets the solver estimate it.
    pub initial_step: Option<f64>,
}

impl Default for OdeOptions {
    fn default() -> Self {
        Self {
            method: OdeMethod::dopri5(),
            rtol: 1e-6,
            atol: 1e-8,
            atol_per_component: None,
            max_steps: 100_000,
            max_step: None,
            initial_step: None,
        }
    }
}

/// A SUNDIALS ODE integrator for one [`OdeSystem`]: [`OdeSolver::new`], then
/// [`OdeSolver::step_to`] each output time; after a root or stop time that changes the
/// state, [`OdeSolver::reinit`]. The same calls drive every [`OdeMethod`].
pub struct OdeSolver<S: OdeSystem> {
    backend: &'static Backend,
    ctx: sys::SUNContext,
    mem: Mem,
    y: sys::N_Vector,
    matrix: sys::SUNMatrix,
    linsol: sys::SUNLinearSolver,
    shared: *mut Shared<S>,
    n: usize,
    t: f64,
    /// The stop time the solver still holds (6.4 has no `*ClearStopTime`).
    stop_time: Option<f64>,
    /// Counters of the segments before the last `reinit`.
    finished: SolverStats,
    /// Counters of the current segment, read after each call.
    segment: SolverStats,
}

// SAFETY: all SUNDIALS memory is owned exclusively by the value and SUNDIALS keeps no
// thread-local state, so moving it to another thread is sound when the system may move.
unsafe impl<S: OdeSystem + Send> Send for OdeSolver<S> {}

impl<S: OdeSystem> OdeSolver<S> {
    /// Sets the chosen integrator up at `(t0, y0)`.
    pub fn new(system: S, t0: f64, y0: &[f64], options: &OdeOptions) -> Result<Self, SolverError> {
        let n = system.size();
        if n == 0 {
            return Err(SolverError::InvalidProblem("the system has no states".into()));
        }
        check_len("y0", y0, n)?;
        if let Some(atol) = &options.atol_per_component {
            check_len("atol_per_component", atol, n)?;
        }
        let sparsity = system.jacobian_sparsity().cloned();
        if let Some(sparsity) = &sparsity {
            check_sparsity(sparsity, n)?;
        }
        let root_count = system.root_count();
        let root_count_c = c_int::try_from(root_count)
            .map_err(|_| SolverError::InvalidProblem(format!("{root_count} root functions")))?;
        let n_c = index(n)?;
        let linear_solver = match &options.method {
            OdeMethod::Explicit { .. } => None,
            OdeMethod::Implicit { linear_solver, .. } | OdeMethod::Multistep { linear_solver, .. } => {
                Some(*linear_solver)
            }
        };
        let sparse = match (linear_solver, &sparsity) {
            (Some(LinearSolverKind::Klu), None) => {
                return Err(SolverError::InvalidProblem(
                    "KLU needs the system's Jacobian sparsity, and it has none".into(),
                ))
            }
            (Some(LinearSolverKind::Klu), Some(_)) => true,
            (Some(LinearSolverKind::Auto), Some(_)) => n > AUTO_DENSE_MAX,
            _ => false,
        };
        let sparsity = sparsity.unwrap_or(Sparsity {
            col_start: vec![0; n + 1],
            row_index: Vec::new(),
        });
        let has_jacobian = sparsity.nnz() > 0;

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
        let mut solver = OdeSolver {
            backend: &crate::erk::BACKEND,
            ctx: ptr::null_mut(),
            mem: ptr::null_mut(),
            y: ptr::null_mut(),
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
        // vectors have length `n`, and `shared` outlives the solver memory (see `Drop`).
        unsafe {
            let flag = sys::SUNContext_Create(ptr::null_mut(), &mut solver.ctx);
            if flag != 0 || solver.ctx.is_null() {
                return Err(SolverError::Allocation("a SUNContext"));
            }
            solver.y = non_null(sys::N_VNew_Serial(n_c, solver.ctx), "the y vector")?;
            solver.y_mut().copy_from_slice(y0);
            let rhs: Rhs = rhs_callback::<S>;
            let (backend, mem) = match &options.method {
                OdeMethod::Explicit { .. } => (&crate::erk::BACKEND, crate::erk::create(solver.ctx, solver.y, t0, rhs)),
                OdeMethod::Implicit { .. } => (
                    &crate::esdirk::BACKEND,
                    crate::esdirk::create(solver.ctx, solver.y, t0, rhs),
                ),
                OdeMethod::Multistep { family, .. } => (
                    &crate::cvode::BACKEND,
                    crate::cvode::create(solver.ctx, solver.y, t0, *family, rhs),
                ),
            };
            solver.backend = backend;
            solver.mem = non_null(mem, "the integrator memory")?;
            let b = solver.backend;
            let data = shared.cast::<c_void>();
            solver.check(
                "SetErrHandlerFn",
                (b.set_err_handler)(solver.mem, Some(error_handler::<S>), data),
            )?;
            match &options.atol_per_component {
                Some(atol) => {
                    let v = non_null(sys::N_VClone(solver.y), "the tolerance vector")?;
                    values_mut(v, n).copy_from_slice(atol);
                    // The solvers copy the vector.
                    let flag = (b.sv_tolerances)(solver.mem, options.rtol, v);
                    sys::N_VDestroy(v);
                    solver.check("SVtolerances", flag)?;
                }
                None => solver.check(
                    "SStolerances",
                    (b.ss_tolerances)(solver.mem, options.rtol, options.atol),
                )?,
            }
            match &options.method {
                OdeMethod::Explicit { table, fixed_step } => {
                    let id = crate::erk::table_id(table)?;
                    solver.check("ERKStepSetTableNum", crate::erk::set_table(solver.mem, id))?;
                    if let Some(h) = *fixed_step {
                        if !(h.is_finite() && h > 0.0) {
                            return Err(SolverError::InvalidProblem(format!("fixed step {h} is not positive")));
                        }
                        solver.check("ERKStepSetFixedStep", crate::erk::set_fixed_step(solver.mem, h))?;
                    }
                }
                OdeMethod::Implicit { table, .. } => {
                    let id = crate::esdirk::table_id(table)?;
                    solver.check("ARKStepSetTableNum", crate::esdirk::set_table(solver.mem, id))?;
                    let flag = crate::esdirk::refactor_every_step(solver.mem);
                    solver.check("ARKStepSetLSetupFrequency", flag)?;
                }
                OdeMethod::Multistep { .. } => {}
            }
            solver.check("SetUserData", (b.set_user_data)(solver.mem, data))?;
            let max_steps = c_long::try_from(options.max_steps).unwrap_or(c_long::MAX);
            solver.check("SetMaxNumSteps", (b.set_max_num_steps)(solver.mem, max_steps))?;
            if let Some(h) = options.max_step {
                solver.check("SetMaxStep", (b.set_max_step)(solver.mem, h))?;
            }
            if let Some(h) = options.initial_step {
                solver.check("SetInitStep", (b.set_init_step)(solver.mem, h))?;
            }
            if root_count > 0 {
                solver.check(
                    "RootInit",
                    (b.root_init)(solver.mem, root_count_c, Some(root_callback::<S>)),
                )?;
            }
            if let Some(linear) = &b.linear {
                if sparse {
                    // A zero-capacity matrix is not portable; one spare slot is harmless.
                    let capacity = index((*shared).sparsity.nnz().max(1))?;
                    let csc = sys::CSC_MAT as c_int;
                    solver.matrix = non_null(
                        sys::SUNSparseMatrix(n_c, n_c, capacity, csc, solver.ctx),
                        "the sparse matrix",
                    )?;
                    solver.linsol = non_null(
                        sys::SUNLinSol_KLU(solver.y, solver.matrix, solver.ctx),
                        "the KLU linear solver",
                    )?;
                } else {
                    solver.matrix = non_null(sys::SUNDenseMatrix(n_c, n_c, solver.ctx), "the dense matrix")?;
                    solver.linsol = non_null(
                        sys::SUNLinSol_Dense(solver.y, solver.matrix, solver.ctx),
                        "the dense linear solver",
                    )?;
                }
                let flag = (linear.set_linear_solver)(solver.mem, solver.linsol, solver.matrix);
                solver.check_with("SetLinearSolver", flag, linear.flag_name)?;
                // Without an analytic Jacobian the solver differences `f` (dense only).
                if has_jacobian {
                    let flag = (linear.set_jac_fn)(solver.mem, Some(jacobian_callback::<S>));
                    solver.check_with("SetJacFn", flag, linear.flag_name)?;
                }
            }
        }
        Ok(solver)
    }

    /// The system being integrated.
    pub fn system(&self) -> &S {
        &self.shared().system
    }

    /// The system, e.g. to change a discrete state; follow a change that makes the
    /// solution jump with [`OdeSolver::reinit`].
    pub fn system_mut(&mut self) -> &mut S {
        &mut self.shared_mut().system
    }

    /// The SUNDIALS package doing the work: `ERKStep`, `ARKStep` or `CVODE`.
    pub fn solver_name(&self) -> &'static str {
        self.backend.name
    }

    /// Time of the current solution.
    pub fn t(&self) -> f64 {
        self.t
    }

    /// The current solution `y(t)`.
    pub fn y(&self) -> &[f64] {
        // SAFETY: `y` is a live serial vector of length `n`, only written by the
        // solver during `&mut self` calls.
        unsafe { values(self.y, self.n) }
    }

    /// Makes the integrator stop exactly at `t_stop` (a time event, a sample instant)
    /// instead of stepping past it; reported once as [`StepOutcome::StopTime`].
    pub fn set_stop_time(&mut self, t_stop: f64) -> Result<(), SolverError> {
        self.shared_mut().begin_call();
        // SAFETY: `mem` is a live solver memory.
        let flag = unsafe { (self.backend.set_stop_time)(self.mem, t_stop) };
        self.check("SetStopTime", flag)?;
        self.stop_time = Some(t_stop);
        Ok(())
    }

    /// Removes a pending stop time.
    pub fn clear_stop_time(&mut self) {
        if self.stop_time.take().is_some() {
            // SUNDIALS 6.4 has no `*ClearStopTime`; a stop time at +inf never triggers
            // when integrating forward, the only direction the project integrates.
            // SAFETY: `mem` is a live solver memory.
            unsafe { (self.backend.set_stop_time)(self.mem, f64::INFINITY) };
        }
    }

    /// Integrates towards `tout`, stopping early at a root or at the stop time.
    pub fn step_to(&mut self, tout: f64) -> Result<StepOutcome, SolverError> {
        self.solve(tout, ARK_NORMAL)
    }

    /// Takes one internal step towards `tout`, ending early at a root or the stop
    /// time; [`StepOutcome::Reached`] carries the time reached, and
    /// [`OdeSolver::solution_at`] interpolates within the step.
    pub fn step_one(&mut self, tout: f64) -> Result<StepOutcome, SolverError> {
        self.solve(tout, ARK_ONE_STEP)
    }

    /// The solution at `t` within the last step, from the method's interpolant.
    pub fn solution_at(&mut self, t: f64, y: &mut [f64]) -> Result<(), SolverError> {
        check_len("y", y, self.n)?;
        self.shared_mut().begin_call();
        // SAFETY: the clone has the layout of `y` and is destroyed before return.
        let flag = unsafe {
            let v = non_null(sys::N_VClone(self.y), "an output vector")?;
            let flag = (self.backend.get_dky)(self.mem, t, 0, v);
            if flag >= 0 {
                y.copy_from_slice(values(v, self.n));
            }
            sys::N_VDestroy(v);
            flag
        };
        self.check("GetDky", flag)
    }

    fn solve(&mut self, tout: f64, mode: c_int) -> Result<StepOutcome, SolverError> {
        self.shared_mut().begin_call();
        let mut t = self.t;
        // SAFETY: `mem` and `y` are live and sized as the solver was set up.
        let flag = unsafe { (self.backend.evolve)(self.mem, tout, self.y, &mut t, mode) };
        self.t = t;
        // SAFETY: `mem` is a live solver memory.
        self.segment = unsafe { (self.backend.read_stats)(self.mem) };
        // The three packages share the values of these return flags.
        const TSTOP_RETURN: c_int = sys::CV_TSTOP_RETURN;
        const ROOT_RETURN: c_int = sys::CV_ROOT_RETURN;
        match flag {
            TSTOP_RETURN => {
                self.stop_time = None;
                Ok(StepOutcome::StopTime { t })
            }
            ROOT_RETURN => {
                let mut roots = vec![0 as c_int; self.shared().root_count];
                // SAFETY: the solver writes one entry per root function.
                let info = unsafe { (self.backend.root_info)(self.mem, roots.as_mut_ptr()) };
                self.check("GetRootInfo", info)?;
                Ok(StepOutcome::Root { t, roots })
            }
            // As IDA, SUNDIALS 6.4 may return success with the stop time still armed
            // when tout equals it: report the stop, and disarm it.
            _ if flag >= 0 && self.stop_time == Some(t) => {
                self.clear_stop_time();
                Ok(StepOutcome::StopTime { t })
            }
            _ if flag >= 0 => Ok(StepOutcome::Reached { t }),
            _ => Err(SolverError::Failed {
                solver: self.backend.name,
                t,
                code: flag,
                message: {
                    let name = self.backend.flag_name;
                    self.shared_mut().failure_message(flag, name)
                },
                worst_component: self.worst_local_error(),
                non_finite_residual: self.shared_mut().non_finite,
            }),
        }
    }

    /// Restarts the integration at `(t, y)` after a discrete change, keeping the method,
    /// linear solver, root functions, options and any pending stop time.
    pub fn reinit(&mut self, t: f64, y: &[f64]) -> Result<(), SolverError> {
        check_len("y", y, self.n)?;
        self.y_mut().copy_from_slice(y);
        self.shared_mut().begin_call();
        // SAFETY: `mem` and `y` are live and sized as the solver was set up.
        let flag = unsafe { (self.backend.reinit)(self.mem, rhs_callback::<S>, t, self.y) };
        self.check("ReInit", flag)?;
        self.t = t;
        self.finished.absorb(&self.segment);
        self.segment = SolverStats::default();
        if let Some(t_stop) = self.stop_time {
            // Not every package keeps the stop time through a reinitialization.
            self.set_stop_time(t_stop)?;
        }
        Ok(())
    }

    /// Counters since [`OdeSolver::new`], across reinitializations.
    pub fn stats(&self) -> SolverStats {
        let mut total = self.finished.clone();
        total.absorb(&self.segment);
        total
    }

    fn shared(&self) -> &Shared<S> {
        // SAFETY: `shared` comes from `Box::into_raw` and is freed only in `Drop`; the
        // solver touches it only inside `&mut self` calls.
        unsafe { &*self.shared }
    }

    fn shared_mut(&mut self) -> &mut Shared<S> {
        // SAFETY: as in `shared`, and `&mut self` excludes any other access.
        unsafe { &mut *self.shared }
    }

    fn y_mut(&mut self) -> &mut [f64] {
        // SAFETY: as in `y`, and `&mut self` excludes any other access.
        unsafe { values_mut(self.y, self.n) }
    }

    fn check(&mut self, function: &'static str, flag: c_int) -> Result<(), SolverError> {
        self.check_with(function, flag, self.backend.flag_name)
    }

    fn check_with(&mut self, function: &'static str, flag: c_int, name: FlagNamer) -> Result<(), SolverError> {
        if flag >= 0 {
            return Ok(());
        }
        Err(SolverError::Call {
            function,
            code: flag,
            message: self.shared_mut().failure_message(flag, name),
        })
    }

    /// The component maximizing `|ewt_i * ele_i|` after a failed step.
    fn worst_local_error(&self) -> Option<usize> {
        // SAFETY: the clones have the layout of `y`; both are destroyed before return.
        unsafe {
            let weights = sys::N_VClone(self.y);
            let errors = sys::N_VClone(self.y);
            let mut worst = None;
            if !weights.is_null()
                && !errors.is_null()
                && (self.backend.err_weights)(self.mem, weights) == 0
                && (self.backend.local_errors)(self.mem, errors) == 0
            {
                let w = values(weights, self.n);
                let e = values(errors, self.n);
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
}

impl<S: OdeSystem> Drop for OdeSolver<S> {
    fn drop(&mut self) {
        // SAFETY: each pointer is either null or owned by `self` and freed once, the
        // solver memory first so no callback can run afterwards, the context last.
        unsafe {
            if !self.mem.is_null() {
                (self.backend.free)(&mut self.mem);
            }
            if !self.linsol.is_null() {
                sys::SUNLinSolFree(self.linsol);
            }
            if !self.matrix.is_null() {
                sys::SUNMatDestroy(self.matrix);
            }
            if !self.y.is_null() {
                sys::N_VDestroy(self.y);
            }
            if !self.ctx.is_null() {
                sys::SUNContext_Free(&mut self.ctx);
            }
            drop(Box::from_raw(self.shared));
        }
    }
}

/// The rhs callback as the packages' constructors take it.
pub(crate) type Rhs = unsafe extern "C" fn(f64, sys::N_Vector, sys::N_Vector, *mut c_void) -> c_int;

unsafe extern "C" fn rhs_callback<S: OdeSystem>(
    t: f64,
    y: sys::N_Vector,
    ydot: sys::N_Vector,
    data: *mut c_void,
) -> c_int {
    guarded::<S>(data, "right-hand side", |shared| {
        let n = shared.n;
        let out = values_mut(ydot, n);
        shared.system.rhs(t, values(y, n), out);
        shared.note_non_finite(out)
    })
}

#[allow(clippy::too_many_arguments)]
unsafe extern "C" fn jacobian_callback<S: OdeSystem>(
    t: f64,
    y: sys::N_Vector,
    _fy: sys::N_Vector,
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
        system.jacobian(t, values(y, n), jac_values);
        if finite_flag(jac_values) != 0 {
            return 1;
        }
        fill_matrix(jac, *sparse, n, sparsity, jac_values);
        0
    })
}

unsafe extern "C" fn root_callback<S: OdeSystem>(t: f64, y: sys::N_Vector, gout: *mut f64, data: *mut c_void) -> c_int {
    guarded::<S>(data, "root function", |shared| {
        let n = shared.n;
        let out = slice::from_raw_parts_mut(gout, shared.root_count);
        shared.system.roots(t, values(y, n), out);
        0
    })
}
