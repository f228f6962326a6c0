//! The C boundary. Every exported function is a few lines between one shared prologue
//! ([`call`]: panic guard, instance pointer check, allowed-states mask) and epilogue
//! (status mapping and logging). [`export_fmi2!`](crate::export_fmi2) stamps out the `extern "C"` symbols
//! for one model and checks each signature against the standard header's function type.
//!
//! Architecture invariants: no panic unwinds out of an exported function (each runs in
//! `catch_unwind`; a panic becomes fmi2Fatal with a log line); every pointer is checked
//! before use; a refused call changes nothing.

use std::ffi::{c_char, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr;

use fmi_sys::fmi2::*;

use super::logger::{self, Logger};
use super::state::{self, Interface, Mask};
use super::vars::BaseType;
use super::vars::VariableStore as _;
use super::{error, CallError, CallResult, Desc, FmuState, Instance, Model, Short, Status};

/// The status code for a [`Status`].
pub fn status_code(s: Status) -> fmi2Status {
    match s {
        Status::Discard => fmi2Status_fmi2Discard,
        Status::Error => fmi2Status_fmi2Error,
        Status::Fatal => fmi2Status_fmi2Fatal,
    }
}

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".into()
    }
}

/// Logs a failed call under the category its status belongs to.
fn report<M: Model>(inst: &Instance<M>, e: &CallError) {
    let category = match e.status {
        Status::Error | Status::Fatal => logger::ERROR,
        _ => logger::WARNING,
    };
    inst.logger.log(
        status_code(e.status),
        category,
        format_args!("{}", e.message),
    );
}

/// The shared prologue and epilogue of every function that takes an instance.
///
/// # Safety
/// `c` must be NULL or a pointer returned by this model's fmi2Instantiate and not yet freed.
pub unsafe fn call<M: Model>(
    c: fmi2Component,
    function: &'static str,
    allowed: Mask,
    body: impl FnOnce(&mut Instance<M>) -> CallResult,
) -> fmi2Status {
    if c.is_null() {
        return fmi2Status_fmi2Error;
    }
    let raw = c as *mut Instance<M>;
    // SAFETY: non-NULL; by the caller's contract an instance of some FMU, whose first
    // eight bytes are readable. Only they are read until the magic says it is ours.
    if !unsafe { Instance::<M>::has_magic(raw) } {
        return fmi2Status_fmi2Error;
    }
    // SAFETY: an instance of this model (its magic), alive (freed ones have magic 0).
    let inst = unsafe { &mut *raw };
    let result = catch_unwind(AssertUnwindSafe(|| {
        // One test of interface and state together; the message says which failed.
        if !allowed.admits(inst.interface(), inst.state()) {
            return refuse(inst, function, allowed);
        }
        match body(inst) {
            Ok(()) => fmi2Status_fmi2OK,
            Err(e) => failed(inst, &e),
        }
    }));
    match result {
        Ok(s) => s,
        // SAFETY: the closure's borrow has ended; the memory is still ours.
        Err(p) => panicked(unsafe { &mut *raw }, function, p),
    }
}

/// A call that failed: its message logged, its status returned (out of line).
#[cold]
#[inline(never)]
fn failed<M: Model>(inst: &Instance<M>, e: &CallError) -> fmi2Status {
    report(inst, e);
    status_code(e.status)
}

/// A call the instance's interface or state does not admit: fmi2Error, and the
/// message says which (out of line: the hot paths only test the mask).
#[cold]
#[inline(never)]
fn refuse<M: Model>(inst: &Instance<M>, function: &str, allowed: Mask) -> fmi2Status {
    let message = if !allowed.serves(inst.interface()) {
        format!(
            "{function} is not part of the {} interface this instance was instantiated for",
            inst.interface().name()
        )
    } else {
        format!(
            "{function} may not be called in state {}",
            inst.state().name()
        )
    };
    report(
        inst,
        &CallError {
            status: Status::Error,
            message,
        },
    );
    fmi2Status_fmi2Error
}

/// A panic caught at the boundary: the instance is fatal from now on.
#[cold]
#[inline(never)]
fn panicked<M: Model>(
    inst: &mut Instance<M>,
    function: &str,
    p: Box<dyn std::any::Any + Send>,
) -> fmi2Status {
    inst.set_fatal();
    inst.logger.log(
        fmi2Status_fmi2Fatal,
        logger::ERROR,
        format_args!("{function}: internal error (panic): {}", panic_text(&*p)),
    );
    fmi2Status_fmi2Fatal
}

macro_rules! trace {
    ($inst:expr, $($arg:tt)*) => {
        if $inst.logger.calls_on() {
            $inst.logger.log(
                ::fmi_sys::fmi2::fmi2Status_fmi2OK,
                $crate::logger::CALLS,
                format_args!($($arg)*),
            );
        }
    };
}

/// The error for a NULL array of `n` elements (out of line: the hot paths only test).
#[cold]
#[inline(never)]
fn null_array(function: &str, name: &str, n: usize) -> CallError {
    error(format!("{function}: {name} is NULL but nvr = {n}"))
}

/// A slice from a C array, refusing NULL when the length is not zero.
///
/// # Safety
/// When non-NULL, `p` must point to `n` readable elements.
pub(crate) unsafe fn slice<'a, T>(
    p: *const T,
    n: usize,
    function: &str,
    name: &str,
) -> CallResult<&'a [T]> {
    if n == 0 {
        Ok(&[])
    } else if p.is_null() {
        Err(null_array(function, name, n))
    } else {
        // SAFETY: checked non-NULL; the caller guarantees n elements.
        Ok(unsafe { std::slice::from_raw_parts(p, n) })
    }
}

/// A mutable slice from a C array, refusing NULL when the length is not zero.
///
/// # Safety
/// When non-NULL, `p` must point to `n` writable elements.
pub(crate) unsafe fn slice_mut<'a, T>(
    p: *mut T,
    n: usize,
    function: &str,
    name: &str,
) -> CallResult<&'a mut [T]> {
    if n == 0 {
        Ok(&mut [])
    } else if p.is_null() {
        Err(null_array(function, name, n))
    } else {
        // SAFETY: checked non-NULL; the caller guarantees n elements.
        Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
    }
}

/// Writes through an out-pointer, refusing NULL.
///
/// # Safety
/// When non-NULL, `p` must be writable.
pub(crate) unsafe fn write_out<T>(p: *mut T, v: T, function: &str, name: &str) -> CallResult {
    if p.is_null() {
        return Err(error(format!("{function}: {name} is NULL")));
    }
    // SAFETY: checked non-NULL.
    unsafe { p.write(v) };
    Ok(())
}

/// fmi2GetTypesPlatform
pub fn get_types_platform() -> *const c_char {
    c"default".as_ptr()
}

/// fmi2GetVersion
pub fn get_version() -> *const c_char {
    c"2.0".as_ptr()
}

