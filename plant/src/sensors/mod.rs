//! What a vehicle would know: seeded, deterministic models of its sensors, sampled from the
//! plant's true state. The controllers judged against the plant can then fly on measurements —
//! noisy, biased, late — instead of on the truth.
//!
//! * [`truth`]: the error-free IMU inputs (body rates, specific force) at a plant state.
//! * [`imu`]: gyroscope and accelerometer errors — turn-on bias, bias random walk, white noise,
//!   saturation, quantisation — on every plant tick.
//! * [`position`]: a motion-capture or GNSS-like position sensor at its own rate, with latency.
//! * [`delay`]: the fixed-size latency queue it uses.
//! * [`noise`]: the Gaussian draw and the per-sensor random streams.
//! * [`presets`]: named parameter sets with their sources (`px4-iris`, `icm-42688-p`, `mocap`, `gnss`).
//! * [`allan`]: Allan deviation and the fits that read the noise parameters back.
//! * [`suite`]: IMU and position sensor together, one seed, one call per tick.
//!
//! Like the rest of the crate: no clock, no I/O, and no allocation once a sensor is built (every
//! buffer is a fixed-size array inside the sensor; [`allan`] reads a slice the caller owns).
//! Conventions: world NED, body FRD, SI units; a sample is stamped with the tick it was taken on.

pub mod allan;
pub mod delay;
pub mod error;
pub mod imu;
pub mod noise;
pub mod position;
pub mod presets;
pub mod suite;
pub mod truth;

pub use error::SensorConfigError;
pub use imu::{Imu, ImuParams, ImuSample, TriadParams};
pub use noise::{Gaussian, Stream};
pub use position::{MAX_IN_FLIGHT, PositionSample, PositionSensor, PositionSensorParams};
pub use presets::{IMU_PRESETS, POSITION_PRESETS, imu_preset, position_preset};
pub use suite::{SensorReadings, SensorSuite};
pub use truth::{ImuTruth, linear_acceleration, specific_force};
