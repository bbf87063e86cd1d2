//! The dispatcher thread of a multi-process run: it opens the executive's ports, publishes the
//! run's spec until the participants join, sets up its real-time settings, flies the flight's
//! task set over the run's world ([`RunIo`]) on the mode's clock, and hands back everything the
//! report needs ([`DispatchOutcome`]).

use super::causes;
use super::clocks::{LockstepClock, LockstepPorts, RealtimeClock, SensorClock};
use super::faults::{self, Fault, FaultTargets, Faults};
use super::flags::RunFlags;
use super::io::{Ports, RunIo, Watch};
use super::record::{FlightRecorder, RecordedTrace, Recording, segment_frames};

/// What the monitor's samples go to in a run: the digest, the metrics, and the trace row by row
/// to the flight recorder.
type RunSinks = (TrajectoryDigest, (FlightMetrics, RecordedTrace));
use super::sampler;
use super::sinks::TimingSinks;
use super::tail::SeriesLog;
use super::spec::{await_participants, run_spec, stop_participants};
use super::stop::{LostReason, Stop};
use super::Mode;
use crate::plan::{Plan, ReleasePlan};
use crate::sim::EstimationCounts;
use crate::telemetry_out::TimingPublisher;
use bus::msg::{ControlMsg, JoinMsg, Role, RunEventMsg, event};
use bus::port::{Pub, send};
use bus::{Bus, RunId, Topic};
use flight::failsafe::Failsafe;
use flight::sinks::{FlightMetrics, TrajectoryDigest};
use flight::stats::FlightStats;
use flight::tasks::{Customisation, FlightTasks};
use realtime::setup::{self, Grant};
use realtime::time::now_ns;
use scheduling::bounded_log::BoundedLog;
use scheduling::cycle_alloc::{CycleAllocations, CycleGuard, cycle_allocations};
use scheduling::timing::TimingStats;
use scheduling::{DispatchSummary, Dispatcher, ScheduleTable};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Everything the dispatcher thread hands back.
#[derive(Debug)]
pub struct DispatchOutcome {
    pub digest: TrajectoryDigest,
    pub metrics: FlightMetrics,
    pub stats: FlightStats,
    pub estimation: Option<EstimationCounts>,
    /// The schedule flown: every task's name and timing, in task-id order.
    pub table: ScheduleTable,
    pub timing: TimingStats,
    pub summary: DispatchSummary,
    pub stop: Option<Stop>,
    /// The position law flown, and what a user's tasks found.
    pub position_law: &'static str,
    pub attitude_law: &'static str,
    pub task_figures: Vec<(&'static str, Vec<(&'static str, f64)>)>,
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
    /// Estimates sent for telemetry, and whether the plant's states carry IMU samples.
    pub estimates_sent: u64,
    pub sensors: bool,
    pub timing_summaries: u64,
    /// The failsafe at the end of the run, and the faults injected.
    pub failsafe: Failsafe,
    pub faults: Vec<Fault>,
    /// The cycle the disturbance generator was declared lost at, and how it was found.
    pub disturbance_lost: Option<(u64, LostReason)>,
    /// States dropped from the inbox before the monitor recorded them.
    pub states_unrecorded: u64,
    /// Real time, pinned: the late releases' likeliest causes.
    pub causes: Option<causes::Causes>,
    /// Real time: each task's releases in order, for the tail fit.
    pub series: SeriesLog,
    /// The run's timing script, when the run has a flight recorder: its header here, its logs
    /// from the record, once the recorder has ended.
    pub script: Option<flight::script::TimingScript>,
    /// Where the record lost batches: the checkpoint its whole span ends on (set once the
    /// record is read).
    pub record_span: Option<crate::flight_record::segment::Checkpoint>,
    pub record_batches_lost: Option<u64>,
}

