//! The contract between the processes of a run: the executive, the plant and the disturbance
//! generator.
//!
//! * [`msg`]: the `#[repr(C)]` payloads that cross process boundaries through iceoryx2's zero-copy
//!   shared memory. Every sample carries the cycle id (and time stamps) of the state it derives
//!   from, so latencies across processes are measured, not guessed.
//! * [`topic`]: service names, all under a per-run prefix, so two runs (or two tests) never see
//!   each other's samples.
//! * [`participant`]: joining a run (spec, real-time settings, announcement).
//! * [`port`]: opening the node and the ports with the project's quality of service, and cleaning
//!   up after participants that died.
//! * [`wait`]: bounded polling for lockstep hand-offs.
//! * [`probe`]: the raw round trip between two processes, measured beside a run.
//! * [`watch`]: a participant started by hand watches the executive's heartbeat and leaves when
//!   it stops.
//!
//! This crate knows iceoryx2 and nothing of control or dynamics; the operating system's side of a
//! run (real-time set-up, clocks, signals) is the `realtime` crate's.

pub mod msg;
pub mod participant;
pub mod port;
pub mod probe;
pub mod topic;
pub mod wait;
pub mod watch;

pub use port::{Bus, BusError, RunId};
pub use topic::Topic;

/// The node role of a run's telemetry bridge (`<run>/telemetry`): the executive waits for it
/// to pass the `stopped` event on before the event's publisher goes.
pub const TELEMETRY_ROLE: &str = "telemetry";
