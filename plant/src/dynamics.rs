//! Newton–Euler equations of the quadrotor: forces, torques and the state derivative.
//!
//! Translational: `m v̇ = m g e3 + R(q)(−f e3) + m d` (NED, `d` a disturbance acceleration).
//! Rotational: `J ω̇ = −ω × Jω + τ` (the gyroscopic term), `q̇ = ½ q ⊗ (0, ω)`.
//! Rotors: `Ω̇ = (Ω_cmd − Ω)/T_m`, thrust `k_T Ω²`, torques per the "+" layout (rotor 1 forward,
//! 2 right, 3 aft, 4 left): `τx = d k_T(Ω4² − Ω2²)`, `τy = d k_T(Ω1² − Ω3²)`,
//! `τz = k_Q(Ω1² − Ω2² + Ω3² − Ω4²)`.

use crate::{Airframe, Vec3, Vec4};
use nalgebra::{Quaternion, UnitQuaternion};

/// Collective thrust (N) and body torque (N·m) of the rotors at `speeds` (rad/s).
#[inline]
pub fn rotor_wrench(airframe: &Airframe, speeds: &Vec4) -> (f64, Vec3) {
    let w = speeds.component_mul(speeds);
    let (kt, kq, d) = (airframe.thrust_coeff, airframe.drag_coeff, airframe.arm_length);
    let thrust = kt * (w.x + w.y + w.z + w.w);
    let torque = Vec3::new(d * kt * (w.w - w.y), d * kt * (w.x - w.z), kq * (w.x - w.y + w.z - w.w));
    (thrust, torque)
}

/// The state during integration: the quaternion is not yet renormalised, and the same shape
/// holds a derivative.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Raw {
    pub position: Vec3,
    pub velocity: Vec3,
    pub attitude: Quaternion<f64>,
    pub body_rates: Vec3,
    pub rotor_speeds: Vec4,
}

impl Raw {
    /// `self + h·rate`, field by field.
    #[inline]
    pub fn advanced(&self, rate: &Raw, h: f64) -> Raw {
        Raw {
            position: self.position + rate.position * h,
            velocity: self.velocity + rate.velocity * h,
            attitude: self.attitude + rate.attitude * h,
            body_rates: self.body_rates + rate.body_rates * h,
            rotor_speeds: self.rotor_speeds + rate.rotor_speeds * h,
        }
    }
}

/// Time derivative of the state for held rotor commands `command` (already within the rotor
/// limits) and disturbance acceleration `disturbance`.
#[inline]
pub(crate) fn derivative(airframe: &Airframe, s: &Raw, command: &Vec4, disturbance: &Vec3) -> Raw {
    let (thrust, torque) = rotor_wrench(airframe, &s.rotor_speeds);
    let rotation = UnitQuaternion::new_normalize(s.attitude);
    let thrust_world = rotation * Vec3::new(0.0, 0.0, -thrust / airframe.mass);
    let acceleration = Vec3::new(0.0, 0.0, airframe.gravity) + thrust_world + disturbance;
    let j = airframe.inertia;
    let w = s.body_rates;
    let angular_acceleration = (torque - w.cross(&j.component_mul(&w))).component_div(&j);
    let attitude_rate = s.attitude * Quaternion::from_parts(0.0, w) * 0.5;
    Raw {
        position: s.velocity,
        velocity: acceleration,
        attitude: attitude_rate,
        body_rates: angular_acceleration,
        rotor_speeds: (command - s.rotor_speeds) / airframe.motor_time_constant,
    }
}