/// fmi2Instantiate: NULL (with a log line when there is a logger) on any refusal.
///
/// # Safety
/// Pointers as the standard describes; any of them may be NULL.
pub unsafe fn instantiate<M: Model>(
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    let r = catch_unwind(AssertUnwindSafe(|| {
        if functions.is_null() {
            return ptr::null_mut();
        }
        // SAFETY: non-NULL, points to the importer's callback struct.
        let f = unsafe { &*functions };
        let name = if instance_name.is_null() {
            CString::default()
        } else {
            // SAFETY: non-NULL C string from the importer.
            unsafe { CStr::from_ptr(instance_name) }.to_owned()
        };
        let log = Logger::new(
            f.logger,
            f.componentEnvironment,
            name,
            Desc::<M>::LOG_CATEGORIES,
            logging_on != 0,
        );
        let refuse = |msg: String| {
            log.log(
                fmi2Status_fmi2Error,
                logger::ERROR,
                format_args!("fmi2Instantiate: {msg}"),
            );
            ptr::null_mut()
        };
        let interface = match fmu_type {
            t if t == fmi2Type_fmi2CoSimulation => Interface::CoSimulation,
            t if t == fmi2Type_fmi2ModelExchange && Desc::<M>::PROVIDES_MODEL_EXCHANGE => {
                Interface::ModelExchange
            }
            // fmi2Type is a C enum: an importer's -1 arrives as 4294967295 unsigned.
            _ if Desc::<M>::PROVIDES_MODEL_EXCHANGE => {
                return refuse(format!(
                    "fmuType = {} is not supported: fmuType must be fmi2ModelExchange = 0 or fmi2CoSimulation = 1",
                    fmu_type as i32
                ))
            }
            _ => {
                return refuse(format!(
                    "fmuType = {} is not supported: {} is a Co-Simulation FMU (fmuType must be fmi2CoSimulation = 1)",
                    fmu_type as i32,
                    Desc::<M>::MODEL_IDENTIFIER
                ))
            }
        };
        if guid.is_null() {
            return refuse(format!(
                "fmuGUID is NULL; this FMU's GUID is {}",
                Desc::<M>::GUID
            ));
        }
        // SAFETY: non-NULL C string from the importer.
        let given = unsafe { CStr::from_ptr(guid) }.to_string_lossy();
        if given != Desc::<M>::GUID {
            return refuse(format!(
                "fmuGUID {given} does not match this FMU's GUID {}: the modelDescription.xml and the binary come from different builds",
                Desc::<M>::GUID
            ));
        }
        if log.enabled(logger::CALLS) {
            let location = if resource_location.is_null() {
                None
            } else {
                // SAFETY: non-NULL C string from the importer.
                Some(unsafe { CStr::from_ptr(resource_location) }.to_string_lossy())
            };
            let path = location.as_deref().and_then(super::uri::file_uri_to_path);
            let location = match &location {
                Some(l) => format!("\"{l}\""),
                None => "NULL".into(),
            };
            let path = match path {
                Some(p) => p.display().to_string(),
                None => "no local folder".into(),
            };
            log.log(
                fmi2Status_fmi2OK,
                logger::CALLS,
                format_args!(
                    "fmi2Instantiate(fmuType={}, fmuResourceLocation={location} -> {path}, loggingOn={logging_on})",
                    match interface {
                        Interface::CoSimulation => "fmi2CoSimulation",
                        Interface::ModelExchange => "fmi2ModelExchange",
                    }
                ),
            );
        }
        Box::into_raw(Box::new(Instance::<M>::new_for(log, interface))) as fmi2Component
    }));
    r.unwrap_or(ptr::null_mut())
}

/// fmi2FreeInstance: from any state; NULL is ignored.
///
/// # Safety
/// `c` must be NULL or a live instance of this model.
pub unsafe fn free_instance<M: Model>(c: fmi2Component) {
    if c.is_null() {
        return;
    }
    let raw = c as *mut Instance<M>;
    // SAFETY: non-NULL; only the first eight bytes are read until the magic says it is
    // a live instance of this model. `invalidate` frees the FMU states it handed out.
    let _ = catch_unwind(AssertUnwindSafe(|| unsafe {
        if Instance::<M>::has_magic(raw) {
            trace!(&*raw, "fmi2FreeInstance()");
            (*raw).invalidate();
            drop(Box::from_raw(raw));
        }
    }));
}

/// fmi2SetDebugLogging
///
/// # Safety
/// `categories` must be NULL or point to `n` C strings.
pub unsafe fn set_debug_logging<M: Model>(
    c: fmi2Component,
    on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2SetDebugLogging", state::SET_DEBUG_LOGGING, |inst| {
            let cats = slice(categories, n, "fmi2SetDebugLogging", "categories")?;
            let mut names = Vec::with_capacity(n);
            for (i, &p) in cats.iter().enumerate() {
                if p.is_null() {
                    return Err(error(format!(
                        "fmi2SetDebugLogging: categories[{i}] is NULL"
                    )));
                }
                names.push(CStr::from_ptr(p));
            }
            inst.logger
                .set_debug_logging(on != 0, &names)
                .map_err(|m| error(format!("fmi2SetDebugLogging: {m}")))?;
            trace!(
                inst,
                "fmi2SetDebugLogging(loggingOn={on}, categories={names:?})"
            );
            Ok(())
        })
    }
}

/// fmi2SetupExperiment
///
/// # Safety
/// `c` as for [`call`].
pub unsafe fn setup_experiment<M: Model>(
    c: fmi2Component,
    tolerance_defined: fmi2Boolean,
    tolerance: fmi2Real,
    start_time: fmi2Real,
    stop_time_defined: fmi2Boolean,
    stop_time: fmi2Real,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2SetupExperiment", state::SETUP_EXPERIMENT, |inst| {
            let tolerance = (tolerance_defined != 0).then_some(tolerance);
            let stop_time = (stop_time_defined != 0).then_some(stop_time);
            // An undefined tolerance or stop time is not a value: trace it as absent.
            let text = |v: Option<f64>| v.map_or("undefined".to_string(), |x| Short(x).to_string());
            trace!(
                inst,
                "fmi2SetupExperiment(tolerance={}, startTime={}, stopTime={})",
                text(tolerance),
                Short(start_time),
                text(stop_time)
            );
            inst.setup_experiment(tolerance, start_time, stop_time)
        })
    }
}

/// A function of one instance argument whose body is an [`Instance`] method.
macro_rules! simple {
    ($(#[$doc:meta])* $fn:ident, $name:literal, $mask:expr, $method:ident) => {
        $(#[$doc])*
        ///
        /// # Safety
        /// `c` as for [`call`].
        pub unsafe fn $fn<M: Model>(c: fmi2Component) -> fmi2Status {
            unsafe {
                call::<M>(c, $name, $mask, |inst| {
                    trace!(inst, concat!($name, "()"));
                    inst.$method()
                })
            }
        }
    };
}

simple!(
    /// fmi2EnterInitializationMode
    enter_initialization_mode, "fmi2EnterInitializationMode", state::ENTER_INITIALIZATION_MODE, enter_initialization_mode);
simple!(
    /// fmi2ExitInitializationMode
    exit_initialization_mode, "fmi2ExitInitializationMode", state::EXIT_INITIALIZATION_MODE, exit_initialization_mode);
simple!(
    /// fmi2Terminate
    terminate, "fmi2Terminate", state::TERMINATE, terminate);
simple!(
    /// fmi2Reset
    reset, "fmi2Reset", state::RESET, reset);

/// fmi2GetReal
///
/// # Safety
/// Arrays of `nvr` elements, or NULL with `nvr == 0`.
pub unsafe fn get_real<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetReal", state::GET_VALUES, |inst| {
            let vrs = slice(vr, nvr, "fmi2GetReal", "vr")?;
            let out = slice_mut(value, nvr, "fmi2GetReal", "value")?;
            inst.get_real(vrs, out)
        })
    }
}