/// What the sensor-triggered release cost: time spent spinning for the states (ns), and frames
/// whose state did not come within its window.
#[derive(Debug, Clone, Copy)]
pub struct SensorRelease {
    pub spun_ns: u64,
    pub missed: u64,
}

/// What the dispatcher thread is given.
pub struct DispatchJob {
    pub plan: Plan,
    pub custom: Arc<dyn Customisation>,
    pub run: RunId,
    pub mode: Mode,
    pub flags: Arc<RunFlags>,
    pub faults: Vec<Fault>,
    pub bridge_pid: u32,
    /// The run has a flight recorder (`--out`): the timing script's logs go to it.
    pub record: bool,
}

impl std::fmt::Debug for DispatchJob {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DispatchJob").field("run", &self.run).field("mode", &self.mode).finish()
    }
}

/// The run's events, numbered as they go out.
struct Events {
    publisher: Pub<RunEventMsg>,
    sent: u64,
}

impl Events {
    fn send(&mut self, kind: u32, role: Option<Role>, text: &str) {
        send(&self.publisher, RunEventMsg::new(self.sent, kind, role, text));
        self.sent += 1;
    }
}

/// The dispatcher thread's body.
pub fn dispatcher_main(job: DispatchJob) -> Result<DispatchOutcome, String> {
    let bus = Bus::new(&job.run, "executive").map_err(|e| e.to_string())?;
    let err = |e: bus::BusError| e.to_string();
    let control = bus.publisher::<ControlMsg>(Topic::Control).map_err(err)?;
    let ports = Ports::open(&bus).map_err(err)?;
    let mut events = Events { publisher: bus.publisher(Topic::RunEvent).map_err(err)?, sent: 0 };
    let recording = match job.record {
        true => {
            let (publisher, acks) = (bus.publisher(Topic::FlightRecord).map_err(err)?, bus.subscriber(Topic::FlightRecordAck).map_err(err)?);
            Some(FlightRecorder::new(publisher, acks, segment_frames(job.plan.tick_s()), job.mode == Mode::Lockstep))
        }
        false => None,
    };
    let sinks = (TrajectoryDigest::default(), (FlightMetrics::new(&job.plan.flight), RecordedTrace { recording: recording.clone() }));
    let tasks = FlightTasks::new(&job.plan.flight, job.custom.as_ref(), sinks, faults::data_faults(&job.faults), job.mode == Mode::Realtime);
    let table = tasks.table().map_err(|e| e.to_string())?;
    let publisher = TimingPublisher::new(bus.publisher(Topic::TaskTiming).map_err(err)?, bus.publisher(Topic::TimingSummary).map_err(err)?, &table.tasks().iter().map(|t| t.name).collect::<Vec<_>>());
    let joined = await_participants(&bus, run_spec(&job.plan, job.mode), &job.flags, job.plan.lockstep.join_timeout).inspect_err(|_| stop_participants(&control, [0; 2]))?;
    let pid_of = |role: Role| joined.iter().find(|j| j.role == role as u32).map_or(0, |j| j.pid);
    let admitted = [pid_of(Role::Plant), pid_of(Role::Disturbance)];
    ports.connect();
    bus::port::connect(&control);
    for j in &joined {
        let role = Role::from_u32(j.role);
        events.send(event::JOINED, role, &format!("{} joined: pid {}", role.map_or("?", Role::name), j.pid));
    }
    // The offset to system time, for tools that line this run up with other machines' data.
    let system_minus_monotonic_ns = realtime::time::system_minus_monotonic_ns();
    events.send(event::STARTED, None, &format!("{} run `{}` of {} s started; system time - CLOCK_MONOTONIC = {system_minus_monotonic_ns} ns", job.mode.name(), job.run, job.plan.duration_s()));
    let mut flying = Flying::new(&job, &bus, tasks, table, ports, publisher, admitted, control, recording)?;
    let flown = flying.fly(&job)?;
    Ok(flying.outcome(job, flown, joined, events, system_minus_monotonic_ns))
}

