//! The operating system's real-time layer, in one place for every process of a run: the
//! executive's dispatcher, the participants and `executive baseline` ask for their settings
//! through [`setup::apply`], and all of them keep time and handle signals through the same calls.
//!
//! * [`setup`]: pinning, SCHED_FIFO, mlockall, timer slack and `/dev/cpu_dma_latency`, asked for
//!   in one [`setup::RtRequest`] and applied in one order; each step a [`setup::Grant`], granted
//!   or refused with the kernel's reason, so a refusal becomes a warning, never a silent
//!   difference.
//! * [`time`]: CLOCK_MONOTONIC stamps and absolute-deadline sleeps.
//! * [`signals`]: SIGINT/SIGTERM/SIGHUP as a flag, the parent-death signal, `kill(2)`.
//! * [`diag`]: diagnostic lines written whole, so processes sharing a stderr never interleave.
//!
//! It knows nothing of runs, transports or control; none of it runs inside a cycle but the clock
//! reads and sleeps.

pub mod diag;
pub mod setup;
pub mod signals;
pub mod time;
