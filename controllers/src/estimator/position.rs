//! Position and velocity from the IMU and late position fixes: three [`AxisFilter`]s (north,
//! east, down), each on `[p, v, b]`, predicted at the IMU's rate with the accelerometer rotated
//! into the world plus gravity, `a = R̂ f + g e₃`, and corrected by fixes at the position sensor's
//! rate.
//!
//! **Latency.** A fix carries the tick it was sampled on. The estimator keeps the last
//! [`HISTORY`] ticks of its own past — per tick the world acceleration used, the step, and the
//! state and covariance after it — in a fixed ring. A fix sampled at tick `s` and arriving at `k`
//! is fused into the state of tick `s` (where it belongs), then ticks `s+1 … k` are predicted
//! again from their stored accelerations: the exact delayed-measurement Kalman filter, for the
//! price of re-running `k − s` predictions per fix. A fix older than the ring, or for a tick the
//! estimator did not see, is refused and says so ([`FixRejection`]); the estimate is unchanged.
//! So the longest latency fused is `HISTORY − 1` ticks (255 ms at 1 kHz).
//!
//! **Bias.** The bias state absorbs, per world axis, whatever slowly varying error the predicted
//! acceleration has: the accelerometer's bias (its world projection, which changes as the vehicle
//! yaws — hence a walk, not a constant), a gravity mismatch, the attitude error times `g`.
//!
//! **Timing.** `step` at tick `k` first predicts from tick `k−1` to `k` with this tick's sample
//! (the newest acceleration, held over the step), then fuses the fix, if one came. The first step
//! takes the initial state as the state at its tick.
//!
//! **Memory.** The history is `HISTORY` entries of 41 `f64` (about 84 KB), inside the estimator:
//! build it once, before the loop; no step allocates.

use super::kalman::{AxisFilter, Observed};
use crate::Vec3;
use nalgebra::{UnitQuaternion, Vector3};

/// Ticks of past kept for fusing late fixes; the longest latency fused is one less.
pub const HISTORY: usize = 256;

/// Noise model and start of the estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionEstimatorParams {
    /// Gravity (m/s²), added along world +z to the rotated specific force.
    pub gravity: f64,
    /// Density `q_a` of the white error of the world acceleration (m/s²/√Hz): accelerometer
    /// noise plus what attitude error and vibration add.
    pub accel_noise_density: f64,
    /// Density `q_b` of the bias walk (m/s³/√Hz): how fast the bias state may move.
    pub accel_bias_walk: f64,
    /// σ of a fix's position, per axis (m): the position sensor's noise.
    pub position_sigma: Vec3,
    /// σ of a fix's velocity, per axis (m/s), for fixes that carry one.
    pub velocity_sigma: Vec3,
    /// σ of the initial position, velocity and bias, per axis.
    pub initial_sigma: Vec3,
}

impl PositionEstimatorParams {
    /// For a position sensor of per-axis σ `position_sigma` (m) and `velocity_sigma` (m/s), with
    /// `q_a = 0.1 m/s²/√Hz`, `q_b = 0.02 m/s³/√Hz` — sized for a 1° attitude error (0.17 m/s² of
    /// world-acceleration error, slowly varying) rather than the accelerometer's own
    /// 2e-3 m/s²/√Hz — and an initial σ of 10 m, 1 m/s and 0.5 m/s² (the first fixes set the
    /// position).
    pub fn new(position_sigma: Vec3, velocity_sigma: Vec3, gravity: f64) -> Self {
        Self {
            gravity,
            accel_noise_density: 0.1,
            accel_bias_walk: 0.02,
            position_sigma,
            velocity_sigma,
            initial_sigma: Vec3::new(10.0, 1.0, 0.5),
        }
    }
}

/// One position measurement, stamped with the IMU tick it was sampled on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionFix {
    /// Tick of sampling (not of arrival).
    pub cycle: u64,
    /// Position (m, NED).
    pub position: Vec3,
    /// Velocity (m/s, NED), if the sensor gives one.
    pub velocity: Option<Vec3>,
}

