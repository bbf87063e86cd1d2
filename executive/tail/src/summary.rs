//! The report as a few terminal lines: the figures a reader acts on, each with its interval, and
//! numbered caveat marks beside the figures they weaken, the caveats spelled out on the last line.

use crate::report::{Check, Checks, TailReport, Verdict};

fn num(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if (0.01..1e5).contains(&x.abs()) {
        let s = format!("{x:.3}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    } else {
        format!("{x:.2e}")
    }
}

fn us(x: f64) -> String {
    format!("{x:.0}")
}

fn verdict(c: &Check) -> &'static str {
    match c.verdict {
        Verdict::Pass => "pass",
        Verdict::Fail => "FAIL",
        Verdict::NotAvailable => "n/a",
    }
}

/// 4–8 lines for a terminal: threshold, shape, P(> deadline) per release and per hour, the extra
/// bounds, pWCETs, the checks' verdicts, and the caveats (marked `[k]` beside their figures).
pub fn summary(name: &str, figure: &str, r: &TailReport) -> String {
    let mut lines = vec![threshold_line(name, figure, r), fit_line(r), deadline_line(r)];
    lines.extend(bounds_line(r));
    lines.extend(pwcet_line(r));
    lines.push(checks_line(&r.checks));
    lines.extend(caveats_line(r));
    lines.join("\n")
}

/// The marks ` [k,…]` of the report's caveats among `caveats`, numbered from 1; empty where none.
fn marks(r: &TailReport, caveats: &[String]) -> String {
    let ks: Vec<String> =
        caveats.iter().filter_map(|c| r.caveats.iter().position(|x| x == c)).map(|k| (k + 1).to_string()).collect();
    if ks.is_empty() { String::new() } else { format!(" [{}]", ks.join(",")) }
}

/// The threshold, how it was chosen, and what was fitted above it.
fn threshold_line(name: &str, figure: &str, r: &TailReport) -> String {
    format!(
        "{name} {figure}: threshold {} µs ({}), {} of {} releases above, fitted to {} {}",
        us(r.threshold_us),
        r.threshold_rule.split(':').next().unwrap_or_default(),
        r.exceedances,
        r.samples,
        r.fitted,
        match r.fit_basis {
            crate::report::FitBasis::AllExceedances => "exceedances",
            crate::report::FitBasis::ClusterMaxima => "cluster maxima",
        }
    )
}

/// Shape and scale with their intervals.
fn fit_line(r: &TailReport) -> String {
    format!(
        "  shape ξ = {} [{}, {}], scale {} µs [{}, {}] (profile likelihood, {} %)",
        num(r.shape.value),
        num(r.shape.interval[0]),
        num(r.shape.interval[1]),
        num(r.scale.value),
        num(r.scale.interval[0]),
        num(r.scale.interval[1]),
        num(r.confidence * 100.0)
    )
}

/// P(> deadline) per release and per hour.
fn deadline_line(r: &TailReport) -> String {
    let d = r.deadline();
    format!(
        "  P(> {} µs deadline) = {} per release [{}, {}], {} per hour [{}, {}]{}",
        us(d.bound_us),
        num(d.p_per_release),
        num(d.interval[0]),
        num(d.interval[1]),
        num(d.per_hour),
        num(d.per_hour_interval[0]),
        num(d.per_hour_interval[1]),
        marks(r, &d.caveats)
    )
}

/// The extra bounds' P(> b), where there are any.
fn bounds_line(r: &TailReport) -> Option<String> {
    if r.exceedance.len() <= 1 {
        return None;
    }
    let parts: Vec<String> = r.exceedance[1..]
        .iter()
        .map(|e| {
            format!(
                "P(> {} µs) = {} [{}, {}], {}/h{}",
                us(e.bound_us),
                num(e.p_per_release),
                num(e.interval[0]),
                num(e.interval[1]),
                num(e.per_hour),
                marks(r, &e.caveats)
            )
        })
        .collect();
    Some(format!("  {}", parts.join("; ")))
}

/// The pWCETs, where any were asked for.
fn pwcet_line(r: &TailReport) -> Option<String> {
    if r.quantiles.is_empty() {
        return None;
    }
    let parts: Vec<String> = r
        .quantiles
        .iter()
        .map(|q| {
            format!(
                "{}: {} µs [{}, {}]{}",
                num(q.p_per_release),
                us(q.latency_us),
                us(q.interval[0]),
                us(q.interval[1]),
                marks(r, &q.caveats)
            )
        })
        .collect();
    Some(format!("  pWCET per release {}", parts.join("; ")))
}

/// Each check's verdict, with its p-value (or θ and its interval).
fn checks_line(c: &Checks) -> String {
    let p = |c: &Check| c.p_value.map_or(String::new(), |p| format!(" p {}", num(p)));
    let theta = c.extremal_index.statistic.map_or(String::new(), |t| {
        let i = c.extremal_index.interval.unwrap_or([t, t]);
        format!(" {} [{}, {}]", num(t), num(i[0]), num(i[1]))
    });
    format!(
        "  checks: independence {}{}, extremal index{theta} {}, stationarity {}{}, fit {}{}, threshold {}",
        verdict(&c.independence),
        p(&c.independence),
        verdict(&c.extremal_index),
        verdict(&c.stationarity),
        p(&c.stationarity),
        verdict(&c.fit),
        p(&c.fit),
        verdict(&c.threshold)
    )
}

/// The caveats spelled out, numbered as their marks, where there are any.
fn caveats_line(r: &TailReport) -> Option<String> {
    if r.caveats.is_empty() {
        return None;
    }
    let list: Vec<String> = r.caveats.iter().enumerate().map(|(k, c)| format!("[{}] {c}", k + 1)).collect();
    Some(format!("  caveats: {}", list.join("; ")))
}
