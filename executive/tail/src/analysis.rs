//! The pipeline of one analysis: validate the request, choose the threshold, run the order-based
//! checks, decide whether to decluster, fit, compute every figure with its interval, and attach
//! to each figure the caveats of the checks that weaken it. [`analyse`] runs the stages in order;
//! each stage after the fit is a method of `Fitted` (the fitted tail and what it was fitted from)
//! that returns its part of the report and adds its caveats to `Caveats`.

use rand::SeedableRng;
use rand::rngs::StdRng;
use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, Normal};

use crate::checks::{self, NOT_KEPT};
use crate::cluster::{self, Cluster};
use crate::error::TailError;
use crate::input::{Data, Input};
use crate::predict::{self, Basis, Tail};
use crate::report::{
    Check, Checks, Clusters, Estimate, Exceedance, FitBasis, InputKind, Method, Methods, Quantile, SizeCount,
    StabilityRow, TailPoint, TailReport, Validation, Verdict,
};
use crate::threshold::{self, MIN_EXCEEDANCES, Threshold, ThresholdRule};

/// How to analyse. `Default` is the documented rule set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Options {
    pub threshold: ThresholdRule,
    /// Level of every interval; checks fail at α = 1 − confidence.
    pub confidence: f64,
    /// Seed of the bootstraps (extremal index, goodness of fit): the same input gives the same report.
    pub seed: u64,
    /// Runs declustering's run length; `None`: Ferro & Segers' choice from θ̂.
    pub run_length: Option<usize>,
    /// Cluster-bootstrap replicates for the extremal index's interval.
    pub extremal_replicates: usize,
    /// Parametric-bootstrap replicates for the goodness-of-fit p-value.
    pub fit_replicates: usize,
    /// Per-release probabilities of the pWCETs.
    pub quantile_levels: Vec<f64>,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            threshold: ThresholdRule::default(),
            confidence: 0.95,
            seed: 0x7a11,
            run_length: None,
            extremal_replicates: 200,
            fit_replicates: 99,
            quantile_levels: vec![1e-6, 1e-9],
        }
    }
}

fn validate(releases_per_hour: f64, deadline_us: f64, bounds: &[f64], o: &Options) -> Result<(), TailError> {
    if !(o.confidence > 0.0 && o.confidence < 1.0) {
        return Err(TailError::Confidence { value: o.confidence });
    }
    if !(releases_per_hour.is_finite() && releases_per_hour > 0.0) {
        return Err(TailError::ReleaseRate { value: releases_per_hour });
    }
    if let Some(&value) = std::iter::once(&deadline_us).chain(bounds).find(|b| !(b.is_finite() && **b > 0.0)) {
        return Err(TailError::Bound { value });
    }
    if let Some(&value) = o.quantile_levels.iter().find(|p| !(**p > 0.0 && **p < 1.0)) {
        return Err(TailError::QuantileLevel { value });
    }
    o.threshold.validate()
}

/// The order-based findings, where the series was kept.
struct Order {
    independence: Check,
    extremal_index: Check,
    clusters: Vec<Cluster>,
    times: Vec<usize>,
    run_length: usize,
    run_length_rule: String,
    clustered: bool,
}

fn order_checks(series: &[f64], u: f64, o: &Options, rng: &mut StdRng) -> Order {
    let alpha = 1.0 - o.confidence;
    let times = cluster::exceedance_times(series, u);
    let independence = checks::independence(series, u, alpha);
    let ei = cluster::extremal_index(&times, o.confidence, o.extremal_replicates, rng);
    let extremal_index = match ei {
        Some(e) => Check {
            test: format!("Ferro–Segers intervals estimator, cluster bootstrap ({} replicates)", o.extremal_replicates),
            statistic: Some(e.theta),
            p_value: None,
            interval: Some(e.interval),
            verdict: if e.interval[1] < 1.0 { Verdict::Fail } else { Verdict::Pass },
            note: "θ is the reciprocal of the mean burst size at the threshold; a fail (interval below 1) means clustering"
                .into(),
        },
        None => checks::not_available("Ferro–Segers intervals estimator", "too few exceedances"),
    };
    let (run_length, run_length_rule) = match (o.run_length, ei) {
        (Some(r), _) => (r, "set by the options".to_string()),
        (None, Some(e)) => (
            e.run_length,
            "Ferro & Segers (2003): the ⌈θ̂N⌉−1 longest interexceedance times separate clusters".to_string(),
        ),
        (None, None) => (0, "every exceedance its own cluster (θ could not be estimated)".to_string()),
    };
    let clusters = cluster::decluster(series, &times, run_length);
    let clustered = independence.verdict == Verdict::Fail || extremal_index.verdict == Verdict::Fail;
    Order { independence, extremal_index, clusters, times, run_length, run_length_rule, clustered }
}

