//! The IMU error model: a gyroscope and an accelerometer sampled on every plant tick.
//!
//! Per axis, as Kalibr's IMU noise model and the gazebo IMU plugin PX4 SITL uses define it, with
//! the sampling rate `1/dt`:
//!
//! * turn-on bias `b₀ ~ N(0, σ_b)`, drawn once when the IMU is built;
//! * bias random walk `b_{k+1} = b_k + K·√dt·n_k`, `K` the "random walk" (unit/s/√Hz, i.e.
//!   rad/s²/√Hz, m/s³/√Hz);
//! * white noise `N·√(1/dt)·n'_k`, `N` the "noise density" (unit/√Hz, i.e. rad/s/√Hz, m/s²/√Hz);
//! * `y_k = Q(clamp(x_k + b_k + N·√(1/dt)·n'_k, ±range))`, `Q` rounding to a multiple of the
//!   resolution (one LSB).
//!
//! The bias steps before it is used (the plugin's order), so sample 0 carries one step of walk.
//! Samples are not averaged between ticks: each is the instantaneous truth plus its errors. The
//! gazebo plugin models the bias as a first-order Gauss–Markov process with a correlation time
//! (1000 s gyro, 300 s accelerometer in the iris model); this model is its τ → ∞ limit, the pure
//! random walk the Allan deviation's +½ slope measures.
//!
//! Draw order, part of the reproducibility contract: at construction three turn-on draws (x, y, z)
//! per sensor; then per sample three walk draws and three white draws, x, y, z, from that
//! sensor's own stream. Every draw is made whatever the parameters (a zero σ multiplies it away),
//! so changing one parameter never shifts the noise of another.
//!
//! No allocation: an [`Imu`] is a few vectors and two generators, sampled in place.

use super::{
    error::{SensorConfigError, non_negative},
    noise::{Gaussian, Stream},
    truth::ImuTruth,
};
use crate::Vec3;

/// The error parameters of one three-axis sensor (all axes alike). `unit` is rad/s for the
/// gyroscope and m/s² for the accelerometer. The default is ideal: no noise, no bias, no range
/// or resolution limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriadParams {
    /// White-noise density `N` (unit/√Hz); per-sample σ is `N·√rate`.
    pub noise_density: f64,
    /// Bias random walk `K` (unit/s/√Hz); per-sample bias step σ is `K·√dt`.
    pub random_walk: f64,
    /// σ of the turn-on bias (unit), drawn once per axis.
    pub turn_on_bias_sigma: f64,
    /// Full-scale range: outputs clamp to `±range` (unit). `f64::INFINITY` for none.
    pub range: f64,
    /// Resolution, one LSB (unit); outputs round to a multiple of it. 0 for none.
    pub resolution: f64,
}

impl Default for TriadParams {
    fn default() -> Self {
        Self { noise_density: 0.0, random_walk: 0.0, turn_on_bias_sigma: 0.0, range: f64::INFINITY, resolution: 0.0 }
    }
}

/// The error parameters of the IMU. The default is ideal (see [`TriadParams`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuParams {
    /// Gyroscope, rad/s.
    pub gyro: TriadParams,
    /// Accelerometer (specific force), m/s².
    pub accel: TriadParams,
}

/// One IMU sample, body frame (FRD), taken at tick `cycle`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// Tick at which it was sampled.
    pub cycle: u64,
    /// Sampling time `cycle · dt` (s).
    pub time: f64,
    /// Measured angular velocity (rad/s).
    pub gyro: Vec3,
    /// Measured specific force (m/s²); `≈ [0, 0, −g]` at rest, level.
    pub accel: Vec3,
}

const GYRO_NAMES: [&str; 5] =
    ["gyro.noise_density", "gyro.random_walk", "gyro.turn_on_bias_sigma", "gyro.range", "gyro.resolution"];
const ACCEL_NAMES: [&str; 5] =
    ["accel.noise_density", "accel.random_walk", "accel.turn_on_bias_sigma", "accel.range", "accel.resolution"];

/// One sensor's error state: its bias and its noise stream.
#[derive(Debug, Clone, PartialEq)]
struct Triad {
    white_sigma: f64,
    walk_sigma: f64,
    range: f64,
    resolution: f64,
    bias: Vec3,
    rng: Gaussian,
}

