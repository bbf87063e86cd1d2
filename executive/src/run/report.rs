//! The report of a multi-process run: the `sim` fields (metrics, digest) plus the mode, the
//! timing of every task in the shape cyclictest users know, the sensor-to-actuator latency, and
//! the system facts that explain the timing (kernel, policy and priority granted, CPUs, mlockall).

use super::stop::{LostReason, Stop};
use super::{Mode, RunOutcome};
use crate::plan::Plan;
use crate::sim::{SimReport, metrics_of, report_of};
use bus::msg::{JoinMsg, Role};
use scheduling::timing::{LatencyHistogram, TaskStats};
use serde::{Deserialize, Serialize};
use std::fmt::Write;

/// A latency distribution, in microseconds, as reports carry it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Distribution {
    pub min: f64,
    pub avg: f64,
    pub p50: f64,
    pub p99: f64,
    pub p999: f64,
    pub max: f64,
}

impl Distribution {
    /// `h`'s, `None` when it is empty.
    pub fn of(h: &LatencyHistogram) -> Option<Self> {
        h.distribution().map(|d| Self { min: d.min, avg: d.avg, p50: d.p50, p99: d.p99, p999: d.p999, max: d.max })
    }
}

/// How many heap allocations the cycle made, as reports carry it (see
/// [`scheduling::cycle_alloc`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct CycleAllocations {
    /// Requests that reached the system heap: must be 0.
    pub heap: u64,
    /// Requests served from the fixed pool (iceoryx2's chunk states), and the pool's peak use.
    pub pooled: u64,
    pub pool_peak: u64,
}

/// Timing of one task.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskTiming {
    /// Its period and relative deadline (µs).
    pub period_us: u32,
    pub deadline_us: u32,
    pub release_latency_us: Option<Distribution>,
    pub exec_us: Option<Distribution>,
    pub response_us: Option<Distribution>,
    pub releases: u64,
    pub deadline_misses: u64,
    pub overruns: u64,
    /// Releases the overrun policy skipped.
    pub skipped: u64,
    /// Its misses as weakly-hard constraints count them (see `scheduling::weakly_hard`).
    pub weakly_hard: WeaklyHardProfile,
    /// Real time: how often it will miss, from the tails of its release latency and response
    /// time (see `run::tail`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tail: Option<super::tail::TaskTail>,
}

/// A task's weakly-hard profile: misses are deadline misses and skipped releases.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct WeaklyHardProfile {
    pub max_consecutive_misses: u64,
    pub max_consecutive_skipped: u64,
    /// The most misses in any window of `k` consecutive releases.
    pub windows: Vec<MissWindow>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct MissWindow {
    pub k: usize,
    pub max_misses: u32,
}

impl WeaklyHardProfile {
    fn of(w: &scheduling::weakly_hard::WeaklyHard) -> Self {
        Self {
            max_consecutive_misses: w.max_consecutive_misses(),
            max_consecutive_skipped: w.max_consecutive_skipped(),
            windows: w.windows().iter().map(|&(k, max_misses)| MissWindow { k, max_misses }).collect(),
        }
    }
}

impl TaskTiming {
    fn of(spec: &scheduling::TaskSpec, s: &TaskStats, tail: Option<super::tail::TaskTail>) -> Self {
        Self {
            period_us: spec.period_us,
            deadline_us: spec.deadline_us,
            release_latency_us: Distribution::of(&s.release_latency),
            exec_us: Distribution::of(&s.exec),
            response_us: Distribution::of(&s.response),
            releases: s.releases,
            deadline_misses: s.deadline_misses,
            overruns: s.overruns,
            skipped: s.skipped,
            weakly_hard: WeaklyHardProfile::of(&s.weakly_hard),
            tail,
        }
    }
}

/// Every task's timing, by name, in the schedule's task order.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskTimings(pub Vec<(&'static str, TaskTiming)>);

impl TaskTimings {
    pub fn get(&self, name: &str) -> Option<&TaskTiming> {
        self.0.iter().find(|(n, _)| *n == name).map(|(_, t)| t)
    }
}

