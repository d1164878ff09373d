//! The FMI 3.0 counterparts of [`crate::testing`]'s allocation checks, through the `fmi3*`
//! functions an importer calls: a communication step allocates nothing, a life cycle leaks
//! nothing. [`allocation_test!`](crate::allocation_test) runs them for every model.

use std::ffi::CString;

use model_description::Causality;

use super::ffi::{self as f3, Fmi3FmuState, Fmi3Instance};
use crate::model::Model;
use crate::testing::{allocations, live_bytes};

/// The Float64 inputs and outputs of `M` as FMI 3.0 value references, with their value counts.
struct Io {
    inputs: Vec<u32>,
    n_inputs: usize,
    outputs: Vec<u32>,
    n_outputs: usize,
}

fn io<M: Model>(config: &M::Config) -> (Io, CString) {
    let (layout, token) = super::layout_and_token::<M>(config).expect("layout");
    let description = crate::model_description::<M>(config);
    let of = |causality| -> (Vec<u32>, usize) {
        let chosen: Vec<_> = layout
            .variables
            .iter()
            .filter(|v| {
                v.elements
                    .first()
                    .is_some_and(|&e| description.variables[e].causality == causality)
                    && v.r#type == model_description::fmi3::Type3::Float64
            })
            .collect();
        (
            chosen.iter().map(|v| v.value_reference).collect(),
            chosen.iter().map(|v| v.len()).sum(),
        )
    };
    let ((inputs, n_inputs), (outputs, n_outputs)) = (of(Causality::Input), of(Causality::Output));
    (
        Io {
            inputs,
            n_inputs,
            outputs,
            n_outputs,
        },
        CString::new(token).expect("token without NUL"),
    )
}

/// # Safety
/// `token` is the instantiation token of `M`'s default configuration.
unsafe fn running<M: Model>(token: &CString) -> Fmi3Instance {
    unsafe {
        let c = f3::instantiate::<M>(
            c"test".as_ptr(),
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
        assert!(!c.is_null(), "fmi3InstantiateCoSimulation");
        assert_eq!(
            f3::enter_initialization_mode::<M>(c, false, 0.0, 0.0, false, 0.0),
            0
        );
        assert_eq!(f3::exit_initialization_mode::<M>(c), 0);
        c
    }
}

/// Steps `M` 1000 times at 1 ms through the `fmi3*` functions (set the inputs, get the outputs,
/// `fmi3DoStep`, get the outputs, each one call for all values) and returns how many allocations
/// that made, after 10 steps of warm-up.
#[allow(unsafe_code)]
pub fn allocations_per_1000_steps<M: Model>() -> usize {
    let config = M::configure(None).expect("default configuration");
    let (io, token) = io::<M>(&config);
    let mut input_values = vec![0.0; io.n_inputs];
    let mut output_values = vec![0.0; io.n_outputs];
    // SAFETY: FMI 3.0 calls with valid pointers on a live instance.
    unsafe {
        let c = running::<M>(&token);
        let mut step = |k: usize| {
            let t = k as f64 * 1e-3;
            for (j, value) in input_values.iter_mut().enumerate() {
                *value = 0.5 * (j as f64 + 1.0) * (3.0 * t).sin() - 0.2;
            }
            let (inputs, outputs) = (&io.inputs, &io.outputs);
            assert_eq!(
                f3::set::<M, f64>(
                    c,
                    inputs.as_ptr(),
                    inputs.len(),
                    input_values.as_ptr(),
                    io.n_inputs
                ),
                0
            );
            let out = output_values.as_mut_ptr();
            assert_eq!(
                f3::get::<M, f64>(c, outputs.as_ptr(), outputs.len(), out, io.n_outputs),
                0
            );
            let (mut a, mut b, mut e, mut last) = (false, false, false, 0.0);
            assert_eq!(
                f3::do_step::<M>(c, t, 1e-3, true, &mut a, &mut b, &mut e, &mut last),
                0
            );
            assert_eq!(
                f3::get::<M, f64>(c, outputs.as_ptr(), outputs.len(), out, io.n_outputs),
                0
            );
        };
        for k in 0..10 {
            step(k);
        }
        let before = allocations();
        for k in 10..1010 {
            step(k);
        }
        let count = allocations() - before;
        f3::free_instance::<M>(c);
        assert!(output_values.iter().all(|x| x.is_finite()));
        count
    }
}

/// Bytes still allocated after `cycles` FMI 3.0 life cycles of `M` (instantiate, initialize,
/// steps, FMU states got, serialized, deserialized, set and freed or left for
/// `fmi3FreeInstance`, terminate, free), after two cycles of warm-up.
#[allow(unsafe_code)]
pub fn live_bytes_after_life_cycles<M: Model>(cycles: usize) -> isize {
    let config = M::configure(None).expect("default configuration");
    let (_, token) = io::<M>(&config);
    // SAFETY: FMI 3.0 calls with valid pointers; the instance and states are used while alive.
    let cycle = |leave_states: bool| unsafe {
        let c = running::<M>(&token);
        let (mut a, mut b, mut e, mut last) = (false, false, false, 0.0);
        assert_eq!(
            f3::do_step::<M>(c, 0.0, 1e-3, true, &mut a, &mut b, &mut e, &mut last),
            0
        );
        let mut state: Fmi3FmuState = std::ptr::null_mut();
        assert_eq!(f3::get_fmu_state::<M>(c, &mut state), 0);
        assert_eq!(
            f3::get_fmu_state::<M>(c, &mut state),
            0,
            "into the existing state"
        );
        let mut size = 0;
        assert_eq!(f3::serialized_fmu_state_size::<M>(c, state, &mut size), 0);
        let mut bytes = vec![0u8; size];
        assert_eq!(
            f3::serialize_fmu_state::<M>(c, state, bytes.as_mut_ptr(), size),
            0
        );
        let mut copy: Fmi3FmuState = std::ptr::null_mut();
        assert_eq!(
            f3::deserialize_fmu_state::<M>(c, bytes.as_ptr(), size, &mut copy),
            0
        );
        assert_eq!(f3::set_fmu_state::<M>(c, copy), 0);
        if !leave_states {
            assert_eq!(f3::free_fmu_state::<M>(c, &mut state), 0);
            assert_eq!(f3::free_fmu_state::<M>(c, &mut copy), 0);
        }
        assert_eq!(f3::terminate::<M>(c), 0);
        f3::free_instance::<M>(c);
    };
    cycle(false);
    cycle(true);
    let before = live_bytes();
    for k in 0..cycles {
        cycle(k % 2 == 1);
    }
    live_bytes() - before
}