/// A run from its first release to its last: the task set, the world, the sinks.
struct Flying {
    tasks: FlightTasks<RunSinks>,
    table: ScheduleTable,
    io: RunIo,
    sinks: TimingSinks,
    control: Pub<ControlMsg>,
    admitted: [u32; 2],
    rt: setup::RtSetup,
    policy: (&'static str, i32),
    lockstep: Option<LockstepPorts>,
    recording: Option<Recording>,
}

/// What the cycle gave.
struct Flown {
    summary: DispatchSummary,
    stop: Option<Stop>,
    wall_ns: u64,
    epoch_ns: Option<u64>,
    sensor: Option<SensorRelease>,
    lockstep_waits: Option<(u64, u64)>,
    causes: Option<causes::Causes>,
    cycle_allocations: Option<CycleAllocations>,
}

impl Flying {
    #[allow(clippy::too_many_arguments)]
    fn new(job: &DispatchJob, bus: &Bus, tasks: FlightTasks<RunSinks>, table: ScheduleTable, ports: Ports, publisher: TimingPublisher, admitted: [u32; 2], control: Pub<ControlMsg>, recording: Option<Recording>) -> Result<Self, String> {
        let err = |e: bus::BusError| e.to_string();
        let plan = &job.plan;
        // The first notify connects the notifier to the generator's listener (which allocates):
        // do it now, outside the cycle.
        let lockstep = match job.mode {
            Mode::Lockstep => {
                let wake_disturbance = bus.notifier(Topic::DisturbanceWake).map_err(err)?;
                let _ = wake_disturbance.notify();
                let disturbances = bus.subscriber(Topic::Disturbance).map_err(err)?;
                bus::port::connect(&disturbances);
                Some(LockstepPorts { wake_disturbance, disturbances })
            }
            Mode::Realtime => None,
        };
        let rt = if job.mode == Mode::Realtime { setup::apply(&plan.realtime.dispatcher) } else { setup::RtSetup::default() };
        let policy = setup::current_policy();
        let watch = match job.mode {
            Mode::Realtime => Watch {
                plant_silence_ns: plan.realtime.plant_silence.as_nanos() as u64,
                disturbance_silence_ns: u64::from(plan.guards.disturbance_silence_periods) * plan.flight.disturbance.hold.hold_ticks() * u64::from(plan.flight.minor_us()) * 1000,
                wall_clock: true,
                disturbance_pid: admitted[1],
            },
            Mode::Lockstep => Watch { disturbance_pid: admitted[1], ..Watch::default() },
        };
        let targets = FaultTargets { plant: admitted[0], disturbance: admitted[1], bridge: job.bridge_pid };
        let ticks = plan.ticks();
        let mut io = RunIo::new(ports, job.flags.clone(), watch, Faults::new(job.faults.clone(), targets));
        if let Some(r) = &recording {
            r.borrow().connect();
        }
        io.recording = recording.clone();
        let sinks = TimingSinks {
            stats: TimingStats::new(table.tasks().len()),
            publisher,
            late: causes::LateLog { log: BoundedLog::with_capacity(if job.mode == Mode::Realtime { 20_000 } else { 0 }), threshold_ns: plan.realtime.late_threshold_ns },
            series: SeriesLog::new(&table, ticks, job.mode == Mode::Realtime),
            recording: recording.clone(),
        };
        Ok(Self { tasks, table, io, sinks, control, admitted, rt, policy, lockstep, recording })
    }

