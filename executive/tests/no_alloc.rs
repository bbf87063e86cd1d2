//! The flight's cycle allocates nothing per tick: a counting global allocator sees zero
//! allocations across thousands of in-process frames, through the dispatcher and the flight's
//! task set, once the run has started (every sink attached).
//! Only the measuring thread's allocations count: the test harness's own threads allocate when
//! they please (they did, 4 times in one run of 5 s, and failed the test).

use executive::{
    config::{Config, ScenarioKind},
    plan::Plan,
    sim::sinks_for,
};
use flight::faults::DataFaults;
use flight::sim::{SimClock, SimIo};
use flight::tasks::{BuiltIn, FlightTasks};
use scheduling::{Dispatcher, OverrunPolicy};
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
    // The third flies on the estimate of noisy sensors: the sensors and both estimator tasks.
    for (scenario, disturbed, sensed) in [(ScenarioKind::Setpoint, false, false), (ScenarioKind::Helix, true, false), (ScenarioKind::Helix, true, true)] {
        let mut config = Config::default();
        config.scenario.kind = scenario;
        config.disturbance.enabled = disturbed;
        config.sensors.enabled = sensed;
        if sensed {
            config.estimator.kind = executive::config::EstimatorKind::Complementary;
        }
        config.scenario.duration_s = 5.0;
        let plan = Plan::new(config).unwrap();
        let mut tasks = FlightTasks::new(&plan.flight, &BuiltIn, sinks_for(&plan, true), DataFaults::default(), false);
        let table = tasks.table().unwrap();
        let mut dispatcher = Dispatcher::new(&table, OverrunPolicy::RunLate);
        let (mut clock, mut io) = (SimClock::new(&plan.flight), SimIo::new(&plan.flight));
        let mut timing = scheduling::timing::TimingStats::new(table.tasks().len());
        // Warm-up: the first frames may touch lazily initialised state (none is expected).
        assert!(dispatcher.run(0, 10, &mut clock, &mut tasks, &mut io, &mut timing).is_none());
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        MEASURED.with(|m| m.set(true));
        let stopped = dispatcher.run(10, plan.ticks(), &mut clock, &mut tasks, &mut io, &mut timing);
        MEASURED.with(|m| m.set(false));
        assert!(stopped.is_none());
        let allocated = ALLOCATIONS.load(Ordering::SeqCst) - before;
        let frames = dispatcher.summary().frames_run - 10;
        assert_eq!(allocated, 0, "{frames} frames of {scenario:?} (sensors {sensed}) allocated {allocated} times");
        assert_eq!(frames, 4990);
        let ((digest, _), _, _, _) = tasks.into_parts();
        assert_eq!(digest.states(), 5000, "the initial state + one per frame so far");
    }
}
