//! `[scenario]` and `[disturbance]`: what is flown, for how long, how it is judged, and the wind.

use super::checks::{finite, invalid, non_negative, positive, vec3, whole_multiple};
use super::ConfigError;
use crate::config::{Config, ScenarioKind};
use controllers::Reference;
use flight::plan::{DisturbancePlan, ScenarioPlan};
use plant::DisturbanceHold;

/// The scenario as flown on ticks of `tick_s`, and its number of ticks.
pub fn scenario(c: &Config, tick_s: f64) -> Result<(ScenarioPlan, u64), ConfigError> {
    let sc = &c.scenario;
    let duration = positive("scenario.duration_s", sc.duration_s)?;
    if duration > 86_400.0 {
        return Err(invalid("scenario.duration_s", duration, "must be at most one day (86400 s)"));
    }
    let ticks = (duration / tick_s).round() as u64;
    if ticks == 0 {
        return Err(invalid("scenario.duration_s", duration, "must be at least one attitude period"));
    }
    let settling_band = positive("scenario.settling_band", sc.settling_band)?;
    let steady_from_s = non_negative("scenario.steady_from_s", sc.steady_from_s)?;
    let (reference, start) = match sc.kind {
        ScenarioKind::Setpoint => {
            let target = vec3("scenario.setpoint.target", sc.setpoint.target, finite)?;
            let start = vec3("scenario.setpoint.start", sc.setpoint.start, finite)?;
            if target == start {
                return Err(invalid("scenario.setpoint.target", format!("{target:?}"), "must differ from the start"));
            }
            let yaw = finite("scenario.setpoint.yaw_deg", sc.setpoint.yaw_deg)?.to_radians();
            (Reference::Setpoint { target, yaw }, start)
        }
        ScenarioKind::Helix => {
            let h = &sc.helix;
            let reference = Reference::Helix {
                radius: non_negative("scenario.helix.radius", h.radius)?,
                angular_rate: finite("scenario.helix.angular_rate", h.angular_rate)?,
                climb_rate: finite("scenario.helix.climb_rate", h.climb_rate)?,
            };
            (reference, reference.sample(0.0).position)
        }
    };
    Ok((ScenarioPlan { reference, start, steady_from_s, settling_band }, ticks))
}

/// The disturbance as flown on ticks of `tick_s`.
pub fn disturbance(c: &Config, tick_s: f64) -> Result<DisturbancePlan, ConfigError> {
    let d = &c.disturbance;
    let amplitude = non_negative("disturbance.amplitude", d.amplitude)?;
    let hold = positive("disturbance.hold_s", d.hold_s)?;
    let hold_ticks = whole_multiple(hold, tick_s)
        .filter(|&n| u32::try_from(n).is_ok())
        .ok_or_else(|| invalid("disturbance.hold_s", hold, format!("must be a whole multiple of the attitude period ({tick_s} s)")))?;
    Ok(DisturbancePlan { enabled: d.enabled, amplitude, seed: d.seed, hold: DisturbanceHold::new(hold_ticks) })
}