impl Serialize for TaskTimings {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = serializer.serialize_map(Some(self.0.len()))?;
        for (name, t) in &self.0 {
            map.serialize_entry(name, t)?;
        }
        map.end()
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Timing {
    /// Per task, under its name (`timing.attitude`, `timing.position`, a user's task's).
    #[serde(flatten)]
    pub tasks: TaskTimings,
    /// From the plant publishing state k to the plant taking the rotor command computed from it.
    pub sensor_to_actuator_us: Option<Distribution>,
    /// From the plant publishing state k to the attitude task sending the command for it
    /// (transport, the release offset, and the tasks' work).
    pub state_to_command_us: Option<Distribution>,
    /// Attitude releases that found no state newer than at the previous release.
    pub stale_inputs: u64,
    /// States that came but were never recorded: the dispatcher stalled for longer than the
    /// state queue lasts (512 states), and the oldest went.
    pub states_unrecorded: u64,
    /// Real time with the dispatcher pinned: each release later than its deadline (or skipped)
    /// matched to the sampler's evidence around it, the causes tabled.
    pub causes: Option<super::causes::Causes>,
    /// Samples the executive could not send.
    pub send_failures: u64,
    /// With `--out`: batches of the flight record lost on their way to the recorder (it fell
    /// more than its queue behind); the timing script then holds the span before the first.
    pub record_batches_lost: Option<u64>,
    /// Frames skipped by the overrun policy (no deadline could be met), and frames it ran late
    /// (released after their time, within their deadline).
    pub frames_skipped: u64,
    pub frames_run_late: u64,
    /// Real time: what released the frames, "time" or "sensor" (`null` in lockstep).
    pub release: Option<&'static str>,
    /// Sensor release: time the dispatcher spent spinning for the states, per second of run (ms),
    /// and the frames whose state did not come within `realtime.sensor_window_us`.
    pub sensor_spin_ms_per_s: Option<f64>,
    pub sensor_misses: Option<u64>,
    /// Lockstep: wall time spent waiting for the plant's states and for the disturbance draws
    /// (ms), the rest of `wall_s` being the executive's own work.
    pub lockstep_wait_ms: Option<LockstepWaits>,
    /// Lockstep: the wall time of one tick (`wall_s` over the frames flown, µs); the raw iceoryx2
    /// round trip between two processes measured after the flight, in the same run (µs, see
    /// `executive::round_trip`); and the tick as a multiple of that round trip's median (a tick
    /// is one round trip plus both sides' work, so 1 is the floor).
    pub lockstep_tick_us: Option<f64>,
    pub round_trip_us: Option<Distribution>,
    pub lockstep_tick_vs_round_trip: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LockstepWaits {
    pub plant: f64,
    pub disturbance: f64,
}

/// When the plant applied the commands (`plant.actuation`), and whether the run kept to it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Actuation {
    pub actuation: &'static str,
    /// Scheduled: command k takes effect this long after tick k (µs).
    pub delay_us: Option<u32>,
    /// How long before its actuation instant each applied command was sent (real time).
    pub command_slack_us: Option<Distribution>,
    /// Inputs that missed their instant (the previous one held), and the first cycle one did:
    /// from there on the run no longer flies what `sim` flies (`null`: it flew it throughout).
    pub late_commands: u64,
    pub late_disturbances: u64,
    pub diverged_at_cycle: Option<u64>,
    pub diverged_at_s: Option<f64>,
}

/// A real-time setting and whether it was granted.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Setting {
    pub process: &'static str,
    pub setting: &'static str,
    pub requested: String,
    pub granted: bool,
    #[serde(skip_serializing_if = "String::is_empty")]
    pub detail: String,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProcessFacts {
    pub process: &'static str,
    pub pid: u32,
    pub policy: &'static str,
    pub priority: i32,
    pub cpu: Option<usize>,
    pub mlockall: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct System {
    pub kernel: String,
    pub preempt_rt: bool,
    pub cpus: usize,
    pub processes: Vec<ProcessFacts>,
    pub settings: Vec<Setting>,
}

/// Why the run ended early.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Aborted {
    /// "signal" or "participant_lost".
    pub reason: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub participant: Option<&'static str>,
    pub detail: String,
    /// Run time (s) of the frame that noticed.
    pub at_s: f64,
}

/// The failsafe of the run (`failsafe` in `--json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FailsafeReport {
    pub triggered: bool,
    pub cause: Option<&'static str>,
    /// The attitude cycle it tripped at, and that cycle's run time (s).
    pub cycle: Option<u64>,
    pub t_s: Option<f64>,
    /// The first action, and the most severe one reached by the end of the run.
    pub action: Option<&'static str>,
    pub final_action: Option<&'static str>,
    /// Commands the failsafe shaped; commands sent with a non-finite value (always 0).
    pub commands_shaped: u64,
    pub non_finite_commands_sent: u64,
    /// The plant's ESCs: ticks with the rotors cut for want of a command, and non-finite
    /// commands they refused.
    pub esc_timed_out_ticks: u64,
    pub esc_non_finite_commands: u64,
    /// Trips a disabled failsafe saw and did not act on.
    pub would_have_tripped: u64,
    /// A participant lost (whatever tripped the failsafe first), how, and when (run time, s).
    pub lost: Option<String>,
    pub lost_at_s: Option<f64>,
    /// The faults injected (`--fault`).
    pub faults: Vec<super::faults::Fault>,
}

