//! What every participant does to join a run: open its node, wait for the run's spec, apply the
//! real-time settings the spec asks for, and announce itself until the executive releases it;
//! then, once per tick, read the executive's orders and decide whether to stay (a signal, or an
//! executive silent past the spec's bound, ends its part).

use crate::msg::{ControlMsg, JoinMsg, Role, RunSpecMsg};
use crate::port::{Bus, BusError, Pub, RunId, Sub, latest, send};
use realtime::setup as rt;
use crate::topic::Topic;
use crate::watch::ExecutiveWatch;
use crate::wait::Backoff;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Failures of a participant.
#[derive(Debug, thiserror::Error)]
pub enum ParticipantError {
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error("no run spec for run `{run}` within {waited:?}: is `executive run --run {run}` running?")]
    NoSpec { run: String, waited: Duration },
    #[error("the executive did not release us within {0:?}")]
    NotReleased(Duration),
    #[error("run `{run}` admitted another {role} (pid {admitted}), not this one (pid {own}): leaving it; two of a role never share a run")]
    NotAdmitted { run: String, role: &'static str, admitted: u32, own: u32 },
    #[error("the executive went quiet: no word from it for {0:?}; rotors stopped, leaving the run")]
    ExecutiveQuiet(Duration),
    #[error("stopped by a signal")]
    Signalled,
    #[error("protocol: {0}")]
    Protocol(String),
}

/// A participant that found its run.
#[derive(Debug)]
pub struct Joined {
    pub bus: Bus,
    pub spec: RunSpecMsg,
    pub control: Sub<ControlMsg>,
    pub grants: Vec<rt::Grant>,
    role: Role,
    announce: Pub<JoinMsg>,
    join: JoinMsg,
    /// Raised by SIGINT, SIGTERM or SIGHUP (the executive's death sends a child SIGTERM).
    stop: Arc<AtomicBool>,
}

impl ParticipantError {
    /// The executive fell silent past `watch`'s bound.
    pub fn quiet(watch: &ExecutiveWatch) -> Self {
        Self::ExecutiveQuiet(Duration::from_millis(watch.bound_ms()))
    }
}

/// Handles SIGINT, SIGTERM and SIGHUP, opens `role`'s node in `run` and waits up to `timeout`
/// for the run spec; applies the spec's real-time settings (real-time runs only). From here on a
/// signal ends the participant's wait or loop with [`ParticipantError::Signalled`].
pub fn join(run: &RunId, role: Role, timeout: Duration) -> Result<Joined, ParticipantError> {
    let stop = realtime::signals::stop_on_signals().map_err(ParticipantError::Protocol)?;
    let bus = Bus::new(run, role.name())?;
    let spec_sub = bus.subscriber::<RunSpecMsg>(Topic::RunSpec)?;
    let control = bus.subscriber::<ControlMsg>(Topic::Control)?;
    let announce = bus.publisher::<JoinMsg>(Topic::Join)?;
    let mut backoff = Backoff::new(timeout);
    let spec = loop {
        if let Some(spec) = latest(&spec_sub) {
            break spec;
        }
        if stop.load(Ordering::Relaxed) {
            return Err(ParticipantError::Signalled);
        }
        if !backoff.pause() {
            return Err(ParticipantError::NoSpec { run: run.to_string(), waited: backoff.waited() });
        }
    };
    let setup = rt::apply(&spec.participant_request());
    let join = JoinMsg::new(role, &setup);
    let grants = setup.grants;
    Ok(Joined { bus, spec, control, grants, role, announce, join, stop })
}

impl Joined {
    /// Announces this participant (its ports must exist by now) until the executive's first
    /// control message, which it returns, unless that message admits another process in this
    /// participant's role (two of a role started for one run: the first to announce plays).
    pub fn announce_until_released(&self, timeout: Duration) -> Result<ControlMsg, ParticipantError> {
        let mut backoff = Backoff::new(timeout);
        let mut next_announce = 0;
        // An executive that heartbeats and then falls silent before releasing us has died.
        let mut watch: Option<ExecutiveWatch> = None;
        loop {
            if let Some(first) = self.control.receive().ok().flatten() {
                if first.kind != ControlMsg::HEARTBEAT {
                    return match first.admitted_as(self.role) {
                        Some(admitted) if admitted != self.join.pid => {
                            Err(ParticipantError::NotAdmitted { run: self.bus.run().to_string(), role: self.role.name(), admitted, own: self.join.pid })
                        }
                        _ => Ok(*first),
                    };
                }
                watch.get_or_insert_with(|| self.executive_watch()).heard(realtime::time::now_ns());
            }
            if let Some(w) = &watch {
                self.still_in_run(w)?;
            } else if self.stop.load(Ordering::Relaxed) {
                return Err(ParticipantError::Signalled);
            }
            let now = realtime::time::now_ns();
            if now >= next_announce {
                send(&self.announce, self.join);
                next_announce = now + 5_000_000;
            }
            if !backoff.pause() {
                return Err(ParticipantError::NotReleased(backoff.waited()));
            }
        }
    }

    /// Whether to stay: not if a signal came, nor if the executive has been silent past
    /// `watch`'s bound.
    #[inline]
    pub fn still_in_run(&self, watch: &ExecutiveWatch) -> Result<(), ParticipantError> {
        if self.stop.load(Ordering::Relaxed) {
            return Err(ParticipantError::Signalled);
        }
        if watch.silent(realtime::time::now_ns()) {
            return Err(ParticipantError::quiet(watch));
        }
        Ok(())
    }

    /// Once per tick: drains the control queue and returns the executive's last order other than
    /// a heartbeat (STOP, a TICK), if any, noting in `watch` that it was heard; then
    /// [`Joined::still_in_run`].
    #[inline]
    pub fn next_order(&self, watch: &mut ExecutiveWatch) -> Result<Option<ControlMsg>, ParticipantError> {
        let mut order = None;
        let mut heard = false;
        while let Ok(Some(c)) = self.control.receive() {
            heard = true;
            if c.kind != ControlMsg::HEARTBEAT {
                order = Some(*c);
            }
        }
        if heard {
            watch.heard(realtime::time::now_ns());
        }
        self.still_in_run(watch)?;
        Ok(order)
    }

    /// A watch of the executive with the spec's silence bound, started now.
    pub fn executive_watch(&self) -> ExecutiveWatch {
        ExecutiveWatch::new(self.spec.executive_silence_ms)
    }

    pub fn role(&self) -> Role {
        self.role
    }

    /// Warnings for the settings that were refused, one line each.
    pub fn refusals(&self) -> Vec<String> {
        self.grants
            .iter()
            .filter(|g| !g.granted())
            .map(|g| format!("{} {} refused: {}", g.setting().name(), g.setting().requested(), g.reason()))
            .collect()
    }
}

/// Ends a participant's process: 0 when it left on STOP, 130 on a signal, 1 on an error, each
/// with its line on stderr.
pub fn exit(role: Role, result: Result<(), ParticipantError>) -> ! {
    let name = role.name();
    match result {
        Ok(()) => std::process::exit(0),
        Err(ParticipantError::Signalled) => {
            realtime::diag!("{name}: stopped by a signal, leaving the run");
            std::process::exit(130)
        }
        Err(e) => {
            realtime::diag!("{name}: error: {e}");
            std::process::exit(1)
        }
    }
}
