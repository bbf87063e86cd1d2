//! The scheduling core: the static schedule table, the dispatcher that runs it against a
//! [`dispatch::Clock`], the timing statistics of every release (with each task's weakly-hard
//! profile), the bounded logs the cycle fills,
//! the virtual clock of in-process runs and tests, and the allocator that proves the cycle
//! allocates nothing.
//!
//! It knows nothing of quadrotors, transports or serialisation (its dependency tree holds none of
//! nalgebra, iceoryx2, serde or Zenoh), so the compiler keeps the dispatcher ignorant of what it
//! dispatches: a task set, its clock and the `Io` they share are the user's types.

pub mod bounded_log;
pub mod cycle_alloc;
pub mod dispatch;
pub mod schedule;
pub mod timing;
pub mod virtual_time;
pub mod weakly_hard;

pub use dispatch::{Clock, DispatchSummary, Dispatcher, OverrunPolicy, ReleaseRecord, TaskSet, TimingSink};
pub use schedule::{ScheduleError, ScheduleTable, TaskId, TaskSpec};
pub use virtual_time::{VirtualClock, VirtualTime};
