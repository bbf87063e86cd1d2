//! A run's timing script: everything that made a multi-process run's flight differ from the
//! in-process model, as the run logged it. The dispatcher's side (every release with its
//! instants and flags, the instant each frame ended on), the world's answers (which state each
//! read of the plant returned, up to which state the monitor had recorded at the end of each
//! frame, when each command was sent) and the plant's own account (when it published each
//! state, which command it applied over the step that led there, how many disturbance draws came
//! late). [`crate::replay`] flies the same plan again in virtual time on it.
//!
//! All instants are the run's CLOCK_MONOTONIC nanoseconds (lockstep: whatever its wall clock
//! read; nothing there depends on them but the flags they reproduce).

use crate::io::NO_CYCLE;
use scheduling::{ReleaseRecord, TaskId, dispatch::flags};

/// How the run's frames were due: the nominal release of frame n is `epoch + n·minor + offset`
/// (real time), or none (lockstep: a frame is never late, nothing is skipped). `by_state`: the
/// frames were released by their states arriving (sensor release), not by the clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Nominal {
    pub epoch_ns: u64,
    pub minor_ns: u64,
    pub offset_ns: u64,
    pub by_state: bool,
}

impl Nominal {
    /// When frame `frame` is due.
    pub fn of(&self, frame: u64) -> u64 {
        self.tick(frame) + self.offset_ns
    }

    /// The plant's tick `cycle`.
    pub fn tick(&self, cycle: u64) -> u64 {
        self.epoch_ns + cycle * self.minor_ns
    }
}

/// The plant's account of state `cycle`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScriptState {
    pub cycle: u64,
    pub published_ns: u64,
    /// The command applied over the step that led here ([`NO_CYCLE`]: the previous held).
    pub applied_command_cycle: u64,
    /// Disturbance draws that missed their instant so far.
    pub late_disturbances: u64,
}

/// A late release the run's cause table explained: its frame, task and cause (an index into
/// [`TimingScript::causes`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LateEvent {
    pub frame: u64,
    pub task: TaskId,
    pub cause: u16,
}

/// A run's timing script (see the module header).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TimingScript {
    /// `None`: lockstep.
    pub nominal: Option<Nominal>,
    /// Scheduled actuation: how long after a state's stamp its command must have been sent.
    pub actuation_delay_ns: u64,
    /// The cycle the disturbance generator was declared lost at, if it was; and the plant, if
    /// the run ended with it lost (the failsafe's trip after the flight, not in it).
    pub disturbance_lost_at: Option<u64>,
    pub plant_lost_at: Option<u64>,
    /// Whether the run came to its final release (frame `ticks`, which delivers the last state;
    /// the run may have ended in its bookkeeping).
    pub finished: bool,
    /// Every release, skipped ones included, in dispatch order.
    pub releases: Vec<ReleaseRecord>,
    /// Each frame run: its number and the dispatcher's instant after it.
    pub frame_ends: Vec<(u64, u64)>,
    /// What each read of the newest state returned, in order ([`NO_CYCLE`]: nothing new).
    pub reads: Vec<u64>,
    /// At each frame's end (the final release's included), the newest state the monitor had
    /// recorded ([`NO_CYCLE`]: none yet).
    pub drained: Vec<u64>,
    /// Each rotor command sent: the state cycle it was computed from, and when it was sent.
    pub commands: Vec<(u64, u64)>,
    /// Every state the monitor recorded, in order.
    pub states: Vec<ScriptState>,
    /// The names of the causes, and the late releases they explain.
    pub causes: Vec<String>,
    pub late: Vec<LateEvent>,
    /// Batches of the run's flight record lost on their way to its recorder, and states dropped
    /// before the monitor saw them: a script with either is incomplete.
    pub not_kept: u64,
    pub states_unrecorded: u64,
}

impl TimingScript {
    /// This script's header (how its frames were due, its plant's actuation, the generator's
    /// loss) with empty logs.
    pub fn clone_header(&self) -> Self {
        Self { nominal: self.nominal, actuation_delay_ns: self.actuation_delay_ns, disturbance_lost_at: self.disturbance_lost_at, plant_lost_at: self.plant_lost_at, finished: self.finished, ..Self::default() }
    }

    /// Why this script cannot replay its run exactly, if it cannot.
    pub fn incomplete(&self) -> Option<String> {
        if self.not_kept > 0 {
            return Some(format!("{} batches of the run's flight record were lost on the way to its recorder (it fell more than its queue behind)", self.not_kept));
        }
        (self.states_unrecorded > 0).then(|| format!("{} states were dropped before the monitor saw them", self.states_unrecorded))
    }

