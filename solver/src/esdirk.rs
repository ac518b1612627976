//! ARKODE's ARKStep as a fully implicit, adaptive diagonally implicit Runge–Kutta
//! integrator (ESDIRK for stiff systems), with a dense or KLU Newton solver. As for
//! ERKStep, the functions are declared here from `arkode_arkstep.h` of SUNDIALS 6.4.
#![allow(unsafe_code)]

use std::ffi::{c_char, c_int, c_long, c_void};

use sundials_sys as sys;

use crate::ffi::{self, counter};
use crate::ode::{Backend, ErrHandlerFn, JacFn, LinearApi, Mem, Rhs, RhsFn, RootFn};
use crate::{SolverError, SolverStats};

/// ARKODE's diagonally implicit tables, by their SUNDIALS names without the `ARKODE_`
/// prefix; a table's position plus 100 is its `ARKODE_DIRKTableID`. The `ESDIRK…L2SA`
/// ones are L-stable and stiffly accurate, the usual choice for stiff models.
pub const DIRK_TABLES: [&str; 23] = [
    "SDIRK_2_1_2",
    "BILLINGTON_3_3_2",
    "TRBDF2_3_3_2",
    "KVAERNO_4_2_3",
    "ARK324L2SA_DIRK_4_2_3",
    "CASH_5_2_4",
    "CASH_5_3_4",
    "SDIRK_5_3_4",
    "KVAERNO_5_3_4",
    "ARK436L2SA_DIRK_6_3_4",
    "KVAERNO_7_4_5",
    "ARK548L2SA_DIRK_8_4_5",
    "ARK437L2SA_DIRK_7_3_4",
    "ARK548L2SAb_DIRK_8_4_5",
    "ESDIRK324L2SA_4_2_3",
    "ESDIRK325L2SA_5_2_3",
    "ESDIRK32I5L2SA_5_2_3",
    "ESDIRK436L2SA_6_3_4",
    "ESDIRK43I6L2SA_6_3_4",
    "QESDIRK436L2SA_6_3_4",
    "ESDIRK437L2SA_7_3_4",
    "ESDIRK547L2SA_7_4_5",
    "ESDIRK547L2SA2_7_4_5",
];

/// `ARKODE_MIN_DIRK_NUM` and `ARKODE_ERK_NONE` of `arkode_butcher_*.h`.
const MIN_DIRK_NUM: c_int = 100;
const ERK_NONE: c_int = -1;
#[link(name = "sundials_arkode")]
extern "C" {
    fn ARKStepCreate(fe: RhsFn, fi: RhsFn, t0: f64, y0: sys::N_Vector, ctx: sys::SUNContext) -> Mem;
    fn ARKStepReInit(mem: Mem, fe: RhsFn, fi: RhsFn, t0: f64, y0: sys::N_Vector) -> c_int;
    fn ARKStepSStolerances(mem: Mem, rtol: f64, atol: f64) -> c_int;
    fn ARKStepSVtolerances(mem: Mem, rtol: f64, atol: sys::N_Vector) -> c_int;
    fn ARKStepSetUserData(mem: Mem, data: *mut c_void) -> c_int;
    fn ARKStepSetErrHandlerFn(mem: Mem, handler: ErrHandlerFn, data: *mut c_void) -> c_int;
    fn ARKStepSetTableNum(mem: Mem, itable: c_int, etable: c_int) -> c_int;
    fn ARKStepSetMaxNumSteps(mem: Mem, steps: c_long) -> c_int;
    fn ARKStepSetMaxStep(mem: Mem, h: f64) -> c_int;
    fn ARKStepSetInitStep(mem: Mem, h: f64) -> c_int;
    fn ARKStepSetStopTime(mem: Mem, t: f64) -> c_int;
    fn ARKStepRootInit(mem: Mem, count: c_int, g: RootFn) -> c_int;
    fn ARKStepSetLinearSolver(mem: Mem, ls: sys::SUNLinearSolver, a: sys::SUNMatrix) -> c_int;
    fn ARKStepSetJacFn(mem: Mem, jac: JacFn) -> c_int;
    fn ARKStepEvolve(mem: Mem, tout: f64, y: sys::N_Vector, t: *mut f64, task: c_int) -> c_int;
    fn ARKStepGetDky(mem: Mem, t: f64, k: c_int, dky: sys::N_Vector) -> c_int;
    fn ARKStepGetRootInfo(mem: Mem, roots: *mut c_int) -> c_int;
    fn ARKStepGetNumSteps(mem: Mem, value: *mut c_long) -> c_int;
    fn ARKStepGetNumRhsEvals(mem: Mem, fe: *mut c_long, fi: *mut c_long) -> c_int;
    fn ARKStepGetNumJacEvals(mem: Mem, value: *mut c_long) -> c_int;
    fn ARKStepGetNumLinSolvSetups(mem: Mem, value: *mut c_long) -> c_int;
    fn ARKStepGetNumErrTestFails(mem: Mem, value: *mut c_long) -> c_int;
    fn ARKStepGetNumNonlinSolvConvFails(mem: Mem, value: *mut c_long) -> c_int;
    fn ARKStepGetNumGEvals(mem: Mem, value: *mut c_long) -> c_int;
    fn ARKStepGetLastStep(mem: Mem, h: *mut f64) -> c_int;
    fn ARKStepGetErrWeights(mem: Mem, w: sys::N_Vector) -> c_int;
    fn ARKStepGetEstLocalErrors(mem: Mem, e: sys::N_Vector) -> c_int;
    fn ARKStepGetReturnFlagName(flag: c_long) -> *mut c_char;
    fn ARKStepGetLinReturnFlagName(flag: c_long) -> *mut c_char;
    fn ARKStepSetLSetupFrequency(mem: Mem, steps: c_int) -> c_int;
    fn ARKStepFree(mem: *mut Mem);
}

