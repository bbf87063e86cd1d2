//! The schedule, asserted exactly in virtual time: the releases of each task, their order inside
//! every frame, position before attitude where both are due. The real plan's table and the real
//! dispatcher run against a clock where no machine noise enters.

use executive::config::Config;
use executive::dispatch::{Clock, OverrunPolicy, ReleaseRecord, Stop, TaskSet, TimingSink, dispatch};
use executive::plan::{ATTITUDE_TASK, POSITION_TASK, Plan};
use executive::schedule::TaskId;

/// Frame n is released at exactly n × 1 ms; time does not pass while tasks run.
struct VirtualClock {
    minor_ns: u64,
    now: u64,
}

impl Clock for VirtualClock {
    fn release(&mut self, frame: u64) -> Result<u64, Stop> {
        self.now = frame * self.minor_ns;
        Ok(self.now)
    }
    fn nominal(&self, frame: u64) -> Option<u64> {
        Some(frame * self.minor_ns)
    }
    fn now(&self) -> u64 {
        self.now
    }
}

#[derive(Default)]
struct Recorder {
    ran: Vec<(u64, TaskId)>,
    frames_ended: Vec<u64>,
}

impl TaskSet for Recorder {
    fn run(&mut self, task: TaskId, frame: u64) {
        self.ran.push((frame, task));
    }
    fn end_frame(&mut self, frame: u64) -> Result<(), Stop> {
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

fn run(config: Config, frames: u64) -> (Recorder, Records, [u64; 2]) {
    let plan = Plan::new(config).unwrap();
    let mut clock = VirtualClock { minor_ns: u64::from(plan.schedule.minor_us()) * 1000, now: 0 };
    let mut tasks = Recorder::default();
    let mut records = Records::default();
    let mut releases = [0; 2];
    let (summary, stop) = dispatch(&plan.schedule, frames, OverrunPolicy::Skip, &mut clock, &mut tasks, &mut records, &mut releases);
    assert_eq!(stop, None);
    assert_eq!((summary.frames_run, summary.frames_skipped), (frames, 0));
    (tasks, records, releases)
}

#[test]
fn the_default_schedule_releases_attitude_every_ms_and_position_every_5_ms_first() {
    let frames = 1000;
    let (tasks, records, releases) = run(Config::default(), frames);
    let mut expected = Vec::new();
    for f in 0..frames {
        if f % 5 == 0 {
            expected.push((f, POSITION_TASK));
        }
        expected.push((f, ATTITUDE_TASK));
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
    let (tasks, _, releases) = run(c, 30);
    // Minor frame 2 ms: attitude every frame, position every third, first.
    assert_eq!(releases, [10, 30]);
    assert_eq!(&tasks.ran[..5], &[(0, POSITION_TASK), (0, ATTITUDE_TASK), (1, ATTITUDE_TASK), (2, ATTITUDE_TASK), (3, POSITION_TASK)]);
}