/// "the plant was lost: its process ended (killed by SIGKILL)": how the dispatcher found it,
/// and how its process ended, if the supervisor knows.
fn lost_detail(o: &RunOutcome, participant: Role, reason: LostReason) -> String {
    let status = o.exits.iter().find(|(r, _)| *r == participant).map(|(_, s)| s.clone());
    let how = o.losses.lost.iter().find(|l| l.0 == participant).and_then(|l| l.3.clone()).or(status);
    format!("the {} was lost: {reason}{}", participant.name(), how.map_or_else(String::new, |s| format!(" ({s})")))
}

impl FailsafeReport {
    fn of(plan: &Plan, o: &RunOutcome) -> Self {
        let d = &o.dispatch;
        let trip = d.failsafe.trip();
        let lost = match (d.stop, d.disturbance_lost) {
            (Some(Stop::ParticipantLost { participant, reason, cycle }), _) => Some((lost_detail(o, participant, reason), cycle)),
            (_, Some((cycle, reason))) => Some((lost_detail(o, Role::Disturbance, reason), cycle)),
            _ => None,
        };
        Self {
            triggered: trip.is_some(),
            cause: trip.map(|t| t.cause.name()),
            cycle: trip.map(|t| t.cycle),
            t_s: trip.map(|t| t.cycle as f64 * plan.tick_s()),
            action: trip.map(|t| t.action.name()),
            final_action: d.failsafe.worst_action().map(flight::failsafe::Action::name),
            commands_shaped: d.stats.failsafe_commands,
            non_finite_commands_sent: d.stats.non_finite_commands_sent,
            esc_timed_out_ticks: d.stats.esc_timed_out_ticks,
            esc_non_finite_commands: d.stats.esc_non_finite_commands,
            would_have_tripped: d.failsafe.would_have_tripped,
            lost_at_s: lost.as_ref().map(|l| l.1 as f64 * plan.tick_s()),
            lost: lost.map(|l| l.0),
            faults: d.faults.clone(),
        }
    }
}

/// The `run --json` object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunReport {
    #[serde(flatten)]
    pub flight: SimReport,
    pub mode: Mode,
    pub run: String,
    /// Run time actually flown (s): `duration_s` unless aborted.
    pub flown_s: f64,
    pub aborted: Option<Aborted>,
    pub failsafe: FailsafeReport,
    pub actuation: Actuation,
    pub timing: Timing,
    pub system: System,
    /// Wall-clock time of the cycle (s) and its speed relative to real time.
    pub wall_s: f64,
    pub speed_x_realtime: f64,
    /// Real time: the CLOCK_MONOTONIC instant of cycle 0 (ns), to line the run up with other
    /// tools' timestamps (`null` in lockstep).
    pub epoch_monotonic_ns: Option<u64>,
    /// System time minus CLOCK_MONOTONIC on this machine at the start (ns); the same offset the
    /// run's telemetry moves its header stamps by, into system time.
    pub system_minus_monotonic_ns: i64,
    /// Allocation requests inside the cycle: `heap` must be 0 (`null` if not counted).
    pub cycle_allocations: Option<CycleAllocations>,
    /// Dead participant nodes whose shared-memory resources were removed.
    pub cleaned_up_nodes: Vec<String>,
    /// `executive doctor`'s checks of this machine, taken before the run: on what kind of
    /// machine these numbers were measured.
    pub readiness: Option<crate::doctor::Readiness>,
    /// The program and the task set that flew the run (set by the command line).
    pub flown_by: Option<crate::flown_by::FlownBy>,
    /// Telemetry samples published, dropped and recorded (`--telemetry`, `--record`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub telemetry: Option<super::telemetry_children::TelemetryCounts>,
}

