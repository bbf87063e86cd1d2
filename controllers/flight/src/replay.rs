//! A run's flight again, in virtual time, in-process, on its timing script
//! ([`crate::script::TimingScript`]): the same task set through the same dispatcher and table,
//! over a plant stepped in memory, with the run's timing put back where it acted.
//!
//! * The clock releases each frame at the instant the run released it; each release ends at the
//!   instant it ended then, and each frame at the instant the dispatcher found after it. The
//!   dispatcher takes its own decisions on them (deadline misses, overruns, the frames to skip),
//!   and the failsafe counts the misses as it did in the run.
//! * The plant steps lazily, as far as a read of it or the monitor needs, with the disturbance
//!   draw in force that the run's plant had (a late draw leaves the previous one in force).
//! * What the world answered comes in one of two ways ([`Answers`]). `Recorded`: as the run's
//!   logs say (which state each read returned, how far the monitor had recorded, which commands
//!   the plant applied): the exact replay, whose digest is the run's where the script holds
//!   every effect. `Derived`: from the instants alone (a read returns the newest state published
//!   by its start; a command counts if its release ended by its state's stamp plus the
//!   actuation delay), so that a script whose instants were changed (a cause's late releases
//!   put on time, a worst case searched for) can be flown.
//!
//! A replay that cannot follow its script (a read of a state older than the plant's newest, a
//! command applied that the replay never sent, a release the dispatcher did not make) notes the
//! first such cycle ([`Divergence`]): the effect the script missed.

use crate::io::{CommandSample, DisturbanceSample, FlightIo, NO_CYCLE, Seen, SetpointSample, StateSample, StateSource};
use crate::plan::FlightPlan;
use crate::sample::FlightSink;
use crate::script::{ScriptState, TimingScript, Typical};
use crate::sim::{engine_of, sample_of};
use crate::tasks::{Customisation, FlightTasks, TaskSetError};
use crate::faults::DataFaults;
use plant::{DisturbanceHold, DisturbanceModel, PlantEngine, Vec3};
use scheduling::{Clock, Dispatcher, OverrunPolicy, ReleaseRecord, TaskId, TaskSet, TimingSink, dispatch::flags};
use std::collections::VecDeque;

/// Where the world's answers come from (see the module header).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Answers {
    Recorded,
    Derived,
}

/// The first place the replay could not follow its script.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Divergence {
    pub cycle: u64,
    pub what: String,
}

/// Why a replay ended: its script has no more frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScriptEnded;

/// A command as the plant's side of the replay holds it.
#[derive(Debug, Clone, Copy)]
struct Sent {
    cycle: u64,
    rotor_speeds: [f64; 4],
    /// When it went: recorded, as the run logged it; derived, the end of the release that sent
    /// it (`u64::MAX` until that release ends).
    sent_ns: u64,
}

/// The replay's world (see the module header).
#[derive(Debug)]
pub struct ScriptedIo<'s> {
    script: &'s TimingScript,
    answers: Answers,
    /// Now, on the run's clock.
    time: u64,
    frame: u64,
    engine: PlantEngine,
    tick_ns: u64,
    hold: DisturbanceHold,
    model: Option<DisturbanceModel>,
    /// The newest draw made, and the one the plant holds.
    drawn: Vec3,
    in_force: Vec3,
    draw_out: Option<DisturbanceSample>,
    newest: Option<StateSample>,
    published: u64,
    unrecorded: VecDeque<StateSample>,
    sent: VecDeque<Sent>,
    reads: usize,
    commands_sent: usize,
    frames_ended: usize,
    /// Each frame's releases in the script (a range of `script.releases`), and its end.
    by_frame: Vec<(u32, u32)>,
    frame_end: Vec<Option<u64>>,
    typical: Typical,
    disturbance_lost: Option<u64>,
    /// The frame whose bookkeeping ended the run, if the run ended there.
    stopped_after: Option<u64>,
    divergence: Option<Divergence>,
    /// Derived answers: what this replay answered, as a run's logs would have it.
    answered: TimingScript,
}

