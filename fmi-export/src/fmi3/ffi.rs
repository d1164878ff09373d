//! The FMI 3.0 C boundary: its types, argument checks (NULL pointers, value references, `nValues`),
//! the FMI 3.0 state masks, panics caught, and the mapping of FMI 3.0 value references (arrays,
//! one namespace, `time`) onto the instance core's per-type values.

use std::ffi::{CStr, CString, c_char, c_void};
use std::path::PathBuf;

use model_description::fmi3::{Layout, Type3};

use super::fsm;
use crate::Status;
use crate::ffi::guarded;
use crate::fsm::Mask;
#[cfg(test)]
use crate::fsm::State;
use crate::instance::{FmuType, Instance, Log};
use crate::model::Model;
use crate::snapshot::Snapshot;

pub type Fmi3Instance = *mut c_void;
pub type Fmi3InstanceEnvironment = *mut c_void;
pub type Fmi3FmuState = *mut c_void;
pub type Fmi3ValueReference = u32;
pub type Fmi3String = *const c_char;
/// `fmi3Boolean` is C's `bool`; read as a byte so that any value an importer passes is defined.
pub type Fmi3Boolean = bool;
pub type Fmi3Status = i32;

/// `fmi3LogMessageCallback`.
pub type Fmi3LogMessageCallback = unsafe extern "C" fn(
    environment: Fmi3InstanceEnvironment,
    status: Fmi3Status,
    category: Fmi3String,
    message: Fmi3String,
);

/// `fmi3IntermediateUpdateCallback` (never called: no intermediate update).
pub type Fmi3IntermediateUpdateCallback = Option<unsafe extern "C" fn()>;

fn c_string(text: &str) -> CString {
    CString::new(text.replace('\0', "\\0")).expect("NUL bytes were replaced")
}

/// The importer's `logMessage` callback; the core's FMI 2.0 function names become FMI 3.0 ones.
struct Logger {
    callback: Option<Fmi3LogMessageCallback>,
    environment: Fmi3InstanceEnvironment,
}

impl Log for Logger {
    fn log(&self, status: Status, category: &str, message: &str) {
        if let Some(callback) = self.callback {
            let category = c_string(category);
            let message = c_string(&super::message(message));
            // SAFETY: the importer's callback, with NUL-terminated strings that outlive the call.
            unsafe {
                callback(
                    self.environment,
                    status as Fmi3Status,
                    category.as_ptr(),
                    message.as_ptr(),
                )
            };
        }
    }
}

/// Upper half of every FMI 3.0 handle tag: "FJR3" (FMI 2.0 handles are "FJR2").
const FAMILY: u64 = 0x464a_5233 << 32;

/// The handle tag of model `M` (the lower half is the one the FMI 2.0 handles use, over another
/// separator, so an FMI 2.0 handle is never taken for an FMI 3.0 one of the same model).
fn tag<M: Model>() -> u64 {
    FAMILY | u64::from(crate::ffi::model_tag::<M>("/fmi3/"))
}

/// One FMI 3.0 variable at run time: its type and the core's value references of its elements.
struct Slot {
    r#type: Type3,
    time: bool,
    refs: Vec<u32>,
}

/// The start of every FMI 3.0 handle of this exporter, the same in every model's library: the
/// tag, the importer's logger and the model's name, so that a function given another model's
/// instance refuses it through that instance's own logger.
#[repr(C)]
struct Header {
    /// [`tag`]`::<M>()` while live, 0 once freed.
    tag: u64,
    callback: Option<Fmi3LogMessageCallback>,
    environment: Fmi3InstanceEnvironment,
    /// NUL-terminated model identifier (a `'static` C string of the model's library).
    model: *const c_char,
}

/// One instance behind an `fmi3Instance`.
#[repr(C)]
struct Handle<M: Model> {
    header: Header,
    model: CString,
    slots: Vec<Slot>,
    /// The live FMU states of this instance, freed with it.
    states: Vec<*mut Snapshot<M>>,
    /// Reused buffers: a get or set allocates nothing once they have grown.
    refs: Vec<u32>,
    buffers: Buffers,
    instance: Instance<M>,
}

/// The reused value buffers of a handle, one per type of the instance core.
#[derive(Default)]
pub struct Buffers {
    reals: Vec<f64>,
    integers: Vec<i32>,
    booleans: Vec<bool>,
}

