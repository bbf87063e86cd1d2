//! Physical parameters of the vehicle. The defaults are the paper's Table 1.

use crate::Vec3;

/// Rigid-body and rotor parameters. Every value, `g` included, is configurable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Airframe {
    /// Mass `m` (kg).
    pub mass: f64,
    /// Gravity `g` (m/s²), along +z (NED).
    pub gravity: f64,
    /// Arm length `d`, centre to rotor (m).
    pub arm_length: f64,
    /// Thrust coefficient `k_T` (N/(rad/s)²).
    pub thrust_coeff: f64,
    /// Drag (yaw torque) coefficient `k_Q` (N·m/(rad/s)²).
    pub drag_coeff: f64,
    /// Principal inertias `J_x, J_y, J_z` (kg·m²).
    pub inertia: Vec3,
    /// First-order rotor lag `T_m` (s).
    pub motor_time_constant: f64,
    /// Lowest rotor speed a command can ask for (rad/s).
    pub rotor_speed_min: f64,
    /// Highest rotor speed (rad/s).
    pub rotor_speed_max: f64,
}

impl Default for Airframe {
    /// Table 1. The paper gives no rotor limits: 0 to 1000 rad/s is chosen here, a thrust-to-weight
    /// ratio of 3.0 (hover is ≈ 577 rad/s).
    fn default() -> Self {
        Self {
            mass: 1.5,
            gravity: 9.8,
            arm_length: 0.225,
            thrust_coeff: 1.105e-5,
            drag_coeff: 1.489e-7,
            inertia: Vec3::new(1.707e-2, 1.707e-2, 3.175e-2),
            motor_time_constant: 0.1,
            rotor_speed_min: 0.0,
            rotor_speed_max: 1000.0,
        }
    }
}

impl Airframe {
    /// The rotor speed at which four rotors carry the weight: `sqrt(m g / 4 k_T)`.
    pub fn hover_rotor_speed(&self) -> f64 {
        (self.mass * self.gravity / (4.0 * self.thrust_coeff)).sqrt()
    }

    /// Total thrust with every rotor at its maximum speed (N).
    pub fn max_thrust(&self) -> f64 {
        4.0 * self.thrust_coeff * self.rotor_speed_max * self.rotor_speed_max
    }
}
