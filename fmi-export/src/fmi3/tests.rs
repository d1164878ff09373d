//! The FMI 3.0 entry points on the layer's test model, called as an importer would.

use std::ffi::CString;

use super::ffi::*;
use crate::fsm::State;
use crate::test_model::{GAIN, Integrator, U, Y};

type M = Integrator;

fn token() -> CString {
    CString::new(super::layout_and_token::<M>(&()).unwrap().1).unwrap()
}

unsafe fn instantiate_running() -> Fmi3Instance {
    let token = token();
    unsafe {
        let c = instantiate::<M>(
            c"x".as_ptr(),
            token.as_ptr(),
            std::ptr::null(),
            false,
            false,
            false,
            false,
            std::ptr::null(),
            0,
            std::ptr::null_mut(),
            None,
        );
        assert!(!c.is_null());
        assert_eq!(
            enter_initialization_mode::<M>(c, false, 0.0, 0.0, true, 10.0),
            0
        );
        assert_eq!(exit_initialization_mode::<M>(c), 0);
        c
    }
}

/// The FMI 3.0 value reference of a core Real reference (the test model has no arrays: one
/// variable per Real, after `time`).
fn vr3(r: crate::RealRef) -> u32 {
    let (layout, _) = super::layout_and_token::<M>(&()).unwrap();
    let description = crate::model_description::<M>(&());
    let index = description
        .variables
        .iter()
        .position(|v| {
            v.value_reference == r.0 && matches!(v.kind, model_description::Kind::Real { .. })
        })
        .unwrap();
    layout.owner[index]
}

#[test]
fn steps_with_out_arguments_and_reads_time() {
    unsafe {
        let c = instantiate_running();
        assert_eq!(set::<M, f64>(c, &vr3(U), 1, &2.0, 1), 0);
        let (mut event, mut terminate, mut early, mut last) = (true, true, true, -1.0);
        assert_eq!(
            do_step::<M>(
                c,
                0.0,
                0.5,
                false,
                &mut event,
                &mut terminate,
                &mut early,
                &mut last
            ),
            0
        );
        assert!(!event && !terminate && !early);
        assert_eq!(last, 0.5);
        let vrs = [0, vr3(Y)];
        let mut out = [0.0; 2];
        assert_eq!(get::<M, f64>(c, vrs.as_ptr(), 2, out.as_mut_ptr(), 2), 0);
        assert_eq!(out[0], 0.5, "time");
        let mut y2 = 0.0;
        assert_eq!(
            crate::ffi::get_real::<M>(std::ptr::null_mut(), &Y.0, 1, &mut y2),
            3
        );
        assert!(out[1] > 0.0);
        free_instance::<M>(c);
    }
}

#[test]
fn bad_counts_types_and_sequences_are_errors() {
    unsafe {
        let c = instantiate_running();
        let mut out = [0.0; 2];
        assert_eq!(
            get::<M, f64>(c, &vr3(Y), 1, out.as_mut_ptr(), 2),
            3,
            "nValues mismatch"
        );
        free_instance::<M>(c);
        let c = instantiate_running();
        assert_eq!(
            get::<M, f64>(c, &999, 1, out.as_mut_ptr(), 1),
            3,
            "unknown reference"
        );
        free_instance::<M>(c);
        let c = instantiate_running();
        assert_eq!(set::<M, f64>(c, &0, 1, &1.0, 1), 3, "time cannot be set");
        free_instance::<M>(c);
        let c = instantiate_running();
        assert_eq!(set::<M, f64>(c, &vr3(U), 1, &f64::NAN, 1), 3, "NaN");
        free_instance::<M>(c);
        let c = instantiate_running();
        assert_eq!(exit_initialization_mode::<M>(c), 3, "illegal sequence");
        assert_eq!(state_of::<M>(c), State::Error);
        free_instance::<M>(c);
        let c = instantiate_running();
        let mut b = false;
        assert_eq!(
            do_step::<M>(
                c,
                0.0,
                0.1,
                false,
                &mut b,
                std::ptr::null_mut(),
                &mut b,
                &mut 0.0
            ),
            3,
            "NULL out-argument"
        );
        free_instance::<M>(c);
        let c = instantiate_running();
        assert_eq!(
            unsupported::<M>(c, "fmi3EnterEventMode", super::fsm::ENTER_EVENT_MODE, "no"),
            3
        );
        free_instance::<M>(c);
        assert_eq!(terminate::<M>(std::ptr::null_mut()), 3);
    }
}

#[test]
fn wrong_tokens_and_fmi2_components_are_refused() {
    unsafe {
        let c = instantiate::<M>(
            c"x".as_ptr(),
            c"{nope}".as_ptr(),
            std::ptr::null(),
            false,
            false,
            false,
            false,
            std::ptr::null(),
            0,
            std::ptr::null_mut(),
            None,
        );
        assert!(c.is_null());
        let guid = CString::new(crate::model_description::<M>(&()).guid().unwrap()).unwrap();
        let functions = crate::ffi::Fmi2CallbackFunctions {
            logger: None,
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: std::ptr::null_mut(),
        };
        let c2 = crate::ffi::instantiate::<M>(
            c"x".as_ptr(),
            1,
            guid.as_ptr(),
            std::ptr::null(),
            &functions,
            0,
            0,
        );
        assert!(!c2.is_null());
        assert_eq!(
            reset::<M>(c2),
            3,
            "an FMI 2.0 component is not an FMI 3.0 instance"
        );
        crate::ffi::free_instance::<M>(c2);
    }
}