    /// The state the plant published for `cycle`, if the script has it.
    pub fn state(&self, cycle: u64) -> Option<&ScriptState> {
        // States are recorded in cycle order from 0; search where the ring dropped some.
        match self.states.get(cycle as usize) {
            Some(s) if s.cycle == cycle => Some(s),
            _ => self.states.binary_search_by_key(&cycle, |s| s.cycle).ok().map(|i| &self.states[i]),
        }
    }

    /// Disturbance draws that came late at tick `cycle` (the plant counts them before it steps
    /// from `cycle`, so they show in the next state's count).
    pub fn late_disturbance_at(&self, cycle: u64) -> bool {
        let count = |c| self.state(c).map_or(0, |s| s.late_disturbances);
        count(cycle + 1) > count(cycle)
    }

    /// The last frame the dispatcher ran.
    pub fn last_frame(&self) -> Option<u64> {
        self.frame_ends.last().map(|&(f, _)| f)
    }

    /// The frame whose bookkeeping ended the run, where the run ended there: its last frame,
    /// if the final release did not come and no release was skipped after it (a run that went
    /// on to skip frames ended at a later release instead, which the replay's clock refuses).
    pub fn stopped_after_frame(&self) -> Option<u64> {
        let last = self.last_frame().filter(|_| !self.finished)?;
        (!self.releases.iter().rev().take_while(|r| r.frame > last).any(|r| r.flags & flags::SKIPPED != 0)).then_some(last)
    }

    /// The cycles whose command the plant did not apply (held the previous instead).
    pub fn late_commands(&self) -> impl Iterator<Item = u64> + '_ {
        self.states.iter().filter(|s| s.cycle > 0 && s.applied_command_cycle == NO_CYCLE).map(|s| s.cycle - 1)
    }
}

/// Typical instants of an on-time release, for a release the run never made (a frame it
/// skipped, run in a what-if) or one put on time: each task's start after its release and its
/// response (the medians over its on-time releases), and how long after its last release a frame
/// ends.
#[derive(Debug, Clone, Default)]
pub struct Typical {
    latency_ns: Vec<u64>,
    response_ns: Vec<u64>,
    pub frame_tail_ns: u64,
    /// How long after its tick the plant publishes a state.
    pub publish_ns: u64,
}

fn median(mut v: Vec<u64>) -> u64 {
    v.sort_unstable();
    v.get(v.len() / 2).copied().unwrap_or(0)
}

impl Typical {
    /// `task`'s typical latency and response (ns).
    pub fn of(&self, task: TaskId) -> (u64, u64) {
        (self.latency_ns.get(task).copied().unwrap_or(0), self.response_ns.get(task).copied().unwrap_or(0))
    }

    /// When frame `frame` is released on time: at its nominal instant, or (sensor release) when
    /// its state typically comes.
    pub fn release_at(&self, n: &Nominal, frame: u64) -> u64 {
        if n.by_state { n.tick(frame) + self.publish_ns } else { n.of(frame) }
    }
}

impl From<&crate::monitor::StateSeen> for ScriptState {
    fn from(s: &crate::monitor::StateSeen) -> Self {
        Self { cycle: s.cycle, published_ns: s.published_ns, applied_command_cycle: s.applied_command_cycle, late_disturbances: s.late_disturbances }
    }
}

impl From<&ScriptState> for crate::monitor::StateSeen {
    fn from(s: &ScriptState) -> Self {
        Self { cycle: s.cycle, published_ns: s.published_ns, applied_command_cycle: s.applied_command_cycle, late_disturbances: s.late_disturbances }
    }
}

impl TimingScript {
    /// The typical instants of this run's releases, for its `tasks` tasks.
    pub fn typical(&self, tasks: usize) -> Typical {
        let on_time = |r: &&ReleaseRecord| r.flags & (flags::SKIPPED | flags::DEADLINE_MISS) == 0 && r.end_ns >= r.start_ns && r.start_ns >= r.release_ns;
        let per_task = |f: &dyn Fn(&ReleaseRecord) -> u64| (0..tasks).map(|t| median(self.releases.iter().filter(on_time).filter(|r| r.task == t).map(f).collect())).collect();
        let tails = self.frame_ends.iter().filter_map(|&(frame, now)| Some(now.saturating_sub(self.last_end(frame)?))).collect();
        let publish = self.nominal.map_or(0, |n| median(self.states.iter().map(|s| s.published_ns.saturating_sub(n.tick(s.cycle))).collect()));
        Typical { latency_ns: per_task(&|r| r.start_ns - r.release_ns), response_ns: per_task(&|r| r.end_ns - r.start_ns), frame_tail_ns: median(tails), publish_ns: publish }
    }