fn cluster_report(c: &[Cluster], order: &Order, n: f64, per_hour: f64, used: bool) -> Clusters {
    let max_size = c.iter().map(|c| c.size).max().unwrap_or(0) as u64;
    let mut sizes: Vec<SizeCount> = (1..=max_size).map(|size| SizeCount { size, count: 0 }).collect();
    for cl in c {
        sizes[cl.size - 1].count += 1;
    }
    sizes.retain(|s| s.count > 0);
    let k = c.len().max(1) as f64;
    Clusters {
        run_length: order.run_length as u64,
        run_length_rule: order.run_length_rule.clone(),
        count: c.len() as u64,
        per_hour: c.len() as f64 / n * per_hour,
        mean_size: c.iter().map(|c| c.size as f64).sum::<f64>() / k,
        max_size,
        sizes,
        mean_span: c.iter().map(|c| (c.last - c.first + 1) as f64).sum::<f64>() / k,
        max_span: c.iter().map(|c| (c.last - c.first + 1) as u64).max().unwrap_or(0),
        used_for_fit: used,
    }
}

/// The order-based checks and the clusters for the report; not available for a histogram.
fn order_report(order: Option<Order>, n: f64, per_hour: f64, declustered: bool) -> (Check, Check, Option<Clusters>) {
    match order {
        Some(o) => {
            let c = cluster_report(&o.clusters, &o, n, per_hour, declustered);
            (o.independence, o.extremal_index, Some(c))
        }
        None => (
            checks::not_available("Ljung–Box on the exceedance indicators", NOT_KEPT),
            checks::not_available("Ferro–Segers intervals estimator", NOT_KEPT),
            None,
        ),
    }
}

/// Caveats by what they weaken.
#[derive(Default)]
struct Caveats {
    /// Every figure, fitted or counted.
    all: Vec<String>,
    /// The figures from the fitted tail.
    tail: Vec<String>,
    /// The figures counted in the data.
    empirical: Vec<String>,
}

impl Caveats {
    fn for_figure(&self, method: Method, own: Vec<String>) -> Vec<String> {
        let scoped = if method == Method::Tail { &self.tail } else { &self.empirical };
        self.all.iter().chain(scoped).cloned().chain(own).collect()
    }

    /// Every caveat once, in order: the general ones, the tail's, the counted figures', then each
    /// figure's own.
    fn listed(&self, exceedance: &[Exceedance], quantiles: &[Quantile]) -> Vec<String> {
        let mut caveats: Vec<String> = Vec::new();
        for c in self.all.iter().chain(&self.tail).chain(&self.empirical).chain(
            exceedance.iter().flat_map(|e| e.caveats.iter()).chain(quantiles.iter().flat_map(|q| q.caveats.iter())),
        ) {
            if !caveats.contains(c) {
                caveats.push(c.clone());
            }
        }
        caveats
    }
}

fn sig(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if (1e-3..1e4).contains(&x.abs()) {
        format!("{:.3}", x).trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{x:.2e}")
    }
}

/// The threshold, the order-based findings and the tail fitted above the threshold: what every
/// stage after the fit reads.
struct Fitted<'a> {
    data: Data<'a>,
    options: &'a Options,
    threshold: Threshold,
    order: Option<Order>,
    /// Fitted to cluster maxima: the exceedances cluster and form enough clusters to fit.
    declustered: bool,
    tail: Tail,
}