    /// The cycle proper, on the mode's clock, counted by the allocation guard from the first
    /// release to the last; then the participants are told to stop.
    fn fly(&mut self, job: &DispatchJob) -> Result<Flown, String> {
        let plan = &job.plan;
        let started = now_ns();
        let allocations_before = cycle_allocations();
        let table = self.table.clone();
        let mut dispatcher = Dispatcher::new(&table, plan.realtime.overrun_policy);
        let ticks = plan.ticks();
        let mut flown = Flown { summary: DispatchSummary::default(), stop: None, wall_ns: 0, epoch_ns: None, sensor: None, lockstep_waits: None, causes: None, cycle_allocations: None };
        if let Some(ports) = &self.lockstep {
            let (hold, timeout) = (plan.flight.disturbance.hold, plan.lockstep.hand_off_timeout);
            let mut clock = LockstepClock { control: &self.control, ports, hold, timeout, flags: job.flags.clone(), admitted: self.admitted, plant_wait_ns: 0, disturbance_wait_ns: 0 };
            flown.stop = {
                let _counting = CycleGuard::enter();
                flight::fly(&mut dispatcher, ticks, &mut clock, &mut self.tasks, &mut self.io, &mut self.sinks)
            };
            flown.lockstep_waits = Some((clock.plant_wait_ns, clock.disturbance_wait_ns));
        } else {
            self.fly_realtime(job, &mut dispatcher, &mut flown);
        }
        if let Some(r) = &self.recording {
            r.borrow_mut().end();
        }
        self.io.end_faults();
        stop_participants(&self.control, self.admitted);
        flown.summary = dispatcher.summary();
        flown.wall_ns = now_ns() - started;
        flown.cycle_allocations = match (allocations_before, cycle_allocations()) {
            (Some(before), Some(after)) => Some(after.since(before)),
            _ => None,
        };
        Ok(flown)
    }

    fn fly_realtime(&mut self, job: &DispatchJob, dispatcher: &mut Dispatcher<'_>, flown: &mut Flown) {
        let plan = &job.plan;
        let ticks = plan.ticks();
        // Cycle 0 a little ahead, so every participant is asleep on it before it comes.
        let epoch_ns = now_ns() + 50_000_000;
        send(&self.control, ControlMsg::start(epoch_ns).admitting(self.admitted));
        flown.epoch_ns = Some(epoch_ns);
        if let Some(r) = &self.recording {
            r.borrow_mut().epoch(epoch_ns);
        }
        let minor_ns = u64::from(self.table.minor_us()) * 1000;
        let stop_sampling = Arc::new(AtomicBool::new(false));
        let sampling = self.rt.pinned_cpu().filter(|_| plan.realtime.cause_sampler).and_then(|cpu| sampler::spawn(cpu, self.admitted[0], stop_sampling.clone()));
        flown.stop = match plan.realtime.release {
            ReleasePlan::Time { offset_ns } => {
                let mut clock = RealtimeClock { epoch_ns, minor_ns, offset_ns, spin_ns: plan.realtime.spin_ns, flags: job.flags.clone() };
                let _counting = CycleGuard::enter();
                flight::fly(dispatcher, ticks, &mut clock, &mut self.tasks, &mut self.io, &mut self.sinks)
            }
            ReleasePlan::Sensor { margin_ns, window_ns } => {
                let mut clock = SensorClock { epoch_ns, minor_ns, margin_ns, window_ns, flags: job.flags.clone(), spun_ns: 0, missed: 0 };
                let stop = {
                    let _counting = CycleGuard::enter();
                    flight::fly(dispatcher, ticks, &mut clock, &mut self.tasks, &mut self.io, &mut self.sinks)
                };
                flown.sensor = Some(SensorRelease { spun_ns: clock.spun_ns, missed: clock.missed });
                stop
            }
        };
        stop_sampling.store(true, Ordering::Relaxed);
        if let Some(sampled) = sampling.and_then(|s| s.join().ok()) {
            let names: Vec<&'static str> = self.table.tasks().iter().map(|t| t.name).collect();
            let release = causes::Release {
                sensor_ticks: matches!(plan.realtime.release, ReleasePlan::Sensor { .. }).then_some((epoch_ns, minor_ns)),
                stall: if crate::doctor::is_virtual_machine() { "host stall" } else { "CPU stall" },
            };
            flown.causes = Some(causes::attribute(self.sinks.late.log.entries(), &names, &sampled, release, plan.realtime.late_threshold_ns));
        }
    }

