//! Attitude from an IMU: the explicit complementary filter of Mahony, Hamel & Pflimlin (2008,
//! "Nonlinear complementary filters on the special orthogonal group", IEEE TAC 53(5)), with the
//! integral term that estimates the gyro bias.
//!
//! With `v = −f/|f|` the measured direction of `g − a` in the body (the accelerometer `f` reads
//! `R^T (a − g)`, so `v = R^T e₃` at rest) and `v̂ = R̂^T u` its prediction from the estimate,
//! `u` the same direction in the world (`e₃`, down, at rest):
//!
//! ```text
//! ω_mes = v × v̂                        (rad; zero when the estimate agrees)
//! ḃ     = −k_I ω_mes                   (bias, |b_i| ≤ bias_limit)
//! q̇     = ½ q ⊗ (0, ω_gyro − b + k_P ω_mes)
//! ```
//!
//! Linearised about agreement, each tilt error obeys `θ̈ + k_P θ̇ + k_I θ = 0`; the default
//! `k_P = 1 rad/s`, `k_I = 0.25 rad/s²` put a double pole at 0.5 rad/s (critically damped, a
//! 1° error takes about 10 s to fall below 0.05°, a bias about as long to be learned).
//! The quaternion advances by the exact exponential of the corrected rate over the step.
//!
//! **Accelerometer gate.** The accelerometer is a gravity sensor only when the vehicle is not
//! accelerating: it is used on a step only while `| |f| − |g − a_ref| | ≤ accel_gate · g`.
//! Outside the gate (free fall, a thrust transient, a bump) the filter integrates the gyro
//! alone and the bias estimate holds. A multirotor's accelerometer sees thrust, not gravity: in
//! steady tilted flight `|f|` stays near `g/cos θ`, inside the gate, while its direction says
//! "level". [`AttitudeInput::reference_acceleration`] lets the caller name the kinematic
//! acceleration it believes in (the position controller's command, say) so that `u` becomes
//! `g e₃ − a_ref`; `None` assumes no acceleration, right at rest and in hover.
//!
//! **Yaw.** Gravity says nothing about heading and there is no magnetometer. The filter holds
//! yaw on the gyro (it drifts with the unobservable part of the z bias) unless it is given a
//! heading ([`AttitudeEstimator::correct_heading`], e.g. from motion capture), which it fuses
//! with the same proportional-integral structure about the world's vertical. A heading that is
//! late (the sensor's latency) is fused as if current: with the default gain the error is the
//! yaw rate times the latency times a small fraction, negligible for a 1 ms mocap latency.
//!
//! **Start.** The first step takes roll and pitch from its accelerometer sample (the vehicle is
//! assumed at rest) and yaw from a heading given before it, or 0; or start from a known attitude
//! with [`AttitudeEstimator::with_attitude`].

use crate::{Vec3, attitude::euler_zyx};
use nalgebra::UnitQuaternion;
use std::f64::consts::PI;

/// Gains and limits of the filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeEstimatorParams {
    /// Proportional gain `k_P` (rad/s per rad): how fast the accelerometer corrects tilt.
    pub kp: f64,
    /// Integral gain `k_I` (rad/s² per rad): how fast the gyro bias is learned.
    pub ki: f64,
    /// Proportional gain of the heading correction (rad/s per rad).
    pub heading_kp: f64,
    /// Integral gain of the heading correction, learning the z bias (rad/s² per rad).
    pub heading_ki: f64,
    /// Accelerometer gate, a fraction of `g` (see the module header).
    pub accel_gate: f64,
    /// Bound on each component of the bias estimate (rad/s).
    pub bias_limit: f64,
    /// Gravity (m/s²).
    pub gravity: f64,
}

impl Default for AttitudeEstimatorParams {
    /// `k_P = 1`, `k_I = 0.25` (tilt and heading alike), gate 10 % of g, bias bound 0.1 rad/s
    /// (11σ of the iris IMU's turn-on bias), g = 9.8 m/s² as the airframe's default.
    fn default() -> Self {
        Self { kp: 1.0, ki: 0.25, heading_kp: 1.0, heading_ki: 0.25, accel_gate: 0.1, bias_limit: 0.1, gravity: 9.8 }
    }
}

/// One IMU sample and what the caller knows about the vehicle's acceleration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeInput {
    /// Measured angular velocity (rad/s, body).
    pub gyro: Vec3,
    /// Measured specific force (m/s², body); `[0, 0, −g]` at rest, level.
    pub accel: Vec3,
    /// The vehicle's kinematic acceleration (m/s², NED), if the caller has an estimate of it that
    /// does not come from this filter's attitude — not the position estimator's, which rotates
    /// the accelerometer by this very attitude and would cancel the correction. `None`: zero.
    pub reference_acceleration: Option<Vec3>,
}

