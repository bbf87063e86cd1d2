//! `timing-tail`: "how often will it miss?" from a bench run's release latencies or response
//! times, by extreme value theory — measurement-based probabilistic timing analysis (MBPTA) as in
//! Cucu-Grosjean et al. (2012) and the chronovise framework (Reghenzani et al.) — with checks of
//! its own assumptions beside every figure.
//!
//! [`analyse`] takes a release-ordered series (or, where only an HDR histogram was kept, its bins),
//! picks a threshold ([`ThresholdRule`]), fits a generalised Pareto distribution to the exceedances
//! by maximum likelihood, and reports the per-release probability of exceeding the deadline and
//! other bounds, the pWCETs at 1e-6 and 1e-9 per release, each with a profile-likelihood interval.
//! It checks independence (Ljung–Box on the exceedance indicators, and the extremal index),
//! stationarity (first half against second) and goodness of fit (Anderson–Darling, bootstrap
//! p-value), declusters bursts of exceedances, refits over a range of thresholds, and validates
//! out of sample (fit the first half, predict the second). A failed check puts a caveat beside each
//! figure it weakens. [`summary`] renders a few terminal lines, [`svg`] the exceedance plot.
//!
//! Pipeline, one module a stage: `input` (validated sample) → `threshold` → `cluster` and `checks`
//! → `gpd` (fit) → `profile` (intervals) → `predict` (figures, validation) → `report`; `analysis`
//! runs it, `summary` and `plot` render it.
//!
//! References:
//! - S. Coles (2001), *An Introduction to Statistical Modeling of Extreme Values*, Springer:
//!   peaks over threshold, profile likelihood, threshold stability, declustering (ch. 4–5).
//! - C. A. T. Ferro and J. Segers (2003), "Inference for clusters of extreme values", JRSS B 65(2):
//!   the intervals estimator of the extremal index and its cluster bootstrap.
//! - L. Cucu-Grosjean et al. (2012), "Measurement-based probabilistic timing analysis for
//!   multi-path programs", ECRTS; F. Reghenzani, G. Massari, W. Fornaciari, "chronovise: a
//!   framework for measurement-based probabilistic timing analysis" (and their EVT survey).
//! - S. D. Grimshaw (1993), "Computing maximum likelihood estimates for the generalized Pareto
//!   distribution", Technometrics 35(2); R. L. Smith (1985), "Maximum likelihood estimation in a
//!   class of nonregular cases", Biometrika 72(1); J. R. M. Hosking and J. R. Wallis (1987),
//!   "Parameter and quantile estimation for the generalized Pareto distribution", Technometrics 29(3).
//! - V. Choulakian and M. A. Stephens (2001), "Goodness-of-fit tests for the generalized Pareto
//!   distribution", Technometrics 43(4).

mod analysis;
mod checks;
mod cluster;
mod error;
mod gpd;
mod input;
mod plot;
mod predict;
mod profile;
mod report;
mod summary;
mod threshold;

pub use analysis::{Options, analyse, empirical_exceedance};
pub use error::TailError;
pub use gpd::Gpd;
pub use input::Input;
pub use plot::svg;
pub use report::{
    Check, Checks, Clusters, Estimate, Exceedance, FitBasis, InputKind, Method, Methods, Quantile, SizeCount,
    StabilityRow, TailPoint, TailReport, Validation, Verdict,
};
pub use summary::summary;
pub use threshold::{MIN_EXCEEDANCES, ThresholdRule};
