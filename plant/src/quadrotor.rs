//! The plant: fixed-step RK4 over the dynamics, with rotor commands held over each step (or
//! switching once within it, for an actuation delay).

use crate::{
    Airframe, PlantState, Vec3, Vec4,
    dynamics::{Raw, derivative},
};
use nalgebra::UnitQuaternion;

/// A simulated quadrotor: parameters, state and the internal integration step.
#[derive(Debug, Clone, PartialEq)]
pub struct Quadrotor {
    airframe: Airframe,
    state: PlantState,
    max_step: f64,
}

impl Quadrotor {
    /// A plant starting in `state`, integrating with steps no longer than `max_step` seconds.
    pub fn new(airframe: Airframe, state: PlantState, max_step: f64) -> Self {
        assert!(max_step > 0.0 && max_step.is_finite(), "integration step must be positive");
        Self { airframe, state, max_step }
    }

    pub fn state(&self) -> &PlantState {
        &self.state
    }

    pub fn airframe(&self) -> &Airframe {
        &self.airframe
    }

    /// Advances by `dt` seconds with rotor command `command` (rad/s, clamped to the rotor limits)
    /// and disturbance acceleration `disturbance` (m/s², NED), both held over `dt`. `dt` is split
    /// into the fewest equal RK4 steps no longer than the configured step.
    pub fn step(&mut self, command: &[f64; 4], disturbance: &Vec3, dt: f64) {
        let (lo, hi) = (self.airframe.rotor_speed_min, self.airframe.rotor_speed_max);
        let command = Vec4::from(command.map(|c| c.clamp(lo, hi)));
        let substeps = (dt / self.max_step - 1e-9).ceil().max(1.0) as u32;
        let h = dt / f64::from(substeps);
        for _ in 0..substeps {
            self.rk4(&command, disturbance, h);
        }
    }

    /// One tick of `dt` over which the command changes at `switch_s` into it: `before` until
    /// then, `after` for the rest (an actuation delay). `switch_s = 0` is exactly
    /// `step(after, disturbance, dt)`.
    pub fn step_switching(&mut self, before: &[f64; 4], after: &[f64; 4], disturbance: &Vec3, switch_s: f64, dt: f64) {
        if switch_s > 0.0 {
            self.step(before, disturbance, switch_s);
        }
        self.step(after, disturbance, dt - switch_s);
    }