    /// The releases of `frame` (they are in frame order).
    fn frame_range(&self, frame: u64) -> std::ops::Range<usize> {
        let from = self.releases.partition_point(|r| r.frame < frame);
        from..self.releases.partition_point(|r| r.frame <= frame)
    }

    /// When the last release of `frame` that ran ended.
    fn last_end(&self, frame: u64) -> Option<u64> {
        self.releases[self.frame_range(frame)].iter().filter(|r| r.flags & flags::SKIPPED == 0).map(|r| r.end_ns).max()
    }

    /// This script with `events` on time: each of those releases starts its task's typical
    /// latency after its release and takes its own response (a skipped one runs, with the
    /// typical response), its frame ends the typical tail after its last release and its state
    /// is published the typical time after its tick, if those are sooner. What follows is left as the run had it; a replay on [`crate::replay::Answers::Derived`]
    /// works out what the change does (fresher reads, commands in time, frames no longer skipped).
    pub fn with_on_time(&self, events: &[LateEvent]) -> Self {
        let mut out = self.clone();
        let tasks = self.releases.iter().map(|r| r.task + 1).max().unwrap_or(0);
        let typical = self.typical(tasks);
        let Some(nominal) = self.nominal else { return out };
        for e in events {
            let range = out.frame_range(e.frame);
            let Some(r) = out.releases[range].iter_mut().find(|r| r.task == e.task) else { continue };
            let (latency, response) = typical.of(e.task);
            if r.flags & flags::SKIPPED != 0 {
                r.release_ns = typical.release_at(&nominal, e.frame);
                (r.start_ns, r.end_ns) = (r.release_ns + latency, r.release_ns + latency + response);
            } else {
                let on_time = r.release_ns + latency;
                let early = r.start_ns.saturating_sub(on_time);
                (r.start_ns, r.end_ns) = (r.start_ns - early, r.end_ns - early);
            }
            r.flags = 0;
            // On time on the plant's side too: a state published late is published at its tick.
            if let Ok(i) = out.states.binary_search_by_key(&e.frame, |s| s.cycle) {
                let s = &mut out.states[i];
                s.published_ns = s.published_ns.min(nominal.tick(e.frame) + typical.publish_ns);
            }
            let end = out.last_end(e.frame).unwrap_or(0) + typical.frame_tail_ns;
            match out.frame_ends.binary_search_by_key(&e.frame, |&(f, _)| f) {
                Ok(i) => out.frame_ends[i].1 = out.frame_ends[i].1.min(end),
                Err(i) => out.frame_ends.insert(i, (e.frame, end)),
            }
        }
        out
    }
}

/// A stretch of a run where its timing was off: frames `from..until` (see
/// [`TimingScript::episodes`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Episode {
    pub from: u64,
    pub until: u64,
}

impl Episode {
    pub fn len(&self) -> u64 {
        self.until - self.from
    }

    pub fn is_empty(&self) -> bool {
        self.until == self.from
    }
}

impl TimingScript {
    /// Frames whose timing was off: a release late, overrun or skipped, the frame's command not
    /// applied, or its state published later than the actuation delay after its tick.
    fn off_frames(&self) -> Vec<u64> {
        let Some(n) = self.nominal else { return Vec::new() };
        let mut off: Vec<u64> = self.releases.iter().filter(|r| r.flags != 0).map(|r| r.frame).collect();
        off.extend(self.late_commands());
        off.extend(self.states.iter().filter(|s| s.published_ns > n.tick(s.cycle) + self.actuation_delay_ns).map(|s| s.cycle));
        off.sort_unstable();
        off.dedup();
        off
    }

    /// The run's late timing as episodes: its off frames, those within `gap` frames of each
    /// other in one episode.
    pub fn episodes(&self, gap: u64) -> Vec<Episode> {
        let mut out: Vec<Episode> = Vec::new();
        for f in self.off_frames() {
            match out.last_mut() {
                Some(e) if f <= e.until + gap => e.until = f + 1,
                _ => out.push(Episode { from: f, until: f + 1 }),
            }
        }
        out
    }

