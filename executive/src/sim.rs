//! One in-process run, start to finish, and its report: the `sim` subcommand's engine and the
//! unit that `reproduce` repeats. The flight itself is the flight crate's, through the same
//! dispatcher and schedule as every run ([`flight::simulate`]).

use crate::plan::Plan;
use flight::sample::FlightSink;
use flight::sinks::{FlightMetrics, Trace, TrajectoryDigest, axes};
use flight::tasks::{BuiltIn, Customisation, TaskSetError};
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

/// Settling time per axis and total (s); `None` ("null") for an axis that never settles.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Settling {
    pub x: Option<f64>,
    pub y: Option<f64>,
    pub z: Option<f64>,
    pub total: Option<f64>,
}

/// A value per axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Xyz {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl From<[f64; 3]> for Xyz {
    fn from([x, y, z]: [f64; 3]) -> Self {
        Self { x, y, z }
    }
}

/// Flight metrics as the reproduction defines them (docs/reproduction.md): settling for the
/// set-point, error statistics for the helix.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Metrics {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub settling_s: Option<Settling>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rmse_m: Option<Xyz>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rmse_steady_m: Option<Xyz>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_err_m: Option<Xyz>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_err_steady_m: Option<Xyz>,
    /// The steady window's start (s), for labelling.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub steady_from_s: Option<f64>,
}

/// The `sim --json` object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimReport {
    pub scenario: &'static str,
    pub controller: &'static str,
    /// The attitude law under it: `cascade-pid`, or a user's.
    pub attitude_controller: &'static str,
    /// The boundary function that replaced sgn(s).
    pub boundary: &'static str,
    pub disturbance: bool,
    pub seed: u64,
    pub duration_s: f64,
    /// λ per axis, for the SMC.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub smc_lambda: Option<Xyz>,
    pub metrics: Metrics,
    pub trajectory_digest: String,
    /// What a user's own tasks found, by task and figure.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub task_figures: BTreeMap<&'static str, BTreeMap<&'static str, f64>>,
    /// The estimators' account (`null`: flown on the truth).
    pub estimation: Option<EstimationCounts>,
}

/// What the estimators did with the position sensor's fixes over a flight.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct EstimationCounts {
    pub fixes_applied: u64,
    pub fixes_rejected: u64,
    /// Ticks the position estimator never saw (its ring was full; none where the plan's checks
    /// held).
    pub ticks_dropped: u64,
}

impl EstimationCounts {
    pub fn of(e: &flight::estimation::Estimation) -> Self {
        Self { fixes_applied: e.fixes_applied, fixes_rejected: e.fixes_rejected, ticks_dropped: e.ticks_dropped }
    }
}

/// A user's tasks' figures, as reports carry them (tasks with none left out).
pub fn figures_of(tasks: &[(&'static str, Vec<(&'static str, f64)>)]) -> BTreeMap<&'static str, BTreeMap<&'static str, f64>> {
    tasks.iter().filter(|(_, f)| !f.is_empty()).map(|(name, f)| (*name, f.iter().copied().collect())).collect()
}

/// A finished run: the report, and the trace when one was asked for.
#[derive(Debug, Clone)]
pub struct SimOutcome {
    pub report: SimReport,
    pub trace: Option<Trace>,
}

/// Builds the metrics block from what the metrics sink gathered.
pub fn metrics_of(plan: &Plan, m: &FlightMetrics) -> Metrics {
    let settling_s = m.settling.as_ref().map(|s| {
        let (a, total) = s.result();
        Settling { x: a.x, y: a.y, z: a.z, total }
    });
    let helix = settling_s.is_none();
    let pick = |v: Option<controllers::AxisError<f64>>| v.filter(|_| helix).map(|a| Xyz::from(axes(a)));
    Metrics {
        settling_s,
        rmse_m: pick(m.whole.rmse()),
        rmse_steady_m: pick(m.steady.rmse()),
        max_err_m: pick(m.whole.max_abs()),
        max_err_steady_m: pick(m.steady.max_abs()),
        steady_from_s: helix.then_some(plan.flight.scenario.steady_from_s),
    }
}

/// The report fields that describe what was flown (everything but the results); `controller`
/// names the position law flown.
pub fn report_of(plan: &Plan, (controller, attitude_controller): (&'static str, &'static str), metrics: Metrics, trajectory_digest: String) -> SimReport {
    let smc = controller == crate::config::ControllerKind::Smc.name();
    SimReport {
        scenario: plan.choices.scenario.name(),
        controller,
        attitude_controller,
        boundary: plan.choices.boundary.name(),
        disturbance: plan.flight.disturbance.enabled,
        seed: plan.flight.disturbance.seed,
        duration_s: plan.duration_s(),
        smc_lambda: smc.then(|| Xyz::from(plan.smc_lambda)),
        metrics,
        trajectory_digest,
        task_figures: BTreeMap::new(),
        estimation: None,
    }
}

/// The sinks of an in-process run: the digest, the metrics, and the trace when one is asked for
/// (empty otherwise: it reserves nothing).
pub type SimSinks = (TrajectoryDigest, (FlightMetrics, Trace));

/// The sinks for `plan`.
pub fn sinks_for(plan: &Plan, with_trace: bool) -> SimSinks {
    let trace = if with_trace { Trace::for_plan(&plan.flight) } else { Trace::default() };
    (TrajectoryDigest::default(), (FlightMetrics::new(&plan.flight), trace))
}

