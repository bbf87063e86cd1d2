//! Pure control laws for the quadrotor executive.
//!
//! Everything here is arithmetic on values passed in: no I/O, no clock, no allocation, no
//! configuration parsing. The executive owns time and wiring; this crate owns the equations, so
//! the same code runs in the in-process reference loop, in the multi-process executive, in tests
//! and in benchmarks.
//!
//! Conventions: world frame NED (z down), body frame FRD, Z-Y-X Euler angles (roll φ, pitch θ,
//! yaw ψ), SI units, angles in radians, rotor speeds in rad/s.

pub mod attitude;
pub mod boundary;
pub mod estimator;
pub mod extraction;
pub mod metrics;
pub mod mixer;
pub mod position;
pub mod reference;
pub mod sig;

pub use attitude::{AttitudeController, AxisGains, Derivative, euler_zyx};
pub use boundary::BoundaryFunction;
pub use estimator::{AttitudeEstimator, PositionEstimator};
pub use extraction::{AttitudeSetpoint, Extraction, commanded_acceleration};
pub use metrics::{AxisError, ErrorStats, SettlingTracker};
pub use mixer::{Mixer, MixerOutput};
pub use position::{NtsmcAxis, PositionController, PositionLaw, PositionOutput, SmcAxis};
pub use reference::{RefSample, Reference};
pub use sig::{sgn, sig};

/// Three-vector of `f64`, the type every law here works in.
pub type Vec3 = nalgebra::Vector3<f64>;
