//! What the analysis is given, and its validated form. A bench keeps either the release-ordered
//! series (every order-based check is then possible) or only an HDR histogram of it; both become
//! one sorted, weighted sample before any statistics, and the series is kept beside it only
//! where it exists, so that no order-based check can run on a histogram by mistake.

use crate::error::TailError;
use crate::gpd::Excesses;

/// The measured latencies or response times, in µs.
#[derive(Debug, Clone, Copy)]
pub enum Input<'a> {
    /// One value per release, in release order.
    Series(&'a [f64]),
    /// `(value_us, count)` bins, e.g. an HDR histogram's recorded values: the order is lost.
    Histogram(&'a [(f64, u64)]),
}

/// The sample, sorted ascending with equal values merged, and the series where there is one.
#[derive(Debug, Clone)]
pub(crate) struct Data<'a> {
    values: Vec<f64>,
    counts: Vec<u64>,
    /// Cumulative counts: `cum[i]` values are ≤ `values[i]`.
    cum: Vec<u64>,
    pub n: u64,
    pub series: Option<&'a [f64]>,
}

impl<'a> Data<'a> {
    pub fn new(input: Input<'a>) -> Result<Self, TailError> {
        let mut pairs: Vec<(f64, u64)> = match input {
            Input::Series(s) => {
                if let Some((index, &value)) = s.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                    return Err(TailError::NonFinite { index, value });
                }
                s.iter().map(|&v| (v, 1)).collect()
            }
            Input::Histogram(h) => {
                if let Some((index, &(value, _))) = h.iter().enumerate().find(|(_, (v, _))| !v.is_finite()) {
                    return Err(TailError::NonFinite { index, value });
                }
                h.iter().copied().filter(|&(_, c)| c > 0).collect()
            }
        };
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (mut values, mut counts) = (Vec::with_capacity(pairs.len()), Vec::<u64>::with_capacity(pairs.len()));
        for (v, c) in pairs {
            if values.last() == Some(&v) {
                *counts.last_mut().expect("a count per value") += c;
            } else {
                values.push(v);
                counts.push(c);
            }
        }
        let cum: Vec<u64> = counts
            .iter()
            .scan(0u64, |acc, &c| {
                *acc += c;
                Some(*acc)
            })
            .collect();
        let n = cum.last().copied().unwrap_or(0);
        let series = match input {
            Input::Series(s) => Some(s),
            Input::Histogram(_) => None,
        };
        Ok(Self { values, counts, cum, n, series })
    }

    /// The value of rank `r` (0-based, ascending) counting every release.
    pub fn at_rank(&self, r: u64) -> f64 {
        let i = self.cum.partition_point(|&c| c <= r);
        self.values[i.min(self.values.len() - 1)]
    }

    /// How many values exceed `x` (strictly).
    pub fn count_above(&self, x: f64) -> u64 {
        let i = self.values.partition_point(|&v| v <= x);
        self.n - if i == 0 { 0 } else { self.cum[i - 1] }
    }

    /// The empirical `q`-quantile (the value of rank ⌈q·n⌉ − 1).
    pub fn quantile(&self, q: f64) -> f64 {
        let r = ((q * self.n as f64).ceil() as u64).saturating_sub(1).min(self.n - 1);
        self.at_rank(r)
    }

    /// The smallest recorded value above `x`, if any.
    pub fn next_above(&self, x: f64) -> Option<f64> {
        self.values.get(self.values.partition_point(|&v| v <= x)).copied()
    }

    pub fn max(&self) -> f64 {
        self.values.last().copied().unwrap_or(0.0)
    }

    /// The excesses `x − u` of the values above `u`.
    pub fn excesses(&self, u: f64) -> Excesses {
        let i = self.values.partition_point(|&v| v <= u);
        Excesses::from_sorted(self.values[i..].iter().zip(&self.counts[i..]).map(|(v, &c)| (v - u, c as f64)))
    }

    /// `(x, P(X > x))` at each distinct value: the empirical exceedance curve.
    pub fn exceedance_curve(&self) -> Vec<(f64, f64)> {
        let n = self.n as f64;
        self.values.iter().zip(&self.cum).map(|(&v, &c)| (v, (self.n - c) as f64 / n)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_and_series_give_the_same_ranks() {
        let series = [5.0, 1.0, 3.0, 3.0, 2.0];
        let hist = [(3.0, 2), (1.0, 1), (5.0, 1), (2.0, 1), (9.0, 0)];
        let a = Data::new(Input::Series(&series)).unwrap();
        let b = Data::new(Input::Histogram(&hist)).unwrap();
        for r in 0..5 {
            assert_eq!(a.at_rank(r), b.at_rank(r));
        }
        assert_eq!(a.at_rank(2), 3.0);
        assert_eq!(a.count_above(2.0), 3);
        assert_eq!(b.count_above(3.0), 1);
        assert_eq!(a.quantile(0.8), 3.0);
        assert!(a.series.is_some() && b.series.is_none());
        assert_eq!(a.excesses(2.0).total, 3.0);
    }

    #[test]
    fn a_non_finite_value_is_named() {
        let err = Data::new(Input::Series(&[1.0, f64::NAN])).unwrap_err();
        assert!(matches!(err, TailError::NonFinite { index: 1, .. }));
    }
}
