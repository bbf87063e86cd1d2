//! Allan deviation, to check the IMU model against its parameters the way a real IMU is
//! characterised (IEEE Std 952; Kalibr's and `allan_variance_ros`'s reading of it).
//!
//! The overlapping Allan variance of a rate series `y` sampled every `τ₀`, at cluster time
//! `τ = m τ₀`, averages over every start `k`:
//! `σ²(τ) = 1 / (2 (n − 2m + 1)) · Σ_k (ȳ_{k+m} − ȳ_k)²`, with `ȳ_k` the mean of `y_k … y_{k+m−1}`.
//! It is computed here in one pass and O(1) memory: the difference of two adjacent window sums is
//! updated as the windows slide (compensated summation, samples taken relative to the first so
//! the sums stay small), never a copy of the series.
//!
//! On a log–log plot white noise of density `N` is the −½ slope `σ(τ) = N/√τ` (read at τ = 1 s),
//! a bias random walk `K` the +½ slope `σ(τ) = K·√(τ/3)` (read at τ = 3 s). The fits take the
//! points of one slope, or both terms at once where the slopes meet.

/// The Allan deviation at one cluster time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AllanPoint {
    /// Cluster time `τ` (s).
    pub tau: f64,
    /// Overlapping Allan deviation `σ(τ)`, in the unit of the samples.
    pub deviation: f64,
    /// Terms in the average, `n − 2m + 1`: how much the estimate can be trusted.
    pub terms: usize,
}

/// The overlapping Allan deviation of `samples`, taken every `sample_period` seconds, at a
/// cluster of `cluster` samples. `None` unless `1 ≤ cluster` and `2·cluster ≤ samples.len()`.
pub fn allan_deviation(samples: &[f64], sample_period: f64, cluster: usize) -> Option<AllanPoint> {
    let (n, m) = (samples.len(), cluster);
    if m == 0 || 2 * m > n {
        return None;
    }
    let y0 = samples[0];
    let y = |i: usize| samples[i] - y0;
    // d = Σ y[k+m .. k+2m) − Σ y[k .. k+m), slid one sample at a time.
    let mut d = Neumaier::default();
    for i in 0..m {
        d.add(y(i + m) - y(i));
    }
    let terms = n - 2 * m + 1;
    let mut sum_sq = Neumaier::default();
    for k in 0..terms {
        let diff = d.value();
        sum_sq.add(diff * diff);
        if k + 1 < terms {
            d.add(y(k));
            d.add(-2.0 * y(k + m));
            d.add(y(k + 2 * m));
        }
    }
    let m_f = m as f64;
    let avar = sum_sq.value() / (m_f * m_f) / (2.0 * terms as f64);
    Some(AllanPoint { tau: m_f * sample_period, deviation: avar.sqrt(), terms })
}

/// White-noise density `N` (unit/√Hz) from points on the −½ slope: the least-squares line of
/// slope −½ through `log σ` over `log τ`, evaluated at τ = 1 s. `None` for no usable point.
pub fn fit_white_noise(points: &[AllanPoint]) -> Option<f64> {
    log_mean(points, |p| p.deviation.ln() + 0.5 * p.tau.ln())
}

/// Bias random walk `K` (unit/s/√Hz) from points on the +½ slope: the least-squares line of slope
/// +½, evaluated at τ = 3 s. `None` for no usable point.
pub fn fit_random_walk(points: &[AllanPoint]) -> Option<f64> {
    log_mean(points, |p| p.deviation.ln() - 0.5 * (p.tau / 3.0).ln())
}

/// Both terms of `σ²(τ) = N²/τ + K²τ/3` fitted at once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseFit {
    /// White-noise density `N` (unit/√Hz).
    pub noise_density: f64,
    /// Bias random walk `K` (unit/s/√Hz).
    pub random_walk: f64,
}

