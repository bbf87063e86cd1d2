//! `executive compare A B`: two runs side by side, per figure A, B and B/A.
//!
//! For the question a bench user asks all day: did isolating a CPU, changing the governor, or
//! the new build make it better? The reports are read as JSON, not as this build's report type,
//! so a report written by an older build still compares; a figure one report lacks (a `sim`
//! report has no timing) shows as "-". Beside the microseconds, the attitude and
//! position tasks' weakly-hard profiles (misses in a row, and in any 10, 100, 1000 releases). Real-time reports' cause
//! tables are set side by side too. A run folder with a timing script is replayed
//! ([`crate::replay`]): what its timing cost the flight (3D RMSE, ISE, effort over ideal timing)
//! stands beside the microseconds, so a change to a bench is judged by what it does to the
//! flight; and its margins, where `executive margin --from` wrote them (`margin.json`). With
//! `--out`, the attitude task's release latency histograms of the two run folders
//! (`histogram.txt`) are drawn over each other.

use flight::tasks::Customisation;
use serde::Serialize;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A report to compare, and where it came from.
#[derive(Debug)]
pub struct Side {
    pub report_path: PathBuf,
    pub report: Value,
}

impl Side {
    /// Reads `path`: a `report.json`, or a run folder holding one (replayed with `custom`'s
    /// changes to the flight: this program's).
    pub fn load(label: &str, path: &Path, custom: &Arc<dyn Customisation>) -> Result<Self, String> {
        if path.is_dir() {
            crate::run_folder::check_complete(path).map_err(|why| format!("{label}: {why}"))?;
        }
        let report_path = if path.is_dir() { path.join("report.json") } else { path.to_path_buf() };
        let text = std::fs::read_to_string(&report_path).map_err(|e| format!("{label}: cannot read {}: {e}", report_path.display()))?;
        let report: Value = serde_json::from_str(&text).map_err(|e| format!("{label}: {} is not JSON: {e}", report_path.display()))?;
        if report.get("trajectory_digest").is_none() || report.get("metrics").is_none() {
            return Err(format!("{label}: {} is not a report of `executive run` or `sim` (no trajectory_digest or metrics)", report_path.display()));
        }
        let mut side = Self { report_path, report };
        if path.is_dir() {
            side.add_flight_cost(label, path, custom);
        }
        Ok(side)
    }

    /// The run folder's replay (`timing_cost`) and margins (`margins`, from `margin.json`), into
    /// the report, where the folder has them.
    fn add_flight_cost(&mut self, label: &str, dir: &Path, custom: &Arc<dyn Customisation>) {
        if dir.join(crate::replay::SCRIPT_FILE).is_file() {
            // Only the cost and the verdict show here: no cost by cause.
            match crate::replay::replay_run(dir, custom.clone(), false, |_| {}) {
                Ok(r) => self.report["timing_cost"] = serde_json::to_value(r).expect("the replay serialises"),
                Err(e) => realtime::diag!("compare: {label}: not replayed: {e}"),
            }
        }
        if let Ok(text) = std::fs::read_to_string(dir.join("margin.json")) {
            match serde_json::from_str::<Value>(&text) {
                Ok(m) => self.report["margins"] = m,
                Err(e) => realtime::diag!("compare: {label}: margin.json is not JSON: {e}"),
            }
        }
    }

    /// Whether its replay gave the run's trajectory: "bit for bit", "NOT", or "-" (not replayed).
    fn replayed(&self) -> &'static str {
        match self.report["timing_cost"]["digest_matches"].as_bool() {
            Some(true) => "bit for bit",
            Some(false) => "NOT bit for bit",
            None => "-",
        }
    }

    /// One line on what was run: mode, release, scenario, controller, duration.
    fn describe(&self) -> String {
        let r = &self.report;
        let text = |key: &str| r[key].as_str().unwrap_or("-").to_owned();
        let mode = r["mode"].as_str().unwrap_or("sim");
        let release = r["timing"]["release"].as_str().map_or(String::new(), |k| format!(", {k} release"));
        let disturbed = if r["disturbance"] == true { ", disturbed" } else { "" };
        let duration = r["duration_s"].as_f64().map_or("-".to_owned(), |d| format!("{d} s"));
        format!("{mode}{release}, {}/{}{disturbed}, {duration}", text("scenario"), text("controller"))
    }
}

/// One compared figure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    pub figure: String,
    pub a: Option<f64>,
    pub b: Option<f64>,
    /// B / A, where both are there and A is not 0.
    pub ratio: Option<f64>,
}

