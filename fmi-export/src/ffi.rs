//! The C boundary: FMI 2.0 types, argument checks, `catch_unwind`, and the [`export_fmu!`] macro
//! that exports every `fmi2*` function of the co-simulation interface for a model.
//!
//! Every function here converts its C arguments (checking NULL pointers and enum values) and calls
//! the safe [`Instance`] method; a panic is caught, logged and answered with `fmi2Fatal`.
//!
//! [`export_fmu!`]: crate::export_fmu

use std::cell::{Cell, RefCell};
use std::ffi::{CStr, CString, c_char, c_int, c_uint, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Once;

use crate::instance::{FmuType, Instance, Log, StatusKind};
use crate::model::Model;
use crate::snapshot::Snapshot;
use crate::{Status, fsm};

pub type Fmi2Component = *mut c_void;
pub type Fmi2String = *const c_char;
pub type Fmi2Boolean = c_int;
pub type Fmi2Status = c_int;
pub type Fmi2ValueReference = c_uint;
pub type Fmi2FmuState = *mut c_void;

pub const FMI2_TRUE: Fmi2Boolean = 1;
pub const FMI2_FALSE: Fmi2Boolean = 0;

/// `fmi2CallbackLogger`: variadic, with a printf format.
pub type Fmi2CallbackLogger = unsafe extern "C" fn(
    environment: *mut c_void,
    instance_name: Fmi2String,
    status: Fmi2Status,
    category: Fmi2String,
    message: Fmi2String,
    ...
);

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub struct Fmi2CallbackFunctions {
    pub logger: Option<Fmi2CallbackLogger>,
    pub allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    pub free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    pub step_finished: Option<unsafe extern "C" fn(*mut c_void, Fmi2Status)>,
    pub component_environment: *mut c_void,
}

/// The importer's logger, with the instance name copied at instantiation.
struct CLogger {
    logger: Option<Fmi2CallbackLogger>,
    environment: *mut c_void,
    instance_name: CString,
}

/// Replaces interior NUL bytes so that any message can cross as a C string.
fn c_string(text: &str) -> CString {
    CString::new(text.replace('\0', "\\0")).expect("NUL bytes were replaced")
}

impl Log for CLogger {
    fn log(&self, status: Status, category: &str, message: &str) {
        if let Some(logger) = self.logger {
            let category = c_string(category);
            let message = c_string(message);
            // SAFETY: the importer's logger takes a printf format; the message is passed as the
            // argument of "%s", never as the format itself.
            unsafe {
                logger(
                    self.environment,
                    self.instance_name.as_ptr(),
                    status as Fmi2Status,
                    category.as_ptr(),
                    c"%s".as_ptr(),
                    message.as_ptr(),
                );
            }
        }
    }
}

/// The start of every handle this exporter hands out, the same in every model's library: a tag
/// naming the model, and the importer's logger. A function of one model that is given another
/// model's component (two FMUs in one process, a confused master) recognises it by the tag and
/// refuses it through that component's own logger, instead of reading it as its own type.
#[repr(C)]
struct Header {
    /// [`FAMILY`] in the upper 32 bits, the model's tag ([`tag`]) in the lower; 0 once freed.
    tag: u64,
    logger: Option<Fmi2CallbackLogger>,
    environment: *mut c_void,
    /// NUL-terminated, owned by the handle.
    instance_name: *const c_char,
    /// NUL-terminated model identifier, owned by the handle.
    model: *const c_char,
}

/// One instance behind an `fmi2Component`: the header, the instance, and every FMU state made
/// by it (freed with it, as FMI 2.0 has `fmi2FreeInstance` free all the memory the FMU
/// allocated).
#[repr(C)]
struct Handle<M: Model> {
    header: Header,
    instance_name: CString,
    model: CString,
    /// The live FMU states of this instance (from `fmi2GetFMUstate` and
    /// `fmi2DeSerializeFMUstate`, not yet freed).
    states: Vec<*mut Snapshot<M>>,
    instance: Instance<M>,
}

impl<M: Model> Drop for Handle<M> {
    fn drop(&mut self) {
        for state in self.states.drain(..) {
            // SAFETY: every pointer in `states` came from Box::into_raw and is freed only here
            // or in `free_fmu_state`, which removes it from `states` first.
            drop(unsafe { Box::from_raw(state) });
        }
    }
}

impl<M: Model> Handle<M> {
    fn owns(&self, state: *mut c_void) -> bool {
        self.states.contains(&state.cast())
    }

    fn reject(&mut self, function: &str, message: &str) -> Status {
        self.instance.reject(function, message)
    }
}

/// Upper half of every tag: "FJR2".
const FAMILY: u64 = 0x464a_5232 << 32;

/// The handle tag of model `M`: [`FAMILY`] and [`model_tag`] of its identifier.
fn tag<M: Model>() -> u64 {
    FAMILY | u64::from(model_tag::<M>("/"))
}

/// The lower half of a handle tag, shared by the FMI 2.0 and 3.0 handles: an FNV-1a hash of the
/// model's identifier, a separator naming the standard and this layer's version (so that
/// libraries built from another version of the layer do not take each other's handles either);
/// never 0, which marks a freed handle.
pub(crate) fn model_tag<M: Model>(separator: &str) -> u32 {
    let hash = [M::MODEL_IDENTIFIER, separator, env!("CARGO_PKG_VERSION")]
        .iter()
        .flat_map(|s| s.bytes())
        .fold(0x811c_9dc5_u32, |h, b| {
            (h ^ u32::from(b)).wrapping_mul(0x0100_0193)
        });
    hash.max(1)
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

thread_local! {
    /// Set while this thread runs model code for an FMI call: a panic then goes to the FMI
    /// logger only.
    static IN_FMI_CALL: Cell<bool> = const { Cell::new(false) };
    /// Where the last panic inside an FMI call happened (`file:line`), for the logged message.
    static PANIC_LOCATION: RefCell<String> = const { RefCell::new(String::new()) };
}

/// Replaces Rust's default panic hook (which writes to the importer's stderr, with a backtrace
/// when `RUST_BACKTRACE` is set) for panics inside FMI calls: they are caught at the boundary
/// and reported through the FMI logger instead. Panics elsewhere in the process (of code that
/// shares this library's standard library, such as tests) still go to the previous hook.
fn quiet_panics() {
    static INSTALL: Once = Once::new();
    INSTALL.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if IN_FMI_CALL.with(Cell::get) {
                let location = info
                    .location()
                    .map(|l| format!("{}:{}", l.file(), l.line()))
                    .unwrap_or_default();
                PANIC_LOCATION.with(|p| *p.borrow_mut() = location);
            } else {
                previous(info);
            }
        }));
    });
}

