//! The FMI 2.0 C API, Co-Simulation and Model Exchange. Every function checks
//! its pointers, catches a panic (none may unwind into the importer), hands the
//! call to the [`Instance`], and reports a failure through the importer's logger
//! with `fmi2Error`.

use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

use crate::instance::{Instance, Phase};

type Status = c_int;
const OK: Status = 0;
const DISCARD: Status = 2;
const ERROR: Status = 3;
const FATAL: Status = 4;
const MODEL_EXCHANGE: c_int = 0;
const CO_SIMULATION: c_int = 1;
/// `fmi2StatusKind`'s `fmi2LastSuccessfulTime`.
const LAST_SUCCESSFUL_TIME: c_int = 2;

type Logger = unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char, ...);

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub struct Callbacks {
    logger: Option<Logger>,
    allocate_memory: *const c_void,
    free_memory: *const c_void,
    step_finished: *const c_void,
    environment: *mut c_void,
}

/// What a component pointer points to.
struct Component {
    instance: Instance,
    name: CString,
    logger: Option<Logger>,
    environment: *mut c_void,
}

impl Component {
    fn log(&self, status: Status, message: &str) {
        log(self.logger, self.environment, &self.name, status, message);
    }
}

/// Sends `message` to the importer's logger, if it gave one.
fn log(logger: Option<Logger>, environment: *mut c_void, name: &CStr, status: Status, message: &str) {
    let Some(logger) = logger else { return };
    let text = CString::new(message.replace('\0', " ")).unwrap_or_default();
    let category = if status >= ERROR { c"logStatusError" } else { c"logAll" };
    // SAFETY: the logger is the importer's, called with its environment and
    // NUL-terminated strings that live for the call; `%s` keeps the message
    // from being read as a format.
    unsafe {
        logger(
            environment,
            name.as_ptr(),
            status,
            category.as_ptr(),
            c"%s".as_ptr(),
            text.as_ptr(),
        )
    };
}

/// Runs `f` on the component, logging its error; a null component or a panic is
/// `fmi2Fatal`.
fn call(c: *mut c_void, f: impl FnOnce(&mut Component) -> Result<Status, String>) -> Status {
    if c.is_null() {
        return FATAL;
    }
    // SAFETY: a non-null component is one `fmi2Instantiate` returned and
    // `fmi2FreeInstance` has not freed; FMI calls an instance from one thread
    // at a time.
    let component = unsafe { &mut *(c as *mut Component) };
    match catch_unwind(AssertUnwindSafe(|| f(component))) {
        Ok(Ok(status)) => status,
        Ok(Err(message)) => {
            component.log(ERROR, &message);
            ERROR
        }
        Err(_) => {
            component.log(FATAL, "internal error (a panic in the FMU runtime)");
            FATAL
        }
    }
}

/// A C string argument, or `None` for a null pointer.
fn text(s: *const c_char) -> Option<String> {
    // SAFETY: FMI passes NUL-terminated strings or null.
    (!s.is_null()).then(|| unsafe { CStr::from_ptr(s) }.to_string_lossy().into_owned())
}