impl<'a> Fitted<'a> {
    /// Decides whether to decluster and fits the tail to the cluster maxima or to all exceedances.
    fn new(
        data: Data<'a>,
        threshold: Threshold,
        order: Option<Order>,
        options: &'a Options,
    ) -> Result<Self, TailError> {
        let declustered = matches!(&order, Some(o) if o.clustered && o.clusters.len() as u64 >= MIN_EXCEEDANCES);
        let basis = match &order {
            Some(o) if declustered => Basis::Clusters(&o.clusters),
            _ => Basis::All,
        };
        let tail = Tail::build(&data, threshold.value, basis, options.confidence)?;
        Ok(Self { data, options, threshold, order, declustered, tail })
    }

    fn alpha(&self) -> f64 {
        1.0 - self.options.confidence
    }

    /// The clustering caveats: unchecked (histogram), declustered, or clustered but too few clusters.
    fn clustering_caveats(&self, cav: &mut Caveats) {
        match &self.order {
            None => cav.all.push(
                "independence and stationarity were not checked (only the histogram was kept): if releases cluster, the intervals are too narrow"
                    .into(),
            ),
            Some(o) if o.clustered => {
                let theta = o.extremal_index.statistic.map_or("?".into(), sig);
                let lb = o.independence.p_value.map_or("?".into(), sig);
                if self.declustered {
                    let size = self.tail.clusters.map_or(1.0, |(_, s)| s);
                    cav.tail.push(format!(
                        "exceedances cluster (θ = {theta}, Ljung–Box p = {lb}): fitted to {} cluster maxima (runs, r = {}), each burst counted as its mean size of {:.1} releases, an upper estimate where only a burst's peak passes the bound",
                        o.clusters.len(),
                        o.run_length,
                        size
                    ));
                } else {
                    cav.tail.push(format!(
                        "exceedances cluster (θ = {theta}, Ljung–Box p = {lb}) but form only {} clusters, too few to fit their maxima: fitted to all exceedances, so the intervals are too narrow",
                        o.clusters.len()
                    ));
                }
                cav.empirical.push(format!(
                    "exceedances cluster (θ = {theta}): the counted rate's binomial interval is too narrow"
                ));
            }
            Some(_) => {}
        }
    }

    /// Anderson–Darling with its bootstrap p-value, and its caveat where it fails.
    fn fit_check(&self, rng: &mut StdRng, cav: &mut Caveats) -> Check {
        let tail = &self.tail;
        let check = checks::goodness_of_fit(&tail.excesses, &tail.fit, self.options.fit_replicates, rng, self.alpha());
        if check.verdict == Verdict::Fail {
            cav.tail.push(format!(
                "the GPD fits the {} values poorly (Anderson–Darling p = {}): extrapolated figures are doubtful",
                tail.excesses.total,
                check.p_value.map_or("?".into(), sig)
            ));
        }
        check
    }

    /// First half against second half, of the cluster starts where declustered, else of the
    /// exceedances; and its caveat where it fails.
    fn stationarity(&self, cav: &mut Caveats) -> Check {
        let check = match (&self.order, self.data.series) {
            (Some(o), Some(s)) => {
                let starts: Vec<usize> = o.clusters.iter().map(|c| c.first).collect();
                let (events, unit) =
                    if self.declustered { (&starts, "cluster starts") } else { (&o.times, "exceedances") };
                checks::stationarity(s, events, self.alpha(), unit)
            }
            _ => checks::not_available("first half against second half", NOT_KEPT),
        };
        if check.verdict == Verdict::Fail {
            cav.all.push(format!(
                "the two halves of the run differ (p = {}): the tail may drift, and the figures describe this run only",
                check.p_value.map_or("?".into(), sig)
            ));
        }
        check
    }

    /// The stability table and its check, and the check's caveat where it fails.
    fn threshold_stability(&self, cav: &mut Caveats) -> (Vec<StabilityRow>, Check) {
        let z = Normal::standard().inverse_cdf(1.0 - self.alpha() / 2.0);
        let (rows, check) = threshold::stability(&self.data, &self.threshold, z);
        if check.verdict == Verdict::Fail {
            cav.tail.push(format!("the fitted shape is not stable above the threshold: {}", check.note));
        }
        (rows, check)
    }