#[test]
fn states_round_trip_through_bytes_and_are_freed_with_the_instance() {
    unsafe {
        let c = instantiate_running();
        assert_eq!(set::<M, f64>(c, &vr3(U), 1, &1.0, 1), 0);
        let mut state: Fmi3FmuState = std::ptr::null_mut();
        assert_eq!(get_fmu_state::<M>(c, &mut state), 0);
        let mut size = 0;
        assert_eq!(serialized_fmu_state_size::<M>(c, state, &mut size), 0);
        let mut bytes = vec![0u8; size];
        assert_eq!(
            serialize_fmu_state::<M>(c, state, bytes.as_mut_ptr(), size),
            0
        );
        let mut b = false;
        let mut t = 0.0;
        assert_eq!(
            do_step::<M>(c, 0.0, 0.5, false, &mut b, &mut b, &mut b, &mut t),
            0
        );
        let mut y_after = 0.0;
        assert_eq!(get::<M, f64>(c, &vr3(Y), 1, &mut y_after, 1), 0);
        let mut restored: Fmi3FmuState = std::ptr::null_mut();
        assert_eq!(
            deserialize_fmu_state::<M>(c, bytes.as_ptr(), size, &mut restored),
            0
        );
        assert_eq!(set_fmu_state::<M>(c, restored), 0);
        assert_eq!(
            do_step::<M>(c, 0.0, 0.5, false, &mut b, &mut b, &mut b, &mut t),
            0
        );
        let mut y_again = 0.0;
        assert_eq!(get::<M, f64>(c, &vr3(Y), 1, &mut y_again, 1), 0);
        assert_eq!(y_after.to_bits(), y_again.to_bits());
        bytes[size - 3] ^= 0x55;
        let mut corrupt: Fmi3FmuState = std::ptr::null_mut();
        assert_eq!(
            deserialize_fmu_state::<M>(c, bytes.as_ptr(), size, &mut corrupt),
            3
        );
        assert!(corrupt.is_null());
        free_instance::<M>(c);
    }
}

#[test]
fn messages_name_the_fmi3_functions() {
    assert_eq!(
        super::message("fmi2GetReal: there is no Real variable"),
        "fmi3GetFloat64: there is no Real variable"
    );
    assert_eq!(
        super::message("fmi2DeSerializeFMUstate: Calls that returned fmi2Error"),
        "fmi3DeserializeFMUState: Calls that returned fmi3Error"
    );
    assert_eq!(
        super::message("fmi2DoStep(t_k, h) after fmi2ExitInitializationMode, fmi2SetupExperiment."),
        "fmi3DoStep(t_k, h) after fmi3ExitInitializationMode, fmi3EnterInitializationMode."
    );
    assert_eq!(super::message("no fmi2 name: fmi2"), "no fmi3 name: fmi3");
    let _ = GAIN;
}

/// The test model under another identifier: a second FMU in the same process.
#[derive(Clone, serde::Serialize, serde::Deserialize)]
struct Other(Integrator);

impl crate::Model for Other {
    const MODEL_IDENTIFIER: &'static str = "Other";
    type Config = ();
    fn configure(_: Option<&std::path::Path>) -> Result<(), crate::ModelError> {
        Ok(())
    }
    fn interface(config: &()) -> crate::Interface {
        Integrator::interface(config)
    }
    fn new(config: &()) -> Self {
        Other(Integrator::new(config))
    }
    fn initialize(&mut self, values: &mut crate::Values, t: f64) -> Result<(), crate::ModelError> {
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
        self.0.do_step(t, h, values)
    }
}

static LOGGED: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());

unsafe extern "C" fn collect(
    _: *mut std::ffi::c_void,
    _: i32,
    _: *const std::ffi::c_char,
    message: *const std::ffi::c_char,
) {
    let text = unsafe { std::ffi::CStr::from_ptr(message) }
        .to_string_lossy()
        .into_owned();
    LOGGED.lock().unwrap().push(text);
}

#[test]
fn another_models_instance_is_refused_through_its_own_logger() {
    let token = CString::new(super::layout_and_token::<Other>(&()).unwrap().1).unwrap();
    unsafe {
        let c = instantiate::<Other>(
            c"o".as_ptr(),
            token.as_ptr(),
            std::ptr::null(),
            false,
            false,
            false,
            false,
            std::ptr::null(),
            0,
            std::ptr::null_mut(),
            Some(collect),
        );
        assert!(!c.is_null());
        assert_eq!(reset::<M>(c), 3);
        free_instance::<M>(c);
        assert_eq!(
            reset::<Other>(c),
            0,
            "not freed by the other model's fmi3FreeInstance"
        );
        free_instance::<Other>(c);
    }
    let logged = LOGGED.lock().unwrap().join("\n");
    assert!(
        logged.contains("fmi3Reset: the instance is an instance of `Other`"),
        "{logged}"
    );
}
