//! `executive replay RUN_DIR`: what a run's timing cost its flight. The run's folder holds its
//! configuration and its timing script (`timing-script.bin`, written by `run --out`); the run is
//! flown again in virtual time, in-process, on that script ([`flight::replay`]), and the replay's
//! trajectory digest is checked against the run's. The same plan flown with ideal timing (`sim`)
//! is the reference the cost is measured against ([`cost`]); [`by_cause`] splits the cost among
//! the causes the run's cause table found.

pub mod by_cause;
pub mod cost;
pub mod script_file;
pub mod worst;

use crate::config::Config;
use crate::plan::Plan;
use crate::run::faults::data_faults;
use cost::{Cost, CostMeter};
use flight::faults::DataFaults;
use flight::replay::{Answers, Divergence, replay};
use flight::script::TimingScript;
use flight::sinks::{Trace, TrajectoryDigest};
use crate::flight_record::RECORD_DIR;
use crate::flown_by::FlownBy;
use flight::tasks::Customisation;
use script_file::{ScriptFile, Span};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The name of a run's timing script in its folder.
pub const SCRIPT_FILE: &str = "timing-script.bin";

/// A run folder that cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayRunError {
    #[error("{0}")]
    Input(String),
}

/// A run, as its folder holds it, and the changes to the flight (a user's tasks and law) of the
/// program that flew it.
pub struct Run {
    pub dir: PathBuf,
    pub plan: Plan,
    pub file: ScriptFile,
    pub faults: DataFaults,
    pub custom: Arc<dyn Customisation>,
    /// A run that never ended, read from its flight record: the span it holds (the plan then
    /// flies that span only). `None`: the whole run.
    pub recorded: Option<RecordedSpan>,
}

/// The part of a run its flight record holds up to the last checkpoint of its digest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordedSpan {
    /// Its last frame, and the flight time it covers (s).
    pub through_frame: u64,
    pub recorded_s: f64,
    /// The flight the run was planned to be (s), and whether the run ended (its record lost
    /// batches) or not (it was killed).
    pub planned_s: f64,
    pub run_ended: bool,
}

impl std::fmt::Debug for Run {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Run").field("dir", &self.dir).field("flown_by", &self.file.flown_by).finish()
    }
}

impl Run {
    /// Reads `dir`'s configuration and timing script, to be flown with `custom`'s changes: those
    /// of the program that flew it, or the run is refused, naming that program.
    pub fn load(dir: &Path, custom: Arc<dyn Customisation>) -> Result<Self, ReplayRunError> {
        let bad = |e: String| ReplayRunError::Input(e);
        if let Err(why) = crate::run_folder::check_complete(dir) {
            return match dir.join(RECORD_DIR).join(crate::flight_record::HEADER_FILE).is_file() {
                true => Self::load_recorded(dir, custom),
                false => Err(bad(why)),
            };
        }
        let plan = plan_of(dir)?;
        let script_path = dir.join(SCRIPT_FILE);
        if !script_path.is_file() {
            return Err(bad(format!("{}: no {SCRIPT_FILE}: the run was made before runs wrote their timing script, or without --out", dir.display())));
        }
        let mut file = ScriptFile::read(&script_path).map_err(|e| bad(e.to_string()))?;
        // A record that lost batches gave a script of the span before them: that span is flown,
        // and its digest is the one to match.
        let span = file.span.clone().map(|s| {
            let recorded = RecordedSpan { through_frame: s.through_frame, recorded_s: (s.through_frame + 1) as f64 * plan.tick_s(), planned_s: plan.duration_s(), run_ended: true };
            file.trajectory_digest = s.digest;
            recorded
        });
        let mut plan = plan;
        if let Some(s) = span {
            plan.flight.ticks = s.through_frame + 1;
        }
        Self::checked(dir, plan, file, custom, span)
    }

