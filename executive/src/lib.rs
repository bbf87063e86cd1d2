//! The quadrotor executive: the configuration and its validated plan, the multi-process run
//! (its orchestration, its world over iceoryx2, its clocks, the diagnosis of late releases), the
//! in-process `sim` and the `reproduce` experiment set, the reports and the tools that read them,
//! and the command line that drives them. A user's own program is `prelude` and one line
//! (`executive::program!`); `flown_by` records in a run's folder which program and task set flew
//! it, so that the analyses fly it again with the same.
//!
//! Layers below, each a crate of its own: `scheduling` (table, dispatcher, timing: nothing of
//! plants), `realtime` (the OS's real-time layer), `flight` (the task set, the failsafe, the
//! in-process world), `controllers` and `plant` (pure laws and dynamics), `bus` (the contract
//! between processes). `cli` is on top.

pub mod baseline;
pub mod cli;
pub mod compare;
pub mod config;
pub mod doctor;
pub mod flight_record;
pub mod flown_by;
pub mod jitter;
pub mod parallel;
pub mod margin;
pub mod plan;
pub mod plots;
pub mod prelude;
pub mod plant_replay;
pub mod replay;
pub mod reproduce;
pub mod round_trip;
pub mod run;
pub mod run_folder;
pub mod sim;
pub mod telemetry_out;
