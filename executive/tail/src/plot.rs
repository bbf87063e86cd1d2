//! The exceedance plot: P(X > x) per release against x on a log axis, the measured curve, the
//! fitted tail with its confidence band, and the deadline as a vertical line. SVG only, through
//! plotters' SVG backend, which writes text as SVG text (no font files).

use plotters::coord::combinators::LogCoord;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::report::TailReport;

const MEASURED: RGBColor = RGBColor(60, 60, 60);
const FITTED: RGBColor = RGBColor(0, 90, 181);
const DEADLINE: RGBColor = RGBColor(220, 50, 32);

/// The SVG of the exceedance plot. `empirical` is `(x, P(X > x))`, e.g. from
/// [`empirical_exceedance`](crate::empirical_exceedance).
pub fn svg(r: &TailReport, empirical: &[(f64, f64)], deadline_us: f64) -> String {
    let mut out = String::new();
    let drawn = draw(&mut out, r, empirical, deadline_us);
    match drawn {
        Ok(()) => out,
        Err(e) => format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"800\" height=\"60\"><text x=\"10\" y=\"30\">no plot: {}</text></svg>",
            e.replace('&', "&amp;").replace('<', "&lt;")
        ),
    }
}

/// The chart's coordinates: latency (µs) against P(X > x) on a log axis.
type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, LogCoord<f64>>>;

fn positive(p: f64) -> bool {
    p > 0.0 && p.is_finite()
}

/// `(x_lo, x_hi, y_min)`: from the threshold (or the smallest measured latency) to the tail
/// curve's end (at least the deadline), and down to a decade below the smallest plotted
/// probability; the band's lower edge, which can fall many decades further, is cut there.
fn extent(r: &TailReport, empirical: &[(f64, f64)], deadline_us: f64) -> (f64, f64, f64) {
    let floor = empirical
        .iter()
        .map(|e| e.1)
        .chain(r.tail_curve.iter().map(|t| t.p_per_release))
        .filter(|&p| positive(p))
        .fold(1.0f64, f64::min)
        .max(1e-15);
    let y_min = 10f64.powf(floor.log10().floor() - 1.0);
    let x_lo = empirical.iter().map(|e| e.0).fold(r.threshold_us, f64::min);
    let x_hi = r.tail_curve.iter().map(|t| t.latency_us).fold(deadline_us.max(x_lo + 1.0), f64::max);
    (x_lo, x_hi, y_min)
}

fn draw(out: &mut String, r: &TailReport, empirical: &[(f64, f64)], deadline_us: f64) -> Result<(), String> {
    let (x_lo, x_hi, y_min) = extent(r, empirical, deadline_us);
    let root = SVGBackend::with_string(out, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "P(X > x) per release: threshold {:.0} µs, shape {:.3} [{:.3}, {:.3}]",
                r.threshold_us, r.shape.value, r.shape.interval[0], r.shape.interval[1]
            ),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x_lo..x_hi, (y_min..1.0f64).log_scale())
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("latency (µs)")
        .y_desc("P(X > x) per release")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|p| format!("{p:.0e}"))
        .draw()
        .map_err(|e| e.to_string())?;
    draw_series(&mut chart, r, empirical, deadline_us, y_min)?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

/// The confidence band (its edges clamped to `y_min`), the measured and fitted curves, and the
/// deadline, each with its legend entry.
fn draw_series(
    chart: &mut Chart,
    r: &TailReport,
    empirical: &[(f64, f64)],
    deadline_us: f64,
    y_min: f64,
) -> Result<(), String> {
    let clamp = |p: f64| if positive(p) { p.max(y_min) } else { y_min };
    let band: Vec<(f64, f64)> = r
        .tail_curve
        .iter()
        .map(|t| (t.latency_us, clamp(t.interval[1])))
        .chain(r.tail_curve.iter().rev().map(|t| (t.latency_us, clamp(t.interval[0]))))
        .collect();
    chart
        .draw_series(std::iter::once(Polygon::new(band, FITTED.mix(0.18).filled())))
        .map_err(|e| e.to_string())?
        .label(format!("{:.0} % band", r.confidence * 100.0))
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], FITTED.mix(0.18).filled()));
    let measured: Vec<(f64, f64)> = empirical.iter().filter(|e| positive(e.1)).copied().collect();
    chart
        .draw_series(LineSeries::new(measured, MEASURED.stroke_width(2)))
        .map_err(|e| e.to_string())?
        .label("measured")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], MEASURED.stroke_width(2)));
    let fitted: Vec<(f64, f64)> =
        r.tail_curve.iter().filter(|t| positive(t.p_per_release)).map(|t| (t.latency_us, t.p_per_release)).collect();
    chart
        .draw_series(LineSeries::new(fitted, FITTED.stroke_width(2)))
        .map_err(|e| e.to_string())?
        .label("fitted tail (GPD)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], FITTED.stroke_width(2)));
    chart
        .draw_series(LineSeries::new([(deadline_us, y_min), (deadline_us, 1.0)], DEADLINE.stroke_width(2)))
        .map_err(|e| e.to_string())?
        .label(format!("deadline {deadline_us:.0} µs"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], DEADLINE.stroke_width(2)));
    Ok(())
}
