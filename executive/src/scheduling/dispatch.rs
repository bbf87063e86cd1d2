//! The dispatcher: waits for each minor frame's release on a [`Clock`], runs the frame's tasks in
//! the table's order, and times every release.
//!
//! The same loop runs in lockstep virtual time and in real time; only the clock differs. It
//! allocates nothing, takes no lock and logs nothing: each release goes to a [`TimingSink`]. It
//! knows nothing of what the tasks do or what can stop them: a clock or a task set that ends the
//! run returns a reason of its own type, which the dispatcher hands back.

use crate::scheduling::schedule::{ScheduleTable, TaskId};
use serde::Serialize;

/// Where time comes from.
pub trait Clock {
    /// Why waiting for a release can end the run (the dispatcher only passes it on).
    type Stop;
    /// Waits until minor frame `frame` is released; returns its release instant (ns).
    fn release(&mut self, frame: u64) -> Result<u64, Self::Stop>;
    /// The instant frame `frame` is due, if this clock has one (real time); `None` in lockstep,
    /// where a frame is never late.
    fn nominal(&self, frame: u64) -> Option<u64>;
    /// Now, on this clock (ns).
    fn now(&self) -> u64;
}

/// The work of the tasks.
pub trait TaskSet {
    /// Why the bookkeeping after a frame can end the run.
    type Stop;
    /// Runs one release of `task` in `frame`.
    fn run(&mut self, task: TaskId, frame: u64);
    /// After the frame's tasks: the bookkeeping that is not part of any task (monitoring,
    /// statistics). May end the run.
    fn end_frame(&mut self, frame: u64) -> Result<(), Self::Stop>;
}

/// Flags of a release.
pub mod flags {
    pub const DEADLINE_MISS: u32 = 1;
    /// The frame ended after the next frame's release.
    pub const OVERRUN: u32 = 2;
    /// Not run: the overrun policy skipped it.
    pub const SKIPPED: u32 = 4;
}

/// One release of one task. A skipped release has `start_ns == end_ns == 0`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReleaseRecord {
    pub task: TaskId,
    pub frame: u64,
    /// This task's release count.
    pub release: u64,
    pub release_ns: u64,
    pub start_ns: u64,
    pub end_ns: u64,
    pub deadline_ns: u64,
    pub flags: u32,
}

/// Receives every release, in order.
pub trait TimingSink {
    fn record(&mut self, r: &ReleaseRecord);
}

impl<A: TimingSink, B: TimingSink> TimingSink for (A, B) {
    fn record(&mut self, r: &ReleaseRecord) {
        self.0.record(r);
        self.1.record(r);
    }
}

impl<S: TimingSink + ?Sized> TimingSink for &mut S {
    fn record(&mut self, r: &ReleaseRecord) {
        (**self).record(r);
    }
}

/// What to do when a frame runs past the next frame's release.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OverrunPolicy {
    /// Skip the frames that can no longer meet a deadline (their earliest deadline has passed);
    /// a frame whose release has passed but whose deadline has not runs late. Resume at the
    /// first frame still within its deadline.
    Skip,
    /// Run every release, late, and count it.
    RunLate,
}

/// Counters of a dispatch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DispatchSummary {
    /// Frames run and frames skipped.
    pub frames_run: u64,
    pub frames_skipped: u64,
    /// Frames run after their release had passed, within their deadline (skip policy).
    pub frames_run_late: u64,
}

/// Most tasks one minor frame can hold.
pub const MAX_TASKS_PER_FRAME: usize = 8;

