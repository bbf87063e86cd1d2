//! State estimation: what the controllers fly on when they are not given the truth.
//!
//! * [`attitude`]: a Mahony explicit complementary filter at the IMU's rate — attitude and
//!   gyro bias from the gyroscope and the accelerometer, heading from an external source.
//! * [`position`]: position, velocity and accelerometer bias from the IMU rotated into the world,
//!   corrected by late, noisy position fixes at their own rate, each fused at the tick it was
//!   sampled on.
//! * [`kalman`]: the one-axis Kalman filter the position estimator runs three of.
//!
//! Pure like the rest of the crate: `step(&mut self, input, dt) -> output`, no clock (samples
//! carry the tick they were taken on), no I/O, no allocation (the position estimator's history is
//! a fixed-size array). Conventions: world NED, body FRD, attitude a Hamilton unit quaternion
//! body→world, SI units.

pub mod attitude;
pub mod kalman;
pub mod position;

pub use attitude::{AttitudeEstimate, AttitudeEstimator, AttitudeEstimatorParams, AttitudeInput};
pub use position::{FixOutcome, HISTORY, PositionEstimate, PositionEstimator, PositionEstimatorParams, PositionFix, PositionInput};