#[derive(Debug, Serialize)]
pub struct Comparison {
    pub a: String,
    pub b: String,
    pub a_run: String,
    pub b_run: String,
    /// Whether the two flew the same trajectory, bit for bit.
    pub same_trajectory: bool,
    /// Whether each run's replay gave its trajectory bit for bit ("-": not replayed).
    pub a_replayed: &'static str,
    pub b_replayed: &'static str,
    pub figures: Vec<Row>,
    /// The late releases of each likeliest cause (real-time reports with the cause sampler).
    pub causes: Vec<Row>,
    /// The fitted tails' chance per release of exceeding each bound (real-time reports).
    pub tails: Vec<Row>,
}

/// The figures compared: a label and where the value sits in a report.
fn figures() -> Vec<(String, Vec<&'static str>)> {
    let mut list = vec![("speed (x real time)".to_owned(), vec!["speed_x_realtime"])];
    for task in ["attitude", "position"] {
        for (what, key) in [("release latency", "release_latency_us"), ("response", "response_us")] {
            for (stat, name) in [("p50", "p50"), ("p99", "p99"), ("p99.9", "p999"), ("max", "max")] {
                list.push((format!("{task} {what} {stat} (µs)"), vec!["timing", task, key, name]));
            }
        }
        list.push((format!("{task} exec p99 (µs)"), vec!["timing", task, "exec_us", "p99"]));
        for count in ["releases", "deadline_misses", "skipped"] {
            list.push((format!("{task} {}", count.replace('_', " ")), vec!["timing", task, count]));
        }
        list.push((format!("{task} misses in a row, most"), vec!["timing", task, "weakly_hard", "max_consecutive_misses"]));
        const WINDOW_INDEX: [&str; scheduling::weakly_hard::WINDOWS.len()] = ["0", "1", "2"];
        for (i, k) in WINDOW_INDEX.into_iter().zip(scheduling::weakly_hard::WINDOWS) {
            list.push((format!("{task} misses in any {k} releases, most"), vec!["timing", task, "weakly_hard", "windows", i, "max_misses"]));
        }
    }
    for (what, key) in [("state -> command", "state_to_command_us"), ("sensor -> actuator", "sensor_to_actuator_us")] {
        for stat in ["p50", "p99"] {
            list.push((format!("{what} {stat} (µs)"), vec!["timing", key, stat]));
        }
    }
    for (what, path) in [
        ("frames skipped", vec!["timing", "frames_skipped"]),
        ("frames run late", vec!["timing", "frames_run_late"]),
        ("sensor spin (ms/s)", vec!["timing", "sensor_spin_ms_per_s"]),
        ("late commands", vec!["actuation", "late_commands"]),
    ] {
        list.push((what.to_owned(), path));
    }
    for (what, figure) in [("3D RMSE", "rmse_m"), ("steady 3D RMSE", "rmse_steady_m"), ("max error 3D", "max_err_m")] {
        list.push((format!("timing cost: {what} over ideal (m)"), vec!["timing_cost", "cost", "delta", figure, "3d"]));
    }
    list.push(("timing cost: ISE 3D over ideal (m²·s)".to_owned(), vec!["timing_cost", "cost", "delta", "ise_m2s", "3d"]));
    list.push(("timing cost: rotor effort over ideal (rad/s)".to_owned(), vec!["timing_cost", "cost", "delta", "effort_rad_s"]));
    for (what, path) in [
        ("delay margin, measured (ms)", vec!["margins", "delay_margin_ms", "measured"]),
        ("delay margin, linearised (ms)", vec!["margins", "delay_margin_ms", "linearised"]),
        ("burst margin, hold (frames)", vec!["margins", "burst", "hold", "margin_frames"]),
        ("burst margin, zero (frames)", vec!["margins", "burst", "zero", "margin_frames"]),
        ("jitter margin (x measured latency)", vec!["margins", "jitter_margin", "factor"]),
    ] {
        list.push((what.to_owned(), path));
    }
    list
}