    /// The caveats of the fit itself: a non-regular shape, a flat likelihood, few values.
    fn fit_caveats(&self, cav: &mut Caveats) {
        let tail = &self.tail;
        if !tail.fit.regular {
            cav.tail.push(format!(
                "shape {:.2} ≤ −0.5: the likelihood is not regular there (Smith 1985), the intervals are rough",
                tail.fit.gpd.shape
            ));
        }
        if tail.region.open {
            cav.tail.push("the likelihood is flat in some direction: some intervals are cut short".into());
        }
        if tail.excesses.total < 100.0 {
            cav.tail.push(format!("only {} values fitted: the intervals are wide", tail.excesses.total));
        }
    }

    /// Out of sample: fit the first half, predict the second half's counts at `levels`; a caveat
    /// for each level whose count falls outside its predicted interval.
    fn validation(&self, levels: &[(f64, String)], cav: &mut Caveats) -> Vec<Validation> {
        let validation = match self.data.series {
            Some(s) => {
                let r = self.declustered.then(|| self.order.as_ref().map_or(0, |o| o.run_length));
                predict::validate(s, &self.options.threshold, r, levels, self.options.confidence).unwrap_or_else(|e| {
                    cav.tail.push(format!("no validation: the first half alone cannot be fitted ({e})"));
                    Vec::new()
                })
            }
            None => Vec::new(),
        };
        for v in validation.iter().filter(|v| !v.inside) {
            let side = if (v.observed as f64) < v.interval[0] { "pessimistic" } else { "optimistic" };
            cav.tail.push(format!(
                "validation: fitted on the first half, {} µs ({}) was exceeded {} times in the second half against [{}, {}] predicted: the fit is {side} there",
                sig(v.bound_us),
                v.level,
                v.observed,
                sig(v.interval[0]),
                sig(v.interval[1])
            ));
        }
        validation
    }

    /// P(> b) per release and per hour at each level, with its own caveats and those that weaken it.
    fn exceedances(&self, levels: &[(f64, String)], per_hour: f64, cav: &Caveats) -> Vec<Exceedance> {
        let (data, tail, u) = (&self.data, &self.tail, self.threshold.value);
        let n = data.n as f64;
        let observable = 1.0 / n;
        levels
            .iter()
            .map(|&(b, _)| {
                let pr = tail.probability(data, b);
                let mut own = Vec::new();
                if pr.method == Method::Empirical {
                    own.push(format!(
                        "{} µs is below the {} µs threshold: the counted rate, not the fitted tail",
                        sig(b),
                        sig(u)
                    ));
                }
                if pr.beyond_endpoint {
                    own.push(format!(
                        "{} µs lies beyond the fitted tail's endpoint ({} µs): p = 0 within the fit; only the upper limit is informative",
                        sig(b),
                        sig(u + tail.fit.gpd.endpoint().unwrap_or(f64::INFINITY))
                    ));
                } else if pr.method == Method::Tail && pr.p < observable {
                    own.push(extrapolated(pr.p, n));
                }
                if pr.method == Method::Tail {
                    own.extend(against_the_count(data.count_above(b), n, b, pr.interval));
                }
                Exceedance {
                    bound_us: b,
                    p_per_release: pr.p,
                    interval: pr.interval,
                    per_hour: pr.p * per_hour,
                    per_hour_interval: pr.interval.map(|p| p * per_hour),
                    bursts_per_hour: match (pr.method, tail.clusters) {
                        (Method::Tail, Some((_, size))) => Some(pr.p / size * per_hour),
                        _ => None,
                    },
                    method: pr.method,
                    caveats: cav.for_figure(pr.method, own),
                }
            })
            .collect()
    }