impl<M: Model> Drop for Handle<M> {
    fn drop(&mut self) {
        for state in self.states.drain(..) {
            // SAFETY: every pointer in `states` came from Box::into_raw and is freed only here or
            // in `free_fmu_state`, which removes it first.
            drop(unsafe { Box::from_raw(state) });
        }
    }
}

/// Whether `instance` is a live instance of `M`; another model's instance (two FMUs in one
/// process, a confused importer) is refused with the reason logged through its own logger.
///
/// # Safety
/// `instance` must be non-NULL and returned by an instantiate function of this exporter.
unsafe fn is_own<M: Model>(instance: Fmi3Instance, function: &str) -> bool {
    // SAFETY: every live instance of this exporter starts with a Header.
    let header = unsafe { &*instance.cast::<Header>() };
    if header.tag == tag::<M>() {
        return true;
    }
    if header.tag & !0xffff_ffff == FAMILY {
        let model = unsafe { CStr::from_ptr(header.model) }.to_string_lossy();
        Logger {
            callback: header.callback,
            environment: header.environment,
        }
        .log(
            Status::Error,
            "logStatusError",
            &format!(
                "{function}: the instance is an instance of `{model}`, not of `{}`: it was passed \
                 to another FMU's functions",
                M::MODEL_IDENTIFIER
            ),
        );
    }
    false
}

/// Runs `body` on the handle behind `instance` with the FMI 3.0 state check, catching panics.
///
/// # Safety
/// `instance` must be NULL or a pointer returned by an instantiate function of this exporter and
/// not yet freed.
unsafe fn with<M: Model>(
    instance: Fmi3Instance,
    function: &str,
    allowed: Mask,
    body: impl FnOnce(&mut Handle<M>) -> Status,
) -> Fmi3Status {
    if instance.is_null() {
        return Status::Error as Fmi3Status;
    }
    if unsafe { !is_own::<M>(instance, function) } {
        return Status::Error as Fmi3Status;
    }
    let handle = instance.cast::<Handle<M>>();
    let result = guarded(|| {
        // SAFETY: the tag says this is a live Handle<M>.
        let handle = unsafe { &mut *handle };
        let state = handle.instance.state();
        if !fsm::allows(allowed, state) {
            return handle.instance.reject(
                function,
                &format!("Illegal call sequence (the instance is in state {state:?})"),
            );
        }
        body(handle)
    });
    match result {
        Ok(status) => status as Fmi3Status,
        Err(message) => {
            let instance = unsafe { &mut (*handle).instance };
            let _ = guarded(|| instance.panicked(function, &message));
            Status::Fatal as Fmi3Status
        }
    }
}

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
/// `text` must be NULL or NUL-terminated.
unsafe fn c_text<'a>(text: Fmi3String) -> Result<Option<&'a str>, ()> {
    if text.is_null() {
        Ok(None)
    } else {
        unsafe { CStr::from_ptr(text) }
            .to_str()
            .map(Some)
            .map_err(|_| ())
    }
}

pub fn version() -> Fmi3String {
    c"3.0".as_ptr()
}

