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
//! * [`time`]: CLOCK_MONOTONIC stamps and absolute-deadline sleeps, shared by every process.
//! * [`wait`]: bounded polling for lockstep hand-offs.
//! * [`diag`]: diagnostic lines written whole, so processes sharing a stderr never interleave.
//! * [`lifecycle`]: signals, the parent-death signal and the executive watch that end every
//!   process with its run.
//! * [`rt`]: real-time set-up (pinning, SCHED_FIFO, mlockall, timer slack, cpu_dma_latency),
//!   each step reported as granted or refused.
//!
//! This crate knows iceoryx2 and nothing of control or dynamics.

pub mod diag;
pub mod lifecycle;
pub mod msg;
pub mod participant;
pub mod port;
pub mod rt;
pub mod time;
pub mod topic;
pub mod wait;

pub use port::{Bus, BusError, RunId};
pub use topic::Topic;

/// The node role of a run's telemetry bridge (`<run>/telemetry`): the executive waits for it
/// to pass the `stopped` event on before the event's publisher goes.
pub const TELEMETRY_ROLE: &str = "telemetry";
