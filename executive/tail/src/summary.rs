//! The report as a few terminal lines: the figures a reader acts on, each with its interval, and
//! numbered caveat marks beside the figures they weaken, the caveats spelled out on the last line.

use crate::report::{Check, TailReport, Verdict};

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
    let marks = |caveats: &[String]| -> String {
        let ks: Vec<String> =
            caveats.iter().filter_map(|c| r.caveats.iter().position(|x| x == c)).map(|k| (k + 1).to_string()).collect();
        if ks.is_empty() { String::new() } else { format!(" [{}]", ks.join(",")) }
    };
    let mut lines = Vec::new();
    lines.push(format!(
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
    ));
    lines.push(format!(
        "  shape ξ = {} [{}, {}], scale {} µs [{}, {}] (profile likelihood, {} %)",
        num(r.shape.value),
        num(r.shape.interval[0]),
        num(r.shape.interval[1]),
        num(r.scale.value),
        num(r.scale.interval[0]),
        num(r.scale.interval[1]),
        num(r.confidence * 100.0)
    ));
    let d = r.deadline();
    lines.push(format!(
        "  P(> {} µs deadline) = {} per release [{}, {}], {} per hour [{}, {}]{}",
        us(d.bound_us),
        num(d.p_per_release),
        num(d.interval[0]),
        num(d.interval[1]),
        num(d.per_hour),
        num(d.per_hour_interval[0]),
        num(d.per_hour_interval[1]),
        marks(&d.caveats)
    ));
    if r.exceedance.len() > 1 {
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
                    marks(&e.caveats)
                )
            })
            .collect();
        lines.push(format!("  {}", parts.join("; ")));
    }
    if !r.quantiles.is_empty() {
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
                    marks(&q.caveats)
                )
            })
            .collect();
        lines.push(format!("  pWCET per release {}", parts.join("; ")));
    }
    let c = &r.checks;
    let p = |c: &Check| c.p_value.map_or(String::new(), |p| format!(" p {}", num(p)));
    let theta = c.extremal_index.statistic.map_or(String::new(), |t| {
        let i = c.extremal_index.interval.unwrap_or([t, t]);
        format!(" {} [{}, {}]", num(t), num(i[0]), num(i[1]))
    });
    lines.push(format!(
        "  checks: independence {}{}, extremal index{theta} {}, stationarity {}{}, fit {}{}, threshold {}",
        verdict(&c.independence),
        p(&c.independence),
        verdict(&c.extremal_index),
        verdict(&c.stationarity),
        p(&c.stationarity),
        verdict(&c.fit),
        p(&c.fit),
        verdict(&c.threshold)
    ));
    if !r.caveats.is_empty() {
        let list: Vec<String> = r.caveats.iter().enumerate().map(|(k, c)| format!("[{}] {c}", k + 1)).collect();
        lines.push(format!("  caveats: {}", list.join("; ")));
    }
    lines.join("\n")
}