/// Runs `body` with panics caught and kept off stderr; `Err` holds the panic's message.
pub(crate) fn guarded<T>(body: impl FnOnce() -> T) -> Result<T, String> {
    quiet_panics();
    let outer = IN_FMI_CALL.with(|f| f.replace(true));
    let result = catch_unwind(AssertUnwindSafe(body));
    IN_FMI_CALL.with(|f| f.set(outer));
    result.map_err(|payload| {
        let message = panic_message(payload.as_ref());
        let location = PANIC_LOCATION.with(|p| std::mem::take(&mut *p.borrow_mut()));
        if location.is_empty() {
            message
        } else {
            format!("{message} (at {location})")
        }
    })
}

/// Logs through a header's logger (the component's own, also for another model's component).
///
/// # Safety
/// The header's pointers must be valid, as in a live handle of this exporter.
unsafe fn log_to(header: &Header, status: Status, message: &str) {
    if let Some(logger) = header.logger {
        let category = if status == Status::Fatal {
            c"logStatusFatal"
        } else {
            c"logStatusError"
        };
        let message = c_string(message);
        // SAFETY: as in CLogger::log; the name is a live NUL-terminated string of the handle.
        unsafe {
            logger(
                header.environment,
                header.instance_name,
                status as Fmi2Status,
                category.as_ptr(),
                c"%s".as_ptr(),
                message.as_ptr(),
            );
        }
    }
}

/// The handle of model `M` behind `component`, or `None` (with the reason logged where there
/// is a logger to log to) for NULL, a freed component, or another model's component.
///
/// # Safety
/// `component` must be NULL or a pointer returned by an `fmi2Instantiate` of this exporter (of
/// any model) and not yet freed.
unsafe fn handle<'a, M: Model>(
    component: Fmi2Component,
    function: &str,
) -> Option<&'a mut Handle<M>> {
    if component.is_null() {
        return None;
    }
    // SAFETY: by the contract, every live component of this exporter starts with a Header.
    let header = unsafe { &*component.cast::<Header>() };
    if header.tag == tag::<M>() {
        // SAFETY: the tag says this is a Handle<M>.
        return Some(unsafe { &mut *component.cast::<Handle<M>>() });
    }
    if header.tag & !0xffff_ffff == FAMILY {
        let model = unsafe { CStr::from_ptr(header.model) }.to_string_lossy();
        unsafe {
            log_to(
                header,
                Status::Error,
                &format!(
                    "{function}: the component is an instance of `{model}`, not of `{}`: it was \
                     passed to another FMU's functions",
                    M::MODEL_IDENTIFIER
                ),
            );
        }
    }
    None
}

/// Runs `body` on the handle behind `component`, catching panics.
///
/// # Safety
/// See [`handle`].
unsafe fn with_handle<M: Model>(
    component: Fmi2Component,
    function: &str,
    body: impl FnOnce(&mut Handle<M>) -> Status,
) -> Fmi2Status {
    let Some(handle) = (unsafe { handle::<M>(component, function) }) else {
        return Status::Error as Fmi2Status;
    };
    let handle_ptr: *mut Handle<M> = handle;
    // SAFETY (both closures): the handle is live for the whole call; the second closure runs
    // only after the first has unwound.
    match guarded(|| body(unsafe { &mut *handle_ptr })) {
        Ok(status) => status as Fmi2Status,
        Err(message) => {
            let instance = unsafe { &mut (*handle_ptr).instance };
            let _ = guarded(|| instance.panicked(function, &message));
            Status::Fatal as Fmi2Status
        }
    }
}

/// Runs `body` on the instance behind `component`, catching panics.
///
/// # Safety
/// See [`handle`].
unsafe fn with<M: Model>(
    component: Fmi2Component,
    function: &str,
    body: impl FnOnce(&mut Instance<M>) -> Status,
) -> Fmi2Status {
    unsafe { with_handle::<M>(component, function, |h| body(&mut h.instance)) }
}

/// A slice from a C array, or `None` when the pointer is NULL but the length is not zero.
///
/// # Safety
/// A non-NULL `pointer` must point to `len` valid elements.
unsafe fn slice<'a, T>(pointer: *const T, len: usize) -> Option<&'a [T]> {
    if len == 0 {
        Some(&[])
    } else if pointer.is_null() {
        None
    } else {
        Some(unsafe { std::slice::from_raw_parts(pointer, len) })
    }
}

/// A mutable slice from a C array, or `None` when the pointer is NULL but the length is not zero.
///
/// # Safety
/// A non-NULL `pointer` must point to `len` valid, writable elements.
unsafe fn slice_mut<'a, T>(pointer: *mut T, len: usize) -> Option<&'a mut [T]> {
    if len == 0 {
        Some(&mut [])
    } else if pointer.is_null() {
        None
    } else {
        Some(unsafe { std::slice::from_raw_parts_mut(pointer, len) })
    }
}

/// # Safety
/// `text` must be NULL or a NUL-terminated string.
unsafe fn text<'a>(text: Fmi2String) -> Option<&'a str> {
    unsafe { c_text(text) }.ok().flatten()
}

/// A string argument: `Ok(None)` when NULL, `Err(())` when it is not UTF-8 (so that a caller can
/// tell "missing" from "unreadable" and say which).
///
/// # Safety
/// `text` must be NULL or a NUL-terminated string.
unsafe fn c_text<'a>(text: Fmi2String) -> Result<Option<&'a str>, ()> {
    if text.is_null() {
        Ok(None)
    } else {
        unsafe { CStr::from_ptr(text) }
            .to_str()
            .map(Some)
            .map_err(|_| ())
    }
}

pub use crate::resource_uri::resource_path;

pub fn types_platform() -> Fmi2String {
    c"default".as_ptr()
}

pub fn version() -> Fmi2String {
    c"2.0".as_ptr()
}

