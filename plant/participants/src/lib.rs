//! The plant and the disturbance generator as participants of a run: each joins the run named
//! on its command line, plays its part over iceoryx2 in lockstep or in real time, and leaves on
//! STOP, on a signal, or when the executive falls silent.
//!
//! * [`plant`]: the quadrotor ([`plant::PlantEngine`]) stepped by the executive's orders
//!   (lockstep) or by its own absolute clock (real time), publishing its state every tick.
//! * [`disturbance`]: the seeded wind generator, drawing on the hold rule's cycles.
//!
//! The engines are here, as a library, so their decisions are unit-tested; the binaries are thin
//! `main`s that parse arguments and map the outcome to an exit code.

pub mod disturbance;
pub mod plant;
