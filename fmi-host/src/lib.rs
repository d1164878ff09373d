//! A small FMI 2.0 co-simulation host over the C ABI, for measuring the built FMUs as a C master
//! meets them.
//!
//! [`Fmu::open`] unpacks a `.fmu` (its `modelDescription.xml`, this platform's library
//! `binaries/<platform>/<modelIdentifier>.<so|dll|dylib>` and `resources/`) into a fresh temporary
//! folder, loads the library at run time (`libloading`: `dlopen`/`LoadLibrary`) and resolves the
//! `fmi2*` functions the host calls; [`Fmu::instantiate`] gives an [`Instance`] whose methods are
//! those calls (`fmi2Instantiate`, `fmi2SetupExperiment`, `fmi2EnterInitializationMode`,
//! `fmi2ExitInitializationMode`, `fmi2SetReal`, `fmi2GetReal`, `fmi2DoStep`, `fmi2Terminate`,
//! `fmi2FreeInstance`), each status other than fmi2OK an error naming the call. Nothing here knows
//! a model: no `fmu-*` crate is linked, the models are reached only through the libraries that
//! `build-fmu` packaged.
//!
//! The callbacks are those of a C master: `calloc` and `free` of the C library, no
//! `stepFinished` (synchronous doStep). The logger is NULL: the FMI 2.0 logger is a C variadic
//! function, which stable Rust can call but not define; a refused call is reported here by name
//! and status, and the FMU's own message is seen by running it under a master with a logger
//! (fmpy with `logging_on`).

use std::ffi::{CStr, CString, c_int, c_void};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use fmi_export::ffi::{
    FMI2_FALSE, FMI2_TRUE, Fmi2Boolean, Fmi2CallbackFunctions, Fmi2Component, Fmi2Status,
    Fmi2String, Fmi2ValueReference,
};

mod description;
pub use description::{Description, Variable};

/// The command that builds the FMUs this host loads (for this machine only, the fast way).
pub const BUILD_COMMAND: &str =
    "cargo run --release -p build-fmu -- --out target/fmu --platforms native";

/// The FMI 2.0 platform folder and library extension of the host, if FMI 2.0 names one.
pub const PLATFORM: Option<(&str, &str)> =
    if cfg!(all(target_os = "linux", target_pointer_width = "64")) {
        Some(("linux64", "so"))
    } else if cfg!(all(windows, target_pointer_width = "64")) {
        Some(("win64", "dll"))
    } else if cfg!(target_os = "macos") {
        Some(("darwin64", "dylib"))
    } else {
        None
    };

#[derive(Debug, thiserror::Error)]
pub enum HostError {
    #[error(
        "{} does not exist: build the FMUs first with `{BUILD_COMMAND}` in the checkout (or set FJR_FMU_DIR to a folder that holds them)",
        path.display()
    )]
    NotBuilt { path: PathBuf },
    #[error("{}: {what}", path.display())]
    Package { path: PathBuf, what: String },
    #[error("loading {}: {source}", path.display())]
    Load {
        path: PathBuf,
        source: libloading::Error,
    },
    #[error("{model}: no Real variable named `{name}`")]
    UnknownVariable { model: String, name: String },
    #[error("{instance}: fmi2Instantiate returned NULL (GUID or resource location refused)")]
    NotInstantiated { instance: String },
    #[error("{instance}: {call} answered {}", status_name(*status))]
    Refused {
        instance: String,
        call: &'static str,
        status: Fmi2Status,
    },
    #[error("{instance}: {call} with {vrs} value references and {values} values")]
    Lengths {
        instance: String,
        call: &'static str,
        vrs: usize,
        values: usize,
    },
}

fn status_name(status: Fmi2Status) -> String {
    match status {
        0 => "fmi2OK".into(),
        1 => "fmi2Warning".into(),
        2 => "fmi2Discard".into(),
        3 => "fmi2Error".into(),
        4 => "fmi2Fatal".into(),
        5 => "fmi2Pending".into(),
        other => format!("the unknown status {other}"),
    }
}

// fmi2FunctionTypes.h, the functions this host calls.
type GetVersion = unsafe extern "C" fn() -> Fmi2String;
type Instantiate = unsafe extern "C" fn(
    Fmi2String,
    c_int,
    Fmi2String,
    Fmi2String,
    *const Fmi2CallbackFunctions,
    Fmi2Boolean,
    Fmi2Boolean,
) -> Fmi2Component;
type FreeInstance = unsafe extern "C" fn(Fmi2Component);
type SetupExperiment =
    unsafe extern "C" fn(Fmi2Component, Fmi2Boolean, f64, f64, Fmi2Boolean, f64) -> Fmi2Status;