/// `fmi2Instantiate`.
///
/// # Safety
/// Pointer arguments must be NULL or valid as the FMI 2.0 standard describes them.
pub unsafe fn instantiate<M: Model>(
    instance_name: Fmi2String,
    fmu_type: c_int,
    guid: Fmi2String,
    resource_location: Fmi2String,
    functions: *const Fmi2CallbackFunctions,
    _visible: Fmi2Boolean,
    logging_on: Fmi2Boolean,
) -> Fmi2Component {
    if functions.is_null() {
        return std::ptr::null_mut();
    }
    // SAFETY: non-NULL, and an fmi2CallbackFunctions by the standard; copied, not kept.
    let functions = unsafe { &*functions };
    // The logger gets the name as given (lossily if it is not UTF-8); it is checked below.
    let raw_name = (!instance_name.is_null()).then(|| unsafe { CStr::from_ptr(instance_name) });
    let logger = CLogger {
        logger: functions.logger,
        environment: functions.component_environment,
        instance_name: raw_name
            .map(|name| c_string(&name.to_string_lossy()))
            .unwrap_or_default(),
    };
    let result = guarded(|| {
        let refuse = |why: &str| {
            logger.log(
                Status::Error,
                "logStatusError",
                &format!("fmi2Instantiate: {why}"),
            );
            None
        };
        let name = match raw_name.map(CStr::to_str) {
            None => return refuse("the instance name is NULL"),
            Some(Err(_)) => return refuse("the instance name is not valid UTF-8"),
            Some(Ok(name)) => name,
        };
        let guid = match unsafe { c_text(guid) } {
            Ok(Some(guid)) => guid,
            Ok(None) => return refuse("the GUID is NULL"),
            Err(()) => return refuse("the GUID is not valid UTF-8"),
        };
        let fmu_type = match fmu_type {
            0 => FmuType::ModelExchange,
            1 => FmuType::CoSimulation,
            other => {
                logger.log(
                    Status::Error,
                    "logStatusError",
                    &format!("fmi2Instantiate: unknown fmuType {other}"),
                );
                return None;
            }
        };
        let location = match unsafe { c_text(resource_location) } {
            Ok(location) => location,
            // Not ignored: falling back to the default resources would hide the importer's error.
            Err(()) => {
                return refuse(
                    "the resource location is not valid UTF-8 (a URI is ASCII: percent-encode the path)",
                );
            }
        };
        let resources = match location {
            None | Some("") => None,
            Some(uri) => {
                match resource_path(uri) {
                    Some(path) => Some(path),
                    None => {
                        logger.log(
                        Status::Error,
                        "logStatusError",
                        &format!("fmi2Instantiate: the resource location `{uri}` is not a local file URI"),
                    );
                        return None;
                    }
                }
            }
        };
        let logger = Box::new(CLogger {
            logger: logger.logger,
            environment: logger.environment,
            instance_name: logger.instance_name.clone(),
        });
        Instance::<M>::instantiate(
            name,
            fmu_type,
            guid,
            resources.as_deref(),
            logging_on != FMI2_FALSE,
            logger,
        )
        .ok()
    });
    match result {
        Ok(Some(instance)) => {
            let instance_name = logger.instance_name.clone();
            let model = c_string(instance.model_identifier());
            let mut handle = Box::new(Handle {
                header: Header {
                    tag: tag::<M>(),
                    logger: logger.logger,
                    environment: logger.environment,
                    instance_name: std::ptr::null(),
                    model: std::ptr::null(),
                },
                instance_name,
                model,
                states: Vec::new(),
                instance,
            });
            handle.header.instance_name = handle.instance_name.as_ptr();
            handle.header.model = handle.model.as_ptr();
            Box::into_raw(handle).cast()
        }
        Ok(None) => std::ptr::null_mut(),
        Err(message) => {
            logger.log(
                Status::Fatal,
                "logStatusFatal",
                &format!("fmi2Instantiate: internal error (panic): {message}"),
            );
            std::ptr::null_mut()
        }
    }
}

/// `fmi2FreeInstance`.
///
/// # Safety
/// `component` must be NULL or a live instance of this exporter. Frees the instance and every
/// FMU state it made that was not freed yet.
pub unsafe fn free_instance<M: Model>(component: Fmi2Component) {
    let Some(handle) = (unsafe { handle::<M>(component, "fmi2FreeInstance") }) else {
        return;
    };
    handle.header.tag = 0;
    let handle: *mut Handle<M> = handle;
    let _ = guarded(|| drop(unsafe { Box::from_raw(handle) }));
}

/// # Safety
/// See [`with`]; `categories` must hold `n` strings.
pub unsafe fn set_debug_logging<M: Model>(
    c: Fmi2Component,
    logging_on: Fmi2Boolean,
    n: usize,
    categories: *const Fmi2String,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2SetDebugLogging", |instance| {
            let Some(pointers) = slice(categories, n) else {
                return instance.reject("fmi2SetDebugLogging", "categories is NULL");
            };
            let mut names = Vec::with_capacity(n);
            for &pointer in pointers {
                match text(pointer) {
                    Some(name) => names.push(name),
                    None => {
                        return instance
                            .reject("fmi2SetDebugLogging", "a category is NULL or not UTF-8");
                    }
                }
            }
            instance.set_debug_logging(logging_on != FMI2_FALSE, &names)
        })
    }
}

/// # Safety
/// See [`with`].
pub unsafe fn setup_experiment<M: Model>(
    c: Fmi2Component,
    tolerance_defined: Fmi2Boolean,
    tolerance: f64,
    start_time: f64,
    stop_time_defined: Fmi2Boolean,
    stop_time: f64,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2SetupExperiment", |instance| {
            instance.setup_experiment(
                (tolerance_defined != FMI2_FALSE).then_some(tolerance),
                start_time,
                (stop_time_defined != FMI2_FALSE).then_some(stop_time),
            )
        })
    }
}

/// # Safety
/// See [`with`].
pub unsafe fn enter_initialization_mode<M: Model>(c: Fmi2Component) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2EnterInitializationMode", |i| {
            i.enter_initialization_mode()
        })
    }
}

/// # Safety
/// See [`with`].
pub unsafe fn exit_initialization_mode<M: Model>(c: Fmi2Component) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2ExitInitializationMode", |i| {
            i.exit_initialization_mode()
        })
    }
}

/// # Safety
/// See [`with`].
pub unsafe fn terminate<M: Model>(c: Fmi2Component) -> Fmi2Status {
    unsafe { with::<M>(c, "fmi2Terminate", |i| i.terminate()) }
}

/// # Safety
/// See [`with`].
pub unsafe fn reset<M: Model>(c: Fmi2Component) -> Fmi2Status {
    unsafe { with::<M>(c, "fmi2Reset", |i| i.reset()) }
}

macro_rules! null_arguments {
    ($instance:ident, $function:literal) => {
        return $instance.reject($function, "a pointer argument is NULL")
    };
}