/// The directory of a `file:` URI (`file:///a/b%20c`, `file:/a`, `file://localhost/a`).
fn resource_dir(uri: &str) -> Result<PathBuf, String> {
    let rest = uri
        .strip_prefix("file://localhost")
        .or_else(|| uri.strip_prefix("file://"))
        .or_else(|| uri.strip_prefix("file:"))
        .ok_or_else(|| format!("the resource location `{uri}` is not a file: URI"))?;
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut k = 0;
    while k < bytes.len() {
        let hex = || {
            std::str::from_utf8(bytes.get(k + 1..k + 3)?)
                .ok()
                .and_then(|h| u8::from_str_radix(h, 16).ok())
        };
        match (bytes[k], hex()) {
            (b'%', Some(b)) => {
                out.push(b);
                k += 3;
            }
            (b, _) => {
                out.push(b);
                k += 1;
            }
        }
    }
    Ok(PathBuf::from(String::from_utf8_lossy(&out).into_owned()))
}

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2Instantiate(
    name: *const c_char,
    kind: c_int,
    guid: *const c_char,
    resources: *const c_char,
    callbacks: *const Callbacks,
    _visible: c_int,
    _logging: c_int,
) -> *mut c_void {
    let (logger, environment) = if callbacks.is_null() {
        (None, std::ptr::null_mut())
    } else {
        // SAFETY: a non-null pointer to the importer's callback structure.
        let cb = unsafe { &*callbacks };
        (cb.logger, cb.environment)
    };
    let name = CString::new(text(name).unwrap_or_default().replace('\0', " ")).unwrap_or_default();
    let instance = catch_unwind(|| -> Result<Instance, String> {
        if kind != CO_SIMULATION && kind != MODEL_EXCHANGE {
            return Err(format!("unknown FMU type {kind}"));
        }
        let guid = text(guid).unwrap_or_default();
        let dir = resource_dir(&text(resources).ok_or("no resource location given")?)?;
        Instance::new(&dir, &guid, kind == MODEL_EXCHANGE)
    });
    let instance = match instance {
        Ok(Ok(instance)) => instance,
        Ok(Err(message)) => {
            log(logger, environment, &name, ERROR, &message);
            return std::ptr::null_mut();
        }
        Err(_) => {
            log(
                logger,
                environment,
                &name,
                FATAL,
                "internal error (a panic in the FMU runtime)",
            );
            return std::ptr::null_mut();
        }
    };
    let component = Component {
        instance,
        name,
        logger,
        environment,
    };
    Box::into_raw(Box::new(component)) as *mut c_void
}

#[no_mangle]
pub extern "C" fn fmi2FreeInstance(c: *mut c_void) {
    if !c.is_null() {
        // SAFETY: the pointer came from `Box::into_raw` in `fmi2Instantiate`.
        drop(unsafe { Box::from_raw(c as *mut Component) });
    }
}

#[no_mangle]
pub extern "C" fn fmi2SetDebugLogging(
    c: *mut c_void,
    _on: c_int,
    _n: usize,
    _categories: *const *const c_char,
) -> Status {
    call(c, |_| Ok(OK))
}

#[no_mangle]
pub extern "C" fn fmi2SetupExperiment(
    c: *mut c_void,
    tolerance_defined: c_int,
    tolerance: f64,
    start: f64,
    stop_defined: c_int,
    stop: f64,
) -> Status {
    call(c, |comp| {
        let tolerance = (tolerance_defined != 0).then_some(tolerance);
        comp.instance
            .setup(tolerance, start, (stop_defined != 0).then_some(stop));
        Ok(OK)
    })
}

#[no_mangle]
pub extern "C" fn fmi2EnterInitializationMode(c: *mut c_void) -> Status {
    call(c, |comp| {
        comp.instance.phase = Phase::Initializing;
        Ok(OK)
    })
}

#[no_mangle]
pub extern "C" fn fmi2ExitInitializationMode(c: *mut c_void) -> Status {
    call(c, |comp| comp.instance.exit_initialization().map(|()| OK))
}

#[no_mangle]
pub extern "C" fn fmi2Terminate(c: *mut c_void) -> Status {
    call(c, |comp| {
        comp.instance.phase = Phase::Terminated;
        Ok(OK)
    })
}

#[no_mangle]
pub extern "C" fn fmi2Reset(c: *mut c_void) -> Status {
    call(c, |comp| {
        comp.instance.reset();
        Ok(OK)
    })
}

/// The value references and values of a get or set call.
fn slices<'a, T>(vr: *const u32, n: usize, values: *const T) -> Result<(&'a [u32], *const T), String> {
    if n == 0 {
        return Ok((&[], values));
    }
    if vr.is_null() || values.is_null() {
        return Err("null value reference or value array".into());
    }
    // SAFETY: the importer passes `n` value references.
    Ok((unsafe { std::slice::from_raw_parts(vr, n) }, values))
}