/// Runs frames `0..frames` of `table`. `releases[task]` counts each task's releases (so a run can
/// be continued). Returns early with the reason, the clock's or the tasks', that ended the run.
pub fn dispatch<C: Clock, T: TaskSet<Stop = C::Stop>>(
    table: &ScheduleTable,
    frames: u64,
    policy: OverrunPolicy,
    clock: &mut C,
    tasks: &mut T,
    timing: &mut impl TimingSink,
    releases: &mut [u64],
) -> (DispatchSummary, Option<C::Stop>) {
    let mut summary = DispatchSummary::default();
    let specs = table.tasks();
    let deadline = |task: TaskId, release_ns: u64| release_ns + u64::from(specs[task].deadline_us) * 1000;
    // The instant after which no task of `frame` (released at `release_ns`) can meet its deadline.
    let hopeless_after = |frame: u64, release_ns: u64| table.frame(frame).iter().map(|&t| deadline(t, release_ns)).min().unwrap_or(release_ns);
    let mut records = [ReleaseRecord { task: 0, frame: 0, release: 0, release_ns: 0, start_ns: 0, end_ns: 0, deadline_ns: 0, flags: 0 };
        MAX_TASKS_PER_FRAME];
    let mut frame = 0;
    while frame < frames {
        let release_ns = match clock.release(frame) {
            Ok(t) => t,
            Err(stop) => return (summary, Some(stop)),
        };
        let due = table.frame(frame);
        for (record, &task) in records.iter_mut().zip(due) {
            let start_ns = clock.now();
            tasks.run(task, frame);
            let end_ns = clock.now();
            let deadline_ns = deadline(task, release_ns);
            let flags = if end_ns > deadline_ns { flags::DEADLINE_MISS } else { 0 };
            *record = ReleaseRecord { task, frame, release: releases[task], release_ns, start_ns, end_ns, deadline_ns, flags };
            releases[task] += 1;
        }
        summary.frames_run += 1;
        let stop = tasks.end_frame(frame).err();
        let mut next = frame + 1;
        let now = clock.now();
        let overran = clock.nominal(next).is_some_and(|t| now > t);
        for record in &mut records[..due.len()] {
            if overran {
                record.flags |= flags::OVERRUN;
            }
            timing.record(record);
        }
        if stop.is_some() {
            return (summary, stop);
        }
        if overran && policy == OverrunPolicy::Skip {
            while next < frames && clock.nominal(next).is_some_and(|t| hopeless_after(next, t) < now) {
                let release_ns = clock.nominal(next).unwrap_or(0);
                for &task in table.frame(next) {
                    let deadline_ns = deadline(task, release_ns);
                    let skipped = ReleaseRecord {
                        task,
                        frame: next,
                        release: releases[task],
                        release_ns,
                        start_ns: 0,
                        end_ns: 0,
                        deadline_ns,
                        flags: flags::SKIPPED,
                    };
                    timing.record(&skipped);
                    releases[task] += 1;
                }
                summary.frames_skipped += 1;
                next += 1;
            }
            if next < frames && clock.nominal(next).is_some_and(|t| t < now) {
                summary.frames_run_late += 1;
            }
        }
        frame = next;
    }
    (summary, None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scheduling::schedule::TaskSpec;

    use std::cell::Cell;
    use std::rc::Rc;

    /// Virtual time shared by the clock and the tasks: frame n is released at n ms exactly, and
    /// each task run costs 1 µs of it.
    struct VirtualClock {
        minor_ns: u64,
        now: Rc<Cell<u64>>,
        /// Real-time-like: frames have a nominal instant the dispatcher can be late for.
        nominal: bool,
    }

    impl Clock for VirtualClock {
        type Stop = ();
        fn release(&mut self, frame: u64) -> Result<u64, ()> {
            let t = frame * self.minor_ns;
            self.now.set(self.now.get().max(t));
            Ok(t)
        }
        fn nominal(&self, frame: u64) -> Option<u64> {
            self.nominal.then_some(frame * self.minor_ns)
        }
        fn now(&self) -> u64 {
            self.now.get()
        }
    }

    /// Records what ran when; at frame `slow.0` a task takes `slow.1` ns extra.
    struct Recorder {
        now: Rc<Cell<u64>>,
        ran: Vec<(u64, TaskId, u64)>,
        slow: Option<(u64, u64)>,
    }

    impl TaskSet for Recorder {
        type Stop = ();
        fn run(&mut self, task: TaskId, frame: u64) {
            self.ran.push((frame, task, self.now.get()));
            let extra = self.slow.filter(|s| s.0 == frame).map_or(0, |s| s.1);
            self.now.set(self.now.get() + 1000 + extra);
        }
        fn end_frame(&mut self, _frame: u64) -> Result<(), ()> {
            Ok(())
        }
    }

    fn setup(slow: Option<(u64, u64)>) -> (VirtualClock, Recorder) {
        let now = Rc::new(Cell::new(0));
        (VirtualClock { minor_ns: 1_000_000, now: now.clone(), nominal: true }, Recorder { now, ran: Vec::new(), slow })
    }

    #[derive(Default)]
    struct Records(Vec<ReleaseRecord>);
    impl TimingSink for Records {
        fn record(&mut self, r: &ReleaseRecord) {
            self.0.push(*r);
        }
    }

    fn table() -> ScheduleTable {
        ScheduleTable::new(vec![
            TaskSpec { name: "attitude", period_us: 1000, offset_us: 0, deadline_us: 500, order: 1, budget_us: 100 },
            TaskSpec { name: "position", period_us: 5000, offset_us: 0, deadline_us: 500, order: 0, budget_us: 100 },
        ])
        .unwrap()
    }

    #[test]
    fn skip_policy_skips_the_releases_already_past() {
        let t = table();
        let (mut clock, mut tasks) = setup(Some((3, 2_500_000)));
        let mut records = Records::default();
        let mut releases = [0; 2];
        let (summary, stop) = dispatch(&t, 10, OverrunPolicy::Skip, &mut clock, &mut tasks, &mut records, &mut releases);
        assert_eq!(stop, None);
        // Frame 3 ran until 5.501 ms: frame 4 (deadline 4.5 ms) can meet no deadline, nor can
        // frame 5 (5.5 ms, by 1 µs); frame 6 is next, on time.
        let frames: Vec<u64> = tasks.ran.iter().map(|r| r.0).collect();
        assert_eq!(frames, [0, 0, 1, 2, 3, 6, 7, 8, 9]);
        assert_eq!(summary, DispatchSummary { frames_run: 8, frames_skipped: 2, frames_run_late: 0 });
        let skipped: Vec<(u64, TaskId)> = records.0.iter().filter(|r| r.flags & flags::SKIPPED != 0).map(|r| (r.frame, r.task)).collect();
        assert_eq!(skipped, [(4, 0), (5, 1), (5, 0)]);
        let frame3 = records.0.iter().find(|r| r.frame == 3).unwrap();
        assert_eq!(frame3.flags, flags::DEADLINE_MISS | flags::OVERRUN);
        assert_eq!(releases, [10, 2], "skipped releases still count as releases");
    }

    #[test]
    fn skip_policy_runs_late_a_frame_whose_deadline_is_still_ahead() {
        let t = table();
        // Frame 3 ends at 4.3 ms (1 µs + 1.299 ms extra after its 3 ms release): frame 4's
        // release (4 ms) has passed, its deadline (4.5 ms) has not. It runs late, at 4.3 ms.
        let (mut clock, mut tasks) = setup(Some((3, 1_299_000)));
        let mut records = Records::default();
        let mut releases = [0; 2];
        let (summary, _) = dispatch(&t, 10, OverrunPolicy::Skip, &mut clock, &mut tasks, &mut records, &mut releases);
        let frames: Vec<u64> = tasks.ran.iter().map(|r| r.0).collect();
        assert_eq!(frames, [0, 0, 1, 2, 3, 4, 5, 5, 6, 7, 8, 9]);
        assert_eq!(summary, DispatchSummary { frames_run: 10, frames_skipped: 0, frames_run_late: 1 });
        let f4 = records.0.iter().find(|r| r.frame == 4).unwrap();
        assert_eq!((f4.release_ns, f4.start_ns, f4.flags), (4_000_000, 4_300_000, 0), "late but within its deadline: not a miss");
        let f3 = records.0.iter().find(|r| r.frame == 3).unwrap();
        assert_eq!(f3.flags, flags::DEADLINE_MISS | flags::OVERRUN);
    }

    #[test]
    fn run_late_policy_runs_every_frame_and_counts_the_overrun() {
        let t = table();
        let (mut clock, mut tasks) = setup(Some((3, 2_500_000)));
        let mut records = Records::default();
        let mut releases = [0; 2];
        let (summary, _) = dispatch(&t, 10, OverrunPolicy::RunLate, &mut clock, &mut tasks, &mut records, &mut releases);
        assert_eq!(summary.frames_run, 10);
        let overruns = records.0.iter().filter(|r| r.flags & flags::OVERRUN != 0).count();
        assert!(overruns >= 1);
        // Frame 4 started late: its release latency shows it.
        let f4 = records.0.iter().find(|r| r.frame == 4).unwrap();
        assert!(f4.start_ns - f4.release_ns >= 1_500_000);
    }
}