impl<'s> ScriptedIo<'s> {
    pub fn new(plan: &FlightPlan, script: &'s TimingScript, answers: Answers, tasks: usize) -> Self {
        let d = &plan.disturbance;
        let frames = (plan.ticks + 1) as usize;
        let mut by_frame = vec![(0u32, 0u32); frames];
        for (i, r) in script.releases.iter().enumerate() {
            if let Some(slot) = by_frame.get_mut(r.frame as usize) {
                if slot.1 == 0 {
                    slot.0 = i as u32;
                }
                slot.1 += 1;
            }
        }
        let mut frame_end = vec![None; frames];
        for &(f, now) in &script.frame_ends {
            if let Some(slot) = frame_end.get_mut(f as usize) {
                *slot = Some(now);
            }
        }
        Self {
            script,
            answers,
            time: script.releases.first().map_or(0, |r| r.release_ns),
            frame: 0,
            engine: engine_of(plan, plan.plant_timing()),
            tick_ns: u64::from(plan.minor_us()) * 1000,
            hold: d.hold,
            model: d.enabled.then(|| DisturbanceModel::new(d.seed, d.amplitude)),
            drawn: Vec3::zeros(),
            in_force: Vec3::zeros(),
            draw_out: None,
            newest: None,
            published: 0,
            unrecorded: VecDeque::with_capacity(64),
            sent: VecDeque::with_capacity(8),
            reads: 0,
            commands_sent: 0,
            frames_ended: 0,
            by_frame,
            frame_end,
            typical: script.typical(tasks),
            disturbance_lost: None,
            stopped_after: script.stopped_after_frame(),
            divergence: None,
            answered: script.clone_header(),
        }
    }

    #[cold]
    fn diverge(&mut self, cycle: u64, what: String) {
        if self.divergence.is_none() {
            self.divergence = Some(Divergence { cycle, what });
        }
    }

    /// When the plant published state `cycle`: as the script says, else at its tick (lockstep,
    /// past the script: never).
    fn published_at(&self, cycle: u64) -> Option<u64> {
        self.script.state(cycle).map(|s| s.published_ns).or_else(|| self.script.nominal.map(|n| n.tick(cycle)))
    }

    /// The command the plant applies over the step from `j`. As the run's plant does: at its
    /// instant (state j's stamp plus the actuation delay) it takes the newest command sent, and
    /// applies it if it is for state j and came by then. (A frame that ran late can send two
    /// commands for one state, both in time: the second, computed on the same state again,
    /// is the one applied.) Recorded answers say whether it applied one, and the sends' instants
    /// which; derived, the instants decide both. In lockstep every command sent is in time.
    fn command_for(&mut self, j: u64) -> Option<[f64; 4]> {
        let instant = self.script.nominal.and_then(|_| self.published_at(j)).map(|p| p + self.script.actuation_delay_ns);
        let by_then = |c: &&Sent| instant.is_none_or(|t| c.sent_ns <= t);
        let newest = self.sent.iter().rev().find(by_then).filter(|c| c.cycle == j).or_else(|| instant.map_or_else(|| self.sent.iter().rev().find(|c| c.cycle == j), |_| None)).copied();
        match self.answers {
            Answers::Recorded => {
                let applied = self.script.state(j + 1).is_some_and(|s| s.applied_command_cycle == j);
                let command = newest.or_else(|| self.sent.iter().rev().find(|c| c.cycle == j).copied());
                if applied && command.is_none() {
                    self.diverge(j, format!("the run's plant applied command {j}, which the replay did not send"));
                }
                command.filter(|_| applied).map(|c| c.rotor_speeds)
            }
            Answers::Derived => newest.map(|c| c.rotor_speeds),
        }
    }

    /// Whether the draw in force at `j` had reached the plant by then.
    fn draw_received(&self, j: u64) -> bool {
        let lost = self.script.nominal.is_none() && self.script.disturbance_lost_at.is_some_and(|at| self.hold.in_force(j) >= at);
        !lost && !self.script.late_disturbance_at(j)
    }