fn process_facts(j: &JoinMsg) -> ProcessFacts {
    ProcessFacts {
        process: Role::from_u32(j.role).map_or("unknown", Role::name),
        pid: j.pid,
        policy: if j.granted & JoinMsg::FIFO != 0 { "SCHED_FIFO" } else { "SCHED_OTHER" },
        priority: j.priority,
        cpu: (j.granted & JoinMsg::PINNED != 0).then_some(j.cpu as usize),
        mlockall: j.granted & JoinMsg::MLOCKED != 0,
    }
}

impl System {
    /// The machine, and what each process of the run asked for and was granted.
    fn of(d: &super::dispatcher::DispatchOutcome) -> Self {
        let (kernel, preempt_rt) = realtime::setup::kernel();
        let mut processes = vec![ProcessFacts {
            process: "executive",
            pid: std::process::id(),
            policy: d.policy.0,
            priority: d.policy.1,
            cpu: d.cpu,
            mlockall: d.mlocked,
        }];
        processes.extend(d.joined.iter().map(process_facts));
        let settings = d
            .grants
            .iter()
            .map(|g| Setting { process: "executive", setting: g.setting().name(), requested: g.setting().requested(), granted: g.granted(), detail: g.reason().to_owned() })
            .collect();
        Self { kernel, preempt_rt, cpus: realtime::setup::available_cpus(), processes, settings }
    }
}

impl RunReport {
    pub fn new(plan: &Plan, o: &RunOutcome) -> Self {
        let d = &o.dispatch;
        let flight = SimReport { task_figures: crate::sim::figures_of(&d.task_figures), estimation: d.estimation, ..report_of(plan, (d.position_law, d.attitude_law), metrics_of(plan, &d.metrics), d.digest.hex()) };
        let flown_cycles = d.stats.newest_cycle.unwrap_or(0);
        let flown_s = flown_cycles as f64 * plan.tick_s();
        let aborted = d.stop.map(|stop| match stop {
            Stop::Signal => Aborted { reason: "signal", participant: None, detail: "interrupted (SIGINT, SIGTERM or SIGHUP)".into(), at_s: flown_s },
            Stop::ParticipantLost { participant, reason, cycle } => Aborted {
                reason: "participant_lost",
                participant: Some(participant.name()),
                detail: lost_detail(o, participant, reason),
                at_s: cycle as f64 * plan.tick_s(),
            },
        });
        let t = &d.timing.tasks;
        let tails: Vec<Option<super::tail::TaskTail>> = match o.mode {
            Mode::Realtime => super::tail::samples_of(&d.table, &d.series, &d.timing).iter().map(|s| Some(super::tail::tail_of(s, &super::tail::FitSettings::default()))).collect(),
            Mode::Lockstep => vec![None; t.len()],
        };
        let wall_s = d.wall_ns as f64 * 1e-9;
        let frames = (flown_s / plan.tick_s()).round();
        let lockstep_tick_us = (o.mode == Mode::Lockstep && frames > 0.0).then(|| wall_s * 1e6 / frames);
        let round_trip_us = o.round_trip.clone().and_then(Result::ok);
        Self {
            flight,
            mode: o.mode,
            run: o.run.to_string(),
            flown_s,
            aborted,
            failsafe: FailsafeReport::of(plan, o),
            actuation: Actuation {
                actuation: plan.choices.actuation.name(),
                delay_us: (plan.flight.vehicle.actuation_delay_s > 0.0).then(|| (plan.flight.vehicle.actuation_delay_s * 1e6).round() as u32),
                command_slack_us: Distribution::of(&d.stats.command_slack),
                late_commands: d.stats.late_commands,
                late_disturbances: d.stats.late_disturbances,
                diverged_at_cycle: d.stats.diverged_at_cycle,
                diverged_at_s: d.stats.diverged_at_cycle.map(|c| c as f64 * plan.tick_s()),
            },
            timing: Timing {
                tasks: TaskTimings(d.table.tasks().iter().zip(t).zip(tails).map(|((spec, s), tail)| (spec.name, TaskTiming::of(spec, s, tail))).collect()),
                sensor_to_actuator_us: Distribution::of(&d.stats.sensor_to_actuator),
                state_to_command_us: Distribution::of(&d.stats.state_to_command),
                stale_inputs: d.stats.stale_inputs,
                states_unrecorded: d.states_unrecorded,
                causes: d.causes.clone(),
                send_failures: d.stats.send_failures,
                record_batches_lost: d.record_batches_lost,
                frames_skipped: d.summary.frames_skipped,
                frames_run_late: d.summary.frames_run_late,
                release: (o.mode == Mode::Realtime).then(|| plan.realtime.release.kind().name()),
                sensor_spin_ms_per_s: d.sensor.map(|s| if wall_s > 0.0 { s.spun_ns as f64 * 1e-6 / wall_s } else { 0.0 }),
                sensor_misses: d.sensor.map(|s| s.missed),
                lockstep_wait_ms: d.lockstep_waits.map(|(p, w)| LockstepWaits { plant: p as f64 * 1e-6, disturbance: w as f64 * 1e-6 }),
                lockstep_tick_vs_round_trip: lockstep_tick_us.zip(round_trip_us.as_ref()).map(|(tick, rt)| tick / rt.p50),
                lockstep_tick_us,
                round_trip_us,
            },
            system: System::of(d),
            wall_s,
            speed_x_realtime: if wall_s > 0.0 { flown_s / wall_s } else { 0.0 },
            epoch_monotonic_ns: d.epoch_ns,
            system_minus_monotonic_ns: d.system_minus_monotonic_ns,
            cycle_allocations: d.cycle_allocations.map(|a| CycleAllocations { pooled: a.pooled, pool_peak: a.pool_peak, heap: a.heap }),
            cleaned_up_nodes: o.losses.cleaned.clone(),
            readiness: None,
            flown_by: None,
            telemetry: None,
        }
    }