/// fmi2GetInteger
///
/// # Safety
/// Arrays of `nvr` elements, or NULL with `nvr == 0`.
pub unsafe fn get_integer<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetInteger", state::GET_VALUES, |inst| {
            let vrs = slice(vr, nvr, "fmi2GetInteger", "vr")?;
            let out = slice_mut(value, nvr, "fmi2GetInteger", "value")?;
            inst.get_integer(vrs, out)
        })
    }
}

/// fmi2SetReal
///
/// # Safety
/// Arrays of `nvr` elements, or NULL with `nvr == 0`.
pub unsafe fn set_real<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2SetReal", state::SET_VALUES, |inst| {
            let vrs = slice(vr, nvr, "fmi2SetReal", "vr")?;
            let vals = slice(value, nvr, "fmi2SetReal", "value")?;
            trace!(inst, "fmi2SetReal(vr={vrs:?}, value={vals:?})");
            inst.set_real(vrs, vals)
        })
    }
}

/// fmi2SetInteger
///
/// # Safety
/// Arrays of `nvr` elements, or NULL with `nvr == 0`.
pub unsafe fn set_integer<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2SetInteger", state::SET_DISCRETE_VALUES, |inst| {
            let vrs = slice(vr, nvr, "fmi2SetInteger", "vr")?;
            let vals = slice(value, nvr, "fmi2SetInteger", "value")?;
            trace!(inst, "fmi2SetInteger(vr={vrs:?}, value={vals:?})");
            inst.set_integer(vrs, vals)
        })
    }
}

/// fmi2GetBoolean, fmi2GetString, fmi2SetBoolean, fmi2SetString: the models have no
/// such variables, so these check their arguments and refuse every value reference.
///
/// # Safety
/// `vr` an array of `nvr` elements, or NULL with `nvr == 0`; `values` likewise.
pub unsafe fn no_such_variables<M: Model, T>(
    c: fmi2Component,
    function: &'static str,
    mask: Mask,
    base_type: BaseType,
    vr: *const fmi2ValueReference,
    nvr: usize,
    values: *const T,
) -> fmi2Status {
    unsafe {
        call::<M>(c, function, mask, |inst| {
            let vrs = slice(vr, nvr, function, "vr")?;
            slice(values, nvr, function, "value")?;
            inst.no_variables_of(base_type, vrs, function)
        })
    }
}

/// fmi2DoStep
///
/// # Safety
/// `c` as for [`call`].
pub unsafe fn do_step<M: Model>(
    c: fmi2Component,
    current: fmi2Real,
    h: fmi2Real,
    _no_set_prior: fmi2Boolean,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2DoStep", state::DO_STEP, |inst| {
            trace!(
                inst,
                "fmi2DoStep(currentCommunicationPoint={}, communicationStepSize={})",
                Short(current),
                Short(h)
            );
            inst.do_step(current, h)
        })
    }
}

/// fmi2CancelStep: steps are synchronous, so there is never a step to cancel; the
/// state mask (StepInProgress only) refuses every call.
///
/// # Safety
/// `c` as for [`call`].
pub unsafe fn cancel_step<M: Model>(c: fmi2Component) -> fmi2Status {
    unsafe { call::<M>(c, "fmi2CancelStep", state::CANCEL_STEP, |_| Ok(())) }
}

fn discard(message: String) -> CallError {
    CallError {
        status: Status::Discard,
        message,
    }
}

/// fmi2GetStatus: no step is ever pending, so no status kind applies.
///
/// # Safety
/// `c` as for [`call`]; `value` writable.
pub unsafe fn get_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Status,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetStatus", state::GET_STATUS, |_| {
            if value.is_null() {
                return Err(error("fmi2GetStatus: value is NULL"));
            }
            Err(discard(format!(
                "fmi2GetStatus: status kind {kind} is not available: fmi2DoStep never returns fmi2Pending"
            )))
        })
    }
}

/// fmi2GetRealStatus: fmi2LastSuccessfulTime.
///
/// # Safety
/// `c` as for [`call`]; `value` writable.
pub unsafe fn get_real_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetRealStatus", state::GET_STATUS, |inst| {
            if kind != fmi2StatusKind_fmi2LastSuccessfulTime {
                return Err(discard(format!(
                    "fmi2GetRealStatus: status kind {kind} is not available; only fmi2LastSuccessfulTime ({}) is",
                    fmi2StatusKind_fmi2LastSuccessfulTime
                )));
            }
            write_out(
                value,
                inst.last_successful_time(),
                "fmi2GetRealStatus",
                "value",
            )
        })
    }
}

/// fmi2GetIntegerStatus: no integer status kind exists in FMI 2.0.
///
/// # Safety
/// `c` as for [`call`].
pub unsafe fn get_integer_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetIntegerStatus", state::GET_STATUS, |_| {
            Err(discard(format!(
                "fmi2GetIntegerStatus: status kind {kind} is not available"
            )))
        })
    }
}

/// fmi2GetBooleanStatus: fmi2Terminated (the FMU never asks to end the run).
///
/// # Safety
/// `c` as for [`call`]; `value` writable.
pub unsafe fn get_boolean_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetBooleanStatus", state::GET_STATUS, |_| {
            if kind != fmi2StatusKind_fmi2Terminated {
                return Err(discard(format!(
                    "fmi2GetBooleanStatus: status kind {kind} is not available; only fmi2Terminated ({}) is",
                    fmi2StatusKind_fmi2Terminated
                )));
            }
            write_out(
                value,
                fmi2False as fmi2Boolean,
                "fmi2GetBooleanStatus",
                "value",
            )
        })
    }
}

/// fmi2GetStringStatus: no step is ever pending.
///
/// # Safety
/// `c` as for [`call`].
pub unsafe fn get_string_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    _value: *mut fmi2String,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetStringStatus", state::GET_STATUS, |_| {
            Err(discard(format!(
                "fmi2GetStringStatus: status kind {kind} is not available: fmi2DoStep never returns fmi2Pending"
            )))
        })
    }
}

/// Stores a state for the importer: a new handle in `*s` when it is NULL, or the state
/// it names overwritten when this instance handed it out.
///
/// # Safety
/// `s` non-NULL and writable.
unsafe fn hand_out<M: Model>(
    inst: &mut Instance<M>,
    s: *mut fmi2FMUstate,
    st: FmuState<M>,
    function: &str,
) -> CallResult {
    // SAFETY: the caller checked `s`.
    let existing = unsafe { *s } as *mut FmuState<M>;
    if existing.is_null() {
        // SAFETY: as above.
        unsafe { *s = inst.adopt_state(st) as fmi2FMUstate };
    } else if let Some(old) = inst.own_state(existing) {
        old.assign(st);
    } else {
        return Err(error(format!(
            "{function}: *FMUstate is neither NULL nor a state of this instance"
        )));
    }
    Ok(())
}

/// The state behind `s` if this instance handed it out: any other pointer (NULL, freed,
/// another instance's or another FMU's) is refused without being dereferenced.
fn own_state<'a, M: Model>(
    inst: &'a mut Instance<M>,
    s: fmi2FMUstate,
    function: &str,
) -> CallResult<&'a mut FmuState<M>> {
    inst.own_state(s as *mut FmuState<M>).ok_or_else(|| {
        error(format!(
            "{function}: FMUstate is not a live state of this instance (made by its fmi2GetFMUstate or fmi2DeSerializeFMUstate and not freed)"
        ))
    })
}