pub(crate) static BACKEND: Backend = Backend {
    name: "ARKStep",
    evolve,
    get_dky: ARKStepGetDky,
    reinit,
    read_stats,
    ss_tolerances: ARKStepSStolerances,
    sv_tolerances: ARKStepSVtolerances,
    set_user_data: ARKStepSetUserData,
    set_err_handler: ARKStepSetErrHandlerFn,
    set_max_num_steps: ARKStepSetMaxNumSteps,
    set_max_step: ARKStepSetMaxStep,
    set_init_step: ARKStepSetInitStep,
    set_stop_time: ARKStepSetStopTime,
    root_init: ARKStepRootInit,
    root_info: ARKStepGetRootInfo,
    err_weights: ARKStepGetErrWeights,
    local_errors: ARKStepGetEstLocalErrors,
    linear: Some(LinearApi {
        set_linear_solver: ARKStepSetLinearSolver,
        set_jac_fn: ARKStepSetJacFn,
        flag_name: ARKStepGetLinReturnFlagName,
    }),
    flag_name: ARKStepGetReturnFlagName,
    free: ARKStepFree,
};

/// # Safety
/// `ctx` and `y0` must be live; the caller owns the returned memory (null on failure).
pub(crate) unsafe fn create(ctx: sys::SUNContext, y0: sys::N_Vector, t0: f64, rhs: Rhs) -> Mem {
    // The whole right-hand side is the implicit part.
    ARKStepCreate(None, Some(rhs), t0, y0, ctx)
}

/// The `ARKODE_DIRKTableID` of a table in [`DIRK_TABLES`].
pub(crate) fn table_id(name: &str) -> Result<c_int, SolverError> {
    ffi::table_id("implicit Runge-Kutta", &DIRK_TABLES, MIN_DIRK_NUM, name)
}

/// # Safety
/// `mem` must be a live ARKStep memory.
pub(crate) unsafe fn set_table(mem: Mem, id: c_int) -> c_int {
    ARKStepSetTableNum(mem, id, ERK_NONE)
}

/// Re-forms the Newton matrix `I - gamma J` every step (the Jacobian itself is still
/// reused). With ARKODE's default reuse across steps, a matrix with a stale `gamma`
/// let ESDIRK errors of 1e4 times the tolerance through on an undamped oscillator
/// (2e-4 at rtol 1e-9; 1e-8 when re-formed each step), while CVODE was unaffected.
///
/// # Safety
/// `mem` must be a live ARKStep memory.
pub(crate) unsafe fn refactor_every_step(mem: Mem) -> c_int {
    ARKStepSetLSetupFrequency(mem, 1)
}

unsafe fn evolve(mem: Mem, tout: f64, y: sys::N_Vector, t: *mut f64, mode: c_int) -> c_int {
    ARKStepEvolve(mem, tout, y, t, mode)
}

unsafe fn reinit(mem: Mem, rhs: Rhs, t: f64, y: sys::N_Vector) -> c_int {
    ARKStepReInit(mem, None, Some(rhs), t, y)
}

unsafe fn read_stats(mem: Mem) -> SolverStats {
    let mut last_step = 0.0;
    ARKStepGetLastStep(mem, &mut last_step);
    let (mut explicit, mut implicit): (c_long, c_long) = (0, 0);
    ARKStepGetNumRhsEvals(mem, &mut explicit, &mut implicit);
    SolverStats {
        steps: counter(mem, ARKStepGetNumSteps),
        residual_evals: u64::try_from(explicit + implicit).unwrap_or(0),
        jacobian_evals: counter(mem, ARKStepGetNumJacEvals),
        linear_setups: counter(mem, ARKStepGetNumLinSolvSetups),
        error_test_failures: counter(mem, ARKStepGetNumErrTestFails),
        nonlinear_conv_failures: counter(mem, ARKStepGetNumNonlinSolvConvFails),
        root_evals: counter(mem, ARKStepGetNumGEvals),
        last_step,
    }
}