    /// The exit code this run maps to: 0 done, 3 participant lost, 4 ended in failsafe,
    /// 130 interrupted.
    pub fn exit_code(&self) -> i32 {
        match &self.aborted {
            None if self.failsafe.triggered => 4,
            None => 0,
            Some(a) if a.reason == "signal" => 130,
            Some(_) => 3,
        }
    }
}

fn dist_row(out: &mut String, label: &str, d: &Option<Distribution>) {
    match d {
        Some(d) => {
            let _ = writeln!(
                out,
                "    {label:<16} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1}",
                d.min, d.avg, d.p50, d.p99, d.p999, d.max
            );
        }
        None => {
            let _ = writeln!(out, "    {label:<16} (no samples)");
        }
    }
}

/// The terminal summary: flight metrics, then timing per task as cyclictest users read it.
pub fn summary(r: &RunReport) -> String {
    let mut out = crate::sim::summary(&r.flight);
    let _ = writeln!(
        out,
        "  mode {} | run {} | flew {:.3} s in {:.3} s wall ({:.1}× real time)",
        r.mode.name(),
        r.run,
        r.flown_s,
        r.wall_s,
        r.speed_x_realtime
    );
    if let Some(a) = &r.aborted {
        let _ = writeln!(out, "  ABORTED at t = {:.3} s: {}", a.at_s, a.detail);
    }
    failsafe_lines(&mut out, r);
    timing_lines(&mut out, r);
    actuation_lines(&mut out, r);
    system_lines(&mut out, &r.system);
    if let Some(t) = &r.telemetry {
        telemetry_lines(&mut out, t);
    }
    match r.cycle_allocations {
        Some(a) => {
            let _ = writeln!(
                out,
                "  heap allocations in the cycle: {} (iceoryx2's per-sample chunk state: {} served from the fixed pool, peak {} of {} blocks)",
                a.heap,
                a.pooled,
                a.pool_peak,
                scheduling::cycle_alloc::CycleAllocations::POOL_BLOCKS
            );
        }
        None => {
            let _ = writeln!(out, "  heap allocations in the cycle: not counted");
        }
    }
    out
}

