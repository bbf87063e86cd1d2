//! SVG plots of runs: trajectory against reference, error per axis, sliding variables, and the
//! commanded thrust and angles. Several runs (e.g. NTSMC and SMC) overlay in one figure.

use flight::sinks::Trace;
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

const COLORS: [RGBColor; 4] = [RGBColor(0, 90, 181), RGBColor(220, 50, 32), RGBColor(0, 150, 90), RGBColor(150, 80, 170)];
const REFERENCE: RGBColor = RGBColor(60, 60, 60);

fn draw(path: &Path, title: &str, panels: &[Panel]) -> Result<(), String> {
    let root = SVGBackend::new(path, (960, 260 * panels.len() as u32)).into_drawing_area();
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
            points: r.trace.rows.iter().map(|row| (row.t, value(row))).collect(),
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
                points: first.trace.rows.iter().map(|r| (r.t, r.reference[i])).collect(),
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
