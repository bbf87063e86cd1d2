//! The generalised Pareto distribution (GPD): its survival function and quantiles, the log
//! likelihood of a sample of excesses, and the maximum-likelihood fit. Everything that knows the
//! formula `1 − (1 + ξ y / σ)^(−1/ξ)` lives here, so the ξ → 0 (exponential) limit and the finite
//! endpoint of a negative shape are handled once.
//!
//! The fit maximises Grimshaw's (1993) one-dimensional profile: with θ = ξ/σ the likelihood
//! equations give ξ(θ) = mean ln(1 + θ y) in closed form, so the maximum is a 1-D search over θ
//! (a coarse scan, then argmin's Brent minimiser between the best scan point's neighbours). That
//! is several times cheaper than a 2-D simplex and does not stall on the ξ ≈ 0 ridge.

use argmin::core::{CostFunction, Error as ArgminError, Executor, State};
use argmin::solver::brent::BrentOpt;
use serde::{Deserialize, Serialize};

/// A GPD of excesses over a threshold: `P(Y > y) = (1 + shape·y/scale)^(−1/shape)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Gpd {
    /// σ > 0, in µs.
    pub scale: f64,
    /// ξ: 0 is the exponential tail, > 0 heavier, < 0 bounded at `scale / −shape`.
    pub shape: f64,
}

/// Below this |ξ| the closed forms lose precision; the exponential limit (or its first-order
/// expansion) is used instead.
const SHAPE_ZERO: f64 = 1e-12;

impl Gpd {
    /// ln P(Y > y); −∞ at or beyond a finite endpoint.
    pub fn ln_sf(&self, y: f64) -> f64 {
        if y <= 0.0 {
            return 0.0;
        }
        let z = y / self.scale;
        if self.shape.abs() < SHAPE_ZERO {
            return -z;
        }
        let a = self.shape * z;
        if a <= -1.0 {
            return f64::NEG_INFINITY;
        }
        -a.ln_1p() / self.shape
    }

    /// P(Y > y).
    pub fn sf(&self, y: f64) -> f64 {
        self.ln_sf(y).exp()
    }

    /// The excess y with P(Y > y) = q, for 0 < q ≤ 1.
    pub fn isf(&self, q: f64) -> f64 {
        let lq = q.ln();
        if self.shape.abs() < SHAPE_ZERO {
            return -self.scale * lq;
        }
        // σ (q^−ξ − 1) / ξ, through expm1 so that small ξ keeps its digits.
        self.scale * (-self.shape * lq).exp_m1() / self.shape
    }

    /// The largest possible excess when the shape is negative.
    pub fn endpoint(&self) -> Option<f64> {
        (self.shape < 0.0).then(|| self.scale / -self.shape)
    }
}

/// Excesses over a threshold, sorted ascending, with a weight each (1 per release for a series;
/// the bin count for a histogram; equal values merged).
#[derive(Debug, Clone)]
pub(crate) struct Excesses {
    pub y: Vec<f64>,
    pub w: Vec<f64>,
    pub total: f64,
    pub max: f64,
    pub mean: f64,
}

impl Excesses {
    /// From (excess, weight) pairs in ascending order of excess; equal excesses are merged.
    pub fn from_sorted(pairs: impl IntoIterator<Item = (f64, f64)>) -> Self {
        let (mut y, mut w) = (Vec::new(), Vec::<f64>::new());
        for (v, c) in pairs {
            if c <= 0.0 {
                continue;
            }
            if y.last() == Some(&v) {
                *w.last_mut().expect("a weight per value") += c;
            } else {
                y.push(v);
                w.push(c);
            }
        }
        let total: f64 = w.iter().sum();
        let sum: f64 = y.iter().zip(&w).map(|(v, c)| v * c).sum();
        let max = y.last().copied().unwrap_or(0.0);
        Self { y, w, total, max, mean: if total > 0.0 { sum / total } else { 0.0 } }
    }

    /// Unit-weight excesses in any order.
    pub fn from_values(mut values: Vec<f64>) -> Self {
        values.sort_by(f64::total_cmp);
        Self::from_sorted(values.into_iter().map(|v| (v, 1.0)))
    }

    pub fn distinct(&self) -> usize {
        self.y.len()
    }

    /// ℓ(σ, ξ) = −W ln σ − (1 + 1/ξ) Σ w ln(1 + ξ y/σ); −∞ outside the support or for ξ ≤ −1,
    /// where the likelihood is unbounded (Smith 1985).
    pub fn log_lik(&self, g: &Gpd) -> f64 {
        let (scale, shape) = (g.scale, g.shape);
        if scale.is_nan() || scale <= 0.0 || shape.is_nan() || shape <= -1.0 || !scale.is_finite() {
            return f64::NEG_INFINITY;
        }
        let k = shape / scale;
        if shape < 0.0 && k * self.max <= -1.0 {
            return f64::NEG_INFINITY;
        }
        let sum = if shape.abs() < SHAPE_ZERO {
            // (1 + 1/ξ) ln(1 + ξz) → z as ξ → 0.
            self.y.iter().zip(&self.w).map(|(y, w)| w * y).sum::<f64>() / scale
        } else {
            let s: f64 = self.y.iter().zip(&self.w).map(|(y, w)| w * (k * y).ln_1p()).sum();
            s * (1.0 + 1.0 / shape)
        };
        -self.total * scale.ln() - sum
    }