    /// A run that never ended, from its flight record: the frames up to the record's last
    /// checkpoint, and the digest there.
    fn load_recorded(dir: &Path, custom: Arc<dyn Customisation>) -> Result<Self, ReplayRunError> {
        let bad = |e: String| ReplayRunError::Input(e);
        let mut plan = plan_of(dir)?;
        let header = crate::flight_record::RecordHeader::read(dir).map_err(bad)?;
        let recorded = crate::flight_record::read(&dir.join(RECORD_DIR)).map_err(bad)?;
        let Some((logs, checkpoint)) = recorded.through_checkpoint() else {
            return Err(bad(format!("{}: the run did not finish, and its flight record holds no span to replay yet ({} segments; the first closes {} s into the flight)", dir.display(), recorded.segments, crate::run::record::SEGMENT_S)));
        };
        let span = RecordedSpan { through_frame: checkpoint.frame, recorded_s: (checkpoint.frame + 1) as f64 * plan.tick_s(), planned_s: plan.duration_s(), run_ended: false };
        // The span is the flight: its ideal twin and its costs end where it ends.
        plan.flight.ticks = checkpoint.frame + 1;
        let (offset_ns, by_state) = match plan.realtime.release {
            crate::plan::ReleasePlan::Time { offset_ns } => (offset_ns, false),
            crate::plan::ReleasePlan::Sensor { .. } => (0, true),
        };
        let minor_ns = u64::from(plan.flight.minor_us()) * 1000;
        let script = TimingScript {
            nominal: recorded.epoch_ns.map(|epoch_ns| flight::script::Nominal { epoch_ns, minor_ns, offset_ns, by_state }),
            actuation_delay_ns: (plan.flight.vehicle.actuation_delay_s * 1e9).round() as u64,
            releases: logs.releases,
            frame_ends: logs.frame_ends,
            reads: logs.reads,
            drained: logs.drained,
            commands: logs.commands,
            states: logs.states,
            not_kept: recorded.batches_lost,
            ..TimingScript::default()
        };
        let digest = hex::encode(checkpoint.digest);
        let span_of = Span { through_frame: checkpoint.frame, digest: digest.clone() };
        let file = ScriptFile { mode: header.mode, flown_by: header.flown_by, trajectory_digest: digest, faults: header.faults, deadlines_us: header.deadlines_us, span: Some(span_of), script };
        Self::checked(dir, plan, file, custom, Some(span))
    }

    /// `file` of `plan`, if this program flies what flew it.
    fn checked(dir: &Path, plan: Plan, file: ScriptFile, custom: Arc<dyn Customisation>, recorded: Option<RecordedSpan>) -> Result<Self, ReplayRunError> {
        let bad = |e: String| ReplayRunError::Input(e);
        let config_path = dir.join("config.toml");
        if plan.flight.vehicle.actuation_delay_s <= 0.0 {
            return Err(bad(format!("{}: the run used latest actuation (the newest command at each tick, whenever it came): only scheduled actuation can be replayed", config_path.display())));
        }
        let this = FlownBy::of(&plan, custom.as_ref()).map_err(|e| bad(format!("{}: {e}", config_path.display())))?;
        this.can_fly(&file.flown_by).map_err(|why| bad(format!("{}: {why}", dir.display())))?;
        let faults = data_faults(&file.faults);
        Ok(Self { dir: dir.to_owned(), plan, file, faults, custom, recorded })
    }

    pub fn script(&self) -> &TimingScript {
        &self.file.script
    }

    /// Flies the run again on `script` with `answers`.
    pub fn fly(&self, script: &TimingScript, answers: Answers) -> Flown {
        let plan = &self.plan;
        // The trace is for the first difference from the run's own: the exact replay's only.
        let trace = (answers == Answers::Recorded).then(|| Trace::for_plan(&plan.flight));
        let sinks = (TrajectoryDigest::default(), (CostMeter::new(plan.flight.scenario.steady_from_s, plan.tick_s()), trace));
        let replayed = replay(&plan.flight, self.custom.as_ref(), sinks, self.faults.clone(), script, answers, plan.realtime.overrun_policy).expect("the run's own schedule was valid");
        let failsafe = replayed.tasks.failsafe().trip().map(|t| Trip { cause: t.cause.name(), cycle: t.cycle });
        let ((digest, (meter, trace)), ..) = replayed.tasks.into_parts();
        Flown { digest: digest.hex(), cost: meter.cost(), trace, failsafe, divergence: replayed.divergence, answered: replayed.answered }
    }

    /// The same flight with ideal timing: `sim`'s, with the run's data faults.
    pub fn ideal(&self) -> Flown {
        let plan = &self.plan;
        let sinks = (TrajectoryDigest::default(), (CostMeter::new(plan.flight.scenario.steady_from_s, plan.tick_s()), None));
        let tasks = flight::simulate_with(&plan.flight, self.custom.as_ref(), sinks, self.faults.clone(), &mut ()).expect("the run's own schedule was valid");
        let failsafe = tasks.failsafe().trip().map(|t| Trip { cause: t.cause.name(), cycle: t.cycle });
        let ((digest, (meter, trace)), ..) = tasks.into_parts();
        Flown { digest: digest.hex(), cost: meter.cost(), trace, failsafe, divergence: None, answered: None }
    }
}

/// The plan of the run in `dir`, from its `config.toml`.
fn plan_of(dir: &Path) -> Result<Plan, ReplayRunError> {
    let bad = |e: String| ReplayRunError::Input(e);
    let config_path = dir.join("config.toml");
    if !config_path.is_file() {
        return Err(bad(format!("{}: no config.toml: not the folder of a run (`executive run --out DIR`)", dir.display())));
    }
    let config = Config::from_file(&config_path).map_err(|e| bad(e.to_string()))?;
    Plan::new(config).map_err(|e| bad(format!("{}: {e}", config_path.display())))
}