#[no_mangle]
pub extern "C" fn fmi2GetReal(c: *mut c_void, vr: *const u32, n: usize, values: *mut f64) -> Status {
    call(c, |comp| {
        let (vrs, _) = slices(vr, n, values as *const f64)?;
        // SAFETY: the importer passes room for `n` values.
        let out = if n == 0 {
            &mut [][..]
        } else {
            unsafe { std::slice::from_raw_parts_mut(values, n) }
        };
        for (o, &r) in out.iter_mut().zip(vrs) {
            *o = comp.instance.get_real(r)?;
        }
        Ok(OK)
    })
}

#[no_mangle]
pub extern "C" fn fmi2SetReal(c: *mut c_void, vr: *const u32, n: usize, values: *const f64) -> Status {
    call(c, |comp| {
        let (vrs, values) = slices(vr, n, values)?;
        // SAFETY: the importer passes `n` values.
        let values = if n == 0 {
            &[][..]
        } else {
            unsafe { std::slice::from_raw_parts(values, n) }
        };
        for (&r, &v) in vrs.iter().zip(values) {
            comp.instance.set_real(r, v)?;
        }
        Ok(OK)
    })
}

/// The FMU has only Real variables: a get or set of another type must be empty.
fn none_of(c: *mut c_void, n: usize, kind: &str) -> Status {
    call(c, |_| {
        if n == 0 {
            Ok(OK)
        } else {
            Err(format!("this FMU has no {kind} variables"))
        }
    })
}

#[no_mangle]
pub extern "C" fn fmi2GetInteger(c: *mut c_void, _vr: *const u32, n: usize, _v: *mut c_int) -> Status {
    none_of(c, n, "Integer")
}

#[no_mangle]
pub extern "C" fn fmi2GetBoolean(c: *mut c_void, _vr: *const u32, n: usize, _v: *mut c_int) -> Status {
    none_of(c, n, "Boolean")
}

#[no_mangle]
pub extern "C" fn fmi2GetString(c: *mut c_void, _vr: *const u32, n: usize, _v: *mut *const c_char) -> Status {
    none_of(c, n, "String")
}

#[no_mangle]
pub extern "C" fn fmi2SetInteger(c: *mut c_void, _vr: *const u32, n: usize, _v: *const c_int) -> Status {
    none_of(c, n, "Integer")
}

#[no_mangle]
pub extern "C" fn fmi2SetBoolean(c: *mut c_void, _vr: *const u32, n: usize, _v: *const c_int) -> Status {
    none_of(c, n, "Boolean")
}

#[no_mangle]
pub extern "C" fn fmi2SetString(c: *mut c_void, _vr: *const u32, n: usize, _v: *const *const c_char) -> Status {
    none_of(c, n, "String")
}

#[no_mangle]
pub extern "C" fn fmi2DoStep(c: *mut c_void, t: f64, h: f64, _no_set_prior: c_int) -> Status {
    call(c, |comp| comp.instance.do_step(t, h).map(|()| OK))
}

#[no_mangle]
pub extern "C" fn fmi2GetRealStatus(c: *mut c_void, kind: c_int, value: *mut f64) -> Status {
    call(c, |comp| match (kind, comp.instance.time()) {
        (LAST_SUCCESSFUL_TIME, Some(t)) if !value.is_null() => {
            // SAFETY: a non-null pointer to the importer's value.
            unsafe { *value = t };
            Ok(OK)
        }
        _ => Ok(DISCARD),
    })
}

/// A function of the FMI API this FMU does not offer (its capability flags say so).
fn unsupported(c: *mut c_void, what: &str) -> Status {
    call(c, |_| Err(format!("{what} is not supported by this FMU")))
}

