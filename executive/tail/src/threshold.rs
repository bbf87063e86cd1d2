//! Where the tail starts. Peaks over threshold trade bias (a threshold too low: the GPD does not
//! hold yet) against variance (too high: few exceedances). The default rule takes the 95th
//! percentile, a common MBPTA choice, but lowers it (not below the 80th) to keep at least 100
//! exceedances, since below about 100 the shape interval is too wide to say anything. The
//! stability table refits over the 0.90…0.99 quantiles, so a reader sees whether the shape drifts.

use serde::{Deserialize, Serialize};

use crate::error::TailError;
use crate::gpd;
use crate::input::Data;
use statrs::distribution::{ChiSquared, ContinuousCDF, Normal};

use crate::report::{Check, Estimate, StabilityRow};

/// Fewer exceedances than this and no tail is fitted.
pub const MIN_EXCEEDANCES: u64 = 30;

/// How the threshold is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ThresholdRule {
    /// The `q`-quantile, lowered to keep `min_exceedances` exceedances, never below the
    /// `lowest_q`-quantile.
    Quantile { q: f64, min_exceedances: u64, lowest_q: f64 },
    /// An explicit threshold, in µs.
    Fixed { threshold_us: f64 },
}

impl Default for ThresholdRule {
    fn default() -> Self {
        Self::Quantile { q: 0.95, min_exceedances: 100, lowest_q: 0.80 }
    }
}

impl ThresholdRule {
    pub(crate) fn validate(&self) -> Result<(), TailError> {
        match *self {
            Self::Quantile { q, lowest_q, .. } => {
                for v in [q, lowest_q] {
                    if !(v > 0.0 && v < 1.0) || lowest_q > q {
                        return Err(TailError::ThresholdQuantile { value: v });
                    }
                }
                Ok(())
            }
            Self::Fixed { threshold_us } if !threshold_us.is_finite() => Err(TailError::Bound { value: threshold_us }),
            Self::Fixed { .. } => Ok(()),
        }
    }
}

/// The chosen threshold.
#[derive(Debug, Clone)]
pub(crate) struct Threshold {
    pub value: f64,
    pub exceedances: u64,
    pub rule: String,
}

/// ⌈(1 − q)·n⌉, without the rounding error of 1 − q lifting an exact product by one.
fn above_quantile(q: f64, n: u64) -> u64 {
    ((1.0 - q) * n as f64 - 1e-9).ceil().max(0.0) as u64
}

/// A threshold with `k` values above it: midway between the (k+1)-th largest value and the next
/// larger one. Values recorded at a clock's resolution (or in histogram bins) stand for a bin, and
/// the threshold belongs on a bin edge: at the bin's value itself every excess would be half a bin
/// too long, which biases the shape (by about −0.01 for a 1 µs resolution and a 50 µs scale).
fn with_above(data: &Data, k: u64) -> f64 {
    let v = data.at_rank(data.n - 1 - k.min(data.n - 1));
    data.next_above(v).map_or(v, |next| 0.5 * (v + next))
}

pub(crate) fn choose(data: &Data, rule: &ThresholdRule) -> Result<Threshold, TailError> {
    let n = data.n;
    let (value, rule) = match *rule {
        ThresholdRule::Fixed { threshold_us } => (threshold_us, format!("set explicitly to {threshold_us} µs")),
        ThresholdRule::Quantile { q, min_exceedances, lowest_q } => {
            let nominal = above_quantile(q, n);
            let most = ((1.0 - lowest_q) * n as f64 + 1e-9).floor() as u64;
            let k = nominal.max(min_exceedances.min(most));
            let u = with_above(data, k);
            let text = if k == nominal {
                format!("the {} quantile of the {n} values", pct(q))
            } else {
                format!(
                    "the {} quantile of the {n} values: the {} quantile left fewer than {min_exceedances} exceedances (never below the {})",
                    pct(1.0 - k as f64 / n as f64),
                    pct(q),
                    pct(lowest_q)
                )
            };
            (u, text)
        }
    };
    let exceedances = data.count_above(value);
    if exceedances < MIN_EXCEEDANCES {
        return Err(TailError::TooFewExceedances { count: exceedances, needed: MIN_EXCEEDANCES, threshold_us: value });
    }
    Ok(Threshold { value, exceedances, rule })
}

fn pct(q: f64) -> String {
    let p = q * 100.0;
    if (p - p.round()).abs() < 1e-9 { format!("{:.0}th", p) } else { format!("{p:.1}th") }
}

/// A higher threshold enters the stability check only with this many exceedances and at most 70 %
/// of the chosen threshold's: with fewer, or with nearly the same exceedances, the shrunk
/// likelihood ratio is far from χ²₁ and the check failed 7–8 % of exact-GPD runs at α = 5 %.
const CHECK_EXCEEDANCES: u64 = 100;

/// Quantile levels of the stability table.
const LEVELS: [f64; 8] = [0.90, 0.92, 0.94, 0.95, 0.96, 0.97, 0.98, 0.99];

/// A refit at one threshold: its table row, its excesses and its fit.
type Refit = (StabilityRow, gpd::Excesses, gpd::Fit);

/// Refits over the stability levels (and at the chosen threshold), with Wald intervals of the
/// shape, and checks that the chosen shape lies inside the interval of every higher threshold.
pub(crate) fn stability(data: &Data, chosen: &Threshold, z: f64) -> (Vec<StabilityRow>, Check) {
    let fits: Vec<Refit> =
        stability_thresholds(data, chosen).into_iter().filter_map(|(q, u)| refit(data, q, u, chosen, z)).collect();
    let check = shape_check(&fits, chosen, z);
    (fits.into_iter().map(|r| r.0).collect(), check)
}

