//! The assumption checks that are plain hypothesis tests: independence of the exceedances
//! (Ljung–Box), stationarity (first half against second half) and goodness of fit
//! (Anderson–Darling with a parametric-bootstrap p-value). Each returns a [`Check`] with a
//! verdict at α = 1 − confidence; what a failure weakens is decided in `analysis`.

use rand::Rng;
use rand::rngs::StdRng;
use statrs::distribution::{ChiSquared, ContinuousCDF, Normal};

use crate::gpd::{self, Excesses, Fit, Gpd};
use crate::report::{Check, Verdict};

pub(crate) const NOT_KEPT: &str = "not available: only the histogram was kept";

pub(crate) fn verdict(p: f64, alpha: f64) -> Verdict {
    if p < alpha { Verdict::Fail } else { Verdict::Pass }
}

pub(crate) fn not_available(test: &str, why: &str) -> Check {
    Check {
        test: test.into(),
        statistic: None,
        p_value: None,
        interval: None,
        verdict: Verdict::NotAvailable,
        note: why.into(),
    }
}

/// Ljung–Box Q on the indicator series 1{x_t > u} at lags 1..=h, against χ²_h.
pub(crate) fn independence(series: &[f64], u: f64, alpha: f64) -> Check {
    const TEST: &str = "Ljung–Box on the exceedance indicators";
    let n = series.len();
    let h = 10.min(n / 5);
    let ind: Vec<f64> = series.iter().map(|&x| f64::from(u8::from(x > u))).collect();
    let mean = ind.iter().sum::<f64>() / n as f64;
    let dev: Vec<f64> = ind.iter().map(|v| v - mean).collect();
    let c0: f64 = dev.iter().map(|d| d * d).sum();
    if h == 0 || c0 == 0.0 {
        return not_available(TEST, "too few releases");
    }
    let nf = n as f64;
    let q: f64 = (1..=h)
        .map(|k| {
            let rho = dev.iter().zip(&dev[k..]).map(|(a, b)| a * b).sum::<f64>() / c0;
            rho * rho / (nf - k as f64)
        })
        .sum::<f64>()
        * nf
        * (nf + 2.0);
    let p = ChiSquared::new(h as f64).expect("positive degrees of freedom").sf(q);
    Check {
        test: format!("{TEST}, lags 1..{h}"),
        statistic: Some(q),
        p_value: Some(p),
        interval: None,
        verdict: verdict(p, alpha),
        note: "a fail means exceedances follow each other more (or less) often than chance: they cluster".into(),
    }
}

/// Kolmogorov's limiting survival function Q(λ) = 2 Σ (−1)^(j−1) exp(−2 j² λ²).
fn kolmogorov_sf(lambda: f64) -> f64 {
    if lambda < 0.2 {
        return 1.0;
    }
    let s: f64 = (1..=100)
        .map(|j| {
            let j = j as f64;
            let sign = if j as u64 % 2 == 1 { 1.0 } else { -1.0 };
            sign * (-2.0 * j * j * lambda * lambda).exp()
        })
        .sum();
    (2.0 * s).clamp(0.0, 1.0)
}

/// Two-sample Kolmogorov–Smirnov D and its asymptotic p-value (Stephens' small-sample correction).
pub(crate) fn ks_two_sample(a: &[f64], b: &[f64]) -> (f64, f64) {
    let mut a = a.to_vec();
    let mut b = b.to_vec();
    a.sort_by(f64::total_cmp);
    b.sort_by(f64::total_cmp);
    let (na, nb) = (a.len() as f64, b.len() as f64);
    let (mut i, mut j, mut d) = (0, 0, 0.0f64);
    while i < a.len() && j < b.len() {
        let x = a[i].min(b[j]);
        while i < a.len() && a[i] <= x {
            i += 1;
        }
        while j < b.len() && b[j] <= x {
            j += 1;
        }
        d = d.max((i as f64 / na - j as f64 / nb).abs());
    }
    let ne = (na * nb / (na + nb)).sqrt();
    (d, kolmogorov_sf((ne + 0.12 + 0.11 / ne) * d))
}