/// The flight metrics either report has (they differ by scenario: settling times for the
/// set-point, tracking errors for the helix), as label and path, A's order first.
fn metrics<'a>(a: &'a Value, b: &'a Value) -> Vec<(String, Vec<&'a str>)> {
    let mut list: Vec<(String, Vec<&str>)> = Vec::new();
    for report in [a, b] {
        for (metric, value) in report["metrics"].as_object().into_iter().flatten() {
            let paths: Vec<(String, Vec<&str>)> = match value.as_object() {
                Some(parts) => parts.keys().map(|part| (format!("{metric} {part}"), vec!["metrics", metric.as_str(), part.as_str()])).collect(),
                None => vec![(metric.clone(), vec!["metrics", metric.as_str()])],
            };
            for entry in paths {
                if !list.iter().any(|(label, _)| *label == entry.0) {
                    list.push(entry);
                }
            }
        }
    }
    list
}

/// Per cause, the late releases of each report: 0 where a report with a cause table lacks that
/// cause, none where it has no table. The total first.
fn causes(a: &Value, b: &Value) -> Vec<Row> {
    let tables = [a, b].map(|r| r["timing"]["causes"].as_object().map(|c| (c["late_releases"].as_f64(), c["table"].as_array().cloned().unwrap_or_default())));
    if tables.iter().all(Option::is_none) {
        return Vec::new();
    }
    let count = |side: usize, cause: &str| {
        tables[side].as_ref().map(|(_, rows)| rows.iter().find(|r| r["cause"] == cause).and_then(|r| r["count"].as_f64()).unwrap_or(0.0))
    };
    let mut names: Vec<String> = Vec::new();
    for (_, rows) in tables.iter().flatten() {
        for name in rows.iter().filter_map(|r| r["cause"].as_str()) {
            if !names.iter().any(|n| n == name) {
                names.push(name.to_owned());
            }
        }
    }
    let row = |figure: String, a: Option<f64>, b: Option<f64>| Row { figure, a, b, ratio: a.zip(b).filter(|(a, _)| *a != 0.0).map(|(a, b)| b / a) };
    let total = |side: usize| tables[side].as_ref().and_then(|t| t.0);
    std::iter::once(row("late releases".into(), total(0), total(1))).chain(names.into_iter().map(|n| row(n.clone(), count(0, &n), count(1, &n)))).collect()
}

/// Per task and figure, the tail fits' probability of exceeding each bound, per release: the
/// deadline and the other bounds either report fitted.
fn tails(a: &Value, b: &Value) -> Vec<Row> {
    let mut rows = Vec::new();
    let tasks = |r: &Value| r["timing"].as_object().map(|t| t.iter().filter(|(_, v)| v.get("tail").is_some()).map(|(k, _)| k.clone()).collect::<Vec<_>>()).unwrap_or_default();
    let mut names = tasks(a);
    names.extend(tasks(b).into_iter().filter(|n| !names.contains(n)).collect::<Vec<_>>());
    for task in names {
        for figure in ["response_us", "release_latency_us"] {
            let exceedances = |r: &Value| r["timing"][task.as_str()]["tail"][figure]["exceedance"].as_array().cloned().unwrap_or_default();
            let (ea, eb) = (exceedances(a), exceedances(b));
            let mut bounds: Vec<f64> = ea.iter().chain(&eb).filter_map(|e| e["bound_us"].as_f64()).collect();
            bounds.sort_by(f64::total_cmp);
            bounds.dedup();
            for bound in bounds {
                let p = |e: &[Value]| e.iter().find(|x| x["bound_us"].as_f64() == Some(bound)).and_then(|x| x["p_per_release"].as_f64());
                let (pa, pb) = (p(&ea), p(&eb));
                rows.push(Row { figure: format!("{task} {figure} P(> {bound} µs)"), a: pa, b: pb, ratio: pa.zip(pb).filter(|(a, _)| *a != 0.0).map(|(a, b)| b / a) });
            }
        }
    }
    rows
}

/// The value at `path`; a key that is a number indexes an array.
fn at<'a>(v: &'a Value, path: &[&str]) -> &'a Value {
    path.iter().fold(v, |v, key| match (v, key.parse::<usize>()) {
        (Value::Array(items), Ok(i)) => items.get(i).unwrap_or(&Value::Null),
        _ => &v[*key],
    })
}

pub fn compare(a: &Side, b: &Side) -> Comparison {
    let figures = figures()
        .into_iter()
        .chain(metrics(&a.report, &b.report))
        .filter_map(|(figure, path)| {
            let (va, vb) = (at(&a.report, &path).as_f64(), at(&b.report, &path).as_f64());
            (va.is_some() || vb.is_some()).then(|| Row { figure, a: va, b: vb, ratio: va.zip(vb).filter(|(a, _)| *a != 0.0).map(|(a, b)| b / a) })
        })
        .collect();
    Comparison {
        a: a.report_path.display().to_string(),
        b: b.report_path.display().to_string(),
        a_run: a.describe(),
        b_run: b.describe(),
        same_trajectory: a.report["trajectory_digest"] == b.report["trajectory_digest"],
        a_replayed: a.replayed(),
        b_replayed: b.replayed(),
        figures,
        causes: causes(&a.report, &b.report),
        tails: tails(&a.report, &b.report),
    }
}

