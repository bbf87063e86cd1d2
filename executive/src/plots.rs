//! SVG plots of runs: trajectory against reference, error per axis, sliding variables, and the
//! commanded thrust and angles. Several runs (e.g. NTSMC and SMC) overlay in one figure.
//!
//! A series longer than the plot is wide is drawn as its minimum and maximum in each pixel
//! column ([`decimate`]): every spike stays visible, and a day's plot is the size of a minute's.

use flight::sinks::{Trace, TraceRow};
use plant::Vec3;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// A run to draw, with its legend label.
#[derive(Debug, Clone, Copy)]
pub struct Labelled<'a> {
    pub label: &'a str,
    pub trace: &'a Trace,
}

struct Series {
    label: String,
    color: RGBColor,
    points: Vec<(f64, f64)>,
}

struct Panel {
    y_label: &'static str,
    series: Vec<Series>,
}

/// The plot's width (px), and the pixel columns a series is decimated to (the width less the
/// axis's labels and margins, rounded up).
const WIDTH: u32 = 960;
const COLUMNS: usize = 900;

/// `points` (in time order) as at most two per column of `columns` equal spans of time (the
/// lowest and the highest of each, in their order), and the first and the last point, so the
/// plot spans the same time. Shorter series are kept whole.
fn decimate(points: &[(f64, f64)], columns: usize) -> Vec<(f64, f64)> {
    let (Some(&(t0, _)), Some(&(t1, _))) = (points.first(), points.last()) else { return Vec::new() };
    if points.len() <= 2 * columns || t1 <= t0 {
        return points.to_vec();
    }
    let width = (t1 - t0) / columns as f64;
    let column_of = |t: f64| ((t - t0) / width).floor() as usize;
    let mut out = Vec::with_capacity(2 * columns + 3);
    out.push(points[0]);
    for span in points.chunk_by(|a, b| column_of(a.0) == column_of(b.0)) {
        let lowest = span.iter().copied().min_by(|a, b| a.1.total_cmp(&b.1)).expect("a span is never empty");
        let highest = span.iter().copied().max_by(|a, b| a.1.total_cmp(&b.1)).expect("a span is never empty");
        if lowest.0 <= highest.0 {
            out.extend([lowest, highest]);
        } else {
            out.extend([highest, lowest]);
        }
        out.dedup();
    }
    if out.last() != points.last() {
        out.extend(points.last());
    }
    out
}

const COLORS: [RGBColor; 4] = [RGBColor(0, 90, 181), RGBColor(220, 50, 32), RGBColor(0, 150, 90), RGBColor(150, 80, 170)];
const REFERENCE: RGBColor = RGBColor(60, 60, 60);