/// What the filter believes after a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeEstimate {
    /// Attitude, body → world.
    pub attitude: UnitQuaternion<f64>,
    /// Body rates with the bias estimate removed (rad/s): the rates a rate loop should use.
    pub rates: Vec3,
    /// The gyro bias estimate (rad/s).
    pub gyro_bias: Vec3,
    /// Whether this step's accelerometer sample passed the gate and corrected the attitude.
    pub accel_used: bool,
}

/// The Mahony filter and its state.
#[derive(Debug, Clone, PartialEq)]
pub struct AttitudeEstimator {
    pub params: AttitudeEstimatorParams,
    attitude: Option<UnitQuaternion<f64>>,
    bias: Vec3,
    initial_yaw: f64,
}

impl AttitudeEstimator {
    /// A filter that starts from its first accelerometer sample.
    pub fn new(params: AttitudeEstimatorParams) -> Self {
        Self { params, attitude: None, bias: Vec3::zeros(), initial_yaw: 0.0 }
    }

    /// A filter that starts from a known attitude.
    pub fn with_attitude(params: AttitudeEstimatorParams, attitude: UnitQuaternion<f64>) -> Self {
        Self { params, attitude: Some(attitude), bias: Vec3::zeros(), initial_yaw: 0.0 }
    }

    /// One IMU step over `dt` seconds.
    #[inline]
    pub fn step(&mut self, input: &AttitudeInput, dt: f64) -> AttitudeEstimate {
        let p = self.params;
        let reference = Vec3::new(0.0, 0.0, p.gravity) - input.reference_acceleration.unwrap_or_else(Vec3::zeros);
        let f_norm = input.accel.norm();
        let accel_used = f_norm > 0.0
            && reference.norm() > 0.0
            && (f_norm - reference.norm()).abs() <= p.accel_gate * p.gravity
            && input.accel.iter().all(|v| v.is_finite());
        let Some(q) = self.attitude else {
            let q = self.initial_attitude(&input.accel);
            self.attitude = Some(q);
            return AttitudeEstimate { attitude: q, rates: input.gyro - self.bias, gyro_bias: self.bias, accel_used };
        };
        let correction = if accel_used {
            let measured = -input.accel / f_norm;
            let predicted = q.inverse_transform_vector(&reference.normalize());
            measured.cross(&predicted)
        } else {
            Vec3::zeros()
        };
        self.bias = (self.bias - p.ki * dt * correction).map(|b| b.clamp(-p.bias_limit, p.bias_limit));
        let rates = input.gyro - self.bias;
        let mut next = q * UnitQuaternion::from_scaled_axis((rates + p.kp * correction) * dt);
        next.renormalize_fast();
        self.attitude = Some(next);
        AttitudeEstimate { attitude: next, rates, gyro_bias: self.bias, accel_used }
    }

    /// Fuses a heading (Z-Y-X yaw, rad) measured `interval` seconds after the previous one: the
    /// yaw moves toward it by `heading_kp · interval` of the error (at most all of it) about the
    /// world's vertical, and the bias about that axis learns by `heading_ki · interval`. Before
    /// the first step it sets the yaw the filter will start with.
    pub fn correct_heading(&mut self, heading: f64, interval: f64) {
        let Some(q) = self.attitude else {
            self.initial_yaw = heading;
            return;
        };
        let p = self.params;
        let error = wrap_angle(heading - euler_zyx(&q).z);
        // World down in body axes: a body rotation about it is a yaw rotation.
        let correction = q.inverse_transform_vector(&Vec3::z()) * error;
        self.bias = (self.bias - p.heading_ki * interval * correction).map(|b| b.clamp(-p.bias_limit, p.bias_limit));
        let mut next = q * UnitQuaternion::from_scaled_axis(correction * (p.heading_kp * interval).min(1.0));
        next.renormalize_fast();
        self.attitude = Some(next);
    }

    /// The current attitude estimate, `None` before the first step.
    pub fn attitude(&self) -> Option<UnitQuaternion<f64>> {
        self.attitude
    }

    /// The current gyro bias estimate (rad/s).
    pub fn gyro_bias(&self) -> Vec3 {
        self.bias
    }

