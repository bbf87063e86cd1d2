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
use flight::plan::{ATTITUDE, FlightPlan, Release};
use flight::estimation::PositionBelief;
use flight::signals::{Command, Cx, PositionEstimate, Reference, Signal, State};
use flight::tasks::{BuiltIn, Customisation, FlightTasks, Task, UserTask};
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

/// Flies `plan` in-process with `custom`'s tasks, counting the measuring thread's allocations
/// after ten frames of warm-up (the first frames may touch lazily initialised state; none is
/// expected): the task set, the allocations, and the frames measured.
fn fly_measured(plan: &Plan, custom: &dyn Customisation) -> (FlightTasks<executive::sim::SimSinks>, u64, u64) {
    let mut tasks = FlightTasks::new(&plan.flight, custom, sinks_for(plan, true), DataFaults::default(), false);
    let table = tasks.table().unwrap();
    let mut dispatcher = Dispatcher::new(&table, OverrunPolicy::RunLate);
    let (mut clock, mut io) = (SimClock::new(&plan.flight), SimIo::new(&plan.flight));
    let mut timing = scheduling::timing::TimingStats::new(table.tasks().len());
    assert!(dispatcher.run(0, 10, &mut clock, &mut tasks, &mut io, &mut timing).is_none());
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    MEASURED.with(|m| m.set(true));
    let stopped = dispatcher.run(10, plan.ticks(), &mut clock, &mut tasks, &mut io, &mut timing);
    MEASURED.with(|m| m.set(false));
    assert!(stopped.is_none());
    let allocated = ALLOCATIONS.load(Ordering::SeqCst) - before;
    (tasks, allocated, dispatcher.summary().frames_run - 10)
}

/// A user's signal: the vertical speed, as a user's task estimates it.
struct Climb;

impl Signal for Climb {
    type Value = f64;
    const NAME: &'static str = "climb";
}

/// Writes [`Climb`] every frame, right after the attitude task.
struct ClimbWriter;

impl Task for ClimbWriter {
    type Reads = (State,);
    type Writes = (Climb,);
    fn name(&self) -> &'static str {
        "climb-writer"
    }
    fn release(&self) -> Release {
        Release::every_us(1000, 500).after(ATTITUDE).budget_us(20)
    }
    fn run(&mut self, cx: &mut Cx<'_, Self::Reads, Self::Writes>) {
        if let Some(s) = cx.read(State) {
            cx.write(Climb, -s.state.velocity.z);
        }
    }
}

/// Reads [`Climb`] at 100 Hz, after the writer: counts what it read and keeps the largest.
#[derive(Default)]
struct ClimbReader {
    reads: u64,
    max: f64,
}

impl Task for ClimbReader {
    type Reads = (Climb, Command);
    type Writes = ();
    fn name(&self) -> &'static str {
        "climb-reader"
    }
    fn release(&self) -> Release {
        Release::every_us(10_000, 1000).after(ATTITUDE).budget_us(20)
    }
    fn run(&mut self, cx: &mut Cx<'_, Self::Reads, Self::Writes>) {
        if let Some(v) = cx.read(Climb) {
            self.reads += 1;
            self.max = self.max.max(v.abs());
        }
    }
    fn figures(&self) -> Vec<(&'static str, f64)> {
        vec![("reads", self.reads as f64), ("max", self.max)]
    }
}

struct WithClimb;

impl Customisation for WithClimb {
    fn tasks(&self, _: &FlightPlan) -> Vec<UserTask> {
        vec![UserTask::new(ClimbWriter), UserTask::new(ClimbReader::default())]
    }
}

#[test]
fn a_users_tasks_pass_a_signal_of_their_own_without_allocating() {
    let mut config = Config::default();
    config.scenario.duration_s = 5.0;
    let plan = Plan::new(config).unwrap();
    let (tasks, allocated, _) = fly_measured(&plan, &WithClimb);
    assert_eq!(allocated, 0, "a user's signal written and read in the cycle allocates nothing");
    let figures = tasks.task_figures();
    let reader = &figures.iter().find(|(name, _)| *name == "climb-reader").expect("the reader's figures").1;
    // Every tenth frame of 5000, from frame 0 on (the writer runs first in each frame).
    assert_eq!(reader[0], ("reads", 500.0), "{reader:?}");
    assert!(reader[1].1 > 0.1, "the set-point's climb came through: {reader:?}");
    // A signal read that nobody writes is refused by name.
    struct Orphan;
    impl Customisation for Orphan {
        fn tasks(&self, _: &FlightPlan) -> Vec<UserTask> {
            vec![UserTask::new(ClimbReader::default())]
        }
    }
    assert_eq!(plan.schedule(&Orphan).unwrap_err().to_string(), "task `climb-reader` reads the climb, which no task writes");
}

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
        let (tasks, allocated, frames) = fly_measured(&plan, &BuiltIn);
        assert_eq!(allocated, 0, "{frames} frames of {scenario:?} (sensors {sensed}) allocated {allocated} times");
        assert_eq!(frames, 4990);
        let ((digest, _), _, _) = tasks.into_parts();
        assert_eq!(digest.states(), 5000, "the initial state + one per frame so far");
    }
}

