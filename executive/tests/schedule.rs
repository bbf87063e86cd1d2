//! The schedule, asserted exactly in virtual time: the releases of each task, their order inside
//! every frame, position before attitude where both are due, and a user's third task at a rate
//! of its own. The real plan's table and the real dispatcher run against the one virtual clock
//! (`scheduling::VirtualClock`), where no machine noise enters.

use executive::config::Config;
use executive::plan::Plan;
use flight::plan::{ATTITUDE, FlightPlan, POSITION, Release};
use flight::signals::{Command, Cx, State};
use flight::tasks::{BuiltIn, Customisation, Task, UserTask};
use scheduling::dispatch::flags;
use scheduling::{Clock, Dispatcher, OverrunPolicy, ReleaseRecord, TaskId, TaskSet, TimingSink, VirtualClock, VirtualTime};

/// Records which task ran in which frame, at what virtual time; each run costs `cost_ns`.
#[derive(Default)]
struct Recorder {
    ran: Vec<(u64, TaskId, u64)>,
    frames_ended: Vec<u64>,
    cost_ns: u64,
}

impl TaskSet<VirtualTime> for Recorder {
    type Stop = ();
    fn run(&mut self, task: TaskId, frame: u64, time: &mut VirtualTime) {
        self.ran.push((frame, task, time.now_ns));
        time.advance(self.cost_ns);
    }
    fn end_frame(&mut self, frame: u64, _: &mut VirtualTime) -> Result<(), ()> {
        self.frames_ended.push(frame);
        Ok(())
    }
}

#[derive(Default)]
struct Records(Vec<ReleaseRecord>);

impl TimingSink for Records {
    fn record(&mut self, r: &ReleaseRecord) {
        self.0.push(*r);
    }
}

/// Ids in the table are places in the task list: position, attitude, then the estimators where
/// the plan has them, then a user's tasks in the order given (pinned by
/// `the_table_is_the_task_list_in_its_order`).
const POSITION_TASK: TaskId = 0;
const ATTITUDE_TASK: TaskId = 1;
const ESTIMATOR_TASK: TaskId = 2;
const POSITION_ESTIMATOR_TASK: TaskId = 3;

#[test]
fn the_table_is_the_task_list_in_its_order() {
    let names = |c: Config, custom: &dyn Customisation| Plan::new(c).unwrap().schedule(custom).unwrap().tasks().iter().map(|t| t.name).collect::<Vec<_>>();
    assert_eq!(names(Config::default(), &BuiltIn), ["position", "attitude"]);
    let mut c = Config::default();
    c.sensors.enabled = true;
    c.estimator.kind = executive::config::EstimatorKind::Complementary;
    let estimated = names(c, &BuiltIn);
    assert_eq!(estimated, ["position", "attitude", "estimator", "position-estimator"]);
    assert_eq!([POSITION_TASK, ATTITUDE_TASK, ESTIMATOR_TASK, POSITION_ESTIMATOR_TASK].map(|id| estimated[id]), ["position", "attitude", "estimator", "position-estimator"]);
    assert_eq!(names(Config::default(), &FourRates), ["position", "attitude", "health", "guard"]);
}

fn run(config: Config, custom: &dyn Customisation, frames: u64) -> (Recorder, Records, Vec<u64>) {
    let plan = Plan::new(config).unwrap();
    let table = plan.schedule(custom).unwrap();
    let mut tasks = Recorder::default();
    let mut records = Records::default();
    let mut d = Dispatcher::new(&table, OverrunPolicy::Skip);
    let stop = d.run(0, frames, &mut VirtualClock::new(u64::from(table.minor_us()) * 1000), &mut tasks, &mut VirtualTime::default(), &mut records);
    assert_eq!(stop, None);
    assert_eq!((d.summary().frames_run, d.summary().frames_skipped), (frames, 0));
    (tasks, records, d.releases().to_vec())
}

#[test]
fn the_default_schedule_releases_attitude_every_ms_and_position_every_5_ms_first() {
    let frames = 1000;
    let (tasks, records, releases) = run(Config::default(), &BuiltIn, frames);
    let mut expected = Vec::new();
    for f in 0..frames {
        if f % 5 == 0 {
            expected.push((f, POSITION_TASK, f * 1_000_000));
        }
        expected.push((f, ATTITUDE_TASK, f * 1_000_000));
    }
    assert_eq!(tasks.ran, expected);
    assert_eq!(tasks.frames_ended, (0..frames).collect::<Vec<_>>());
    assert_eq!(releases, [200, 1000]);
    // Every release is stamped with its frame's exact virtual time, counted per task, on time.
    let mut count = [0u64; 2];
    for r in &records.0 {
        assert_eq!(r.release_ns, r.frame * 1_000_000);
        assert_eq!((r.start_ns, r.end_ns), (r.release_ns, r.release_ns));
        assert_eq!(r.release, count[r.task]);
        assert_eq!(r.flags, 0);
        count[r.task] += 1;
    }
    let position_frames: Vec<u64> = records.0.iter().filter(|r| r.task == POSITION_TASK).map(|r| r.frame).collect();
    assert_eq!(position_frames, (0..frames).step_by(5).collect::<Vec<_>>());
}