    /// Roll and pitch that make the accelerometer's `−f` the world's down, yaw as given before.
    fn initial_attitude(&self, accel: &Vec3) -> UnitQuaternion<f64> {
        let down = -accel;
        if down.norm() == 0.0 || !down.iter().all(|v| v.is_finite()) {
            return UnitQuaternion::from_euler_angles(0.0, 0.0, self.initial_yaw);
        }
        // R^T e₃ = [−sin θ, sin φ cos θ, cos φ cos θ] for Z-Y-X angles.
        let roll = down.y.atan2(down.z);
        let pitch = (-down.x).atan2((down.y * down.y + down.z * down.z).sqrt());
        UnitQuaternion::from_euler_angles(roll, pitch, self.initial_yaw)
    }
}

/// An angle in `(−π, π]`.
fn wrap_angle(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w == -PI { PI } else { w }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const DT: f64 = 1e-3;
    const G: f64 = 9.8;

    /// What an ideal IMU reads on a vehicle at rest at `attitude`, plus `gyro_bias`.
    fn at_rest(attitude: &UnitQuaternion<f64>, gyro_bias: Vec3) -> AttitudeInput {
        AttitudeInput {
            gyro: gyro_bias,
            accel: attitude.inverse_transform_vector(&Vec3::new(0.0, 0.0, -G)),
            reference_acceleration: None,
        }
    }

    fn run(sut: &mut AttitudeEstimator, input: &AttitudeInput, seconds: f64) -> AttitudeEstimate {
        let mut last = sut.step(input, DT);
        for _ in 1..(seconds / DT).round() as u64 {
            last = sut.step(input, DT);
        }
        last
    }

    #[test]
    fn the_first_sample_gives_the_tilt_and_a_prior_heading_the_yaw() {
        let truth = UnitQuaternion::from_euler_angles(0.3, -0.2, 0.7);
        let mut sut = AttitudeEstimator::new(AttitudeEstimatorParams::default());
        sut.correct_heading(0.7, 0.0);
        let e = sut.step(&at_rest(&truth, Vec3::zeros()), DT);
        assert!(e.attitude.angle_to(&truth) < 1e-12, "{}", e.attitude.angle_to(&truth));
    }

    #[test]
    fn a_tilted_vehicle_at_rest_converges_from_level_within_ten_seconds() {
        // Roll 0.3, pitch −0.2 rad (21° of tilt) from a level start: under 1° after 10 s, under
        // 0.05° after 30 s. Linearised, the error is θ₀(1 − t/2)e^(−t/2): 0.56° at 10 s.
        let truth = UnitQuaternion::from_euler_angles(0.3, -0.2, 0.0);
        let mut sut = AttitudeEstimator::with_attitude(AttitudeEstimatorParams::default(), UnitQuaternion::identity());
        let input = at_rest(&truth, Vec3::zeros());
        let tilt_error = |e: &AttitudeEstimate| {
            let a = euler_zyx(&e.attitude);
            ((a.x - 0.3).powi(2) + (a.y + 0.2).powi(2)).sqrt()
        };
        let e = run(&mut sut, &input, 10.0);
        assert!(tilt_error(&e) < 1f64.to_radians(), "{}° after 10 s", tilt_error(&e).to_degrees());
        let e = run(&mut sut, &input, 20.0);
        assert!(tilt_error(&e) < 0.05f64.to_radians(), "{}° after 30 s", tilt_error(&e).to_degrees());
        assert!(e.accel_used);
    }

    #[test]
    fn at_rest_the_integral_learns_the_gyro_bias_and_the_attitude_stays() {
        // Level: x and y bias are observable through gravity; z (about gravity) is not.
        let bias = Vec3::new(0.02, -0.015, 0.01);
        let level = UnitQuaternion::identity();
        let mut sut = AttitudeEstimator::with_attitude(AttitudeEstimatorParams::default(), level);
        let e = run(&mut sut, &at_rest(&level, bias), 40.0);
        assert!((e.gyro_bias.xy() - bias.xy()).amax() < 2e-4, "{:?}", e.gyro_bias);
        assert!(e.rates.xy().amax() < 2e-4, "bias-corrected rates ≈ 0: {:?}", e.rates);
        let tilt = euler_zyx(&e.attitude);
        assert!(tilt.x.abs() < 1e-3 && tilt.y.abs() < 1e-3, "{tilt:?}");
        assert_eq!(e.gyro_bias.z, 0.0, "nothing observes the z bias without a heading");
    }

    #[test]
    fn with_a_heading_the_yaw_bias_is_learned_and_the_yaw_held() {
        let bias = Vec3::new(0.0, 0.0, 0.02);
        let truth = UnitQuaternion::from_euler_angles(0.1, 0.05, 1.0);
        let mut sut = AttitudeEstimator::with_attitude(AttitudeEstimatorParams::default(), truth);
        let input = at_rest(&truth, bias);
        for k in 0..60_000 {
            sut.step(&input, DT);
            if k % 10 == 0 {
                sut.correct_heading(1.0, 10.0 * DT);
            }
        }
        let e = sut.step(&input, DT);
        assert!((e.gyro_bias - bias).amax() < 5e-4, "{:?}", e.gyro_bias);
        assert!(e.attitude.angle_to(&truth) < 1e-3, "{}", e.attitude.angle_to(&truth));
    }

    #[test]
    fn without_a_heading_a_z_bias_makes_the_yaw_drift_and_nothing_else() {
        let bias = Vec3::new(0.0, 0.0, 0.01);
        let level = UnitQuaternion::identity();
        let mut sut = AttitudeEstimator::with_attitude(AttitudeEstimatorParams::default(), level);
        let e = run(&mut sut, &at_rest(&level, bias), 10.0);
        let a = euler_zyx(&e.attitude);
        assert!((a.z - 0.1).abs() < 1e-6, "yaw drifts at the bias: {}", a.z);
        assert!(a.x.abs() < 1e-9 && a.y.abs() < 1e-9);
    }

    #[test]
    fn outside_the_gate_the_accelerometer_is_ignored() {
        // Free fall (f = 0) and a 2 g thrust transient: the attitude follows the gyro alone.
        let level = UnitQuaternion::identity();
        for accel in [Vec3::zeros(), Vec3::new(3.0, 0.0, -2.0 * G)] {
            let mut sut = AttitudeEstimator::with_attitude(AttitudeEstimatorParams::default(), level);
            let input = AttitudeInput { gyro: Vec3::new(0.1, 0.0, 0.0), accel, reference_acceleration: None };
            let e = run(&mut sut, &input, 1.0);
            assert!(!e.accel_used);
            assert!((euler_zyx(&e.attitude).x - 0.1).abs() < 1e-9, "{:?}", euler_zyx(&e.attitude));
            assert_eq!(e.gyro_bias, Vec3::zeros());
        }
    }

    #[test]
    fn in_tilted_accelerated_flight_the_reference_acceleration_keeps_the_tilt() {
        // Tilted 0.2 rad in roll, thrust along body −z accelerating east at g·tan 0.2 with the
        // weight carried: the accelerometer reads only the thrust, [0, 0, −g/cos 0.2].
        let truth = UnitQuaternion::from_euler_angles(0.2, 0.0, 0.0);
        let a = Vec3::new(0.0, G * 0.2f64.tan(), 0.0);
        let accel = Vec3::new(0.0, 0.0, -G / 0.2f64.cos());
        let params = AttitudeEstimatorParams::default();
        let mut told = AttitudeEstimator::with_attitude(params, truth);
        let mut blind = AttitudeEstimator::with_attitude(params, truth);
        let with = AttitudeInput { gyro: Vec3::zeros(), accel, reference_acceleration: Some(a) };
        let without = AttitudeInput { reference_acceleration: None, ..with };
        let (e_told, e_blind) = (run(&mut told, &with, 20.0), run(&mut blind, &without, 20.0));
        assert!(e_told.attitude.angle_to(&truth) < 1e-9, "{}", e_told.attitude.angle_to(&truth));
        assert!(e_blind.accel_used, "|f| = 1.02 g passes the gate …");
        assert!(euler_zyx(&e_blind.attitude).x.abs() < 0.01, "… and pulls the estimate to level");
    }

    proptest! {
        /// Arbitrary rates, specific forces and headings: the quaternion stays unit, the bias
        /// within its bound, everything finite.
        #[test]
        fn the_quaternion_stays_unit_and_the_bias_bounded(
            w in proptest::array::uniform3(-20.0f64..20.0),
            f in proptest::array::uniform3(-30.0f64..30.0),
            heading in -10.0f64..10.0,
        ) {
            let mut sut = AttitudeEstimator::new(AttitudeEstimatorParams::default());
            let input = AttitudeInput { gyro: Vec3::from(w), accel: Vec3::from(f), reference_acceleration: None };
            for k in 0..2000 {
                let e = sut.step(&input, DT);
                if k % 10 == 0 {
                    sut.correct_heading(heading, 0.01);
                }
                prop_assert!((e.attitude.coords.norm() - 1.0).abs() < 1e-12);
                prop_assert!(e.gyro_bias.amax() <= 0.1);
                prop_assert!(e.rates.iter().all(|v| v.is_finite()));
            }
        }
    }
}
