//! Why a sensor configuration was refused. Sensors are built once, before the first tick, from
//! parameters checked here, so sampling itself never fails.

use std::fmt;

/// A sensor configuration that cannot be sampled as stated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SensorConfigError {
    /// The tick `dt` (s) is not positive and finite.
    InvalidTick(f64),
    /// A parameter is negative, not finite, or (for a range) not positive.
    InvalidParameter { name: &'static str, value: f64 },
    /// The position sensor's period `1/rate_hz` is not a whole number of ticks of `dt`.
    RateNotWholeTicks { rate_hz: f64, dt: f64 },
    /// The latency (s) is not a whole number of ticks of `dt`.
    LatencyNotWholeTicks { latency_s: f64, dt: f64 },
    /// More samples would be in flight at once than the fixed latency queue holds.
    LatencyTooLong { latency_ticks: u64, period_ticks: u64, max_in_flight: usize },
}

impl fmt::Display for SensorConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::InvalidTick(dt) => write!(f, "the sensor tick must be positive and finite, got {dt} s"),
            Self::InvalidParameter { name, value } => write!(f, "sensor parameter {name} = {value} is out of range"),
            Self::RateNotWholeTicks { rate_hz, dt } => {
                write!(f, "a {rate_hz} Hz sensor does not sample on whole ticks of {dt} s")
            }
            Self::LatencyNotWholeTicks { latency_s, dt } => {
                write!(f, "a latency of {latency_s} s is not a whole number of {dt} s ticks")
            }
            Self::LatencyTooLong { latency_ticks, period_ticks, max_in_flight } => write!(
                f,
                "a latency of {latency_ticks} ticks at one sample every {period_ticks} ticks keeps more than \
                 {max_in_flight} samples in flight"
            ),
        }
    }
}

impl std::error::Error for SensorConfigError {}

/// `value` as a whole number of ticks of `dt`, if it is one to within 1e-6 of a tick.
pub(crate) fn whole_ticks(value: f64, dt: f64) -> Option<u64> {
    let ticks = value / dt;
    let rounded = ticks.round();
    ((ticks - rounded).abs() <= 1e-6 && (0.0..1e15).contains(&rounded)).then_some(rounded as u64)
}

/// `Ok` if `value` is finite and at least zero.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<(), SensorConfigError> {
    if value.is_finite() && value >= 0.0 { Ok(()) } else { Err(SensorConfigError::InvalidParameter { name, value }) }
}
