//! Reference trajectories with their derivatives, as functions of time.
//!
//! The position laws need the reference's position, velocity and acceleration; having all three
//! in closed form keeps the feed-forward exact. The scenarios are defined in
//! docs/reproduction.md, reading 11.

use crate::Vec3;

/// A reference trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reference {
    /// A constant target position (NED) and yaw, from `t = 0`.
    Setpoint { target: Vec3, yaw: f64 },
    /// `x = r sin(ωt)`, `y = r cos(ωt)`, `z = −c·t` (NED: climbing at `c` m/s), yaw 0.
    Helix { radius: f64, angular_rate: f64, climb_rate: f64 },
}

/// The reference at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefSample {
    pub position: Vec3,
    pub velocity: Vec3,
    pub acceleration: Vec3,
    pub yaw: f64,
}

impl Reference {
    /// The name used in configuration files and reports.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Setpoint { .. } => "setpoint",
            Self::Helix { .. } => "helix",
        }
    }

    /// The reference at time `t` (s).
    #[inline]
    pub fn sample(&self, t: f64) -> RefSample {
        match *self {
            Self::Setpoint { target, yaw } => {
                RefSample { position: target, velocity: Vec3::zeros(), acceleration: Vec3::zeros(), yaw }
            }
            Self::Helix { radius: r, angular_rate: w, climb_rate: c } => {
                let (s, co) = (w * t).sin_cos();
                RefSample {
                    position: Vec3::new(r * s, r * co, -c * t),
                    velocity: Vec3::new(r * w * co, -r * w * s, -c),
                    acceleration: Vec3::new(-r * w * w * s, -r * w * w * co, 0.0),
                    yaw: 0.0,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn helix_starts_at_zero_two_zero_and_climbs() {
        let h = Reference::Helix { radius: 2.0, angular_rate: 0.5, climb_rate: 2.0 };
        let s = h.sample(0.0);
        assert_eq!(s.position, Vec3::new(0.0, 2.0, 0.0));
        assert!(h.sample(1.0).position.z < 0.0, "NED: up is negative z");
    }

    proptest! {
        /// Velocity and acceleration are the derivatives of position and velocity (central
        /// differences).
        #[test]
        fn helix_derivatives_match_finite_differences(t in 0.0f64..30.0) {
            let h = Reference::Helix { radius: 2.0, angular_rate: 0.5, climb_rate: 2.0 };
            let dt = 1e-5;
            let (a, b, c) = (h.sample(t - dt), h.sample(t), h.sample(t + dt));
            let vel = (c.position - a.position) / (2.0 * dt);
            let acc = (c.velocity - a.velocity) / (2.0 * dt);
            prop_assert!((vel - b.velocity).norm() < 1e-6);
            prop_assert!((acc - b.acceleration).norm() < 1e-6);
        }
    }
}
