//! `[failsafe]`: what trips the failsafe and how it acts, in attitude cycles; and the
//! participants' own guards.

use super::checks::{invalid, positive, positive_ms};
use super::ConfigError;
use crate::config::Config;
use flight::failsafe::FailsafeLimits;

/// The guards of a run beside the failsafe.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Guards {
    /// A participant that hears nothing from the executive for this long leaves the run (ms).
    pub executive_silence_ms: u32,
    /// Real time: a disturbance generator that publishes nothing for this many hold periods is
    /// lost.
    pub disturbance_silence_periods: u32,
}

/// The failsafe's limits on ticks of `tick_us`, and the run's guards.
pub fn failsafe(c: &Config, tick_us: u32) -> Result<(FailsafeLimits, Guards), ConfigError> {
    let f = &c.failsafe;
    let tilt = positive("failsafe.max_tilt_deg", f.max_tilt_deg)?;
    if tilt > 180.0 {
        return Err(invalid("failsafe.max_tilt_deg", tilt, "must be at most 180"));
    }
    let cycles_of_ms = |ms: u32| (u64::from(ms) * 1000).div_ceil(u64::from(tick_us));
    positive_ms("failsafe.descent_ms", f.descent_ms)?;
    let executive_silence_ms = positive_ms("failsafe.executive_silence_ms", f.executive_silence_ms)?;
    positive_ms("failsafe.command_timeout_ms", f.command_timeout_ms)?;
    if f.miss_trip > 0 && f.miss_up == 0 {
        return Err(invalid("failsafe.miss_up", 0, "must be positive when failsafe.miss_trip is (0 turns the counter off)"));
    }
    let limits = FailsafeLimits {
        enabled: f.enabled,
        stale_cycles: u64::from(f.stale_state_periods),
        min_cos_tilt: tilt.to_radians().cos(),
        miss_up: f.miss_up,
        miss_down: f.miss_down,
        miss_trip: f.miss_trip,
        hold_cycles: cycles_of_ms(f.hold_ms),
        descent_cycles: cycles_of_ms(f.descent_ms),
    };
    Ok((limits, Guards { executive_silence_ms, disturbance_silence_periods: f.disturbance_silence_periods }))
}