/// The failsafe's trip, the ESCs' cuts and the faults injected.
fn failsafe_lines(out: &mut String, r: &RunReport) {
    let f = &r.failsafe;
    if let (Some(cause), Some(t), Some(cycle)) = (f.cause, f.t_s, f.cycle) {
        let _ = writeln!(
            out,
            "  FAILSAFE at t = {t:.3} s (cycle {cycle}): {cause}; {}, ended in {}; {} commands shaped, {} non-finite sent",
            f.action.unwrap_or("?"),
            f.final_action.unwrap_or("?"),
            f.commands_shaped,
            f.non_finite_commands_sent
        );
        if let (Some(lost), None) = (&f.lost, &r.aborted) {
            let _ = writeln!(out, "  {lost}; flown on without it");
        }
    }
    if f.esc_timed_out_ticks > 0 || f.esc_non_finite_commands > 0 {
        let _ = writeln!(out, "  plant ESCs: rotors cut on {} ticks for want of a command, {} non-finite commands refused", f.esc_timed_out_ticks, f.esc_non_finite_commands);
    }
    for fault in &f.faults {
        let _ = writeln!(out, "  fault injected: {} over cycles {}..{}", fault.kind.name(), fault.from_cycle, fault.until_cycle);
    }
}

/// Every task's timing, as cyclictest users read it, and the latency across processes.
fn timing_lines(out: &mut String, r: &RunReport) {
    let _ = writeln!(out, "  timing (µs)             min       avg       p50       p99     p99.9       max");
    for (name, t) in &r.timing.tasks.0 {
        let _ = writeln!(out, "  T: {name:<9} C: {:<7} deadline misses {} | overruns {} | skipped {}", t.releases, t.deadline_misses, t.overruns, t.skipped);
        if t.deadline_misses + t.skipped > 0 {
            let w = &t.weakly_hard;
            let ks: Vec<String> = w.windows.iter().map(|x| x.k.to_string()).collect();
            let most: Vec<String> = w.windows.iter().map(|x| x.max_misses.to_string()).collect();
            let _ = writeln!(
                out,
                "     weakly hard: {} misses in a row at most ({} skipped in a row); most in any {} releases: {}",
                w.max_consecutive_misses,
                w.max_consecutive_skipped,
                ks.join(" / "),
                most.join(" / ")
            );
        }
        dist_row(out, "release latency", &t.release_latency_us);
        dist_row(out, "execution", &t.exec_us);
        dist_row(out, "response", &t.response_us);
    }
    let tails: Vec<(&str, &super::tail::TaskTail)> = r.timing.tasks.0.iter().filter_map(|(name, t)| Some((*name, t.tail.as_ref()?))).collect();
    super::tail::summary_lines(out, &tails);
    let _ = writeln!(out, "  latency across processes (from the plant publishing state k):");
    dist_row(out, "→ command k sent", &r.timing.state_to_command_us);
    dist_row(out, "→ plant takes it", &r.timing.sensor_to_actuator_us);
}