    /// Publishes the next state: 0 first, then each step with the command and draw in force.
    fn step(&mut self) {
        let n = self.newest.map_or(0, |s| s.cycle + 1);
        let mut applied = None;
        if n > 0 {
            let j = n - 1;
            let command = self.command_for(j);
            applied = command.map(|_| j);
            if self.draw_received(j) {
                self.in_force = self.drawn;
            }
            self.engine.step_to(n, command.as_ref(), &self.in_force);
            self.sent.retain(|c| c.cycle > j);
        }
        if self.hold.draws_at(n) {
            self.drawn = self.model.as_mut().map_or_else(Vec3::zeros, DisturbanceModel::draw);
            self.draw_out = Some(DisturbanceSample { cycle: n, acceleration: self.drawn.into() });
            if n == 0 {
                self.in_force = self.drawn;
            }
        }
        let published_ns = self.published_at(n).unwrap_or(self.time);
        let late_disturbances = self.script.state(n).map_or(0, |s| s.late_disturbances);
        self.answered.states.push(ScriptState { cycle: n, published_ns, applied_command_cycle: applied.unwrap_or(NO_CYCLE), late_disturbances });
        let latency_ns = (self.engine.timing().actuation_delay_s * 1e9).round() as u64;
        let sample = sample_of(&mut self.engine, n, self.tick_ns, published_ns, applied.map(|c| (c, latency_ns)));
        self.newest = Some(sample);
        self.published += 1;
        self.unrecorded.push_back(sample);
    }

    /// Steps until state `cycle` is the newest (never back).
    fn step_to(&mut self, cycle: u64) {
        while self.newest.is_none_or(|s| s.cycle < cycle) {
            self.step();
        }
    }

    /// Steps through every state published by `t`.
    fn step_through(&mut self, t: u64) {
        while self.published_at(self.newest.map_or(0, |s| s.cycle + 1)).is_some_and(|p| p <= t) {
            self.step();
        }
    }

    /// The script's record of `task` in `frame`, if the run made that release.
    fn record(&self, frame: u64, task: TaskId) -> Option<&'s ReleaseRecord> {
        let &(from, len) = self.by_frame.get(frame as usize)?;
        self.script.releases[from as usize..(from + len) as usize].iter().find(|r| r.task == task && r.flags & flags::SKIPPED == 0)
    }

    /// The instant frame `frame` is released at: the run's, else its nominal one.
    fn release_of(&self, frame: u64) -> u64 {
        let &(from, len) = &self.by_frame[frame.min(self.by_frame.len() as u64 - 1) as usize];
        let run = self.script.releases[from as usize..(from + len) as usize].iter().find(|r| r.frame == frame && r.flags & flags::SKIPPED == 0);
        run.map(|r| r.release_ns).or_else(|| self.script.nominal.map(|n| self.typical.release_at(&n, frame))).unwrap_or(self.time)
    }

    /// Before `task`'s release in `frame`: now moves to its start. Returns its end.
    fn start_release(&mut self, frame: u64, task: TaskId) -> u64 {
        match self.record(frame, task) {
            Some(r) => {
                self.time = self.time.max(r.start_ns);
                r.end_ns.max(self.time)
            }
            None => {
                let (latency, response) = self.typical.of(task);
                self.time = self.time.max(self.release_of(frame) + latency);
                self.time + response
            }
        }
    }

    /// After a release: now is its end, and what it sent went then.
    fn end_release(&mut self, end_ns: u64) {
        self.time = end_ns;
        if self.answers == Answers::Derived {
            for c in self.sent.iter_mut().filter(|c| c.sent_ns == u64::MAX) {
                c.sent_ns = end_ns;
                self.answered.commands.push((c.cycle, end_ns));
            }
        }
    }

    /// After frame `frame`'s bookkeeping: now is the instant the dispatcher found then.
    fn end_of_frame(&mut self, frame: u64) {
        let end = self.frame_end.get(frame as usize).copied().flatten();
        self.time = end.unwrap_or(self.time + self.typical.frame_tail_ns).max(self.time);
    }
}

impl StateSource for ScriptedIo<'_> {
    fn newest_state(&mut self, seen: &mut Seen) -> Option<StateSample> {
        match self.answers {
            Answers::Recorded => {
                let Some(&cycle) = self.script.reads.get(self.reads) else {
                    self.diverge(self.frame, format!("frame {} read the plant more often than the run did", self.frame));
                    return None;
                };
                self.reads += 1;
                if cycle == NO_CYCLE {
                    return None;
                }
                if self.newest.is_some_and(|s| s.cycle > cycle) {
                    self.diverge(cycle, format!("frame {} read state {cycle}, older than the replay's newest", self.frame));
                }
                self.step_to(cycle);
            }
            Answers::Derived => self.step_through(self.time),
        }
        let fresh = seen.0 != self.published;
        if self.answers == Answers::Derived {
            self.answered.reads.push(self.newest.filter(|_| fresh).map_or(NO_CYCLE, |s| s.cycle));
        }
        if !fresh {
            return None;
        }
        seen.0 = self.published;
        self.newest
    }
}