/// Flies `plan` in-process, in virtual time, and reports.
pub fn simulate(plan: &Plan, with_trace: bool) -> SimOutcome {
    simulate_custom(plan, &BuiltIn, with_trace).expect("a plan's own schedule was validated with it")
}

/// [`simulate`], with a user's position law and tasks.
pub fn simulate_custom(plan: &Plan, custom: &dyn Customisation, with_trace: bool) -> Result<SimOutcome, TaskSetError> {
    let trace = if with_trace { Trace::for_plan(&plan.flight) } else { Trace::default() };
    let (report, trace) = simulate_into(plan, custom, trace)?;
    Ok(SimOutcome { report, trace: with_trace.then_some(trace) })
}

/// [`simulate_custom`], its trace written row by row into `trace.csv` at `csv` as the flight
/// goes: a flight of any length in a few megabytes.
pub fn simulate_to_csv(plan: &Plan, custom: &dyn Customisation, csv: &Path) -> Result<SimReport, String> {
    let file = std::fs::File::create(csv).map_err(|e| format!("cannot write {}: {e}", csv.display()))?;
    let mut w = std::io::BufWriter::new(file);
    writeln!(w, "{}", flight::trace_line::HEADER).map_err(|e| format!("cannot write {}: {e}", csv.display()))?;
    let (report, out) = simulate_into(plan, custom, CsvTrace { w, error: None }).map_err(|e| e.to_string())?;
    let CsvTrace { mut w, error } = out;
    error.map_or_else(|| w.flush(), Err).map_err(|e| format!("cannot write {}: {e}", csv.display()))?;
    Ok(report)
}

/// Flies `plan` in-process with `trace` beside the digest and the metrics; the report and the
/// trace.
fn simulate_into<T: FlightSink>(plan: &Plan, custom: &dyn Customisation, trace: T) -> Result<(SimReport, T), TaskSetError> {
    let sinks = (TrajectoryDigest::default(), (FlightMetrics::new(&plan.flight), trace));
    let tasks = flight::simulate(&plan.flight, custom, sinks, &mut ())?;
    let laws = (tasks.position_law(), tasks.attitude_law());
    let task_figures = figures_of(&tasks.task_figures());
    let estimation = tasks.estimation().map(EstimationCounts::of);
    let ((digest, (metrics, trace)), _, _) = tasks.into_parts();
    Ok((SimReport { task_figures, estimation, ..report_of(plan, laws, metrics_of(plan, &metrics), digest.hex()) }, trace))
}

/// The trace's rows, printed into `trace.csv` as they come (the first write error kept, and no
/// row after it).
struct CsvTrace {
    w: std::io::BufWriter<std::fs::File>,
    error: Option<std::io::Error>,
}

impl FlightSink for CsvTrace {
    fn record(&mut self, sample: &flight::sample::Sample<'_>) {
        if self.error.is_none()
            && let Some(row) = flight::sinks::TraceRow::of(sample)
            && let Err(e) = flight::trace_line::TraceLine::of(&row).write_csv(&mut self.w)
        {
            self.error = Some(e);
        }
    }
}

fn secs(v: Option<f64>) -> String {
    v.map_or_else(|| "never".to_owned(), |s| format!("{s:.3} s"))
}

/// The readable summary of one run.
pub fn summary(r: &SimReport) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{} | {} ({} boundary) over {} | disturbance {} | seed {} | {} s",
        r.scenario,
        r.controller,
        r.boundary,
        r.attitude_controller,
        if r.disturbance { "on" } else { "off" },
        r.seed,
        r.duration_s
    );
    if let Some(l) = r.smc_lambda {
        let _ = writeln!(out, "  smc λ           x {:.4}  y {:.4}  z {:.4}", l.x, l.y, l.z);
    }
    let m = &r.metrics;
    if let Some(s) = m.settling_s {
        let _ = writeln!(
            out,
            "  settling (5 %)  x {}  y {}  z {}  total {}",
            secs(s.x),
            secs(s.y),
            secs(s.z),
            secs(s.total)
        );
    }
    let row = |out: &mut String, label: &str, v: Option<Xyz>| {
        if let Some(v) = v {
            let _ = writeln!(out, "  {label:<22} x {:.4}  y {:.4}  z {:.4}", v.x, v.y, v.z);
        }
    };
    let steady = m.steady_from_s.unwrap_or_default();
    row(&mut out, "RMSE (m), whole run", m.rmse_m);
    row(&mut out, &format!("RMSE (m), t ≥ {steady} s"), m.rmse_steady_m);
    row(&mut out, "max |e| (m), whole run", m.max_err_m);
    row(&mut out, &format!("max |e| (m), t ≥ {steady} s"), m.max_err_steady_m);
    for (task, figures) in &r.task_figures {
        let shown: Vec<String> = figures.iter().map(|(k, v)| format!("{k} {v:.4}")).collect();
        let _ = writeln!(out, "  task {task}: {}", shown.join(", "));
    }
    if let Some(e) = r.estimation {
        let _ = writeln!(out, "  estimators      {} fixes fused, {} refused, {} ticks dropped", e.fixes_applied, e.fixes_rejected, e.ticks_dropped);
    }
    let _ = writeln!(out, "  trajectory digest {}", r.trajectory_digest);
    out
}