/// When the commands took effect, what releasing the frames cost, and the late releases by cause.
fn actuation_lines(out: &mut String, r: &RunReport) {
    let a = &r.actuation;
    if let Some(delay) = a.delay_us {
        dist_row(out, "command slack", &a.command_slack_us);
        let flew = match (a.diverged_at_cycle, a.diverged_at_s) {
            (Some(c), Some(t)) => format!("diverged from the model at cycle {c} (t = {t:.3} s)"),
            _ => "flew the model throughout".to_owned(),
        };
        let _ = writeln!(out, "  actuation scheduled {delay} µs after each state | late commands {}, late disturbance samples {}: {flew}", a.late_commands, a.late_disturbances);
    } else {
        let _ = writeln!(out, "  actuation: latest (the newest command at each tick)");
    }
    let t = &r.timing;
    if let Some(w) = t.lockstep_wait_ms {
        let _ = writeln!(out, "  lockstep hand-offs: {:.1} ms waiting for the plant, {:.1} ms for the disturbance draws", w.plant, w.disturbance);
    }
    if let Some(tick) = t.lockstep_tick_us {
        let against = match (&t.round_trip_us, t.lockstep_tick_vs_round_trip) {
            (Some(rt), Some(x)) => format!("{x:.2}× this machine's raw round trip between two processes (p50 {:.2} µs, measured after the flight)", rt.p50),
            _ => "raw round trip not measured".to_owned(),
        };
        let _ = writeln!(out, "  lockstep tick {tick:.2} µs: {against}");
    }
    if let (Some(spin), Some(missed)) = (t.sensor_spin_ms_per_s, t.sensor_misses) {
        let _ = writeln!(out, "  release by sensor: spinning {spin:.1} ms per s | states not in their window {missed}");
    }
    if let Some(c) = t.causes.as_ref().filter(|c| c.late_releases > 0) {
        let later_than = if c.threshold == "deadline" { "their deadline".to_owned() } else { c.threshold.clone() };
        let _ = writeln!(out, "  late releases {} (later than {later_than}, or skipped), by likeliest cause:", c.late_releases);
        for row in &c.table {
            let _ = writeln!(out, "    {:<44} {:>6}  {:>5.1} %  worst {:.0} µs", row.cause, row.count, 100.0 * row.share, row.worst_us);
        }
    }
    if let Some(c) = &t.causes {
        let kept = if c.scans_skipped + c.stretched_periods > 0 {
            format!(": over it at times, it skipped {} scans and stretched {} periods", c.scans_skipped, c.stretched_periods)
        } else {
            String::new()
        };
        let _ = writeln!(out, "  cause sampler: {:.1} ms of CPU a second (budget {:.0}){kept}", c.sampler_cpu_ms_per_s, c.sampler_budget_ms_per_s);
    }
    if t.stale_inputs > 0 || t.states_unrecorded > 0 || t.send_failures > 0 || t.frames_run_late > 0 {
        let _ = writeln!(
            out,
            "  stale inputs {} | states unrecorded {} | send failures {} | frames run late within their deadline {}",
            t.stale_inputs, t.states_unrecorded, t.send_failures, t.frames_run_late
        );
    }
    if let Some(lost) = t.record_batches_lost.filter(|&n| n > 0) {
        let _ = writeln!(out, "  flight record: {lost} batches lost on the way to the recorder (it fell behind): the timing script holds the span before the first");
    }
}

/// The machine and what each process was granted.
fn system_lines(out: &mut String, s: &System) {
    let _ = writeln!(out, "  kernel {} ({}) | {} CPUs", s.kernel, if s.preempt_rt { "PREEMPT_RT" } else { "not PREEMPT_RT" }, s.cpus);
    for p in &s.processes {
        let cpu = p.cpu.map_or_else(|| "any CPU".to_owned(), |c| format!("CPU {c}"));
        let _ = writeln!(out, "  {:<12} pid {:<8} {} {} on {} | mlockall {}", p.process, p.pid, p.policy, p.priority, cpu, if p.mlockall { "yes" } else { "no" });
    }
    for g in s.settings.iter().filter(|g| !g.granted) {
        let _ = writeln!(out, "  warning: {} {} {} refused: {}", g.process, g.setting, g.requested, g.detail);
    }
}

