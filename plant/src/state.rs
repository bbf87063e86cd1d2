//! The plant's state and its flat, documented layout.

use crate::{Airframe, Vec3, Vec4};
use nalgebra::UnitQuaternion;

/// The 17 states of the plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantState {
    /// Position (m, NED).
    pub position: Vec3,
    /// Velocity (m/s, NED).
    pub velocity: Vec3,
    /// Attitude, body (FRD) → world (NED).
    pub attitude: UnitQuaternion<f64>,
    /// Body rates `p, q, r` (rad/s, FRD).
    pub body_rates: Vec3,
    /// Rotor speeds `Ω1..Ω4` (rad/s).
    pub rotor_speeds: Vec4,
}

impl PlantState {
    /// Number of values in [`PlantState::to_array`].
    pub const LEN: usize = 17;

    /// Column names of [`PlantState::to_array`], as CSV files and digests use them.
    pub const FIELDS: [&'static str; Self::LEN] =
        ["x", "y", "z", "vx", "vy", "vz", "qx", "qy", "qz", "qw", "p", "q", "r", "Om1", "Om2", "Om3", "Om4"];

    /// At rest at `position`, level, yaw 0, every rotor at hover speed.
    pub fn hovering_at(position: Vec3, airframe: &Airframe) -> Self {
        Self {
            position,
            velocity: Vec3::zeros(),
            attitude: UnitQuaternion::identity(),
            body_rates: Vec3::zeros(),
            rotor_speeds: Vec4::repeat(airframe.hover_rotor_speed()),
        }
    }

    /// The state as `x, y, z, vx, vy, vz, qx, qy, qz, qw, p, q, r, Ω1..Ω4` (scalar last).
    pub fn to_array(&self) -> [f64; Self::LEN] {
        let (p, v, q, w, o) = (self.position, self.velocity, self.attitude.coords, self.body_rates, self.rotor_speeds);
        [p.x, p.y, p.z, v.x, v.y, v.z, q.x, q.y, q.z, q.w, w.x, w.y, w.z, o.x, o.y, o.z, o.w]
    }
}
