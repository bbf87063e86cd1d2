//! Timing outputs of a run folder: a cyclictest-style histogram file (one row per microsecond
//! of release latency, one column per task) and a jitter plot of the same histograms.

use scheduling::ScheduleTable;
use scheduling::timing::TimingStats;
use plotters::prelude::*;
use std::io::Write;
use std::path::Path;

/// Microsecond buckets written; later latencies land in the last bucket (the overflow).
const BUCKETS: usize = 2000;

/// Writes `histogram.txt` in cyclictest's `-h` layout.
pub fn write_histogram(path: &Path, timing: &TimingStats, table: &ScheduleTable) -> std::io::Result<()> {
    let tasks = table.tasks();
    let columns: Vec<Vec<u64>> = timing.tasks.iter().map(|t| t.release_latency.per_microsecond(BUCKETS)).collect();
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(w, "# release latency histogram, 1 µs buckets; columns: {}", tasks.iter().map(|t| t.name).collect::<Vec<_>>().join(" "))?;
    writeln!(w, "# Histogram")?;
    for us in 0..BUCKETS - 1 {
        if columns.iter().all(|c| c[us] == 0) {
            continue;
        }
        write!(w, "{us:06}")?;
        for c in &columns {
            write!(w, " {:06}", c[us])?;
        }
        writeln!(w)?;
    }
    let stat = |f: &dyn Fn(&scheduling::timing::Distribution) -> f64| -> String {
        timing
            .tasks
            .iter()
            .map(|t| t.release_latency.distribution().map_or_else(|| "-".to_owned(), |d| format!("{:05}", f(&d).round() as u64)))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let totals: Vec<String> = timing.tasks.iter().map(|t| format!("{:09}", t.release_latency.count())).collect();
    writeln!(w, "# Total: {}", totals.join(" "))?;
    writeln!(w, "# Min Latencies: {}", stat(&|d| d.min))?;
    writeln!(w, "# Avg Latencies: {}", stat(&|d| d.avg))?;
    writeln!(w, "# Max Latencies: {}", stat(&|d| d.max))?;
    let overflows: Vec<String> = columns.iter().map(|c| format!("{:05}", c[BUCKETS - 1])).collect();
    writeln!(w, "# Histogram Overflows: {}", overflows.join(" "))?;
    w.flush()
}

/// Writes `jitter.svg`: the release latency histogram of every task, counts on a log scale.
pub fn write_plot(path: &Path, timing: &TimingStats, table: &ScheduleTable) -> Result<(), String> {
    let series: Vec<(&str, Vec<(u32, u64)>)> = timing
        .tasks
        .iter()
        .zip(table.tasks())
        .map(|(t, spec)| {
            let column = t.release_latency.per_microsecond(BUCKETS);
            (spec.name, column.iter().enumerate().filter(|(_, n)| **n > 0).map(|(us, n)| (us as u32, *n)).collect())
        })
        .collect();
    plot_histograms(path, "release latency (start − release) per task", &series)
}

/// Draws latency histograms over each other (bars per microsecond, counts on a log scale): one
/// series per label, each a list of (µs, count).
pub fn plot_histograms(path: &Path, caption: &str, series: &[(&str, Vec<(u32, u64)>)]) -> Result<(), String> {
    let last = series.iter().flat_map(|(_, c)| c.iter().map(|(us, _)| *us)).max().unwrap_or(10).max(10);
    let peak = series.iter().flat_map(|(_, c)| c.iter().map(|(_, n)| *n)).max().unwrap_or(1).max(1);
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        let root = SVGBackend::new(path, (960, 480)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(caption, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(60)
            .build_cartesian_2d(0f64..f64::from(last + 1), (0.8f64..peak as f64 * 2.0).log_scale())?;
        chart.configure_mesh().x_desc("latency (µs)").y_desc("releases").draw()?;
        let colors = [RGBColor(220, 50, 32), RGBColor(0, 90, 181)];
        for (i, (label, column)) in series.iter().enumerate() {
            let color = colors[i % colors.len()];
            let bars = column.iter().filter(|(_, n)| *n > 0).map(|&(us, n)| Rectangle::new([(f64::from(us), 0.8), (f64::from(us) + 0.9, n as f64)], color.mix(0.5).filled()));
            chart.draw_series(bars)?.label(*label).legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], color.mix(0.5).filled()));
        }
        chart.configure_series_labels().border_style(BLACK).background_style(WHITE.mix(0.8)).draw()?;
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| e.to_string())
}