/// `fmi3InstantiateCoSimulation`.
///
/// # Safety
/// Pointer arguments must be NULL or valid as the FMI 3.0 standard describes them.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate<M: Model>(
    instance_name: Fmi3String,
    token: Fmi3String,
    resource_path: Fmi3String,
    _visible: bool,
    logging_on: bool,
    event_mode_used: bool,
    _early_return_allowed: bool,
    _required_intermediate: *const Fmi3ValueReference,
    n_required_intermediate: usize,
    environment: Fmi3InstanceEnvironment,
    log_message: Option<Fmi3LogMessageCallback>,
) -> Fmi3Instance {
    let logger = Logger {
        callback: log_message,
        environment,
    };
    let result = guarded(|| {
        let refuse = |why: &str| {
            logger.log(
                Status::Error,
                "logStatusError",
                &format!("fmi3InstantiateCoSimulation: {why}"),
            );
            None
        };
        let name = match unsafe { c_text(instance_name) } {
            Ok(Some(name)) => name,
            Ok(None) => return refuse("the instance name is NULL"),
            Err(()) => return refuse("the instance name is not valid UTF-8"),
        };
        let token = match unsafe { c_text(token) } {
            Ok(Some(token)) => token,
            Ok(None) => return refuse("the instantiation token is NULL"),
            Err(()) => return refuse("the instantiation token is not valid UTF-8"),
        };
        if event_mode_used {
            return refuse("event mode was requested; this FMU has none (hasEventMode=\"false\")");
        }
        if n_required_intermediate > 0 {
            return refuse(
                "intermediate variables were requested; this FMU provides no intermediate update",
            );
        }
        let resources = match unsafe { c_text(resource_path) } {
            Ok(None) | Ok(Some("")) => None,
            Ok(Some(path)) => Some(PathBuf::from(path)),
            Err(()) => return refuse("the resource path is not valid UTF-8"),
        };
        let config = match M::configure(resources.as_deref()) {
            Ok(config) => config,
            Err(e) => return refuse(&format!("configuration from the resources failed: {e}")),
        };
        let (layout, own_token) = match super::layout_and_token::<M>(&config) {
            Ok(found) => found,
            Err(e) => return refuse(&e),
        };
        if token != own_token {
            return refuse(&format!(
                "instantiation token `{token}` does not match this FMU's `{own_token}` (was the \
                 FMU built from another model description or robot?)"
            ));
        }
        // The core checks the FMI 2.0 GUID of the same configuration; its FMU states carry it,
        // so that states are portable between a model's FMI 2.0 and FMI 3.0 FMUs.
        let guid = match crate::model_description::<M>(&config).guid() {
            Ok(guid) => guid,
            Err(e) => return refuse(&format!("the model description does not check out: {e}")),
        };
        let instance = Instance::<M>::instantiate(
            name,
            FmuType::CoSimulation,
            &guid,
            resources.as_deref(),
            logging_on,
            Box::new(Logger {
                callback: log_message,
                environment,
            }),
        )
        .ok()?;
        let slots = slots(&layout, &crate::model_description::<M>(&config).variables);
        Some((instance, slots))
    });
    match result {
        Ok(Some((instance, slots))) => {
            let model = c_string(instance.model_identifier());
            let mut handle = Box::new(Handle {
                header: Header {
                    tag: tag::<M>(),
                    callback: log_message,
                    environment,
                    model: std::ptr::null(),
                },
                model,
                slots,
                states: Vec::new(),
                refs: Vec::new(),
                buffers: Buffers::default(),
                instance,
            });
            handle.header.model = handle.model.as_ptr();
            Box::into_raw(handle).cast()
        }
        Ok(None) => std::ptr::null_mut(),
        Err(message) => {
            logger.log(
                Status::Fatal,
                "logStatusFatal",
                &format!("fmi3InstantiateCoSimulation: internal error (panic): {message}"),
            );
            std::ptr::null_mut()
        }
    }
}

fn slots(layout: &Layout, variables: &[model_description::ScalarVariable]) -> Vec<Slot> {
    layout
        .variables
        .iter()
        .map(|v| Slot {
            r#type: v.r#type,
            time: v.is_time(),
            refs: v
                .elements
                .iter()
                .map(|&e| variables[e].value_reference)
                .collect(),
        })
        .collect()
}

/// `fmi3InstantiateModelExchange` and `fmi3InstantiateScheduledExecution`: refused, logged.
///
/// # Safety
/// `log_message` must be NULL or a valid callback.
pub unsafe fn refuse_instantiation(
    function: &str,
    interface: &str,
    environment: Fmi3InstanceEnvironment,
    log_message: Option<Fmi3LogMessageCallback>,
) -> Fmi3Instance {
    let logger = Logger {
        callback: log_message,
        environment,
    };
    let _ = guarded(|| {
        logger.log(
            Status::Error,
            "logStatusError",
            &format!("{function}: this FMU supports co-simulation only, not {interface}"),
        )
    });
    std::ptr::null_mut()
}

/// `fmi3FreeInstance`: frees the instance and every FMU state it made.
///
/// # Safety
/// `instance` must be NULL or a live instance of this exporter.
pub unsafe fn free_instance<M: Model>(instance: Fmi3Instance) {
    if instance.is_null() || unsafe { !is_own::<M>(instance, "fmi3FreeInstance") } {
        return;
    }
    let handle = instance.cast::<Handle<M>>();
    unsafe { (*handle).header.tag = 0 };
    let _ = guarded(|| drop(unsafe { Box::from_raw(handle) }));
}