/// # Safety
/// See [`with`]; arrays must hold `n` elements.
pub unsafe fn get_real<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *mut f64,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetReal", |instance| {
            match (slice(vr, n), slice_mut(value, n)) {
                (Some(vr), Some(value)) => instance.get_real(vr, value),
                _ => null_arguments!(instance, "fmi2GetReal"),
            }
        })
    }
}

/// # Safety
/// See [`with`]; arrays must hold `n` elements.
pub unsafe fn get_integer<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *mut c_int,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetInteger", |instance| {
            match (slice(vr, n), slice_mut(value, n)) {
                (Some(vr), Some(value)) => instance.get_integer(vr, value),
                _ => null_arguments!(instance, "fmi2GetInteger"),
            }
        })
    }
}

/// # Safety
/// See [`with`]; arrays must hold `n` elements.
pub unsafe fn get_boolean<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *mut Fmi2Boolean,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetBoolean", |instance| {
            match (slice(vr, n), slice_mut(value, n)) {
                (Some(vr), Some(value)) => {
                    let mut buffer = vec![false; n];
                    let status = instance.get_boolean(vr, &mut buffer);
                    if status < Status::Error {
                        for (slot, b) in value.iter_mut().zip(buffer) {
                            *slot = if b { FMI2_TRUE } else { FMI2_FALSE };
                        }
                    }
                    status
                }
                _ => null_arguments!(instance, "fmi2GetBoolean"),
            }
        })
    }
}

/// # Safety
/// See [`with`]; arrays must hold `n` elements.
pub unsafe fn get_string<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *mut Fmi2String,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetString", |instance| {
            match (slice(vr, n), slice_mut(value, n)) {
                // No model has String variables, so no string is ever handed out (a model that
                // had some would keep the CStrings in the instance until the next call).
                (Some(vr), Some(_)) => instance.get_string(vr),
                _ => null_arguments!(instance, "fmi2GetString"),
            }
        })
    }
}

/// # Safety
/// See [`with`]; arrays must hold `n` elements.
pub unsafe fn set_real<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *const f64,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2SetReal", |instance| {
            match (slice(vr, n), slice(value, n)) {
                (Some(vr), Some(value)) => instance.set_real(vr, value),
                _ => null_arguments!(instance, "fmi2SetReal"),
            }
        })
    }
}

/// # Safety
/// See [`with`]; arrays must hold `n` elements.
pub unsafe fn set_integer<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *const c_int,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2SetInteger", |instance| {
            match (slice(vr, n), slice(value, n)) {
                (Some(vr), Some(value)) => instance.set_integer(vr, value),
                _ => null_arguments!(instance, "fmi2SetInteger"),
            }
        })
    }
}

/// # Safety
/// See [`with`]; arrays must hold `n` elements.
pub unsafe fn set_boolean<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *const Fmi2Boolean,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2SetBoolean", |instance| {
            match (slice(vr, n), slice(value, n)) {
                (Some(vr), Some(value)) => {
                    let values: Vec<bool> = value.iter().map(|&b| b != FMI2_FALSE).collect();
                    instance.set_boolean(vr, &values)
                }
                _ => null_arguments!(instance, "fmi2SetBoolean"),
            }
        })
    }
}

/// # Safety
/// See [`with`]; arrays must hold `n` elements.
pub unsafe fn set_string<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *const Fmi2String,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2SetString", |instance| {
            match (slice(vr, n), slice(value, n)) {
                (Some(vr), Some(_)) => instance.set_string(vr),
                _ => null_arguments!(instance, "fmi2SetString"),
            }
        })
    }
}

/// Refuses a state pointer this instance did not make (or that was freed).
fn foreign_state<M: Model>(handle: &mut Handle<M>, function: &str) -> Status {
    handle.instance.reject(
        function,
        "the FMU state was not made by this instance with fmi2GetFMUstate or \
         fmi2DeSerializeFMUstate, or it was freed",
    )
}

/// # Safety
/// See [`with`]; `state` must be writable and point to NULL or to a state of this instance.
pub unsafe fn get_fmu_state<M: Model>(c: Fmi2Component, state: *mut Fmi2FmuState) -> Fmi2Status {
    unsafe {
        with_handle::<M>(c, "fmi2GetFMUstate", |handle| {
            if state.is_null() {
                null_arguments!(handle, "fmi2GetFMUstate");
            }
            if !(*state).is_null() && !handle.owns(*state) {
                return foreign_state(handle, "fmi2GetFMUstate");
            }
            let mut existing = if (*state).is_null() {
                None
            } else {
                // Taken out of the registry while the instance writes it, put back below.
                handle.states.retain(|&p| p != (*state).cast());
                Some(Box::from_raw((*state).cast::<Snapshot<M>>()))
            };
            let status = handle.instance.get_fmu_state(&mut existing);
            if let Some(snapshot) = existing {
                let pointer = Box::into_raw(snapshot);
                handle.states.push(pointer);
                *state = pointer.cast();
            }
            status
        })
    }
}

/// # Safety
/// See [`with`]; `state` must be a state of this instance.
pub unsafe fn set_fmu_state<M: Model>(c: Fmi2Component, state: Fmi2FmuState) -> Fmi2Status {
    unsafe {
        with_handle::<M>(c, "fmi2SetFMUstate", |handle| {
            if state.is_null() {
                null_arguments!(handle, "fmi2SetFMUstate");
            }
            if !handle.owns(state) {
                return foreign_state(handle, "fmi2SetFMUstate");
            }
            handle.instance.set_fmu_state(&*state.cast::<Snapshot<M>>())
        })
    }
}

/// `fmi2FreeFMUstate`; also after `fmi2Fatal`, so that every state can be released.
///
/// # Safety
/// See [`with`]; `state` must point to NULL or to a state of this instance.
pub unsafe fn free_fmu_state<M: Model>(c: Fmi2Component, state: *mut Fmi2FmuState) -> Fmi2Status {
    unsafe {
        with_handle::<M>(c, "fmi2FreeFMUstate", |handle| {
            if state.is_null() {
                null_arguments!(handle, "fmi2FreeFMUstate");
            }
            if (*state).is_null() {
                return handle.instance.free_fmu_state();
            }
            if !handle.owns(*state) {
                return foreign_state(handle, "fmi2FreeFMUstate");
            }
            let status = handle.instance.free_fmu_state();
            if status <= Status::Warning {
                let pointer = (*state).cast::<Snapshot<M>>();
                handle.states.retain(|&p| p != pointer);
                drop(Box::from_raw(pointer));
                *state = std::ptr::null_mut();
            }
            status
        })
    }
}

