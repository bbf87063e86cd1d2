//! The signals tasks share, as types. A user's task declares the signals it reads and writes as
//! tuples of these types (`type Reads = (State, Reference);`), and its context gives it those
//! and no others: reading or writing a signal it did not declare does not compile. The
//! schedule's checks (every signal read has a writer, none has two) read the same declarations.
//!
//! The flight's signals are [`State`], [`Reference`], [`Setpoint`], [`Command`], [`Estimate`] and
//! [`PositionEstimate`], each a unit struct named as a value where it is read:
//! `cx.read(State)`. The built-in tasks read and write them as a user's task does (the position
//! task writes the setpoint the attitude task reads), so a user's task may write one that a
//! built-in task reads: a position estimator of its own, in place of the plan's. A user defines one of its own by implementing [`Signal`] on a unit struct
//! of its own (its value `Copy`); the task that writes it declares it in `Writes`
//! (`cx.write(Wind, v)`), and a task later in the frame (or in a later frame) that declares it
//! in `Reads` reads the newest value.
//!
//! Reading what was not declared fails to compile:
//!
//! ```compile_fail
//! use flight::plan::Release;
//! use flight::signals::{Cx, State, Command};
//! use flight::tasks::Task;
//!
//! struct Sneaky;
//! impl Task for Sneaky {
//!     type Reads = (State,);
//!     type Writes = ();
//!     fn name(&self) -> &'static str { "sneaky" }
//!     fn release(&self) -> Release { Release::every_us(10_000, 1_000) }
//!     fn run(&mut self, cx: &mut Cx<'_, Self::Reads, Self::Writes>) {
//!         let _ = cx.read(Command); // not in Reads
//!     }
//! }
//! ```
//!
//! and so does writing what was not:
//!
//! ```compile_fail
//! use flight::plan::Release;
//! use flight::signals::{Cx, Signal, State};
//! use flight::tasks::Task;
//!
//! struct Wind;
//! impl Signal for Wind { type Value = f64; const NAME: &'static str = "wind"; }
//!
//! struct Sneaky;
//! impl Task for Sneaky {
//!     type Reads = (State,);
//!     type Writes = ();
//!     fn name(&self) -> &'static str { "sneaky" }
//!     fn release(&self) -> Release { Release::every_us(10_000, 1_000) }
//!     fn run(&mut self, cx: &mut Cx<'_, Self::Reads, Self::Writes>) {
//!         cx.write(Wind, 3.0); // not in Writes
//!     }
//! }
//! ```
//!
//! while the same task with `type Writes = (Wind,);` compiles:
//!
//! ```
//! use flight::plan::Release;
//! use flight::signals::{Cx, Signal, State};
//! use flight::tasks::Task;
//!
//! struct Wind;
//! impl Signal for Wind { type Value = f64; const NAME: &'static str = "wind"; }
//!
//! struct Honest;
//! impl Task for Honest {
//!     type Reads = (State,);
//!     type Writes = (Wind,);
//!     fn name(&self) -> &'static str { "honest" }
//!     fn release(&self) -> Release { Release::every_us(10_000, 1_000) }
//!     fn run(&mut self, cx: &mut Cx<'_, Self::Reads, Self::Writes>) {
//!         if let Some(s) = cx.read(State) {
//!             cx.write(Wind, s.state.velocity.x);
//!         }
//!     }
//! }
//! ```

use crate::estimation::PositionBelief;
use crate::faults::DataFault;
use crate::io::{Seen, StateSample, TaskWorld};
use crate::shared::Shared;
use controllers::{AttitudeSetpoint, RefSample};
use std::any::{Any, TypeId};
use std::marker::PhantomData;

/// A signal tasks share: the type of its value, and its name in messages (`the {NAME}`).
pub trait Signal: 'static {
    type Value: Copy + Send + 'static;
    const NAME: &'static str;

    /// Its newest value, from what the frame offers. A user's signal: the newest value written.
    #[doc(hidden)]
    fn read(frame: &mut FrameSignals<'_>) -> Option<Self::Value> {
        frame.slot::<Self>().and_then(|v| *v)
    }
}

