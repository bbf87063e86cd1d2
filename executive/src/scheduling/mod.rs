//! The scheduling core: the static schedule table, the dispatcher that runs it against a
//! [`dispatch::Clock`], the timing statistics of every release, and the allocator that proves the
//! cycle allocates nothing. It knows nothing of plants, participants or transports: the clocks
//! (lockstep, sensor-triggered, time-triggered) and the tasks live with the run that uses them
//! (`crate::run`), and tell the dispatcher why a run stops in a type of their own.

pub mod bounded_log;
pub mod cycle_alloc;
pub mod dispatch;
pub mod schedule;
pub mod timing;
