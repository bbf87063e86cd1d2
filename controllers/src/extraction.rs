//! From commanded acceleration to thrust and attitude: the outer loop's output stage.
//!
//! Inverts the translational model `ẍ = −(f/m)(cφ sθ cψ + sφ sψ)`, `ÿ = −(f/m)(cφ sθ sψ − sφ cψ)`,
//! `z̈ = g − (f/m) cφ cθ` for `f`, `φ`, `θ` at a given `ψ`. `θ` uses `atan2`, which stays right
//! when `U_z ≥ g` (the paper's `atan` does not); the `asin` argument is clipped
//! (docs/reproduction.md, reading 2). Tilt and thrust are then limited, so the setpoint is always
//! one the vehicle can fly.

use crate::Vec3;

/// The attitude task's input: collective thrust and Euler angle commands.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AttitudeSetpoint {
    /// Collective thrust `f_c` (N), along body −z.
    pub thrust: f64,
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
}

/// The nominal model and limits the extraction uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extraction {
    pub mass: f64,
    pub gravity: f64,
    /// Largest commanded |roll| and |pitch| (rad).
    pub max_tilt: f64,
    pub thrust_min: f64,
    pub thrust_max: f64,
}

impl Extraction {
    /// Thrust and attitude that produce acceleration `u` (NED, m/s²) at yaw `yaw`, limited.
    #[inline]
    pub fn extract(&self, u: &Vec3, yaw: f64) -> AttitudeSetpoint {
        let (s_psi, c_psi) = yaw.sin_cos();
        let lift = self.gravity - u.z;
        let thrust = self.mass * (u.x * u.x + u.y * u.y + lift * lift).sqrt();
        let (roll, pitch) = if thrust > 0.0 {
            let sin_roll = (-(self.mass / thrust) * (u.x * s_psi - u.y * c_psi)).clamp(-1.0, 1.0);
            (sin_roll.asin(), (-(u.x * c_psi + u.y * s_psi)).atan2(lift))
        } else {
            (0.0, 0.0)
        };
        AttitudeSetpoint {
            thrust: thrust.clamp(self.thrust_min, self.thrust_max),
            roll: roll.clamp(-self.max_tilt, self.max_tilt),
            pitch: pitch.clamp(-self.max_tilt, self.max_tilt),
            yaw,
        }
    }
}

/// The forward model the extraction inverts: the acceleration (NED) that thrust `f` at Euler
/// angles (`φ`, `θ`, `ψ`) gives a vehicle of mass `m` under gravity `g`.
pub fn commanded_acceleration(sp: &AttitudeSetpoint, mass: f64, gravity: f64) -> Vec3 {
    let (sf, cf) = sp.roll.sin_cos();
    let (st, ct) = sp.pitch.sin_cos();
    let (sp_, cp) = sp.yaw.sin_cos();
    let k = sp.thrust / mass;
    Vec3::new(-k * (cf * st * cp + sf * sp_), -k * (cf * st * sp_ - sf * cp), gravity - k * cf * ct)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn unlimited() -> Extraction {
        Extraction { mass: 1.5, gravity: 9.8, max_tilt: std::f64::consts::FRAC_PI_2, thrust_min: 0.0, thrust_max: f64::INFINITY }
    }

    #[test]
    fn hover_needs_weight_and_level_attitude() {
        let sp = unlimited().extract(&Vec3::zeros(), 0.3);
        assert!((sp.thrust - 1.5 * 9.8).abs() < 1e-12);
        assert_eq!((sp.roll, sp.pitch, sp.yaw), (0.0, 0.0, 0.3));
    }

    #[test]
    fn accelerating_north_pitches_the_nose_down() {
        let sp = unlimited().extract(&Vec3::new(1.0, 0.0, 0.0), 0.0);
        assert!(sp.pitch < 0.0);
        assert_eq!(sp.roll, 0.0);
    }

    #[test]
    fn atan2_keeps_the_right_branch_when_commanded_down_faster_than_gravity() {
        // U_z > g: the vehicle must be upside down; the paper's atan would give a small angle.
        let sp = unlimited().extract(&Vec3::new(1.0, 0.0, 12.0), 0.0);
        assert!(sp.pitch.abs() > std::f64::consts::FRAC_PI_2 - 1e-9);
    }

    #[test]
    fn limits_are_applied() {
        let lim = Extraction { max_tilt: 0.5, thrust_min: 2.0, thrust_max: 20.0, ..unlimited() };
        let sp = lim.extract(&Vec3::new(30.0, -30.0, -30.0), 0.0);
        assert_eq!(sp.thrust, 20.0);
        assert_eq!(sp.roll.abs(), 0.5);
        assert_eq!(sp.pitch.abs(), 0.5);
        let sp = lim.extract(&Vec3::new(0.0, 0.0, 9.8), 0.0);
        assert_eq!((sp.thrust, sp.roll, sp.pitch), (2.0, 0.0, 0.0));
    }

    proptest! {
        /// Extraction then the forward model gives back the commanded acceleration, at any yaw,
        /// while the command needs less than 90° of tilt.
        #[test]
        fn extraction_round_trips_through_the_forward_model(
            ux in -8.0f64..8.0, uy in -8.0f64..8.0, uz in -15.0f64..9.0, yaw in -3.2f64..3.2,
        ) {
            let ex = unlimited();
            let u = Vec3::new(ux, uy, uz);
            let sp = ex.extract(&u, yaw);
            let back = commanded_acceleration(&sp, ex.mass, ex.gravity);
            prop_assert!((back - u).norm() < 1e-9, "u={u:?} back={back:?}");
        }

        #[test]
        fn extracted_angles_are_always_finite_and_limited(
            ux in -1e3f64..1e3, uy in -1e3f64..1e3, uz in -1e3f64..1e3, yaw in -10.0f64..10.0,
        ) {
            let ex = Extraction { max_tilt: 0.6, thrust_min: 1.0, thrust_max: 30.0, ..unlimited() };
            let sp = ex.extract(&Vec3::new(ux, uy, uz), yaw);
            prop_assert!(sp.roll.abs() <= 0.6 && sp.pitch.abs() <= 0.6);
            prop_assert!((1.0..=30.0).contains(&sp.thrust));
        }
    }
}