/// The plant's state: the newest since this task last looked (`None`: nothing new).
#[derive(Debug)]
pub struct State;
/// The scenario's reference at this frame (at another cycle: [`Cx::reference_at`]).
#[derive(Debug)]
pub struct Reference;
/// The attitude setpoint (written by the position task; `None` before its first step, while the
/// attitude task holds the hover).
#[derive(Debug)]
pub struct Setpoint;
/// The last rotor command sent, as it left the failsafe (written by the attitude task; `None`
/// before the first).
#[derive(Debug)]
pub struct Command;
/// The attitude estimate (written by the estimator, where the plan has one).
#[derive(Debug)]
pub struct Estimate;
/// The position and velocity estimate the position task flies on (written by the position
/// estimator: the plan's, or a user's in its place).
#[derive(Debug)]
pub struct PositionEstimate;

impl Signal for State {
    type Value = StateSample;
    const NAME: &'static str = "state";
    /// With a NaN in its position in the frames where that data fault acts.
    fn read(frame: &mut FrameSignals<'_>) -> Option<StateSample> {
        let mut s = frame.world.newest_state(frame.seen)?;
        if frame.shared.faults.active(DataFault::NanState, frame.frame) {
            s.state.position.x = f64::NAN;
        }
        Some(s)
    }
}

impl Signal for Reference {
    type Value = RefSample;
    const NAME: &'static str = "reference";
    fn read(frame: &mut FrameSignals<'_>) -> Option<RefSample> {
        Some(frame.shared.timeline.reference_at(frame.frame))
    }
}

impl Signal for Setpoint {
    type Value = AttitudeSetpoint;
    const NAME: &'static str = "setpoint";
}

impl Signal for Command {
    type Value = [f64; 4];
    const NAME: &'static str = "command";
}

impl Signal for Estimate {
    type Value = crate::estimation::Estimate;
    const NAME: &'static str = "estimate";
}

impl Signal for PositionEstimate {
    type Value = PositionBelief;
    const NAME: &'static str = "position estimate";
}

/// The place of a user's signal's newest value, made before the flight (so a write never
/// allocates).
pub struct Slot {
    id: TypeId,
    value: Box<dyn Any + Send>,
}

impl std::fmt::Debug for Slot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Slot").field("id", &self.id).finish()
    }
}

/// A set of signals: a tuple of them, `()` for none.
pub trait Signals {
    /// Their names, in the tuple's order.
    fn names() -> Vec<&'static str>;
    /// A slot for each, for the signals a task writes.
    fn slots() -> Vec<Slot>;
}

fn slot_of<S: Signal>() -> Slot {
    Slot { id: TypeId::of::<S>(), value: Box::new(None::<S::Value>) }
}

/// The first element of a tuple, for [`Has`].
#[derive(Debug)]
pub struct Here;
/// A later element of a tuple, for [`Has`].
#[derive(Debug)]
pub struct There<I>(PhantomData<I>);

/// A tuple of signals holds `S` (at the place `I`, which the compiler finds).
pub trait Has<S, I> {}

macro_rules! tuples {
    ($( ( $($s:ident),* ) ),* $(,)?) => {$(
        impl<$($s: Signal),*> Signals for ($($s,)*) {
            fn names() -> Vec<&'static str> {
                vec![$($s::NAME),*]
            }
            fn slots() -> Vec<Slot> {
                vec![$(slot_of::<$s>()),*]
            }
        }
    )*};
}

tuples!((), (A), (A, B), (A, B, C), (A, B, C, D), (A, B, C, D, E), (A, B, C, D, E, F));

