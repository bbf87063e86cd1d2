//! Virtual time: frame n released at exactly n minor frames, time passing only when told. The one
//! clock of in-process runs and the one test double of the schedule's tests: no machine noise
//! enters, so what a schedule does is asserted exactly.
//!
//! The time lives in the `Io` the dispatcher hands the clock and the tasks (`AsMut<VirtualTime>`),
//! so a task that costs time advances it, and the clock reads it.

use crate::dispatch::Clock;
use std::marker::PhantomData;

/// Now, in virtual nanoseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord)]
pub struct VirtualTime {
    pub now_ns: u64,
}

impl VirtualTime {
    /// `ns` pass (a task's cost).
    #[inline]
    pub fn advance(&mut self, ns: u64) {
        self.now_ns += ns;
    }
}

impl AsRef<VirtualTime> for VirtualTime {
    fn as_ref(&self) -> &VirtualTime {
        self
    }
}

impl AsMut<VirtualTime> for VirtualTime {
    fn as_mut(&mut self) -> &mut VirtualTime {
        self
    }
}

/// The dispatcher's clock in virtual time. `S` is the stop type of the task set it runs with
/// (this clock never stops a run).
#[derive(Debug)]
pub struct VirtualClock<S = ()> {
    minor_ns: u64,
    /// Whether frames have a due instant, so that one can be late (real time's behaviour,
    /// modelled); lockstep's have none.
    due: bool,
    _stop: PhantomData<fn() -> S>,
}

impl<S> VirtualClock<S> {
    /// Frames of `minor_ns`, never late (lockstep, in-process).
    pub fn new(minor_ns: u64) -> Self {
        Self { minor_ns, due: false, _stop: PhantomData }
    }

    /// Frames of `minor_ns` due at their instant: a frame that runs past the next frame's
    /// instant overruns, and the overrun policy acts, as in real time.
    pub fn with_due_frames(minor_ns: u64) -> Self {
        Self { minor_ns, due: true, _stop: PhantomData }
    }

    /// The instant frame `frame` is released.
    #[inline]
    pub fn instant(&self, frame: u64) -> u64 {
        frame * self.minor_ns
    }
}

impl<Io: AsRef<VirtualTime> + AsMut<VirtualTime>, S> Clock<Io> for VirtualClock<S> {
    type Stop = S;

    #[inline]
    fn release(&mut self, frame: u64, io: &mut Io) -> Result<u64, S> {
        let at = self.instant(frame);
        let time = io.as_mut();
        time.now_ns = time.now_ns.max(at);
        Ok(at)
    }

    #[inline]
    fn nominal(&self, frame: u64) -> Option<u64> {
        self.due.then(|| self.instant(frame))
    }

    #[inline]
    fn now(&self, io: &Io) -> u64 {
        io.as_ref().now_ns
    }
}
