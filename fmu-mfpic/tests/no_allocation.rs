//! The hot path allocates nothing: set the inputs, read the outputs, step, read them again,
//! through the FMI layer as the C entry points do, under a counting global allocator.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn a_communication_step_allocates_nothing() {
    let mut fmu = fmi_export::testing::StepLoop::<Fmu>::new(1e-3);
    let input = |j: usize, t: f64| 0.5 * (j as f64 + 1.0) * (3.0 * t).sin() - 0.2;
    fmu.run(10, input);
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    fmu.run(1000, input);
    assert_eq!(
        ALLOCATIONS.load(Ordering::Relaxed) - before,
        0,
        "allocations in 1000 steps"
    );
    assert!(fmu.output_values.iter().all(|x| x.is_finite()));
}

type Fmu = fmu_mfpic::MfpicFmu;