/// # Safety
/// See [`with`]; `categories` must hold `n` strings.
pub unsafe fn set_debug_logging<M: Model>(
    c: Fmi3Instance,
    logging_on: bool,
    n: usize,
    categories: *const Fmi3String,
) -> Fmi3Status {
    const F: &str = "fmi3SetDebugLogging";
    unsafe {
        with::<M>(c, F, fsm::SET_DEBUG_LOGGING, |h| {
            let Some(pointers) = slice(categories, n) else {
                return h.instance.reject(F, "categories is NULL");
            };
            let mut names = Vec::with_capacity(n);
            for &pointer in pointers {
                match c_text(pointer) {
                    Ok(Some(name)) => names.push(name),
                    _ => return h.instance.reject(F, "a category is NULL or not UTF-8"),
                }
            }
            h.instance.set_debug_logging(logging_on, &names)
        })
    }
}

/// `fmi3EnterInitializationMode`: the experiment's times (FMI 2.0's `fmi2SetupExperiment`), then
/// Initialization Mode.
///
/// # Safety
/// See [`with`].
pub unsafe fn enter_initialization_mode<M: Model>(
    c: Fmi3Instance,
    tolerance_defined: bool,
    tolerance: f64,
    start_time: f64,
    stop_time_defined: bool,
    stop_time: f64,
) -> Fmi3Status {
    unsafe {
        with::<M>(
            c,
            "fmi3EnterInitializationMode",
            fsm::ENTER_INITIALIZATION_MODE,
            |h| {
                let status = h.instance.setup_experiment(
                    tolerance_defined.then_some(tolerance),
                    start_time,
                    stop_time_defined.then_some(stop_time),
                );
                if status >= Status::Error {
                    return status;
                }
                h.instance.enter_initialization_mode()
            },
        )
    }
}

/// # Safety
/// See [`with`].
pub unsafe fn exit_initialization_mode<M: Model>(c: Fmi3Instance) -> Fmi3Status {
    unsafe {
        with::<M>(
            c,
            "fmi3ExitInitializationMode",
            fsm::EXIT_INITIALIZATION_MODE,
            |h| h.instance.exit_initialization_mode(),
        )
    }
}

/// # Safety
/// See [`with`].
pub unsafe fn terminate<M: Model>(c: Fmi3Instance) -> Fmi3Status {
    unsafe {
        with::<M>(c, "fmi3Terminate", fsm::TERMINATE, |h| {
            h.instance.terminate()
        })
    }
}

/// # Safety
/// See [`with`].
pub unsafe fn reset<M: Model>(c: Fmi3Instance) -> Fmi3Status {
    unsafe { with::<M>(c, "fmi3Reset", fsm::RESET, |h| h.instance.reset()) }
}

fn type_name(t: Type3) -> &'static str {
    match t {
        Type3::Float64 => "Float64",
        Type3::Int32 => "Int32",
        Type3::Boolean => "Boolean",
    }
}

impl<M: Model> Handle<M> {
    /// Checks the value references against `wanted` and `n_values`; fills `self.refs` with the
    /// core's references of every element (time excluded). `Err` is the status of the logged
    /// refusal.
    fn resolve(
        &mut self,
        function: &str,
        wanted: Type3,
        vrs: &[u32],
        n_values: usize,
        setting: bool,
    ) -> Result<(), Status> {
        self.refs.clear();
        let mut count = 0usize;
        for &vr in vrs {
            let Some(slot) = self.slots.get(vr as usize) else {
                return Err(self.instance.reject(
                    function,
                    &format!("there is no variable with value reference {vr}"),
                ));
            };
            if slot.r#type != wanted {
                let found = type_name(slot.r#type);
                return Err(self.instance.reject(
                    function,
                    &format!(
                        "value reference {vr} is a {found} variable, not {}",
                        type_name(wanted)
                    ),
                ));
            }
            if slot.time {
                if setting {
                    return Err(self.instance.reject(
                        function,
                        "`time` (value reference 0) is the independent variable and cannot be set",
                    ));
                }
                count += 1;
            } else {
                count += slot.refs.len();
                self.refs.extend_from_slice(&slot.refs);
            }
        }
        if count != n_values {
            return Err(self.instance.reject(
                function,
                &format!(
                    "nValues is {n_values}, but the {} value references name {count} values \
                     (an array counts its elements)",
                    vrs.len()
                ),
            ));
        }
        Ok(())
    }
}