/// The comparison as a table.
pub fn table(c: &Comparison) -> String {
    let number = |v: Option<f64>| {
        v.map_or("-".to_owned(), |v| match v {
            _ if v.fract() == 0.0 && v.abs() < 1e12 => format!("{v:.0}"),
            _ if v.abs() < 0.01 => format!("{v:.2e}"),
            _ => format!("{v:.3}"),
        })
    };
    let mut out = format!("A: {} ({})\nB: {} ({})\n", c.a, c.a_run, c.b, c.b_run);
    out += &format!("trajectory: {}\n", if c.same_trajectory { "the same, bit for bit" } else { "different" });
    if (c.a_replayed, c.b_replayed) != ("-", "-") {
        out += &format!("replayed on its timing script: A {}, B {}\n", c.a_replayed, c.b_replayed);
    }
    out += &format!("{:<44} {:>12} {:>12} {:>8}\n", "figure", "A", "B", "B/A");
    let rows = |out: &mut String, rows: &[Row]| {
        for r in rows {
            *out += &format!("{:<44} {:>12} {:>12} {:>8}\n", r.figure, number(r.a), number(r.b), r.ratio.map_or("-".to_owned(), |x| format!("{x:.2}")));
        }
    };
    rows(&mut out, &c.figures);
    if !c.causes.is_empty() {
        out += "late releases by likeliest cause:\n";
        rows(&mut out, &c.causes);
    }
    if !c.tails.is_empty() {
        out += "how often it will miss (fitted tail, per release; the fits' caveats are in each report):\n";
        for r in &c.tails {
            let p = |v: Option<f64>| v.map_or("-".to_owned(), |v| format!("{v:.2e}"));
            out += &format!("{:<44} {:>12} {:>12} {:>8}\n", r.figure, p(r.a), p(r.b), r.ratio.map_or("-".to_owned(), |x| format!("{x:.2}")));
        }
    }
    out
}

/// The first task's column of a `histogram.txt` (cyclictest's layout): count per microsecond.
fn first_column(path: &Path) -> Result<Vec<(u32, u64)>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e} (`executive run --out` writes it)", path.display()))?;
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let mut fields = l.split_whitespace();
            let bucket = fields.next().and_then(|f| f.parse().ok());
            let count = fields.next().and_then(|f| f.parse().ok());
            bucket.zip(count).ok_or_else(|| format!("{}: not a histogram line: {l:?}", path.display()))
        })
        .collect()
}

