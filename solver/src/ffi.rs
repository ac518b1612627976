//! What the SUNDIALS wrappers share: the callback context, panic and message capture,
//! flag names, argument checks and the Jacobian copy into SUNDIALS matrices.
#![allow(unsafe_code)]

use std::ffi::{c_char, c_int, c_long, c_void, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::slice;

use sundials_sys as sys;

use crate::{SolverError, Sparsity};

/// Largest system that [`crate::LinearSolverKind::Auto`] factors densely: below this a dense
/// LU beats KLU's symbolic analysis and indirection.
pub(crate) const AUTO_DENSE_MAX: usize = 40;

/// Cap on the solver messages kept for one call, so a flood of warnings cannot grow the
/// buffer without bound.
const MAX_MESSAGE_BYTES: usize = 4096;

extern "C" {
    /// The `Get*ReturnFlagName` functions return a `malloc`ed string that the caller frees.
    fn free(ptr: *mut c_void);
}

/// What the C callbacks reach through `user_data` and `eh_data`. It lives in its own
/// heap allocation (owned by the integrator as a raw pointer) so its address is stable.
pub(crate) struct Shared<S> {
    pub(crate) system: S,
    pub(crate) n: usize,
    pub(crate) root_count: usize,
    /// The validated pattern, copied so a misbehaving system cannot make the sparse
    /// matrix index out of bounds.
    pub(crate) sparsity: Sparsity,
    pub(crate) sparse: bool,
    /// Jacobian values in sparsity order, before they are put into the matrix.
    pub(crate) jac_values: Vec<f64>,
    /// The solver's error and warning messages for the current call.
    pub(crate) messages: String,
    /// A panic caught inside a callback during the current call.
    pub(crate) panic: Option<String>,
    /// The first residual (right-hand side) component that was not finite during the
    /// current call, so a failure can name its equation: later evaluations of the
    /// same call read values the first NaN has already spread into.
    pub(crate) non_finite: Option<usize>,
}

impl<S> Shared<S> {
    /// Forgets the messages of the previous call, so an error carries only its own.
    pub(crate) fn begin_call(&mut self) {
        self.messages.clear();
        self.panic = None;
        self.non_finite = None;
    }

    /// 0 when every value is finite, else 1 (a recoverable error for SUNDIALS),
    /// remembering the first component that was not.
    pub(crate) fn note_non_finite(&mut self, values: &[f64]) -> c_int {
        let bad = values.iter().position(|v| !v.is_finite());
        if self.non_finite.is_none() {
            self.non_finite = bad;
        }
        c_int::from(bad.is_some())
    }

    /// The flag name, the solver's messages and any callback panic, for an error.
    pub(crate) fn failure_message(&mut self, flag: c_int, name: FlagNamer) -> String {
        let mut message = flag_name(flag, name);
        if !self.messages.is_empty() {
            message.push_str(": ");
            message.push_str(&self.messages);
        }
        if let Some(panic) = self.panic.take() {
            message.push_str("; ");
            message.push_str(&panic);
        }
        self.messages.clear();
        message
    }
}

/// `IDAGetReturnFlagName` or `IDAGetLinReturnFlagName` (IDALS flags differ).
pub(crate) type FlagNamer = unsafe extern "C" fn(c_long) -> *mut c_char;

/// SUNDIALS's name for a return flag, e.g. `IDA_CONV_FAIL`.
pub(crate) fn flag_name(flag: c_int, name: FlagNamer) -> String {
    // SAFETY: the namer returns a malloc'ed NUL-terminated string (or null).
    unsafe {
        let raw = name(c_long::from(flag));
        if raw.is_null() {
            return format!("flag {flag}");
        }
        let text = CStr::from_ptr(raw).to_string_lossy().into_owned();
        free(raw.cast());
        text
    }
}

pub(crate) fn check_len(what: &str, values: &[f64], n: usize) -> Result<(), SolverError> {
    if values.len() == n {
        Ok(())
    } else {
        Err(SolverError::InvalidProblem(format!(
            "{what} has {} entries for {n} unknowns",
            values.len()
        )))
    }
}

/// A CSC pattern for an `n x n` matrix: `n + 1` monotone column starts from 0 to
/// `nnz`, and strictly ascending in-range rows in each column.
pub(crate) fn check_sparsity(sparsity: &Sparsity, n: usize) -> Result<(), SolverError> {
    let bad = |why: String| Err(SolverError::InvalidProblem(format!("Jacobian sparsity: {why}")));
    let starts = &sparsity.col_start;
    if starts.len() != n + 1 {
        return bad(format!("{} column starts for {n} columns", starts.len()));
    }
    if starts[0] != 0 || starts[n] != sparsity.nnz() {
        return bad(format!(
            "column starts run from {} to {}, expected 0 to {}",
            starts[0],
            starts[n],
            sparsity.nnz()
        ));
    }
    for (col, bounds) in starts.windows(2).enumerate() {
        if bounds[0] > bounds[1] {
            return bad(format!("column {col} starts after column {}", col + 1));
        }
        let rows = &sparsity.row_index[bounds[0]..bounds[1]];
        if rows.iter().any(|&row| row >= n) {
            return bad(format!("column {col} has a row index out of range"));
        }
        if rows.windows(2).any(|pair| pair[0] >= pair[1]) {
            return bad(format!("rows of column {col} are not strictly ascending"));
        }
    }
    Ok(())
}

/// The SUNDIALS id of the Butcher table `name` in `tables` (ids run from `first_id`
/// in list order), or an error listing the known names.
pub(crate) fn table_id(kind: &str, tables: &[&str], first_id: c_int, name: &str) -> Result<c_int, SolverError> {
    let position = tables.iter().position(|&known| known == name).ok_or_else(|| {
        SolverError::InvalidProblem(format!("unknown {kind} table `{name}`; known: {}", tables.join(", ")))
    })?;
    // The lists are short, so the position fits.
    Ok(first_id + position as c_int)
}

/// Converts a size to SUNDIALS's index type.
pub(crate) fn index(size: usize) -> Result<sys::sunindextype, SolverError> {
    sys::sunindextype::try_from(size).map_err(|_| SolverError::InvalidProblem(format!("size {size} is too large")))
}

pub(crate) fn non_null<T>(pointer: *mut T, what: &'static str) -> Result<*mut T, SolverError> {
    if pointer.is_null() {
        Err(SolverError::Allocation(what))
    } else {
        Ok(pointer)
    }
}

/// Reads one `long` counter of a solver memory; 0 if the getter fails.
pub(crate) fn counter(mem: *mut c_void, getter: unsafe extern "C" fn(*mut c_void, *mut c_long) -> c_int) -> u64 {
    let mut value: c_long = 0;
    // SAFETY: `mem` is a live solver memory and `value` a valid out-pointer.
    unsafe { getter(mem, &mut value) };
    u64::try_from(value).unwrap_or(0)
}

/// Index of the entry with the largest magnitude, a non-finite one counting as
/// largest; `None` when all are zero.
pub(crate) fn argmax_abs(values: impl Iterator<Item = f64>) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (i, v) in values.enumerate() {
        let magnitude = if v.is_finite() { v.abs() } else { f64::INFINITY };
        if magnitude > best.map_or(0.0, |(_, m)| m) {
            best = Some((i, magnitude));
        }
    }
    best.map(|(i, _)| i)
}

