//! How often will it miss: each task's release latency and response time, their tails fitted
//! after a real-time run ([`timing_tail`]: peaks over a threshold, a generalised Pareto fit, the
//! chance of exceeding the deadline and other bounds per release and per hour, pWCETs, and the
//! checks of the fit's assumptions with their caveats beside every figure).
//!
//! The fit reads the releases in their order, as the cycle logged them ([`SeriesLog`], allocated
//! before the cycle, up to [`SERIES_CAP`] releases a task); a longer run's tail comes from its
//! fixed histograms instead, and the checks that need the order say they could not run. A run's
//! folder keeps both (`releases.csv`, `histograms.csv`), so `executive tail RUN_DIR` refits it
//! later, with another threshold or other bounds.

use scheduling::bounded_log::BoundedLog;
use scheduling::dispatch::flags;
use scheduling::timing::{LatencyHistogram, TimingStats};
use scheduling::{ReleaseRecord, ScheduleTable, TimingSink};
use serde::Serialize;
use std::io::Write;
use std::path::Path;
use timing_tail::{Input, Options, TailReport, ThresholdRule};

/// Releases a task's log keeps, in order: ten minutes of a 1 kHz task (4.8 MB).
pub const SERIES_CAP: usize = 600_000;

/// The bound beside each task's deadline that every fit reports (µs): what a 1 kHz loop's next
/// tick is.
pub const DEFAULT_BOUND_US: f64 = 2000.0;

/// One release as the tail fit reads it (ns, saturated at 4.29 s).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timed {
    pub latency_ns: u32,
    pub response_ns: u32,
}

/// Every task's releases that ran, in order, up to [`SERIES_CAP`].
#[derive(Debug, Clone)]
pub struct SeriesLog {
    pub tasks: Vec<BoundedLog<Timed>>,
}

impl SeriesLog {
    /// Logs for `table`'s tasks, sized for `ticks` frames (none: `capacity_of` 0).
    pub fn new(table: &ScheduleTable, ticks: u64, keep: bool) -> Self {
        let capacity = |period_us: u32| if keep { ((ticks * u64::from(table.minor_us()) / u64::from(period_us)) as usize + 1).min(SERIES_CAP) } else { 0 };
        Self { tasks: table.tasks().iter().map(|t| BoundedLog::with_capacity(capacity(t.period_us))).collect() }
    }
}

impl TimingSink for SeriesLog {
    #[inline]
    fn record(&mut self, r: &ReleaseRecord) {
        if r.flags & flags::SKIPPED == 0 {
            let ns = |v: u64| u32::try_from(v).unwrap_or(u32::MAX);
            self.tasks[r.task].push(Timed { latency_ns: ns(r.start_ns.saturating_sub(r.release_ns)), response_ns: ns(r.end_ns.saturating_sub(r.release_ns)) });
        }
    }
}

/// One figure's values, as the fit takes them (µs).
#[derive(Debug, Clone, PartialEq)]
pub enum Samples {
    Series(Vec<f64>),
    Histogram(Vec<(f64, u64)>),
}

impl Samples {
    fn input(&self) -> Input<'_> {
        match self {
            Self::Series(s) => Input::Series(s),
            Self::Histogram(h) => Input::Histogram(h),
        }
    }

    /// A histogram's recorded values, in µs.
    pub fn of_histogram(h: &LatencyHistogram) -> Self {
        Self::Histogram(h.recorded().map(|(ns, n)| (ns as f64 / 1000.0, n)).collect())
    }
}

/// A figure's fit, or why there is none.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Fit {
    Fitted(Box<TailReport>),
    NotFitted { error: String },
}

impl Fit {
    pub fn report(&self) -> Option<&TailReport> {
        match self {
            Self::Fitted(r) => Some(r),
            Self::NotFitted { .. } => None,
        }
    }
}

/// A task's two tails.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskTail {
    pub release_latency_us: Fit,
    pub response_us: Fit,
}

/// What a task's fit needs to know of it.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskSamples {
    pub name: String,
    pub period_us: u32,
    pub deadline_us: u32,
    pub latency: Samples,
    pub response: Samples,
}

/// How to fit: the threshold (the crate's rule, or fixed), and the bounds beside the deadline.
#[derive(Debug, Clone, PartialEq)]
pub struct FitSettings {
    pub threshold_us: Option<f64>,
    pub bounds_us: Vec<f64>,
}

impl Default for FitSettings {
    fn default() -> Self {
        Self { threshold_us: None, bounds_us: vec![DEFAULT_BOUND_US] }
    }
}

fn fit(samples: &Samples, period_us: u32, deadline_us: f64, settings: &FitSettings) -> Fit {
    let options = Options { threshold: settings.threshold_us.map_or_else(ThresholdRule::default, |t| ThresholdRule::Fixed { threshold_us: t }), ..Options::default() };
    let releases_per_hour = 3.6e9 / f64::from(period_us);
    let bounds: Vec<f64> = settings.bounds_us.iter().copied().filter(|&b| b != deadline_us).collect();
    match timing_tail::analyse(samples.input(), releases_per_hour, deadline_us, &bounds, &options) {
        Ok(r) => Fit::Fitted(Box::new(r)),
        Err(e) => Fit::NotFitted { error: e.to_string() },
    }
}

/// The two tails of one task.
pub fn tail_of(t: &TaskSamples, settings: &FitSettings) -> TaskTail {
    let deadline = f64::from(t.deadline_us);
    TaskTail { release_latency_us: fit(&t.latency, t.period_us, deadline, settings), response_us: fit(&t.response, t.period_us, deadline, settings) }
}