impl Triad {
    /// `names`: the parameters' names in errors, in the order noise, walk, bias, range, resolution.
    fn new(p: &TriadParams, names: [&'static str; 5], dt: f64, mut rng: Gaussian) -> Result<Self, SensorConfigError> {
        let [noise, walk, bias_name, range, resolution] = names;
        non_negative(noise, p.noise_density)?;
        non_negative(walk, p.random_walk)?;
        non_negative(bias_name, p.turn_on_bias_sigma)?;
        non_negative(resolution, p.resolution)?;
        if p.range.is_nan() || p.range <= 0.0 {
            return Err(SensorConfigError::InvalidParameter { name: range, value: p.range });
        }
        let bias = Vec3::new(rng.draw(), rng.draw(), rng.draw()) * p.turn_on_bias_sigma;
        Ok(Self {
            white_sigma: p.noise_density / dt.sqrt(),
            walk_sigma: p.random_walk * dt.sqrt(),
            range: p.range,
            resolution: p.resolution,
            bias,
            rng,
        })
    }

    #[inline]
    fn measure(&mut self, truth: &Vec3) -> Vec3 {
        for i in 0..3 {
            self.bias[i] += self.walk_sigma * self.rng.draw();
        }
        let mut out = Vec3::zeros();
        for i in 0..3 {
            let raw = truth[i] + self.bias[i] + self.white_sigma * self.rng.draw();
            let clamped = raw.clamp(-self.range, self.range);
            out[i] = if self.resolution > 0.0 { (clamped / self.resolution).round() * self.resolution } else { clamped };
        }
        out
    }
}

/// A gyroscope and an accelerometer with their errors, sampled once per tick.
#[derive(Debug, Clone, PartialEq)]
pub struct Imu {
    dt: f64,
    gyro: Triad,
    accel: Triad,
}

impl Imu {
    /// An IMU sampled every `dt` seconds, its noise drawn from the streams of run seed `seed`.
    pub fn new(params: &ImuParams, seed: u64, dt: f64) -> Result<Self, SensorConfigError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(SensorConfigError::InvalidTick(dt));
        }
        Ok(Self {
            dt,
            gyro: Triad::new(&params.gyro, GYRO_NAMES, dt, Gaussian::for_stream(seed, Stream::Gyroscope))?,
            accel: Triad::new(&params.accel, ACCEL_NAMES, dt, Gaussian::for_stream(seed, Stream::Accelerometer))?,
        })
    }

    /// The sample of tick `cycle` from the truth at that instant. Call once per tick, in order:
    /// each call advances the bias walk by one tick.
    #[inline]
    pub fn sample(&mut self, cycle: u64, truth: &ImuTruth) -> ImuSample {
        ImuSample {
            cycle,
            time: cycle as f64 * self.dt,
            gyro: self.gyro.measure(&truth.angular_velocity),
            accel: self.accel.measure(&truth.specific_force),
        }
    }

    /// The sampling period (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The gyroscope's current bias (rad/s): turn-on plus walk. For tests and diagnostics.
    pub fn gyro_bias(&self) -> Vec3 {
        self.gyro.bias
    }

    /// The accelerometer's current bias (m/s²). For tests and diagnostics.
    pub fn accel_bias(&self) -> Vec3 {
        self.accel.bias
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensors::presets::imu_preset;
    use proptest::prelude::*;

    const DT: f64 = 1e-3;

    fn at_rest(g: f64) -> ImuTruth {
        ImuTruth { angular_velocity: Vec3::zeros(), specific_force: Vec3::new(0.0, 0.0, -g) }
    }

    #[test]
    fn the_ideal_imu_reads_the_truth_exactly() {
        let mut sut = Imu::new(&ImuParams::default(), 1, DT).unwrap();
        let truth = ImuTruth { angular_velocity: Vec3::new(0.1, -0.2, 0.3), specific_force: Vec3::new(0.5, -0.1, -9.8) };
        for k in 0..100 {
            let s = sut.sample(k, &truth);
            assert_eq!((s.gyro, s.accel), (truth.angular_velocity, truth.specific_force));
        }
    }

    #[test]
    fn same_seed_same_stream_bit_for_bit_other_seed_other_stream() {
        let p = imu_preset("px4-iris").unwrap();
        let (mut a, mut b, mut c) = (Imu::new(&p, 9, DT).unwrap(), Imu::new(&p, 9, DT).unwrap(), Imu::new(&p, 10, DT).unwrap());
        let truth = at_rest(9.8);
        let mut differs = false;
        for k in 0..10_000 {
            let (sa, sb, sc) = (a.sample(k, &truth), b.sample(k, &truth), c.sample(k, &truth));
            for i in 0..3 {
                assert_eq!(sa.gyro[i].to_bits(), sb.gyro[i].to_bits());
                assert_eq!(sa.accel[i].to_bits(), sb.accel[i].to_bits());
            }
            differs |= sa.gyro != sc.gyro;
        }
        assert!(differs);
    }

    #[test]
    fn the_first_samples_of_a_seed_are_pinned() {
        // A change here changes every recorded run with sensors: it must be deliberate.
        let mut sut = Imu::new(&imu_preset("px4-iris").unwrap(), 0, DT).unwrap();
        let s = sut.sample(0, &at_rest(9.8));
        let bits = [s.gyro.x, s.gyro.y, s.gyro.z, s.accel.x, s.accel.y, s.accel.z].map(f64::to_bits);
        assert_eq!(bits, PINNED, "{:?}", bits.map(f64::from_bits));
    }
    const PINNED: [u64; 6] = [
        4577651658330898546,
        4574518131158553614,
        13799174785187795212,
        4585739899671105440,
        13807801135666732476,
        13845148568462896643,
    ];

    #[test]
    fn at_rest_the_mean_reading_is_minus_g_plus_the_bias() {
        let mut sut = Imu::new(&imu_preset("px4-iris").unwrap(), 5, DT).unwrap();
        let truth = at_rest(9.8);
        let n = 20_000;
        let (mut gyro, mut accel) = (Vec3::zeros(), Vec3::zeros());
        let (g0, a0) = (sut.gyro_bias(), sut.accel_bias());
        for k in 0..n {
            let s = sut.sample(k, &truth);
            gyro += s.gyro;
            accel += s.accel;
        }
        let (gyro, accel) = (gyro / n as f64, accel / n as f64);
        // White σ/√n plus the walk over 20 s (K√(t/3)): a few mrad/s, a few cm/s².
        assert!((gyro - g0).amax() < 2e-4, "{gyro:?} vs bias {g0:?}");
        assert!((accel - Vec3::new(0.0, 0.0, -9.8) - a0).amax() < 0.05, "{accel:?} vs bias {a0:?}");
        assert!((accel.z + 9.8).abs() < 4.0 * 0.196, "turn-on bias is σ = 0.196 m/s²");
    }

    #[test]
    fn outputs_saturate_at_the_range_and_round_to_the_resolution() {
        let p = ImuParams {
            gyro: TriadParams { range: 2.0, resolution: 0.25, ..Default::default() },
            accel: TriadParams { range: 10.0, resolution: 0.1, ..Default::default() },
        };
        let mut sut = Imu::new(&p, 0, DT).unwrap();
        let s = sut.sample(0, &ImuTruth { angular_velocity: Vec3::new(5.0, -0.3, 0.1), specific_force: Vec3::new(-30.0, 0.04, -9.81) });
        assert_eq!(s.gyro, Vec3::new(2.0, -0.25, 0.0));
        assert_eq!(s.accel.x, -10.0);
        assert_eq!(s.accel.y, 0.0);
        assert!((s.accel.z + 9.8).abs() < 1e-12);
    }

    #[test]
    fn the_datasheet_preset_quantises_to_its_lsb_and_saturates_at_full_scale() {
        let p = imu_preset("icm-42688-p").unwrap();
        let mut sut = Imu::new(&p, 2, DT).unwrap();
        let on_grid = |v: f64, lsb: f64| {
            let codes = v / lsb;
            (codes - codes.round()).abs() < 1e-9 && codes.abs() <= 32767.0 + 1e-9
        };
        let truth = ImuTruth { angular_velocity: Vec3::new(100.0, 0.5, -0.5), specific_force: Vec3::new(0.0, 0.0, -9.8) };
        for k in 0..1000 {
            let s = sut.sample(k, &truth);
            assert_eq!(s.gyro.x, p.gyro.range, "100 rad/s is far beyond ±2000 dps");
            assert!(s.gyro.iter().all(|&v| on_grid(v, p.gyro.resolution)), "{:?}", s.gyro);
            assert!(s.accel.iter().all(|&v| on_grid(v, p.accel.resolution)), "{:?}", s.accel);
        }
    }

    #[test]
    fn bad_parameters_are_refused() {
        let bad = ImuParams { gyro: TriadParams { noise_density: -1.0, ..Default::default() }, ..Default::default() };
        assert_eq!(
            Imu::new(&bad, 0, DT).unwrap_err(),
            SensorConfigError::InvalidParameter { name: "gyro.noise_density", value: -1.0 }
        );
        let bad = ImuParams { accel: TriadParams { range: 0.0, ..Default::default() }, ..Default::default() };
        assert!(matches!(Imu::new(&bad, 0, DT), Err(SensorConfigError::InvalidParameter { name: "accel.range", .. })));
        assert_eq!(Imu::new(&ImuParams::default(), 0, 0.0).unwrap_err(), SensorConfigError::InvalidTick(0.0));
    }

    proptest! {
        /// Whatever the truth, a sample lies within the range and on the LSB grid.
        #[test]
        fn samples_are_bounded_and_on_the_grid(w in proptest::array::uniform3(-1e3f64..1e3), f in proptest::array::uniform3(-1e3f64..1e3), seed in 0u64..1000) {
            let p = imu_preset("icm-42688-p").unwrap();
            let mut sut = Imu::new(&p, seed, DT).unwrap();
            let s = sut.sample(0, &ImuTruth { angular_velocity: Vec3::from(w), specific_force: Vec3::from(f) });
            for (v, t) in s.gyro.iter().map(|v| (v, &p.gyro)).chain(s.accel.iter().map(|v| (v, &p.accel))) {
                prop_assert!(v.abs() <= t.range * (1.0 + 1e-12));
                let codes = v / t.resolution;
                prop_assert!((codes - codes.round()).abs() < 1e-6);
            }
        }
    }
}