/// # Safety
/// See [`with`]; `state` must be a state of this instance.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: Fmi2Component,
    state: Fmi2FmuState,
    size: *mut usize,
) -> Fmi2Status {
    unsafe {
        with_handle::<M>(c, "fmi2SerializedFMUstateSize", |handle| {
            if state.is_null() || size.is_null() {
                null_arguments!(handle, "fmi2SerializedFMUstateSize");
            }
            if !handle.owns(state) {
                return foreign_state(handle, "fmi2SerializedFMUstateSize");
            }
            let mut bytes = Vec::new();
            let status = handle
                .instance
                .serialize_fmu_state(&*state.cast::<Snapshot<M>>(), &mut bytes);
            *size = bytes.len();
            status
        })
    }
}

/// # Safety
/// See [`with`]; `state` must be a state of this instance, `out` must hold `size` bytes.
pub unsafe fn serialize_fmu_state<M: Model>(
    c: Fmi2Component,
    state: Fmi2FmuState,
    out: *mut c_char,
    size: usize,
) -> Fmi2Status {
    unsafe {
        with_handle::<M>(c, "fmi2SerializeFMUstate", |handle| {
            if state.is_null() || out.is_null() {
                null_arguments!(handle, "fmi2SerializeFMUstate");
            }
            if !handle.owns(state) {
                return foreign_state(handle, "fmi2SerializeFMUstate");
            }
            let mut bytes = Vec::new();
            let status = handle
                .instance
                .serialize_fmu_state(&*state.cast::<Snapshot<M>>(), &mut bytes);
            if status != Status::Ok {
                return status;
            }
            if bytes.len() > size {
                return handle.instance.reject(
                    "fmi2SerializeFMUstate",
                    &format!(
                        "the buffer holds {size} bytes; the state needs {}",
                        bytes.len()
                    ),
                );
            }
            std::ptr::copy_nonoverlapping(bytes.as_ptr(), out.cast::<u8>(), bytes.len());
            status
        })
    }
}

/// `fmi2DeSerializeFMUstate`: a new state of this instance (or, when `*state` is already one
/// of its states, that state overwritten). Any other value in `*state` is ignored.
///
/// # Safety
/// See [`with`]; `bytes` must hold `size` bytes, `state` must be writable.
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: Fmi2Component,
    bytes: *const c_char,
    size: usize,
    state: *mut Fmi2FmuState,
) -> Fmi2Status {
    unsafe {
        with_handle::<M>(c, "fmi2DeSerializeFMUstate", |handle| {
            let Some(bytes) = slice(bytes.cast::<u8>(), size) else {
                null_arguments!(handle, "fmi2DeSerializeFMUstate");
            };
            if state.is_null() {
                null_arguments!(handle, "fmi2DeSerializeFMUstate");
            }
            let mut snapshot = None;
            let status = handle.instance.deserialize_fmu_state(bytes, &mut snapshot);
            if let Some(snapshot) = snapshot {
                if !(*state).is_null() && handle.owns(*state) {
                    *(*state).cast::<Snapshot<M>>() = *snapshot;
                } else {
                    let pointer = Box::into_raw(snapshot);
                    handle.states.push(pointer);
                    *state = pointer.cast();
                }
            }
            status
        })
    }
}

/// # Safety
/// See [`with`].
pub unsafe fn get_directional_derivative<M: Model>(c: Fmi2Component) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetDirectionalDerivative", |i| {
            i.unsupported(
                "fmi2GetDirectionalDerivative",
                fsm::DIRECTIONAL_DERIVATIVE,
                "directional derivatives are not provided (providesDirectionalDerivative=\"false\")",
            )
        })
    }
}

/// # Safety
/// See [`with`].
pub unsafe fn set_real_input_derivatives<M: Model>(c: Fmi2Component) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2SetRealInputDerivatives", |i| {
            i.unsupported(
                "fmi2SetRealInputDerivatives",
                fsm::INPUT_DERIVATIVES,
                "inputs are held constant over a step (canInterpolateInputs=\"false\")",
            )
        })
    }
}

/// # Safety
/// See [`with`].
pub unsafe fn get_real_output_derivatives<M: Model>(c: Fmi2Component) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetRealOutputDerivatives", |i| {
            i.unsupported(
                "fmi2GetRealOutputDerivatives",
                fsm::OUTPUT_DERIVATIVES,
                "output derivatives are not provided (maxOutputDerivativeOrder=\"0\")",
            )
        })
    }
}

/// # Safety
/// See [`with`].
pub unsafe fn do_step<M: Model>(
    c: Fmi2Component,
    time: f64,
    step: f64,
    _no_set_prior: Fmi2Boolean,
) -> Fmi2Status {
    unsafe { with::<M>(c, "fmi2DoStep", |i| i.do_step(time, step)) }
}

/// # Safety
/// See [`with`].
pub unsafe fn cancel_step<M: Model>(c: Fmi2Component) -> Fmi2Status {
    unsafe { with::<M>(c, "fmi2CancelStep", |i| i.cancel_step()) }
}

fn status_kind(kind: c_int) -> StatusKind {
    match kind {
        0 => StatusKind::DoStepStatus,
        1 => StatusKind::PendingStatus,
        2 => StatusKind::LastSuccessfulTime,
        3 => StatusKind::Terminated,
        other => StatusKind::Unknown(other),
    }
}

/// # Safety
/// See [`with`]; `value` must be writable.
pub unsafe fn get_status<M: Model>(
    c: Fmi2Component,
    kind: c_int,
    value: *mut Fmi2Status,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetStatus", |instance| {
            if value.is_null() {
                null_arguments!(instance, "fmi2GetStatus");
            }
            instance.get_status(status_kind(kind))
        })
    }
}

/// # Safety
/// See [`with`]; `value` must be writable.
pub unsafe fn get_real_status<M: Model>(
    c: Fmi2Component,
    kind: c_int,
    value: *mut f64,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetRealStatus", |instance| {
            if value.is_null() {
                null_arguments!(instance, "fmi2GetRealStatus");
            }
            let (status, time) = instance.get_real_status(status_kind(kind));
            if status == Status::Ok {
                *value = time;
            }
            status
        })
    }
}

/// # Safety
/// See [`with`]; `value` must be writable.
pub unsafe fn get_integer_status<M: Model>(
    c: Fmi2Component,
    kind: c_int,
    value: *mut c_int,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetIntegerStatus", |instance| {
            if value.is_null() {
                null_arguments!(instance, "fmi2GetIntegerStatus");
            }
            instance.get_integer_status(status_kind(kind))
        })
    }
}