/// Two-sided z-test that two halves have the same rate of events (`k1` of `n1` and `k2` of `n2`).
fn rate_test(k1: f64, n1: f64, k2: f64, n2: f64) -> f64 {
    let pooled = (k1 + k2) / (n1 + n2);
    let se = (pooled * (1.0 - pooled) * (1.0 / n1 + 1.0 / n2)).sqrt();
    if se == 0.0 {
        return 1.0;
    }
    let z = (k1 / n1 - k2 / n2).abs() / se;
    2.0 * Normal::standard().sf(z)
}

/// First half against second half: a two-sample KS test on the values and a comparison of the
/// rates of threshold events (exceedances, or cluster starts where `events` holds them),
/// combined by Bonferroni (p = 2·min).
pub(crate) fn stationarity(series: &[f64], events: &[usize], alpha: f64, unit: &str) -> Check {
    let half = series.len() / 2;
    let (first, second) = series.split_at(half);
    let (d, p_ks) = ks_two_sample(first, second);
    let k1 = events.iter().filter(|&&t| t < half).count() as f64;
    let k2 = events.len() as f64 - k1;
    let p_rate = rate_test(k1, half as f64, k2, (series.len() - half) as f64);
    let p = (2.0 * p_ks.min(p_rate)).min(1.0);
    Check {
        test: format!(
            "first half against second: KS on the values (p {p_ks:.3}) and the rate of {unit} ({k1:.0} against {k2:.0}, p {p_rate:.3}), Bonferroni"
        ),
        statistic: Some(d),
        p_value: Some(p),
        interval: None,
        verdict: verdict(p, alpha),
        note: "KS p-values assume independent releases: serial dependence makes a fail more likely".into(),
    }
}

/// The Anderson–Darling statistic A² of weighted, sorted values against `g`. A value recorded
/// `w > 1` times stands for a bin of the clock's resolution: its copies are spread evenly in
/// probability over the bin (from midway to the previous value to midway to the next), as
/// continuous data inside the bin would be; a step of `w` equal values would inflate A² by the
/// resolution alone.
pub(crate) fn anderson_darling(ex: &Excesses, g: &Gpd) -> f64 {
    let n = ex.total;
    let last = ex.y.len() - 1;
    let cdf = |y: f64| -(g.ln_sf(y).exp_m1());
    let mut i = 0.0;
    let mut sum = 0.0;
    let mut add = |z: f64| {
        i += 1.0;
        let z = z.clamp(1e-300, 1.0 - 1e-16);
        sum += (2.0 * i - 1.0) * z.ln() + (2.0 * n - 2.0 * i + 1.0) * (1.0 - z).ln();
    };
    for (j, (&y, &w)) in ex.y.iter().zip(&ex.w).enumerate() {
        if w <= 1.0 {
            add(cdf(y));
            continue;
        }
        let lo = match j {
            0 if last > 0 => (y - 0.5 * (ex.y[1] - y)).max(0.0),
            0 => 0.0,
            _ => 0.5 * (ex.y[j - 1] + y),
        };
        let hi = if j < last {
            0.5 * (y + ex.y[j + 1])
        } else if j > 0 {
            y + 0.5 * (y - ex.y[j - 1])
        } else {
            y
        };
        let (f_lo, f_hi) = (cdf(lo), cdf(hi));
        let copies = w.round() as u64;
        for m in 0..copies {
            add(f_lo + (f_hi - f_lo) * (m as f64 + 0.5) / copies as f64);
        }
    }
    -n - sum / n
}