impl FlightIo for ScriptedIo<'_> {
    type Stop = ScriptEnded;

    fn take_unrecorded_state(&mut self, up_to: u64) -> Option<StateSample> {
        let limit = match self.answers {
            Answers::Recorded => match self.script.drained.get(self.frames_ended).copied() {
                Some(NO_CYCLE) => return None,
                Some(c) => {
                    self.step_to(c);
                    c
                }
                None => {
                    self.diverge(self.frame, format!("the replay ended more frames than the run ({})", self.frames_ended));
                    return None;
                }
            },
            Answers::Derived => {
                self.step_through(self.time);
                up_to
            }
        };
        self.unrecorded.front().filter(|s| s.cycle <= limit)?;
        self.unrecorded.pop_front()
    }

    fn take_disturbance(&mut self) -> Option<DisturbanceSample> {
        self.draw_out.take()
    }

    fn publish_setpoint(&mut self, _setpoint: &SetpointSample) -> bool {
        true
    }

    fn send_command(&mut self, command: &CommandSample) -> bool {
        let sent_ns = match self.answers {
            Answers::Recorded => self.script.commands.get(self.commands_sent).map_or(u64::MAX, |&(_, at)| at),
            Answers::Derived => u64::MAX,
        };
        self.commands_sent += 1;
        // Kept until the plant steps past their state (a stalled plant leaves many for one state).
        self.sent.push_back(Sent { cycle: command.cycle, rotor_speeds: command.rotor_speeds, sent_ns });
        true
    }

    fn now_ns(&self) -> u64 {
        self.time
    }

    fn end_frame(&mut self, frame: u64) -> Result<(), ScriptEnded> {
        self.frames_ended += 1;
        if self.stopped_after == Some(frame) {
            return Err(ScriptEnded);
        }
        let drained = self.answered.states.len().checked_sub(self.unrecorded.len() + 1).map_or(NO_CYCLE, |i| self.answered.states[i].cycle);
        self.answered.drained.push(drained);
        if self.script.disturbance_lost_at.is_some_and(|at| frame >= at) {
            self.disturbance_lost = self.script.disturbance_lost_at;
        }
        Ok(())
    }

    fn disturbance_lost_at(&self) -> Option<u64> {
        self.disturbance_lost
    }

    /// The run's plant was lost where its script ends: on the run's own answers, the replay
    /// ends so too (a what-if on derived answers did not).
    fn lost_at(&self, _: &ScriptEnded) -> Option<u64> {
        self.script.plant_lost_at.filter(|_| self.answers == Answers::Recorded)
    }
}

/// The replay's clock: each frame at the run's instant (see the module header).
#[derive(Debug, Clone, Copy)]
pub struct ScriptedClock {
    /// The last frame to release: the run's last, or its final release (`None`: the run
    /// stopped before its first frame).
    last: Option<u64>,
    nominal: Option<crate::script::Nominal>,
}

impl<'s> Clock<ScriptedIo<'s>> for ScriptedClock {
    type Stop = ScriptEnded;

    fn release(&mut self, frame: u64, io: &mut ScriptedIo<'s>) -> Result<u64, ScriptEnded> {
        if self.last.is_none_or(|last| frame > last) {
            return Err(ScriptEnded);
        }
        io.frame = frame;
        let at = io.release_of(frame);
        io.time = io.time.max(at);
        Ok(at)
    }

    fn nominal(&self, frame: u64) -> Option<u64> {
        self.nominal.map(|n| n.of(frame))
    }

    fn now(&self, io: &ScriptedIo<'s>) -> u64 {
        io.time
    }
}

/// The task set with the run's instants put around each release (see the module header).
struct Timed<T>(T);