/// A value type of the FMI 3.0 get and set functions this exporter offers (Float64, Int32,
/// Boolean): its C element as read from the importer's buffer (`Raw`; a Boolean as a byte, so
/// that any value an importer passes is defined), the instance core's type and calls. One body
/// ([`get`], [`set`]) serves every type.
pub trait Value3: Copy {
    type Raw: Copy;
    type Core: Copy + Default;
    const TYPE: Type3;
    /// The names of the get and set functions, for the log.
    const GET: &'static str;
    const SET: &'static str;
    fn buffer(buffers: &mut Buffers) -> &mut Vec<Self::Core>;
    fn get_core<M: Model>(
        instance: &mut Instance<M>,
        refs: &[u32],
        out: &mut [Self::Core],
    ) -> Status;
    fn set_core<M: Model>(
        instance: &mut Instance<M>,
        refs: &[u32],
        values: &[Self::Core],
    ) -> Status;
    fn raw(core: Self::Core) -> Self::Raw;
    fn core(raw: Self::Raw) -> Self::Core;
    /// The value of `time` as this type (only a Float64 slot is `time`; see `Handle::resolve`).
    fn time(t: f64) -> Self::Core;
}

/// `Value3` for a type the importer and the instance core share (`Raw` = `Core` = the type).
macro_rules! plain_value3 {
    ($t:ty, $type3:ident, $get:literal, $set:literal, $buffer:ident, $core_get:ident, $core_set:ident, $time:expr) => {
        impl Value3 for $t {
            type Raw = $t;
            type Core = $t;
            const TYPE: Type3 = Type3::$type3;
            const GET: &'static str = $get;
            const SET: &'static str = $set;
            fn buffer(buffers: &mut Buffers) -> &mut Vec<$t> {
                &mut buffers.$buffer
            }
            fn get_core<M: Model>(
                instance: &mut Instance<M>,
                refs: &[u32],
                out: &mut [$t],
            ) -> Status {
                instance.$core_get(refs, out)
            }
            fn set_core<M: Model>(
                instance: &mut Instance<M>,
                refs: &[u32],
                values: &[$t],
            ) -> Status {
                instance.$core_set(refs, values)
            }
            fn raw(core: $t) -> $t {
                core
            }
            fn core(raw: $t) -> $t {
                raw
            }
            fn time(t: f64) -> $t {
                $time(t)
            }
        }
    };
}

plain_value3!(
    f64,
    Float64,
    "fmi3GetFloat64",
    "fmi3SetFloat64",
    reals,
    get_real,
    set_real,
    |t| t
);
plain_value3!(
    i32,
    Int32,
    "fmi3GetInt32",
    "fmi3SetInt32",
    integers,
    get_integer,
    set_integer,
    |_| { unreachable!("`time` is a Float64 variable") }
);

impl Value3 for Fmi3Boolean {
    type Raw = u8;
    type Core = bool;
    const TYPE: Type3 = Type3::Boolean;
    const GET: &'static str = "fmi3GetBoolean";
    const SET: &'static str = "fmi3SetBoolean";
    fn buffer(buffers: &mut Buffers) -> &mut Vec<bool> {
        &mut buffers.booleans
    }
    fn get_core<M: Model>(instance: &mut Instance<M>, refs: &[u32], out: &mut [bool]) -> Status {
        instance.get_boolean(refs, out)
    }
    fn set_core<M: Model>(instance: &mut Instance<M>, refs: &[u32], values: &[bool]) -> Status {
        instance.set_boolean(refs, values)
    }
    fn raw(core: bool) -> u8 {
        u8::from(core)
    }
    fn core(raw: u8) -> bool {
        raw != 0
    }
    fn time(_: f64) -> bool {
        unreachable!("`time` is a Float64 variable")
    }
}

