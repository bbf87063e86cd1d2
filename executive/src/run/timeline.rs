//! `trace.json`: a run's timeline in the Chrome trace-event format, which Perfetto's UI and
//! `chrome://tracing` open.
//!
//! On the executive's dispatcher thread, every release (an instant at the release, a slice from
//! the task's start to its end, or an instant where the frame was skipped); on the plant, the
//! publication of every state the monitor saw; between them the message hops as flows: state k
//! to the attitude task of frame k, and rotor command k to the plant state whose step applied
//! it. Each late release's likeliest cause is an instant at its release, its evidence in the
//! args ([`super::causes`]). Times are CLOCK_MONOTONIC, in µs from the first event. Written
//! after the run from its timing script, the first [`super::TIMELINE_RELEASES`] releases of it
//! (50 s of the default schedule) and their states: a file Perfetto's UI opens at any run
//! length.

use super::dispatcher::DispatchOutcome;
use flight::monitor::StateSeen;
use scheduling::dispatch::{ReleaseRecord, flags};
use bus::msg::{NO_CYCLE, Role};
use serde::Serialize;
use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

/// What the trace holds, per kind of event.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct TimelineCounts {
    pub releases: u64,
    pub skipped: u64,
    pub states: u64,
    pub state_hops: u64,
    pub command_hops: u64,
    /// Late releases annotated with their likeliest cause (real time, with the cause sampler).
    pub causes: u64,
    /// Releases and states that came after the logs were full (not in the trace).
    pub releases_not_kept: u64,
    pub states_not_kept: u64,
}

const DISPATCHER_TID: u32 = 1;
const PLANT_TID: u32 = 1;

/// The trace being written: the file, whether an event went out yet, the time origin, the pids.
struct TraceWriter {
    w: std::io::BufWriter<std::fs::File>,
    first: bool,
    first_ns: u64,
    executive_pid: u32,
    plant_pid: u32,
}

impl TraceWriter {
    fn us(&self, ns: u64) -> f64 {
        ns.saturating_sub(self.first_ns) as f64 / 1000.0
    }

    fn event(&mut self, e: serde_json::Value) -> std::io::Result<()> {
        if !std::mem::take(&mut self.first) {
            writeln!(self.w, ",")?;
        }
        serde_json::to_writer(&mut self.w, &e).map_err(std::io::Error::other)
    }

    fn names(&mut self) -> std::io::Result<()> {
        for (pid, tid, process, thread) in [(self.executive_pid, DISPATCHER_TID, "executive", "dispatcher"), (self.plant_pid, PLANT_TID, "plant", "tick")] {
            self.event(serde_json::json!({"ph": "M", "name": "process_name", "pid": pid, "tid": tid, "args": {"name": process}}))?;
            self.event(serde_json::json!({"ph": "M", "name": "thread_name", "pid": pid, "tid": tid, "args": {"name": thread}}))?;
        }
        Ok(())
    }

    /// Every release (an instant, and a slice from start to end, or a skipped instant); returns
    /// each frame's attitude release, where a state's hop ends and its command's begins.
    fn releases<'r>(&mut self, releases: &'r [ReleaseRecord], tasks: &[scheduling::TaskSpec], counts: &mut TimelineCounts) -> std::io::Result<HashMap<u64, &'r ReleaseRecord>> {
        let (pid, tid) = (self.executive_pid, DISPATCHER_TID);
        let mut attitude_of_frame = HashMap::new();
        for r in releases {
            let task = tasks[r.task].name;
            let at = self.us(r.release_ns);
            if r.flags & flags::SKIPPED != 0 {
                counts.skipped += 1;
                self.event(serde_json::json!({"ph": "i", "s": "t", "name": format!("{task} skipped"), "cat": "release", "ts": at, "pid": pid, "tid": tid, "args": {"frame": r.frame}}))?;
                continue;
            }
            counts.releases += 1;
            self.event(serde_json::json!({"ph": "i", "s": "t", "name": format!("{task} released"), "cat": "release", "ts": at, "pid": pid, "tid": tid, "args": {"frame": r.frame}}))?;
            let latency_us = r.start_ns.saturating_sub(r.release_ns) as f64 / 1000.0;
            self.event(serde_json::json!({
                "ph": "X", "name": task, "cat": "task", "ts": self.us(r.start_ns), "dur": r.end_ns.saturating_sub(r.start_ns) as f64 / 1000.0, "pid": pid, "tid": tid,
                "args": {"frame": r.frame, "release_latency_us": latency_us, "deadline_miss": r.flags & flags::DEADLINE_MISS != 0, "overrun": r.flags & flags::OVERRUN != 0},
            }))?;
            if task == "attitude" {
                attitude_of_frame.insert(r.frame, r);
            }
        }
        Ok(attitude_of_frame)
    }

    /// Every state, and the hops between it and the attitude releases: state k to frame k's, the
    /// command applied over the step that led to it from its frame's.
    fn states(&mut self, states: &[StateSeen], attitude_of_frame: &HashMap<u64, &ReleaseRecord>, counts: &mut TimelineCounts) -> std::io::Result<()> {
        let (executive, plant) = (self.executive_pid, self.plant_pid);
        for s in states {
            counts.states += 1;
            let at = self.us(s.published_ns);
            self.event(serde_json::json!({"ph": "X", "name": "state", "cat": "plant", "ts": at, "dur": 1.0, "pid": plant, "tid": PLANT_TID, "args": {"cycle": s.cycle}}))?;
            if let Some(r) = attitude_of_frame.get(&s.cycle) {
                counts.state_hops += 1;
                self.event(serde_json::json!({"ph": "s", "id": 2 * s.cycle, "name": "state hop", "cat": "hop", "ts": at, "pid": plant, "tid": PLANT_TID}))?;
                self.event(serde_json::json!({"ph": "f", "bp": "e", "id": 2 * s.cycle, "name": "state hop", "cat": "hop", "ts": self.us(r.start_ns), "pid": executive, "tid": DISPATCHER_TID}))?;
            }
            if s.applied_command_cycle != NO_CYCLE
                && let Some(r) = attitude_of_frame.get(&s.applied_command_cycle)
            {
                counts.command_hops += 1;
                let id = 2 * s.applied_command_cycle + 1;
                // The flow starts inside the attitude slice, at its end, where the command was sent.
                let sent = (self.us(r.end_ns) - 0.001).max(self.us(r.start_ns));
                self.event(serde_json::json!({"ph": "s", "id": id, "name": "command hop", "cat": "hop", "ts": sent, "pid": executive, "tid": DISPATCHER_TID}))?;
                self.event(serde_json::json!({"ph": "f", "bp": "e", "id": id, "name": "command hop", "cat": "hop", "ts": at, "pid": plant, "tid": PLANT_TID}))?;
            }
        }
        Ok(())
    }
}