/// A failsafe trip.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Trip {
    pub cause: &'static str,
    pub cycle: u64,
}

/// One flight of a run's plan.
#[derive(Debug)]
pub struct Flown {
    pub digest: String,
    pub cost: Cost,
    /// The exact replay's trace (its position task's rows), to find where it parts from the run's.
    pub trace: Option<Trace>,
    pub failsafe: Option<Trip>,
    pub divergence: Option<Divergence>,
    /// Derived answers: the script of what the flight did (see [`flight::replay::Replayed`]).
    pub answered: Option<TimingScript>,
}

/// Where the replay and the run part.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Difference {
    pub cycle: u64,
    pub what: String,
}

/// What the script holds, counted.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ScriptCounts {
    pub bytes: u64,
    pub releases: u64,
    pub deadline_misses: u64,
    pub skipped: u64,
    pub late_commands: u64,
    pub stale_reads: u64,
    pub late_disturbances: u64,
    pub late_releases_explained: u64,
}

impl ScriptCounts {
    fn of(s: &TimingScript, bytes: u64) -> Self {
        use scheduling::dispatch::flags;
        let count = |f: u32| s.releases.iter().filter(|r| r.flags & f != 0).count() as u64;
        Self {
            bytes,
            releases: s.releases.len() as u64,
            deadline_misses: count(flags::DEADLINE_MISS),
            skipped: count(flags::SKIPPED),
            late_commands: s.late_commands().count() as u64,
            stale_reads: s.reads.iter().filter(|&&c| c == flight::io::NO_CYCLE).count() as u64,
            late_disturbances: s.states.last().map_or(0, |x| x.late_disturbances),
            late_releases_explained: s.late.len() as u64,
        }
    }
}

/// The cost of the timing: ideal, measured (the replay), and measured − ideal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CostOfTiming {
    pub ideal: Cost,
    pub measured: Cost,
    pub delta: Cost,
}

/// The digests: the run's, the replay's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Digests {
    pub run: String,
    pub replayed: String,
    pub ideal: String,
}

/// The `replay --json` object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayReport {
    pub run_dir: String,
    pub mode: String,
    pub flown_by: FlownBy,
    pub digest_matches: bool,
    pub trajectory_digest: Digests,
    /// Where the replay could not follow the script, or its trajectory parts from the run's
    /// (`null`: neither).
    pub first_difference: Option<Difference>,
    /// Why the script cannot replay the run exactly (`null`: it is complete).
    pub incomplete: Option<String>,
    /// Whether the run ended with its outputs written; where not (killed, a power cut), the span
    /// its flight record holds was replayed, and `digest_matches` is over that span.
    pub complete: bool,
    /// The flight time replayed (s): the whole run's, or the recorded span's; and the run's
    /// planned flight.
    pub recorded_s: f64,
    pub planned_s: f64,
    pub script: ScriptCounts,
    pub failsafe: Option<Trip>,
    pub cost: CostOfTiming,
    pub by_cause: Option<by_cause::ByCause>,
    pub replay_s: f64,
}

/// The first row of the run's `trace.csv` whose position differs from `trace`'s, as a cycle.
fn first_trace_difference(dir: &Path, trace: &Trace, tick_s: f64) -> Option<Difference> {
    let text = std::fs::read_to_string(dir.join("trace.csv")).ok()?;
    for (row, line) in trace.rows.iter().zip(text.lines().skip(1)) {
        let cells: Vec<f64> = line.split(',').take(4).filter_map(|c| c.parse().ok()).collect();
        let [t, x, y, z] = cells[..] else { return None };
        let p = row.position;
        if (t, x, y, z) != (row.t, p.x, p.y, p.z) {
            let cycle = (t / tick_s).round() as u64;
            return Some(Difference { cycle, what: format!("the trajectories part by t = {t} s (the trace's rows are the position task's): the run was at ({x}, {y}, {z}), the replay at ({}, {}, {})", p.x, p.y, p.z) });
        }
    }
    None
}