/// fmi2GetFMUstate: a new state, or the given one overwritten.
///
/// # Safety
/// `s` writable; `*s` NULL or a state of this instance.
pub unsafe fn get_fmu_state<M: Model>(c: fmi2Component, s: *mut fmi2FMUstate) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetFMUstate", state::FMU_STATE, |inst| {
            trace!(inst, "fmi2GetFMUstate()");
            if s.is_null() {
                return Err(error("fmi2GetFMUstate: FMUstate is NULL"));
            }
            let snapshot = inst.get_fmu_state();
            hand_out(inst, s, snapshot, "fmi2GetFMUstate")
        })
    }
}

/// fmi2SetFMUstate
///
/// # Safety
/// `c` as for [`call`]; `s` any pointer (only this instance's states are read).
pub unsafe fn set_fmu_state<M: Model>(c: fmi2Component, s: fmi2FMUstate) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2SetFMUstate", state::FMU_STATE, |inst| {
            trace!(inst, "fmi2SetFMUstate()");
            let st = own_state(inst, s, "fmi2SetFMUstate")?.clone();
            inst.set_fmu_state(&st)
        })
    }
}

/// fmi2FreeFMUstate: frees `*s` and sets it to NULL; a NULL `*s` is a no-op.
///
/// # Safety
/// `s` NULL or pointing to a readable, writable handle.
pub unsafe fn free_fmu_state<M: Model>(c: fmi2Component, s: *mut fmi2FMUstate) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2FreeFMUstate", state::FMU_STATE, |inst| {
            trace!(inst, "fmi2FreeFMUstate()");
            if s.is_null() || (*s).is_null() {
                return Ok(());
            }
            if !inst.free_state(*s as *mut FmuState<M>) {
                return Err(error(
                    "fmi2FreeFMUstate: *FMUstate is not a live state of this instance",
                ));
            }
            *s = ptr::null_mut();
            Ok(())
        })
    }
}

/// fmi2SerializedFMUstateSize
///
/// # Safety
/// `c` as for [`call`]; `size` writable.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: fmi2Component,
    s: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    const F: &str = "fmi2SerializedFMUstateSize";
    unsafe {
        call::<M>(c, F, state::FMU_STATE, |inst| {
            let n = own_state(inst, s, F)?.serialize().len();
            write_out(size, n, F, "size")
        })
    }
}

/// fmi2SerializeFMUstate
///
/// # Safety
/// `c` as for [`call`]; `bytes` writable for `size` bytes.
pub unsafe fn serialize_fmu_state<M: Model>(
    c: fmi2Component,
    s: fmi2FMUstate,
    bytes: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    const F: &str = "fmi2SerializeFMUstate";
    unsafe {
        call::<M>(c, F, state::FMU_STATE, |inst| {
            let data = own_state(inst, s, F)?.serialize();
            if size < data.len() {
                return Err(error(format!(
                    "{F}: size = {size} is too small: the state needs {} bytes (fmi2SerializedFMUstateSize)",
                    data.len()
                )));
            }
            let out = slice_mut(bytes as *mut u8, data.len(), F, "serializedState")?;
            out.copy_from_slice(&data);
            Ok(())
        })
    }
}

/// fmi2DeSerializeFMUstate: refuses truncated, corrupted, foreign, forged or non-finite
/// bytes without touching the instance or `*s`.
///
/// # Safety
/// `bytes` readable for `size` bytes; `s` writable, `*s` NULL or a state of this instance.
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    s: *mut fmi2FMUstate,
) -> fmi2Status {
    const F: &str = "fmi2DeSerializeFMUstate";
    unsafe {
        call::<M>(c, F, state::FMU_STATE, |inst| {
            if s.is_null() {
                return Err(error(format!("{F}: FMUstate is NULL")));
            }
            let data = slice(bytes as *const u8, size, F, "serializedState")?;
            let st = FmuState::<M>::deserialize(data).map_err(|e| error(format!("{F}: {e}")))?;
            hand_out(inst, s, st, F)
        })
    }
}

/// fmi2SetRealInputDerivatives
///
/// # Safety
/// Arrays of `nvr` elements, or NULL with `nvr == 0`.
pub unsafe fn set_real_input_derivatives<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *const fmi2Real,
) -> fmi2Status {
    const F: &str = "fmi2SetRealInputDerivatives";
    unsafe {
        call::<M>(c, F, state::SET_REAL_INPUT_DERIVATIVES, |inst| {
            let vrs = slice(vr, nvr, F, "vr")?;
            let orders = slice(order, nvr, F, "order")?;
            let values = slice(value, nvr, F, "value")?;
            inst.set_real_input_derivatives(vrs, orders, values)
        })
    }
}

/// fmi2GetRealOutputDerivatives
///
/// # Safety
/// Arrays of `nvr` elements, or NULL with `nvr == 0`.
pub unsafe fn get_real_output_derivatives<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *mut fmi2Real,
) -> fmi2Status {
    const F: &str = "fmi2GetRealOutputDerivatives";
    unsafe {
        call::<M>(c, F, state::GET_REAL_OUTPUT_DERIVATIVES, |inst| {
            let vrs = slice(vr, nvr, F, "vr")?;
            let orders = slice(order, nvr, F, "order")?;
            let out = slice_mut(value, nvr, F, "value")?;
            inst.get_real_output_derivatives(vrs, orders, out)
        })
    }
}

/// fmi2GetDirectionalDerivative
///
/// # Safety
/// `v_unknown`, `dv_unknown` of `n_unknown` and `v_known`, `dv_known` of `n_known`
/// elements, each NULL only with a zero length.
pub unsafe fn get_directional_derivative<M: Model>(
    c: fmi2Component,
    v_unknown: *const fmi2ValueReference,
    n_unknown: usize,
    v_known: *const fmi2ValueReference,
    n_known: usize,
    dv_known: *const fmi2Real,
    dv_unknown: *mut fmi2Real,
) -> fmi2Status {
    const F: &str = "fmi2GetDirectionalDerivative";
    unsafe {
        call::<M>(c, F, state::GET_DIRECTIONAL_DERIVATIVE, |inst| {
            let unknowns = slice(v_unknown, n_unknown, F, "vUnknown_ref")?;
            let knowns = slice(v_known, n_known, F, "vKnown_ref")?;
            let dk = slice(dv_known, n_known, F, "dvKnown")?;
            let du = slice_mut(dv_unknown, n_unknown, F, "dvUnknown")?;
            inst.get_directional_derivative(unknowns, knowns, dk, du)
        })
    }
}

