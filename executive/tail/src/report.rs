//! The report of one analysis: plain data, serialisable, with every figure's interval and the
//! caveats of the checks that weaken it beside it. Nothing here computes; `analysis` fills it.

use serde::{Deserialize, Serialize};

/// A point estimate with its interval at the report's confidence.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    pub value: f64,
    pub interval: [f64; 2],
}

/// The outcome of one assumption check.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    Pass,
    Fail,
    /// The data needed for the check were not kept (a histogram has no release order), or too
    /// few to run it.
    NotAvailable,
}

/// One assumption check: which test, its statistic, its p-value where it has one, the verdict at
/// the report's level (α = 1 − confidence) and a one-line caveat on how to read it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Check {
    pub test: String,
    pub statistic: Option<f64>,
    pub p_value: Option<f64>,
    /// The statistic's interval, where the check has one (the extremal index).
    pub interval: Option<[f64; 2]>,
    pub verdict: Verdict,
    pub note: String,
}

/// The checks of the assumptions behind the figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checks {
    /// Ljung–Box on the threshold-exceedance indicators.
    pub independence: Check,
    /// Ferro–Segers intervals estimator of θ; fails where θ is clearly below 1 (clustering).
    pub extremal_index: Check,
    /// First half against second half.
    pub stationarity: Check,
    /// Anderson–Darling of the fitted values against the fitted GPD.
    pub fit: Check,
    /// The fitted shape against the shapes fitted at higher thresholds.
    pub threshold: Check,
}

/// How a figure was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// From the fitted tail (peaks over threshold).
    Tail,
    /// Counted in the data: the bound lies below the threshold.
    Empirical,
}

/// The chance that one release exceeds a bound.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Exceedance {
    pub bound_us: f64,
    pub p_per_release: f64,
    pub interval: [f64; 2],
    /// Expected releases over the bound per hour: `p_per_release × releases_per_hour`.
    pub per_hour: f64,
    pub per_hour_interval: [f64; 2],
    /// Bursts (clusters) that reach the bound, per hour, where the fit is on cluster maxima.
    pub bursts_per_hour: Option<f64>,
    pub method: Method,
    /// Why this figure may be off: the failed checks that weaken it, and its own limits.
    pub caveats: Vec<String>,
}

/// A probabilistic WCET: the latency exceeded with a given probability per release.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Quantile {
    pub p_per_release: f64,
    pub latency_us: f64,
    pub interval: [f64; 2],
    pub method: Method,
    pub caveats: Vec<String>,
}

/// How many clusters (bursts) of a given size, in exceedances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SizeCount {
    pub size: u64,
    pub count: u64,
}

/// The clusters of threshold exceedances found by runs declustering.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Clusters {
    /// A cluster ends after this many consecutive releases below the threshold.
    pub run_length: u64,
    pub run_length_rule: String,
    pub count: u64,
    pub per_hour: f64,
    /// Exceedances per cluster.
    pub mean_size: f64,
    pub max_size: u64,
    pub sizes: Vec<SizeCount>,
    /// Releases from a cluster's first exceedance to its last, inclusive.
    pub mean_span: f64,
    pub max_span: u64,
    /// True where the tail was fitted to the cluster maxima (clustering was detected).
    pub used_for_fit: bool,
}

/// Out-of-sample check: fitted on the first half, the exceedances predicted for the second.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Validation {
    pub bound_us: f64,
    /// Which level this is: the deadline, a bound, or a quantile of the first half.
    pub level: String,
    pub predicted: f64,
    pub interval: [f64; 2],
    pub observed: u64,
    pub inside: bool,
}

/// The fit at one threshold of the stability range.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StabilityRow {
    /// The threshold's quantile level in the data.
    pub quantile: f64,
    pub threshold_us: f64,
    pub exceedances: u64,
    /// With its Wald interval (observed information): a screen, not the headline interval.
    pub shape: Estimate,
    /// σ − ξ·u, constant above a threshold where the GPD holds (Coles 2001, ch. 4).
    pub modified_scale_us: f64,
    pub chosen: bool,
}

/// One point of the fitted tail, for plots.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TailPoint {
    pub latency_us: f64,
    pub p_per_release: f64,
    pub interval: [f64; 2],
}

/// What was fitted to the exceedances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FitBasis {
    AllExceedances,
    ClusterMaxima,
}

/// What the analysis was given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InputKind {
    Series,
    Histogram,
}

/// How each kind of figure was computed, in words.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Methods {
    pub fit: String,
    pub intervals: String,
    pub probability: String,
    pub clustering: String,
    pub validation: String,
}

/// "How often will it miss?": the extreme-value analysis of one bench run's latencies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TailReport {
    pub input: InputKind,
    pub samples: u64,
    pub releases_per_hour: f64,
    pub deadline_us: f64,
    pub confidence: f64,
    pub threshold_us: f64,
    pub threshold_rule: String,
    /// ζ_u: the fraction of releases above the threshold, with its binomial interval.
    pub threshold_rate: Estimate,
    pub exceedances: u64,
    /// How many values the GPD was fitted to (exceedances, or cluster maxima).
    pub fitted: u64,
    pub fit_basis: FitBasis,
    /// ξ of the fitted GPD.
    pub shape: Estimate,
    /// σ of the fitted GPD at the threshold, in µs.
    pub scale: Estimate,
    /// The deadline first, then each extra bound.
    pub exceedance: Vec<Exceedance>,
    pub quantiles: Vec<Quantile>,
    pub checks: Checks,
    pub clusters: Option<Clusters>,
    pub validation: Vec<Validation>,
    pub threshold_stability: Vec<StabilityRow>,
    pub tail_curve: Vec<TailPoint>,
    /// Every caveat of the report, each also beside the figures it weakens.
    pub caveats: Vec<String>,
    pub methods: Methods,
}

impl TailReport {
    /// The deadline's exceedance entry.
    pub fn deadline(&self) -> &Exceedance {
        &self.exceedance[0]
    }
}