/// Writes `compare.svg` into `dir`: the two runs' attitude release latency histograms, overlaid.
pub fn write_plot(dir: &Path, a: &Side, b: &Side) -> Result<PathBuf, String> {
    let histogram = |s: &Side| first_column(&s.report_path.with_file_name("histogram.txt"));
    let series = [("A", histogram(a)?), ("B", histogram(b)?)];
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let path = dir.join("compare.svg");
    crate::jitter::plot_histograms(&path, "attitude release latency: A against B", &series).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn side(report: Value) -> Side {
        Side { report_path: PathBuf::from("r/report.json"), report }
    }

    #[test]
    fn each_figure_is_compared_as_b_over_a_and_a_missing_one_shows_on_its_side_only() {
        let a = side(json!({"trajectory_digest": "x", "metrics": {"rmse_m": {"x": 0.2}}, "mode": "realtime",
            "timing": {"attitude": {"release_latency_us": {"p99": 40.0}, "deadline_misses": 0}}}));
        let b = side(json!({"trajectory_digest": "x", "metrics": {"rmse_m": {"x": 0.1}}}));
        let c = compare(&a, &b);
        let row = |name: &str| c.figures.iter().find(|r| r.figure == name).unwrap_or_else(|| panic!("no {name}")).clone();
        assert_eq!(row("rmse_m x"), Row { figure: "rmse_m x".into(), a: Some(0.2), b: Some(0.1), ratio: Some(0.5) });
        assert_eq!(row("attitude release latency p99 (µs)"), Row { figure: "attitude release latency p99 (µs)".into(), a: Some(40.0), b: None, ratio: None });
        assert_eq!(row("attitude deadline misses").ratio, None, "no ratio to a zero");
        assert!(c.figures.iter().all(|r| r.a.is_some() || r.b.is_some()), "figures neither has are left out");
        assert!(c.same_trajectory);
        assert!(table(&c).contains("sim, -/-, -"), "{}", table(&c));
        assert!(c.causes.is_empty(), "neither has a cause table");
    }

    #[test]
    fn the_cause_tables_are_set_side_by_side_with_a_missing_cause_counted_as_none() {
        let report = |late: u64, table: Value| json!({"trajectory_digest": "x", "metrics": {}, "timing": {"causes": {"late_releases": late, "table": table}}});
        let a = side(report(10, json!([{"cause": "steal", "count": 8}, {"cause": "unexplained", "count": 2}])));
        let b = side(report(4, json!([{"cause": "preempted by kworker/1:0", "count": 4}])));
        let c = compare(&a, &b);
        let rows: Vec<(&str, Option<f64>, Option<f64>)> = c.causes.iter().map(|r| (r.figure.as_str(), r.a, r.b)).collect();
        assert_eq!(rows, [("late releases", Some(10.0), Some(4.0)), ("steal", Some(8.0), Some(0.0)), ("unexplained", Some(2.0), Some(0.0)), ("preempted by kworker/1:0", Some(0.0), Some(4.0))]);
        assert_eq!(c.causes[0].ratio, Some(0.4));
        assert!(table(&c).contains("late releases by likeliest cause:"), "{}", table(&c));
        // A report without the sampler has no counts to set beside the other's.
        let sim = side(json!({"trajectory_digest": "x", "metrics": {}}));
        assert_eq!(compare(&a, &sim).causes[1], Row { figure: "steal".into(), a: Some(8.0), b: None, ratio: None });
    }

    #[test]
    fn the_tails_chances_of_a_miss_are_set_side_by_side_per_task_figure_and_bound() {
        let report = |p: f64| json!({"trajectory_digest": "x", "metrics": {}, "timing": {"attitude": {"tail": {"response_us": {"exceedance": [{"bound_us": 500.0, "p_per_release": p}, {"bound_us": 2000.0, "p_per_release": p / 10.0}]}}}}});
        let side = |r: Value| Side { report_path: PathBuf::from("r.json"), report: r };
        let c = compare(&side(report(1e-3)), &side(report(5e-4)));
        let rows: Vec<(&str, Option<f64>)> = c.tails.iter().map(|r| (r.figure.as_str(), r.ratio)).collect();
        assert_eq!(rows, [("attitude response_us P(> 500 µs)", Some(0.5)), ("attitude response_us P(> 2000 µs)", Some(0.5))]);
        assert!(table(&c).contains("how often it will miss"));
        let sim = side(json!({"trajectory_digest": "x", "metrics": {}}));
        assert_eq!(compare(&side(report(1e-3)), &sim).tails[0].b, None, "a report without a fit shows -");
    }

    #[test]
    fn what_the_timing_cost_and_the_margins_stand_beside_the_microseconds() {
        let report = |delta: f64, matches: bool, jitter: f64| {
            json!({"trajectory_digest": "x", "metrics": {},
                "timing_cost": {"digest_matches": matches, "cost": {"delta": {"rmse_m": {"3d": delta}, "effort_rad_s": 2.0}}},
                "margins": {"delay_margin_ms": {"measured": 34.5, "linearised": 94.0}, "jitter_margin": {"factor": jitter}}})
        };
        let c = compare(&side(report(1e-4, true, 8.0)), &side(report(4e-4, false, 2.0)));
        let row = |name: &str| c.figures.iter().find(|r| r.figure == name).unwrap_or_else(|| panic!("no {name}")).clone();
        assert_eq!(row("timing cost: 3D RMSE over ideal (m)").ratio, Some(4.0));
        assert_eq!(row("jitter margin (x measured latency)").ratio, Some(0.25));
        assert_eq!(row("delay margin, linearised (ms)").b, Some(94.0));
        let t = table(&c);
        assert!(t.contains("replayed on its timing script: A bit for bit, B NOT bit for bit"), "{t}");
        assert!(t.contains("1.00e-4"), "small costs keep their digits: {t}");
        let sim = side(json!({"trajectory_digest": "x", "metrics": {}}));
        assert!(!table(&compare(&sim, &sim)).contains("replayed"), "reports without a replay say nothing of one");
    }
}
