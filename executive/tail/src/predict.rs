//! From a fitted tail to the figures a reader wants: the per-release probability of exceeding a
//! bound, the latency exceeded with a given per-release probability (pWCET), and the out-of-sample
//! validation (fit on the first half, predict the second).
//!
//! p(b) = ζ_u · P(Y > b − u), with ζ_u the fraction of releases above the threshold u (Coles 2001,
//! §4.3.3). Where the exceedances cluster the tail is fitted to cluster maxima, and
//! p(b) = (clusters per release) · P(cluster peak > b − u) · (mean cluster size) = ζ_u · P_c(b − u):
//! each burst that reaches the bound is counted as the mean number of releases of a burst at the
//! threshold — the safe side, since at a higher bound often only the burst's peak passes it.
//! Intervals: the profile-likelihood interval of the GPD part (`profile`) and the Clopper–Pearson
//! interval of ζ_u (of the cluster rate where clustered), which are asymptotically independent
//! (Coles 2001, §4.3.3), combined in quadrature: on the log scale for probabilities, on the latency
//! scale for pWCETs.

use statrs::distribution::{Beta, ContinuousCDF, DiscreteCDF, Poisson};

use crate::cluster::Cluster;
use crate::error::TailError;
use crate::gpd::{self, Excesses, Fit};
use crate::input::Data;
use crate::profile::{self, Region};
use crate::report::{Method, Validation};
use crate::threshold::{self, MIN_EXCEEDANCES, ThresholdRule};

/// Clopper–Pearson interval of a binomial proportion k/n.
pub(crate) fn clopper_pearson(k: f64, n: f64, alpha: f64) -> [f64; 2] {
    let lo = if k <= 0.0 { 0.0 } else { Beta::new(k, n - k + 1.0).expect("positive shapes").inverse_cdf(alpha / 2.0) };
    let hi =
        if k >= n { 1.0 } else { Beta::new(k + 1.0, n - k).expect("positive shapes").inverse_cdf(1.0 - alpha / 2.0) };
    [lo, hi]
}

/// The smallest k with P(K ≤ k) ≥ q for K ~ Poisson(λ).
fn poisson_quantile(lambda: f64, q: f64) -> f64 {
    if lambda <= 0.0 {
        return 0.0;
    }
    let d = Poisson::new(lambda).expect("a positive mean");
    let (mut lo, mut hi) = (0u64, (lambda + 10.0 * lambda.sqrt() + 20.0) as u64);
    if d.cdf(0) >= q {
        return 0.0;
    }
    // Invariant: cdf(lo) < q ≤ cdf(hi).
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if d.cdf(mid) >= q { hi = mid } else { lo = mid }
    }
    hi as f64
}

/// What the tail was fitted to.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Basis<'c> {
    All,
    Clusters(&'c [Cluster]),
}

/// A fitted tail above a threshold, with everything its figures need.
#[derive(Debug, Clone)]
pub(crate) struct Tail {
    pub u: f64,
    pub n: f64,
    pub zeta: f64,
    pub zeta_interval: [f64; 2],
    pub excesses: Excesses,
    pub fit: Fit,
    pub region: Region,
    /// Clusters per release and mean exceedances per cluster, where fitted to cluster maxima.
    pub clusters: Option<(f64, f64)>,
    alpha: f64,
}

/// A probability with its interval.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Prob {
    pub p: f64,
    pub interval: [f64; 2],
    pub method: Method,
    /// The bound lies beyond the fitted endpoint (negative shape).
    pub beyond_endpoint: bool,
}

impl Tail {
    pub fn build(data: &Data, u: f64, basis: Basis, confidence: f64) -> Result<Self, TailError> {
        let alpha = 1.0 - confidence;
        let n = data.n as f64;
        let above = data.count_above(u) as f64;
        let zeta = above / n;
        let (excesses, zeta_interval, clusters) = match basis {
            Basis::All => (data.excesses(u), clopper_pearson(above, n, alpha), None),
            Basis::Clusters(cl) => {
                let ex = Excesses::from_values(cl.iter().map(|c| c.peak - u).collect());
                let k = cl.len() as f64;
                let [lo, hi] = clopper_pearson(k, n, alpha);
                let size = above / k;
                (ex, [lo * size, hi * size], Some((k / n, size)))
            }
        };
        if (excesses.total as u64) < MIN_EXCEEDANCES {
            return Err(TailError::TooFewExceedances {
                count: excesses.total as u64,
                needed: MIN_EXCEEDANCES,
                threshold_us: u,
            });
        }
        let fit = gpd::fit(&excesses)
            .ok_or(TailError::Degenerate { count: excesses.total as u64, distinct: excesses.distinct() })?;
        let region = profile::region(&excesses, &fit, confidence);
        Ok(Self { u, n, zeta, zeta_interval, excesses, fit, region, clusters, alpha })
    }

