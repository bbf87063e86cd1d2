//! `executive run`: the multi-process run. The plant and the disturbance generator are separate
//! processes; the executive's dispatcher thread flies the flight's task set against them over
//! iceoryx2, in lockstep virtual time or in real time, and times every release.
//!
//! Threads of the executive: main (orchestration: start, supervise, stop, report), the
//! supervisor (child processes and dead nodes, outside the real-time path) and the dispatcher
//! (the cycle; pinned and SCHED_FIFO in real time, see [`dispatcher`]).

pub mod causes;
pub mod clocks;
pub mod dispatcher;
pub mod faults;
pub mod flags;
pub mod io;
pub mod participants;
pub mod record;
pub mod recorder;
pub mod report;
pub mod sampler;
pub mod script;
pub mod sinks;
pub mod spec;
pub mod stop;
pub mod tail;
pub mod telemetry_children;
pub mod timeline;

use crate::plan::Plan;
use bus::msg::{Role, RunEventMsg, event};
use bus::port::send;
use bus::{Bus, RunId, TELEMETRY_ROLE, Topic};
use dispatcher::{DispatchJob, DispatchOutcome, dispatcher_main};
use flags::RunFlags;
use flight::tasks::Customisation;
use participants::{ChildParticipant, Losses};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use stop::Stop;

/// How time is kept.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Virtual time: the executive releases the participants tick by tick.
    Lockstep,
    /// CLOCK_MONOTONIC: every process keeps the same absolute 1 kHz clock.
    Realtime,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Self::Lockstep => "lockstep",
            Self::Realtime => "realtime",
        }
    }
}

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub mode: Mode,
    /// Run name (service prefix); a fresh one when absent.
    pub run: Option<String>,
    /// Do not start the participants: wait for ones started by hand (`plant --run NAME`).
    pub attach: bool,
    /// Print a progress line to stderr every few seconds of a long run.
    pub progress: bool,
    /// Start the Zenoh bridge (and the recorder) beside the run.
    pub telemetry: Option<telemetry_children::TelemetryOptions>,
    /// Faults to inject (`--fault`), on the plan's cycles.
    pub faults: Vec<faults::Fault>,
    /// Where the flight recorder writes the cycle's record (`--out`'s `record/`; `None`: none).
    pub record_dir: Option<std::path::PathBuf>,
}

/// The most releases of its timing script a run's `trace.json` shows (50 s of the default
/// schedule, a file of about 43 MB that Perfetto's UI opens); later ones are counted, not shown.
pub const TIMELINE_RELEASES: usize = 60_000;

/// A run that could not start or finish cleanly for reasons other than a lost participant.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct RunError(pub String);

/// The result of a run, for the report.
#[derive(Debug)]
pub struct RunOutcome {
    pub run: RunId,
    pub mode: Mode,
    pub dispatch: DispatchOutcome,
    pub losses: Losses,
    /// How each started participant ended.
    pub exits: Vec<(Role, String)>,
    /// The telemetry processes, still running until the `stopped` event (see
    /// [`RunOutcome::finish_telemetry`]).
    pub telemetry: Option<telemetry_children::Telemetry>,
    /// Lockstep: the raw round trip between two processes, measured once the participants have
    /// gone, so the tick can be stated as a multiple of it (or why it could not be measured).
    pub round_trip: Option<Result<crate::round_trip::RoundTrip, String>>,
}