impl<'s, T: TaskSet<ScriptedIo<'s>, Stop = ScriptEnded>> TaskSet<ScriptedIo<'s>> for Timed<T> {
    type Stop = ScriptEnded;

    fn begin_frame(&mut self, frame: u64, io: &mut ScriptedIo<'s>) {
        self.0.begin_frame(frame, io);
    }

    fn run(&mut self, task: TaskId, frame: u64, io: &mut ScriptedIo<'s>) {
        let end = io.start_release(frame, task);
        self.0.run(task, frame, io);
        io.end_release(end);
    }

    fn end_frame(&mut self, frame: u64, io: &mut ScriptedIo<'s>) -> Result<(), ScriptEnded> {
        let r = self.0.end_frame(frame, io);
        io.end_of_frame(frame);
        r
    }

    fn timed(&mut self, records: &[ReleaseRecord]) {
        self.0.timed(records);
    }

    fn stopped(&mut self, frame: u64, stop: &ScriptEnded, io: &mut ScriptedIo<'s>) {
        self.0.stopped(frame, stop, io);
    }
}

/// Compares the replay's releases with the run's, in order, and notes the first that differs;
/// keeps them, with the frames' ends, for the script of what the replay did.
struct ScheduleCheck<'s> {
    script: &'s [ReleaseRecord],
    next: usize,
    parted: Option<Divergence>,
    releases: Vec<ReleaseRecord>,
    frame_ends: Vec<(u64, u64)>,
}

impl TimingSink for ScheduleCheck<'_> {
    fn frame_ended(&mut self, frame: u64, now_ns: u64) {
        self.frame_ends.push((frame, now_ns));
    }

    fn record(&mut self, r: &ReleaseRecord) {
        self.releases.push(*r);
        const KEPT: u32 = flags::DEADLINE_MISS | flags::OVERRUN | flags::SKIPPED;
        let run = self.script.get(self.next);
        self.next += 1;
        if self.parted.is_none() && run.is_none_or(|s| (s.frame, s.task, s.flags & KEPT) != (r.frame, r.task, r.flags & KEPT)) {
            let what = match run {
                Some(s) => format!("the run's release of task {} in frame {} had flags {:#x}; the replay's of task {} in frame {}, {:#x}", s.task, s.frame, s.flags & KEPT, r.task, r.frame, r.flags & KEPT),
                None => format!("the replay released task {} in frame {}, past the run's last release", r.task, r.frame),
            };
            self.parted = Some(Divergence { cycle: r.frame, what });
        }
    }
}

/// A replay's result: the task set (its sink, statistics, failsafe), where it could not follow
/// its script, and what it did.
#[derive(Debug)]
pub struct Replayed<S> {
    pub tasks: FlightTasks<S>,
    pub divergence: Option<Divergence>,
    /// Derived answers: the script of what the replay did, which a replay on recorded answers
    /// flies again bit for bit.
    pub answered: Option<TimingScript>,
}

/// Flies `plan` (with `custom`'s changes and data faults `faults`, as the run did) on `script`,
/// its answers as `answers` says, the frames overrunning by `policy`; into `sink`.
pub fn replay<S: FlightSink>(plan: &FlightPlan, custom: &dyn Customisation, sink: S, faults: DataFaults, script: &TimingScript, answers: Answers, policy: OverrunPolicy) -> Result<Replayed<S>, TaskSetError> {
    let realtime = script.nominal.is_some();
    let tasks = FlightTasks::new(plan, custom, sink, faults, realtime);
    let table = tasks.table()?;
    let mut dispatcher = Dispatcher::new(&table, policy);
    let mut io = ScriptedIo::new(plan, script, answers, table.tasks().len());
    let last = if script.finished { Some(plan.ticks) } else { script.last_frame() };
    let mut clock = ScriptedClock { last, nominal: script.nominal };
    let mut check = ScheduleCheck { script: &script.releases, next: 0, parted: None, releases: Vec::with_capacity(script.releases.len()), frame_ends: Vec::with_capacity(script.frame_ends.len()) };
    let mut timed = Timed(tasks);
    let stop = crate::fly(&mut dispatcher, plan.ticks, &mut clock, &mut timed, &mut io, &mut check);
    let divergence = match answers {
        Answers::Recorded => [io.divergence.clone(), check.parted].into_iter().flatten().min_by_key(|d| d.cycle),
        Answers::Derived => io.divergence.clone(),
    };
    let answered = (answers == Answers::Derived).then(|| TimingScript { finished: stop.is_none(), releases: check.releases, frame_ends: check.frame_ends, ..io.answered });
    Ok(Replayed { tasks: timed.0, divergence, answered })
}