/// The telemetry's lines of the summary: what was published, dropped and recorded, and every
/// way the telemetry fell short (a lost router, a bridge that fell behind, a last flush that did
/// not come back, a telemetry process that died).
fn telemetry_lines(out: &mut String, t: &super::telemetry_children::TelemetryCounts) {
    let n = |v: Option<u64>| v.map_or_else(|| "?".to_owned(), |n| n.to_string());
    let _ = write!(out, "  telemetry: {} samples published on Zenoh, {} dropped", n(t.published), n(t.dropped));
    if let Some(f) = &t.record_file {
        let _ = write!(out, ", {} recorded to {f}", n(t.recorded));
    }
    if let Some(port) = t.foxglove["port"].as_u64() {
        let _ = write!(out, ", {} passed to the Foxglove view on ws://127.0.0.1:{port}", n(t.forwarded_to_foxglove));
    }
    let _ = writeln!(out);
    let link = &t.bridge["link"];
    if link["lost"].as_u64().is_some_and(|n| n > 0) {
        // When, in seconds from the bridge's start: "at 4.0, 9.1 s".
        let at = |key: &str| {
            let times: Vec<String> = link[key].as_array().into_iter().flatten().filter_map(serde_json::Value::as_f64).map(|s| format!("{s:.1}")).collect();
            if times.is_empty() { String::new() } else { format!(" (at {} s)", times.join(", ")) }
        };
        let _ = writeln!(
            out,
            "  telemetry: the Zenoh router was lost {} times{}, reconnected {}{} ({}): {} samples not delivered meanwhile",
            link["lost"],
            at("lost_at_s"),
            link["reconnected"],
            at("reconnected_at_s"),
            if link["up_at_end"] == true { "connected at the end" } else { "not connected at the end" },
            link["undelivered"]
        );
    }
    let lag = &t.bridge["lag"];
    if t.dropped.is_some_and(|n| n > 0) || lag["states_over_100_ms"].as_u64().is_some_and(|n| n > 0) {
        let _ = writeln!(
            out,
            "  telemetry: the bridge fell behind the run by up to {} ms (Zenoh pushed back: the router or a station did not keep up); {} samples dropped from its queues",
            lag["max_ms"],
            t.dropped.unwrap_or(0)
        );
    }
    if !t.not_forwarded.is_empty() {
        let per_topic: Vec<String> = t.not_forwarded.iter().map(|(topic, n)| format!("{topic} {n}")).collect();
        let _ = writeln!(
            out,
            "  telemetry: {} samples never reached the bridge: it was still behind when the run's processes left ({})",
            t.not_forwarded.values().sum::<u64>(),
            per_topic.join(", ")
        );
    }
    let flush = &t.bridge["flush"];
    if flush["done"] == false {
        let why = match flush["waited_ms"].as_u64() {
            Some(0) | None => "no router was connected at the end".to_owned(),
            Some(ms) => format!("the router did not answer within {ms} ms"),
        };
        let _ = writeln!(out, "  telemetry: what the bridge put last may not have reached a router ({why}): the last samples may be lost");
    }
    for w in &t.warnings {
        let _ = writeln!(out, "  warning: telemetry process {w}; the flight went on without it");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bridge_that_fell_behind_or_could_not_flush_is_said_to_have() {
        let mut t = crate::run::telemetry_children::TelemetryCounts {
            published: Some(9000),
            dropped: Some(0),
            bridge: serde_json::json!({"lag": {"max_ms": 9.5, "states_over_100_ms": 0}, "flush": {"done": true, "waited_ms": 1}}),
            ..Default::default()
        };
        let mut out = String::new();
        telemetry_lines(&mut out, &t);
        assert_eq!(out, "  telemetry: 9000 samples published on Zenoh, 0 dropped\n");
        t.dropped = Some(1817);
        t.bridge = serde_json::json!({"lag": {"max_ms": 715.6, "states_over_100_ms": 86}, "flush": {"done": false, "waited_ms": 5001}});
        let mut out = String::new();
        telemetry_lines(&mut out, &t);
        assert!(out.contains("the bridge fell behind the run by up to 715.6 ms"), "{out}");
        assert!(out.contains("1817 samples dropped from its queues"), "{out}");
        assert!(out.contains("(the router did not answer within 5001 ms)"), "{out}");
        t.bridge["published"] = serde_json::json!({"plant/pose": 4225, "timing/task": 6000});
        t.bridge["dropped"] = serde_json::json!({"plant/pose": 445, "timing/task": 0});
        t.account(&[("plant/pose", 5001), ("timing/task", 6000), ("timing/summary", 8)]);
        assert_eq!(t.not_forwarded, [("plant/pose", 331)].into(), "a topic the bridge did not report is not counted");
        let mut out = String::new();
        telemetry_lines(&mut out, &t);
        assert!(out.contains("331 samples never reached the bridge: it was still behind when the run's processes left (plant/pose 331)"), "{out}");
        t.bridge = serde_json::json!({"link": {"lost": 1, "reconnected": 1, "up_at_end": true, "undelivered": 2000, "lost_at_s": [4.02], "reconnected_at_s": [6.1]}});
        let mut out = String::new();
        telemetry_lines(&mut out, &t);
        assert!(out.contains("the Zenoh router was lost 1 times (at 4.0 s), reconnected 1 (at 6.1 s) (connected at the end): 2000 samples not delivered"), "{out}");
    }
}
