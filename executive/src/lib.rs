//! The quadrotor executive: configuration and its validated plan, the in-process lockstep
//! flight loop that is the reference answer, the sinks that measure a run, the `reproduce`
//! experiment set, plots, open-loop plant replay, and the command line that drives them.
//! Layers, lowest first: `scheduling` (table, dispatcher, timing, cycle allocator: nothing of
//! plants); the flight core (`plan`, `flight`, `failsafe`, `sinks`, `sim`); `run` (the
//! multi-process run: its clocks, tasks, participants); `cli` on top.

pub mod baseline;
pub mod cli;
pub mod compare;
pub mod config;
pub mod doctor;
pub mod failsafe;
pub mod flight;
pub mod jitter;
pub mod plan;
pub mod plots;
pub mod replay;
pub mod reproduce;
pub mod run;
pub mod scheduling;
pub mod sim;
pub mod sinks;
pub mod telemetry_out;