/// The value references of a get or set, checked: no NULL pointer (`values_present`: the values
/// pointer was not NULL), each reference of type `V`, `n_values` their element count.
///
/// # Safety
/// `vr.0` must be NULL or hold `vr.1` references.
unsafe fn arguments<'a, M: Model, V: Value3>(
    h: &mut Handle<M>,
    vr: (*const Fmi3ValueReference, usize),
    n_values: usize,
    values_present: bool,
    setting: bool,
) -> Result<&'a [u32], Status> {
    let function = if setting { V::SET } else { V::GET };
    // SAFETY: as the caller guarantees.
    let Some(vrs) = (unsafe { slice(vr.0, vr.1) }).filter(|_| values_present) else {
        return Err(h.instance.reject(function, "a pointer argument is NULL"));
    };
    h.resolve(function, V::TYPE, vrs, n_values, setting)?;
    Ok(vrs)
}

/// `fmi3GetFloat64`, `fmi3GetInt32`, `fmi3GetBoolean` (`V` = `f64`, `i32`, `Fmi3Boolean`): the
/// arguments checked, the arrays' elements in order, `time` from the instance's clock.
///
/// # Safety
/// See [`with`]; `vr` must hold `nvr` references, `values` `n_values` elements.
pub unsafe fn get<M: Model, V: Value3>(
    c: Fmi3Instance,
    vr: *const Fmi3ValueReference,
    nvr: usize,
    values: *mut V,
    n_values: usize,
) -> Fmi3Status {
    unsafe {
        with::<M>(c, V::GET, fsm::GET, |h| {
            let out = slice_mut(values.cast::<V::Raw>(), n_values);
            let vrs = match arguments::<M, V>(h, (vr, nvr), n_values, out.is_some(), false) {
                Ok(vrs) => vrs,
                Err(status) => return status,
            };
            let out = out.expect("arguments() refuses a NULL values pointer");
            let mut core = std::mem::take(V::buffer(&mut h.buffers));
            core.clear();
            core.resize(h.refs.len(), V::Core::default());
            let status = V::get_core(&mut h.instance, &h.refs, &mut core);
            if status < Status::Error {
                let time = h.instance.time();
                let mut from = core.iter();
                let mut at = 0;
                for &vr in vrs {
                    let slot = &h.slots[vr as usize];
                    if slot.time {
                        out[at] = V::raw(V::time(time));
                        at += 1;
                    } else {
                        for _ in 0..slot.refs.len() {
                            out[at] = V::raw(*from.next().expect("resolved to the same count"));
                            at += 1;
                        }
                    }
                }
            }
            *V::buffer(&mut h.buffers) = core;
            status
        })
    }
}

/// `fmi3SetFloat64`, `fmi3SetInt32`, `fmi3SetBoolean`: the arguments checked (`time` cannot be
/// set), the values handed to the instance core element by element.
///
/// # Safety
/// See [`get`].
pub unsafe fn set<M: Model, V: Value3>(
    c: Fmi3Instance,
    vr: *const Fmi3ValueReference,
    nvr: usize,
    values: *const V,
    n_values: usize,
) -> Fmi3Status {
    unsafe {
        with::<M>(c, V::SET, fsm::SET, |h| {
            let input = slice(values.cast::<V::Raw>(), n_values);
            if let Err(status) = arguments::<M, V>(h, (vr, nvr), n_values, input.is_some(), true) {
                return status;
            }
            let input = input.expect("arguments() refuses a NULL values pointer");
            let mut core = std::mem::take(V::buffer(&mut h.buffers));
            core.clear();
            core.extend(input.iter().map(|&raw| V::core(raw)));
            let status = V::set_core(&mut h.instance, &h.refs, &core);
            *V::buffer(&mut h.buffers) = core;
            status
        })
    }
}

/// Get or set of a type no variable of this exporter has (Float32, Int8..UInt64 but Int32,
/// String, Binary, Clock): legal with no value references, otherwise a bad value reference.
///
/// # Safety
/// See [`get`].
pub unsafe fn no_such_type<M: Model>(
    c: Fmi3Instance,
    function: &'static str,
    type_name: &str,
    vr: *const Fmi3ValueReference,
    nvr: usize,
    setting: bool,
) -> Fmi3Status {
    let allowed = if setting { fsm::SET } else { fsm::GET };
    unsafe {
        with::<M>(c, function, allowed, |h| {
            let Some(vrs) = slice(vr, nvr) else {
                return h.instance.reject(function, "a pointer argument is NULL");
            };
            match vrs.first() {
                None => Status::Ok,
                Some(vr) => h.instance.reject(
                    function,
                    &format!("there is no {type_name} variable with value reference {vr}"),
                ),
            }
        })
    }
}