    /// The run's closing events (a loss, the faults, the failsafe), and the outcome.
    fn outcome(self, job: DispatchJob, flown: Flown, joined: Vec<JoinMsg>, mut events: Events, system_minus_monotonic_ns: i64) -> DispatchOutcome {
        if let Some(Stop::ParticipantLost { participant, reason, cycle }) = flown.stop {
            events.send(event::LOST, Some(participant), &format!("the {} was lost at cycle {cycle}: {reason}", participant.name()));
        }
        let disturbance_lost = self.io.disturbance_loss();
        if let Some((cycle, reason)) = disturbance_lost {
            events.send(event::LOST, Some(Role::Disturbance), &format!("the disturbance was lost at cycle {cycle}: {reason}; flying on without it, coming down"));
        }
        for f in &job.faults {
            events.send(event::FAULT, None, &format!("fault {} injected over cycles {}..{}", f.kind.name(), f.from_cycle, f.until_cycle));
        }
        if let Some(trip) = self.tasks.failsafe().trip() {
            let ended_in = self.tasks.failsafe().worst_action().map_or("?", |a| a.name());
            events.send(event::FAILSAFE, None, &format!("failsafe: {} at cycle {}: {}, ended in {ended_in}", trip.cause.name(), trip.cycle, trip.action.name()));
        }
        let (position_law, attitude_law) = (self.tasks.position_law(), self.tasks.attitude_law());
        let task_figures = self.tasks.task_figures();
        let estimation = self.tasks.estimation().map(EstimationCounts::of);
        let states_unrecorded = self.io.ports.states.overflowed();
        let ((digest, (metrics, _)), mut stats, failsafe) = self.tasks.into_parts();
        let script = job.record.then(|| {
            let epoch = flown.epoch_ns.filter(|_| job.mode == Mode::Realtime);
            let plant_lost = match flown.stop {
                Some(Stop::ParticipantLost { participant: Role::Plant, cycle, .. }) => Some(cycle),
                _ => None,
            };
            super::script::script_header(&job.plan, &self.table, epoch, flown.causes.as_ref(), (disturbance_lost.map(|(c, _)| c), plant_lost), states_unrecorded)
        });
        stats.send_failures += self.io.copy_send_failures;
        if self.recording.as_ref().is_some_and(|r| r.borrow().recorder_silent) {
            realtime::diag!("executive: warning: the flight recorder took nothing for {} s: the lockstep run flew on without waiting for it", crate::run::record::SILENT_S);
        }
        let (cpu, mlocked) = (self.rt.pinned_cpu(), self.rt.memory_locked());
        DispatchOutcome {
            digest,
            metrics,
            stats,
            table: self.table,
            timing: self.sinks.stats,
            summary: flown.summary,
            stop: flown.stop,
            position_law,
            attitude_law,
            task_figures,
            estimation,
            joined,
            grants: self.rt.grants,
            policy: self.policy,
            cpu,
            mlocked,
            wall_ns: flown.wall_ns,
            epoch_ns: flown.epoch_ns,
            system_minus_monotonic_ns,
            sensor: flown.sensor,
            lockstep_waits: flown.lockstep_waits,
            cycle_allocations: flown.cycle_allocations,
            events_sent: events.sent,
            telemetry_send_failures: self.sinks.publisher.send_failures,
            estimates_sent: self.io.estimates_sent,
            sensors: job.plan.flight.sensors.is_some(),
            timing_summaries: self.sinks.publisher.summaries_sent(),
            failsafe,
            faults: job.faults,
            disturbance_lost,
            states_unrecorded,
            series: self.sinks.series,
            causes: flown.causes,
            script,
            record_span: None,
            record_batches_lost: None,
        }
    }
}
