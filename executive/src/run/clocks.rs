//! The three clocks of a multi-process run, over the run's [`RunIo`]: what a release waits for
//! (a state arriving, the participants' hand-offs) is in the `Io` the dispatcher hands them, and
//! so is what they learn (a disturbance generator lost at its hand-off).
//!
//! * [`RealtimeClock`] (time release): frame n is released at `epoch + n·minor + offset` on
//!   CLOCK_MONOTONIC, reached with an absolute `clock_nanosleep` (optionally finished by a short
//!   spin). The iceoryx2 WaitSet is not used as the clock: it rounds timeouts to milliseconds.
//! * [`SensorClock`] (sensor release): frame n is released by the plant's state n arriving,
//!   found by a sleep to just before it is due and a bounded spin.
//! * [`LockstepClock`]: virtual time. The executive releases the plant and the disturbance
//!   generator for cycle n and waits, bounded, for their samples; no wall-clock time enters the
//!   flight. A disturbance generator that misses its hand-off is declared lost at that cycle
//!   (whenever the supervisor happened to see it die), so a lost generator gives the same flight
//!   every time; from then on the plant alone is waited for.

use super::flags::RunFlags;
use super::io::RunIo;
use super::stop::{LostReason, Stop};
use bus::msg::{ControlMsg, DisturbanceMsg, Role};
use bus::port::{Pub, Sub, send};
use bus::wait::Backoff;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::ipc;
use plant::DisturbanceHold;
use realtime::time::{now_ns, sleep_until_ns, wait_until_ns};
use scheduling::Clock;
use std::sync::Arc;
use std::time::Duration;

#[derive(Debug)]
pub struct RealtimeClock {
    pub epoch_ns: u64,
    pub minor_ns: u64,
    pub offset_ns: u64,
    pub spin_ns: u64,
    pub flags: Arc<RunFlags>,
}

impl Clock<RunIo> for RealtimeClock {
    type Stop = Stop;

    #[inline]
    fn release(&mut self, frame: u64, _io: &mut RunIo) -> Result<u64, Stop> {
        let t = self.epoch_ns + frame * self.minor_ns + self.offset_ns;
        wait_until_ns(t, self.spin_ns);
        self.flags.check(frame)?;
        Ok(t)
    }

    #[inline]
    fn nominal(&self, frame: u64) -> Option<u64> {
        Some(self.epoch_ns + frame * self.minor_ns + self.offset_ns)
    }

    #[inline]
    fn now(&self, _io: &RunIo) -> u64 {
        now_ns()
    }
}

/// Sensor-triggered release: frame k is released by the plant's state k arriving. The clock
/// sleeps until `margin_ns` before tick k, then polls, spinning, until the state comes or
/// `window_ns` after tick k has passed. The release instant is the state's stamp, so deadlines
/// count from it; a state that never came is a miss: the frame runs at the window's end, stamped
/// with tick k, so its release latency shows the window and its deadline counts from the tick.
#[derive(Debug)]
pub struct SensorClock {
    pub epoch_ns: u64,
    pub minor_ns: u64,
    pub margin_ns: u64,
    pub window_ns: u64,
    pub flags: Arc<RunFlags>,
    /// Time spent spinning so far (ns), and the frames whose state did not come in its window.
    pub spun_ns: u64,
    pub missed: u64,
}

impl Clock<RunIo> for SensorClock {
    type Stop = Stop;

    #[inline]
    fn release(&mut self, frame: u64, io: &mut RunIo) -> Result<u64, Stop> {
        let due = self.epoch_ns + frame * self.minor_ns;
        sleep_until_ns(due.saturating_sub(self.margin_ns));
        let spin_from = now_ns();
        let give_up = due + self.window_ns;
        let released = 'poll: loop {
            // An older state is one a skipped frame left behind.
            if let Some(state) = io.ports.states.arrived(frame) {
                break 'poll state.published_ns;
            }
            if now_ns() >= give_up {
                self.missed += 1;
                break due;
            }
            std::hint::spin_loop();
        };
        self.spun_ns += now_ns() - spin_from;
        self.flags.check(frame)?;
        Ok(released)
    }

    #[inline]
    fn nominal(&self, frame: u64) -> Option<u64> {
        Some(self.epoch_ns + frame * self.minor_ns)
    }

    #[inline]
    fn now(&self, _io: &RunIo) -> u64 {
        now_ns()
    }
}

