//! Flight metrics as docs/reproduction.md, reading 11, defines them, accumulated sample by sample
//! in O(1) memory so they can run inside the loop without allocating.

use crate::Vec3;

/// Per-axis settling time of a step: the earliest time after which the error stays inside a
/// band for the rest of the run.
#[derive(Debug, Clone, PartialEq)]
pub struct SettlingTracker {
    band: Vec3,
    settled_at: [Option<f64>; 3],
    outside: [bool; 3],
    started: bool,
}

/// A value per axis plus a total; `None` means "never" (the axis ended outside its band).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisError<T> {
    pub x: T,
    pub y: T,
    pub z: T,
}

impl SettlingTracker {
    /// For a step of `step` per axis (target − start), with a band of `fraction` of each axis's
    /// step. An axis with no step uses `fraction` of the step's norm instead, so it still has a
    /// band.
    pub fn new(step: Vec3, fraction: f64) -> Self {
        let fallback = fraction * step.norm();
        let band = step.map(|s| if s != 0.0 { fraction * s.abs() } else { fallback });
        Self { band, settled_at: [None; 3], outside: [true; 3], started: false }
    }

    /// The band half-width per axis (m).
    pub fn band(&self) -> Vec3 {
        self.band
    }

    /// Records the error at time `t`; samples must come in time order.
    #[inline]
    pub fn record(&mut self, t: f64, error: &Vec3) {
        for i in 0..3 {
            let inside = error[i].abs() <= self.band[i];
            if inside && (self.outside[i] || !self.started) {
                self.settled_at[i] = Some(t);
            }
            self.outside[i] = !inside;
        }
        self.started = true;
    }

    /// Settling time per axis (`None` for an axis outside its band at the last sample) and the
    /// total: the latest of the three, `None` if any never settles.
    pub fn result(&self) -> (AxisError<Option<f64>>, Option<f64>) {
        let at = |i: usize| if self.outside[i] { None } else { self.settled_at[i] };
        let axes = AxisError { x: at(0), y: at(1), z: at(2) };
        let total = match (axes.x, axes.y, axes.z) {
            (Some(x), Some(y), Some(z)) => Some(x.max(y).max(z)),
            _ => None,
        };
        (axes, total)
    }
}

/// RMSE and maximum absolute error per axis over a time window `[from, to]`.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorStats {
    from: f64,
    to: f64,
    sum_sq: Vec3,
    max_abs: Vec3,
    count: u64,
}

impl ErrorStats {
    pub fn new(from: f64, to: f64) -> Self {
        Self { from, to, sum_sq: Vec3::zeros(), max_abs: Vec3::zeros(), count: 0 }
    }

    #[inline]
    pub fn record(&mut self, t: f64, error: &Vec3) {
        if t < self.from || t > self.to {
            return;
        }
        self.sum_sq += error.component_mul(error);
        self.max_abs = self.max_abs.zip_map(error, |m, e| m.max(e.abs()));
        self.count += 1;
    }

    /// Samples inside the window so far.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Root-mean-square error per axis; `None` before any sample in the window.
    pub fn rmse(&self) -> Option<AxisError<f64>> {
        (self.count > 0).then(|| {
            let r = (self.sum_sq / self.count as f64).map(f64::sqrt);
            AxisError { x: r.x, y: r.y, z: r.z }
        })
    }

    /// Maximum absolute error per axis; `None` before any sample in the window.
    pub fn max_abs(&self) -> Option<AxisError<f64>> {
        (self.count > 0).then_some(AxisError { x: self.max_abs.x, y: self.max_abs.y, z: self.max_abs.z })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settling_is_the_first_sample_after_the_last_exit() {
        let mut sut = SettlingTracker::new(Vec3::new(5.0, 5.0, -5.0), 0.05);
        assert_eq!(sut.band(), Vec3::new(0.25, 0.25, 0.25));
        // x: out, in, out (overshoot), in for good at t = 3.
        let xs = [1.0, 0.2, -0.3, 0.1, 0.0];
        for (k, x) in xs.iter().enumerate() {
            sut.record(k as f64, &Vec3::new(*x, 0.0, if k < 4 { 1.0 } else { 0.5 }));
        }
        let (axes, total) = sut.result();
        assert_eq!(axes.x, Some(3.0));
        assert_eq!(axes.y, Some(0.0), "inside from the first sample");
        assert_eq!(axes.z, None, "still outside at the end");
        assert_eq!(total, None);
    }

    #[test]
    fn total_is_the_latest_axis() {
        let mut sut = SettlingTracker::new(Vec3::new(1.0, 1.0, 1.0), 0.05);
        sut.record(0.0, &Vec3::new(1.0, 1.0, 1.0));
        sut.record(1.0, &Vec3::new(0.0, 1.0, 1.0));
        sut.record(2.0, &Vec3::new(0.0, 0.0, 1.0));
        sut.record(3.0, &Vec3::new(0.0, 0.0, 0.0));
        assert_eq!(sut.result().1, Some(3.0));
    }

    #[test]
    fn an_axis_without_a_step_uses_the_step_norm_for_its_band() {
        let sut = SettlingTracker::new(Vec3::new(3.0, 0.0, 4.0), 0.05);
        assert_eq!(sut.band().y, 0.25);
    }

    #[test]
    fn error_stats_respect_the_window() {
        let mut sut = ErrorStats::new(1.0, 2.0);
        sut.record(0.5, &Vec3::new(100.0, 0.0, 0.0));
        sut.record(1.0, &Vec3::new(3.0, -4.0, 0.0));
        sut.record(2.0, &Vec3::new(-4.0, 3.0, 0.0));
        sut.record(2.5, &Vec3::new(100.0, 0.0, 0.0));
        assert_eq!(sut.count(), 2);
        let rmse = sut.rmse().unwrap();
        assert!((rmse.x - 12.5f64.sqrt()).abs() < 1e-12);
        let max = sut.max_abs().unwrap();
        assert_eq!((max.x, max.y, max.z), (4.0, 4.0, 0.0));
        assert_eq!(ErrorStats::new(0.0, 1.0).rmse(), None);
    }
}
