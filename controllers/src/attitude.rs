//! The 1 kHz attitude loop: cascade PID, angle P outside, rate PID inside (Table 3).
//!
//! Readings taken (docs/reproduction.md, readings 7 and 8): the angle loop commands body rates
//! directly from the Euler-angle error (the paper's `Θ̇ ≈ ω`); the rate PID outputs angular
//! acceleration and the torque is `J·α`. The integrator is clamped and frozen while the mixer
//! saturates (anti-windup).
//!
//! The derivative term has two readings ([`Derivative`]): on the rate error, as a PID with gains
//! `k_ωp, k_ωi, k_ωd` is written, or on the measured rate only, as PX4's rate controller has it
//! (no kick when the rate command steps). They are different control laws, not two ways of
//! writing one: see docs/reproduction.md, reading 13, for what each does to the helix.

use crate::{Vec3, extraction::AttitudeSetpoint};
use nalgebra::UnitQuaternion;
use std::f64::consts::PI;

/// What the rate PID's derivative term differentiates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Derivative {
    /// The rate error `e = ω_c − ω`: `k_ωd (e_k − e_{k−1}) / h`. It also differentiates the
    /// rate command, which adds phase lead to the angle loop (and a kick when the command steps).
    Error,
    /// The measured rate: `−k_ωd (ω_k − ω_{k−1}) / h`.
    Measurement,
}

/// Cascade PID gains of one axis (a row of Table 3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisGains {
    /// Angle P gain `k_p` (1/s).
    pub kp: f64,
    /// Rate P gain `k_ωp`.
    pub kwp: f64,
    /// Rate I gain `k_ωi`.
    pub kwi: f64,
    /// Rate D gain `k_ωd`.
    pub kwd: f64,
}

/// Z-Y-X Euler angles (roll, pitch, yaw) of a body→world quaternion, pitch from a clipped `asin`.
#[inline]
pub fn euler_zyx(q: &UnitQuaternion<f64>) -> Vec3 {
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    Vec3::new(roll, pitch, yaw)
}

/// Wraps an angle to `(−π, π]`, so a yaw error never takes the long way round.
#[inline]
fn wrap_angle(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w == -PI { PI } else { w }
}

/// The cascade PID with its state (integrators, last value of what the derivative acts on).
#[derive(Debug, Clone, PartialEq)]
pub struct AttitudeController {
    /// Gains for roll, pitch, yaw.
    pub gains: [AxisGains; 3],
    /// Diagonal of the nominal inertia (kg·m²) that turns angular acceleration into torque.
    pub inertia: Vec3,
    /// Bound on each rate integrator's state (rad).
    pub integrator_limit: f64,
    /// Period of the loop (s).
    pub dt: f64,
    pub derivative: Derivative,
    integral: Vec3,
    /// The rate error or the measured rate at the previous step, as `derivative` says.
    last_differentiated: Option<Vec3>,
}

impl AttitudeController {
    pub fn new(gains: [AxisGains; 3], inertia: Vec3, integrator_limit: f64, dt: f64, derivative: Derivative) -> Self {
        Self { gains, inertia, integrator_limit, dt, derivative, integral: Vec3::zeros(), last_differentiated: None }
    }

    /// One step: body torque (N·m, FRD) from the measured attitude and body rates.
    /// `integrate` is false while the actuators are saturated, which freezes the integrators.
    #[inline]
    pub fn step(&mut self, attitude: &UnitQuaternion<f64>, rates: &Vec3, setpoint: &AttitudeSetpoint, integrate: bool) -> Vec3 {
        let angles = euler_zyx(attitude);
        let angle_error = Vec3::new(
            setpoint.roll - angles.x,
            setpoint.pitch - angles.y,
            wrap_angle(setpoint.yaw - angles.z),
        );
        let rate_error = Vec3::from_fn(|i, _| self.gains[i].kp * angle_error[i] - rates[i]);
        // Both readings as "d/dt of something subtracted from the command": the error itself,
        // or minus the measured rate.
        let differentiated = match self.derivative {
            Derivative::Error => rate_error,
            Derivative::Measurement => -rates,
        };
        let derivative = self.last_differentiated.map_or_else(Vec3::zeros, |last| (differentiated - last) / self.dt);
        self.last_differentiated = Some(differentiated);
        let mut torque = Vec3::zeros();
        for i in 0..3 {
            let g = &self.gains[i];
            if integrate {
                self.integral[i] = (self.integral[i] + rate_error[i] * self.dt).clamp(-self.integrator_limit, self.integrator_limit);
            }
            let alpha = g.kwp * rate_error[i] + g.kwi * self.integral[i] + g.kwd * derivative[i];
            torque[i] = self.inertia[i] * alpha;
        }
        torque
    }

