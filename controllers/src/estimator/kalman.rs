//! One axis of the position estimator: a three-state Kalman filter on position, velocity and
//! accelerometer bias, driven by the measured acceleration and corrected by scalar measurements.
//!
//! Model (world axis, `a_m` the accelerometer rotated into the world plus gravity):
//! `ṗ = v`, `v̇ = a_m − b − w_a`, `ḃ = w_b`, with `w_a`, `w_b` white of densities `q_a`
//! (m/s²/√Hz) and `q_b` (m/s³/√Hz). Over a step `h` the transition is exact (the model is
//! nilpotent): `Φ = [[1, h, −h²/2], [0, 1, −h], [0, 0, 1]]`, input `[h²/2, h, 0]·a_m`, and the
//! process covariance the exact integral
//!
//! ```text
//! Q = q_a²·[[h³/3, h²/2, 0], [h²/2, h, 0], [0, 0, 0]]
//!   + q_b²·[[h⁵/20, h⁴/8, −h³/6], [h⁴/8, h³/3, −h²/2], [−h³/6, −h²/2, h]]
//! ```
//!
//! Measurements are scalar (one state each), so an update needs no matrix inverse; the
//! covariance is updated in Joseph form, which stays symmetric and positive definite in
//! floating point.

use nalgebra::{Matrix3, Vector3};

/// State `[p, v, b]` and covariance of one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisFilter {
    /// Position (m), velocity (m/s), accelerometer bias (m/s²).
    pub x: Vector3<f64>,
    /// Covariance of `x`.
    pub p: Matrix3<f64>,
}

/// Which state a scalar measurement observes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Observed {
    Position = 0,
    Velocity = 1,
}

impl AxisFilter {
    /// At `x` with independent standard deviations `sigma` per state.
    pub fn new(x: Vector3<f64>, sigma: Vector3<f64>) -> Self {
        Self { x, p: Matrix3::from_diagonal(&sigma.component_mul(&sigma)) }
    }

    /// Propagates over `h` seconds with measured acceleration `a` (m/s²) and noise densities
    /// `q_a` (acceleration) and `q_b` (bias walk).
    #[inline]
    pub fn predict(&mut self, a: f64, h: f64, q_a: f64, q_b: f64) {
        let (h2, h3) = (h * h, h * h * h);
        let phi = Matrix3::new(1.0, h, -h2 / 2.0, 0.0, 1.0, -h, 0.0, 0.0, 1.0);
        let (qa, qb) = (q_a * q_a, q_b * q_b);
        let q = Matrix3::new(
            qa * h3 / 3.0 + qb * h3 * h2 / 20.0,
            qa * h2 / 2.0 + qb * h2 * h2 / 8.0,
            -qb * h3 / 6.0,
            qa * h2 / 2.0 + qb * h2 * h2 / 8.0,
            qa * h + qb * h3 / 3.0,
            -qb * h2 / 2.0,
            -qb * h3 / 6.0,
            -qb * h2 / 2.0,
            qb * h,
        );
        self.x = phi * self.x + Vector3::new(h2 / 2.0, h, 0.0) * a;
        self.p = phi * self.p * phi.transpose() + q;
        self.symmetrise();
    }

    /// Fuses a measurement `z` of one state with variance `r`. Returns the innovation.
    #[inline]
    pub fn update(&mut self, observed: Observed, z: f64, r: f64) -> f64 {
        let j = observed as usize;
        let innovation = z - self.x[j];
        let s = self.p[(j, j)] + r;
        let k = self.p.column(j) / s;
        self.x += k * innovation;
        let mut i_kh = Matrix3::identity();
        i_kh.set_column(j, &(Vector3::ith(j, 1.0) - k));
        self.p = i_kh * self.p * i_kh.transpose() + k * k.transpose() * r;
        self.symmetrise();
        innovation
    }

    /// Rounding makes `A P Aᵀ` asymmetric in the last bits; over millions of steps that grows.
    #[inline]
    fn symmetrise(&mut self) {
        self.p = (self.p + self.p.transpose()) * 0.5;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn prediction_integrates_the_acceleration_less_the_bias_exactly() {
        let mut sut = AxisFilter::new(Vector3::new(1.0, 2.0, 0.5), Vector3::zeros());
        sut.predict(3.0, 0.1, 0.0, 0.0);
        // a − b = 2.5 m/s² over 0.1 s from v = 2.
        assert!((sut.x - Vector3::new(1.0 + 0.2 + 0.5 * 2.5 * 0.01, 2.25, 0.5)).norm() < 1e-15);
        assert_eq!(sut.p, Matrix3::zeros());
    }

    #[test]
    fn the_process_covariance_matches_many_small_steps() {
        // Q over h equals the covariance built up by 1000 steps of h/1000 from zero.
        let (q_a, q_b, h) = (0.3, 0.05, 0.2);
        let mut one = AxisFilter::new(Vector3::zeros(), Vector3::zeros());
        let mut many = one;
        one.predict(0.0, h, q_a, q_b);
        for _ in 0..1000 {
            many.predict(0.0, h / 1000.0, q_a, q_b);
        }
        assert!((one.p - many.p).norm() < 1e-6 * one.p.norm(), "{} vs {}", one.p, many.p);
    }

    #[test]
    fn an_update_with_equal_variances_splits_the_difference() {
        let mut sut = AxisFilter::new(Vector3::new(0.0, 0.0, 0.0), Vector3::new(1.0, 1.0, 1.0));
        let innovation = sut.update(Observed::Position, 2.0, 1.0);
        assert_eq!(innovation, 2.0);
        assert!((sut.x[0] - 1.0).abs() < 1e-15);
        assert!((sut.p[(0, 0)] - 0.5).abs() < 1e-15);
        assert_eq!(sut.x[1], 0.0, "uncorrelated states stay");
    }

    proptest! {
        /// Any sequence of predictions and updates keeps the covariance symmetric with a
        /// positive diagonal.
        #[test]
        fn the_covariance_stays_symmetric_and_positive(
            steps in proptest::collection::vec((-20.0f64..20.0, -50.0f64..50.0, 0usize..3), 1..200),
        ) {
            let mut sut = AxisFilter::new(Vector3::zeros(), Vector3::new(10.0, 1.0, 0.3));
            for (a, z, kind) in steps {
                sut.predict(a, 1e-3, 0.05, 0.01);
                match kind {
                    0 => { sut.update(Observed::Position, z, 1e-6); }
                    1 => { sut.update(Observed::Velocity, z * 0.1, 0.01); }
                    _ => {}
                }
                prop_assert!((sut.p - sut.p.transpose()).amax() <= 1e-12 * sut.p.amax().max(1e-300));
                prop_assert!((0..3).all(|i| sut.p[(i, i)] > 0.0));
            }
        }
    }
}
