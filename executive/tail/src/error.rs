//! Why an analysis produced no report. Every figure needs a fitted tail, so an input that cannot
//! give one stops the analysis here, naming what it had, instead of returning a guess.

/// The error of [`analyse`](crate::analyse).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TailError {
    /// A value is NaN or infinite.
    #[error("value {index} is {value}: every latency must be finite")]
    NonFinite { index: usize, value: f64 },
    /// Fewer values than a tail fit could ever use.
    #[error("{count} samples: at least {needed} are needed")]
    TooFewSamples { count: u64, needed: u64 },
    /// Too few values above the threshold to fit a tail.
    #[error("{count} exceedances of the {threshold_us} µs threshold: at least {needed} are needed to fit a tail")]
    TooFewExceedances { count: u64, needed: u64, threshold_us: f64 },
    /// The exceedances take fewer than two distinct values: no tail shape can be fitted.
    #[error("the {count} exceedances take {distinct} distinct value(s): no tail shape can be fitted")]
    Degenerate { count: u64, distinct: usize },
    /// The confidence level is not in (0, 1).
    #[error("confidence {value} is not in (0, 1)")]
    Confidence { value: f64 },
    /// The release rate is not a positive finite number.
    #[error("releases per hour {value} is not a positive number")]
    ReleaseRate { value: f64 },
    /// The deadline or an extra bound is not a positive finite number of µs.
    #[error("bound {value} µs is not a positive number")]
    Bound { value: f64 },
    /// A threshold quantile is not in (0, 1), or the lowest allowed one lies above it.
    #[error("threshold quantile {value} is not in (0, 1) or lies above the threshold quantile")]
    ThresholdQuantile { value: f64 },
    /// A pWCET probability is not in (0, 1).
    #[error("pWCET probability {value} is not in (0, 1)")]
    QuantileLevel { value: f64 },
}
