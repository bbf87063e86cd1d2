//! The flight domain, over the scheduling core: what a quadrotor's flight computer runs, and the
//! in-process world that flies it in virtual time.
//!
//! * [`plan`]: the typed plan of a flight (vehicle, tick, scenario, laws, disturbance, the
//!   built-in tasks' releases, the failsafe's limits).
//! * [`tasks`]: the task set: position and attitude tasks and a user's own ([`tasks::Task`],
//!   [`tasks::Customisation`]), validated into one schedule.
//! * [`signals`]: the signals tasks share, as types: what a user's task declares it reads and
//!   writes is all its context gives it.
//! * [`cores`]: the control cores the tasks delegate to, and [`cores::PositionLaw`], the trait a
//!   user's position controller implements.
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
pub mod signals;
pub mod script;
pub mod sim;
pub mod sinks;
pub mod stats;
pub mod tasks;

pub use fly::{fly, simulate, simulate_delayed, simulate_with};
pub use plan::FlightPlan;
pub use tasks::{ATTITUDE_TASK, Customisation, ESTIMATOR_TASK, FlightTasks, POSITION_ESTIMATOR_TASK, POSITION_TASK};
