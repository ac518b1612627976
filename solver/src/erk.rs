//! ARKODE's ERKStep (explicit Runge–Kutta), adaptive or fixed step. `sundials-sys`
//! links ARKODE but generates no bindings for it, so the functions used are declared
//! here from `arkode_erkstep.h` of SUNDIALS 6.4.
#![allow(unsafe_code)]

use std::ffi::{c_char, c_int, c_long, c_void};

use sundials_sys as sys;

use crate::ffi::{self, counter};
use crate::ode::{Backend, ErrHandlerFn, Mem, Rhs, RhsFn, RootFn};
use crate::{SolverError, SolverStats};

/// ARKODE's explicit tables, by their SUNDIALS names without the `ARKODE_` prefix;
/// a table's position is its `ARKODE_ERKTableID`. The name ends in stages, embedding
/// order and order: `DORMAND_PRINCE_7_4_5` is Dormand–Prince 5(4) with 7 stages.
/// `KNOTH_WOLKE_3_3` has no embedding and runs only with a fixed step; the embedded
/// estimates of `SAYFY_ABURUB_6_3_4` and `ARK324L2SA_ERK_4_2_3` undershoot on linear
/// problems (measured on an undamped oscillator: global errors of 1e5 and 4e3 times
/// rtol, against under 1e3 for the others), so they are poor adaptive choices.
pub const ERK_TABLES: [&str; 15] = [
    "HEUN_EULER_2_1_2",
    "BOGACKI_SHAMPINE_4_2_3",
    "ARK324L2SA_ERK_4_2_3",
    "ZONNEVELD_5_3_4",
    "ARK436L2SA_ERK_6_3_4",
    "SAYFY_ABURUB_6_3_4",
    "CASH_KARP_6_4_5",
    "FEHLBERG_6_4_5",
    "DORMAND_PRINCE_7_4_5",
    "ARK548L2SA_ERK_8_4_5",
    "VERNER_8_5_6",
    "FEHLBERG_13_7_8",
    "KNOTH_WOLKE_3_3",
    "ARK437L2SA_ERK_7_3_4",
    "ARK548L2SAb_ERK_8_4_5",
];

#[link(name = "sundials_arkode")]
extern "C" {
    fn ERKStepCreate(f: RhsFn, t0: f64, y0: sys::N_Vector, ctx: sys::SUNContext) -> Mem;
    fn ERKStepReInit(mem: Mem, f: RhsFn, t0: f64, y0: sys::N_Vector) -> c_int;
    fn ERKStepSStolerances(mem: Mem, rtol: f64, atol: f64) -> c_int;
    fn ERKStepSVtolerances(mem: Mem, rtol: f64, atol: sys::N_Vector) -> c_int;
    fn ERKStepSetUserData(mem: Mem, data: *mut c_void) -> c_int;
    fn ERKStepSetErrHandlerFn(mem: Mem, handler: ErrHandlerFn, data: *mut c_void) -> c_int;
    fn ERKStepSetTableNum(mem: Mem, table: c_int) -> c_int;
    fn ERKStepSetFixedStep(mem: Mem, h: f64) -> c_int;
    fn ERKStepSetMaxNumSteps(mem: Mem, steps: c_long) -> c_int;
    fn ERKStepSetMaxStep(mem: Mem, h: f64) -> c_int;
    fn ERKStepSetInitStep(mem: Mem, h: f64) -> c_int;
    fn ERKStepSetStopTime(mem: Mem, t: f64) -> c_int;
    fn ERKStepRootInit(mem: Mem, count: c_int, g: RootFn) -> c_int;
    fn ERKStepEvolve(mem: Mem, tout: f64, y: sys::N_Vector, t: *mut f64, task: c_int) -> c_int;
    fn ERKStepGetDky(mem: Mem, t: f64, k: c_int, dky: sys::N_Vector) -> c_int;
    fn ERKStepGetRootInfo(mem: Mem, roots: *mut c_int) -> c_int;
    fn ERKStepGetNumSteps(mem: Mem, value: *mut c_long) -> c_int;
    fn ERKStepGetNumRhsEvals(mem: Mem, value: *mut c_long) -> c_int;
    fn ERKStepGetNumErrTestFails(mem: Mem, value: *mut c_long) -> c_int;
    fn ERKStepGetNumGEvals(mem: Mem, value: *mut c_long) -> c_int;
    fn ERKStepGetLastStep(mem: Mem, h: *mut f64) -> c_int;
    fn ERKStepGetErrWeights(mem: Mem, w: sys::N_Vector) -> c_int;
    fn ERKStepGetEstLocalErrors(mem: Mem, e: sys::N_Vector) -> c_int;
    fn ERKStepGetReturnFlagName(flag: c_long) -> *mut c_char;
    fn ERKStepFree(mem: *mut Mem);
}

pub(crate) static BACKEND: Backend = Backend {
    name: "ERKStep",
    evolve,
    get_dky: ERKStepGetDky,
    reinit,
    read_stats,
    ss_tolerances: ERKStepSStolerances,
    sv_tolerances: ERKStepSVtolerances,
    set_user_data: ERKStepSetUserData,
    set_err_handler: ERKStepSetErrHandlerFn,
    set_max_num_steps: ERKStepSetMaxNumSteps,
    set_max_step: ERKStepSetMaxStep,
    set_init_step: ERKStepSetInitStep,
    set_stop_time: ERKStepSetStopTime,
    root_init: ERKStepRootInit,
    root_info: ERKStepGetRootInfo,
    err_weights: ERKStepGetErrWeights,
    local_errors: ERKStepGetEstLocalErrors,
    linear: None,
    flag_name: ERKStepGetReturnFlagName,
    free: ERKStepFree,
};

/// # Safety
/// `ctx` and `y0` must be live; the caller owns the returned memory (null on failure).
pub(crate) unsafe fn create(ctx: sys::SUNContext, y0: sys::N_Vector, t0: f64, rhs: Rhs) -> Mem {
    ERKStepCreate(Some(rhs), t0, y0, ctx)
}

/// The `ARKODE_ERKTableID` of a table in [`ERK_TABLES`].
pub(crate) fn table_id(name: &str) -> Result<c_int, SolverError> {
    ffi::table_id("explicit Runge-Kutta", &ERK_TABLES, 0, name)
}

/// # Safety
/// `mem` must be a live ERKStep memory.
pub(crate) unsafe fn set_table(mem: Mem, id: c_int) -> c_int {
    ERKStepSetTableNum(mem, id)
}

/// # Safety
/// `mem` must be a live ERKStep memory.
pub(crate) unsafe fn set_fixed_step(mem: Mem, h: f64) -> c_int {
    ERKStepSetFixedStep(mem, h)
}

unsafe fn evolve(mem: Mem, tout: f64, y: sys::N_Vector, t: *mut f64, mode: c_int) -> c_int {
    ERKStepEvolve(mem, tout, y, t, mode)
}

unsafe fn reinit(mem: Mem, rhs: Rhs, t: f64, y: sys::N_Vector) -> c_int {
    ERKStepReInit(mem, Some(rhs), t, y)
}

unsafe fn read_stats(mem: Mem) -> SolverStats {
    let mut last_step = 0.0;
    ERKStepGetLastStep(mem, &mut last_step);
    SolverStats {
        steps: counter(mem, ERKStepGetNumSteps),
        residual_evals: counter(mem, ERKStepGetNumRhsEvals),
        error_test_failures: counter(mem, ERKStepGetNumErrTestFails),
        root_evals: counter(mem, ERKStepGetNumGEvals),
        last_step,
        ..SolverStats::default()
    }
}
