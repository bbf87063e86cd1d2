//! The quadrotor executive: configuration and its validated plan, the in-process lockstep
//! flight loop that is the reference answer, the sinks that measure a run, the `reproduce`
//! experiment set, plots, open-loop plant replay, and the command line that drives them.

pub mod cli;
pub mod config;
pub mod dispatch;
pub mod flight;
pub mod plan;
pub mod plots;
pub mod replay;
pub mod reproduce;
pub mod schedule;
pub mod sim;
pub mod sinks;
pub mod timing;