/// `N` and `K` from points spanning both slopes: least squares on the relative residual
/// `(N²/τ + K²τ/3)/σ² − 1`, which is linear in `N²` and `K²`, so every point weighs by its
/// relative (not absolute) error. A term fitted negative is reported as 0. `None` for fewer than
/// two usable points or a singular fit.
pub fn fit_noise_model(points: &[AllanPoint]) -> Option<NoiseFit> {
    // Rows [1/(τσ²), τ/(3σ²)] · [N², K²] = 1; normal equations.
    let (mut s11, mut s12, mut s22, mut b1, mut b2, mut used) = (0.0, 0.0, 0.0, 0.0, 0.0, 0);
    for p in points.iter().filter(|p| usable(p)) {
        let var = p.deviation * p.deviation;
        let (r1, r2) = (1.0 / (p.tau * var), p.tau / (3.0 * var));
        s11 += r1 * r1;
        s12 += r1 * r2;
        s22 += r2 * r2;
        b1 += r1;
        b2 += r2;
        used += 1;
    }
    let det = s11 * s22 - s12 * s12;
    if used < 2 || det.abs() <= f64::EPSILON * s11 * s22 {
        return None;
    }
    let n2 = (b1 * s22 - b2 * s12) / det;
    let k2 = (s11 * b2 - s12 * b1) / det;
    Some(NoiseFit { noise_density: n2.max(0.0).sqrt(), random_walk: k2.max(0.0).sqrt() })
}

fn usable(p: &AllanPoint) -> bool {
    p.tau > 0.0 && p.deviation > 0.0 && p.tau.is_finite() && p.deviation.is_finite()
}

fn log_mean(points: &[AllanPoint], f: impl Fn(&AllanPoint) -> f64) -> Option<f64> {
    let (sum, count) = points.iter().filter(|p| usable(p)).fold((0.0, 0u32), |(s, c), p| (s + f(p), c + 1));
    (count > 0).then(|| (sum / f64::from(count)).exp())
}

/// Neumaier's compensated sum: the running difference of window sums over millions of samples
/// keeps its low bits.
#[derive(Debug, Clone, Copy, Default)]
struct Neumaier {
    sum: f64,
    compensation: f64,
}

impl Neumaier {
    #[inline]
    fn add(&mut self, x: f64) {
        let t = self.sum + x;
        if self.sum.abs() >= x.abs() {
            self.compensation += (self.sum - t) + x;
        } else {
            self.compensation += (x - t) + self.sum;
        }
        self.sum = t;
    }

