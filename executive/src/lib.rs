//! The quadrotor executive: configuration and its validated plan, the in-process lockstep
//! flight loop that is the reference answer, the sinks that measure a run, the `reproduce`
//! experiment set, plots, open-loop plant replay, and the command line that drives them.

pub mod baseline;
pub mod cli;
pub mod config;
pub mod cycle_alloc;
pub mod dispatch;
pub mod failsafe;
pub mod flight;
pub mod jitter;
pub mod plan;
pub mod plots;
pub mod replay;
pub mod reproduce;
pub mod run;
pub mod schedule;
pub mod sim;
pub mod sinks;
pub mod telemetry_out;
pub mod timing;
