//! Clustering of threshold exceedances in release order: the extremal index θ by the
//! Ferro–Segers (2003) intervals estimator with their cluster bootstrap, and runs declustering.
//! A host that stalls the CPU for a few milliseconds delays several consecutive releases: those
//! exceedances are one event, not several independent ones, and counting them as independent
//! makes every interval too narrow. Declustering turns each burst into one cluster maximum.

use rand::Rng;
use rand::rngs::StdRng;

/// Release indices of the values above `u`.
pub(crate) fn exceedance_times(series: &[f64], u: f64) -> Vec<usize> {
    series.iter().enumerate().filter(|(_, x)| **x > u).map(|(i, _)| i).collect()
}

/// Ferro & Segers (2003): θ̂ from the interexceedance times T, capped at 1.
fn intervals_estimator(gaps: impl Iterator<Item = usize> + Clone) -> Option<f64> {
    let count = gaps.clone().count();
    if count == 0 {
        return None;
    }
    let max = gaps.clone().max().unwrap_or(0);
    let (s1, s2) = if max <= 2 {
        gaps.fold((0.0, 0.0), |(a, b), t| (a + t as f64, b + (t * t) as f64))
    } else {
        gaps.fold((0.0, 0.0), |(a, b), t| {
            let t = t as f64;
            (a + (t - 1.0), b + (t - 1.0) * (t - 2.0))
        })
    };
    (s2 > 0.0).then(|| (2.0 * s1 * s1 / (count as f64 * s2)).min(1.0))
}

/// The extremal index with its bootstrap interval, and the run length it implies.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ExtremalIndex {
    pub theta: f64,
    pub interval: [f64; 2],
    /// Ferro & Segers' declustering: the C − 1 largest interexceedance times (C = ⌈θ̂N⌉)
    /// separate clusters, i.e. runs declustering with this run length.
    pub run_length: usize,
}

/// θ̂ and its interval from `replicates` cluster-bootstrap samples (Ferro & Segers 2003, §4):
/// intercluster times and whole clusters' intracluster times resampled with replacement.
pub(crate) fn extremal_index(
    times: &[usize],
    confidence: f64,
    replicates: usize,
    rng: &mut StdRng,
) -> Option<ExtremalIndex> {
    let gaps: Vec<usize> = times.windows(2).map(|w| w[1] - w[0]).collect();
    let theta = intervals_estimator(gaps.iter().copied())?;
    let n = times.len();
    let mut sorted = gaps.clone();
    sorted.sort_unstable_by(|a, b| b.cmp(a));
    let mut c = ((theta * n as f64).ceil() as usize).clamp(1, n);
    // Ties: reduce C until the (C−1)-th largest time is strictly above the C-th.
    while c > 1 && c <= sorted.len() && sorted[c - 2] == sorted[c - 1] {
        c -= 1;
    }
    let run_length = if c > sorted.len() { 0 } else { sorted[c - 1] };
    let (between, within) = split(&gaps, run_length);
    let mut draws: Vec<f64> = Vec::with_capacity(replicates);
    let mut sample = Vec::with_capacity(gaps.len());
    for _ in 0..replicates {
        sample.clear();
        if !between.is_empty() {
            sample.extend((0..between.len()).map(|_| between[rng.random_range(0..between.len())]));
        }
        for _ in 0..within.len() {
            sample.extend_from_slice(&within[rng.random_range(0..within.len())]);
        }
        if let Some(t) = intervals_estimator(sample.iter().copied()) {
            draws.push(t);
        }
    }
    if draws.is_empty() {
        return Some(ExtremalIndex { theta, interval: [theta, theta], run_length });
    }
    draws.sort_by(f64::total_cmp);
    let alpha = 1.0 - confidence;
    let at = |q: f64| draws[((q * draws.len() as f64) as usize).min(draws.len() - 1)];
    Some(ExtremalIndex { theta, interval: [at(alpha / 2.0), at(1.0 - alpha / 2.0)], run_length })
}

/// Intercluster times (T > r) and each cluster's list of intracluster times.
fn split(gaps: &[usize], r: usize) -> (Vec<usize>, Vec<Vec<usize>>) {
    let mut between = Vec::new();
    let mut within = vec![Vec::new()];
    for &t in gaps {
        if t > r {
            between.push(t);
            within.push(Vec::new());
        } else {
            within.last_mut().expect("one open cluster").push(t);
        }
    }
    (between, within)
}

/// One cluster of exceedances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Cluster {
    pub first: usize,
    pub last: usize,
    pub size: usize,
    pub peak: f64,
}

/// Runs declustering: a cluster ends once `r` consecutive releases stay at or below the
/// threshold, i.e. two exceedances `T > r` releases apart belong to different clusters.
pub(crate) fn decluster(series: &[f64], times: &[usize], r: usize) -> Vec<Cluster> {
    let mut out: Vec<Cluster> = Vec::new();
    for &t in times {
        match out.last_mut() {
            Some(c) if t - c.last <= r => {
                c.last = t;
                c.size += 1;
                c.peak = c.peak.max(series[t]);
            }
            _ => out.push(Cluster { first: t, last: t, size: 1, peak: series[t] }),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn intervals_estimator_matches_its_formula() {
        // Gaps 1, 1, 10, 1, 10: max > 2, so θ̂ = 2(Σ(T−1))² / ((N−1) Σ(T−1)(T−2)).
        let gaps = [1, 1, 10, 1, 10];
        let want = 2.0 * 18.0f64.powi(2) / (5.0 * 144.0);
        assert!((intervals_estimator(gaps.iter().copied()).unwrap() - want).abs() < 1e-12);
        // All gaps ≤ 2: the first form, capped at 1.
        assert_eq!(intervals_estimator([2, 2, 2].iter().copied()), Some(1.0));
    }

    #[test]
    fn runs_declustering_splits_at_the_run_length() {
        let series: Vec<f64> = (0..30).map(|i| i as f64).collect();
        let times = [1, 2, 3, 10, 11, 20];
        let sut = decluster(&series, &times, 3);
        assert_eq!(sut.len(), 3);
        assert_eq!((sut[0].first, sut[0].last, sut[0].size, sut[0].peak), (1, 3, 3, 3.0));
        assert_eq!(sut[2].size, 1);
        assert_eq!(decluster(&series, &times, 0).len(), 6);
        assert_eq!(decluster(&series, &times, 9).len(), 1);
    }

    #[test]
    fn bursts_give_a_small_extremal_index_and_a_run_length_between_bursts() {
        let mut rng = StdRng::seed_from_u64(7);
        // Bursts of 4 consecutive exceedances, about 100 releases apart (20 + exponential).
        let mut times = Vec::new();
        let mut t = 0;
        for _ in 0..200 {
            t += 20 + (-(1.0 - rng.random::<f64>()).ln() * 80.0) as usize;
            times.extend(t..t + 4);
        }
        let sut = extremal_index(&times, 0.95, 200, &mut rng).unwrap();
        assert!(sut.theta < 0.5 && sut.interval[1] < 0.6, "{sut:?}");
        assert!((1..20).contains(&sut.run_length), "{sut:?}");
    }
}
