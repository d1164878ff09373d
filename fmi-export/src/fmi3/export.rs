//! [`export_fmi3!`](crate::export_fmi3): every function of the FMI 3.0 function list (the
//! `fmi3*TYPE`s of `fmi3FunctionTypes.h`) as a C symbol for one model.

/// Exports every `fmi3*` function for a model type; [`export_fmu!`](crate::export_fmu) invokes it,
/// so a model crate never names a standard.
#[macro_export]
macro_rules! export_fmi3 {
    ($model:ty) => {
        #[allow(
            unsafe_code,
            non_snake_case,
            unused_imports,
            clippy::missing_safety_doc,
            clippy::too_many_arguments
        )]
        mod fmi3_exports {
            use super::*;
            use std::ffi::{c_char, c_void};
            use $crate::fmi3::ffi::{
                self as ffi, Fmi3Boolean, Fmi3FmuState, Fmi3Instance, Fmi3InstanceEnvironment,
                Fmi3IntermediateUpdateCallback, Fmi3LogMessageCallback, Fmi3Status, Fmi3String,
                Fmi3ValueReference,
            };
            use $crate::fmi3::fsm;
            type M = $model;
            type Vr = *const Fmi3ValueReference;

            #[unsafe(no_mangle)]
            pub extern "C" fn fmi3GetVersion() -> Fmi3String {
                ffi::version()
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetDebugLogging(
                c: Fmi3Instance,
                on: Fmi3Boolean,
                n: usize,
                categories: *const Fmi3String,
            ) -> Fmi3Status {
                unsafe { ffi::set_debug_logging::<M>(c, on, n, categories) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
                name: Fmi3String,
                token: Fmi3String,
                resource_path: Fmi3String,
                visible: Fmi3Boolean,
                logging_on: Fmi3Boolean,
                event_mode_used: Fmi3Boolean,
                early_return_allowed: Fmi3Boolean,
                required: Vr,
                n_required: usize,
                environment: Fmi3InstanceEnvironment,
                log_message: Option<Fmi3LogMessageCallback>,
                _intermediate_update: Fmi3IntermediateUpdateCallback,
            ) -> Fmi3Instance {
                unsafe {
                    ffi::instantiate::<M>(
                        name,
                        token,
                        resource_path,
                        visible,
                        logging_on,
                        event_mode_used,
                        early_return_allowed,
                        required,
                        n_required,
                        environment,
                        log_message,
                    )
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3InstantiateModelExchange(
                _name: Fmi3String,
                _token: Fmi3String,
                _resource_path: Fmi3String,
                _visible: Fmi3Boolean,
                _logging_on: Fmi3Boolean,
                environment: Fmi3InstanceEnvironment,
                log_message: Option<Fmi3LogMessageCallback>,
            ) -> Fmi3Instance {
                unsafe {
                    ffi::refuse_instantiation(
                        "fmi3InstantiateModelExchange",
                        "model exchange",
                        environment,
                        log_message,
                    )
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
                _name: Fmi3String,
                _token: Fmi3String,
                _resource_path: Fmi3String,
                _visible: Fmi3Boolean,
                _logging_on: Fmi3Boolean,
                environment: Fmi3InstanceEnvironment,
                log_message: Option<Fmi3LogMessageCallback>,
                _clock_update: Option<unsafe extern "C" fn(Fmi3InstanceEnvironment)>,
                _lock_preemption: Option<unsafe extern "C" fn()>,
                _unlock_preemption: Option<unsafe extern "C" fn()>,
            ) -> Fmi3Instance {
                unsafe {
                    ffi::refuse_instantiation(
                        "fmi3InstantiateScheduledExecution",
                        "scheduled execution",
                        environment,
                        log_message,
                    )
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3FreeInstance(c: Fmi3Instance) {
                unsafe { ffi::free_instance::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3EnterInitializationMode(
                c: Fmi3Instance,
                tolerance_defined: Fmi3Boolean,
                tolerance: f64,
                start_time: f64,
                stop_time_defined: Fmi3Boolean,
                stop_time: f64,
            ) -> Fmi3Status {
                unsafe {
                    ffi::enter_initialization_mode::<M>(
                        c,
                        tolerance_defined,
                        tolerance,
                        start_time,
                        stop_time_defined,
                        stop_time,
                    )
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3ExitInitializationMode(c: Fmi3Instance) -> Fmi3Status {
                unsafe { ffi::exit_initialization_mode::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3Terminate(c: Fmi3Instance) -> Fmi3Status {
                unsafe { ffi::terminate::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3Reset(c: Fmi3Instance) -> Fmi3Status {
                unsafe { ffi::reset::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetFloat64(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                values: *mut f64,
                n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::get::<M, f64>(c, vr, nvr, values, n_values) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetFloat64(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                values: *const f64,
                n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::set::<M, f64>(c, vr, nvr, values, n_values) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetInt32(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                values: *mut i32,
                n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::get::<M, i32>(c, vr, nvr, values, n_values) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetInt32(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                values: *const i32,
                n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::set::<M, i32>(c, vr, nvr, values, n_values) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetBoolean(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                values: *mut Fmi3Boolean,
                n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::get::<M, Fmi3Boolean>(c, vr, nvr, values, n_values) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetBoolean(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                values: *const Fmi3Boolean,
                n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::set::<M, Fmi3Boolean>(c, vr, nvr, values, n_values) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetFloat32(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                _values: *mut f32,
                _n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::no_such_type::<M>(c, "fmi3GetFloat32", "Float32", vr, nvr, false) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetFloat32(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                _values: *const f32,
                _n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::no_such_type::<M>(c, "fmi3SetFloat32", "Float32", vr, nvr, true) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetInt8(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                _values: *mut i8,
                _n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::no_such_type::<M>(c, "fmi3GetInt8", "Int8", vr, nvr, false) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetInt8(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                _values: *const i8,
                _n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::no_such_type::<M>(c, "fmi3SetInt8", "Int8", vr, nvr, true) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetUInt8(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                _values: *mut u8,
                _n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::no_such_type::<M>(c, "fmi3GetUInt8", "UInt8", vr, nvr, false) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetUInt8(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                _values: *const u8,
                _n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::no_such_type::<M>(c, "fmi3SetUInt8", "UInt8", vr, nvr, true) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetInt16(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                _values: *mut i16,
                _n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::no_such_type::<M>(c, "fmi3GetInt16", "Int16", vr, nvr, false) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetInt16(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                _values: *const i16,
                _n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::no_such_type::<M>(c, "fmi3SetInt16", "Int16", vr, nvr, true) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetUInt16(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                _values: *mut u16,
                _n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::no_such_type::<M>(c, "fmi3GetUInt16", "UInt16", vr, nvr, false) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetUInt16(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                _values: *const u16,
                _n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::no_such_type::<M>(c, "fmi3SetUInt16", "UInt16", vr, nvr, true) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetUInt32(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                _values: *mut u32,
                _n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::no_such_type::<M>(c, "fmi3GetUInt32", "UInt32", vr, nvr, false) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetUInt32(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                _values: *const u32,
                _n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::no_such_type::<M>(c, "fmi3SetUInt32", "UInt32", vr, nvr, true) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetInt64(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                _values: *mut i64,
                _n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::no_such_type::<M>(c, "fmi3GetInt64", "Int64", vr, nvr, false) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetInt64(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                _values: *const i64,
                _n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::no_such_type::<M>(c, "fmi3SetInt64", "Int64", vr, nvr, true) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetUInt64(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                _values: *mut u64,
                _n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::no_such_type::<M>(c, "fmi3GetUInt64", "UInt64", vr, nvr, false) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetUInt64(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                _values: *const u64,
                _n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::no_such_type::<M>(c, "fmi3SetUInt64", "UInt64", vr, nvr, true) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetString(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                _values: *mut Fmi3String,
                _n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::no_such_type::<M>(c, "fmi3GetString", "String", vr, nvr, false) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetString(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                _values: *const Fmi3String,
                _n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::no_such_type::<M>(c, "fmi3SetString", "String", vr, nvr, true) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetBinary(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                _sizes: *mut usize,
                _values: *mut *const u8,
                _n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::no_such_type::<M>(c, "fmi3GetBinary", "Binary", vr, nvr, false) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetBinary(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                _sizes: *const usize,
                _values: *const *const u8,
                _n_values: usize,
            ) -> Fmi3Status {
                unsafe { ffi::no_such_type::<M>(c, "fmi3SetBinary", "Binary", vr, nvr, true) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetClock(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                _values: *mut Fmi3Boolean,
            ) -> Fmi3Status {
                unsafe { ffi::no_such_type::<M>(c, "fmi3GetClock", "Clock", vr, nvr, false) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetClock(
                c: Fmi3Instance,
                vr: Vr,
                nvr: usize,
                _values: *const Fmi3Boolean,
            ) -> Fmi3Status {
                unsafe { ffi::no_such_type::<M>(c, "fmi3SetClock", "Clock", vr, nvr, true) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetFMUState(
                c: Fmi3Instance,
                state: *mut Fmi3FmuState,
            ) -> Fmi3Status {
                unsafe { ffi::get_fmu_state::<M>(c, state) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetFMUState(
                c: Fmi3Instance,
                state: Fmi3FmuState,
            ) -> Fmi3Status {
                unsafe { ffi::set_fmu_state::<M>(c, state) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3FreeFMUState(
                c: Fmi3Instance,
                state: *mut Fmi3FmuState,
            ) -> Fmi3Status {
                unsafe { ffi::free_fmu_state::<M>(c, state) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
                c: Fmi3Instance,
                state: Fmi3FmuState,
                size: *mut usize,
            ) -> Fmi3Status {
                unsafe { ffi::serialized_fmu_state_size::<M>(c, state, size) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SerializeFMUState(
                c: Fmi3Instance,
                state: Fmi3FmuState,
                bytes: *mut u8,
                size: usize,
            ) -> Fmi3Status {
                unsafe { ffi::serialize_fmu_state::<M>(c, state, bytes, size) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3DeserializeFMUState(
                c: Fmi3Instance,
                bytes: *const u8,
                size: usize,
                state: *mut Fmi3FmuState,
            ) -> Fmi3Status {
                unsafe { ffi::deserialize_fmu_state::<M>(c, bytes, size, state) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3DoStep(
                c: Fmi3Instance,
                time: f64,
                step: f64,
                no_set_prior: Fmi3Boolean,
                event_handling_needed: *mut Fmi3Boolean,
                terminate_simulation: *mut Fmi3Boolean,
                early_return: *mut Fmi3Boolean,
                last_successful_time: *mut f64,
            ) -> Fmi3Status {
                unsafe {
                    ffi::do_step::<M>(
                        c,
                        time,
                        step,
                        no_set_prior,
                        event_handling_needed,
                        terminate_simulation,
                        early_return,
                        last_successful_time,
                    )
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3EnterEventMode(c: Fmi3Instance) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3EnterEventMode", fsm::ENTER_EVENT_MODE, "this FMU has no event mode (hasEventMode=\"false\")") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3EnterStepMode(c: Fmi3Instance) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3EnterStepMode", fsm::ENTER_STEP_MODE, "without event mode, fmi3ExitInitializationMode enters Step Mode directly") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3EnterConfigurationMode(c: Fmi3Instance) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3EnterConfigurationMode", fsm::CONFIGURATION_MODE, "this FMU has no structural parameters") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3ExitConfigurationMode(c: Fmi3Instance) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3ExitConfigurationMode", fsm::CONFIGURATION_MODE, "this FMU has no structural parameters") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3EvaluateDiscreteStates(c: Fmi3Instance) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3EvaluateDiscreteStates", fsm::DISCRETE_STATES, "this FMU has no event mode (hasEventMode=\"false\")") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3UpdateDiscreteStates(c: Fmi3Instance, _a: *mut Fmi3Boolean, _b: *mut Fmi3Boolean, _cs: *mut Fmi3Boolean, _d: *mut Fmi3Boolean, _e: *mut Fmi3Boolean, _f: *mut f64) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3UpdateDiscreteStates", fsm::DISCRETE_STATES, "this FMU has no event mode (hasEventMode=\"false\")") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetNumberOfVariableDependencies(c: Fmi3Instance, _vr: Fmi3ValueReference, _n: *mut usize) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3GetNumberOfVariableDependencies", fsm::DEPENDENCIES, "dependency information is given in modelDescription.xml (ModelStructure) only") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetVariableDependencies(c: Fmi3Instance, _vr: Fmi3ValueReference, _ei: *mut usize, _ind: *mut Fmi3ValueReference, _eii: *mut usize, _kinds: *mut i32, _n: usize) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3GetVariableDependencies", fsm::DEPENDENCIES, "dependency information is given in modelDescription.xml (ModelStructure) only") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetDirectionalDerivative(c: Fmi3Instance, _u: Vr, _nu: usize, _k: Vr, _nk: usize, _seed: *const f64, _ns: usize, _sens: *mut f64, _nsens: usize) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3GetDirectionalDerivative", fsm::DERIVATIVES, "directional derivatives are not provided (providesDirectionalDerivatives=\"false\")") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetAdjointDerivative(c: Fmi3Instance, _u: Vr, _nu: usize, _k: Vr, _nk: usize, _seed: *const f64, _ns: usize, _sens: *mut f64, _nsens: usize) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3GetAdjointDerivative", fsm::DERIVATIVES, "adjoint derivatives are not provided (providesAdjointDerivatives=\"false\")") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetOutputDerivatives(c: Fmi3Instance, _vr: Vr, _nvr: usize, _orders: *const i32, _values: *mut f64, _nv: usize) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3GetOutputDerivatives", fsm::OUTPUT_DERIVATIVES, "output derivatives are not provided (maxOutputDerivativeOrder=\"0\")") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetIntervalDecimal(c: Fmi3Instance, _vr: Vr, _nvr: usize, _i: *mut f64, _q: *mut i32) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3GetIntervalDecimal", fsm::CLOCKS, "this FMU has no clocks") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetIntervalFraction(c: Fmi3Instance, _vr: Vr, _nvr: usize, _cs: *mut u64, _r: *mut u64, _q: *mut i32) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3GetIntervalFraction", fsm::CLOCKS, "this FMU has no clocks") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetShiftDecimal(c: Fmi3Instance, _vr: Vr, _nvr: usize, _s: *mut f64) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3GetShiftDecimal", fsm::CLOCKS, "this FMU has no clocks") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetShiftFraction(c: Fmi3Instance, _vr: Vr, _nvr: usize, _cs: *mut u64, _r: *mut u64) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3GetShiftFraction", fsm::CLOCKS, "this FMU has no clocks") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetIntervalDecimal(c: Fmi3Instance, _vr: Vr, _nvr: usize, _i: *const f64) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3SetIntervalDecimal", fsm::CLOCKS, "this FMU has no clocks") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetIntervalFraction(c: Fmi3Instance, _vr: Vr, _nvr: usize, _cs: *const u64, _r: *const u64) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3SetIntervalFraction", fsm::CLOCKS, "this FMU has no clocks") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetShiftDecimal(c: Fmi3Instance, _vr: Vr, _nvr: usize, _s: *const f64) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3SetShiftDecimal", fsm::CLOCKS, "this FMU has no clocks") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetShiftFraction(c: Fmi3Instance, _vr: Vr, _nvr: usize, _cs: *const u64, _r: *const u64) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3SetShiftFraction", fsm::CLOCKS, "this FMU has no clocks") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3ActivateModelPartition(c: Fmi3Instance, _clock: Fmi3ValueReference, _t: f64) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3ActivateModelPartition", fsm::CLOCKS, "this FMU supports co-simulation only, not scheduled execution") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3EnterContinuousTimeMode(c: Fmi3Instance) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3EnterContinuousTimeMode", fsm::MODEL_EXCHANGE, "this FMU supports co-simulation only, not model exchange") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3CompletedIntegratorStep(c: Fmi3Instance, _no_set_prior: Fmi3Boolean, _a: *mut Fmi3Boolean, _b: *mut Fmi3Boolean) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3CompletedIntegratorStep", fsm::MODEL_EXCHANGE, "this FMU supports co-simulation only, not model exchange") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetTime(c: Fmi3Instance, _t: f64) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3SetTime", fsm::MODEL_EXCHANGE, "this FMU supports co-simulation only, not model exchange") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetContinuousStates(c: Fmi3Instance, _x: *const f64, _n: usize) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3SetContinuousStates", fsm::MODEL_EXCHANGE, "this FMU supports co-simulation only, not model exchange") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetContinuousStateDerivatives(c: Fmi3Instance, _x: *mut f64, _n: usize) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3GetContinuousStateDerivatives", fsm::MODEL_EXCHANGE, "this FMU supports co-simulation only, not model exchange") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetEventIndicators(c: Fmi3Instance, _x: *mut f64, _n: usize) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3GetEventIndicators", fsm::MODEL_EXCHANGE, "this FMU supports co-simulation only, not model exchange") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetContinuousStates(c: Fmi3Instance, _x: *mut f64, _n: usize) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3GetContinuousStates", fsm::MODEL_EXCHANGE, "this FMU supports co-simulation only, not model exchange") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetNominalsOfContinuousStates(c: Fmi3Instance, _x: *mut f64, _n: usize) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3GetNominalsOfContinuousStates", fsm::MODEL_EXCHANGE, "this FMU supports co-simulation only, not model exchange") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetNumberOfEventIndicators(c: Fmi3Instance, _n: *mut usize) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3GetNumberOfEventIndicators", fsm::MODEL_EXCHANGE, "this FMU supports co-simulation only, not model exchange") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetNumberOfContinuousStates(c: Fmi3Instance, _n: *mut usize) -> Fmi3Status {
                unsafe { ffi::unsupported::<M>(c, "fmi3GetNumberOfContinuousStates", fsm::MODEL_EXCHANGE, "this FMU supports co-simulation only, not model exchange") }
            }
        }
    };
}