#[no_mangle]
pub extern "C" fn fmi2GetStatus(c: *mut c_void, _kind: c_int, _value: *mut Status) -> Status {
    call(c, |_| Ok(DISCARD))
}

#[no_mangle]
pub extern "C" fn fmi2GetIntegerStatus(c: *mut c_void, _kind: c_int, _value: *mut c_int) -> Status {
    call(c, |_| Ok(DISCARD))
}

#[no_mangle]
pub extern "C" fn fmi2GetBooleanStatus(c: *mut c_void, _kind: c_int, _value: *mut c_int) -> Status {
    call(c, |_| Ok(DISCARD))
}

#[no_mangle]
pub extern "C" fn fmi2GetStringStatus(c: *mut c_void, _kind: c_int, _value: *mut *const c_char) -> Status {
    call(c, |_| Ok(DISCARD))
}

#[no_mangle]
pub extern "C" fn fmi2CancelStep(c: *mut c_void) -> Status {
    unsupported(c, "fmi2CancelStep (steps are synchronous)")
}

#[no_mangle]
pub extern "C" fn fmi2SetRealInputDerivatives(
    c: *mut c_void,
    _vr: *const u32,
    _n: usize,
    _order: *const c_int,
    _v: *const f64,
) -> Status {
    unsupported(c, "fmi2SetRealInputDerivatives")
}

#[no_mangle]
pub extern "C" fn fmi2GetRealOutputDerivatives(
    c: *mut c_void,
    _vr: *const u32,
    _n: usize,
    _order: *const c_int,
    _v: *mut f64,
) -> Status {
    unsupported(c, "fmi2GetRealOutputDerivatives")
}

#[no_mangle]
pub extern "C" fn fmi2GetDirectionalDerivative(
    c: *mut c_void,
    _unknowns: *const u32,
    _nu: usize,
    _knowns: *const u32,
    _nk: usize,
    _dv_known: *const f64,
    _dv_unknown: *mut f64,
) -> Status {
    unsupported(c, "fmi2GetDirectionalDerivative")
}

#[no_mangle]
pub extern "C" fn fmi2GetFMUstate(c: *mut c_void, _state: *mut *mut c_void) -> Status {
    unsupported(c, "fmi2GetFMUstate")
}

#[no_mangle]
pub extern "C" fn fmi2SetFMUstate(c: *mut c_void, _state: *mut c_void) -> Status {
    unsupported(c, "fmi2SetFMUstate")
}

#[no_mangle]
pub extern "C" fn fmi2FreeFMUstate(c: *mut c_void, _state: *mut *mut c_void) -> Status {
    unsupported(c, "fmi2FreeFMUstate")
}

#[no_mangle]
pub extern "C" fn fmi2SerializedFMUstateSize(c: *mut c_void, _state: *mut c_void, _size: *mut usize) -> Status {
    unsupported(c, "fmi2SerializedFMUstateSize")
}

#[no_mangle]
pub extern "C" fn fmi2SerializeFMUstate(
    c: *mut c_void,
    _state: *mut c_void,
    _bytes: *mut c_char,
    _size: usize,
) -> Status {
    unsupported(c, "fmi2SerializeFMUstate")
}

#[no_mangle]
pub extern "C" fn fmi2DeSerializeFMUstate(
    c: *mut c_void,
    _bytes: *const c_char,
    _size: usize,
    _state: *mut *mut c_void,
) -> Status {
    unsupported(c, "fmi2DeSerializeFMUstate")
}

/// `fmi2EventInfo`.
#[repr(C)]
pub struct EventInfo {
    new_discrete_states_needed: c_int,
    terminate_simulation: c_int,
    nominals_changed: c_int,
    values_changed: c_int,
    next_event_time_defined: c_int,
    next_event_time: f64,
}