    /// Grimshaw's profile at s = θ·y_max: (ℓ, ξ, σ), or None where ξ(θ) ≤ −1.
    fn profile(&self, s: f64) -> Option<(f64, Gpd)> {
        if s == 0.0 {
            let g = Gpd { scale: self.mean, shape: 0.0 };
            return Some((-self.total * self.mean.ln() - self.total, g));
        }
        let theta = s / self.max;
        let acc: f64 = self.y.iter().zip(&self.w).map(|(y, w)| w * (theta * y).ln_1p()).sum();
        let shape = acc / self.total;
        if shape.is_nan() || shape <= -1.0 {
            return None;
        }
        let scale = if shape == 0.0 { self.mean } else { shape / theta };
        if scale.is_nan() || scale <= 0.0 || !scale.is_finite() {
            return None;
        }
        Some((-self.total * scale.ln() - self.total * (1.0 + shape), Gpd { scale, shape }))
    }
}

/// The maximum-likelihood fit and its observed information.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Fit {
    pub gpd: Gpd,
    pub log_lik: f64,
    /// Covariance of (ln σ, ξ): the inverse observed information, or the expected information
    /// where the observed one is not positive definite.
    pub cov: [[f64; 2]; 2],
    /// False where ξ ≤ −0.5: the maximum-likelihood estimator is not regular there (Smith 1985),
    /// and the intervals are rough.
    pub regular: bool,
}

impl Fit {
    /// The Wald (normal) interval of the shape, from `cov`: a cheap screen for threshold stability.
    pub fn wald_shape(&self, z: f64) -> [f64; 2] {
        let h = z * self.cov[1][1].sqrt();
        [self.gpd.shape - h, self.gpd.shape + h]
    }
}

/// Scan points of s = θ·y_max: s > −1 keeps 1 + θy > 0 for every excess; s = ξ·y_max/σ reaches
/// 1e8 for very heavy tails (ξ ≈ 3 over a few hundred values).
const SCAN: [f64; 36] = [
    -0.999_999, -0.9999, -0.999, -0.99, -0.97, -0.93, -0.85, -0.75, -0.6, -0.45, -0.3, -0.2, -0.1, -0.03, 0.0, 0.03,
    0.1, 0.2, 0.4, 0.7, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0, 512.0, 2048.0, 1e4, 1e5, 1e6, 1e7, 1e8, 1e10,
];

struct NegProfile<'a>(&'a Excesses);

impl CostFunction for NegProfile<'_> {
    type Param = f64;
    type Output = f64;
    fn cost(&self, s: &f64) -> Result<f64, ArgminError> {
        // Between two feasible scan points every s is feasible (ξ(θ) increases with θ), so the
        // fallback is never reached in practice; it keeps Brent's arithmetic finite.
        Ok(self.0.profile(*s).map_or(f64::MAX / 4.0, |(l, _)| -l))
    }
}

/// Fits a GPD to the excesses by maximum likelihood. None when fewer than two distinct values.
pub(crate) fn fit(ex: &Excesses) -> Option<Fit> {
    if ex.distinct() < 2 || ex.max <= 0.0 {
        return None;
    }
    let scan: Vec<Option<f64>> = SCAN.iter().map(|&s| ex.profile(s).map(|(l, _)| l)).collect();
    let best = (0..SCAN.len())
        .filter(|&i| scan[i].is_some())
        .max_by(|&a, &b| scan[a].unwrap().total_cmp(&scan[b].unwrap()))?;
    let lo = (0..best).rev().find(|&i| scan[i].is_some()).map_or(SCAN[best], |i| SCAN[i]);
    let hi = SCAN.get(best + 1).copied().unwrap_or(SCAN[best]);
    let mut s_best = SCAN[best];
    if lo < hi {
        let solver = BrentOpt::new(lo, hi).set_tolerance(1e-9, 1e-10);
        let run = Executor::new(NegProfile(ex), solver).configure(|st| st.max_iters(200)).run();
        if let Ok(res) = run
            && let Some(&s) = res.state.get_best_param()
            && res.state.get_best_cost() <= -scan[best].unwrap()
        {
            s_best = s;
        }
    }
    let (log_lik, gpd) = ex.profile(s_best)?;
    let (cov, ok) = covariance(ex, &gpd, log_lik);
    Some(Fit { gpd, log_lik, cov, regular: ok && gpd.shape > -0.5 })
}

struct NegAtShape<'a>(&'a Excesses, f64);

impl CostFunction for NegAtShape<'_> {
    type Param = f64;
    type Output = f64;
    fn cost(&self, ln_scale: &f64) -> Result<f64, ArgminError> {
        let l = self.0.log_lik(&Gpd { scale: ln_scale.exp(), shape: self.1 });
        Ok(if l.is_finite() { -l } else { f64::MAX / 4.0 })
    }
}