fn draw(path: &Path, title: &str, panels: &[Panel]) -> Result<(), String> {
    let root = SVGBackend::new(path, (WIDTH, 260 * panels.len() as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root.titled(title, ("sans-serif", 20)).map_err(|e| e.to_string())?;
    for (area, panel) in root.split_evenly((panels.len(), 1)).iter().zip(panels) {
        let points = panel.series.iter().flat_map(|s| s.points.iter());
        let (mut t0, mut t1, mut lo, mut hi) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for &(t, y) in points {
            (t0, t1, lo, hi) = (t0.min(t), t1.max(t), lo.min(y), hi.max(y));
        }
        if t0 > t1 {
            continue;
        }
        let pad = ((hi - lo) * 0.05).max(1e-6);
        let mut chart = ChartBuilder::on(area)
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(t0..t1.max(t0 + 1e-9), (lo - pad)..(hi + pad))
            .map_err(|e| e.to_string())?;
        chart.configure_mesh().x_desc("t (s)").y_desc(panel.y_label).draw().map_err(|e| e.to_string())?;
        for s in &panel.series {
            let color = s.color;
            chart
                .draw_series(LineSeries::new(s.points.iter().copied(), color.stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label(s.label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}

fn per_run(runs: &[Labelled<'_>], value: impl Fn(&flight::sinks::TraceRow) -> f64) -> Vec<Series> {
    runs.iter()
        .enumerate()
        .map(|(i, r)| Series {
            label: r.label.to_owned(),
            color: COLORS[i % COLORS.len()],
            points: decimate(&r.trace.rows.iter().map(|row| (row.t, value(row))).collect::<Vec<_>>(), COLUMNS),
        })
        .collect()
}

const AXES: [&str; 3] = ["x (m)", "y (m)", "z (m, down)"];

/// Writes `<stem>_trajectory.svg`, `<stem>_error.svg`, `<stem>_sliding.svg` and
/// `<stem>_commands.svg` into `dir`; returns their paths.
pub fn write_run_plots(dir: &Path, stem: &str, title: &str, runs: &[Labelled<'_>]) -> Result<Vec<PathBuf>, String> {
    let Some(first) = runs.first() else { return Ok(Vec::new()) };
    let trajectory: Vec<Panel> = (0..3)
        .map(|i| {
            let mut series = per_run(runs, |r| r.position[i]);
            series.push(Series {
                label: "reference".into(),
                color: REFERENCE,
                points: decimate(&first.trace.rows.iter().map(|r| (r.t, r.reference[i])).collect::<Vec<_>>(), COLUMNS),
            });
            Panel { y_label: AXES[i], series }
        })
        .collect();
    let error: Vec<Panel> = (0..3)
        .map(|i| Panel {
            y_label: ["e_x (m)", "e_y (m)", "e_z (m)"][i],
            series: per_run(runs, |r| r.position[i] - r.reference[i]),
        })
        .collect();
    let sliding: Vec<Panel> =
        (0..3).map(|i| Panel { y_label: ["s_x", "s_y", "s_z"][i], series: per_run(runs, |r| r.sliding[i]) }).collect();
    let commands = vec![
        Panel { y_label: "thrust f_c (N)", series: per_run(runs, |r| r.thrust) },
        Panel { y_label: "roll φ_c (deg)", series: per_run(runs, |r| r.roll_cmd.to_degrees()) },
        Panel { y_label: "pitch θ_c (deg)", series: per_run(runs, |r| r.pitch_cmd.to_degrees()) },
    ];
    let mut written = Vec::new();
    for (kind, what, panels) in [
        ("trajectory", "position against reference", trajectory),
        ("error", "position error", error),
        ("sliding", "sliding variables", sliding),
        ("commands", "commanded thrust and angles", commands),
    ] {
        let path = dir.join(format!("{stem}_{kind}.svg"));
        draw(&path, &format!("{title}: {what}"), &panels).map_err(|e| format!("{}: {e}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}

/// The rows of the `trace.csv` at `path` (a flight of `duration_s`) that a plot draws: in each
/// of its columns of time, the rows holding the lowest and the highest value of each plotted
/// series, in order. Read as a stream: a day's file takes a minute's memory.
pub fn plotted_rows(path: &Path, duration_s: f64) -> Result<Trace, String> {
    use std::io::BufRead;
    let file = std::fs::File::open(path).map_err(|e| e.to_string())?;
    let width = (duration_s / COLUMNS as f64).max(f64::MIN_POSITIVE);
    let mut out = Trace::default();
    let mut column: Option<usize> = None;
    // Per plotted value: the lowest and highest row of the column so far.
    let mut extremes: Vec<Option<(TraceRow, TraceRow)>> = vec![None; PLOTTED];
    let flush = |extremes: &mut Vec<Option<(TraceRow, TraceRow)>>, out: &mut Trace| {
        let mut rows: Vec<TraceRow> = extremes.iter_mut().filter_map(Option::take).flat_map(|(lo, hi)| [lo, hi]).collect();
        rows.sort_by(|a, b| a.t.total_cmp(&b.t));
        rows.dedup_by(|a, b| a.t == b.t);
        out.rows.extend(rows);
    };
    for (n, line) in std::io::BufReader::new(file).lines().enumerate().skip(1) {
        let line = line.map_err(|e| e.to_string())?;
        let row = row_of(&line).ok_or_else(|| format!("line {}: not a row of trace.csv", n + 1))?;
        let c = (row.t / width) as usize;
        if column.is_some_and(|k| k != c) {
            flush(&mut extremes, &mut out);
        }
        column = Some(c);
        for (i, slot) in extremes.iter_mut().enumerate() {
            let v = plotted(&row, i);
            match slot {
                None => *slot = Some((row, row)),
                Some((lo, hi)) => {
                    if v < plotted(lo, i) {
                        *lo = row;
                    }
                    if v > plotted(hi, i) {
                        *hi = row;
                    }
                }
            }
        }
    }
    flush(&mut extremes, &mut out);
    Ok(out)
}

/// The values the plots draw of a row: position, reference, error, sliding variables and the
/// commands.
const PLOTTED: usize = 15;

fn plotted(r: &TraceRow, i: usize) -> f64 {
    match i {
        0..3 => r.position[i],
        3..6 => r.reference[i - 3],
        6..9 => r.position[i - 6] - r.reference[i - 6],
        9..12 => r.sliding[i - 9],
        12 => r.thrust,
        13 => r.roll_cmd,
        _ => r.pitch_cmd,
    }
}

/// The plotted fields of a `trace.csv` line (the others left at rest).
fn row_of(line: &str) -> Option<TraceRow> {
    let mut cells = line.split(',').map(|c| c.parse::<f64>().ok());
    let mut next = || cells.next().flatten();
    let t = next()?;
    let mut triple = || Some(Vec3::new(next()?, next()?, next()?));
    let (position, reference, sliding) = (triple()?, triple()?, triple()?);
    let (thrust, roll_cmd, pitch_cmd) = (next()?, next()?, next()?);
    Some(TraceRow { t, position, reference, sliding, thrust, roll_cmd, pitch_cmd, rotor_cmd: [0.0; 4], failsafe: None, attitude: nalgebra::UnitQuaternion::identity(), body_rates: Vec3::zeros(), imu: None, estimate: None })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_days_series_is_decimated_to_two_points_a_column_keeping_every_extreme() {
        // A day at 200 Hz: a slow wave with one spike up and one down, each a single sample.
        let n = 86_400 * 200;
        let mut points: Vec<(f64, f64)> = (0..n).map(|i| (i as f64 / 200.0, (i as f64 / 1e5).sin())).collect();
        (points[1_234_567].1, points[9_876_543].1) = (5.0, -7.0);
        let d = decimate(&points, COLUMNS);
        assert!(d.len() <= 2 * COLUMNS + 3, "{} points", d.len());
        assert!(d.contains(&points[1_234_567]) && d.contains(&points[9_876_543]), "both spikes drawn");
        assert_eq!((d.first(), d.last()), (points.first(), points.last()), "the span whole");
        assert!(d.windows(2).all(|w| w[0].0 <= w[1].0), "in time order");
        let minute = &points[..200 * 60];
        assert!(decimate(minute, COLUMNS).len() <= 2 * COLUMNS + 3);
        assert_eq!(decimate(&points[..1000], COLUMNS), points[..1000].to_vec(), "a short series is kept whole");
    }
}
