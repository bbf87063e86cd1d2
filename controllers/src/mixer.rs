//! The mixer: inverts the "+" layout's thrust and torque map into rotor speed commands.
//!
//! Rotor 1 is forward, 2 right, 3 aft, 4 left (body FRD). With `w_i = Ω_i²`:
//! `f = k_T Σ w_i`, `τx = d k_T (w4 − w2)`, `τy = d k_T (w1 − w3)`,
//! `τz = k_Q (w1 − w2 + w3 − w4)` (docs/reproduction.md, reading 10). The solution is clamped
//! to the rotor speed limits; the output says whether any rotor saturated, so the attitude
//! integrators can stop winding up.

use crate::Vec3;

/// The nominal rotor model and limits the mixer inverts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mixer {
    pub arm_length: f64,
    pub thrust_coeff: f64,
    pub drag_coeff: f64,
    pub rotor_speed_min: f64,
    pub rotor_speed_max: f64,
}

/// Rotor speed commands (rad/s, rotors 1–4) and whether any was clamped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MixerOutput {
    pub rotor_speeds: [f64; 4],
    pub saturated: bool,
}

impl Mixer {
    /// Rotor speeds for collective thrust `thrust` (N) and body torque `torque` (N·m).
    #[inline]
    pub fn mix(&self, thrust: f64, torque: &Vec3) -> MixerOutput {
        let collective = thrust / self.thrust_coeff;
        let roll = torque.x / (self.arm_length * self.thrust_coeff);
        let pitch = torque.y / (self.arm_length * self.thrust_coeff);
        let yaw = torque.z / self.drag_coeff;
        let squared = [
            (collective + yaw) / 4.0 + pitch / 2.0,
            (collective - yaw) / 4.0 - roll / 2.0,
            (collective + yaw) / 4.0 - pitch / 2.0,
            (collective - yaw) / 4.0 + roll / 2.0,
        ];
        let (lo, hi) = (self.rotor_speed_min * self.rotor_speed_min, self.rotor_speed_max * self.rotor_speed_max);
        let mut saturated = false;
        let rotor_speeds = squared.map(|w| {
            saturated |= !(lo..=hi).contains(&w);
            w.clamp(lo, hi).sqrt()
        });
        MixerOutput { rotor_speeds, saturated }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn table1() -> Mixer {
        Mixer { arm_length: 0.225, thrust_coeff: 1.105e-5, drag_coeff: 1.489e-7, rotor_speed_min: 0.0, rotor_speed_max: 1000.0 }
    }

    /// The forward map, written from the torque equations independently of `mix`.
    fn wrench(m: &Mixer, o: &[f64; 4]) -> (f64, Vec3) {
        let w = o.map(|x| x * x);
        let f = m.thrust_coeff * w.iter().sum::<f64>();
        let tau = Vec3::new(
            m.arm_length * m.thrust_coeff * (-w[1] + w[3]),
            m.arm_length * m.thrust_coeff * (w[0] - w[2]),
            m.drag_coeff * (w[0] - w[1] + w[2] - w[3]),
        );
        (f, tau)
    }

    #[test]
    fn hover_thrust_gives_four_equal_rotors() {
        let m = table1();
        let out = m.mix(1.5 * 9.8, &Vec3::zeros());
        let hover = (1.5 * 9.8 / (4.0 * 1.105e-5f64)).sqrt();
        for o in out.rotor_speeds {
            assert!((o - hover).abs() < 1e-9);
        }
        assert!(!out.saturated);
        assert!((hover - 576.70).abs() < 0.01, "docs/reproduction.md: hover ≈ 577 rad/s");
    }

    #[test]
    fn impossible_commands_saturate_and_say_so() {
        let m = table1();
        let out = m.mix(100.0, &Vec3::zeros());
        assert!(out.saturated);
        assert_eq!(out.rotor_speeds, [1000.0; 4]);
        let out = m.mix(14.7, &Vec3::new(0.0, 0.0, 1.0));
        assert!(out.saturated);
        assert_eq!(out.rotor_speeds[1], 0.0);
    }

    proptest! {
        #[test]
        fn mix_round_trips_through_the_forward_map_inside_the_limits(
            f in 5.0f64..30.0, tx in -0.3f64..0.3, ty in -0.3f64..0.3, tz in -0.03f64..0.03,
        ) {
            let m = table1();
            let tau = Vec3::new(tx, ty, tz);
            let out = m.mix(f, &tau);
            prop_assume!(!out.saturated);
            let (f2, tau2) = wrench(&m, &out.rotor_speeds);
            prop_assert!((f2 - f).abs() < 1e-9 * f);
            prop_assert!((tau2 - tau).norm() < 1e-9);
        }

        #[test]
        fn outputs_always_lie_within_the_limits(f in -100.0f64..100.0, tx in -5.0f64..5.0, ty in -5.0f64..5.0, tz in -5.0f64..5.0) {
            let m = Mixer { rotor_speed_min: 100.0, ..table1() };
            for o in m.mix(f, &Vec3::new(tx, ty, tz)).rotor_speeds {
                prop_assert!((100.0..=1000.0).contains(&o));
            }
        }
    }
}
