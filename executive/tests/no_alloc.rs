//! The flight loop allocates nothing per tick: a counting global allocator sees zero
//! allocations across thousands of ticks once the run has started (every sink attached).
//! Only the measuring thread's allocations count: the test harness's own threads allocate when
//! they please (they did, 4 times in one run of 5 s, and failed the test).

use executive::{
    config::{Config, ScenarioKind},
    flight::Flight,
    plan::Plan,
    sinks::{FlightMetrics, Trace, TrajectoryDigest},
};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    static MEASURED: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

fn count() {
    if MEASURED.with(std::cell::Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: forwards to the system allocator unchanged; only counts calls.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn flight_ticks_do_not_allocate() {
    for (scenario, disturbed) in [(ScenarioKind::Setpoint, false), (ScenarioKind::Helix, true)] {
        let mut config = Config::default();
        config.scenario.kind = scenario;
        config.disturbance.enabled = disturbed;
        config.scenario.duration_s = 5.0;
        let plan = Plan::new(config).unwrap();
        let mut flight = Flight::new(&plan);
        let mut sinks = (TrajectoryDigest::default(), (FlightMetrics::new(&plan), Trace::for_plan(&plan)));
        // Warm-up: the first ticks may touch lazily initialised state (none is expected).
        for _ in 0..10 {
            flight.step(&mut sinks);
        }
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        MEASURED.with(|m| m.set(true));
        let mut ticks = 0;
        while flight.step(&mut sinks) {
            ticks += 1;
        }
        MEASURED.with(|m| m.set(false));
        let allocated = ALLOCATIONS.load(Ordering::SeqCst) - before;
        assert_eq!(allocated, 0, "{ticks} ticks of {scenario:?} allocated {allocated} times");
        assert_eq!(ticks, 4990);
        assert_eq!(sinks.0.states(), 5001, "initial state + one per tick");
    }
}