/// The lockstep clock's own ports: the notifier that wakes the disturbance generator, and the
/// subscription to its draws (a hand-off is complete when the draw of the cycle has come).
#[derive(Debug)]
pub struct LockstepPorts {
    pub wake_disturbance: Notifier<ipc::Service>,
    pub disturbances: Sub<DisturbanceMsg>,
}

#[derive(Debug)]
pub struct LockstepClock<'p> {
    /// The executive's orders: ticks, and STOP at the end.
    pub control: &'p Pub<ControlMsg>,
    pub ports: &'p LockstepPorts,
    pub hold: DisturbanceHold,
    pub timeout: Duration,
    pub flags: Arc<RunFlags>,
    /// The pids admitted, named on every tick (see [`ControlMsg::admitted`]).
    pub admitted: [u32; 2],
    /// Wall time spent in the hand-offs so far (ns): from the order (the tick, or the command
    /// that ordered it) to the plant's state, and then to the disturbance draw, where one is
    /// due. Where a lockstep run's time goes.
    pub plant_wait_ns: u64,
    pub disturbance_wait_ns: u64,
}

impl LockstepClock<'_> {
    /// Waits until `arrived` says the sample of `cycle` has come from `role`, checking the
    /// run's flags meanwhile (and, for the disturbance generator, whether the supervisor found
    /// it lost).
    fn await_cycle(flags: &RunFlags, timeout: Duration, mut arrived: impl FnMut() -> bool, cycle: u64, participant: Role) -> Result<(), Stop> {
        let mut backoff = Backoff::new(timeout);
        loop {
            if arrived() {
                return Ok(());
            }
            flags.check(cycle)?;
            if participant == Role::Disturbance
                && let Some(reason) = flags.disturbance_lost()
            {
                return Err(Stop::ParticipantLost { participant, reason, cycle });
            }
            if !backoff.pause() {
                let waited_ms = backoff.waited().as_millis() as u32;
                return Err(Stop::ParticipantLost { participant, reason: LostReason::NoHandOff { waited_ms }, cycle });
            }
        }
    }
}

impl Clock<RunIo> for LockstepClock<'_> {
    type Stop = Stop;

    fn release(&mut self, frame: u64, io: &mut RunIo) -> Result<u64, Stop> {
        let draws = self.hold.draws_at(frame) && io.disturbance_loss().is_none();
        // Command frame − 1 already ordered the plant on (see the plant's lockstep); a tick goes
        // where none was sent, and where the generator draws (it counts ticks).
        let by_command = io.last_command.filter(|&(cycle, _)| cycle + 1 == frame);
        let ordered = by_command.map_or_else(now_ns, |(_, sent_ns)| sent_ns);
        if by_command.is_none() || draws {
            send(self.control, ControlMsg::tick(frame).admitting(self.admitted));
        }
        if draws {
            let _ = self.ports.wake_disturbance.notify();
        }
        Self::await_cycle(&self.flags, self.timeout, || io.ports.states.arrived(frame).is_some_and(|s| s.cycle == frame), frame, Role::Plant)?;
        let mut now = now_ns();
        self.plant_wait_ns += now - ordered;
        if draws {
            let drawn = || {
                let mut found = false;
                while let Ok(Some(d)) = self.ports.disturbances.receive() {
                    found |= d.cycle == frame;
                }
                found
            };
            match Self::await_cycle(&self.flags, self.timeout, drawn, frame, Role::Disturbance) {
                Err(Stop::ParticipantLost { participant: Role::Disturbance, reason, .. }) => io.declare_disturbance_lost(frame, reason),
                other => other?,
            }
            let drawn = now_ns();
            self.disturbance_wait_ns += drawn - now;
            now = drawn;
        }
        Ok(now)
    }

    fn nominal(&self, _frame: u64) -> Option<u64> {
        None
    }

    #[inline]
    fn now(&self, _io: &RunIo) -> u64 {
        now_ns()
    }
}