/// `(quantile, threshold)` of the stability table: the levels' thresholds and the chosen one,
/// ascending, each threshold once.
fn stability_thresholds(data: &Data, chosen: &Threshold) -> Vec<(f64, f64)> {
    let n = data.n;
    let mut thresholds: Vec<(f64, f64)> = LEVELS
        .iter()
        .map(|&q| (q, with_above(data, above_quantile(q, n))))
        .filter(|&(_, u)| u != chosen.value)
        .collect();
    thresholds.push((1.0 - chosen.exceedances as f64 / n as f64, chosen.value));
    thresholds.sort_by(|a, b| a.1.total_cmp(&b.1));
    thresholds.dedup_by(|a, b| a.1 == b.1);
    thresholds
}

/// The fit above `u`; `None` with too few exceedances or where the fit fails.
fn refit(data: &Data, quantile: f64, u: f64, chosen: &Threshold, z: f64) -> Option<Refit> {
    let ex = data.excesses(u);
    if (ex.total as u64) < MIN_EXCEEDANCES {
        return None;
    }
    let f = gpd::fit(&ex)?;
    let row = StabilityRow {
        quantile,
        threshold_us: u,
        exceedances: ex.total as u64,
        shape: Estimate { value: f.gpd.shape, interval: f.wald_shape(z) },
        modified_scale_us: f.gpd.scale - f.gpd.shape * u,
        chosen: u == chosen.value,
    };
    Some((row, ex, f))
}

/// Is the chosen shape plausible at every higher threshold with enough (and not nearly the same)
/// exceedances? The worst likelihood ratio, Bonferroni over those thresholds.
fn shape_check(fits: &[Refit], chosen: &Threshold, z: f64) -> Check {
    let test =
        "likelihood ratio of each higher threshold's shape against the chosen one, Bonferroni over the thresholds";
    let Some(base) = fits.iter().find(|r| r.0.chosen).map(|r| &r.0) else {
        return crate::checks::not_available(test, "the chosen threshold could not be refitted");
    };
    let above: Vec<&Refit> = fits
        .iter()
        .filter(|r| {
            r.0.threshold_us > chosen.value
                && r.0.exceedances >= CHECK_EXCEEDANCES
                && (r.0.exceedances as f64) <= 0.7 * chosen.exceedances as f64
        })
        .collect();
    if above.len() < 2 {
        return crate::checks::not_available(
            test,
            "fewer than two higher thresholds with 100 exceedances and at most 70 % of the chosen one's",
        );
    }
    // At a higher threshold, is the chosen shape plausible? The profile likelihood ratio at ξ̂_0,
    // shrunk by 1 − n_k/n_0 because the higher threshold's exceedances are a subset of the chosen
    // one's (the difference of the two estimates has variance Var_k − Var_0 = Var_k·(1 − n_k/n_0)).
    // Likelihood ratios rather than Wald: at a few dozen exceedances ξ̂ is far from normal.
    let lr = |r: &Refit| {
        let d = 2.0 * (r.2.log_lik - gpd::profile_at_shape(&r.1, &r.2, base.shape.value)).max(0.0);
        d / (1.0 - r.0.exceedances as f64 / base.exceedances as f64).max(1e-3)
    };
    let worst = above.iter().copied().max_by(|a, b| lr(a).total_cmp(&lr(b))).expect("two rows");
    let stat = lr(worst);
    let chi = ChiSquared::new(1.0).expect("one degree of freedom");
    let p = (above.len() as f64 * chi.sf(stat)).min(1.0);
    let alpha = 2.0 * Normal::standard().sf(z);
    let worst = &worst.0;
    Check {
        test: test.into(),
        statistic: Some(stat),
        p_value: Some(p),
        interval: None,
        verdict: crate::checks::verdict(p, alpha),
        note: if p >= alpha {
            format!("the shape holds over {} higher thresholds", above.len())
        } else {
            format!(
                "at {:.0} µs (the {} quantile) the shape is {:.3} [{:.3}, {:.3}], not {:.3}: the tail may not be GPD yet at the threshold",
                worst.threshold_us,
                pct(worst.quantile),
                worst.shape.value,
                worst.shape.interval[0],
                worst.shape.interval[1],
                base.shape.value
            )
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::Input;

    #[test]
    fn the_default_rule_takes_the_95th_percentile_of_a_large_run() {
        let series: Vec<f64> = (0..10_000).map(f64::from).collect();
        let data = Data::new(Input::Series(&series)).unwrap();
        let sut = choose(&data, &ThresholdRule::default()).unwrap();
        assert_eq!(sut.exceedances, 500);
        assert_eq!(sut.value, 9499.5);
    }

    #[test]
    fn the_default_rule_lowers_the_threshold_to_keep_100_exceedances() {
        let series: Vec<f64> = (0..1000).map(f64::from).collect();
        let data = Data::new(Input::Series(&series)).unwrap();
        let sut = choose(&data, &ThresholdRule::default()).unwrap();
        assert_eq!(sut.exceedances, 100);
        assert!(sut.rule.contains("fewer than 100"), "{}", sut.rule);
        // …but never below the 80th percentile.
        let series: Vec<f64> = (0..300).map(f64::from).collect();
        let data = Data::new(Input::Series(&series)).unwrap();
        assert_eq!(choose(&data, &ThresholdRule::default()).unwrap().exceedances, 60);
    }

    #[test]
    fn an_explicit_threshold_is_kept() {
        let series: Vec<f64> = (0..1000).map(f64::from).collect();
        let data = Data::new(Input::Series(&series)).unwrap();
        let sut = choose(&data, &ThresholdRule::Fixed { threshold_us: 899.5 }).unwrap();
        assert_eq!((sut.value, sut.exceedances), (899.5, 100));
    }
}