/// An entry point of a feature this FMU does not offer: `fmi3Error`, the reason logged.
///
/// # Safety
/// See [`with`].
pub unsafe fn unsupported<M: Model>(
    c: Fmi3Instance,
    function: &'static str,
    allowed: Mask,
    why: &str,
) -> Fmi3Status {
    // Checked against FMI 3.0's mask for the function first (an illegal call is named so), then
    // refused for what it is even where the standard would allow it.
    unsafe {
        with::<M>(c, function, allowed | fsm::ALIVE, |h| {
            let state = h.instance.state();
            if !fsm::allows(allowed, state) && allowed != 0 {
                return h.instance.reject(
                    function,
                    &format!("Illegal call sequence (the instance is in state {state:?})"),
                );
            }
            h.instance.reject(function, why)
        })
    }
}

/// `fmi3DoStep`: never returns early, never needs event handling, never asks to terminate.
///
/// # Safety
/// See [`with`]; the four out-arguments must be writable.
#[allow(clippy::too_many_arguments)]
pub unsafe fn do_step<M: Model>(
    c: Fmi3Instance,
    time: f64,
    step: f64,
    _no_set_prior: bool,
    event_handling_needed: *mut Fmi3Boolean,
    terminate_simulation: *mut Fmi3Boolean,
    early_return: *mut Fmi3Boolean,
    last_successful_time: *mut f64,
) -> Fmi3Status {
    const F: &str = "fmi3DoStep";
    unsafe {
        with::<M>(c, F, fsm::DO_STEP, |h| {
            if event_handling_needed.is_null()
                || terminate_simulation.is_null()
                || early_return.is_null()
                || last_successful_time.is_null()
            {
                return h.instance.reject(F, "an out-argument pointer is NULL");
            }
            let status = h.instance.do_step(time, step);
            event_handling_needed.cast::<u8>().write(0);
            terminate_simulation.cast::<u8>().write(0);
            early_return.cast::<u8>().write(0);
            last_successful_time.write(h.instance.time());
            status
        })
    }
}

// ---- FMU state ------------------------------------------------------------------------------

fn foreign_state<M: Model>(h: &mut Handle<M>, function: &str) -> Status {
    h.instance.reject(
        function,
        "the FMU state was not made by this instance with fmi3GetFMUState or \
         fmi3DeserializeFMUState, or it was freed",
    )
}

impl<M: Model> Handle<M> {
    fn owns(&self, state: Fmi3FmuState) -> bool {
        self.states.contains(&state.cast())
    }
}

/// # Safety
/// See [`with`]; `state` must be writable and point to NULL or to a state of this instance.
pub unsafe fn get_fmu_state<M: Model>(c: Fmi3Instance, state: *mut Fmi3FmuState) -> Fmi3Status {
    const F: &str = "fmi3GetFMUState";
    unsafe {
        with::<M>(c, F, fsm::FMU_STATE, |h| {
            if state.is_null() {
                return h.instance.reject(F, "a pointer argument is NULL");
            }
            if !(*state).is_null() && !h.owns(*state) {
                return foreign_state(h, F);
            }
            let mut existing = if (*state).is_null() {
                None
            } else {
                h.states.retain(|&p| p != (*state).cast());
                Some(Box::from_raw((*state).cast::<Snapshot<M>>()))
            };
            let status = h.instance.get_fmu_state(&mut existing);
            if let Some(snapshot) = existing {
                let pointer = Box::into_raw(snapshot);
                h.states.push(pointer);
                *state = pointer.cast();
            }
            status
        })
    }
}

/// # Safety
/// See [`with`].
pub unsafe fn set_fmu_state<M: Model>(c: Fmi3Instance, state: Fmi3FmuState) -> Fmi3Status {
    const F: &str = "fmi3SetFMUState";
    unsafe {
        with::<M>(c, F, fsm::FMU_STATE, |h| {
            if state.is_null() {
                return h.instance.reject(F, "a pointer argument is NULL");
            }
            if !h.owns(state) {
                return foreign_state(h, F);
            }
            h.instance.set_fmu_state(&*state.cast::<Snapshot<M>>())
        })
    }
}