/// Anderson–Darling of the fitted values against the fit. With estimated parameters the classical
/// tables do not apply, so the p-value is a parametric bootstrap: `replicates` samples from the
/// fitted GPD, each refitted. The null distribution of A² with estimated parameters hardly depends
/// on n beyond a few tens (Choulakian & Stephens 2001), so the replicates have min(n, 250) values.
pub(crate) fn goodness_of_fit(ex: &Excesses, fit: &Fit, replicates: usize, rng: &mut StdRng, alpha: f64) -> Check {
    const TEST: &str = "Anderson–Darling against the fitted GPD";
    let a2 = anderson_darling(ex, &fit.gpd);
    let m = (ex.total.round() as usize).min(250);
    let unit = Gpd { scale: 1.0, shape: fit.gpd.shape };
    let (mut done, mut above) = (0usize, 0usize);
    for _ in 0..replicates {
        let sim = Excesses::from_values((0..m).map(|_| unit.isf(1.0 - rng.random::<f64>())).collect());
        if let Some(f) = gpd::fit(&sim) {
            done += 1;
            if anderson_darling(&sim, &f.gpd) >= a2 {
                above += 1;
            }
        }
    }
    if done == 0 {
        return Check {
            test: TEST.into(),
            statistic: Some(a2),
            p_value: None,
            interval: None,
            verdict: Verdict::NotAvailable,
            note: "no bootstrap replicate could be fitted".into(),
        };
    }
    let p = (1.0 + above as f64) / (1.0 + done as f64);
    let tied = (ex.distinct() as f64) < 0.9 * ex.total;
    let note = if tied {
        format!(
            "p-value by parametric bootstrap ({done} refits); {} distinct values of {:.0}: tied values are spread over their bin, approximately",
            ex.distinct(),
            ex.total
        )
    } else {
        format!("p-value by parametric bootstrap ({done} refits), so it accounts for the estimated parameters")
    };
    Check {
        test: format!("{TEST}, {} values", ex.total),
        statistic: Some(a2),
        p_value: Some(p),
        interval: None,
        verdict: verdict(p, alpha),
        note,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kolmogorov_distribution_matches_its_table() {
        // The classic 5 % and 1 % points of the Kolmogorov distribution.
        assert!((kolmogorov_sf(1.358) - 0.05).abs() < 5e-4);
        assert!((kolmogorov_sf(1.628) - 0.01).abs() < 2e-4);
    }

    #[test]
    fn anderson_darling_matches_the_textbook_formula_without_ties() {
        let g = Gpd { scale: 2.0, shape: 0.1 };
        let values = [0.2, 0.5, 1.0, 1.7, 3.0, 6.5];
        let n = values.len() as f64;
        let z: Vec<f64> = values.iter().map(|&y| 1.0 - g.sf(y)).collect();
        let s: f64 = (0..values.len())
            .map(|i| (2.0 * i as f64 + 1.0) * (z[i].ln() + (1.0 - z[values.len() - 1 - i]).ln()))
            .sum();
        let sut = anderson_darling(&Excesses::from_values(values.to_vec()), &g);
        assert!((sut - (-n - s / n)).abs() < 1e-9);
    }

    #[test]
    fn anderson_darling_spreads_a_clock_resolution_over_its_bin() {
        use rand::SeedableRng;
        let g = Gpd { scale: 20.0, shape: 0.1 };
        let mut rng = StdRng::seed_from_u64(5);
        let raw: Vec<f64> = (0..3000).map(|_| g.isf(1.0 - rng.random::<f64>())).collect();
        // Recorded at 1 µs: many ties, each value the middle of its bin.
        let rounded: Vec<f64> = raw.iter().map(|y| y.floor() + 0.5).collect();
        let continuous = anderson_darling(&Excesses::from_values(raw), &g);
        let binned = anderson_darling(&Excesses::from_values(rounded.clone()), &g);
        assert!((binned - continuous).abs() < 0.3, "binned {binned}, continuous {continuous}");
        // Taken as steps, the ties alone would make A² large.
        let z: Vec<f64> = {
            let mut r = rounded;
            r.sort_by(f64::total_cmp);
            r.iter().map(|&y| 1.0 - g.sf(y)).collect()
        };
        let n = z.len() as f64;
        let steps = -n
            - (0..z.len()).map(|i| (2.0 * i as f64 + 1.0) * (z[i].ln() + (1.0 - z[z.len() - 1 - i]).ln())).sum::<f64>()
                / n;
        assert!(steps > continuous + 1.0, "steps {steps}, continuous {continuous}");
    }

    #[test]
    fn ks_separates_shifted_samples_only() {
        let a: Vec<f64> = (0..2000).map(|i| (i as f64 * 0.618_034).fract()).collect();
        let b: Vec<f64> = (0..2000).map(|i| (i as f64 * 0.414_214).fract()).collect();
        let shifted: Vec<f64> = b.iter().map(|v| v + 0.1).collect();
        assert!(ks_two_sample(&a, &b).1 > 0.5);
        assert!(ks_two_sample(&a, &shifted).1 < 1e-6);
    }
}