    /// Per-release probability of exceeding `b`.
    pub fn probability(&self, data: &Data, b: f64) -> Prob {
        if b <= self.u {
            let k = data.count_above(b) as f64;
            return Prob {
                p: k / self.n,
                interval: clopper_pearson(k, self.n, self.alpha),
                method: Method::Empirical,
                beyond_endpoint: false,
            };
        }
        let y = b - self.u;
        let s_hat = self.region.mle.ln_sf(y);
        let [s_lo, s_hi] = self.region.range(|g| g.ln_sf(y));
        let (lz, [lz_lo, lz_hi]) = (self.zeta.ln(), self.zeta_interval.map(f64::ln));
        if !s_hat.is_finite() {
            let hi = if s_hi.is_finite() { self.zeta_interval[1] * s_hi.exp() } else { 0.0 };
            return Prob { p: 0.0, interval: [0.0, hi], method: Method::Tail, beyond_endpoint: true };
        }
        let lp = lz + s_hat;
        let lo = if s_lo.is_finite() { (lp - (s_hat - s_lo).hypot(lz - lz_lo)).exp() } else { 0.0 };
        let hi = (lp + (s_hi - s_hat).hypot(lz_hi - lz)).exp();
        Prob { p: lp.exp(), interval: [lo, hi.min(1.0)], method: Method::Tail, beyond_endpoint: false }
    }

    /// The latency exceeded with per-release probability `p`, with its interval.
    pub fn latency(&self, data: &Data, p: f64) -> (f64, [f64; 2], Method) {
        if p >= self.zeta {
            let k = (p * self.n).round();
            let [lo, hi] = clopper_pearson(k, self.n, self.alpha);
            let at = |q: f64| data.quantile((1.0 - q).clamp(0.0, 1.0));
            return (at(p), [at(hi), at(lo)], Method::Empirical);
        }
        let q = p / self.zeta;
        let x = self.u + self.region.mle.isf(q);
        let [y_lo, y_hi] = self.region.range(|g| g.isf(q));
        let mle = self.region.mle;
        let x_zlo = self.u + mle.isf((p / self.zeta_interval[0]).min(1.0));
        let x_zhi = self.u + mle.isf(p / self.zeta_interval[1]);
        let lo = x - (x - self.u - y_lo).hypot(x - x_zlo);
        let hi = x + (self.u + y_hi - x).hypot(x_zhi - x);
        (x, [lo.max(self.u), hi], Method::Tail)
    }
}

/// Fits the first half of the series by the same rule (and the same declustering) and predicts
/// how many releases of the second half exceed each level: the deadline and the bounds, and the
/// first half's 0.99 and 0.999 quantiles where the first half reaches them. The interval takes the
/// Poisson quantiles at the two ends of p's interval (of bursts, times the mean burst size, where
/// clustered), so it holds both the parameter and the sampling uncertainty.
pub(crate) fn validate(
    series: &[f64],
    rule: &ThresholdRule,
    run_length: Option<usize>,
    levels: &[(f64, String)],
    confidence: f64,
) -> Result<Vec<Validation>, TailError> {
    let alpha = 1.0 - confidence;
    let half = series.len() / 2;
    let (first, second) = series.split_at(half);
    let data = Data::new(crate::input::Input::Series(first))?;
    let t = threshold::choose(&data, rule)?;
    let clusters = run_length.map(|r| {
        let times = crate::cluster::exceedance_times(first, t.value);
        crate::cluster::decluster(first, &times, r)
    });
    let basis = match &clusters {
        Some(c) if c.len() as u64 >= MIN_EXCEEDANCES => Basis::Clusters(c),
        _ => Basis::All,
    };
    let tail = Tail::build(&data, t.value, basis, confidence)?;
    let size = tail.clusters.map_or(1.0, |(_, s)| s);
    let mut all: Vec<(f64, String)> = levels.to_vec();
    for q in [0.99, 0.999] {
        if (1.0 - q) * half as f64 >= 1.0 {
            all.push((data.quantile(q), format!("first half's {q} quantile")));
        }
    }
    let n2 = second.len() as f64;
    Ok(all
        .into_iter()
        .map(|(b, level)| {
            let pr = tail.probability(&data, b);
            let observed = second.iter().filter(|&&x| x > b).count() as u64;
            let lo = size * poisson_quantile(n2 * pr.interval[0] / size, alpha / 2.0);
            let hi = size * poisson_quantile(n2 * pr.interval[1] / size, 1.0 - alpha / 2.0);
            let inside = (lo..=hi).contains(&(observed as f64));
            Validation { bound_us: b, level, predicted: n2 * pr.p, interval: [lo, hi], observed, inside }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clopper_pearson_matches_known_values() {
        // 10 of 100 at 95 %: [0.0490, 0.1762] (Clopper & Pearson 1934 / any table).
        let [lo, hi] = clopper_pearson(10.0, 100.0, 0.05);
        assert!((lo - 0.0490).abs() < 1e-3 && (hi - 0.1762).abs() < 1e-3, "[{lo}, {hi}]");
        assert_eq!(clopper_pearson(0.0, 10.0, 0.05)[0], 0.0);
    }

    #[test]
    fn poisson_quantiles_bracket_the_mean() {
        assert_eq!(poisson_quantile(0.0, 0.975), 0.0);
        assert_eq!(poisson_quantile(0.01, 0.025), 0.0);
        // Poisson(100): the 2.5 % and 97.5 % points are 81 and 120.
        assert_eq!(poisson_quantile(100.0, 0.025), 81.0);
        assert_eq!(poisson_quantile(100.0, 0.975), 120.0);
    }
}