type ModeChange = unsafe extern "C" fn(Fmi2Component) -> Fmi2Status;
type GetReal =
    unsafe extern "C" fn(Fmi2Component, *const Fmi2ValueReference, usize, *mut f64) -> Fmi2Status;
type SetReal =
    unsafe extern "C" fn(Fmi2Component, *const Fmi2ValueReference, usize, *const f64) -> Fmi2Status;
type DoStep = unsafe extern "C" fn(Fmi2Component, f64, f64, Fmi2Boolean) -> Fmi2Status;

/// The resolved entry points; valid while the [`Fmu`] that holds them keeps the library loaded.
#[derive(Clone, Copy)]
struct Api {
    instantiate: Instantiate,
    free_instance: FreeInstance,
    setup_experiment: SetupExperiment,
    enter_initialization_mode: ModeChange,
    exit_initialization_mode: ModeChange,
    terminate: ModeChange,
    get_real: GetReal,
    set_real: SetReal,
    do_step: DoStep,
}

unsafe extern "C" {
    fn calloc(count: usize, size: usize) -> *mut c_void;
    fn free(pointer: *mut c_void);
}

/// A temporary folder, removed when dropped.
struct Unpacked(PathBuf);

impl Drop for Unpacked {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// An unpacked, loaded FMU. Fields drop in order: the library is unloaded before its folder is
/// removed.
pub struct Fmu {
    api: Api,
    description: Description,
    resource_uri: CString,
    guid: CString,
    _library: libloading::Library,
    _unpacked: Unpacked,
}

/// `file:` URI of an absolute path, percent-encoding every byte outside the unreserved set.
fn file_uri(path: &Path) -> String {
    let text = path.to_string_lossy().replace('\\', "/");
    let mut uri = String::from(if text.starts_with('/') {
        "file://"
    } else {
        "file:///"
    });
    for b in text.bytes() {
        if b.is_ascii_alphanumeric() || b"-._~/:".contains(&b) {
            uri.push(b as char);
        } else {
            uri.push_str(&format!("%{b:02X}"));
        }
    }
    uri
}

fn fresh_folder(model: &str) -> std::io::Result<PathBuf> {
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    loop {
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("fmi-host-{}-{n}-{model}", std::process::id()));
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
}

impl Fmu {
    /// Unpacks and loads the `.fmu` at `path`. A missing file is [`HostError::NotBuilt`], which
    /// names the command that builds it.
    pub fn open(path: &Path) -> Result<Self, HostError> {
        let package = |what: String| HostError::Package {
            path: path.to_owned(),
            what,
        };
        if !path.is_file() {
            return Err(HostError::NotBuilt {
                path: path.to_owned(),
            });
        }
        let (platform, extension) = PLATFORM
            .ok_or_else(|| package("FMI 2.0 names no binaries folder for this platform".into()))?;
        let file = std::fs::File::open(path).map_err(|e| package(e.to_string()))?;
        let mut zip = zip::ZipArchive::new(file).map_err(|e| package(format!("not a zip: {e}")))?;
        let mut xml = String::new();
        zip.by_name("modelDescription.xml")
            .map_err(|e| package(format!("modelDescription.xml: {e}")))?
            .read_to_string(&mut xml)
            .map_err(|e| package(format!("modelDescription.xml: {e}")))?;
        let description = Description::parse(&xml).map_err(package)?;
        let id = description.model_identifier.clone();
        let library_entry = format!("binaries/{platform}/{id}.{extension}");
        if zip.index_for_name(&library_entry).is_none() {
            return Err(package(format!(
                "no {library_entry}: the FMU was not built for this platform"
            )));
        }
        let dir = Unpacked(fresh_folder(&id).map_err(|e| package(format!("temp folder: {e}")))?);
        for i in 0..zip.len() {
            let mut entry = zip.by_index(i).map_err(|e| package(e.to_string()))?;
            let Some(name) = entry.enclosed_name() else {
                return Err(package(format!("unsafe entry name {:?}", entry.name())));
            };
            let wanted = name.starts_with("resources") || name == Path::new(&library_entry);
            if !wanted || entry.is_dir() {
                continue;
            }
            let target = dir.0.join(&name);
            let written = (|| {
                std::fs::create_dir_all(target.parent().expect("inside the folder"))?;
                std::io::copy(&mut entry, &mut std::fs::File::create(&target)?)
            })();
            written.map_err(|e| package(format!("unpacking {}: {e}", name.display())))?;
        }
        let resources = dir.0.join("resources");
        std::fs::create_dir_all(&resources).map_err(|e| package(e.to_string()))?;
        let library_path = dir.0.join(&library_entry);
        // SAFETY: loading runs the library's initialisers; an FMU's library is meant to be loaded
        // by a master, and this one was built by this workspace.
        let library = unsafe { libloading::Library::new(&library_path) }.map_err(|source| {
            HostError::Load {
                path: path.to_owned(),
                source,
            }
        })?;
        let (api, version) = resolve(&library).map_err(|source| HostError::Load {
            path: path.to_owned(),
            source,
        })?;
        // SAFETY: fmi2GetVersion returns a static NUL-terminated string.
        let version = unsafe { CStr::from_ptr(version()) }.to_string_lossy();
        if version != "2.0" {
            return Err(package(format!(
                "fmi2GetVersion answers \"{version}\", not \"2.0\""
            )));
        }
        let guid = CString::new(description.guid.clone()).map_err(|e| package(e.to_string()))?;
        let resource_uri =
            CString::new(file_uri(&resources)).map_err(|e| package(e.to_string()))?;
        Ok(Self {
            api,
            description,
            resource_uri,
            guid,
            _library: library,
            _unpacked: dir,
        })
    }