    fn rk4(&mut self, command: &Vec4, disturbance: &Vec3, h: f64) {
        let a = &self.airframe;
        let s = &self.state;
        let y = Raw {
            position: s.position,
            velocity: s.velocity,
            attitude: *s.attitude.quaternion(),
            body_rates: s.body_rates,
            rotor_speeds: s.rotor_speeds,
        };
        let k1 = derivative(a, &y, command, disturbance);
        let k2 = derivative(a, &y.advanced(&k1, h / 2.0), command, disturbance);
        let k3 = derivative(a, &y.advanced(&k2, h / 2.0), command, disturbance);
        let k4 = derivative(a, &y.advanced(&k3, h), command, disturbance);
        let n = y
            .advanced(&k1, h / 6.0)
            .advanced(&k2, h / 3.0)
            .advanced(&k3, h / 3.0)
            .advanced(&k4, h / 6.0);
        self.state = PlantState {
            position: n.position,
            velocity: n.velocity,
            attitude: UnitQuaternion::new_normalize(n.attitude),
            body_rates: n.body_rates,
            rotor_speeds: n.rotor_speeds,
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotor_wrench;
    use proptest::prelude::*;

    const DT: f64 = 1e-3;

    fn run(plant: &mut Quadrotor, command: [f64; 4], seconds: f64) {
        for _ in 0..(seconds / DT).round() as u64 {
            plant.step(&command, &Vec3::zeros(), DT);
        }
    }

    #[test]
    fn a_switching_step_is_the_two_steps_and_without_a_delay_the_plain_one() {
        let a = Airframe::default();
        let start = PlantState::hovering_at(Vec3::zeros(), &a);
        let (before, after, wind) = ([500.0; 4], [600.0, 580.0, 600.0, 620.0], Vec3::new(0.1, -0.2, 0.05));
        let (mut split, mut by_hand, mut plain, mut no_delay) = (Quadrotor::new(a, start, DT), Quadrotor::new(a, start, DT), Quadrotor::new(a, start, DT), Quadrotor::new(a, start, DT));
        split.step_switching(&before, &after, &wind, 2e-4, DT);
        by_hand.step(&before, &wind, 2e-4);
        by_hand.step(&after, &wind, DT - 2e-4);
        assert_eq!(split.state(), by_hand.state());
        no_delay.step_switching(&before, &after, &wind, 0.0, DT);
        plain.step(&after, &wind, DT);
        assert_eq!(no_delay.state(), plain.state(), "bit for bit");
        assert_ne!(split.state(), plain.state());
    }

    #[test]
    fn hover_holds_still() {
        let a = Airframe::default();
        let mut sut = Quadrotor::new(a, PlantState::hovering_at(Vec3::new(1.0, 2.0, -3.0), &a), DT);
        run(&mut sut, [a.hover_rotor_speed(); 4], 10.0);
        let s = sut.state();
        assert!((s.position - Vec3::new(1.0, 2.0, -3.0)).norm() < 1e-9, "{:?}", s.position);
        assert!(s.velocity.norm() < 1e-9);
        assert!(s.body_rates.norm() < 1e-12);
        assert!(s.attitude.angle() < 1e-12);
    }

    #[test]
    fn free_fall_follows_half_g_t_squared() {
        let a = Airframe::default();
        let mut start = PlantState::hovering_at(Vec3::zeros(), &a);
        start.rotor_speeds = Vec4::zeros();
        let mut sut = Quadrotor::new(a, start, DT);
        run(&mut sut, [0.0; 4], 2.0);
        let s = sut.state();
        assert!((s.position.z - 0.5 * 9.8 * 4.0).abs() < 1e-9, "z = {}", s.position.z);
        assert!((s.velocity.z - 9.8 * 2.0).abs() < 1e-9);
        assert!(s.position.xy().norm() < 1e-12);
    }

    #[test]
    fn a_pure_yaw_torque_spins_up_at_tau_over_jz() {
        let a = Airframe::default();
        // Rotors 1 and 3 faster, 2 and 4 slower, with the same total thrust (= weight):
        // no roll or pitch torque, a yaw torque k_Q (w1 − w2 + w3 − w4).
        let h2 = a.hover_rotor_speed().powi(2);
        let delta = 0.1 * h2;
        let speeds = [(h2 + delta).sqrt(), (h2 - delta).sqrt(), (h2 + delta).sqrt(), (h2 - delta).sqrt()];
        let (thrust, tau) = rotor_wrench(&a, &Vec4::from(speeds));
        assert!((thrust - a.mass * a.gravity).abs() < 1e-9);
        assert!(tau.x.abs() < 1e-15 && tau.y.abs() < 1e-15);
        let mut start = PlantState::hovering_at(Vec3::zeros(), &a);
        start.rotor_speeds = Vec4::from(speeds);
        let mut sut = Quadrotor::new(a, start, DT);
        run(&mut sut, speeds, 1.0);
        let expected = tau.z / a.inertia.z;
        assert!((sut.state().body_rates.z - expected).abs() < 1e-9 * expected.abs());
        assert!(sut.state().body_rates.xy().norm() < 1e-12);
        assert!(sut.state().position.norm() < 1e-9, "thrust still equals weight while spinning");
    }

    #[test]
    fn motor_lag_reaches_63_percent_in_tm() {
        let a = Airframe::default();
        let hover = a.hover_rotor_speed();
        let mut sut = Quadrotor::new(a, PlantState::hovering_at(Vec3::zeros(), &a), DT);
        run(&mut sut, [hover + 100.0; 4], a.motor_time_constant);
        let reached = (sut.state().rotor_speeds.x - hover) / 100.0;
        assert!((reached - (1.0 - (-1.0f64).exp())).abs() < 1e-9, "reached {reached}");
    }

    #[test]
    fn commands_are_clamped_to_the_rotor_limits() {
        let a = Airframe::default();
        let mut sut = Quadrotor::new(a, PlantState::hovering_at(Vec3::zeros(), &a), DT);
        run(&mut sut, [1e6, -1e6, 1e6, -1e6], 3.0);
        let o = sut.state().rotor_speeds;
        assert!(o.x <= a.rotor_speed_max && o.x > 0.99 * a.rotor_speed_max);
        assert!(o.y >= a.rotor_speed_min && o.y < 0.01 * a.rotor_speed_max);
    }

    #[test]
    fn a_finer_internal_step_converges_to_the_same_answer() {
        let a = Airframe::default();
        let cmd = [600.0, 570.0, 560.0, 590.0];
        let mut coarse = Quadrotor::new(a, PlantState::hovering_at(Vec3::zeros(), &a), DT);
        let mut fine = Quadrotor::new(a, PlantState::hovering_at(Vec3::zeros(), &a), DT / 8.0);
        run(&mut coarse, cmd, 1.0);
        run(&mut fine, cmd, 1.0);
        let d = (coarse.state().position - fine.state().position).norm();
        assert!(d < 1e-7, "RK4 at 1 ms vs 125 µs differ by {d} m");
    }

    proptest! {
        /// Under arbitrary rotor commands the quaternion stays unit and the state finite.
        #[test]
        fn quaternion_stays_unit(cmd in proptest::array::uniform4(0.0f64..1000.0)) {
            let a = Airframe::default();
            let mut sut = Quadrotor::new(a, PlantState::hovering_at(Vec3::zeros(), &a), DT);
            for _ in 0..500 {
                sut.step(&cmd, &Vec3::new(0.3, -0.2, 0.1), DT);
                let q = sut.state().attitude;
                prop_assert!((q.coords.norm() - 1.0).abs() < 1e-12);
            }
            prop_assert!(sut.state().to_array().iter().all(|v| v.is_finite()));
        }
    }
}