    /// Every frame of `ticks` on time: released at its nominal instant (sensor release: its
    /// state's typical stamp), each task starting and taking its typical time, each state
    /// published its typical time after its tick, every command in time. What the episodes of a
    /// run are placed on in a worst-case search. `frames` are the tasks due in each frame of the
    /// major cycle, `deadlines_ns` each task's relative deadline.
    pub fn on_time(&self, ticks: u64, frames: &[&[TaskId]], deadlines_ns: &[u64]) -> Self {
        let Some(n) = self.nominal else { return self.clone() };
        let tasks = deadlines_ns.len();
        let t = self.typical(tasks);
        // Synthetic: the run's end (a plant lost) is not this flight's.
        let mut out = Self { finished: true, plant_lost_at: None, ..self.clone_header() };
        let mut counts = vec![0u64; tasks];
        for frame in 0..ticks {
            let release_ns = t.release_at(&n, frame);
            let mut at = release_ns;
            for &task in frames[(frame as usize) % frames.len()] {
                let (latency, response) = t.of(task);
                let start_ns = at.max(release_ns + latency);
                let deadline_ns = release_ns + deadlines_ns[task];
                out.releases.push(ReleaseRecord { task, frame, release: counts[task], release_ns, start_ns, end_ns: start_ns + response, deadline_ns, flags: 0 });
                counts[task] += 1;
                at = start_ns + response;
            }
            out.frame_ends.push((frame, at + t.frame_tail_ns));
        }
        for cycle in 0..=ticks {
            out.states.push(ScriptState { cycle, published_ns: n.tick(cycle) + t.publish_ns, applied_command_cycle: cycle.checked_sub(1).unwrap_or(NO_CYCLE), late_disturbances: 0 });
        }
        out
    }

    /// `self` (an [`TimingScript::on_time`] script) with each of `source`'s episodes moved to
    /// start at the frame placed beside it: the
    /// episode's releases, frame ends and state stamps, shifted in time by the frames moved.
    pub fn with_placed(&self, source: &Self, placed: &[(Episode, u64)]) -> Self {
        let Some(n) = self.nominal else { return self.clone() };
        let ticks = self.states.len().saturating_sub(1) as u64;
        // For each frame of the result, the source frame it takes (or its own).
        let mut from = vec![None; ticks as usize + 1];
        for &(e, at) in placed {
            for i in 0..e.len().min(ticks.saturating_sub(at)) {
                from[(at + i) as usize] = Some(e.from + i);
            }
        }
        // Instants of frame `src` moved to frame `dst` (never before the epoch: dst, src ≥ 0).
        let shift = |t: u64, src: u64, dst: u64| t + dst * n.minor_ns - src * n.minor_ns;
        let mut out = Self { releases: Vec::with_capacity(self.releases.len()), frame_ends: Vec::with_capacity(self.frame_ends.len()), states: Vec::with_capacity(self.states.len()), ..self.clone_header() };
        out.finished = true;
        let end_of = |s: &Self, frame: u64| s.frame_ends.binary_search_by_key(&frame, |&(f, _)| f).ok().map(|i| s.frame_ends[i].1);
        for frame in 0..ticks {
            match from[frame as usize] {
                Some(src) => {
                    for r in &source.releases[source.frame_range(src)] {
                        let moved = |t: u64| if t == 0 { 0 } else { shift(t, src, frame) };
                        out.releases.push(ReleaseRecord { frame, release_ns: moved(r.release_ns), start_ns: moved(r.start_ns), end_ns: moved(r.end_ns), deadline_ns: moved(r.deadline_ns), ..*r });
                    }
                    if let Some(end) = end_of(source, src) {
                        out.frame_ends.push((frame, shift(end, src, frame)));
                    }
                }
                None => {
                    out.releases.extend_from_slice(&self.releases[self.frame_range(frame)]);
                    out.frame_ends.extend(end_of(self, frame).map(|end| (frame, end)));
                }
            }
        }
        for (cycle, own) in self.states.iter().enumerate() {
            let s = from.get(cycle).copied().flatten().and_then(|src| source.state(src).map(|s| (src, s)));
            out.states.push(match s {
                Some((src, s)) => ScriptState { cycle: own.cycle, published_ns: shift(s.published_ns, src, own.cycle), ..*own },
                None => *own,
            });
        }
        out
    }
}