/// # Safety
/// See [`with`]; `value` must be writable.
pub unsafe fn get_boolean_status<M: Model>(
    c: Fmi2Component,
    kind: c_int,
    value: *mut Fmi2Boolean,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetBooleanStatus", |instance| {
            if value.is_null() {
                null_arguments!(instance, "fmi2GetBooleanStatus");
            }
            let (status, terminated) = instance.get_boolean_status(status_kind(kind));
            if status == Status::Ok {
                *value = if terminated { FMI2_TRUE } else { FMI2_FALSE };
            }
            status
        })
    }
}

/// # Safety
/// See [`with`]; `value` must be writable.
pub unsafe fn get_string_status<M: Model>(
    c: Fmi2Component,
    kind: c_int,
    value: *mut Fmi2String,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetStringStatus", |instance| {
            if value.is_null() {
                null_arguments!(instance, "fmi2GetStringStatus");
            }
            instance.get_string_status(status_kind(kind))
        })
    }
}

/// Exports every `fmi2*` function of the FMI 2.0 co-simulation interface for a model type, and
/// every `fmi3*` function of FMI 3.0 ([`export_fmi3!`](crate::export_fmi3)).
///
/// ```ignore
/// fmi_export::export_fmu!(crate::Trajectory);
/// ```
#[macro_export]
macro_rules! export_fmu {
    ($model:ty) => {
        #[allow(
            unsafe_code,
            non_snake_case,
            unused_imports,
            clippy::missing_safety_doc
        )]
        mod fmi2_exports {
            use super::*;
            use std::ffi::{c_char, c_int};
            use $crate::ffi::{
                self as ffi, Fmi2Boolean, Fmi2Component, Fmi2FmuState, Fmi2Status, Fmi2String,
                Fmi2ValueReference,
            };
            type M = $model;

            #[unsafe(no_mangle)]
            pub extern "C" fn fmi2GetTypesPlatform() -> Fmi2String {
                ffi::types_platform()
            }
            #[unsafe(no_mangle)]
            pub extern "C" fn fmi2GetVersion() -> Fmi2String {
                ffi::version()
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetDebugLogging(
                c: Fmi2Component,
                on: Fmi2Boolean,
                n: usize,
                categories: *const Fmi2String,
            ) -> Fmi2Status {
                unsafe { ffi::set_debug_logging::<M>(c, on, n, categories) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Instantiate(
                name: Fmi2String,
                fmu_type: c_int,
                guid: Fmi2String,
                resources: Fmi2String,
                functions: *const ffi::Fmi2CallbackFunctions,
                visible: Fmi2Boolean,
                logging_on: Fmi2Boolean,
            ) -> Fmi2Component {
                unsafe {
                    ffi::instantiate::<M>(
                        name, fmu_type, guid, resources, functions, visible, logging_on,
                    )
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2FreeInstance(c: Fmi2Component) {
                unsafe { ffi::free_instance::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetupExperiment(
                c: Fmi2Component,
                tolerance_defined: Fmi2Boolean,
                tolerance: f64,
                start: f64,
                stop_defined: Fmi2Boolean,
                stop: f64,
            ) -> Fmi2Status {
                unsafe {
                    ffi::setup_experiment::<M>(
                        c,
                        tolerance_defined,
                        tolerance,
                        start,
                        stop_defined,
                        stop,
                    )
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Fmi2Component) -> Fmi2Status {
                unsafe { ffi::enter_initialization_mode::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Fmi2Component) -> Fmi2Status {
                unsafe { ffi::exit_initialization_mode::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Terminate(c: Fmi2Component) -> Fmi2Status {
                unsafe { ffi::terminate::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Reset(c: Fmi2Component) -> Fmi2Status {
                unsafe { ffi::reset::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetReal(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                value: *mut f64,
            ) -> Fmi2Status {
                unsafe { ffi::get_real::<M>(c, vr, n, value) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetInteger(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                value: *mut c_int,
            ) -> Fmi2Status {
                unsafe { ffi::get_integer::<M>(c, vr, n, value) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetBoolean(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                value: *mut Fmi2Boolean,
            ) -> Fmi2Status {
                unsafe { ffi::get_boolean::<M>(c, vr, n, value) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetString(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                value: *mut Fmi2String,
            ) -> Fmi2Status {
                unsafe { ffi::get_string::<M>(c, vr, n, value) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetReal(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                value: *const f64,
            ) -> Fmi2Status {
                unsafe { ffi::set_real::<M>(c, vr, n, value) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetInteger(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                value: *const c_int,
            ) -> Fmi2Status {
                unsafe { ffi::set_integer::<M>(c, vr, n, value) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetBoolean(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                value: *const Fmi2Boolean,
            ) -> Fmi2Status {
                unsafe { ffi::set_boolean::<M>(c, vr, n, value) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetString(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                value: *const Fmi2String,
            ) -> Fmi2Status {
                unsafe { ffi::set_string::<M>(c, vr, n, value) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetFMUstate(
                c: Fmi2Component,
                state: *mut Fmi2FmuState,
            ) -> Fmi2Status {
                unsafe { ffi::get_fmu_state::<M>(c, state) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetFMUstate(
                c: Fmi2Component,
                state: Fmi2FmuState,
            ) -> Fmi2Status {
                unsafe { ffi::set_fmu_state::<M>(c, state) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2FreeFMUstate(
                c: Fmi2Component,
                state: *mut Fmi2FmuState,
            ) -> Fmi2Status {
                unsafe { ffi::free_fmu_state::<M>(c, state) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
                c: Fmi2Component,
                state: Fmi2FmuState,
                size: *mut usize,
            ) -> Fmi2Status {
                unsafe { ffi::serialized_fmu_state_size::<M>(c, state, size) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(
                c: Fmi2Component,
                state: Fmi2FmuState,
                bytes: *mut c_char,
                size: usize,
            ) -> Fmi2Status {
                unsafe { ffi::serialize_fmu_state::<M>(c, state, bytes, size) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: Fmi2Component,
                bytes: *const c_char,
                size: usize,
                state: *mut Fmi2FmuState,
            ) -> Fmi2Status {
                unsafe { ffi::deserialize_fmu_state::<M>(c, bytes, size, state) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
                c: Fmi2Component,
                _unknown: *const Fmi2ValueReference,
                _n_unknown: usize,
                _known: *const Fmi2ValueReference,
                _n_known: usize,
                _dv_known: *const f64,
                _dv_unknown: *mut f64,
            ) -> Fmi2Status {
                unsafe { ffi::get_directional_derivative::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
                c: Fmi2Component,
                _vr: *const Fmi2ValueReference,
                _n: usize,
                _order: *const c_int,
                _value: *const f64,
            ) -> Fmi2Status {
                unsafe { ffi::set_real_input_derivatives::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
                c: Fmi2Component,
                _vr: *const Fmi2ValueReference,
                _n: usize,
                _order: *const c_int,
                _value: *mut f64,
            ) -> Fmi2Status {
                unsafe { ffi::get_real_output_derivatives::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2DoStep(
                c: Fmi2Component,
                time: f64,
                step: f64,
                no_set_prior: Fmi2Boolean,
            ) -> Fmi2Status {
                unsafe { ffi::do_step::<M>(c, time, step, no_set_prior) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2CancelStep(c: Fmi2Component) -> Fmi2Status {
                unsafe { ffi::cancel_step::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetStatus(
                c: Fmi2Component,
                kind: c_int,
                value: *mut Fmi2Status,
            ) -> Fmi2Status {
                unsafe { ffi::get_status::<M>(c, kind, value) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetRealStatus(
                c: Fmi2Component,
                kind: c_int,
                value: *mut f64,
            ) -> Fmi2Status {
                unsafe { ffi::get_real_status::<M>(c, kind, value) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetIntegerStatus(
                c: Fmi2Component,
                kind: c_int,
                value: *mut c_int,
            ) -> Fmi2Status {
                unsafe { ffi::get_integer_status::<M>(c, kind, value) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetBooleanStatus(
                c: Fmi2Component,
                kind: c_int,
                value: *mut Fmi2Boolean,
            ) -> Fmi2Status {
                unsafe { ffi::get_boolean_status::<M>(c, kind, value) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetStringStatus(
                c: Fmi2Component,
                kind: c_int,
                value: *mut Fmi2String,
            ) -> Fmi2Status {
                unsafe { ffi::get_string_status::<M>(c, kind, value) }
            }
        }
        // The same model under FMI 3.0: one library carries both function sets.
        $crate::export_fmi3!($model);
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_model::{GAIN, Integrator, U, Y};

    /// The integrator of the layer's tests, but its step panics when u is negative.
    #[derive(Clone, serde::Serialize, serde::Deserialize)]
    struct Panicky(Integrator);

    impl Model for Panicky {
        const MODEL_IDENTIFIER: &'static str = "Panicky";
        type Config = ();
        fn configure(_: Option<&std::path::Path>) -> Result<(), crate::ModelError> {
            Ok(())
        }
        fn interface(config: &()) -> crate::Interface {
            Integrator::interface(config)
        }
        fn new(config: &()) -> Self {
            Panicky(Integrator::new(config))
        }
        fn initialize(
            &mut self,
            values: &mut crate::Values,
            t: f64,
        ) -> Result<(), crate::ModelError> {
            self.0.initialize(values, t)
        }
        fn calculate(&mut self, values: &mut crate::Values) -> Result<(), crate::ModelError> {
            self.0.calculate(values)
        }
        fn do_step(
            &mut self,
            t: f64,
            h: f64,
            values: &mut crate::Values,
        ) -> Result<(), crate::ModelError> {
            assert!(values.real(U) >= 0.0, "u must not be negative");
            self.0.do_step(t, h, values)
        }
    }

    fn callbacks() -> Fmi2CallbackFunctions {
        Fmi2CallbackFunctions {
            logger: None,
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: std::ptr::null_mut(),
        }
    }

    unsafe fn instantiate_running<M: Model<Config = ()>>() -> Fmi2Component {
        let guid = CString::new(crate::model_description::<M>(&()).guid().unwrap()).unwrap();
        let functions = callbacks();
        unsafe {
            let c = instantiate::<M>(
                c"x".as_ptr(),
                1,
                guid.as_ptr(),
                std::ptr::null(),
                &functions,
                0,
                0,
            );
            assert!(!c.is_null());
            assert_eq!(enter_initialization_mode::<M>(c), 0);
            assert_eq!(exit_initialization_mode::<M>(c), 0);
            c
        }
    }

    #[test]
    fn a_panic_in_the_model_is_fatal_not_an_unwind_into_the_importer() {
        unsafe {
            let c = instantiate_running::<Panicky>();
            assert_eq!(set_real::<Panicky>(c, &U.0, 1, &-1.0), 0);
            assert_eq!(
                do_step::<Panicky>(c, 0.0, 0.1, 0),
                Status::Fatal as Fmi2Status
            );
            assert_eq!(
                do_step::<Panicky>(c, 0.0, 0.1, 0),
                Status::Error as Fmi2Status,
                "fatal is final"
            );
            free_instance::<Panicky>(c);
        }
    }

    #[test]
    fn life_cycles_free_every_instance_and_state() {
        assert_eq!(
            crate::testing::live_bytes_after_life_cycles::<Integrator>(50),
            0,
            "bytes still allocated after 50 life cycles"
        );
    }

    #[test]
    fn fmu_states_are_freed_with_their_instance_and_after_fatal() {
        unsafe {
            let before = crate::testing::live_bytes();
            let c = instantiate_running::<Panicky>();
            let mut states = [std::ptr::null_mut(); 3];
            for state in &mut states {
                assert_eq!(get_fmu_state::<Panicky>(c, state), 0);
            }
            assert_eq!(set_real::<Panicky>(c, &U.0, 1, &-1.0), 0);
            assert_eq!(
                do_step::<Panicky>(c, 0.0, 0.1, 0),
                Status::Fatal as Fmi2Status
            );
            assert_eq!(
                free_fmu_state::<Panicky>(c, &mut states[0]),
                0,
                "fmi2FreeFMUstate still works after fmi2Fatal"
            );
            assert!(states[0].is_null());
            assert_eq!(
                set_fmu_state::<Panicky>(c, states[1]),
                Status::Error as Fmi2Status,
                "nothing else does"
            );
            free_instance::<Panicky>(c);
            assert_eq!(
                crate::testing::live_bytes(),
                before,
                "fmi2FreeInstance freed the two states left"
            );
        }
    }

    #[test]
    fn another_models_component_and_foreign_states_are_refused() {
        unsafe {
            let integrator = instantiate_running::<Integrator>();
            let panicky = instantiate_running::<Panicky>();
            assert_ne!(tag::<Integrator>(), tag::<Panicky>());
            let mut y = 0.0;
            assert_eq!(
                get_real::<Panicky>(integrator, &Y.0, 1, &mut y),
                Status::Error as Fmi2Status
            );
            assert_eq!(do_step::<Integrator>(panicky, 0.0, 0.1, 0), 3);
            free_instance::<Integrator>(panicky); // refused: not freed here
            assert_eq!(do_step::<Panicky>(panicky, 0.0, 0.1, 0), 0, "still alive");
            // A state of one instance is not accepted by another, nor a made-up pointer.
            let mut state = std::ptr::null_mut();
            assert_eq!(get_fmu_state::<Panicky>(panicky, &mut state), 0);
            let other = instantiate_running::<Panicky>();
            assert_eq!(set_fmu_state::<Panicky>(other, state), 3);
            let mut made_up = 0x1000 as Fmi2FmuState;
            assert_eq!(free_fmu_state::<Panicky>(panicky, &mut made_up), 3);
            assert_eq!(set_fmu_state::<Panicky>(panicky, state), 0);
            for c in [panicky, other] {
                free_instance::<Panicky>(c);
            }
            free_instance::<Integrator>(integrator);
        }
    }

    /// The child of the test below: one panic inside an FMI call.
    #[test]
    fn panic_child() {
        if std::env::var_os("FJR_PANIC_CHILD").is_none() {
            return;
        }
        unsafe {
            let c = instantiate_running::<Panicky>();
            assert_eq!(set_real::<Panicky>(c, &U.0, 1, &-1.0), 0);
            assert_eq!(
                do_step::<Panicky>(c, 0.0, 0.1, 0),
                Status::Fatal as Fmi2Status
            );
            free_instance::<Panicky>(c);
        }
    }

    #[test]
    fn a_panic_writes_nothing_to_the_importers_stderr() {
        // The same test binary, running only `panic_child`, with output not captured (a panic
        // message of Rust's default hook would go to stderr), and a backtrace asked for.
        let mut command = std::process::Command::new(std::env::current_exe().unwrap());
        command
            .args([
                "--exact",
                "ffi::tests::panic_child",
                "--nocapture",
                "--test-threads=1",
            ])
            .env("FJR_PANIC_CHILD", "1")
            .env("RUST_BACKTRACE", "1");
        // Under wine (tests/wine/cargo-test-windows.sh) creating the process now and then fails
        // before the child starts (seen once: ERROR_INTERNAL_ERROR, os error 1359): the spawn
        // alone is retried, at most three times; a child that ran is never retried.
        let mut attempt = 1;
        let child = loop {
            match command.output() {
                Ok(output) => break output,
                Err(e) if attempt < 3 => {
                    eprintln!("spawning the child failed ({e}), attempt {attempt}: again");
                    attempt += 1;
                    std::thread::sleep(std::time::Duration::from_millis(500));
                }
                Err(e) => panic!("spawning the child failed {attempt} times: {e}"),
            }
        };
        let stderr = String::from_utf8_lossy(&child.stderr);
        assert!(child.status.success(), "{stderr}");
        assert!(
            String::from_utf8_lossy(&child.stdout).contains("1 passed"),
            "the child ran the panicking call"
        );
        assert!(
            !stderr.contains("panicked") && !stderr.contains("u must not be negative"),
            "the panic reached stderr: {stderr}"
        );
    }

    #[test]
    fn null_pointers_are_errors() {
        unsafe {
            assert_eq!(do_step::<Integrator>(std::ptr::null_mut(), 0.0, 0.1, 0), 3);
            let functions = callbacks();
            let guid =
                CString::new(crate::model_description::<Integrator>(&()).guid().unwrap()).unwrap();
            assert!(
                instantiate::<Integrator>(
                    std::ptr::null(),
                    1,
                    guid.as_ptr(),
                    std::ptr::null(),
                    &functions,
                    0,
                    0
                )
                .is_null()
            );
            assert!(
                instantiate::<Integrator>(
                    c"x".as_ptr(),
                    1,
                    std::ptr::null(),
                    std::ptr::null(),
                    &functions,
                    0,
                    0
                )
                .is_null()
            );
            assert!(
                instantiate::<Integrator>(
                    c"x".as_ptr(),
                    1,
                    guid.as_ptr(),
                    std::ptr::null(),
                    std::ptr::null(),
                    0,
                    0
                )
                .is_null()
            );
            let c = instantiate_running::<Integrator>();
            assert_eq!(get_real::<Integrator>(c, std::ptr::null(), 1, &mut 0.0), 3);
            let c2 = instantiate_running::<Integrator>();
            assert_eq!(set_real::<Integrator>(c2, &GAIN.0, 1, std::ptr::null()), 3);
            let c3 = instantiate_running::<Integrator>();
            assert_eq!(get_fmu_state::<Integrator>(c3, std::ptr::null_mut()), 3);
            let c4 = instantiate_running::<Integrator>();
            let mut y = 0.0;
            assert_eq!(
                get_real::<Integrator>(c4, &Y.0, 1, &mut y),
                0,
                "zero-length and valid calls work"
            );
            assert_eq!(
                get_real::<Integrator>(c4, std::ptr::null(), 0, std::ptr::null_mut()),
                0
            );
            for c in [c, c2, c3, c4] {
                free_instance::<Integrator>(c);
            }
        }
    }

    #[test]
    fn strings_that_are_not_utf8_are_refused_not_taken_for_null() {
        let functions = callbacks();
        let guid =
            CString::new(crate::model_description::<Integrator>(&()).guid().unwrap()).unwrap();
        let bad = c"\xff\xfe";
        let ok_location = c"file:///tmp";
        let calls: [(&CStr, &CStr, &CStr); 3] = [
            (bad, guid.as_c_str(), ok_location),
            (c"x", bad, ok_location),
            // before: ignored, as if NULL, so the FMU fell back to its default resources
            (c"x", guid.as_c_str(), bad),
        ];
        for (name, guid, location) in calls {
            let c = unsafe {
                instantiate::<Integrator>(
                    name.as_ptr(),
                    1,
                    guid.as_ptr(),
                    location.as_ptr(),
                    &functions,
                    0,
                    0,
                )
            };
            assert!(c.is_null(), "{name:?} {guid:?} {location:?}");
        }
        let c = unsafe {
            instantiate::<Integrator>(
                c"x".as_ptr(),
                1,
                guid.as_ptr(),
                ok_location.as_ptr(),
                &functions,
                0,
                0,
            )
        };
        assert!(!c.is_null(), "the same call with valid strings works");
        unsafe { free_instance::<Integrator>(c) };
    }
}
