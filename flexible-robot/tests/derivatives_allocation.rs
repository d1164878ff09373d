//! The RNEA derivatives allocate nothing once their buffers exist: `set_point`, `tangent` and
//! `jacobians` (`dynamics/derivatives.rs`), counted by a global allocator that forwards to the
//! system one (this test binary only).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use flexible_robot::{RneaDerivatives, Robot, RobotDescription};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards every call to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn point_tangent_and_jacobians_do_not_allocate() {
    for description in [
        RobotDescription::scara(),
        RobotDescription::puma560(),
        RobotDescription::chain12(),
    ] {
        let robot = Robot::new(description).unwrap();
        let n = robot.joint_count();
        let start = ALLOCATIONS.load(Ordering::Relaxed);
        let mut d = RneaDerivatives::new(&robot);
        // The counter sees this crate's allocations (the buffers are made here).
        assert!(ALLOCATIONS.load(Ordering::Relaxed) > start);
        let state: Vec<f64> = (0..n).map(|i| 0.3 * i as f64 - 0.5).collect();
        let direction: Vec<f64> = (0..n).map(|i| 1.0 - 0.2 * i as f64).collect();
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        let mut checksum = 0.0;
        for _ in 0..100 {
            d.set_point(&robot, &state, &direction, Some(&state), true)
                .unwrap();
            checksum += d.tangent(&robot, &direction, &state, None).unwrap()[0];
            checksum += d
                .tangent(&robot, &direction, &state, Some(&direction))
                .unwrap()[0];
            let (jq, jv) = d.jacobians(&robot).unwrap();
            checksum += jq[(0, 0)] + jv[(0, 0)];
        }
        let made = ALLOCATIONS.load(Ordering::Relaxed) - before;
        assert_eq!(made, 0, "{}: {made} allocations", robot.description().name);
        assert!(checksum.is_finite());
    }
}