/// The importer's array of `n` values, to read.
fn input<'a>(values: *const f64, n: usize) -> Result<&'a [f64], String> {
    if n == 0 {
        return Ok(&[]);
    }
    if values.is_null() {
        return Err("null value array".into());
    }
    // SAFETY: the importer passes `n` values.
    Ok(unsafe { std::slice::from_raw_parts(values, n) })
}

/// Copies `source` into the importer's array of `n` values.
fn output(source: &[f64], values: *mut f64, n: usize) -> Result<Status, String> {
    if n != source.len() {
        return Err(format!("{n} values asked for, the model has {}", source.len()));
    }
    if n > 0 {
        if values.is_null() {
            return Err("null value array".into());
        }
        // SAFETY: the importer passes room for `n` values.
        unsafe { std::slice::from_raw_parts_mut(values, n) }.copy_from_slice(source);
    }
    Ok(OK)
}

#[no_mangle]
pub extern "C" fn fmi2EnterEventMode(c: *mut c_void) -> Status {
    call(c, |_| Ok(OK))
}

#[no_mangle]
pub extern "C" fn fmi2NewDiscreteStates(c: *mut c_void, info: *mut EventInfo) -> Status {
    call(c, |comp| {
        if info.is_null() {
            return Err("null event info".into());
        }
        let (changed, next) = comp.instance.event()?;
        // SAFETY: a non-null pointer to the importer's event info.
        let info = unsafe { &mut *info };
        // The event iterates to a consistent point itself: no second round.
        info.new_discrete_states_needed = 0;
        info.terminate_simulation = 0;
        info.nominals_changed = 0;
        info.values_changed = c_int::from(changed);
        info.next_event_time_defined = c_int::from(next.is_some());
        info.next_event_time = next.unwrap_or(0.0);
        Ok(OK)
    })
}

#[no_mangle]
pub extern "C" fn fmi2EnterContinuousTimeMode(c: *mut c_void) -> Status {
    call(c, |_| Ok(OK))
}

#[no_mangle]
pub extern "C" fn fmi2CompletedIntegratorStep(
    c: *mut c_void,
    _no_set_prior: c_int,
    enter_event_mode: *mut c_int,
    terminate: *mut c_int,
) -> Status {
    call(c, |comp| {
        comp.instance.completed_step()?;
        for flag in [enter_event_mode, terminate] {
            if !flag.is_null() {
                // SAFETY: a non-null pointer to the importer's flag.
                unsafe { *flag = 0 };
            }
        }
        Ok(OK)
    })
}

#[no_mangle]
pub extern "C" fn fmi2SetTime(c: *mut c_void, t: f64) -> Status {
    call(c, |comp| comp.instance.set_continuous(Some(t), None).map(|()| OK))
}

#[no_mangle]
pub extern "C" fn fmi2SetContinuousStates(c: *mut c_void, x: *const f64, n: usize) -> Status {
    call(c, |comp| {
        let x = input(x, n)?;
        comp.instance.set_continuous(None, Some(x)).map(|()| OK)
    })
}

#[no_mangle]
pub extern "C" fn fmi2GetContinuousStates(c: *mut c_void, x: *mut f64, n: usize) -> Status {
    call(c, |comp| output(&comp.instance.states()?, x, n))
}

#[no_mangle]
pub extern "C" fn fmi2GetDerivatives(c: *mut c_void, dx: *mut f64, n: usize) -> Status {
    call(c, |comp| output(&comp.instance.derivatives()?, dx, n))
}

#[no_mangle]
pub extern "C" fn fmi2GetEventIndicators(c: *mut c_void, g: *mut f64, n: usize) -> Status {
    call(c, |comp| output(&comp.instance.event_indicators()?, g, n))
}

#[no_mangle]
pub extern "C" fn fmi2GetNominalsOfContinuousStates(c: *mut c_void, x: *mut f64, n: usize) -> Status {
    call(c, |comp| {
        let states = comp.instance.states()?.len();
        output(&vec![1.0; states], x, n)
    })
}