/// Replays the run in `dir` and reports (see the module header), the cost by cause where
/// `by_cause` asks for it (a dozen more flights); `progress` hears each step.
pub fn replay_run(dir: &Path, custom: Arc<dyn Customisation>, by_cause: bool, mut progress: impl FnMut(&str)) -> Result<ReplayReport, ReplayRunError> {
    let started = std::time::Instant::now();
    let run = Run::load(dir, custom)?;
    let bytes = std::fs::metadata(dir.join(SCRIPT_FILE)).map_or(0, |m| m.len());
    progress("replaying the run on its timing script");
    let measured = run.fly(run.script(), Answers::Recorded);
    let ideal = run.ideal();
    let digest_matches = measured.digest == run.file.trajectory_digest;
    let first_difference = match &measured.divergence {
        Some(d) => Some(Difference { cycle: d.cycle, what: d.what.clone() }),
        None if !digest_matches => measured.trace.as_ref().and_then(|t| first_trace_difference(dir, t, run.plan.tick_s()))
            .or(Some(Difference { cycle: run.plan.ticks(), what: "the trajectories part, but not within the trace's rows: after its last row, or between rows it does not hold".into() })),
        None => None,
    };
    let by_cause = (by_cause && run.script().nominal.is_some()).then(|| {
        progress("replaying each cause's late releases on time");
        by_cause::by_cause(&run, &ideal.cost)
    });
    Ok(ReplayReport {
        run_dir: dir.display().to_string(),
        mode: run.file.mode.clone(),
        flown_by: run.file.flown_by.clone(),
        digest_matches,
        trajectory_digest: Digests { run: run.file.trajectory_digest.clone(), replayed: measured.digest.clone(), ideal: ideal.digest.clone() },
        first_difference,
        incomplete: run.script().incomplete(),
        complete: run.recorded.is_none_or(|r| r.run_ended),
        recorded_s: run.recorded.map_or(run.plan.duration_s(), |r| r.recorded_s),
        planned_s: run.recorded.map_or(run.plan.duration_s(), |r| r.planned_s),
        script: ScriptCounts::of(run.script(), bytes),
        failsafe: measured.failsafe,
        cost: CostOfTiming { ideal: ideal.cost, measured: measured.cost, delta: measured.cost.minus(&ideal.cost) },
        by_cause,
        replay_s: started.elapsed().as_secs_f64(),
    })
}

/// `replay`'s summary for a terminal.
pub fn summary(r: &ReplayReport) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let s = &r.script;
    let f = &r.flown_by;
    let _ = writeln!(out, "replay of {} ({} run of `{}`: {})", r.run_dir, r.mode, f.program, f.describe());
    if !r.complete {
        let _ = writeln!(out, "  the run did not finish: its flight record holds its first {:.1} s, replayed here", r.recorded_s);
    } else if r.recorded_s < r.planned_s {
        let _ = writeln!(out, "  its flight record lost batches: the first {:.1} s, which it holds whole, replayed here", r.recorded_s);
    }
    let _ = writeln!(out, "  {} releases, {} deadline misses, {} skipped, {} late commands, {} stale reads, {} late disturbance draws", s.releases, s.deadline_misses, s.skipped, s.late_commands, s.stale_reads, s.late_disturbances);
    let verdict = if r.digest_matches { "the run's, bit for bit".to_owned() } else { format!("NOT the run's ({} vs {})", &r.trajectory_digest.replayed[..12], &r.trajectory_digest.run[..12.min(r.trajectory_digest.run.len())]) };
    let _ = writeln!(out, "  trajectory digest: {verdict}");
    if let Some(d) = &r.first_difference {
        let _ = writeln!(out, "  first difference at cycle {}: {}", d.cycle, d.what);
    }
    if let Some(why) = &r.incomplete {
        let _ = writeln!(out, "  the script is incomplete: {why}");
    }
    if let Some(t) = &r.failsafe {
        let _ = writeln!(out, "  failsafe: {} at cycle {}", t.cause, t.cycle);
    }
    let c = &r.cost;
    let _ = writeln!(out, "  cost of the timing       ideal        measured     delta");
    let row = |out: &mut String, label: &str, f: &dyn Fn(&Cost) -> f64, unit: &str| {
        let _ = writeln!(out, "    {label:<20} {:>12.6} {:>12.6} {:>+12.3e} {unit}", f(&c.ideal), f(&c.measured), f(&c.delta));
    };
    row(&mut out, "RMSE 3D", &|k| k.rmse_m.norm, "m");
    if c.ideal.rmse_steady_m.is_some() {
        row(&mut out, "RMSE 3D, steady", &|k| k.rmse_steady_m.map_or(f64::NAN, |a| a.norm), "m");
    }
    row(&mut out, "max error 3D", &|k| k.max_err_m.norm, "m");
    row(&mut out, "ISE 3D", &|k| k.ise_m2s.norm, "m²·s");
    row(&mut out, "effort", &|k| k.effort_rad_s, "rad/s");
    if let Some(b) = &r.by_cause {
        out.push_str(&by_cause::summary(b));
    }
    let _ = writeln!(out, "  replayed in {:.2} s", r.replay_s);
    out
}

#[cfg(test)]
mod tests;