    pub fn description(&self) -> &Description {
        &self.description
    }

    /// The value reference of the Real variable `name`.
    pub fn real_vr(&self, name: &str) -> Result<u32, HostError> {
        match self.description.variables.get(name) {
            Some(v) if v.is_real => Ok(v.value_reference),
            _ => Err(HostError::UnknownVariable {
                model: self.description.model_identifier.clone(),
                name: name.to_owned(),
            }),
        }
    }

    /// `fmi2Instantiate` as a co-simulation slave, not visible, logging off.
    pub fn instantiate(&self, instance_name: &str) -> Result<Instance<'_>, HostError> {
        let name = CString::new(instance_name).map_err(|e| HostError::Package {
            path: PathBuf::from(instance_name),
            what: e.to_string(),
        })?;
        let functions = Box::new(Fmi2CallbackFunctions {
            logger: None,
            allocate_memory: Some(calloc),
            free_memory: Some(free),
            step_finished: None,
            component_environment: std::ptr::null_mut(),
        });
        // SAFETY: every pointer is a live NUL-terminated string or the boxed callbacks, all kept
        // in the Instance for as long as the component lives.
        let component = unsafe {
            (self.api.instantiate)(
                name.as_ptr(),
                1, // fmi2CoSimulation
                self.guid.as_ptr(),
                self.resource_uri.as_ptr(),
                &*functions,
                FMI2_FALSE,
                FMI2_FALSE,
            )
        };
        if component.is_null() {
            return Err(HostError::NotInstantiated {
                instance: instance_name.to_owned(),
            });
        }
        Ok(Instance {
            api: self.api,
            component,
            name: instance_name.to_owned(),
            _functions: functions,
            _c_name: name,
            _fmu: std::marker::PhantomData,
        })
    }
}

fn resolve(library: &libloading::Library) -> Result<(Api, GetVersion), libloading::Error> {
    // SAFETY: each symbol has the type fmi2FunctionTypes.h gives it; the pointers are used only
    // while the library stays loaded (an Instance borrows its Fmu).
    unsafe {
        let version: GetVersion = *library.get(b"fmi2GetVersion\0")?;
        let api = Api {
            instantiate: *library.get(b"fmi2Instantiate\0")?,
            free_instance: *library.get(b"fmi2FreeInstance\0")?,
            setup_experiment: *library.get(b"fmi2SetupExperiment\0")?,
            enter_initialization_mode: *library.get(b"fmi2EnterInitializationMode\0")?,
            exit_initialization_mode: *library.get(b"fmi2ExitInitializationMode\0")?,
            terminate: *library.get(b"fmi2Terminate\0")?,
            get_real: *library.get(b"fmi2GetReal\0")?,
            set_real: *library.get(b"fmi2SetReal\0")?,
            do_step: *library.get(b"fmi2DoStep\0")?,
        };
        Ok((api, version))
    }
}

/// One instantiated FMU; freed (`fmi2FreeInstance`) when dropped.
pub struct Instance<'a> {
    api: Api,
    component: Fmi2Component,
    name: String,
    _functions: Box<Fmi2CallbackFunctions>,
    _c_name: CString,
    _fmu: std::marker::PhantomData<&'a Fmu>,
}

