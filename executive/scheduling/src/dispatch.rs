//! The dispatcher: waits for each minor frame's release on a [`Clock`], runs the frame's tasks in
//! the table's order, and times every release.
//!
//! The same loop runs in-process, in lockstep virtual time and in real time; only the clock, the
//! task set and what they share differ. What they share is the `Io` the dispatcher hands both of
//! them, by `&mut`, at every step (the inputs a release waits for, the outputs a clock needs from
//! the tasks' last frame): so the signatures say who talks to whom, and nothing goes around the
//! dispatcher. It allocates nothing, takes no lock and logs nothing: each release goes to a
//! [`TimingSink`] and, once its frame is over, back to the task set ([`TaskSet::timed`]). It
//! knows nothing of what the tasks do or what can stop them: a clock or a task set that ends the
//! run returns a reason of its own type, which the dispatcher hands back.

use crate::schedule::{ScheduleTable, TaskId};

/// Where time comes from.
pub trait Clock<Io> {
    /// Why waiting for a release can end the run (the dispatcher only passes it on).
    type Stop;
    /// Waits until minor frame `frame` is released; returns its release instant (ns). `io` is
    /// what the release waits on (a state arriving) or acts on (the plant stepped to `frame`).
    fn release(&mut self, frame: u64, io: &mut Io) -> Result<u64, Self::Stop>;
    /// The instant frame `frame` is due, if this clock has one (real time); `None` where a frame
    /// is never late (lockstep, in-process).
    fn nominal(&self, frame: u64) -> Option<u64>;
    /// Now, on this clock (ns). In virtual time, now is what the tasks made it (`io` holds it).
    fn now(&self, io: &Io) -> u64;
}

/// The work of the tasks.
pub trait TaskSet<Io> {
    /// Why the bookkeeping after a frame can end the run.
    type Stop;
    /// Once `frame` is released, before its first task starts: what the world does at exact
    /// frames (a run's process faults), outside every task's measured time.
    fn begin_frame(&mut self, frame: u64, io: &mut Io) {
        let _ = (frame, io);
    }
    /// Runs one release of `task` in `frame`.
    fn run(&mut self, task: TaskId, frame: u64, io: &mut Io);
    /// After the frame's tasks: the bookkeeping that is not part of any task (monitoring,
    /// statistics). May end the run.
    fn end_frame(&mut self, frame: u64, io: &mut Io) -> Result<(), Self::Stop>;
    /// The releases of a frame as the dispatcher timed them, once the frame is over (a skipped
    /// frame's too): what a task set that watches its own timing (a deadline-miss counter) reads.
    fn timed(&mut self, records: &[ReleaseRecord]) {
        let _ = records;
    }
    /// The run stops at `frame`, for `stop` (its clock's, or the bookkeeping's after the frame):
    /// the task set hears why before the dispatcher returns.
    fn stopped(&mut self, frame: u64, stop: &Self::Stop, io: &mut Io) {
        let _ = (frame, stop, io);
    }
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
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

impl ReleaseRecord {
    /// Missed its deadline or skipped: the release did not do its work in time.
    #[inline]
    pub fn late(&self) -> bool {
        self.flags & (flags::DEADLINE_MISS | flags::SKIPPED) != 0
    }
}

/// Receives every release, in order.
pub trait TimingSink {
    fn record(&mut self, r: &ReleaseRecord);
    /// After a frame run and its bookkeeping: the instant (ns) the dispatcher found then, on
    /// which it decided whether the frame overran and which frames to skip. What a replay of
    /// the run's timing needs to take the same decisions.
    fn frame_ended(&mut self, frame: u64, now_ns: u64) {
        let _ = (frame, now_ns);
    }
}

impl<S: TimingSink + ?Sized> TimingSink for &mut S {
    fn record(&mut self, r: &ReleaseRecord) {
        (**self).record(r);
    }
    fn frame_ended(&mut self, frame: u64, now_ns: u64) {
        (**self).frame_ended(frame, now_ns);
    }
}

/// A sink that keeps nothing.
impl TimingSink for () {
    #[inline]
    fn record(&mut self, _: &ReleaseRecord) {}
}

/// What to do when a frame runs past the next frame's release.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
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

/// The dispatch of one table: its policy, and each task's release count so far (so a run can be
/// continued).
#[derive(Debug, Clone)]
pub struct Dispatcher<'t> {
    table: &'t ScheduleTable,
    policy: OverrunPolicy,
    releases: Vec<u64>,
    summary: DispatchSummary,
}

impl<'t> Dispatcher<'t> {
    /// Allocates the release counters: call it before the cycle.
    pub fn new(table: &'t ScheduleTable, policy: OverrunPolicy) -> Self {
        Self { table, policy, releases: vec![0; table.tasks().len()], summary: DispatchSummary::default() }
    }

    pub fn summary(&self) -> DispatchSummary {
        self.summary
    }

    /// Releases per task so far, skipped ones included.
    pub fn releases(&self) -> &[u64] {
        &self.releases
    }