/// # Safety
/// See [`with`]; `state` must be writable.
pub unsafe fn free_fmu_state<M: Model>(c: Fmi3Instance, state: *mut Fmi3FmuState) -> Fmi3Status {
    const F: &str = "fmi3FreeFMUState";
    unsafe {
        with::<M>(c, F, fsm::FMU_STATE, |h| {
            if state.is_null() {
                return h.instance.reject(F, "a pointer argument is NULL");
            }
            if (*state).is_null() {
                return Status::Ok;
            }
            if !h.owns(*state) {
                return foreign_state(h, F);
            }
            let status = h.instance.free_fmu_state();
            if status == Status::Ok {
                h.states.retain(|&p| p != (*state).cast());
                drop(Box::from_raw((*state).cast::<Snapshot<M>>()));
                *state = std::ptr::null_mut();
            }
            status
        })
    }
}

/// # Safety
/// See [`with`]; `size` must be writable.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: Fmi3Instance,
    state: Fmi3FmuState,
    size: *mut usize,
) -> Fmi3Status {
    const F: &str = "fmi3SerializedFMUStateSize";
    unsafe {
        with::<M>(c, F, fsm::FMU_STATE, |h| {
            if state.is_null() || size.is_null() {
                return h.instance.reject(F, "a pointer argument is NULL");
            }
            if !h.owns(state) {
                return foreign_state(h, F);
            }
            let mut bytes = Vec::new();
            let status = h
                .instance
                .serialize_fmu_state(&*state.cast::<Snapshot<M>>(), &mut bytes);
            *size = bytes.len();
            status
        })
    }
}

/// # Safety
/// See [`with`]; `out` must hold `size` bytes.
pub unsafe fn serialize_fmu_state<M: Model>(
    c: Fmi3Instance,
    state: Fmi3FmuState,
    out: *mut u8,
    size: usize,
) -> Fmi3Status {
    const F: &str = "fmi3SerializeFMUState";
    unsafe {
        with::<M>(c, F, fsm::FMU_STATE, |h| {
            if state.is_null() || out.is_null() {
                return h.instance.reject(F, "a pointer argument is NULL");
            }
            if !h.owns(state) {
                return foreign_state(h, F);
            }
            let mut bytes = Vec::new();
            let status = h
                .instance
                .serialize_fmu_state(&*state.cast::<Snapshot<M>>(), &mut bytes);
            if status != Status::Ok {
                return status;
            }
            if bytes.len() > size {
                return h.instance.reject(
                    F,
                    &format!(
                        "the buffer holds {size} bytes; the state needs {}",
                        bytes.len()
                    ),
                );
            }
            std::ptr::copy_nonoverlapping(bytes.as_ptr(), out, bytes.len());
            status
        })
    }
}

/// # Safety
/// See [`with`]; `bytes` must hold `size` bytes, `state` must be writable.
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: Fmi3Instance,
    bytes: *const u8,
    size: usize,
    state: *mut Fmi3FmuState,
) -> Fmi3Status {
    const F: &str = "fmi3DeserializeFMUState";
    unsafe {
        with::<M>(c, F, fsm::FMU_STATE, |h| {
            let Some(bytes) = slice(bytes, size) else {
                return h.instance.reject(F, "a pointer argument is NULL");
            };
            if state.is_null() {
                return h.instance.reject(F, "a pointer argument is NULL");
            }
            if !(*state).is_null() && !h.owns(*state) {
                return foreign_state(h, F);
            }
            let mut snapshot = None;
            let status = h.instance.deserialize_fmu_state(bytes, &mut snapshot);
            if let Some(snapshot) = snapshot {
                if !(*state).is_null() {
                    h.states.retain(|&p| p != (*state).cast());
                    drop(Box::from_raw((*state).cast::<Snapshot<M>>()));
                }
                let pointer = Box::into_raw(snapshot);
                h.states.push(pointer);
                *state = pointer.cast();
            }
            status
        })
    }
}

/// The state an instance is in (for the layer's tests).
#[cfg(test)]
pub(crate) unsafe fn state_of<M: Model>(c: Fmi3Instance) -> State {
    unsafe { (*c.cast::<Handle<M>>()).instance.state() }
}
