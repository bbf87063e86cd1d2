//! `executive run`: the multi-process run. The plant and the disturbance generator are separate
//! processes; the executive's dispatcher thread runs the static schedule against them over
//! iceoryx2, in lockstep virtual time or in real time, and times every release.
//!
//! Threads of the executive: main (orchestration: start, supervise, stop, report), the
//! supervisor (child processes and dead nodes, outside the real-time path) and the dispatcher
//! (the cycle; pinned and SCHED_FIFO in real time).

pub mod clocks;
pub mod faults;
pub mod flags;
pub mod inbox;
pub mod participants;
pub mod report;
pub mod causes;
pub mod sampler;
pub mod stop;
pub mod tasks;
pub mod telemetry_children;
pub mod timeline;

use crate::scheduling::cycle_alloc::{CycleAllocations, CycleGuard, cycle_allocations};
use crate::scheduling::dispatch::{Clock, DispatchSummary, TimingSink, dispatch};
use crate::failsafe::{Cause, Failsafe};
use crate::telemetry_out::TimingPublisher;
use crate::flight::FlightSink;
use crate::config::ReleaseKind;
use crate::plan::Plan;
use crate::sinks::{FlightMetrics, Trace, TrajectoryDigest};
use crate::scheduling::timing::TimingStats;
use bus::msg::{ControlMsg, JoinMsg, Role, RunEventMsg, RunSpecMsg, event, mode};
use bus::port::send;
use realtime::setup::{self, Grant};
use realtime::time::now_ns;
use bus::wait::Backoff;
use bus::{Bus, RunId, TELEMETRY_ROLE, Topic};
use clocks::{LockstepClock, RealtimeClock, SensorClock};
use inbox::StateInbox;
use flags::RunFlags;
use participants::Losses;
use stop::Stop;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use tasks::{ExecutiveTasks, MonitorStats, StateSeen, TaskFeeds, TaskPorts, Watch};
use crate::scheduling::bounded_log::BoundedLog;
use crate::scheduling::dispatch::ReleaseRecord;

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
    /// Keep every release and every state (up to [`TIMELINE_RELEASES`]) for `trace.json`.
    pub timeline: bool,
}

/// The most releases a run keeps for its trace (about 8 minutes of the default schedule, 38 MB);
/// states the same in proportion. Later ones are counted, not kept.
pub const TIMELINE_RELEASES: usize = 600_000;

/// A run that could not start or finish cleanly for reasons other than a lost participant.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct RunError(pub String);

type Sinks = (TrajectoryDigest, (FlightMetrics, Trace));

/// Everything the dispatcher thread hands back.
#[derive(Debug)]
pub struct DispatchOutcome {
    pub digest: TrajectoryDigest,
    pub metrics: FlightMetrics,
    pub trace: Trace,
    pub monitor: MonitorStats,
    pub timing: TimingStats,
    pub summary: DispatchSummary,
    pub stop: Option<Stop>,
    pub joined: Vec<JoinMsg>,
    pub grants: Vec<Grant>,
    /// The dispatcher's scheduling policy and priority after set-up, and its CPU.
    pub policy: (&'static str, i32),
    pub cpu: Option<usize>,
    pub mlocked: bool,
    pub wall_ns: u64,
    /// Real time: the CLOCK_MONOTONIC instant of cycle 0 (ns).
    pub epoch_ns: Option<u64>,
    /// System time minus CLOCK_MONOTONIC at the start (ns).
    pub system_minus_monotonic_ns: i64,
    /// Sensor release: what finding the states cost.
    pub sensor: Option<SensorRelease>,
    /// Lockstep: wall time spent waiting for the plant's states and the disturbance draws (ns).
    pub lockstep_waits: Option<(u64, u64)>,
    pub cycle_allocations: Option<CycleAllocations>,
    /// Run events published so far (their sequence numbers are 0..this).
    pub events_sent: u64,
    /// Telemetry records that could not be sent, and the timing summaries published.
    pub telemetry_send_failures: u64,
    pub timing_summaries: u64,
    /// The failsafe at the end of the run, and the faults injected.
    pub failsafe: Failsafe,
    pub faults: Vec<faults::Fault>,
    /// Every release and every state the monitor saw, when the run keeps its timeline.
    pub releases_log: BoundedLog<ReleaseRecord>,
    pub states_log: BoundedLog<StateSeen>,
    /// Real time, pinned: the late releases' likeliest causes.
    pub causes: Option<causes::Causes>,
}

/// What the sensor-triggered release cost: time spent spinning for the states (ns), and frames
/// whose state did not come within its window.
#[derive(Debug, Clone, Copy)]
pub struct SensorRelease {
    pub spun_ns: u64,
    pub missed: u64,
}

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
}