/// One IMU tick's input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionInput {
    /// This tick.
    pub cycle: u64,
    /// Measured specific force (m/s², body).
    pub accel: Vec3,
    /// Attitude estimate, body → world.
    pub attitude: UnitQuaternion<f64>,
    /// The fix that arrived on this tick, if any.
    pub fix: Option<PositionFix>,
}

/// Why a fix was not fused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FixRejection {
    /// Sampled `age` ticks ago, beyond the history.
    TooOld { age: u64 },
    /// Stamped later than the current tick.
    FromTheFuture,
    /// Within the history's span, but no step was made at its tick (ticks were skipped).
    NoStateAtStamp,
    /// A value is NaN or infinite.
    NotFinite,
}

/// What happened to this tick's fix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FixOutcome {
    /// No fix this tick.
    NoFix,
    /// Fused at its stamp, `age` ticks ago, and re-predicted to now.
    Applied { age: u64 },
    Rejected(FixRejection),
}

/// The estimate after a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionEstimate {
    /// Position (m, NED).
    pub position: Vec3,
    /// Velocity (m/s, NED).
    pub velocity: Vec3,
    /// Estimated bias of the world acceleration (m/s²): the predicted acceleration less this.
    pub accel_bias: Vec3,
    /// Standard deviation of the position estimate, per axis (m), as the filter believes it.
    pub position_sigma: Vec3,
    pub fix: FixOutcome,
}

/// One tick of the past.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    cycle: u64,
    dt: f64,
    accel: Vec3,
    axes: [AxisFilter; 3],
}

/// The estimator, with its fixed-size history.
#[derive(Debug, Clone, PartialEq)]
pub struct PositionEstimator {
    pub params: PositionEstimatorParams,
    initial: [AxisFilter; 3],
    history: [Entry; HISTORY],
    newest: usize,
    len: usize,
}

impl PositionEstimator {
    /// Starting at `position` and `velocity` (NED), zero bias, with the initial σ of `params`.
    pub fn new(params: PositionEstimatorParams, position: Vec3, velocity: Vec3) -> Self {
        let s = params.initial_sigma;
        let initial = std::array::from_fn(|i| {
            AxisFilter::new(Vector3::new(position[i], velocity[i], 0.0), Vector3::new(s.x, s.y, s.z))
        });
        let blank = Entry { cycle: 0, dt: 0.0, accel: Vec3::zeros(), axes: initial };
        Self { params, initial, history: [blank; HISTORY], newest: 0, len: 0 }
    }

    /// One IMU tick of `dt` seconds: predict to `input.cycle`, then fuse the fix if there is one.
    pub fn step(&mut self, input: &PositionInput, dt: f64) -> PositionEstimate {
        let p = self.params;
        let accel = input.attitude * input.accel + Vec3::new(0.0, 0.0, p.gravity);
        let axes = if self.len == 0 {
            self.initial
        } else {
            let mut axes = self.history[self.newest].axes;
            for (i, axis) in axes.iter_mut().enumerate() {
                axis.predict(accel[i], dt, p.accel_noise_density, p.accel_bias_walk);
            }
            axes
        };
        self.newest = if self.len == 0 { 0 } else { (self.newest + 1) % HISTORY };
        self.len = (self.len + 1).min(HISTORY);
        self.history[self.newest] = Entry { cycle: input.cycle, dt, accel, axes };
        let fix = match &input.fix {
            None => FixOutcome::NoFix,
            Some(fix) => match self.fuse(fix, input.cycle) {
                Ok(age) => FixOutcome::Applied { age },
                Err(why) => FixOutcome::Rejected(why),
            },
        };
        PositionEstimate { fix, ..self.estimate() }
    }