impl Instance<'_> {
    fn check(&self, call: &'static str, status: Fmi2Status) -> Result<(), HostError> {
        if status == 0 {
            Ok(())
        } else {
            Err(HostError::Refused {
                instance: self.name.clone(),
                call,
                status,
            })
        }
    }

    fn lengths(&self, call: &'static str, vrs: usize, values: usize) -> Result<(), HostError> {
        if vrs == values {
            Ok(())
        } else {
            Err(HostError::Lengths {
                instance: self.name.clone(),
                call,
                vrs,
                values,
            })
        }
    }

    /// `fmi2SetupExperiment` without tolerance, with the stop time if given.
    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> Result<(), HostError> {
        let defined = if stop.is_some() {
            FMI2_TRUE
        } else {
            FMI2_FALSE
        };
        // SAFETY: a live component of this library.
        let status = unsafe {
            (self.api.setup_experiment)(
                self.component,
                FMI2_FALSE,
                0.0,
                start,
                defined,
                stop.unwrap_or(0.0),
            )
        };
        self.check("fmi2SetupExperiment", status)
    }

    pub fn enter_initialization_mode(&mut self) -> Result<(), HostError> {
        // SAFETY: a live component of this library.
        let status = unsafe { (self.api.enter_initialization_mode)(self.component) };
        self.check("fmi2EnterInitializationMode", status)
    }

    pub fn exit_initialization_mode(&mut self) -> Result<(), HostError> {
        // SAFETY: a live component of this library.
        let status = unsafe { (self.api.exit_initialization_mode)(self.component) };
        self.check("fmi2ExitInitializationMode", status)
    }

    pub fn terminate(&mut self) -> Result<(), HostError> {
        // SAFETY: a live component of this library.
        let status = unsafe { (self.api.terminate)(self.component) };
        self.check("fmi2Terminate", status)
    }

    /// `fmi2GetReal` of `vrs` into `values` (of the same length).
    pub fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), HostError> {
        self.lengths("fmi2GetReal", vrs.len(), values.len())?;
        // SAFETY: both arrays hold vrs.len() elements.
        let status = unsafe {
            (self.api.get_real)(self.component, vrs.as_ptr(), vrs.len(), values.as_mut_ptr())
        };
        self.check("fmi2GetReal", status)
    }

    /// `fmi2SetReal` of `values` to `vrs` (of the same length).
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), HostError> {
        self.lengths("fmi2SetReal", vrs.len(), values.len())?;
        // SAFETY: both arrays hold vrs.len() elements.
        let status = unsafe {
            (self.api.set_real)(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr())
        };
        self.check("fmi2SetReal", status)
    }

    /// `fmi2DoStep(t, h, noSetFMUStatePriorToCurrentPoint = true)`.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), HostError> {
        // SAFETY: a live component of this library.
        let status = unsafe { (self.api.do_step)(self.component, t, h, FMI2_TRUE) };
        self.check("fmi2DoStep", status)
    }
}

impl Drop for Instance<'_> {
    fn drop(&mut self) {
        // SAFETY: the component came from this library's fmi2Instantiate and is freed only here.
        unsafe { (self.api.free_instance)(self.component) }
    }
}

/// CPU time of this process in seconds (all threads), where the C library offers
/// `clock_gettime(CLOCK_PROCESS_CPUTIME_ID)` (Linux, macOS; `None` elsewhere); on a machine
/// shared with other work it is a steadier measure of a single-threaded loop's cost than the
/// wall time.
#[cfg(any(
    all(target_os = "linux", target_pointer_width = "64"),
    target_os = "macos"
))]
pub fn process_cpu_time() -> Option<f64> {
    #[repr(C)]
    struct Timespec {
        seconds: i64,
        nanoseconds: i64,
    }
    unsafe extern "C" {
        fn clock_gettime(clock: c_int, time: *mut Timespec) -> c_int;
    }
    const CLOCK_PROCESS_CPUTIME_ID: c_int = if cfg!(target_os = "macos") { 12 } else { 2 };
    let mut time = Timespec {
        seconds: 0,
        nanoseconds: 0,
    };
    // SAFETY: a valid clock id of this platform and a timespec of its 64-bit layout.
    let status = unsafe { clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &mut time) };
    (status == 0).then_some(time.seconds as f64 + time.nanoseconds as f64 * 1e-9)
}

/// CPU time of this process: not offered on this platform.
#[cfg(not(any(
    all(target_os = "linux", target_pointer_width = "64"),
    target_os = "macos"
)))]
pub fn process_cpu_time() -> Option<f64> {
    None
}

#[cfg(test)]
mod tests;