    fn deadline(&self, task: TaskId, release_ns: u64) -> u64 {
        release_ns + u64::from(self.table.tasks()[task].deadline_us) * 1000
    }

    /// The instant after which no task of `frame` (released at `release_ns`) can meet its deadline.
    fn hopeless_after(&self, frame: u64, release_ns: u64) -> u64 {
        self.table.frame(frame).iter().map(|&t| self.deadline(t, release_ns)).min().unwrap_or(release_ns)
    }

    /// Runs frames `from..until`; returns early with the reason, the clock's or the tasks', that
    /// ended the run.
    pub fn run<Io, C, T>(&mut self, from: u64, until: u64, clock: &mut C, tasks: &mut T, io: &mut Io, timing: &mut impl TimingSink) -> Option<C::Stop>
    where
        C: Clock<Io>,
        T: TaskSet<Io, Stop = C::Stop>,
    {
        let mut records = [ReleaseRecord::default(); MAX_TASKS_PER_FRAME];
        let mut frame = from;
        while frame < until {
            let release_ns = match clock.release(frame, io) {
                Ok(t) => t,
                Err(stop) => {
                    tasks.stopped(frame, &stop, io);
                    return Some(stop);
                }
            };
            tasks.begin_frame(frame, io);
            let due = self.table.frame(frame);
            for (record, &task) in records.iter_mut().zip(due) {
                let start_ns = clock.now(io);
                tasks.run(task, frame, io);
                let end_ns = clock.now(io);
                let deadline_ns = self.deadline(task, release_ns);
                let flags = if end_ns > deadline_ns { flags::DEADLINE_MISS } else { 0 };
                *record = ReleaseRecord { task, frame, release: self.releases[task], release_ns, start_ns, end_ns, deadline_ns, flags };
                self.releases[task] += 1;
            }
            self.summary.frames_run += 1;
            let stop = tasks.end_frame(frame, io).err();
            let now = clock.now(io);
            timing.frame_ended(frame, now);
            let overran = clock.nominal(frame + 1).is_some_and(|t| now > t);
            let ran = &mut records[..due.len()];
            for record in ran.iter_mut() {
                if overran {
                    record.flags |= flags::OVERRUN;
                }
                timing.record(record);
            }
            tasks.timed(ran);
            if let Some(stop) = stop {
                tasks.stopped(frame, &stop, io);
                return Some(stop);
            }
            frame = if overran && self.policy == OverrunPolicy::Skip { self.skip_hopeless(frame + 1, until, now, clock, tasks, timing) } else { frame + 1 };
        }
        None
    }