/// max over σ of ℓ(σ, ξ) at a fixed shape: the profile log likelihood of the shape.
pub(crate) fn profile_at_shape(ex: &Excesses, fit: &Fit, shape: f64) -> f64 {
    let centre = fit.gpd.scale.ln();
    // For ξ < 0 the support needs σ > −ξ·y_max.
    let floor = if shape < 0.0 { (-shape * ex.max).ln() + 1e-9 } else { f64::NEG_INFINITY };
    let (lo, hi) = ((centre - 4.0).max(floor), (centre + 4.0).max(floor + 1.0));
    let solver = BrentOpt::new(lo, hi).set_tolerance(1e-9, 1e-9);
    Executor::new(NegAtShape(ex, shape), solver)
        .configure(|st| st.max_iters(200))
        .run()
        .map_or(f64::NEG_INFINITY, |r| -r.state.get_best_cost())
}

/// Inverse of the observed information in (ln σ, ξ), by central differences at the maximum; the
/// expected information (Hosking & Wallis 1987: n·Var ξ̂ = (1+ξ)², n·Var ln σ̂ = 2(1+ξ), n·Cov = −(1+ξ))
/// where that is not positive definite. The flag says which was used.
fn covariance(ex: &Excesses, g: &Gpd, l0: f64) -> ([[f64; 2]; 2], bool) {
    let at = |a: f64, b: f64| ex.log_lik(&Gpd { scale: g.scale * a.exp(), shape: g.shape + b });
    let h = 1e-4;
    let d00 = (at(h, 0.0) - 2.0 * l0 + at(-h, 0.0)) / (h * h);
    let d11 = (at(0.0, h) - 2.0 * l0 + at(0.0, -h)) / (h * h);
    let d01 = (at(h, h) - at(h, -h) - at(-h, h) + at(-h, -h)) / (4.0 * h * h);
    let (a, b, c) = (-d00, -d01, -d11);
    let det = a * c - b * b;
    if a.is_finite() && c.is_finite() && b.is_finite() && a > 0.0 && c > 0.0 && det > 0.0 {
        return ([[c / det, -b / det], [-b / det, a / det]], true);
    }
    let k = (1.0 + g.shape).max(0.5);
    let n = ex.total;
    ([[2.0 * k / n, -k / n], [-k / n, k * k / n]], false)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(g: Gpd, n: usize, seed: u64) -> Excesses {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        Excesses::from_values((0..n).map(|_| g.isf(1.0 - rng.random::<f64>())).collect())
    }

    #[test]
    fn survival_and_quantile_are_inverse_for_every_sign_of_shape() {
        for shape in [-0.3, -1e-13, 0.0, 1e-9, 0.2, 1.0] {
            let sut = Gpd { scale: 50.0, shape };
            for q in [0.5, 1e-3, 1e-9] {
                let y = sut.isf(q);
                assert!((sut.sf(y) / q - 1.0).abs() < 1e-9, "shape {shape} q {q}: sf(isf) = {}", sut.sf(y));
            }
        }
    }

    #[test]
    fn shape_near_zero_is_continuous_with_the_exponential() {
        let exp = Gpd { scale: 10.0, shape: 0.0 };
        for shape in [1e-11, -1e-11, 1e-8] {
            let sut = Gpd { scale: 10.0, shape };
            assert!((sut.ln_sf(100.0) - exp.ln_sf(100.0)).abs() < 1e-5);
            assert!((sut.isf(1e-9) / exp.isf(1e-9) - 1.0).abs() < 1e-6);
            let ex = sample(exp, 200, 1);
            assert!((ex.log_lik(&sut) - ex.log_lik(&exp)).abs() < 1e-3);
        }
    }

    #[test]
    fn negative_shape_has_a_finite_endpoint() {
        let sut = Gpd { scale: 30.0, shape: -0.3 };
        assert_eq!(sut.endpoint(), Some(100.0));
        assert_eq!(sut.sf(100.0), 0.0);
        assert_eq!(sut.sf(150.0), 0.0);
        assert!(sut.sf(99.0) > 0.0);
        assert!(sut.isf(1e-12) < 100.0);
    }

    #[test]
    fn fit_recovers_the_parameters_of_a_large_sample() {
        for (shape, seed) in [(0.0, 3), (0.2, 4), (-0.3, 5)] {
            let truth = Gpd { scale: 40.0, shape };
            let sut = fit(&sample(truth, 20_000, seed)).expect("a fit");
            assert!((sut.gpd.shape - shape).abs() < 0.03, "shape {shape}: fitted {:?}", sut.gpd);
            assert!((sut.gpd.scale / 40.0 - 1.0).abs() < 0.04, "shape {shape}: fitted {:?}", sut.gpd);
            assert!(sut.regular);
        }
    }

    #[test]
    fn fit_refuses_a_single_distinct_value() {
        assert!(fit(&Excesses::from_values(vec![3.0; 50])).is_none());
    }
}
