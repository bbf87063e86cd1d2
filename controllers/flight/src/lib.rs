//! The flight domain, over the scheduling core: what a quadrotor's flight computer runs, and the
//! in-process world that flies it in virtual time.
//!
//! * [`plan`]: the typed plan of a flight (vehicle, tick, scenario, laws, disturbance, the
//!   built-in tasks' releases, the failsafe's limits).
//! * [`tasks`]: the task set: one list of [`tasks::Task`]s, the built-in ones (position,
//!   attitude, the estimators) and a user's ([`tasks::Customisation`]), validated into one
//!   schedule; what the built-in tasks share (the failsafe's guard, the counters) is theirs alone.
//! * [`signals`]: the signals tasks share, as types: what a user's task declares it reads and
//!   writes is all its context gives it.
//! * [`cores`]: the control cores the tasks delegate to, and the traits a user's position law,
//!   attitude law or mixer implements.
//! * [`estimation`]: the estimator tasks' work, what the controllers fly on instead of the truth.
//! * [`failsafe`]: between the attitude core and the rotors.
//! * [`monitor`], [`sample`], [`sinks`], [`stats`]: what a flight records and counts.
//! * [`io`]: the world as the tasks see it ([`io::FlightIo`]); [`sim`]: that world in memory;
//!   [`fly`]: the cycle every mode runs.
//! * [`faults`]: faults on the tasks' data, at exact cycles.
//! * [`script`]: a multi-process run's timing, as it logged it; [`replay`]: the flight again,
//!   in virtual time, on it.
//!
//! It knows nothing of processes or transports: a multi-process run supplies its own
//! [`io::FlightIo`] and clocks.

mod builtin;
pub mod cores;
pub mod estimation;
pub mod failsafe;
pub mod faults;
pub mod fly;
pub mod io;
pub mod monitor;
pub mod plan;
pub mod replay;
pub mod sample;
mod shared;
pub mod signals;
pub mod script;
pub mod sim;
pub mod sinks;
pub mod stats;
pub mod trace_line;
pub mod tasks;

pub use fly::{fly, simulate, simulate_delayed, simulate_with};
pub use plan::FlightPlan;
pub use tasks::{Customisation, FlightTasks};