macro_rules! has {
    ($( [$($s:ident),*] ),* $(,)?) => {$( has!(@each [$($s),*] [$($s),*] Here); )*};
    (@each [$($all:ident),*] [] $i:ty) => {};
    (@each [$($all:ident),*] [$head:ident $(, $rest:ident)*] $i:ty) => {
        impl<$($all),*> Has<$head, $i> for ($($all,)*) {}
        has!(@each [$($all),*] [$($rest),*] There<$i>);
    };
}

has!([A], [A, B], [A, B, C], [A, B, C, D], [A, B, C, D, E], [A, B, C, D, E, F]);

/// What a frame offers a task: the world's states (with the task's own place among them), the
/// slots of the signals the tasks write, and what the built-in tasks share.
pub struct FrameSignals<'a> {
    pub(crate) frame: u64,
    pub(crate) world: &'a mut dyn TaskWorld,
    pub(crate) seen: &'a mut Seen,
    pub(crate) slots: &'a mut [Slot],
    pub(crate) shared: &'a mut Shared,
}

impl FrameSignals<'_> {
    fn slot<S: Signal + ?Sized>(&mut self) -> Option<&mut Option<S::Value>> {
        let id = TypeId::of::<S>();
        self.slots.iter_mut().find(|s| s.id == id).and_then(|s| s.value.downcast_mut())
    }
}

impl std::fmt::Debug for FrameSignals<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrameSignals").field("frame", &self.frame).finish()
    }
}

/// What a task sees when it runs: its frame, and the signals it declared, `R` to read and `W`
/// to write.
pub struct Cx<'a, R, W> {
    signals: FrameSignals<'a>,
    declared: PhantomData<fn() -> (R, W)>,
}

impl<'a, R, W> Cx<'a, R, W> {
    pub(crate) fn new(signals: FrameSignals<'a>) -> Self {
        Self { signals, declared: PhantomData }
    }

    /// The frame it runs in.
    pub fn frame(&self) -> u64 {
        self.signals.frame
    }

    /// The minor frame, the plant's tick (s).
    pub fn tick_s(&self) -> f64 {
        self.signals.shared.timeline.dt
    }

    /// That frame's run time (s).
    pub fn t(&self) -> f64 {
        self.signals.shared.timeline.time_of(self.signals.frame)
    }

    /// The newest value of `signal`, which the task declared it reads (`None`: none yet, or, for
    /// the state, nothing new since it last looked): `cx.read(State)`.
    pub fn read<S: Signal, I>(&mut self, _signal: S) -> Option<S::Value>
    where
        R: Has<S, I>,
    {
        S::read(&mut self.signals)
    }

    /// The reference at `cycle` (the cycle of the state a task flies on), for a task that
    /// declared it reads the reference.
    pub fn reference_at<I>(&self, cycle: u64) -> RefSample
    where
        R: Has<Reference, I>,
    {
        self.signals.shared.timeline.reference_at(cycle)
    }

    /// What the built-in tasks share, and the world's outputs they put out.
    pub(crate) fn shared(&mut self) -> (&mut Shared, &mut dyn TaskWorld) {
        (self.signals.shared, self.signals.world)
    }

    /// Writes `signal`, which the task declared it writes: the tasks that read it see this
    /// value from now on. `cx.write(Wind, v)`.
    pub fn write<S: Signal, I>(&mut self, _signal: S, value: S::Value)
    where
        W: Has<S, I>,
    {
        if let Some(slot) = self.signals.slot::<S>() {
            *slot = Some(value);
        }
    }
}

impl<R, W> std::fmt::Debug for Cx<'_, R, W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Cx").field("frame", &self.signals.frame).finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Wind;
    impl Signal for Wind {
        type Value = f64;
        const NAME: &'static str = "wind";
    }

    #[test]
    fn a_tuple_names_its_signals_and_makes_a_slot_for_each() {
        assert_eq!(<(State, Reference, Command)>::names(), ["state", "reference", "command"]);
        assert!(<()>::names().is_empty());
        assert_eq!(<(Wind, Setpoint)>::slots().len(), 2);
    }
}
