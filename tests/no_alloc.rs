//! A steady-state frame of the CPU backend allocates nothing on the heap, and steady-state
//! frames and batches of the GPU backend create no GPU resource (buffers, bind groups, layouts,
//! pipelines, shader modules: everything is made once per tracker).

use tacflow_test_support as common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

struct CountingAllocator;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call is forwarded unchanged to `System`, a correct allocator; counting touches
// only atomics and never allocates.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's `layout` contract is `System.alloc`'s.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from this allocator, that is from `System`, with `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: `ptr` came from `System` with `layout`; the caller's `new_size` contract is
        // `System.realloc`'s.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// The allocation counter is global to the process: the tests of this file take turns, so
/// that one test's allocations never land in another's count.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn steady_state_cpu_frames_allocate_nothing() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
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

#[test]
fn steady_state_gpu_frames_and_batches_create_no_gpu_resource() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    if !common::gpu_available("no_alloc_gpu") {
        return;
    }
    let reference = common::load(&common::gsmini(0));
    let frames: Vec<_> = [1usize, 80, 100, 120, 150, 180, 210]
        .iter()
        .map(|&i| common::load(&common::gsmini(i)))
        .collect();
    let lone = tacflow::TrackerConfig {
        backend: tacflow::BackendChoice::Gpu,
        track_sequence: false,
        ..Default::default()
    };
    let mut tracker = tacflow::MarkerTracker::from_image(&reference, &lone).unwrap();
    let made = tracker.gpu_counters().expect("GPU backend");
    // The instrument works: building the tracker was counted.
    assert!(
        made.buffers > 0 && made.bind_groups > 0 && made.pipelines > 0 && made.shader_modules > 0,
        "construction was counted: {made:?}"
    );
    let mut batch = Vec::new();
    let mut one = tacflow::TactileFrame::default();
    let mut matched = 0;
    for round in 0..4 {
        // Batches of 7 and 2 frames, single frames, and a batch beyond one submission's slots.
        tracker
            .process_batch(320, 240, &frames, &mut batch)
            .unwrap();
        matched += batch.iter().map(|f| f.matched).sum::<usize>();
        tracker
            .process_batch(320, 240, &frames[round..round + 2], &mut batch)
            .unwrap();
        tracker
            .process_into(320, 240, frames[round].as_raw(), &mut one)
            .unwrap();
    }
    let cap = tacflow::default_batch_capacity(320 * 240 * 3);
    let long: Vec<&[u8]> = frames
        .iter()
        .cycle()
        .take(cap + 3)
        .map(|f| f.as_raw().as_slice())
        .collect();
    tracker.process_batch(320, 240, &long, &mut batch).unwrap();
    assert_eq!(batch.len(), cap + 3);
    let after = tracker.gpu_counters().unwrap();
    assert!(matched > 0, "the frames were really processed");
    assert_eq!(
        after, made,
        "steady-state frames and batches created GPU resources"
    );
}