    /// The pWCETs at the options' per-release probabilities.
    fn quantiles(&self, cav: &Caveats) -> Vec<Quantile> {
        let n = self.data.n as f64;
        let observable = 1.0 / n;
        self.options
            .quantile_levels
            .iter()
            .map(|&p| {
                let (latency_us, interval, method) = self.tail.latency(&self.data, p);
                let own = if method == Method::Tail && p < observable { vec![extrapolated(p, n)] } else { Vec::new() };
                Quantile { p_per_release: p, latency_us, interval, method, caveats: cav.for_figure(method, own) }
            })
            .collect()
    }

    /// P(X > x) with its band at 61 points from the threshold. The curve spans the data, the
    /// deadline and the bounds, and the smallest-p pWCET unless that lies far beyond them (a very
    /// heavy fitted tail would squash everything else).
    fn tail_curve(&self, deadline_us: f64, bounds: &[f64]) -> Vec<TailPoint> {
        let (data, tail, u) = (&self.data, &self.tail, self.threshold.value);
        let smallest = self.options.quantile_levels.iter().copied().fold(1.0, f64::min);
        let span = [data.max(), deadline_us].into_iter().chain(bounds.iter().copied()).fold(u, f64::max);
        let far = tail.latency(data, smallest.min(tail.zeta * 0.5)).0;
        let x_max = if far <= 3.0 * span { span.max(far) } else { span } * 1.02;
        (0..=60)
            .map(|i| {
                let x = u + (x_max - u) * f64::from(i) / 60.0;
                let pr = tail.probability(data, x.max(u * (1.0 + 1e-12) + 1e-9));
                TailPoint { latency_us: x, p_per_release: pr.p, interval: pr.interval }
            })
            .collect()
    }

    /// How each part was done, in words.
    fn methods(&self) -> Methods {
        let (declustered, confidence) = (self.declustered, self.options.confidence);
        Methods {
            fit: format!(
                "GPD fitted by maximum likelihood (Grimshaw's profile, argmin's Brent) to the {} {} above {} µs",
                self.tail.excesses.total,
                if declustered { "cluster maxima" } else { "exceedances" },
                sig(self.threshold.value)
            ),
            intervals: format!(
                "profile likelihood: each figure's range over the region ℓ ≥ ℓ̂ − ½χ²₁({confidence}), traced along 32 rays; ζ_u by Clopper–Pearson{}; combined in quadrature (log scale for probabilities, µs for pWCETs)",
                if declustered { " on the cluster count" } else { "" }
            ),
            probability: if declustered {
                "p = (clusters per release) × P(cluster peak > b) × (mean cluster size) = ζ_u·(1 − F_c(b − u)); below the threshold, the counted rate".into()
            } else {
                "p = ζ_u·(1 − F(b − u)); below the threshold, the counted rate".into()
            },
            clustering: "extremal index by the Ferro–Segers (2003) intervals estimator; runs declustering, fitted to cluster maxima when Ljung–Box or θ shows clustering".into(),
            validation: if self.data.series.is_some() {
                "the first half fitted by the same rule; each level's second-half count predicted as n₂·p, its interval from the Poisson quantiles at the ends of p's interval".into()
            } else {
                format!("validation {NOT_KEPT}")
            },
        }
    }
}

