//! `[vehicle]` and `[plant]`: the airframe, and how the plant is stepped.

use super::checks::{invalid, non_negative, positive, positive_ms, vec3, whole_multiple};
use super::ConfigError;
use crate::config::{ActuationKind, Config};
use flight::plan::VehiclePlan;
use plant::Airframe;

/// The airframe of `[vehicle]`: the paper's Table 1 and the rotor limits.
pub fn airframe(c: &Config) -> Result<Airframe, ConfigError> {
    let v = &c.vehicle;
    let airframe = Airframe {
        mass: positive("vehicle.mass", v.mass)?,
        gravity: positive("vehicle.gravity", v.gravity)?,
        arm_length: positive("vehicle.arm_length", v.arm_length)?,
        thrust_coeff: positive("vehicle.thrust_coeff", v.thrust_coeff)?,
        drag_coeff: positive("vehicle.drag_coeff", v.drag_coeff)?,
        inertia: vec3("vehicle.inertia", v.inertia, positive)?,
        motor_time_constant: positive("vehicle.motor_time_constant", v.motor_time_constant)?,
        rotor_speed_min: non_negative("vehicle.rotor_speed_min", v.rotor_speed_min)?,
        rotor_speed_max: positive("vehicle.rotor_speed_max", v.rotor_speed_max)?,
    };
    if airframe.rotor_speed_max <= airframe.rotor_speed_min {
        return Err(invalid("vehicle.rotor_speed_max", v.rotor_speed_max, "must exceed vehicle.rotor_speed_min"));
    }
    let hover = airframe.hover_rotor_speed();
    if hover >= airframe.rotor_speed_max {
        return Err(invalid("vehicle.rotor_speed_max", v.rotor_speed_max, format!("must exceed the hover speed sqrt(m g / 4 k_T) = {hover:.1} rad/s")));
    }
    Ok(airframe)
}

/// The vehicle as flown on ticks of `tick_us`: its airframe, the integration step, the actuation
/// delay and the ESCs' timeout.
pub fn vehicle(c: &Config, tick_us: u32) -> Result<VehiclePlan, ConfigError> {
    let tick_s = f64::from(tick_us) * 1e-6;
    let airframe = airframe(c)?;
    let step = positive("plant.integration_step_s", c.plant.integration_step_s)?;
    if whole_multiple(tick_s, step).is_none() {
        return Err(invalid("plant.integration_step_s", step, format!("must divide the attitude period ({tick_s} s)")));
    }
    let actuation_delay_s = match c.plant.actuation {
        ActuationKind::Latest => 0.0,
        ActuationKind::Scheduled => {
            let d = c.plant.actuation_delay_us;
            if d == 0 || d >= tick_us {
                return Err(invalid(
                    "plant.actuation_delay_us",
                    d,
                    "must be positive and less than the attitude period with plant.actuation = \"scheduled\" (\"latest\" is the undelayed model)",
                ));
            }
            f64::from(d) * 1e-6
        }
    };
    let timeout_ms = positive_ms("failsafe.command_timeout_ms", c.failsafe.command_timeout_ms)?;
    Ok(VehiclePlan {
        airframe,
        integration_step_s: step,
        actuation_delay_s,
        command_timeout_ticks: (u64::from(timeout_ms) * 1000).div_ceil(u64::from(tick_us)),
    })
}