/// The built-in X mixer, counting its calls: a user's mixer in the plan's place.
struct CountedMixer(controllers::Mixer);

static MIXES: AtomicU64 = AtomicU64::new(0);

impl flight::cores::MixerLaw for CountedMixer {
    fn name(&self) -> &'static str {
        "counted-x"
    }
    fn mix(&mut self, thrust: f64, torque: &controllers::Vec3) -> controllers::MixerOutput {
        MIXES.fetch_add(1, Ordering::Relaxed);
        self.0.mix(thrust, torque)
    }
}

/// A position estimator that believes the vehicle is 1 m further north than it is, and keeps
/// how far north of the reference the vehicle truly was over the last second.
#[derive(Default)]
struct NorthByOne {
    north_of_reference: f64,
    samples: u64,
}

impl Task for NorthByOne {
    type Reads = (State, Reference);
    type Writes = (PositionEstimate,);
    fn name(&self) -> &'static str {
        "north-by-one"
    }
    fn release(&self) -> Release {
        Release::every_us(5_000, 1000).before(flight::plan::POSITION).budget_us(20)
    }
    fn run(&mut self, cx: &mut Cx<'_, Self::Reads, Self::Writes>) {
        let Some(s) = cx.read(State) else { return };
        let offset = controllers::Vec3::new(1.0, 0.0, 0.0);
        cx.write(PositionEstimate, PositionBelief { cycle: s.cycle, position: s.state.position + offset, velocity: s.state.velocity });
        if cx.t() >= 9.0 {
            self.north_of_reference += s.state.position.x - cx.reference_at(s.cycle).position.x;
            self.samples += 1;
        }
    }
    fn figures(&self) -> Vec<(&'static str, f64)> {
        vec![("north_of_reference_m", self.north_of_reference / self.samples.max(1) as f64)]
    }
}

struct UsersMixerAndEstimator;

impl Customisation for UsersMixerAndEstimator {
    fn mixer(&self, plan: &FlightPlan) -> Option<Box<dyn flight::cores::MixerLaw>> {
        Some(Box::new(CountedMixer(plan.control.mixer)))
    }
    fn position_estimator(&self, _: &FlightPlan) -> Option<UserTask> {
        Some(UserTask::new(NorthByOne::default()))
    }
}

#[test]
fn a_users_mixer_and_position_estimator_fly_in_the_plans_place_without_allocating() {
    let mut config = Config::default();
    config.scenario.duration_s = 10.0;
    let plan = Plan::new(config).unwrap();
    let names: Vec<&str> = plan.schedule(&UsersMixerAndEstimator).unwrap().tasks().iter().map(|t| t.name).collect();
    assert_eq!(names, ["position", "attitude", "north-by-one"], "the user's estimator in the position estimator's place");
    let before = MIXES.load(Ordering::Relaxed);
    let (tasks, allocated, frames) = fly_measured(&plan, &UsersMixerAndEstimator);
    assert_eq!(allocated, 0, "a user's mixer and estimator in the cycle allocate nothing");
    assert_eq!(tasks.mixer(), "counted-x");
    assert!(MIXES.load(Ordering::Relaxed) - before >= frames, "the attitude task mixed through the user's mixer every frame");
    let figures = tasks.task_figures();
    let north = figures.iter().find(|(name, _)| *name == "north-by-one").expect("the estimator's figures").1[0].1;
    // The position task flew on the estimate: it held the believed position on the reference,
    // so the vehicle sat 1 m south of it.
    assert!((north + 1.0).abs() < 0.05, "the vehicle sat {north:.3} m north of the reference, not -1 m");
}