impl RunOutcome {
    /// What the run gave its telemetry, per topic, where the executive knows it exactly: what it
    /// published itself, and the plant's states up to the newest it saw (the plant may have
    /// published a few more before it stopped; those are not counted).
    fn produced(&self) -> [(&'static str, u64); 10] {
        let d = &self.dispatch;
        let states = d.stats.newest_cycle.map_or(0, |c| c + 1);
        let releases = d.timing.tasks.iter().map(|t| t.releases).sum();
        [
            ("plant/pose", states),
            ("plant/twist", states),
            ("sensors/imu", if d.sensors { states } else { 0 }),
            ("estimate/pose", d.estimates_sent),
            ("estimate/twist", d.estimates_sent),
            ("reference/pose", d.stats.position_outputs),
            ("control/attitude_setpoint", d.stats.position_outputs),
            ("control/rotor_command", d.stats.commands),
            ("timing/task", releases),
            ("timing/summary", d.timing_summaries),
        ]
    }

    /// Publishes the `stopped` event with the final report, then waits for the telemetry
    /// processes to pass it on and end; returns their counts. A bridge started by hand (no
    /// `--telemetry`) is waited for too, for at most two seconds, so it sees the event.
    pub fn finish_telemetry(&mut self, report_json: &str) -> Option<telemetry_children::TelemetryCounts> {
        // The publisher must outlive the hand-over: a sample goes with its publisher.
        let _publisher = publish_stopped(self, report_json);
        // The bridge flushes for up to 5 s before it reports (see its `flush`).
        let mut counts = self.telemetry.take().map(|t| t.finish(Duration::from_secs(8)));
        if let Some(c) = &mut counts {
            c.account(&self.produced());
        }
        if counts.is_none() {
            let deadline = Instant::now() + Duration::from_secs(2);
            while Instant::now() < deadline && !Bus::live_nodes(&self.run, TELEMETRY_ROLE).is_empty() {
                std::thread::sleep(Duration::from_millis(20));
            }
        }
        counts
    }
}

/// Publishes the run's last event, `stopped`, carrying the final report (JSON): the telemetry
/// bridge forwards it and then ends. Returns the node and publisher, to keep while the event is
/// being read.
fn publish_stopped(outcome: &RunOutcome, report_json: &str) -> Option<(Bus, bus::port::Pub<RunEventMsg>)> {
    let bus = Bus::new(&outcome.run, "executive-report").ok()?;
    let events = bus.publisher::<RunEventMsg>(Topic::RunEvent).ok()?;
    send(&events, RunEventMsg::new(outcome.dispatch.events_sent, event::STOPPED, None, report_json));
    Some((bus, events))
}

/// The first CPU of the machine that is not `cpu`: where threads that read `/proc` (the
/// supervisor, the cause sampler) keep off the dispatcher's.
fn cpu_other_than(cpu: usize) -> Option<usize> {
    (0..realtime::setup::online_cpus()).find(|&c| c != cpu)
}

/// The run's name, refused while another run of that name lives. Two runs must never share a
/// name: refused too while a node of another run of this name lives (a participant left over,
/// frozen, or another executive's); those that may rightly wait for this run are let be: a bridge
/// started by hand, and with `--attach` the participants.
fn claim_name(opts: &RunOptions) -> Result<RunId, RunError> {
    let run = match &opts.run {
        Some(name) => RunId::new(name).map_err(|e| RunError(e.to_string()))?,
        None => RunId::unique(),
    };
    if let Some(pid) = Bus::live_nodes(&run, "executive").first() {
        return Err(RunError(format!("run `{run}` is already in progress (executive pid {pid}): choose another --run name")));
    }
    let may_wait = |role: &str| role == TELEMETRY_ROLE || (opts.attach && Role::named(role).is_some());
    if let Some((role, pid)) = Bus::live_nodes_of_run(&run).into_iter().find(|(role, _)| !may_wait(role)) {
        return Err(RunError(format!("run `{run}` still has a live `{role}` node (pid {pid}): choose another --run name, or stop it")));
    }
    Ok(run)
}

/// The supervisor thread: the children and the node list, off the dispatcher's CPU (its /proc
/// and iceoryx2 reads run in the kernel, where the dispatcher waits for them: the cause sampler
/// named it).
fn start_supervisor(plan: &Plan, mode: Mode, run: &RunId, children: Vec<ChildParticipant>, flags: &Arc<RunFlags>) -> Result<JoinHandle<(Vec<ChildParticipant>, Losses)>, RunError> {
    let (run, flags) = (run.clone(), flags.clone());
    let away_from_dispatcher = plan.realtime.dispatcher.cpu.filter(|_| mode == Mode::Realtime).and_then(cpu_other_than);
    std::thread::Builder::new()
        .name("supervisor".into())
        .spawn(move || {
            if let Some(c) = away_from_dispatcher {
                let _ = realtime::setup::pin_to_cpu(c);
            }
            participants::supervise(run, children, flags)
        })
        .map_err(|e| RunError(format!("cannot start the supervisor: {e}")))
}

/// Waits for the dispatcher, a progress line every 5 s of a long run.
fn await_dispatcher(dispatcher: JoinHandle<Result<DispatchOutcome, String>>, plan: &Plan, flags: &RunFlags, progress: bool) -> Result<DispatchOutcome, String> {
    let mut next_report = Instant::now() + Duration::from_secs(5);
    while !dispatcher.is_finished() {
        std::thread::sleep(Duration::from_millis(50));
        if progress && Instant::now() >= next_report {
            let frame = flags.frame.load(std::sync::atomic::Ordering::Relaxed);
            realtime::diag!("executive: {:.1} of {:.1} s flown", frame as f64 * plan.tick_s(), plan.duration_s());
            next_report += Duration::from_secs(5);
        }
    }
    dispatcher.join().unwrap_or_else(|_| Err("the dispatcher panicked".into()))
}

/// After the dispatcher: the supervisor stopped, the children stopped (a lost one killed at
/// once), what dead nodes left removed; returns the children's exits and the losses.
fn wind_down(run: &RunId, supervisor: JoinHandle<(Vec<ChildParticipant>, Losses)>, flags: &RunFlags, dispatched: &Result<DispatchOutcome, String>) -> (Vec<(Role, String)>, Losses) {
    flags.over.store(true, std::sync::atomic::Ordering::SeqCst);
    let (mut children, mut losses) = supervisor.join().unwrap_or_default();
    let mut lost: Vec<Role> = match dispatched.as_ref().ok().and_then(|d| d.stop) {
        Some(Stop::ParticipantLost { participant, .. }) => vec![participant],
        _ => Vec::new(),
    };
    if dispatched.as_ref().is_ok_and(|d| d.disturbance_lost.is_some()) {
        lost.push(Role::Disturbance);
    }
    participants::stop(&mut children, Duration::from_secs(2), &lost);
    if let Ok(bus) = Bus::new(run, "cleanup") {
        losses.cleaned.extend(bus.clean_up_dead_nodes());
    }
    let exits = children.iter().map(|c| (c.role, c.status.as_ref().map_or_else(|| "unknown".to_owned(), participants::describe))).collect();
    (exits, losses)
}

/// Runs `plan`, with `custom`'s changes to the flight, across processes.
pub fn run(plan: &Plan, custom: Arc<dyn Customisation>, opts: &RunOptions) -> Result<RunOutcome, RunError> {
    let run = claim_name(opts)?;
    let flags = RunFlags::new(realtime::signals::stop_on_signals().map_err(RunError)?);
    let telemetry = match &opts.telemetry {
        Some(t) => Some(telemetry_children::Telemetry::start(&participants::binary_dir().map_err(RunError)?, run.as_str(), t).map_err(RunError)?),
        None => None,
    };
    let recorder = opts.record_dir.as_deref().map(|dir| recorder::start(&run, dir)).transpose().map_err(RunError)?;
    let children = if opts.attach { Vec::new() } else { participants::spawn(&run, &participants::binary_dir().map_err(RunError)?, plan.lockstep.join_timeout).map_err(RunError)? };
    let supervisor = start_supervisor(plan, opts.mode, &run, children, &flags)?;
    let job = DispatchJob {
        plan: plan.clone(),
        custom,
        run: run.clone(),
        mode: opts.mode,
        flags: flags.clone(),
        faults: opts.faults.clone(),
        bridge_pid: telemetry.as_ref().map_or(0, telemetry_children::Telemetry::bridge_pid),
        record: opts.record_dir.is_some(),
    };
    let dispatcher = std::thread::Builder::new()
        .name("dispatcher".into())
        .stack_size(8 << 20)
        .spawn(move || dispatcher_main(job))
        .map_err(|e| RunError(format!("cannot start the dispatcher: {e}")))?;
    let dispatched = await_dispatcher(dispatcher, plan, &flags, opts.progress);
    let (exits, losses) = wind_down(&run, supervisor, &flags, &dispatched);
    let recorded = recorder.map(recorder::finish);
    let mut dispatch = dispatched.map_err(RunError)?;
    if let (Some(script), Some(recorded)) = (&mut dispatch.script, recorded) {
        let recorded = recorded.map_err(RunError)?;
        dispatch.record_batches_lost = Some(recorded.batches_lost);
        dispatch.record_span = recorder::into_script(script, recorded);
    }
    let round_trip = (opts.mode == Mode::Lockstep).then(crate::round_trip::measure);
    if let Some(Err(e)) = &round_trip {
        realtime::diag!("executive: warning: the round trip to compare the tick with was not measured: {e}");
    }
    Ok(RunOutcome { run, mode: opts.mode, dispatch, losses, exits, telemetry, round_trip })
}