pub fn write_trace_json(path: &Path, d: &DispatchOutcome, script: &flight::script::TimingScript) -> std::io::Result<TimelineCounts> {
    let plant_pid = d.joined.iter().find(|j| j.role == Role::Plant as u32).map_or(0, |j| j.pid);
    let releases = &script.releases[..script.releases.len().min(super::TIMELINE_RELEASES)];
    let last_frame = releases.last().map_or(0, |r| r.frame);
    let states: Vec<StateSeen> = script.states.iter().take_while(|s| s.cycle <= last_frame + 1).map(StateSeen::from).collect();
    let not_kept = ((script.releases.len() - releases.len()) as u64, (script.states.len() - states.len()) as u64);
    let timeline = Timeline { releases, states: &states, tasks: d.table.tasks(), late: d.causes.as_ref().map_or(&[], |c| &c.each), pids: (std::process::id(), plant_pid) };
    timeline.write(path, not_kept)
}

/// What a trace shows: the releases, the states, the late releases' causes, and the pids of the
/// executive and the plant.
#[derive(Debug)]
pub struct Timeline<'a> {
    pub releases: &'a [ReleaseRecord],
    pub states: &'a [StateSeen],
    pub tasks: &'a [scheduling::TaskSpec],
    pub late: &'a [super::causes::LateRelease],
    pub pids: (u32, u32),
}

impl Timeline<'_> {
    /// Writes the trace to `path`; `not_kept` are the releases and states the logs could not keep.
    pub fn write(&self, path: &Path, not_kept: (u64, u64)) -> std::io::Result<TimelineCounts> {
        let first_ns = self.releases.iter().map(|r| r.release_ns).chain(self.states.iter().map(|s| s.published_ns)).filter(|&t| t > 0).min().unwrap_or(0);
        let mut t = TraceWriter { w: std::io::BufWriter::new(std::fs::File::create(path)?), first: true, first_ns, executive_pid: self.pids.0, plant_pid: self.pids.1 };
        let mut counts = TimelineCounts { releases_not_kept: not_kept.0, states_not_kept: not_kept.1, ..Default::default() };
        write!(t.w, "{{\"displayTimeUnit\":\"ns\",\"traceEvents\":[")?;
        t.names()?;
        let attitude_of_frame = t.releases(self.releases, self.tasks, &mut counts)?;
        t.states(self.states, &attitude_of_frame, &mut counts)?;
        for late in self.late {
            counts.causes += 1;
            t.event(serde_json::json!({
                "ph": "i", "s": "t", "name": format!("late: {}", late.cause), "cat": "cause", "ts": t.us(late.release_ns), "pid": t.executive_pid, "tid": DISPATCHER_TID,
                "args": {"task": late.task, "frame": late.frame, "late_us": late.late_us, "cause": late.cause, "evidence": late.evidence},
            }))?;
        }
        write!(t.w, "],\"otherData\":")?;
        serde_json::to_writer(&mut t.w, &counts).map_err(std::io::Error::other)?;
        writeln!(t.w, "}}")?;
        t.w.flush()?;
        Ok(counts)
    }
}
