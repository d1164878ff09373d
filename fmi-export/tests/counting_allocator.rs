//! The counting allocator of `fmi_export::testing` counts the measuring thread only. With one
//! process-wide counter, `allocation_test!` failed now and then on a loaded machine ("4
//! allocations in 1000 steps"): the test harness's main thread, descheduled right after it
//! spawned the test's thread, did its own bookkeeping (inserting the running test into a hash
//! map) while the test was inside its measurement window. This pins the per-thread count
//! without depending on timing: another thread allocates, by construction, inside the window.

use std::hint::black_box;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use fmi_export::testing::{CountingAllocator, allocations};

#[global_allocator]
static COUNTING: CountingAllocator = CountingAllocator;

#[test]
fn allocations_of_other_threads_inside_the_window_are_not_counted() {
    let (go, done) = (
        Arc::new(AtomicBool::new(false)),
        Arc::new(AtomicBool::new(false)),
    );
    let other = {
        let (go, done) = (go.clone(), done.clone());
        std::thread::spawn(move || {
            while !go.load(Ordering::Acquire) {
                std::hint::spin_loop();
            }
            let before = allocations();
            for k in 0..100 {
                drop(black_box(vec![k as u8; 64]));
            }
            let made = allocations() - before;
            done.store(true, Ordering::Release);
            made
        })
    };
    let before = allocations();
    go.store(true, Ordering::Release);
    while !done.load(Ordering::Acquire) {
        std::hint::spin_loop();
    }
    let counted_here = allocations() - before;
    let made_there = other.join().unwrap();
    assert_eq!(
        made_there, 100,
        "the other thread's own count sees its allocations"
    );
    assert_eq!(
        counted_here, 0,
        "allocations of another thread counted on this one"
    );
    // And this thread's own allocations are counted.
    let before = allocations();
    drop(black_box(vec![1u8; 64]));
    assert_eq!(allocations() - before, 1);
}
