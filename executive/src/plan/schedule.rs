//! `[schedule]`: the minor frame (the attitude period, the plant's tick), the position task's
//! period as a whole number of it, and both tasks' deadlines.

use super::checks::invalid;
use super::ConfigError;
use crate::config::Config;
use flight::plan::{Period, Release};

/// The built-in tasks' releases on minor frames of `tick_us`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BuiltInReleases {
    pub tick_us: u32,
    pub position: Release,
    pub attitude: Release,
}

/// Worst-case execution times for the utilisation check: generous multiples of what the
/// benchmarks measure (about 0.1 µs for each step).
const BUDGET_US: u32 = 50;

pub fn releases(c: &Config) -> Result<BuiltInReleases, ConfigError> {
    let s = &c.schedule;
    if s.attitude_period_us == 0 {
        return Err(invalid("schedule.attitude_period_us", 0, "must be a positive number of microseconds"));
    }
    if s.position_period_us == 0 || s.position_period_us % s.attitude_period_us != 0 {
        return Err(invalid(
            "schedule.position_period_us",
            s.position_period_us,
            format!("must be a whole multiple of schedule.attitude_period_us ({})", s.attitude_period_us),
        ));
    }
    let deadline = |key: &str, v: u32, period: u32| {
        if v == 0 || v > period { Err(invalid(key, v, format!("must be positive and at most the task's period ({period} µs)"))) } else { Ok(v) }
    };
    Ok(BuiltInReleases {
        tick_us: s.attitude_period_us,
        position: Release {
            period: Period::Us(s.position_period_us),
            deadline_us: deadline("schedule.position_deadline_us", s.position_deadline_us, s.position_period_us)?,
            order: flight::plan::POSITION.order(),
            budget_us: BUDGET_US,
        },
        attitude: Release { period: Period::Frames(1), deadline_us: deadline("schedule.attitude_deadline_us", s.attitude_deadline_us, s.attitude_period_us)?, order: flight::plan::ATTITUDE.order(), budget_us: BUDGET_US },
    })
}