/// Runs a callback body, turning a panic into the solver's unrecoverable error (-1) and
/// keeping its message for the error the solver will then return.
///
/// # Safety
/// `data` must be the `Shared<S>` pointer registered with the solver.
pub(crate) unsafe fn guarded<S>(data: *mut c_void, what: &str, body: impl FnOnce(&mut Shared<S>) -> c_int) -> c_int {
    let shared = &mut *data.cast::<Shared<S>>();
    match catch_unwind(AssertUnwindSafe(|| body(&mut *shared))) {
        Ok(flag) => flag,
        Err(payload) => {
            let text = payload
                .downcast_ref::<&str>()
                .map(|s| (*s).to_owned())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".to_owned());
            shared.panic.get_or_insert(format!("{what} panicked: {text}"));
            -1
        }
    }
}

/// The first `n` values of a serial vector.
///
/// # Safety
/// `v` must be a live serial vector of length at least `n`, not otherwise borrowed.
pub(crate) unsafe fn values<'a>(v: sys::N_Vector, n: usize) -> &'a [f64] {
    slice::from_raw_parts(sys::N_VGetArrayPointer(v), n)
}

/// # Safety
/// As for [`values`], and no other reference to the vector may be live.
pub(crate) unsafe fn values_mut<'a>(v: sys::N_Vector, n: usize) -> &'a mut [f64] {
    slice::from_raw_parts_mut(sys::N_VGetArrayPointer(v), n)
}

/// 0 if every value is finite, else 1 (a recoverable error: the solver retries with a
/// smaller step).
pub(crate) fn finite_flag(values: &[f64]) -> c_int {
    c_int::from(!values.iter().all(|v| v.is_finite()))
}

/// Copies Jacobian values in sparsity order into a SUNDIALS matrix: a CSC sparse one
/// (pattern included, since the solvers zero it before each evaluation) or a dense one.
///
/// # Safety
/// `jac` must be a live `n x n` matrix of the kind `sparse` says, with capacity for
/// `sparsity.nnz()` entries when sparse.
pub(crate) unsafe fn fill_matrix(jac: sys::SUNMatrix, sparse: bool, n: usize, sparsity: &Sparsity, jac_values: &[f64]) {
    let nnz = sparsity.nnz();
    if sparse {
        let starts = slice::from_raw_parts_mut(sys::SUNSparseMatrix_IndexPointers(jac), n + 1);
        let rows = slice::from_raw_parts_mut(sys::SUNSparseMatrix_IndexValues(jac), nnz);
        let data = slice::from_raw_parts_mut(sys::SUNSparseMatrix_Data(jac), nnz);
        for (dst, &src) in starts.iter_mut().zip(&sparsity.col_start) {
            *dst = src as sys::sunindextype;
        }
        for (dst, &src) in rows.iter_mut().zip(&sparsity.row_index) {
            *dst = src as sys::sunindextype;
        }
        data.copy_from_slice(jac_values);
    } else {
        let dense = slice::from_raw_parts_mut(sys::SUNDenseMatrix_Data(jac), n * n);
        dense.fill(0.0);
        for (col, bounds) in sparsity.col_start.windows(2).enumerate() {
            for k in bounds[0]..bounds[1] {
                dense[col * n + sparsity.row_index[k]] = jac_values[k];
            }
        }
    }
}

/// Collects the solver's messages instead of letting it print them to stderr.
pub(crate) unsafe extern "C" fn error_handler<S>(
    _code: c_int,
    _module: *const c_char,
    function: *const c_char,
    message: *mut c_char,
    data: *mut c_void,
) {
    guarded::<S>(data, "error handler", |shared| {
        let text = |p: *const c_char| {
            if p.is_null() {
                String::new()
            } else {
                CStr::from_ptr(p).to_string_lossy().into_owned()
            }
        };
        let buffer = &mut shared.messages;
        if buffer.len() < MAX_MESSAGE_BYTES {
            if !buffer.is_empty() {
                buffer.push_str("; ");
            }
            buffer.push_str(&text(function));
            buffer.push_str(": ");
            buffer.push_str(text(message).trim());
        }
        0
    });
}