    #[inline]
    fn value(&self) -> f64 {
        self.sum + self.compensation
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensors::{
        imu::{Imu, ImuParams, TriadParams},
        noise::Gaussian,
        presets::imu_preset,
        truth::ImuTruth,
    };
    use crate::Vec3;

    /// The definition, written out: cluster means, then their differences.
    fn textbook(samples: &[f64], m: usize) -> f64 {
        let means: Vec<f64> = (0..=samples.len() - m).map(|k| samples[k..k + m].iter().sum::<f64>() / m as f64).collect();
        let terms = samples.len() - 2 * m + 1;
        let s: f64 = (0..terms).map(|k| (means[k + m] - means[k]).powi(2)).sum();
        (s / (2.0 * terms as f64)).sqrt()
    }

    #[test]
    fn the_one_pass_form_equals_the_definition() {
        let mut g = Gaussian::new(1);
        // An offset and a drift, so the relative-to-first trick and the sliding are exercised.
        let samples: Vec<f64> = (0..3000).map(|i| 9.8 + 1e-4 * i as f64 + 0.01 * g.draw()).collect();
        for m in [1, 2, 7, 100, 1000, 1500] {
            let p = allan_deviation(&samples, 0.01, m).unwrap();
            let t = textbook(&samples, m);
            assert!((p.deviation - t).abs() <= 1e-9 * t, "m = {m}: {} vs {t}", p.deviation);
            assert_eq!(p.terms, 3000 - 2 * m + 1);
            assert!((p.tau - m as f64 * 0.01).abs() < 1e-12);
        }
        assert!(allan_deviation(&samples, 0.01, 1501).is_none());
        assert!(allan_deviation(&samples, 0.01, 0).is_none());
    }

    #[test]
    fn the_fits_recover_exact_curves() {
        let (n, k) = (2e-4, 4e-5);
        let curve = |tau: f64| AllanPoint { tau, deviation: (n * n / tau + k * k * tau / 3.0).sqrt(), terms: 1 };
        let pts: Vec<AllanPoint> = (0..40).map(|i| curve(10f64.powf(-3.0 + 0.15 * f64::from(i)))).collect();
        let fit = fit_noise_model(&pts).unwrap();
        assert!((fit.noise_density / n - 1.0).abs() < 1e-9 && (fit.random_walk / k - 1.0).abs() < 1e-9, "{fit:?}");
        let white_only: Vec<AllanPoint> = [1e-3, 1e-2].map(|tau| AllanPoint { tau, deviation: n / tau.sqrt(), terms: 1 }).to_vec();
        assert!((fit_white_noise(&white_only).unwrap() / n - 1.0).abs() < 1e-12);
        let walk_only: Vec<AllanPoint> = [10.0, 100.0].map(|tau| AllanPoint { tau, deviation: k * (tau / 3.0f64).sqrt(), terms: 1 }).to_vec();
        assert!((fit_random_walk(&walk_only).unwrap() / k - 1.0).abs() < 1e-12);
        assert!(fit_white_noise(&[]).is_none());
    }

    /// Cluster sizes spread evenly in log τ, `per_decade` per decade, up to `max`.
    fn log_clusters(max: usize, per_decade: u32) -> Vec<usize> {
        let mut out: Vec<usize> = (0..)
            .map(|i| 10f64.powf(f64::from(i) / f64::from(per_decade)).round() as usize)
            .take_while(|&m| m <= max)
            .collect();
        out.dedup();
        out
    }

    /// An IMU at rest for `seconds` of virtual time at `rate`, recorded as means of `block`
    /// samples per channel (gyro x y z, accel x y z). A block mean at cluster `m` is exactly the
    /// raw series at cluster `m · block` with starts every `block` samples: same expectation,
    /// a tenth of the memory.
    fn record_at_rest(params: &ImuParams, seed: u64, rate: f64, seconds: f64, block: usize) -> [Vec<f64>; 6] {
        let mut imu = Imu::new(params, seed, 1.0 / rate).unwrap();
        let truth = ImuTruth { angular_velocity: Vec3::zeros(), specific_force: Vec3::new(0.0, 0.0, -9.8) };
        let blocks = (seconds * rate) as usize / block;
        let mut out: [Vec<f64>; 6] = std::array::from_fn(|_| Vec::with_capacity(blocks));
        let mut cycle = 0;
        for _ in 0..blocks {
            let mut acc = [0.0; 6];
            for _ in 0..block {
                let s = imu.sample(cycle, &truth);
                cycle += 1;
                for i in 0..3 {
                    acc[i] += s.gyro[i];
                    acc[i + 3] += s.accel[i];
                }
            }
            for (series, a) in out.iter_mut().zip(acc) {
                series.push(a / block as f64);
            }
        }
        out
    }

    /// Allan deviation pooled over three axes (the mean of their variances): three independent
    /// realisations of the same process.
    fn pooled(axes: &[Vec<f64>], tau0: f64, clusters: &[usize]) -> Vec<AllanPoint> {
        clusters
            .iter()
            .filter_map(|&m| {
                let pts: Vec<AllanPoint> = axes.iter().filter_map(|s| allan_deviation(s, tau0, m)).collect();
                (pts.len() == axes.len()).then(|| AllanPoint {
                    tau: pts[0].tau,
                    deviation: (pts.iter().map(|p| p.deviation * p.deviation).sum::<f64>() / pts.len() as f64).sqrt(),
                    terms: pts.iter().map(|p| p.terms).sum(),
                })
            })
            .collect()
    }

    fn within(measured: f64, configured: f64, tolerance: f64) -> bool {
        (measured / configured - 1.0).abs() <= tolerance
    }

    /// What one leg of the curve reads: the fixed-slope fit over `lo ≤ τ ≤ hi`, and its points.
    fn leg(curve: &[AllanPoint], lo: f64, hi: f64, fit: fn(&[AllanPoint]) -> Option<f64>) -> (f64, usize) {
        let points: Vec<AllanPoint> = curve.iter().copied().filter(|q| q.tau >= lo && q.tau <= hi).collect();
        (fit(&points).expect("points on the leg"), points.len())
    }

    /// Records `params` at rest at 1 kHz for `seconds` and reads each sensor's noise density off
    /// the −½ leg (τ ≤ τ_c/10) and its random walk off the +½ leg (10 τ_c ≤ τ ≤ T/100), with
    /// `τ_c = √3 N/K` where the slopes meet. Beyond T/100, fewer than a hundred clusters make
    /// the estimate too noisy to test. Returns (N, K) for the gyro, then the accelerometer.
    fn read_back(params: &ImuParams, seed: u64, seconds: f64) -> [(f64, f64); 2] {
        let (rate, block) = (1000.0, 10);
        let series = record_at_rest(params, seed, rate, seconds, block);
        let clusters = log_clusters(series[0].len() / 10, 10);
        let sensors = [("gyro", &series[0..3], params.gyro), ("accel", &series[3..6], params.accel)];
        sensors.map(|(name, axes, p)| {
            let curve = pooled(axes, block as f64 / rate, &clusters);
            let tau_c = 3f64.sqrt() * p.noise_density / p.random_walk;
            let (n, n_points) = leg(&curve, 0.0, tau_c / 10.0, fit_white_noise);
            let (k, k_points) = if 10.0 * tau_c <= seconds / 100.0 {
                leg(&curve, 10.0 * tau_c, seconds / 100.0, fit_random_walk)
            } else {
                (f64::NAN, 0)
            };
            let joint = fit_noise_model(&curve).unwrap();
            eprintln!(
                "{name}: τ_c {tau_c:.3} s; N {n:.5e} ({:+.2} %, {n_points} points), K {k:.5e} ({:+.2} %, \
                 {k_points} points); joint fit N {:.5e} K {:.5e}",
                100.0 * (n / p.noise_density - 1.0),
                100.0 * (k / p.random_walk - 1.0),
                joint.noise_density,
                joint.random_walk
            );
            (n, k)
        })
    }

    /// The iris preset at rest for an hour of virtual time at 1 kHz: both noise densities and
    /// the accelerometer's random walk read back within 10 %. (The gyro's slopes meet at 8.3 s,
    /// so its +½ leg needs a far longer record; the next test raises its walk instead.)
    #[test]
    fn an_iris_imu_at_rest_reads_back_its_noise_densities_and_accelerometer_random_walk() {
        let p = imu_preset("px4-iris").unwrap();
        let [(gyro_n, _), (accel_n, accel_k)] = read_back(&p, 1, 3600.0);
        assert!(within(gyro_n, p.gyro.noise_density, 0.10), "gyro N {gyro_n}");
        assert!(within(accel_n, p.accel.noise_density, 0.10), "accel N {accel_n}");
        assert!(within(accel_k, p.accel.random_walk, 0.10), "accel K {accel_k}");
    }

    /// The iris noise densities with random walks raised until the slopes meet at τ_c = 0.1 s,
    /// for 1000 s: both random walks (and again both densities) read back within 10 %.
    #[test]
    fn a_high_random_walk_imu_at_rest_reads_back_its_random_walks() {
        let mut p = imu_preset("px4-iris").unwrap();
        p.gyro.random_walk = 3f64.sqrt() * p.gyro.noise_density / 0.1;
        p.accel.random_walk = 3f64.sqrt() * p.accel.noise_density / 0.1;
        let [(gyro_n, gyro_k), (accel_n, accel_k)] = read_back(&p, 1, 1000.0);
        assert!(within(gyro_n, p.gyro.noise_density, 0.10), "gyro N {gyro_n}");
        assert!(within(gyro_k, p.gyro.random_walk, 0.10), "gyro K {gyro_k}");
        assert!(within(accel_n, p.accel.noise_density, 0.10), "accel N {accel_n}");
        assert!(within(accel_k, p.accel.random_walk, 0.10), "accel K {accel_k}");
    }

    #[test]
    fn quantisation_and_turn_on_bias_leave_the_white_noise_reading_alone() {
        // A constant offset never shows in an Allan deviation; an LSB well below the per-sample σ
        // only adds LSB²/12 of white variance.
        let p = ImuParams {
            gyro: TriadParams { noise_density: 2e-3, turn_on_bias_sigma: 0.5, resolution: 1e-3, ..Default::default() },
            ..Default::default()
        };
        let series = record_at_rest(&p, 7, 1000.0, 100.0, 1);
        let curve = pooled(&series[0..3], 1e-3, &log_clusters(1000, 5));
        let n = fit_white_noise(&curve).unwrap();
        assert!(within(n, 2e-3, 0.03), "{n}");
    }
}
