//! CVODE: variable-order, variable-step BDF or Adams with a dense or KLU Newton solver.
#![allow(unsafe_code)]

use std::ffi::c_int;

use sundials_sys as sys;

use crate::ffi::counter;
use crate::ode::{Backend, LinearApi, Mem, Rhs};
use crate::{Multistep, SolverStats};

pub(crate) static BACKEND: Backend = Backend {
    name: "CVODE",
    evolve,
    get_dky: sys::CVodeGetDky,
    reinit,
    read_stats,
    ss_tolerances: sys::CVodeSStolerances,
    sv_tolerances: sys::CVodeSVtolerances,
    set_user_data: sys::CVodeSetUserData,
    set_err_handler: sys::CVodeSetErrHandlerFn,
    set_max_num_steps: sys::CVodeSetMaxNumSteps,
    set_max_step: sys::CVodeSetMaxStep,
    set_init_step: sys::CVodeSetInitStep,
    set_stop_time: sys::CVodeSetStopTime,
    root_init: sys::CVodeRootInit,
    root_info: sys::CVodeGetRootInfo,
    err_weights: sys::CVodeGetErrWeights,
    local_errors: sys::CVodeGetEstLocalErrors,
    linear: Some(LinearApi {
        set_linear_solver: sys::CVodeSetLinearSolver,
        set_jac_fn: sys::CVodeSetJacFn,
        flag_name: sys::CVodeGetLinReturnFlagName,
    }),
    flag_name: sys::CVodeGetReturnFlagName,
    free: sys::CVodeFree,
};

/// # Safety
/// `ctx` and `y0` must be live; the caller owns the returned memory (null on failure).
pub(crate) unsafe fn create(ctx: sys::SUNContext, y0: sys::N_Vector, t0: f64, family: Multistep, rhs: Rhs) -> Mem {
    let lmm = match family {
        Multistep::Bdf => sys::CV_BDF,
        Multistep::Adams => sys::CV_ADAMS,
    };
    let mem = sys::CVodeCreate(lmm, ctx);
    if !mem.is_null() && sys::CVodeInit(mem, Some(rhs), t0, y0) < 0 {
        let mut mem = mem;
        sys::CVodeFree(&mut mem);
        return std::ptr::null_mut();
    }
    mem
}

unsafe fn evolve(mem: Mem, tout: f64, y: sys::N_Vector, t: *mut f64, mode: c_int) -> c_int {
    sys::CVode(mem, tout, y, t, mode)
}

unsafe fn reinit(mem: Mem, _rhs: Rhs, t: f64, y: sys::N_Vector) -> c_int {
    // CVODE keeps the rhs given to `CVodeInit`.
    sys::CVodeReInit(mem, t, y)
}

unsafe fn read_stats(mem: Mem) -> SolverStats {
    let mut last_step = 0.0;
    sys::CVodeGetLastStep(mem, &mut last_step);
    SolverStats {
        steps: counter(mem, sys::CVodeGetNumSteps),
        residual_evals: counter(mem, sys::CVodeGetNumRhsEvals),
        jacobian_evals: counter(mem, sys::CVodeGetNumJacEvals),
        linear_setups: counter(mem, sys::CVodeGetNumLinSolvSetups),
        error_test_failures: counter(mem, sys::CVodeGetNumErrTestFails),
        nonlinear_conv_failures: counter(mem, sys::CVodeGetNumNonlinSolvConvFails),
        root_evals: counter(mem, sys::CVodeGetNumGEvals),
        last_step,
    }
}