/// "How often will it miss?" — the extreme-value analysis of one bench run.
///
/// `releases_per_hour` is the task's rate × 3600; `deadline_us` and `bounds` are the levels
/// whose per-release exceedance probability is reported (the deadline first).
pub fn analyse(
    input: Input<'_>,
    releases_per_hour: f64,
    deadline_us: f64,
    bounds: &[f64],
    options: &Options,
) -> Result<TailReport, TailError> {
    validate(releases_per_hour, deadline_us, bounds, options)?;
    let data = Data::new(input)?;
    if data.n <= MIN_EXCEEDANCES {
        return Err(TailError::TooFewSamples { count: data.n, needed: MIN_EXCEEDANCES + 1 });
    }
    let threshold = threshold::choose(&data, &options.threshold)?;
    let mut rng = StdRng::seed_from_u64(options.seed);
    let order = data.series.map(|s| order_checks(s, threshold.value, options, &mut rng));
    let f = Fitted::new(data, threshold, order, options)?;

    let mut cav = Caveats::default();
    f.clustering_caveats(&mut cav);
    let fit_check = f.fit_check(&mut rng, &mut cav);
    let stationarity = f.stationarity(&mut cav);
    let (threshold_stability, threshold_check) = f.threshold_stability(&mut cav);
    f.fit_caveats(&mut cav);

    let mut levels = vec![(deadline_us, "deadline".to_string())];
    levels.extend(bounds.iter().map(|&b| (b, "bound".to_string())));
    let validation = f.validation(&levels, &mut cav);
    let exceedance = f.exceedances(&levels, releases_per_hour, &cav);
    let quantiles = f.quantiles(&cav);
    let tail_curve = f.tail_curve(deadline_us, bounds);
    let caveats = cav.listed(&exceedance, &quantiles);
    let methods = f.methods();

    let (n, u, declustered, tail) = (f.data.n, f.threshold.value, f.declustered, &f.tail);
    let (independence, extremal_index, clusters) = order_report(f.order, n as f64, releases_per_hour, declustered);
    Ok(TailReport {
        input: if f.data.series.is_some() { InputKind::Series } else { InputKind::Histogram },
        samples: n,
        releases_per_hour,
        deadline_us,
        confidence: options.confidence,
        threshold_us: u,
        threshold_rule: f.threshold.rule,
        threshold_rate: Estimate { value: tail.zeta, interval: tail.zeta_interval },
        exceedances: f.threshold.exceedances,
        fitted: tail.excesses.total as u64,
        fit_basis: if declustered { FitBasis::ClusterMaxima } else { FitBasis::AllExceedances },
        shape: Estimate { value: tail.fit.gpd.shape, interval: tail.region.range(|g| g.shape) },
        scale: Estimate { value: tail.fit.gpd.scale, interval: tail.region.range(|g| g.scale) },
        exceedance,
        quantiles,
        checks: Checks { independence, extremal_index, stationarity, fit: fit_check, threshold: threshold_check },
        clusters,
        validation,
        threshold_stability,
        tail_curve,
        caveats,
        methods,
    })
}

/// Where the run itself passed `b` often enough to count (at least [`COUNTABLE`] times), the
/// counted rate beside the fitted interval: a caveat when the fit misses its own data there.
fn against_the_count(count: u64, n: f64, b: f64, interval: [f64; 2]) -> Option<String> {
    let counted = count as f64 / n;
    let side = if counted > interval[1] { "under-predicts" } else if counted < interval[0] { "over-predicts" } else { return None };
    (count >= COUNTABLE).then(|| format!("the run itself passed {} µs {count} times ({counted:.2e} per release), outside the fit's interval: the fit {side} its own data there", sig(b)))
}

/// Exceedances of a bound that the run counts well enough to check the fit against.
const COUNTABLE: u64 = 10;

fn extrapolated(p: f64, n: f64) -> String {
    format!("extrapolated {:.1} decades below the 1/{} the run itself can show", (1.0 / (n * p)).log10(), n)
}

/// `(x, P(X > x))` of a series or histogram, for [`svg`](crate::svg).
pub fn empirical_exceedance(input: Input<'_>) -> Result<Vec<(f64, f64)>, TailError> {
    Ok(Data::new(input)?.exceedance_curve())
}

#[cfg(test)]
mod tests {
    use super::against_the_count;

    #[test]
    fn a_fit_that_misses_what_the_run_counted_says_so_and_only_then() {
        let interval = [2.72e-3, 3.64e-3];
        let under = against_the_count(920, 119_661.0, 500.0, interval).expect("920 of 119 661 lies above the interval");
        assert!(under.contains("under-predicts") && under.contains("920 times"), "{under}");
        assert!(against_the_count(100, 119_661.0, 500.0, interval).unwrap().contains("over-predicts"));
        assert_eq!(against_the_count(380, 119_661.0, 500.0, interval), None, "inside the interval");
        assert_eq!(against_the_count(5, 1_000.0, 500.0, [1e-4, 1e-3]), None, "too few to count");
    }
}
