//! The airframe as pure code: quadrotor rigid-body dynamics and the disturbance model.
//!
//! No clock, no I/O, no allocation: a [`Quadrotor`] advances when told, over the time it is told,
//! so the same code serves the in-process reference loop, the `plant` participant, open-loop
//! replays and tests. The plant is the truth the controllers are judged against: it integrates the
//! full rigid-body model (quaternion kinematics, gyroscopic term, rotor lag), not the controllers'
//! small-angle approximations.
//!
//! Conventions: world NED, body FRD, attitude a Hamilton unit quaternion body→world, SI units.

pub mod airframe;
pub mod disturbance;
pub mod dynamics;
pub mod engine;
pub mod esc;
pub mod quadrotor;
pub mod sensors;
pub mod state;

pub use airframe::Airframe;
pub use disturbance::{DisturbanceHold, DisturbanceModel, Xoshiro256StarStar};
pub use dynamics::rotor_wrench;
pub use engine::{PlantEngine, PlantTiming, SensorSettings};
pub use esc::Esc;
pub use quadrotor::Quadrotor;
pub use sensors::{Imu, ImuParams, PositionSensor, PositionSensorParams, SensorSuite};
pub use state::PlantState;

/// Three-vector of `f64`.
pub type Vec3 = nalgebra::Vector3<f64>;
/// Four-vector of `f64` (rotor speeds).
pub type Vec4 = nalgebra::Vector4<f64>;