    /// The estimate at the newest tick (the initial state before the first step), `fix: NoFix`.
    pub fn estimate(&self) -> PositionEstimate {
        let axes = if self.len == 0 { &self.initial } else { &self.history[self.newest].axes };
        PositionEstimate {
            position: Vec3::from_fn(|i, _| axes[i].x[0]),
            velocity: Vec3::from_fn(|i, _| axes[i].x[1]),
            accel_bias: Vec3::from_fn(|i, _| axes[i].x[2]),
            position_sigma: Vec3::from_fn(|i, _| axes[i].p[(0, 0)].sqrt()),
            fix: FixOutcome::NoFix,
        }
    }

    /// Fuses `fix` at its stamp and re-predicts to the newest tick; the fix's age on success.
    fn fuse(&mut self, fix: &PositionFix, now: u64) -> Result<u64, FixRejection> {
        let finite = fix.position.iter().chain(fix.velocity.iter().flatten()).all(|v| v.is_finite());
        if !finite {
            return Err(FixRejection::NotFinite);
        }
        let age = now.checked_sub(fix.cycle).ok_or(FixRejection::FromTheFuture)?;
        let oldest = self.history[(self.newest + HISTORY + 1 - self.len) % HISTORY].cycle;
        if fix.cycle < oldest {
            return Err(FixRejection::TooOld { age });
        }
        // Walk back from the newest; with a step every tick this stops after `age` entries.
        let back = (0..self.len)
            .find(|&b| self.history[(self.newest + HISTORY - b) % HISTORY].cycle <= fix.cycle)
            .filter(|&b| self.history[(self.newest + HISTORY - b) % HISTORY].cycle == fix.cycle)
            .ok_or(FixRejection::NoStateAtStamp)?;
        let p = self.params;
        let at = (self.newest + HISTORY - back) % HISTORY;
        for (i, axis) in self.history[at].axes.iter_mut().enumerate() {
            axis.update(Observed::Position, fix.position[i], p.position_sigma[i] * p.position_sigma[i]);
            if let Some(v) = fix.velocity {
                axis.update(Observed::Velocity, v[i], p.velocity_sigma[i] * p.velocity_sigma[i]);
            }
        }
        for b in (0..back).rev() {
            let (from, to) = ((self.newest + HISTORY - b - 1) % HISTORY, (self.newest + HISTORY - b) % HISTORY);
            let mut axes = self.history[from].axes;
            let Entry { accel, dt, .. } = self.history[to];
            for (i, axis) in axes.iter_mut().enumerate() {
                axis.predict(accel[i], dt, p.accel_noise_density, p.accel_bias_walk);
            }
            self.history[to].axes = axes;
        }
        Ok(age)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimator::attitude::{AttitudeEstimator, AttitudeEstimatorParams, AttitudeInput};
    use proptest::prelude::*;

    const DT: f64 = 1e-3;
    const G: f64 = 9.8;

    /// SplitMix64 and Box–Muller: test noise only (the plant's sensor model has its own).
    struct Normal(u64);

    impl Normal {
        fn unit(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        }

        fn draw(&mut self) -> f64 {
            let (u, v) = (1.0 - self.unit(), self.unit());
            (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
        }

        fn vec(&mut self, sigma: f64) -> Vec3 {
            Vec3::new(self.draw(), self.draw(), self.draw()) * sigma
        }
    }

    /// A sensor like the plant's: fixes every `period` ticks, `latency` ticks late, σ per axis.
    struct Scenario {
        period: u64,
        latency: u64,
        sigma: f64,
        velocity_sigma: Option<f64>,
    }

    const GNSS: Scenario = Scenario { period: 100, latency: 100, sigma: 0.5, velocity_sigma: Some(0.1) };
    const MOCAP: Scenario = Scenario { period: 10, latency: 1, sigma: 1e-3, velocity_sigma: None };

    struct Errors {
        estimate_rms: f64,
        raw_rms: f64,
        along_track_mean: f64,
        worst: f64,
    }

    /// Constant-velocity flight, level, with an iris-like accelerometer (white 1.86e-3 m/s²/√Hz,
    /// a 0.2 m/s² bias on every axis): errors over the last `score` seconds of `seconds`, of the
    /// estimate and of the raw sensor as a controller would use it (the latest fix, held).
    /// `stamp_on_arrival` lies to the estimator about when each fix was taken, as if it had no
    /// latency, to show what fusing at the stamp is worth.
    fn fly(s: &Scenario, attitude_from_mahony: bool, stamp_on_arrival: bool, seconds: f64, score: f64) -> Errors {
        let v = Vec3::new(1.0, -0.5, 0.2);
        let truth = |k: u64| Vec3::new(3.0, 4.0, -5.0) + v * (k as f64 * DT);
        let mut noise = Normal(17);
        let params = PositionEstimatorParams::new(Vec3::repeat(s.sigma), Vec3::repeat(s.velocity_sigma.unwrap_or(1.0)), G);
        let mut sut = PositionEstimator::new(params, Vec3::zeros(), Vec3::zeros());
        let mut mahony = AttitudeEstimator::new(AttitudeEstimatorParams::default());
        let (bias, white) = (Vec3::repeat(0.2), 1.86e-3 / DT.sqrt());
        let mut in_flight: Vec<PositionFix> = Vec::new();
        let mut held: Option<Vec3> = None;
        let (mut n, mut sum_sq, mut raw_sq, mut along, mut worst) = (0.0, 0.0, 0.0, 0.0, 0.0f64);
        let steps = (seconds / DT) as u64;
        for k in 0..steps {
            if k % s.period == 0 {
                in_flight.push(PositionFix {
                    cycle: k,
                    position: truth(k) + noise.vec(s.sigma),
                    velocity: s.velocity_sigma.map(|sv| v + noise.vec(sv)),
                });
            }
            let mut fix = (in_flight.first().is_some_and(|f| f.cycle + s.latency == k)).then(|| in_flight.remove(0));
            if stamp_on_arrival {
                fix = fix.map(|f| PositionFix { cycle: k, ..f });
            }
            let accel = Vec3::new(0.0, 0.0, -G) + bias + noise.vec(white);
            let attitude = if attitude_from_mahony {
                let gyro = Vec3::new(0.003, -0.002, 0.001) + noise.vec(1.8665e-4 / DT.sqrt());
                mahony.step(&AttitudeInput { gyro, accel, reference_acceleration: None }, DT).attitude
            } else {
                UnitQuaternion::identity()
            };
            let e = sut.step(&PositionInput { cycle: k, accel, attitude, fix }, DT);
            if let Some(f) = fix {
                assert_eq!(e.fix, FixOutcome::Applied { age: if stamp_on_arrival { 0 } else { s.latency } });
                held = Some(f.position);
            }
            if k as f64 * DT >= seconds - score {
                let err = e.position - truth(k);
                n += 1.0;
                sum_sq += err.norm_squared();
                raw_sq += (held.unwrap() - truth(k)).norm_squared();
                along += err.dot(&v.normalize());
                worst = worst.max(err.norm());
            }
        }
        Errors { estimate_rms: (sum_sq / n).sqrt(), raw_rms: (raw_sq / n).sqrt(), along_track_mean: along / n, worst }
    }

    #[test]
    fn with_gnss_it_tracks_constant_velocity_better_than_the_raw_fixes_and_without_lag() {
        let e = fly(&GNSS, false, false, 300.0, 240.0);
        let late = fly(&GNSS, false, true, 300.0, 240.0);
        eprintln!(
            "gnss: estimate {:.3} m rms (worst {:.3}), raw {:.3} m rms; along-track mean {:+.4} m, {:+.4} m stamped on arrival",
            e.estimate_rms, e.worst, e.raw_rms, e.along_track_mean, late.along_track_mean
        );
        assert!(e.raw_rms > 0.8, "σ 0.5 m on three axes, 100 ms late and held: {}", e.raw_rms);
        assert!(e.estimate_rms < 0.3 * e.raw_rms, "{} vs {}", e.estimate_rms, e.raw_rms);
        assert!(e.worst < 0.5, "{}", e.worst);
        // Fused on arrival, the same fixes leave the estimate trailing by the distance flown in
        // the 100 ms latency (1.14 m/s · 0.1 s); fused at their stamp, it does not trail.
        let lag = late.along_track_mean - e.along_track_mean;
        assert!((lag + 0.1145).abs() < 0.01, "lag {lag}");
        assert!(e.along_track_mean.abs() < 0.05, "{}", e.along_track_mean);
    }

    #[test]
    fn with_mocap_it_tracks_constant_velocity_below_the_sensor_noise() {
        let e = fly(&MOCAP, false, false, 30.0, 20.0);
        eprintln!("mocap: estimate {:.5} m rms (worst {:.5}), raw {:.5} m rms", e.estimate_rms, e.worst, e.raw_rms);
        // The raw fixes held between samples are 7 mm off; their noise alone is √3 mm.
        assert!(e.estimate_rms < 0.2 * e.raw_rms, "{} vs {}", e.estimate_rms, e.raw_rms);
        assert!(e.estimate_rms < 0.7 * 3f64.sqrt() * MOCAP.sigma, "{}", e.estimate_rms);
        assert!(e.worst < 4e-3, "{}", e.worst);
    }

    #[test]
    fn with_the_mahony_attitude_in_the_loop_the_errors_stay_bounded() {
        for (name, s) in [("gnss", &GNSS), ("mocap", &MOCAP)] {
            let e = fly(s, true, false, 120.0, 60.0);
            eprintln!("{name} + mahony: estimate {:.5} m rms (worst {:.5}), raw {:.5} m rms", e.estimate_rms, e.worst, e.raw_rms);
            assert!(e.estimate_rms < 0.3 * e.raw_rms, "{name}: {} vs {}", e.estimate_rms, e.raw_rms);
            assert!(e.worst < e.raw_rms, "{name}: worst {}", e.worst);
        }
    }

    #[test]
    fn a_late_fix_is_fused_at_its_stamp_not_on_arrival() {
        // Moving at 2 m/s with an exact IMU: a perfect fix of tick 0 arriving at tick 100 must
        // leave the estimate at the truth of tick 100, not drag it back to where it was at 0.
        let mut params = PositionEstimatorParams::new(Vec3::repeat(1e-4), Vec3::repeat(1.0), G);
        params.initial_sigma = Vec3::new(1.0, 1e-6, 1e-6);
        let v = Vec3::new(2.0, 0.0, 0.0);
        let mut sut = PositionEstimator::new(params, Vec3::new(0.5, 0.0, 0.0), v);
        let level = UnitQuaternion::identity();
        let mut e = None;
        for k in 0..=100u64 {
            let fix = (k == 100).then_some(PositionFix { cycle: 0, position: Vec3::zeros(), velocity: None });
            e = Some(sut.step(&PositionInput { cycle: k, accel: Vec3::new(0.0, 0.0, -G), attitude: level, fix }, DT));
        }
        let e = e.unwrap();
        assert_eq!(e.fix, FixOutcome::Applied { age: 100 });
        assert!((e.position - Vec3::new(0.2, 0.0, 0.0)).norm() < 1e-3, "{:?}", e.position);
    }

    #[test]
    fn fixes_it_cannot_place_are_refused_and_change_nothing() {
        let params = PositionEstimatorParams::new(Vec3::repeat(0.01), Vec3::repeat(0.1), G);
        let mut sut = PositionEstimator::new(params, Vec3::zeros(), Vec3::zeros());
        let level = UnitQuaternion::identity();
        let input = |cycle, fix| PositionInput { cycle, accel: Vec3::new(0.0, 0.0, -G), attitude: level, fix };
        for k in 0..300 {
            sut.step(&input(k, None), DT);
        }
        let fix = |cycle| Some(PositionFix { cycle, position: Vec3::repeat(1.0), velocity: None });
        let mut twin = sut.clone();
        let control = twin.step(&input(300, None), DT);
        let old = sut.step(&input(300, fix(300 - HISTORY as u64)), DT);
        assert_eq!(old.fix, FixOutcome::Rejected(FixRejection::TooOld { age: HISTORY as u64 }));
        assert_eq!(old.position, control.position);
        let mut twin = sut.clone();
        let control = twin.step(&input(301, None), DT);
        let future = sut.step(&input(301, fix(302)), DT);
        assert_eq!(future.fix, FixOutcome::Rejected(FixRejection::FromTheFuture));
        assert_eq!(future.position, control.position);
        let nan = Some(PositionFix { cycle: 301, position: Vec3::new(f64::NAN, 0.0, 0.0), velocity: None });
        assert_eq!(sut.step(&input(302, nan), DT).fix, FixOutcome::Rejected(FixRejection::NotFinite));
        // The oldest tick still held is fused.
        let oldest = sut.step(&input(303, fix(303 - HISTORY as u64 + 1)), DT);
        assert_eq!(oldest.fix, FixOutcome::Applied { age: HISTORY as u64 - 1 });
    }

    #[test]
    fn a_skipped_tick_has_no_state_to_fuse_into() {
        let params = PositionEstimatorParams::new(Vec3::repeat(0.01), Vec3::repeat(0.1), G);
        let mut sut = PositionEstimator::new(params, Vec3::zeros(), Vec3::zeros());
        let level = UnitQuaternion::identity();
        for k in [0u64, 1, 2, 4, 5] {
            sut.step(&PositionInput { cycle: k, accel: Vec3::new(0.0, 0.0, -G), attitude: level, fix: None }, DT);
        }
        let fix = Some(PositionFix { cycle: 3, position: Vec3::zeros(), velocity: None });
        let e = sut.step(&PositionInput { cycle: 6, accel: Vec3::new(0.0, 0.0, -G), attitude: level, fix }, DT);
        assert_eq!(e.fix, FixOutcome::Rejected(FixRejection::NoStateAtStamp));
    }

    #[test]
    fn the_estimator_holds_no_heap_memory() {
        // A type with no drop glue owns no Vec, Box or String: its history is inline, so no step
        // can allocate for it.
        assert!(!std::mem::needs_drop::<PositionEstimator>());
        assert!(!std::mem::needs_drop::<AttitudeEstimator>());
    }

    proptest! {
        /// Arbitrary accelerations, attitudes and fixes: the estimate stays finite and its
        /// covariance positive.
        #[test]
        fn the_estimate_stays_finite(
            f in proptest::array::uniform3(-30.0f64..30.0),
            rpy in proptest::array::uniform3(-3.0f64..3.0),
            z in proptest::array::uniform3(-100.0f64..100.0),
            latency in 0u64..200,
        ) {
            let params = PositionEstimatorParams::new(Vec3::repeat(0.5), Vec3::repeat(0.1), G);
            let mut sut = PositionEstimator::new(params, Vec3::zeros(), Vec3::zeros());
            let attitude = UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]);
            for k in 0..1000u64 {
                let fix = (k >= latency && (k - latency) % 50 == 0)
                    .then(|| PositionFix { cycle: k - latency, position: Vec3::from(z), velocity: Some(Vec3::zeros()) });
                let e = sut.step(&PositionInput { cycle: k, accel: Vec3::from(f), attitude, fix }, DT);
                prop_assert!(e.position.iter().chain(e.velocity.iter()).chain(e.accel_bias.iter()).all(|v| v.is_finite()));
                prop_assert!(e.position_sigma.iter().all(|s| *s > 0.0));
            }
        }
    }
}