#[test]
fn other_rates_follow_the_configuration() {
    let mut c = Config::default();
    c.schedule.attitude_period_us = 2000;
    c.schedule.position_period_us = 6000;
    c.schedule.attitude_deadline_us = 1000;
    c.plant.integration_step_s = 0.001;
    c.disturbance.hold_s = 0.1;
    let (tasks, _, releases) = run(c, &BuiltIn, 30);
    // Minor frame 2 ms: attitude every frame, position every third, first.
    assert_eq!(releases, [10, 30]);
    let ran: Vec<(u64, TaskId)> = tasks.ran.iter().map(|r| (r.0, r.1)).take(5).collect();
    assert_eq!(ran, [(0, POSITION_TASK), (0, ATTITUDE_TASK), (1, ATTITUDE_TASK), (2, ATTITUDE_TASK), (3, POSITION_TASK)]);
}

/// A 100 Hz task after the built-in two: it reads the state and the command.
struct Every10;

impl Task for Every10 {
    type Reads = (State, Command);
    type Writes = ();
    fn name(&self) -> &'static str {
        "health"
    }
    fn release(&self) -> Release {
        Release::every_us(10_000, 1000).after(ATTITUDE)
    }
    fn run(&mut self, _: &mut Cx<'_, Self::Reads, Self::Writes>) {}
}

struct WithHealth;

impl Customisation for WithHealth {
    fn tasks(&self, _: &FlightPlan) -> Vec<UserTask> {
        vec![UserTask::new(Every10)]
    }
}

#[test]
fn a_users_third_task_at_100_hz_runs_every_tenth_frame_after_position_and_attitude() {
    let frames = 100;
    let (tasks, records, releases) = run(Config::default(), &WithHealth, frames);
    let mut expected = Vec::new();
    for f in 0..frames {
        if f % 5 == 0 {
            expected.push((f, POSITION_TASK, f * 1_000_000));
        }
        expected.push((f, ATTITUDE_TASK, f * 1_000_000));
        if f % 10 == 0 {
            expected.push((f, 2, f * 1_000_000));
        }
    }
    assert_eq!(tasks.ran, expected, "three rates, one order in every frame");
    assert_eq!(releases, [20, 100, 10]);
    assert!(records.0.iter().all(|r| r.flags == 0));
}

/// A 50 Hz task placed before the position task.
struct Guard;

impl Task for Guard {
    type Reads = (State,);
    type Writes = ();
    fn name(&self) -> &'static str {
        "guard"
    }
    fn release(&self) -> Release {
        Release::every_us(20_000, 2000).before(POSITION).budget_us(30)
    }
    fn run(&mut self, _: &mut Cx<'_, Self::Reads, Self::Writes>) {}
}

/// The 100 Hz task, then the 50 Hz one: given in that order, placed by their anchors.
struct FourRates;

impl Customisation for FourRates {
    fn tasks(&self, _: &FlightPlan) -> Vec<UserTask> {
        vec![UserTask::new(Every10), UserTask::new(Guard)]
    }
}

#[test]
fn four_rates_placed_by_name_run_in_their_places_at_their_periods() {
    let frames = 200;
    let (tasks, records, releases) = run(Config::default(), &FourRates, frames);
    // Ids in the table: position, attitude, then the user's in the order given.
    let (health, guard) = (2, 3);
    let mut expected = Vec::new();
    for f in 0..frames {
        let at = f * 1_000_000;
        if f % 20 == 0 {
            expected.push((f, guard, at));
        }
        if f % 5 == 0 {
            expected.push((f, POSITION_TASK, at));
        }
        expected.push((f, ATTITUDE_TASK, at));
        if f % 10 == 0 {
            expected.push((f, health, at));
        }
    }
    assert_eq!(tasks.ran, expected, "1 kHz, 200 Hz, 100 Hz after attitude, 50 Hz before position");
    assert_eq!(releases, [40, 200, 20, 10]);
    let deadline = |task: usize| records.0.iter().find(|r| r.task == task).map(|r| r.deadline_ns - r.release_ns);
    assert_eq!((deadline(health), deadline(guard)), (Some(1_000_000), Some(2_000_000)));
}

/// A period that is not a whole number of minor frames.
struct Every1500;

impl Task for Every1500 {
    type Reads = (State,);
    type Writes = ();
    fn name(&self) -> &'static str {
        "uneven"
    }
    fn release(&self) -> Release {
        Release::every_us(1500, 500)
    }
    fn run(&mut self, _: &mut Cx<'_, Self::Reads, Self::Writes>) {}
}

struct Uneven;

impl Customisation for Uneven {
    fn tasks(&self, _: &FlightPlan) -> Vec<UserTask> {
        vec![UserTask::new(Every1500)]
    }
}

#[test]
fn a_period_that_is_not_whole_frames_is_refused_by_the_tasks_name() {
    let plan = Plan::new(Config::default()).unwrap();
    assert_eq!(plan.schedule(&Uneven).unwrap_err().to_string(), "task `uneven`: period 1500 µs is not a whole number of 1000 µs minor frames");
}

