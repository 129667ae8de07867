//! A steady-state frame of the CPU backend allocates nothing on the heap.

use tacflow_test_support as common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

struct CountingAllocator;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn steady_state_cpu_frames_allocate_nothing() {
    let reference = common::load(&common::gsmini(0));
    let frames: Vec<_> = [1usize, 80, 100, 120, 150, 180, 210]
        .iter()
        .map(|&i| common::load(&common::gsmini(i)))
        .collect();
    let mut tracker = tacflow::MarkerTracker::from_image(&reference, &Default::default()).unwrap();
    let mut out = tacflow::TactileFrame::default();
    // The first frame sizes the output's marker list.
    tracker
        .process_into(320, 240, frames[0].as_raw(), &mut out)
        .unwrap();
    // The instrument works: an allocation while counting is seen.
    COUNTING.store(true, Ordering::SeqCst);
    drop(std::hint::black_box(vec![0u8; 64]));
    assert_eq!(
        ALLOCATIONS.swap(0, Ordering::SeqCst),
        1,
        "the counting allocator counts"
    );
    for f in frames.iter().cycle().take(50) {
        tracker
            .process_into(320, 240, f.as_raw(), &mut out)
            .unwrap();
    }
    COUNTING.store(false, Ordering::SeqCst);
    let n = ALLOCATIONS.load(Ordering::SeqCst);
    assert!(out.matched > 0, "the frames were really processed");
    assert_eq!(n, 0, "{n} heap allocations in 50 steady-state frames");
}