/// Exports the complete FMI 2.0 API (every function of `fmi2Functions.h`) for one model,
/// and checks each signature at compile time against the header's function type.
#[macro_export]
macro_rules! export_fmi2 {
    ($model:ty) => {
        mod fmi2_exports {
            #![allow(non_snake_case, clippy::missing_safety_doc)]
            use $crate::abi;
            use $crate::fmi_sys::fmi2::*;
            use $crate::me;
            use $crate::state;
            use $crate::vars::BaseType;
            type Model = $model;

            /// fmi2GetTypesPlatform
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetTypesPlatform() -> *const ::std::ffi::c_char {
                abi::get_types_platform()
            }
            const _: fmi2GetTypesPlatformTYPE = Some(fmi2GetTypesPlatform);
            /// fmi2GetVersion
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetVersion() -> *const ::std::ffi::c_char {
                abi::get_version()
            }
            const _: fmi2GetVersionTYPE = Some(fmi2GetVersion);
            /// fmi2SetDebugLogging
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetDebugLogging(
                c: fmi2Component,
                on: fmi2Boolean,
                n: usize,
                cats: *const fmi2String,
            ) -> fmi2Status {
                unsafe { abi::set_debug_logging::<Model>(c, on, n, cats) }
            }
            const _: fmi2SetDebugLoggingTYPE = Some(fmi2SetDebugLogging);
            /// fmi2Instantiate
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Instantiate(
                name: fmi2String,
                ty: fmi2Type,
                guid: fmi2String,
                res: fmi2String,
                f: *const fmi2CallbackFunctions,
                visible: fmi2Boolean,
                logging: fmi2Boolean,
            ) -> fmi2Component {
                unsafe { abi::instantiate::<Model>(name, ty, guid, res, f, visible, logging) }
            }
            const _: fmi2InstantiateTYPE = Some(fmi2Instantiate);
            /// fmi2FreeInstance
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
                unsafe { abi::free_instance::<Model>(c) }
            }
            const _: fmi2FreeInstanceTYPE = Some(fmi2FreeInstance);
            /// fmi2SetupExperiment
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetupExperiment(
                c: fmi2Component,
                td: fmi2Boolean,
                tol: fmi2Real,
                start: fmi2Real,
                sd: fmi2Boolean,
                stop: fmi2Real,
            ) -> fmi2Status {
                unsafe { abi::setup_experiment::<Model>(c, td, tol, start, sd, stop) }
            }
            const _: fmi2SetupExperimentTYPE = Some(fmi2SetupExperiment);
            /// fmi2EnterInitializationMode
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
                unsafe { abi::enter_initialization_mode::<Model>(c) }
            }
            const _: fmi2EnterInitializationModeTYPE = Some(fmi2EnterInitializationMode);
            /// fmi2ExitInitializationMode
            #[no_mangle]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
                unsafe { abi::exit_initialization_mode::<Model>(c) }
            }
            const _: fmi2ExitInitializationModeTYPE = Some(fmi2ExitInitializationMode);
            /// fmi2Terminate
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
                unsafe { abi::terminate::<Model>(c) }
            }
            const _: fmi2TerminateTYPE = Some(fmi2Terminate);
            /// fmi2Reset
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
                unsafe { abi::reset::<Model>(c) }
            }
            const _: fmi2ResetTYPE = Some(fmi2Reset);
            /// fmi2GetReal
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetReal(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2Real,
            ) -> fmi2Status {
                unsafe { abi::get_real::<Model>(c, vr, n, v) }
            }
            const _: fmi2GetRealTYPE = Some(fmi2GetReal);
            /// fmi2GetInteger
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetInteger(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2Integer,
            ) -> fmi2Status {
                unsafe { abi::get_integer::<Model>(c, vr, n, v) }
            }
            const _: fmi2GetIntegerTYPE = Some(fmi2GetInteger);
            /// fmi2GetBoolean
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBoolean(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2Boolean,
            ) -> fmi2Status {
                unsafe {
                    abi::no_such_variables::<Model, _>(
                        c,
                        "fmi2GetBoolean",
                        state::GET_VALUES,
                        BaseType::Boolean,
                        vr,
                        n,
                        v,
                    )
                }
            }
            const _: fmi2GetBooleanTYPE = Some(fmi2GetBoolean);
            /// fmi2GetString
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetString(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2String,
            ) -> fmi2Status {
                unsafe {
                    abi::no_such_variables::<Model, _>(
                        c,
                        "fmi2GetString",
                        state::GET_VALUES,
                        BaseType::String,
                        vr,
                        n,
                        v,
                    )
                }
            }
            const _: fmi2GetStringTYPE = Some(fmi2GetString);
            /// fmi2SetReal
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetReal(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2Real,
            ) -> fmi2Status {
                unsafe { abi::set_real::<Model>(c, vr, n, v) }
            }
            const _: fmi2SetRealTYPE = Some(fmi2SetReal);
            /// fmi2SetInteger
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetInteger(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2Integer,
            ) -> fmi2Status {
                unsafe { abi::set_integer::<Model>(c, vr, n, v) }
            }
            const _: fmi2SetIntegerTYPE = Some(fmi2SetInteger);
            /// fmi2SetBoolean
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetBoolean(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2Boolean,
            ) -> fmi2Status {
                unsafe {
                    abi::no_such_variables::<Model, _>(
                        c,
                        "fmi2SetBoolean",
                        state::SET_DISCRETE_VALUES,
                        BaseType::Boolean,
                        vr,
                        n,
                        v,
                    )
                }
            }
            const _: fmi2SetBooleanTYPE = Some(fmi2SetBoolean);
            /// fmi2SetString
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetString(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2String,
            ) -> fmi2Status {
                unsafe {
                    abi::no_such_variables::<Model, _>(
                        c,
                        "fmi2SetString",
                        state::SET_DISCRETE_VALUES,
                        BaseType::String,
                        vr,
                        n,
                        v,
                    )
                }
            }
            const _: fmi2SetStringTYPE = Some(fmi2SetString);
            /// fmi2GetFMUstate
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetFMUstate(
                c: fmi2Component,
                s: *mut fmi2FMUstate,
            ) -> fmi2Status {
                unsafe { abi::get_fmu_state::<Model>(c, s) }
            }
            const _: fmi2GetFMUstateTYPE = Some(fmi2GetFMUstate);
            /// fmi2SetFMUstate
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetFMUstate(
                c: fmi2Component,
                s: fmi2FMUstate,
            ) -> fmi2Status {
                unsafe { abi::set_fmu_state::<Model>(c, s) }
            }
            const _: fmi2SetFMUstateTYPE = Some(fmi2SetFMUstate);
            /// fmi2FreeFMUstate
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeFMUstate(
                c: fmi2Component,
                s: *mut fmi2FMUstate,
            ) -> fmi2Status {
                unsafe { abi::free_fmu_state::<Model>(c, s) }
            }
            const _: fmi2FreeFMUstateTYPE = Some(fmi2FreeFMUstate);
            /// fmi2SerializedFMUstateSize
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
                c: fmi2Component,
                s: fmi2FMUstate,
                size: *mut usize,
            ) -> fmi2Status {
                unsafe { abi::serialized_fmu_state_size::<Model>(c, s, size) }
            }
            const _: fmi2SerializedFMUstateSizeTYPE = Some(fmi2SerializedFMUstateSize);
            /// fmi2SerializeFMUstate
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(
                c: fmi2Component,
                s: fmi2FMUstate,
                b: *mut fmi2Byte,
                size: usize,
            ) -> fmi2Status {
                unsafe { abi::serialize_fmu_state::<Model>(c, s, b, size) }
            }
            const _: fmi2SerializeFMUstateTYPE = Some(fmi2SerializeFMUstate);
            /// fmi2DeSerializeFMUstate
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: fmi2Component,
                b: *const fmi2Byte,
                size: usize,
                s: *mut fmi2FMUstate,
            ) -> fmi2Status {
                unsafe { abi::deserialize_fmu_state::<Model>(c, b, size, s) }
            }
            const _: fmi2DeSerializeFMUstateTYPE = Some(fmi2DeSerializeFMUstate);
            /// fmi2GetDirectionalDerivative
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
                c: fmi2Component,
                u: *const fmi2ValueReference,
                nu: usize,
                k: *const fmi2ValueReference,
                nk: usize,
                dk: *const fmi2Real,
                du: *mut fmi2Real,
            ) -> fmi2Status {
                unsafe { abi::get_directional_derivative::<Model>(c, u, nu, k, nk, dk, du) }
            }
            const _: fmi2GetDirectionalDerivativeTYPE = Some(fmi2GetDirectionalDerivative);
            /// fmi2EnterEventMode
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterEventMode(c: fmi2Component) -> fmi2Status {
                unsafe { me::enter_event_mode::<Model>(c) }
            }
            const _: fmi2EnterEventModeTYPE = Some(fmi2EnterEventMode);
            /// fmi2NewDiscreteStates
            #[no_mangle]
            pub unsafe extern "C" fn fmi2NewDiscreteStates(
                c: fmi2Component,
                e: *mut fmi2EventInfo,
            ) -> fmi2Status {
                unsafe { me::new_discrete_states::<Model>(c, e) }
            }
            const _: fmi2NewDiscreteStatesTYPE = Some(fmi2NewDiscreteStates);
            /// fmi2EnterContinuousTimeMode
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterContinuousTimeMode(c: fmi2Component) -> fmi2Status {
                unsafe { me::enter_continuous_time_mode::<Model>(c) }
            }
            const _: fmi2EnterContinuousTimeModeTYPE = Some(fmi2EnterContinuousTimeMode);
            /// fmi2CompletedIntegratorStep
            #[no_mangle]
            pub unsafe extern "C" fn fmi2CompletedIntegratorStep(
                c: fmi2Component,
                n: fmi2Boolean,
                e: *mut fmi2Boolean,
                t: *mut fmi2Boolean,
            ) -> fmi2Status {
                unsafe { me::completed_integrator_step::<Model>(c, n, e, t) }
            }
            const _: fmi2CompletedIntegratorStepTYPE = Some(fmi2CompletedIntegratorStep);
            /// fmi2SetTime
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetTime(c: fmi2Component, t: fmi2Real) -> fmi2Status {
                unsafe { me::set_time::<Model>(c, t) }
            }
            const _: fmi2SetTimeTYPE = Some(fmi2SetTime);
            /// fmi2SetContinuousStates
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetContinuousStates(
                c: fmi2Component,
                x: *const fmi2Real,
                n: usize,
            ) -> fmi2Status {
                unsafe { me::set_continuous_states::<Model>(c, x, n) }
            }
            const _: fmi2SetContinuousStatesTYPE = Some(fmi2SetContinuousStates);
            /// fmi2GetDerivatives
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetDerivatives(
                c: fmi2Component,
                d: *mut fmi2Real,
                n: usize,
            ) -> fmi2Status {
                unsafe { me::get_derivatives::<Model>(c, d, n) }
            }
            const _: fmi2GetDerivativesTYPE = Some(fmi2GetDerivatives);
            /// fmi2GetEventIndicators
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetEventIndicators(
                c: fmi2Component,
                e: *mut fmi2Real,
                n: usize,
            ) -> fmi2Status {
                unsafe { me::get_event_indicators::<Model>(c, e, n) }
            }
            const _: fmi2GetEventIndicatorsTYPE = Some(fmi2GetEventIndicators);
            /// fmi2GetContinuousStates
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetContinuousStates(
                c: fmi2Component,
                x: *mut fmi2Real,
                n: usize,
            ) -> fmi2Status {
                unsafe { me::get_continuous_states::<Model>(c, x, n) }
            }
            const _: fmi2GetContinuousStatesTYPE = Some(fmi2GetContinuousStates);
            /// fmi2GetNominalsOfContinuousStates
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetNominalsOfContinuousStates(
                c: fmi2Component,
                x: *mut fmi2Real,
                n: usize,
            ) -> fmi2Status {
                unsafe { me::get_nominals_of_continuous_states::<Model>(c, x, n) }
            }
            const _: fmi2GetNominalsOfContinuousStatesTYPE =
                Some(fmi2GetNominalsOfContinuousStates);
            /// fmi2SetRealInputDerivatives
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                o: *const fmi2Integer,
                v: *const fmi2Real,
            ) -> fmi2Status {
                unsafe { abi::set_real_input_derivatives::<Model>(c, vr, n, o, v) }
            }
            const _: fmi2SetRealInputDerivativesTYPE = Some(fmi2SetRealInputDerivatives);
            /// fmi2GetRealOutputDerivatives
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                o: *const fmi2Integer,
                v: *mut fmi2Real,
            ) -> fmi2Status {
                unsafe { abi::get_real_output_derivatives::<Model>(c, vr, n, o, v) }
            }
            const _: fmi2GetRealOutputDerivativesTYPE = Some(fmi2GetRealOutputDerivatives);
            /// fmi2DoStep
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DoStep(
                c: fmi2Component,
                t: fmi2Real,
                h: fmi2Real,
                n: fmi2Boolean,
            ) -> fmi2Status {
                unsafe { abi::do_step::<Model>(c, t, h, n) }
            }
            const _: fmi2DoStepTYPE = Some(fmi2DoStep);
            /// fmi2CancelStep
            #[no_mangle]
            pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
                unsafe { abi::cancel_step::<Model>(c) }
            }
            const _: fmi2CancelStepTYPE = Some(fmi2CancelStep);
            /// fmi2GetStatus
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStatus(
                c: fmi2Component,
                k: fmi2StatusKind,
                v: *mut fmi2Status,
            ) -> fmi2Status {
                unsafe { abi::get_status::<Model>(c, k, v) }
            }
            const _: fmi2GetStatusTYPE = Some(fmi2GetStatus);
            /// fmi2GetRealStatus
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealStatus(
                c: fmi2Component,
                k: fmi2StatusKind,
                v: *mut fmi2Real,
            ) -> fmi2Status {
                unsafe { abi::get_real_status::<Model>(c, k, v) }
            }
            const _: fmi2GetRealStatusTYPE = Some(fmi2GetRealStatus);
            /// fmi2GetIntegerStatus
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetIntegerStatus(
                c: fmi2Component,
                k: fmi2StatusKind,
                v: *mut fmi2Integer,
            ) -> fmi2Status {
                unsafe { abi::get_integer_status::<Model>(c, k, v) }
            }
            const _: fmi2GetIntegerStatusTYPE = Some(fmi2GetIntegerStatus);
            /// fmi2GetBooleanStatus
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBooleanStatus(
                c: fmi2Component,
                k: fmi2StatusKind,
                v: *mut fmi2Boolean,
            ) -> fmi2Status {
                unsafe { abi::get_boolean_status::<Model>(c, k, v) }
            }
            const _: fmi2GetBooleanStatusTYPE = Some(fmi2GetBooleanStatus);
            /// fmi2GetStringStatus
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStringStatus(
                c: fmi2Component,
                k: fmi2StatusKind,
                v: *mut fmi2String,
            ) -> fmi2Status {
                unsafe { abi::get_string_status::<Model>(c, k, v) }
            }
            const _: fmi2GetStringStatusTYPE = Some(fmi2GetStringStatus);
        }
        pub use fmi2_exports::*;
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::snapshot::{DecodeError, Decoder, Encoder};
    use crate::vars::{VarInfo, VariableStore};
    use crate::{Run, StepFailure};

    /// A variable table without variables, for the models of these tests.
    macro_rules! empty_table {
        ($name:ident, $id:literal, $guid:literal) => {
            #[derive(Clone, Copy, Default, Debug)]
            struct $name;
            impl VariableStore for $name {
                const VARIABLES: &'static [VarInfo] = &[];
                const INPUTS: &'static [u32] = &[];
                const OUTPUTS: &'static [u32] = &[];
                const MODEL_IDENTIFIER: &'static str = $id;
                const GUID: &'static str = $guid;
                const LOG_CATEGORIES: &'static [&'static str] =
                    &["logStatusError", "logStatusWarning", "logCalls", "logAll"];
                const DEFAULT_TOLERANCE: f64 = 1e-6;
                const CAN_INTERPOLATE_INPUTS: bool = false;
                const MAX_OUTPUT_DERIVATIVE_ORDER: u32 = 0;
                const PROVIDES_DIRECTIONAL_DERIVATIVE: bool = false;
                fn lookup(_: BaseType, _: u32) -> Option<&'static VarInfo> {
                    None
                }
                fn get_real(&self, _: u32) -> Option<f64> {
                    None
                }
                fn set_real(&mut self, _: u32, _: f64) -> bool {
                    false
                }
                fn get_integer(&self, _: u32) -> Option<i32> {
                    None
                }
                fn set_integer(&mut self, _: u32, _: i32) -> bool {
                    false
                }
                fn encode(&self, _: &mut Encoder) {}
                fn decode(_: &mut Decoder) -> Result<Self, DecodeError> {
                    Ok($name)
                }
            }
        };
    }

    empty_table!(NoVariables, "Panicking", "{panicking}");

    /// A model whose step panics, to prove the guard at the C boundary.
    #[derive(Clone)]
    struct Panicking(NoVariables);
    impl Model for Panicking {
        type Variables = NoVariables;
        fn new() -> Self {
            Panicking(NoVariables)
        }
        fn variables(&self) -> &NoVariables {
            &self.0
        }
        fn variables_mut(&mut self) -> &mut NoVariables {
            &mut self.0
        }
        fn validate(_: &NoVariables) -> Result<(), String> {
            Ok(())
        }
        fn initialize(&mut self, _: &Run) {}
        fn output(&self, _: &Run, _: u32) -> f64 {
            f64::NAN
        }
        fn do_step(&mut self, _: &Run, _: f64) -> Result<(), StepFailure> {
            panic!("deliberate panic in do_step")
        }
        fn encode(&self, _: &mut Encoder) {}
        fn decode(_: &mut Decoder, _: bool) -> Result<Self, DecodeError> {
            Ok(Panicking(NoVariables))
        }
    }

    // A second model with another GUID whose values count themselves, so that a test
    // sees every clone (an FMU state holds one) freed.
    empty_table!(OtherVariables, "Counted", "{counted}");

    static LIVE: std::sync::atomic::AtomicIsize = std::sync::atomic::AtomicIsize::new(0);

    struct Counted(OtherVariables);
    impl Clone for Counted {
        fn clone(&self) -> Self {
            Counted::new()
        }
    }
    impl Drop for Counted {
        fn drop(&mut self) {
            LIVE.fetch_sub(1, std::sync::atomic::Ordering::SeqCst);
        }
    }
    impl Model for Counted {
        type Variables = OtherVariables;
        fn new() -> Self {
            LIVE.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
            Counted(OtherVariables)
        }
        fn variables(&self) -> &OtherVariables {
            &self.0
        }
        fn variables_mut(&mut self) -> &mut OtherVariables {
            &mut self.0
        }
        fn validate(_: &OtherVariables) -> Result<(), String> {
            Ok(())
        }
        fn initialize(&mut self, _: &Run) {}
        fn output(&self, _: &Run, _: u32) -> f64 {
            f64::NAN
        }
        fn do_step(&mut self, _: &Run, _: f64) -> Result<(), StepFailure> {
            Ok(())
        }
        fn encode(&self, _: &mut Encoder) {}
        fn decode(_: &mut Decoder, _: bool) -> Result<Self, DecodeError> {
            Ok(Counted::new())
        }
    }

    const CALLBACKS: fmi2CallbackFunctions = fmi2CallbackFunctions {
        logger: None,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: ptr::null_mut(),
    };

    unsafe fn new<M: Model>() -> fmi2Component {
        let guid = CString::new(<M::Variables as VariableStore>::GUID).unwrap();
        let c = unsafe {
            instantiate::<M>(
                c"i".as_ptr(),
                fmi2Type_fmi2CoSimulation,
                guid.as_ptr(),
                ptr::null(),
                &CALLBACKS,
                0,
                0,
            )
        };
        assert!(!c.is_null());
        c
    }

    unsafe fn state_of<M: Model>(c: fmi2Component) -> fmi2FMUstate {
        let mut s: fmi2FMUstate = ptr::null_mut();
        assert_eq!(unsafe { get_fmu_state::<M>(c, &mut s) }, fmi2Status_fmi2OK);
        s
    }

    /// Both FMUs of a coupled run live in one process: each refuses the other's
    /// instance and FMU state, and an FMU state of another instance of the same FMU.
    #[test]
    fn foreign_handles_are_refused() {
        const E: fmi2Status = fmi2Status_fmi2Error;
        unsafe {
            let (a, b, b2) = (new::<Panicking>(), new::<Counted>(), new::<Counted>());
            assert_eq!(enter_initialization_mode::<Counted>(a), E);
            assert_eq!(enter_initialization_mode::<Panicking>(b), E);
            let sa = state_of::<Panicking>(a);
            let sb = state_of::<Counted>(b);
            assert_eq!(set_fmu_state::<Counted>(b, sa), E);
            assert_eq!(
                set_fmu_state::<Counted>(b2, sb),
                E,
                "another instance's state"
            );
            let mut n = 0usize;
            assert_eq!(serialized_fmu_state_size::<Counted>(b, sa, &mut n), E);
            let mut p = sa;
            assert_eq!(free_fmu_state::<Counted>(b, &mut p), E);
            assert_eq!(p, sa, "a refused fmi2FreeFMUstate keeps the handle");
            // A handle that is no FMU's at all: eight bytes, nothing after them.
            let junk = Box::into_raw(Box::new(0x5742_4f47_4945_4931u64));
            assert_eq!(enter_initialization_mode::<Counted>(junk.cast()), E);
            assert_eq!(set_fmu_state::<Counted>(b, junk.cast()), E);
            free_instance::<Counted>(junk.cast());
            drop(Box::from_raw(junk));
            // Each still works as itself.
            assert_eq!(set_fmu_state::<Counted>(b, sb), fmi2Status_fmi2OK);
            assert_eq!(enter_initialization_mode::<Counted>(b), fmi2Status_fmi2OK);
            assert_eq!(enter_initialization_mode::<Panicking>(a), fmi2Status_fmi2OK);
            for c in [b, b2] {
                free_instance::<Counted>(c);
            }
            free_instance::<Panicking>(a);
        }
    }

    /// fmi2FreeInstance frees the FMU states the importer did not free.
    #[test]
    fn free_instance_frees_the_states_it_handed_out() {
        unsafe {
            let c = new::<Counted>();
            let mut kept = state_of::<Counted>(c);
            let _left = [state_of::<Counted>(c), state_of::<Counted>(c)];
            assert_eq!(free_fmu_state::<Counted>(c, &mut kept), fmi2Status_fmi2OK);
            assert!(kept.is_null());
            free_instance::<Counted>(c);
        }
        assert_eq!(
            LIVE.load(std::sync::atomic::Ordering::SeqCst),
            0,
            "models leaked"
        );
    }

    /// A model whose calculated parameter q = 1/p is infinite for the legal p = 0, to
    /// prove that no call serves it, stores it or serializes it.
    #[derive(Clone, Copy, Debug)]
    struct Reciprocal {
        p: f64,
        q: f64,
    }
    impl Default for Reciprocal {
        fn default() -> Self {
            Reciprocal { p: 1.0, q: 1.0 }
        }
    }
    const RECIPROCAL: [VarInfo; 2] = [
        VarInfo {
            index: 1,
            name: "p",
            value_reference: 1,
            base_type: BaseType::Real,
            causality: crate::vars::Causality::Parameter,
            variability: crate::vars::Variability::Fixed,
            start: Some(1.0),
            min: Some(0.0),
            max: None,
            items: &[],
            unit: "",
            description: "",
            derivative_of: None,
        },
        VarInfo {
            index: 2,
            name: "q",
            value_reference: 2,
            base_type: BaseType::Real,
            causality: crate::vars::Causality::CalculatedParameter,
            variability: crate::vars::Variability::Fixed,
            start: None,
            min: None,
            max: None,
            items: &[],
            unit: "",
            description: "",
            derivative_of: None,
        },
    ];
    impl VariableStore for Reciprocal {
        const VARIABLES: &'static [VarInfo] = &RECIPROCAL;
        const INPUTS: &'static [u32] = &[];
        const OUTPUTS: &'static [u32] = &[];
        const MODEL_IDENTIFIER: &'static str = "Reciprocal";
        const GUID: &'static str = "{reciprocal}";
        const LOG_CATEGORIES: &'static [&'static str] =
            &["logStatusError", "logStatusWarning", "logCalls", "logAll"];
        const DEFAULT_TOLERANCE: f64 = 1e-6;
        const CAN_INTERPOLATE_INPUTS: bool = false;
        const MAX_OUTPUT_DERIVATIVE_ORDER: u32 = 0;
        const PROVIDES_DIRECTIONAL_DERIVATIVE: bool = false;
        fn lookup(t: BaseType, vr: u32) -> Option<&'static VarInfo> {
            RECIPROCAL
                .iter()
                .find(|i| i.base_type == t && i.value_reference == vr)
        }
        fn get_real(&self, vr: u32) -> Option<f64> {
            match vr {
                1 => Some(self.p),
                2 => Some(self.q),
                _ => None,
            }
        }
        fn set_real(&mut self, vr: u32, v: f64) -> bool {
            match vr {
                1 => self.p = v,
                2 => self.q = v,
                _ => return false,
            }
            true
        }
        fn get_integer(&self, _: u32) -> Option<i32> {
            None
        }
        fn set_integer(&mut self, _: u32, _: i32) -> bool {
            false
        }
        fn encode(&self, e: &mut Encoder) {
            e.f64(self.p);
            e.f64(self.q);
        }
        fn decode(d: &mut Decoder) -> Result<Self, DecodeError> {
            Ok(Reciprocal {
                p: d.f64("p")?,
                q: d.f64("q")?,
            })
        }
    }
    #[derive(Clone)]
    struct ReciprocalModel(Reciprocal);
    impl Model for ReciprocalModel {
        type Variables = Reciprocal;
        fn new() -> Self {
            ReciprocalModel(Reciprocal::default())
        }
        fn variables(&self) -> &Reciprocal {
            &self.0
        }
        fn variables_mut(&mut self) -> &mut Reciprocal {
            &mut self.0
        }
        fn validate(_: &Reciprocal) -> Result<(), String> {
            Ok(())
        }
        fn initialize(&mut self, _: &Run) {
            self.0.q = 1.0 / self.0.p;
        }
        fn output(&self, _: &Run, _: u32) -> f64 {
            f64::NAN
        }
        fn do_step(&mut self, _: &Run, _: f64) -> Result<(), StepFailure> {
            Ok(())
        }
        fn encode(&self, e: &mut Encoder) {
            self.0.encode(e);
        }
        fn decode(d: &mut Decoder, _: bool) -> Result<Self, DecodeError> {
            let mut v = Reciprocal::decode(d)?;
            v.q = 1.0 / v.p;
            Ok(ReciprocalModel(v))
        }
    }

    /// A legal parameter value whose calculated value is inf: reading it is refused and
    /// changes nothing, the state it leaves serializes and deserializes, and the run
    /// cannot start with it.
    #[test]
    fn a_non_finite_calculated_value_is_neither_served_nor_stored() {
        type R = ReciprocalModel;
        let serialized = |c| unsafe {
            let s = state_of::<R>(c);
            let mut n = 0usize;
            assert_eq!(
                serialized_fmu_state_size::<R>(c, s, &mut n),
                fmi2Status_fmi2OK
            );
            let mut buf = vec![0u8; n];
            assert_eq!(
                serialize_fmu_state::<R>(c, s, buf.as_mut_ptr().cast(), n),
                fmi2Status_fmi2OK
            );
            let mut back: fmi2FMUstate = ptr::null_mut();
            assert_eq!(
                deserialize_fmu_state::<R>(c, buf.as_ptr().cast(), n, &mut back),
                fmi2Status_fmi2OK,
                "the FMU refused its own serialization"
            );
            buf
        };
        unsafe {
            let c = new::<R>();
            assert_eq!(enter_initialization_mode::<R>(c), fmi2Status_fmi2OK);
            assert_eq!(
                set_real::<R>(c, [1].as_ptr(), 1, [0.0].as_ptr()),
                fmi2Status_fmi2OK
            );
            let before = serialized(c);
            let mut q = 7.0;
            assert_eq!(
                get_real::<R>(c, [2].as_ptr(), 1, &mut q),
                fmi2Status_fmi2Error
            );
            assert_eq!(q, 7.0, "a refused fmi2GetReal wrote a value");
            assert_eq!(
                serialized(c),
                before,
                "a refused fmi2GetReal changed the state"
            );
            assert_eq!(exit_initialization_mode::<R>(c), fmi2Status_fmi2Error);
            assert_eq!(
                set_real::<R>(c, [1].as_ptr(), 1, [4.0].as_ptr()),
                fmi2Status_fmi2OK
            );
            assert_eq!(get_real::<R>(c, [2].as_ptr(), 1, &mut q), fmi2Status_fmi2OK);
            assert_eq!(q, 0.25);
            free_instance::<R>(c);
        }
    }

    #[test]
    fn a_panic_becomes_fmi2_fatal_and_only_free_instance_remains() {
        let callbacks = fmi2CallbackFunctions {
            logger: None,
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: ptr::null_mut(),
        };
        let guid = CString::new(NoVariables::GUID).unwrap();
        unsafe {
            let c = instantiate::<Panicking>(
                c"p".as_ptr(),
                fmi2Type_fmi2CoSimulation,
                guid.as_ptr(),
                ptr::null(),
                &callbacks,
                0,
                0,
            );
            assert!(!c.is_null());
            assert_eq!(
                setup_experiment::<Panicking>(c, 0, 0.0, 0.0, 0, 0.0),
                fmi2Status_fmi2OK
            );
            assert_eq!(enter_initialization_mode::<Panicking>(c), fmi2Status_fmi2OK);
            assert_eq!(exit_initialization_mode::<Panicking>(c), fmi2Status_fmi2OK);
            assert_eq!(do_step::<Panicking>(c, 0.0, 0.1, 0), fmi2Status_fmi2Fatal);
            // Fatal: everything but fmi2FreeInstance is refused.
            assert_eq!(do_step::<Panicking>(c, 0.0, 0.1, 0), fmi2Status_fmi2Error);
            assert_eq!(reset::<Panicking>(c), fmi2Status_fmi2Error);
            free_instance::<Panicking>(c);
        }
    }
}
