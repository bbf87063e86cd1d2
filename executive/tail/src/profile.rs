//! Profile-likelihood intervals for any figure of a fitted GPD, all from one traced region.
//!
//! The profile-likelihood interval of a figure g(σ, ξ) at level 1 − α is the range of g over the
//! likelihood-ratio region {ℓ(σ, ξ) ≥ ℓ̂ − ½χ²₁(1 − α)} (Coles 2001, ch. 2): the same set of
//! parameters serves the shape, the scale, every bound's exceedance probability, every pWCET and
//! the plotted band. So the region's boundary is traced once, along rays from the maximum in
//! coordinates (ln σ, ξ) whitened by the observed information (each ray a Brent root search), and
//! each interval is the figure's minimum and maximum over the boundary points, refined by a
//! parabola through the best point and its neighbours. The region of a GPD likelihood is
//! star-shaped about its maximum in practice; a figure monotone along each ray (all of ours) then
//! takes its extremes on the boundary.

use argmin::core::{CostFunction, Error as ArgminError, Executor, State};
use argmin::solver::brent::BrentRoot;
use statrs::distribution::{ChiSquared, ContinuousCDF};

use crate::gpd::{Excesses, Fit, Gpd};

/// Rays traced around the maximum. With whitened coordinates the boundary is close to a circle, so
/// 32 rays and the parabolic refinement miss an extreme by well under 0.1 % of the half-width.
const RAYS: usize = 32;

/// The boundary of the likelihood-ratio region of one fit.
#[derive(Debug, Clone)]
pub(crate) struct Region {
    pub mle: Gpd,
    pub boundary: Vec<Gpd>,
    /// True where some ray never left the region (a very flat likelihood): the intervals are
    /// truncated there and should be read as open.
    pub open: bool,
}

struct Ray<'a> {
    ex: &'a Excesses,
    origin: [f64; 2],
    dir: [f64; 2],
    floor: f64,
    cut: f64,
}

impl Ray<'_> {
    fn at(&self, t: f64) -> Gpd {
        Gpd { scale: (self.origin[0] + t * self.dir[0]).exp(), shape: self.origin[1] + t * self.dir[1] }
    }
}

impl CostFunction for Ray<'_> {
    type Param = f64;
    type Output = f64;
    fn cost(&self, t: &f64) -> Result<f64, ArgminError> {
        // Clamped below so that −∞ (outside the support) stays finite for Brent; the crossing of
        // zero is unchanged by the clamp.
        Ok((self.ex.log_lik(&self.at(*t)) - self.floor).max(-10.0 * self.cut))
    }
}

/// Traces the boundary of {ℓ ≥ ℓ̂ − ½χ²₁(confidence)} around `fit`.
pub(crate) fn region(ex: &Excesses, fit: &Fit, confidence: f64) -> Region {
    let cut = 0.5 * ChiSquared::new(1.0).expect("one degree of freedom").inverse_cdf(confidence);
    let c = fit.cov;
    let l00 = c[0][0].sqrt();
    let l10 = c[1][0] / l00;
    let l11 = (c[1][1] - l10 * l10).max(c[1][1] * 1e-6).sqrt();
    let radius = (2.0 * cut).sqrt();
    let origin = [fit.gpd.scale.ln(), fit.gpd.shape];
    let mut open = false;
    let boundary = (0..RAYS)
        .map(|k| {
            let phi = std::f64::consts::TAU * k as f64 / RAYS as f64;
            let (x, y) = (radius * phi.cos(), radius * phi.sin());
            let ray = Ray { ex, origin, dir: [l00 * x, l10 * x + l11 * y], floor: fit.log_lik - cut, cut };
            // t = 1 is where a quadratic likelihood would cross; bracket outwards from there.
            let (mut lo, mut hi) = (0.0, 1.25);
            let mut f_hi = ray.cost(&hi).unwrap_or(-cut);
            let mut doublings = 0;
            while f_hi > 0.0 && doublings < 8 {
                (lo, hi) = (hi, hi * 2.0);
                f_hi = ray.cost(&hi).unwrap_or(-cut);
                doublings += 1;
            }
            if f_hi > 0.0 {
                open = true;
                return ray.at(hi);
            }
            let solver = BrentRoot::new(lo, hi, 1e-4);
            let t = Executor::new(&ray, solver)
                .configure(|st| st.max_iters(60))
                .run()
                .ok()
                .and_then(|r| r.state.get_best_param().copied())
                .unwrap_or(0.5 * (lo + hi));
            ray.at(t)
        })
        .collect();
    Region { mle: fit.gpd, boundary, open }
}

impl CostFunction for &Ray<'_> {
    type Param = f64;
    type Output = f64;
    fn cost(&self, t: &f64) -> Result<f64, ArgminError> {
        <Ray<'_> as CostFunction>::cost(*self, t)
    }
}

impl Region {
    /// [min, max] of `g` over the region: its value at the maximum and on the boundary, each
    /// extreme refined by a parabola in the ray angle. `g` may return ±∞ (e.g. ln 0 beyond an
    /// endpoint); such neighbours are not refined.
    pub fn range(&self, g: impl Fn(&Gpd) -> f64) -> [f64; 2] {
        let v: Vec<f64> = self.boundary.iter().map(&g).collect();
        let centre = g(&self.mle);
        let n = v.len();
        let pick = |better: &dyn Fn(f64, f64) -> bool| {
            let k = (0..n).fold(0, |b, i| if better(v[i], v[b]) { i } else { b });
            let (a, m, c) = (v[(k + n - 1) % n], v[k], v[(k + 1) % n]);
            let curv = a - 2.0 * m + c;
            let mut best = m;
            if a.is_finite() && m.is_finite() && c.is_finite() && curv != 0.0 {
                let vertex = m - (c - a) * (c - a) / (8.0 * curv);
                // Keep only a refinement that moves outwards, by less than the step to a neighbour.
                if better(vertex, m) && (vertex - m).abs() <= (m - a).abs().max((m - c).abs()) {
                    best = vertex;
                }
            }
            best
        };
        let lo = pick(&|x, y| x < y).min(centre);
        let hi = pick(&|x, y| x > y).max(centre);
        [lo, hi]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gpd::fit;

    #[test]
    fn exponential_shape_interval_matches_its_asymptotic_width() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let ex = Excesses::from_values((0..4000).map(|_| -(1.0 - rng.random::<f64>()).ln() * 20.0).collect());
        let f = fit(&ex).unwrap();
        let sut = region(&ex, &f, 0.95);
        let [lo, hi] = sut.range(|g| g.shape);
        // n·Var ξ̂ = (1 + ξ)² at ξ = 0: half-width 1.96/√n.
        let expect = 1.96 / 4000f64.sqrt();
        assert!(lo < f.gpd.shape && f.gpd.shape < hi);
        assert!(((hi - lo) / 2.0 / expect - 1.0).abs() < 0.15, "[{lo}, {hi}] against ±{expect}");
        // Every boundary point lies on the cut.
        let cut = 0.5 * 3.841_458_820_694_124;
        for g in &sut.boundary {
            assert!((f.log_lik - ex.log_lik(g) - cut).abs() < 1e-2);
        }
        assert!(!sut.open);
    }
}