/// Every task's samples after a run: its logged series where the log kept every release that
/// ran, its histograms otherwise.
pub fn samples_of(table: &ScheduleTable, series: &SeriesLog, stats: &TimingStats) -> Vec<TaskSamples> {
    table
        .tasks()
        .iter()
        .zip(&series.tasks)
        .zip(&stats.tasks)
        .map(|((spec, log), s)| {
            let complete = log.dropped == 0 && !log.entries().is_empty();
            let us = |f: fn(&Timed) -> u32| Samples::Series(log.entries().iter().map(|t| f64::from(f(t)) / 1000.0).collect());
            let (latency, response) = if complete {
                (us(|t| t.latency_ns), us(|t| t.response_ns))
            } else {
                (Samples::of_histogram(&s.release_latency), Samples::of_histogram(&s.response))
            };
            TaskSamples { name: spec.name.to_owned(), period_us: spec.period_us, deadline_us: spec.deadline_us, latency, response }
        })
        .collect()
}

/// `releases.csv` of a run folder: every release logged, in order.
pub fn write_releases(path: &Path, table: &ScheduleTable, series: &SeriesLog) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(w, "task,release_latency_ns,response_ns")?;
    for (spec, log) in table.tasks().iter().zip(&series.tasks) {
        for t in log.entries() {
            writeln!(w, "{},{},{}", spec.name, t.latency_ns, t.response_ns)?;
        }
    }
    w.flush()
}

/// `histograms.csv` of a run folder: each task's two histograms, their recorded values (ns) and
/// counts.
pub fn write_histograms(path: &Path, table: &ScheduleTable, stats: &TimingStats) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(w, "task,figure,value_ns,count")?;
    for (spec, s) in table.tasks().iter().zip(&stats.tasks) {
        for (figure, h) in [("release_latency", &s.release_latency), ("response", &s.response)] {
            for (ns, n) in h.recorded() {
                writeln!(w, "{},{figure},{ns},{n}", spec.name)?;
            }
        }
    }
    w.flush()
}

/// `tail.svg` (the attitude task's response time, or the first task's) and one
/// `tail-<task>-<figure>.svg` per fit, in `dir`.
pub fn write_plots(dir: &Path, samples: &[TaskSamples], tails: &[(String, TaskTail)]) -> std::io::Result<()> {
    for (t, (name, tail)) in samples.iter().zip(tails) {
        for (figure, s, fit) in [("release_latency", &t.latency, &tail.release_latency_us), ("response", &t.response, &tail.response_us)] {
            let (Some(report), Ok(empirical)) = (fit.report(), timing_tail::empirical_exceedance(s.input())) else { continue };
            let svg = timing_tail::svg(report, &empirical, f64::from(t.deadline_us));
            std::fs::write(dir.join(format!("tail-{name}-{figure}.svg")), &svg)?;
            let main = samples.iter().any(|x| x.name == "attitude");
            if figure == "response" && (name == "attitude" || (!main && std::ptr::eq(t, &samples[0]))) {
                std::fs::write(dir.join("tail.svg"), &svg)?;
            }
        }
    }
    Ok(())
}

/// The summary's lines: each task's response-time tail (the release latency's is in the JSON).
pub fn summary_lines(out: &mut String, tails: &[(&str, &TaskTail)]) {
    use std::fmt::Write as _;
    for (name, tail) in tails {
        match &tail.response_us {
            Fit::Fitted(r) => {
                for line in timing_tail::summary(name, "response", r).lines() {
                    let _ = writeln!(out, "  {line}");
                }
            }
            Fit::NotFitted { error } => {
                let _ = writeln!(out, "  {name} response tail: not fitted: {error}");
            }
        }
    }
}

/// The samples a run folder keeps: `releases.csv` where it holds every release the report
/// counts, else `histograms.csv`.
pub fn samples_from_folder(dir: &Path, report: &serde_json::Value) -> Result<Vec<TaskSamples>, String> {
    let read = |name: &str| std::fs::read_to_string(dir.join(name)).map_err(|e| format!("cannot read {}: {e}", dir.join(name).display()));
    let releases = read("releases.csv")?;
    let histograms = read("histograms.csv")?;
    let timing = report["timing"].as_object().ok_or_else(|| format!("{}: the report has no `timing` (a run's report.json?)", dir.display()))?;
    // The tasks are the entries of `timing` that have a period.
    timing
        .iter()
        .filter(|(_, t)| t.get("period_us").is_some())
        .map(|(name, t)| {
            let num = |key: &str| t[key].as_u64().ok_or_else(|| format!("report.json: timing.{name}.{key} is missing"));
            let (period_us, deadline_us) = (num("period_us")? as u32, num("deadline_us")? as u32);
            let ran = num("releases")? - num("skipped")?;
            let rows: Vec<(f64, f64)> = releases
                .lines()
                .skip(1)
                .filter_map(|l| {
                    let mut f = l.split(',');
                    (f.next()? == name).then(|| Some((f.next()?.parse::<f64>().ok()? / 1000.0, f.next()?.parse::<f64>().ok()? / 1000.0)))?
                })
                .collect();
            let (latency, response) = if rows.len() as u64 == ran && ran > 0 {
                (Samples::Series(rows.iter().map(|r| r.0).collect()), Samples::Series(rows.iter().map(|r| r.1).collect()))
            } else {
                let bins = |figure: &str| {
                    Samples::Histogram(
                        histograms
                            .lines()
                            .skip(1)
                            .filter_map(|l| {
                                let f: Vec<&str> = l.split(',').collect();
                                (f.len() == 4 && f[0] == name && f[1] == figure).then(|| Some((f[2].parse::<f64>().ok()? / 1000.0, f[3].parse().ok()?)))?
                            })
                            .collect(),
                    )
                };
                (bins("release_latency"), bins("response"))
            };
            Ok(TaskSamples { name: name.clone(), period_us, deadline_us, latency, response })
        })
        .collect()
}
