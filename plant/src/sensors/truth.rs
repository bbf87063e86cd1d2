//! What a perfect IMU strapped to the plant would read: the body rates and the specific force at
//! one instant of the true state. Kept apart from the noise model so the kinematics can be checked
//! on their own (hover reads −g on body z, free fall reads zero).
//!
//! The acceleration is the one the integrator itself uses: [`linear_acceleration`] evaluates the
//! same state derivative the RK4 steps evaluate (`dynamics::derivative`), at the state the caller
//! passes, rather than a second copy of the force equations or a finite difference of velocity
//! over the tick. A copy could drift from the model; a finite difference is the mean acceleration
//! over the previous tick, half a tick late and averaged, which is exactly what an IMU sample must
//! not be (each sample is the instantaneous value plus its errors).

use crate::{
    Airframe, PlantState, Vec3,
    dynamics::{Raw, derivative},
};
use nalgebra::UnitQuaternion;

/// The error-free inputs of an IMU, body frame (FRD).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuTruth {
    /// Angular velocity of the body relative to the world, in body axes (rad/s).
    pub angular_velocity: Vec3,
    /// Specific force `R^T (a − g)` (m/s²): what an accelerometer measures; `[0, 0, −g]` at rest.
    pub specific_force: Vec3,
}

impl ImuTruth {
    /// The IMU's truth at `state`, under the disturbance acceleration `disturbance` (m/s², NED)
    /// that holds over the tick starting at this state.
    pub fn from_plant(airframe: &Airframe, state: &PlantState, disturbance: &Vec3) -> Self {
        let acceleration = linear_acceleration(airframe, state, disturbance);
        Self {
            angular_velocity: state.body_rates,
            specific_force: specific_force(&state.attitude, &acceleration, airframe.gravity),
        }
    }
}

/// The plant's translational acceleration (m/s², NED) at `state`: gravity, rotor thrust at the
/// state's rotor speeds, and the disturbance, as the RK4 derivative computes it.
pub fn linear_acceleration(airframe: &Airframe, state: &PlantState, disturbance: &Vec3) -> Vec3 {
    let raw = Raw {
        position: state.position,
        velocity: state.velocity,
        attitude: *state.attitude.quaternion(),
        body_rates: state.body_rates,
        rotor_speeds: state.rotor_speeds,
    };
    // The rotor command only enters the rotor-speed derivative, not the acceleration.
    derivative(airframe, &raw, &state.rotor_speeds, disturbance).velocity
}

/// Specific force in the body frame: `f_b = R^T (a_world − g_world)`, `g_world = [0, 0, g]` (NED).
#[inline]
pub fn specific_force(attitude: &UnitQuaternion<f64>, acceleration: &Vec3, gravity: f64) -> Vec3 {
    attitude.inverse_transform_vector(&(acceleration - Vec3::new(0.0, 0.0, gravity)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Vec4;

    #[test]
    fn hover_reads_minus_g_on_body_z_and_no_rate() {
        let a = Airframe::default();
        let t = ImuTruth::from_plant(&a, &PlantState::hovering_at(Vec3::new(1.0, 2.0, -3.0), &a), &Vec3::zeros());
        assert!((t.specific_force - Vec3::new(0.0, 0.0, -a.gravity)).norm() < 1e-12, "{:?}", t.specific_force);
        assert_eq!(t.angular_velocity, Vec3::zeros());
    }

    #[test]
    fn free_fall_reads_zero_and_a_tilted_hover_thrust_reads_along_body_z() {
        let a = Airframe::default();
        let mut s = PlantState::hovering_at(Vec3::zeros(), &a);
        s.rotor_speeds = Vec4::zeros();
        assert!(ImuTruth::from_plant(&a, &s, &Vec3::zeros()).specific_force.norm() < 1e-12);
        // Tilted with hover thrust: the vehicle accelerates sideways and falls a little, but the
        // accelerometer only sees thrust, along body −z.
        let mut s = PlantState::hovering_at(Vec3::zeros(), &a);
        s.attitude = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0);
        let f = ImuTruth::from_plant(&a, &s, &Vec3::zeros()).specific_force;
        assert!((f - Vec3::new(0.0, 0.0, -a.gravity)).norm() < 1e-12, "{f:?}");
    }

    #[test]
    fn a_disturbance_is_a_real_force_and_shows_in_body_axes() {
        let a = Airframe::default();
        let mut s = PlantState::hovering_at(Vec3::zeros(), &a);
        s.attitude = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let f = ImuTruth::from_plant(&a, &s, &Vec3::new(0.5, 0.0, 0.0)).specific_force;
        // Yawed 90°: world north is body −y (body x points east).
        assert!((f - Vec3::new(0.0, -0.5, -a.gravity)).norm() < 1e-12, "{f:?}");
    }

    #[test]
    fn the_acceleration_is_the_one_the_integrator_uses() {
        let a = Airframe::default();
        let mut s = PlantState::hovering_at(Vec3::zeros(), &a);
        s.attitude = UnitQuaternion::from_euler_angles(0.1, 0.05, 0.0);
        let speeds = [600.0; 4];
        s.rotor_speeds = Vec4::from(speeds);
        let expected = linear_acceleration(&a, &s, &Vec3::zeros());
        // A tiny RK4 step from s: Δv/h → the derivative at s as h → 0.
        let h = 1e-7;
        let mut plant = crate::Quadrotor::new(a, s, h);
        plant.step(&speeds, &Vec3::zeros(), h);
        let fd = (plant.state().velocity - s.velocity) / h;
        assert!((fd - expected).norm() < 1e-5, "{fd:?} vs {expected:?}");
    }
}