    /// From `next`, skips the frames that can meet no deadline any more at `now`; returns the
    /// first frame to run.
    fn skip_hopeless<Io, C: Clock<Io>, T: TaskSet<Io>>(&mut self, mut next: u64, until: u64, now: u64, clock: &C, tasks: &mut T, timing: &mut impl TimingSink) -> u64 {
        let mut skipped = [ReleaseRecord::default(); MAX_TASKS_PER_FRAME];
        while next < until
            && let Some(release_ns) = clock.nominal(next).filter(|&t| self.hopeless_after(next, t) < now)
        {
            let due = self.table.frame(next);
            for (record, &task) in skipped.iter_mut().zip(due) {
                let deadline_ns = self.deadline(task, release_ns);
                *record = ReleaseRecord { task, frame: next, release: self.releases[task], release_ns, start_ns: 0, end_ns: 0, deadline_ns, flags: flags::SKIPPED };
                timing.record(record);
                self.releases[task] += 1;
            }
            tasks.timed(&skipped[..due.len()]);
            self.summary.frames_skipped += 1;
            next += 1;
        }
        if next < until && clock.nominal(next).is_some_and(|t| t < now) {
            self.summary.frames_run_late += 1;
        }
        next
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schedule::TaskSpec;
    use crate::virtual_time::{VirtualClock, VirtualTime};

    /// Records what ran when; each run costs 1 µs of virtual time, and at frame `slow.0` a task
    /// takes `slow.1` ns more.
    struct Recorder {
        ran: Vec<(u64, TaskId, u64)>,
        timed: Vec<ReleaseRecord>,
        slow: (u64, u64),
    }

    impl TaskSet<VirtualTime> for Recorder {
        type Stop = ();
        fn run(&mut self, task: TaskId, frame: u64, time: &mut VirtualTime) {
            self.ran.push((frame, task, time.now_ns));
            time.advance(1000 + if self.slow.0 == frame { self.slow.1 } else { 0 });
        }
        fn end_frame(&mut self, _frame: u64, _: &mut VirtualTime) -> Result<(), ()> {
            Ok(())
        }
        fn timed(&mut self, records: &[ReleaseRecord]) {
            self.timed.extend_from_slice(records);
        }
    }

    #[derive(Default)]
    struct Records(Vec<ReleaseRecord>);
    impl TimingSink for Records {
        fn record(&mut self, r: &ReleaseRecord) {
            self.0.push(*r);
        }
    }

    fn table() -> ScheduleTable {
        ScheduleTable::new(
            1000,
            vec![
                TaskSpec { name: "attitude", period_us: 1000, offset_us: 0, deadline_us: 500, order: 1, budget_us: 100 },
                TaskSpec { name: "position", period_us: 5000, offset_us: 0, deadline_us: 500, order: 0, budget_us: 100 },
            ],
        )
        .unwrap()
    }

    /// Runs 10 frames of `table()` with a slow frame, on a virtual clock whose frames have due
    /// instants (as in real time: a frame can be late).
    fn run(policy: OverrunPolicy, slow: (u64, u64)) -> (Recorder, Records, DispatchSummary, Vec<u64>) {
        let t = table();
        let mut time = VirtualTime::default();
        let mut tasks = Recorder { ran: Vec::new(), timed: Vec::new(), slow };
        let mut records = Records::default();
        let mut d = Dispatcher::new(&t, policy);
        let stop = d.run(0, 10, &mut VirtualClock::with_due_frames(1_000_000), &mut tasks, &mut time, &mut records);
        assert_eq!(stop, None);
        (tasks, records, d.summary(), d.releases().to_vec())
    }

    /// A world that takes 300 µs at the start of frame 2 (a process fault's signal).
    struct SlowStart(Recorder);

    impl TaskSet<VirtualTime> for SlowStart {
        type Stop = ();
        fn begin_frame(&mut self, frame: u64, time: &mut VirtualTime) {
            if frame == 2 {
                time.advance(300_000);
            }
        }
        fn run(&mut self, task: TaskId, frame: u64, time: &mut VirtualTime) {
            self.0.run(task, frame, time);
        }
        fn end_frame(&mut self, frame: u64, time: &mut VirtualTime) -> Result<(), ()> {
            self.0.end_frame(frame, time)
        }
    }

    #[test]
    fn what_the_world_does_at_a_frames_start_is_in_its_release_latency_not_in_a_tasks_time() {
        let t = table();
        let mut tasks = SlowStart(Recorder { ran: Vec::new(), timed: Vec::new(), slow: (u64::MAX, 0) });
        let mut records = Records::default();
        let stop = Dispatcher::new(&t, OverrunPolicy::Skip).run(0, 4, &mut VirtualClock::with_due_frames(1_000_000), &mut tasks, &mut VirtualTime::default(), &mut records);
        assert_eq!(stop, None);
        let frame2: Vec<(u64, u64)> = records.0.iter().filter(|r| r.frame == 2).map(|r| (r.start_ns - r.release_ns, r.end_ns - r.start_ns)).collect();
        assert_eq!(frame2, [(300_000, 1000)], "the attitude release starts 300 µs late and runs its own 1 µs");
        assert!(records.0.iter().filter(|r| r.frame != 2).all(|r| r.start_ns == r.release_ns || r.start_ns - r.release_ns == 1000), "the other frames start on time (or after position)");
    }

    #[test]
    fn skip_policy_skips_the_releases_already_past() {
        let (tasks, records, summary, releases) = run(OverrunPolicy::Skip, (3, 2_500_000));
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
        assert_eq!(tasks.timed, records.0, "the task set is told of every release, skipped ones too, in order");
    }

    #[test]
    fn a_slow_frames_weakly_hard_profile_is_its_miss_and_the_skips_after_it() {
        let (_, records, _, _) = run(OverrunPolicy::Skip, (3, 2_500_000));
        let mut stats = crate::timing::TimingStats::new(2);
        for r in &records.0 {
            stats.record(r);
        }
        let attitude = &stats.tasks[0].weakly_hard;
        assert_eq!((attitude.max_consecutive_misses(), attitude.max_consecutive_skipped()), (3, 2), "frame 3 late, 4 and 5 skipped");
        assert_eq!(attitude.windows(), [(10, 3), (100, 3), (1000, 3)]);
        let position = &stats.tasks[1].weakly_hard;
        assert_eq!((position.max_consecutive_misses(), position.max_consecutive_skipped()), (1, 1), "frame 5's release skipped");
    }

    #[test]
    fn skip_policy_runs_late_a_frame_whose_deadline_is_still_ahead() {
        // Frame 3 ends at 4.3 ms (1 µs + 1.299 ms extra after its 3 ms release): frame 4's
        // release (4 ms) has passed, its deadline (4.5 ms) has not. It runs late, at 4.3 ms.
        let (tasks, records, summary, _) = run(OverrunPolicy::Skip, (3, 1_299_000));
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
        let (_, records, summary, _) = run(OverrunPolicy::RunLate, (3, 2_500_000));
        assert_eq!(summary.frames_run, 10);
        let overruns = records.0.iter().filter(|r| r.flags & flags::OVERRUN != 0).count();
        assert!(overruns >= 1);
        // Frame 4 started late: its release latency shows it.
        let f4 = records.0.iter().find(|r| r.frame == 4).unwrap();
        assert!(f4.start_ns - f4.release_ns >= 1_500_000);
    }
}