/// Sensor release in virtual time, as `run::clocks::SensorClock` does it: frame k is released
/// when state k arrives (`arrivals[k]`, ns), stamped with its arrival; a state that never comes
/// (`None`) is given up at the end of its window, and the frame is stamped with its tick (so it
/// starts a window late, against a deadline from the tick).
struct SensorVirtualClock {
    arrivals: Vec<Option<u64>>,
    window_ns: u64,
}

impl Clock<VirtualTime> for SensorVirtualClock {
    type Stop = ();
    fn release(&mut self, frame: u64, time: &mut VirtualTime) -> Result<u64, ()> {
        let due = frame * 1_000_000;
        let arrival = self.arrivals[frame as usize];
        time.now_ns = time.now_ns.max(arrival.unwrap_or(due + self.window_ns));
        Ok(arrival.unwrap_or(due))
    }
    fn nominal(&self, frame: u64) -> Option<u64> {
        Some(frame * 1_000_000)
    }
    fn now(&self, time: &VirtualTime) -> u64 {
        time.now_ns
    }
}

#[test]
fn sensor_release_runs_each_frame_when_its_state_arrives_position_first_deadlines_from_the_stamp() {
    let plan = Plan::new(Config::default()).unwrap();
    let table = plan.schedule(&BuiltIn).unwrap();
    // States arrive 20 µs after their tick, but state 3 at 300 µs, and state 7 never.
    let arrivals: Vec<Option<u64>> = (0..10u64)
        .map(|k| match k {
            3 => Some(3_000_000 + 300_000),
            7 => None,
            _ => Some(k * 1_000_000 + 20_000),
        })
        .collect();
    let mut clock = SensorVirtualClock { arrivals: arrivals.clone(), window_ns: 500_000 };
    let mut tasks = Recorder { cost_ns: 250_000, ..Recorder::default() };
    let mut records = Records::default();
    let mut d = Dispatcher::new(&table, OverrunPolicy::Skip);
    assert_eq!(d.run(0, 10, &mut clock, &mut tasks, &mut VirtualTime::default(), &mut records), None);
    assert_eq!(d.summary().frames_run, 10);
    // Position first on frames 0 and 5, each task 250 µs after the one before it.
    let order: Vec<(u64, TaskId, u64)> = tasks.ran.iter().filter(|r| r.0 == 0 || r.0 == 5).copied().collect();
    assert_eq!(order, [(0, POSITION_TASK, 20_000), (0, ATTITUDE_TASK, 270_000), (5, POSITION_TASK, 5_020_000), (5, ATTITUDE_TASK, 5_270_000)]);
    for r in &records.0 {
        let stamp = arrivals[r.frame as usize].unwrap_or(r.frame * 1_000_000);
        assert_eq!(r.release_ns, stamp, "frame {}: released at its state's stamp", r.frame);
        assert_eq!(r.deadline_ns, stamp + 500_000, "frame {}: the deadline counts from the stamp", r.frame);
    }
    let missed: Vec<(u64, TaskId)> = records.0.iter().filter(|r| r.flags & flags::DEADLINE_MISS != 0).map(|r| (r.frame, r.task)).collect();
    // Frame 0's attitude ends at 520 µs, its deadline 20 + 500 µs: met, as frame 5's. Frame 3's
    // state came at 300 µs: its deadline is 3.8 ms, met at 3.55 ms. Frame 7 had no state: it
    // starts at its window's end, 7.5 ms, and ends past its deadline from the tick.
    assert_eq!(missed, [(7, ATTITUDE_TASK)]);
    let f7 = records.0.iter().find(|r| r.frame == 7).unwrap();
    assert_eq!((f7.release_ns, f7.start_ns, f7.end_ns), (7_000_000, 7_500_000, 7_750_000));
}

#[test]
fn the_estimators_run_first_at_the_imu_and_the_position_sensor_rates() {
    let mut c = Config::default();
    c.sensors.enabled = true;
    c.estimator.kind = executive::config::EstimatorKind::Complementary;
    let frames = 100;
    let (tasks, _, releases) = run(c, &BuiltIn, frames);
    // Every frame: the attitude estimator on this tick's IMU sample, then (every 10th, the
    // mocap's 100 Hz) the position estimator, then position (every 5th) and attitude.
    let mut expected = Vec::new();
    for f in 0..frames {
        expected.push((f, ESTIMATOR_TASK));
        if f % 10 == 0 {
            expected.push((f, POSITION_ESTIMATOR_TASK));
        }
        if f % 5 == 0 {
            expected.push((f, POSITION_TASK));
        }
        expected.push((f, ATTITUDE_TASK));
    }
    let ran: Vec<(u64, TaskId)> = tasks.ran.iter().map(|r| (r.0, r.1)).collect();
    assert_eq!(ran, expected);
    assert_eq!(releases, [20, 100, 100, 10], "position, attitude, estimator, position estimator");
}