    /// The integrators' state, for tests and diagnostics.
    pub fn integral(&self) -> Vec3 {
        self.integral
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn table3() -> AttitudeController {
        let rp = AxisGains { kp: 4.5, kwp: 6.0, kwi: 0.01, kwd: 0.2 };
        let yaw = AxisGains { kp: 1.0, kwp: 2.0, kwi: 0.0, kwd: 0.01 };
        AttitudeController::new([rp, rp, yaw], Vec3::new(1.707e-2, 1.707e-2, 3.175e-2), 0.5, 1e-3, Derivative::Measurement)
    }

    #[test]
    fn level_and_still_needs_no_torque() {
        let mut sut = table3();
        let t = sut.step(&UnitQuaternion::identity(), &Vec3::zeros(), &AttitudeSetpoint::default(), true);
        assert_eq!(t, Vec3::zeros());
    }

    #[test]
    fn a_roll_command_gives_a_positive_roll_torque_of_j_times_kp_kwp() {
        let mut sut = table3();
        let sp = AttitudeSetpoint { roll: 0.1, ..Default::default() };
        let t = sut.step(&UnitQuaternion::identity(), &Vec3::zeros(), &sp, false);
        assert!((t.x - 1.707e-2 * 6.0 * 4.5 * 0.1).abs() < 1e-15);
        assert_eq!((t.y, t.z), (0.0, 0.0));
    }

    #[test]
    fn the_derivative_on_the_error_kicks_when_the_command_steps_and_on_the_measurement_does_not() {
        let sp = AttitudeSetpoint { roll: 0.1, ..Default::default() };
        let (level, still) = (UnitQuaternion::identity(), Vec3::zeros());
        let mut on_error = AttitudeController { derivative: Derivative::Error, ..table3() };
        let mut on_measurement = table3();
        for sut in [&mut on_error, &mut on_measurement] {
            sut.step(&level, &still, &AttitudeSetpoint::default(), false);
        }
        let (a, b) = (on_error.step(&level, &still, &sp, false), on_measurement.step(&level, &still, &sp, false));
        // Rate command 4.5 · 0.1 rad/s from one step to the next, h = 1 ms: the error form adds
        // J · k_ωd · 0.45 / 0.001 to the proportional term.
        let p = 1.707e-2 * 6.0 * 0.45;
        assert!((b.x - p).abs() < 1e-15);
        assert!((a.x - (p + 1.707e-2 * 0.2 * 0.45 / 1e-3)).abs() < 1e-12, "{a:?}");
        // A body rate both see: the same damping from either form when the command holds.
        let spin = Vec3::new(0.3, 0.0, 0.0);
        let (a, b) = (on_error.step(&level, &spin, &sp, false), on_measurement.step(&level, &spin, &sp, false));
        assert!((a.x - b.x).abs() < 1e-12, "{a:?} {b:?}");
    }

    #[test]
    fn yaw_error_takes_the_short_way_round() {
        let mut sut = table3();
        let att = UnitQuaternion::from_euler_angles(0.0, 0.0, 3.0);
        let sp = AttitudeSetpoint { yaw: -3.0, ..Default::default() };
        let t = sut.step(&att, &Vec3::zeros(), &sp, false);
        assert!(t.z > 0.0, "from +3 rad to −3 rad is +0.28 rad, not −6 rad");
    }

    #[test]
    fn integrator_is_clamped_and_frozen_when_told() {
        let mut sut = table3();
        let sp = AttitudeSetpoint { roll: 1.0, ..Default::default() };
        for _ in 0..100_000 {
            sut.step(&UnitQuaternion::identity(), &Vec3::zeros(), &sp, true);
        }
        assert_eq!(sut.integral().x, 0.5);
        let before = sut.integral();
        sut.step(&UnitQuaternion::identity(), &Vec3::new(-9.0, 0.0, 0.0), &AttitudeSetpoint::default(), false);
        assert_eq!(sut.integral(), before);
    }

    proptest! {
        #[test]
        fn euler_round_trips_with_nalgebra_zyx(r in -3.1f64..3.1, p in -1.5f64..1.5, y in -3.1f64..3.1) {
            let q = UnitQuaternion::from_euler_angles(r, p, y);
            let e = euler_zyx(&q);
            prop_assert!((e - Vec3::new(r, p, y)).norm() < 1e-9);
        }

        #[test]
        fn wrap_angle_lands_in_range_and_keeps_the_direction(a in -100.0f64..100.0) {
            let w = wrap_angle(a);
            prop_assert!(w > -PI && w <= PI);
            prop_assert!(((a - w) / (2.0 * PI)).fract().abs() < 1e-9 || ((a - w) / (2.0 * PI)).fract().abs() > 1.0 - 1e-9);
        }
    }
}