impl RunOutcome {
    /// What the run gave its telemetry, per topic, where the executive knows it exactly: what it
    /// published itself, and the plant's states up to the newest it saw (the plant may have
    /// published a few more before it stopped; those are not counted).
    fn produced(&self) -> [(&'static str, u64); 7] {
        let d = &self.dispatch;
        let states = d.monitor.newest_cycle.map_or(0, |c| c + 1);
        let releases = d.timing.tasks.iter().map(|t| t.releases).sum();
        [
            ("plant/pose", states),
            ("plant/twist", states),
            ("reference/pose", d.monitor.position_outputs),
            ("control/attitude_setpoint", d.monitor.position_outputs),
            ("control/rotor_command", d.monitor.commands),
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

fn run_spec(plan: &Plan, mode: Mode) -> RunSpecMsg {
    let a = &plan.airframe;
    let r = &plan.config.realtime;
    RunSpecMsg {
        mode: match mode {
            Mode::Lockstep => mode::LOCKSTEP,
            Mode::Realtime => mode::REALTIME,
        },
        disturbance_enabled: u32::from(plan.disturbance.enabled),
        tick_ns: u64::from(plan.config.schedule.attitude_period_us) * 1000,
        ticks: plan.scenario.ticks,
        integration_step_s: plan.integration_step_s,
        airframe: bus::msg::AirframeMsg {
            mass: a.mass,
            gravity: a.gravity,
            arm_length: a.arm_length,
            thrust_coeff: a.thrust_coeff,
            drag_coeff: a.drag_coeff,
            inertia: a.inertia.into(),
            motor_time_constant: a.motor_time_constant,
            rotor_speed_min: a.rotor_speed_min,
            rotor_speed_max: a.rotor_speed_max,
        },
        start_position: plan.scenario.start.into(),
        disturbance_amplitude: plan.disturbance.amplitude,
        disturbance_seed: plan.disturbance.seed,
        disturbance_hold_ticks: plan.disturbance.hold_ticks,
        participant_priority: r.participant_priority,
        participant_cpu: r.participant_cpu,
        lock_memory: u32::from(r.lock_memory),
        executive_silence_ms: plan.config.failsafe.executive_silence_ms,
        command_timeout_ticks: (plan.config.failsafe.command_timeout_ms * 1000).div_ceil(plan.config.schedule.attitude_period_us),
        _pad: 0,
        actuation_delay_s: plan.actuation_delay_s,
        spin_ns: u64::from(r.participant_spin_us) * 1000,
    }
}

/// Publishes the spec until both participants have announced themselves.
fn await_participants(
    bus: &Bus,
    spec: RunSpecMsg,
    flags: &RunFlags,
    timeout: Duration,
) -> Result<Vec<JoinMsg>, String> {
    let spec_out = bus.publisher::<RunSpecMsg>(Topic::RunSpec).map_err(|e| e.to_string())?;
    let joins = bus.subscriber::<JoinMsg>(Topic::Join).map_err(|e| e.to_string())?;
    let mut joined: Vec<JoinMsg> = Vec::new();
    let mut backoff = Backoff::new(timeout);
    let mut next_spec = 0;
    loop {
        if now_ns() >= next_spec {
            send(&spec_out, spec);
            next_spec = now_ns() + 10_000_000;
        }
        while let Ok(Some(j)) = joins.receive() {
            if !joined.iter().any(|k| k.role == j.role) {
                joined.push(*j);
            }
        }
        if joined.len() == 2 {
            return Ok(joined);
        }
        if let Err(Stop::ParticipantLost { participant, .. }) = flags.check(0) {
            return Err(format!("the {participant} ended before joining the run"));
        }
        if flags.disturbance_lost().is_some() {
            return Err("the disturbance ended before joining the run".into());
        }
        if flags.signal.load(std::sync::atomic::Ordering::Relaxed) {
            return Err("interrupted while waiting for the participants".into());
        }
        if !backoff.pause() {
            let missing: Vec<&str> = [Role::Plant, Role::Disturbance]
                .iter()
                .filter(|r| !joined.iter().any(|j| j.role == **r as u32))
                .map(|r| r.name())
                .collect();
            return Err(format!("{} did not join run `{}` within {timeout:?}", missing.join(" and "), bus.run()));
        }
    }
}

/// What the dispatcher thread (and `executive baseline`, which stands in for it) asks of the
/// kernel.
pub fn dispatcher_request(plan: &Plan) -> setup::RtRequest {
    let r = &plan.config.realtime;
    setup::RtRequest {
        cpu: usize::try_from(r.cpu).ok(),
        fifo: u8::try_from(r.priority).ok().filter(|&p| p > 0),
        lock_memory: r.lock_memory,
        timer_slack_ns: Some(1),
        cpu_dma_latency: r.cpu_dma_latency,
    }
}

/// The first CPU of the machine that is not `cpu`: where threads that read `/proc` (the
/// supervisor, the cause sampler) keep off the dispatcher's.
fn cpu_other_than(cpu: usize) -> Option<usize> {
    (0..realtime::setup::online_cpus()).find(|&c| c != cpu)
}

fn dispatcher_main(plan: Plan, run: RunId, mode: Mode, flags: Arc<RunFlags>, fault_list: Vec<faults::Fault>, bridge_pid: u32, timeline: bool) -> Result<DispatchOutcome, String> {
    let bus = Bus::new(&run, "executive").map_err(|e| e.to_string())?;
    let err = |e: bus::BusError| e.to_string();
    let control = bus.publisher::<ControlMsg>(Topic::Control).map_err(err)?;
    let states = StateInbox::new(bus.subscriber(Topic::PlantState).map_err(err)?);
    let ports = TaskPorts {
        states: states.clone(),
        setpoint_out: bus.publisher(Topic::AttitudeSetpoint).map_err(err)?,
        reference_out: bus.publisher(Topic::Reference).map_err(err)?,
        setpoint_in: bus.subscriber(Topic::AttitudeSetpoint).map_err(err)?,
        command_out: bus.publisher(Topic::RotorCommand).map_err(err)?,
        monitor_disturbance: bus.subscriber(Topic::Disturbance).map_err(err)?,
    };
    let clock_disturbances = bus.subscriber(Topic::Disturbance).map_err(err)?;
    let wake = bus.notifier(Topic::DisturbanceWake).map_err(err)?;
    let join_timeout = Duration::from_millis(u64::from(plan.config.lockstep.join_timeout_ms));
    let events = bus.publisher::<RunEventMsg>(Topic::RunEvent).map_err(err)?;
    let mut publisher = TimingPublisher::new(
        bus.publisher(Topic::TaskTiming).map_err(err)?,
        bus.publisher(Topic::TimingSummary).map_err(err)?,
        plan.schedule.tasks().len(),
    );
    let joined = await_participants(&bus, run_spec(&plan, mode), &flags, join_timeout).inspect_err(|_| stop_participants(&control, [0; 2]))?;
    let pid_of = |role: Role| joined.iter().find(|j| j.role == role as u32).map_or(0, |j| j.pid);
    let admitted = [pid_of(Role::Plant), pid_of(Role::Disturbance)];
    ports.connect();
    bus::port::connect(&clock_disturbances);
    bus::port::connect(&control);
    let mut event_seq = 0;
    let mut event = |kind, role, text: &str| {
        send(&events, RunEventMsg::new(event_seq, kind, role, text));
        event_seq += 1;
    };
    for j in &joined {
        let role = Role::from_u32(j.role);
        event(event::JOINED, role, &format!("{} joined: pid {}", role.map_or("?", Role::name), j.pid));
    }
    // The offset to system time, for tools that line this run up with other machines' data.
    let system_minus_monotonic_ns = realtime::time::system_minus_monotonic_ns();
    event(event::STARTED, None, &format!("{} run `{run}` of {} s started; system time - CLOCK_MONOTONIC = {system_minus_monotonic_ns} ns", mode.name(), plan.duration_s()));
    // The first notify connects the notifier to the generator's listener (which allocates):
    // do it now, outside the cycle.
    let _ = wake.notify();

    let rt = if mode == Mode::Realtime { setup::apply(&dispatcher_request(&plan)) } else { setup::RtSetup::default() };
    let (cpu, mlocked) = (rt.pinned_cpu(), rt.memory_locked());
    let policy = setup::current_policy();

    let ticks = plan.scenario.ticks;
    let sinks: Sinks = (TrajectoryDigest::default(), (FlightMetrics::new(&plan), Trace::for_plan(&plan)));
    let r = &plan.config.realtime;
    let watch = match mode {
        Mode::Realtime => Watch {
            plant_silence_ns: u64::from(r.plant_silence_ms) * 1_000_000,
            disturbance_silence_ns: u64::from(plan.config.failsafe.disturbance_silence_periods)
                * plan.disturbance.hold_ticks as u64
                * u64::from(plan.config.schedule.attitude_period_us)
                * 1000,
            wall_clock: true,
            disturbance_pid: 0,
        },
        Mode::Lockstep => Watch::default(),
    };
    let [plant_pid, disturbance_pid] = admitted;
    let watch = Watch { disturbance_pid, ..watch };
    let targets = faults::FaultTargets { plant: plant_pid, disturbance: disturbance_pid, bridge: bridge_pid };
    let feeds = TaskFeeds::default();
    let (misses, disturbance_loss, last_command) = (feeds.misses.clone(), feeds.disturbance_loss.clone(), feeds.last_command.clone());
    let mut tasks = ExecutiveTasks::new(&plan, ports, sinks, flags.clone(), watch, faults::Faults::new(fault_list.clone(), targets), feeds);
    let expected_releases: u64 = plan.schedule.tasks().iter().map(|t| ticks * u64::from(plan.schedule.minor_us()) / u64::from(t.period_us)).sum();
    let kept = if timeline { (expected_releases as usize).min(TIMELINE_RELEASES) } else { 0 };
    let mut releases_log = BoundedLog::with_capacity(kept);
    let late_threshold_ns = Some(u64::from(plan.config.realtime.late_threshold_us) * 1000).filter(|&t| t > 0);
    let mut late_log = causes::LateLog { log: BoundedLog::with_capacity(if mode == Mode::Realtime { 20_000 } else { 0 }), threshold_ns: late_threshold_ns };
    tasks.keep_states(if timeline { (ticks as usize + 1).min(TIMELINE_RELEASES) } else { 0 });
    let mut timing = TimingStats::new(plan.schedule.tasks().len());
    let mut releases = vec![0u64; plan.schedule.tasks().len()];
    let started = now_ns();
    let allocations_before = cycle_allocations();

    let (mut epoch, mut sensor, mut lockstep_waits, mut causes) = (None, None, None, None);
    let (summary, stop) = match mode {
        Mode::Lockstep => {
            let mut clock = LockstepClock {
                control,
                wake_disturbance: wake,
                states,
                disturbances: clock_disturbances,
                hold_ticks: u64::from(plan.disturbance.hold_ticks),
                timeout: Duration::from_millis(u64::from(plan.config.lockstep.hand_off_timeout_ms)),
                flags: flags.clone(),
                disturbance_loss,
                last_command,
                admitted,
                plant_wait_ns: 0,
                disturbance_wait_ns: 0,
            };
            let outcome = run_cycle(&plan, &mut clock, &mut tasks, &mut (&mut timing, (&mut publisher, (misses, &mut releases_log))), &mut releases, ticks);
            tasks.end_faults();
            stop_participants(&clock.control, admitted);
            lockstep_waits = Some((clock.plant_wait_ns, clock.disturbance_wait_ns));
            outcome
        }
        Mode::Realtime => {
            // Cycle 0 a little ahead, so every participant is asleep on it before it comes.
            let epoch_ns = now_ns() + 50_000_000;
            send(&control, ControlMsg::start(epoch_ns).admitting(admitted));
            epoch = Some(epoch_ns);
            let minor_ns = u64::from(plan.schedule.minor_us()) * 1000;
            // The cause sampler, beside the cycle, where the dispatcher is pinned to one CPU.
            let stop_sampling = Arc::new(AtomicBool::new(false));
            let sampling = cpu.filter(|_| r.cause_sampler).and_then(|cpu| {
                let stop = stop_sampling.clone();
                let mut watched = vec![sampler::Watched { name: "dispatcher", pid: std::process::id(), tid: realtime::setup::thread_id() }];
                // The plant steps on its main thread; its state releases each frame.
                watched.extend((plant_pid != 0).then_some(sampler::Watched { name: "plant", pid: plant_pid, tid: plant_pid }));
                // SCHED_OTHER (it would inherit the dispatcher's FIFO), and never on the
                // dispatcher's CPU: its reads of /proc run in the kernel, where even a real-time
                // thread waits for them.
                let elsewhere = cpu_other_than(cpu);
                std::thread::Builder::new()
                    .name("sampler".into())
                    .spawn(move || {
                        let _ = realtime::setup::set_normal();
                        if let Some(c) = elsewhere {
                            let _ = realtime::setup::pin_to_cpu(c);
                        }
                        sampler::sample(watched, stop)
                    })
                    .ok()
            });
            let timing_sinks = &mut (&mut timing, (&mut publisher, (misses, (&mut releases_log, &mut late_log))));
            let outcome = match plan.config.schedule.release {
                ReleaseKind::Time => {
                    let mut clock = RealtimeClock {
                        epoch_ns,
                        minor_ns,
                        offset_ns: u64::from(r.release_offset_us) * 1000,
                        spin_ns: u64::from(r.spin_us) * 1000,
                        flags: flags.clone(),
                    };
                    run_cycle(&plan, &mut clock, &mut tasks, timing_sinks, &mut releases, ticks)
                }
                ReleaseKind::Sensor => {
                    let mut clock = SensorClock {
                        states,
                        epoch_ns,
                        minor_ns,
                        margin_ns: u64::from(r.sensor_margin_us) * 1000,
                        window_ns: u64::from(r.sensor_window_us) * 1000,
                        flags: flags.clone(),
                        spun_ns: 0,
                        missed: 0,
                    };
                    let outcome = run_cycle(&plan, &mut clock, &mut tasks, timing_sinks, &mut releases, ticks);
                    sensor = Some(SensorRelease { spun_ns: clock.spun_ns, missed: clock.missed });
                    outcome
                }
            };
            tasks.end_faults();
            stop_participants(&control, admitted);
            stop_sampling.store(true, Ordering::Relaxed);
            if let Some(sampled) = sampling.and_then(|s| s.join().ok()) {
                let names: Vec<&'static str> = plan.schedule.tasks().iter().map(|t| t.name).collect();
                let release = causes::Release {
                    sensor_ticks: (plan.config.schedule.release == ReleaseKind::Sensor).then_some((epoch_ns, minor_ns)),
                    stall: if crate::doctor::is_virtual_machine() { "host stall" } else { "CPU stall" },
                };
                causes = Some(causes::attribute(late_log.log.entries(), &names, &sampled, release, late_threshold_ns));
            }
            outcome
        }
    };
    let wall_ns = now_ns() - started;
    if let Some(Stop::ParticipantLost { participant, reason, cycle }) = stop {
        event(event::LOST, Role::named(participant), &format!("the {participant} was lost at cycle {cycle}: {reason}"));
        tasks.failsafe.raise(Cause::ParticipantLost, cycle);
    }
    if let Some((cycle, reason)) = tasks.stats.disturbance_lost {
        event(event::LOST, Some(Role::Disturbance), &format!("the disturbance was lost at cycle {cycle}: {reason}; flying on without it, coming down"));
    }
    for f in &fault_list {
        event(event::FAULT, None, &format!("fault {} injected over cycles {}..{}", f.kind.name(), f.from_cycle, f.until_cycle));
    }
    if let Some(trip) = tasks.failsafe.trip() {
        let ended_in = tasks.failsafe.worst_action().map_or("?", |a| a.name());
        event(event::FAILSAFE, None, &format!("failsafe: {} at cycle {}: {}, ended in {ended_in}", trip.cause.name(), trip.cycle, trip.action.name()));
    }
    let cycle_allocations = match (allocations_before, cycle_allocations()) {
        (Some(before), Some(after)) => Some(after.since(before)),
        _ => None,
    };
    let events_sent = event_seq;
    let failsafe = tasks.failsafe.clone();
    let ((digest, (metrics, trace)), monitor, states_log) = tasks.into_sink();
    Ok(DispatchOutcome {
        digest,
        metrics,
        trace,
        monitor,
        timing,
        summary,
        stop,
        joined,
        grants: rt.grants,
        policy,
        cpu,
        mlocked,
        wall_ns,
        epoch_ns: epoch,
        system_minus_monotonic_ns,
        sensor,
        lockstep_waits,
        cycle_allocations,
        events_sent,
        telemetry_send_failures: publisher.send_failures,
        timing_summaries: publisher.summaries_sent(),
        failsafe,
        faults: fault_list,
        releases_log,
        states_log,
        causes,
    })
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

/// The cycle proper: every frame, then the final release that delivers the last state. Counted
/// by the allocation guard from the first release to the last.
fn run_cycle<S: FlightSink>(
    plan: &Plan,
    clock: &mut impl Clock<Stop = Stop>,
    tasks: &mut ExecutiveTasks<S>,
    timing: &mut impl TimingSink,
    releases: &mut [u64],
    ticks: u64,
) -> (DispatchSummary, Option<Stop>) {
    let _counting = CycleGuard::enter();
    let policy = plan.config.realtime.overrun_policy;
    let (summary, stop) = dispatch(&plan.schedule, ticks, policy, clock, tasks, timing, releases);
    if stop.is_some() {
        return (summary, stop);
    }
    let last = clock.release(ticks).and_then(|_| tasks.monitor(ticks));
    (summary, last.err())
}

fn stop_participants(control: &bus::port::Pub<ControlMsg>, admitted: [u32; 2]) {
    for _ in 0..3 {
        send(control, ControlMsg::stop().admitting(admitted));
    }
}

/// Runs `plan` across processes.
pub fn run(plan: &Plan, opts: &RunOptions) -> Result<RunOutcome, RunError> {
    let run = match &opts.run {
        Some(name) => RunId::new(name).map_err(|e| RunError(e.to_string()))?,
        None => RunId::unique(),
    };
    if let Some(pid) = Bus::live_nodes(&run, "executive").first() {
        return Err(RunError(format!("run `{run}` is already in progress (executive pid {pid}): choose another --run name")));
    }
    // Two runs must never share a name: refuse while a node of another run of this name lives
    // (a participant left over, frozen, or another executive's). Those that may rightly wait for
    // this run are let be: a bridge started by hand, and with --attach the participants.
    let may_wait = |role: &str| role == TELEMETRY_ROLE || (opts.attach && Role::named(role).is_some());
    if let Some((role, pid)) = Bus::live_nodes_of_run(&run).into_iter().find(|(role, _)| !may_wait(role)) {
        return Err(RunError(format!("run `{run}` still has a live `{role}` node (pid {pid}): choose another --run name, or stop it")));
    }
    let flags = RunFlags::new(realtime::signals::stop_on_signals().map_err(RunError)?);
    let join_timeout = Duration::from_millis(u64::from(plan.config.lockstep.join_timeout_ms));
    let telemetry = match &opts.telemetry {
        Some(t) => {
            let dir = participants::binary_dir().map_err(RunError)?;
            Some(telemetry_children::Telemetry::start(&dir, run.as_str(), t).map_err(RunError)?)
        }
        None => None,
    };
    let children = if opts.attach {
        Vec::new()
    } else {
        let dir = participants::binary_dir().map_err(RunError)?;
        participants::spawn(&run, &dir, join_timeout).map_err(RunError)?
    };
    let supervisor = {
        let (run, flags) = (run.clone(), flags.clone());
        let dispatcher_cpu = usize::try_from(plan.config.realtime.cpu).ok().filter(|_| opts.mode == Mode::Realtime);
        let away_from_dispatcher = dispatcher_cpu.and_then(cpu_other_than);
        std::thread::Builder::new()
            .name("supervisor".into())
            .spawn(move || {
                // Off the dispatcher's CPU: its /proc and iceoryx2 reads run in the kernel,
                // where the dispatcher waits for them (the cause sampler named it).
                if let Some(c) = away_from_dispatcher {
                    let _ = realtime::setup::pin_to_cpu(c);
                }
                participants::supervise(run, children, flags)
            })
            .map_err(|e| RunError(format!("cannot start the supervisor: {e}")))?
    };
    let bridge_pid = telemetry.as_ref().map_or(0, telemetry_children::Telemetry::bridge_pid);
    let dispatcher = {
        let (plan, run, flags, mode, fault_list, timeline) = (plan.clone(), run.clone(), flags.clone(), opts.mode, opts.faults.clone(), opts.timeline);
        std::thread::Builder::new()
            .name("dispatcher".into())
            .stack_size(8 << 20)
            .spawn(move || dispatcher_main(plan, run, mode, flags, fault_list, bridge_pid, timeline))
            .map_err(|e| RunError(format!("cannot start the dispatcher: {e}")))?
    };
    let (tick_s, ticks) = (plan.tick_s, plan.scenario.ticks);
    let mut next_report = std::time::Instant::now() + Duration::from_secs(5);
    while !dispatcher.is_finished() {
        std::thread::sleep(Duration::from_millis(50));
        if opts.progress && std::time::Instant::now() >= next_report {
            let frame = flags.frame.load(std::sync::atomic::Ordering::Relaxed);
            realtime::diag!("executive: {:.1} of {:.1} s flown", frame as f64 * tick_s, ticks as f64 * tick_s);
            next_report += Duration::from_secs(5);
        }
    }
    let dispatched = dispatcher.join().unwrap_or_else(|_| Err("the dispatcher panicked".into()));
    flags.over.store(true, std::sync::atomic::Ordering::SeqCst);
    let (mut children, mut losses) = supervisor.join().unwrap_or_default();
    let mut lost: Vec<Role> = match dispatched.as_ref().ok().and_then(|d| d.stop) {
        Some(Stop::ParticipantLost { participant, .. }) => Role::named(participant).into_iter().collect(),
        _ => Vec::new(),
    };
    if dispatched.as_ref().is_ok_and(|d| d.monitor.disturbance_lost.is_some()) {
        lost.push(Role::Disturbance);
    }
    participants::stop(&mut children, Duration::from_secs(2), &lost);
    if let Ok(bus) = Bus::new(&run, "cleanup") {
        losses.cleaned.extend(bus.clean_up_dead_nodes());
    }
    let exits = children
        .iter()
        .map(|c| (c.role, c.status.as_ref().map_or_else(|| "unknown".to_owned(), participants::describe)))
        .collect();
    let dispatch = dispatched.map_err(RunError)?;
    Ok(RunOutcome { run, mode: opts.mode, dispatch, losses, exits, telemetry })
}
