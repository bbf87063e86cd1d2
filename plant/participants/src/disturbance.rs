//! The seeded wind generator as a participant of a run.
//!
//! It draws from the same [`DisturbanceModel`] as the in-process flight, at the cycles of the
//! same hold rule ([`DisturbanceHold`]), so a lockstep run reproduces the in-process one exactly. Lockstep: it sleeps on
//! an event until the executive wakes it on a tick where a draw is due. Real time: it publishes on
//! its own absolute clock, every hold period from the run's epoch, each draw half a period before
//! its cycle (so the plant has it when the cycle comes, and applies it from that cycle exactly, as
//! lockstep does). With the disturbance disabled it publishes zeros on the same cycles, so the
//! protocol is the same either way.

use bus::msg::{ControlMsg, DisturbanceMsg, Role, RunSpecMsg, mode};
use bus::participant::{Joined, ParticipantError, join};
use bus::port::{Pub, send};
use bus::{RunId, Topic};
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::ipc;
use plant::{DisturbanceHold, DisturbanceModel};
use realtime::time::{now_ns, sleep_until_ns};
use std::time::Duration;

#[derive(Debug, clap::Parser)]
#[command(name = "disturbance", about = "The seeded disturbance generator, a participant of an executive run")]
pub struct Args {
    /// Name of the run to join.
    #[arg(long)]
    pub run: String,
    /// How long to wait for the run's executive (s).
    #[arg(long, default_value_t = 60.0)]
    pub wait: f64,
}

/// The draws of a run: the seeded model (zeros with the disturbance disabled, on the same
/// cycles, so the protocol is the same either way) on the hold rule's cycles.
#[derive(Debug, Clone)]
pub struct Draws {
    pub count: u64,
    model: Option<DisturbanceModel>,
    pub hold: DisturbanceHold,
}

impl Draws {
    pub fn of(spec: &RunSpecMsg) -> Self {
        Self {
            count: 0,
            model: (spec.disturbance_enabled != 0).then(|| DisturbanceModel::new(spec.disturbance_seed, spec.disturbance_amplitude)),
            hold: DisturbanceHold::new(u64::from(spec.disturbance_hold_ticks)),
        }
    }

    /// The next draw, for `cycle`.
    pub fn next(&mut self, cycle: u64) -> DisturbanceMsg {
        let acceleration = self.model.as_mut().map_or([0.0; 3], |m| m.draw().into());
        let draw = DisturbanceMsg { seq: self.count, cycle, published_ns: now_ns(), acceleration };
        self.count += 1;
        draw
    }
}

struct Generator {
    draws: Draws,
    publisher: Pub<DisturbanceMsg>,
}

impl Generator {
    fn publish(&mut self, cycle: u64) {
        send(&self.publisher, self.draws.next(cycle));
    }
}

fn lockstep(joined: &Joined, wake: &Listener<ipc::Service>, generator: &mut Generator, first: ControlMsg) -> Result<(), ParticipantError> {
    let mut pending = Some(first);
    let mut watch = joined.executive_watch();
    loop {
        while let Some(c) = pending.take().or_else(|| joined.control.receive().ok().flatten().map(|s| *s)) {
            watch.heard(now_ns());
            match c.kind {
                ControlMsg::STOP => return Ok(()),
                ControlMsg::TICK if generator.draws.hold.draws_at(c.cycle) => generator.publish(c.cycle),
                _ => {}
            }
        }
        joined.still_in_run(&watch)?;
        let _ = wake.timed_wait(|_| {}, Duration::from_millis(20));
    }
}

fn realtime(joined: &Joined, generator: &mut Generator, first: ControlMsg) -> Result<(), ParticipantError> {
    if first.kind != ControlMsg::START {
        return if first.kind == ControlMsg::STOP { Ok(()) } else { Err(ParticipantError::Protocol("real time must begin with START".into())) };
    }
    let mut watch = joined.executive_watch();
    let hold = generator.draws.hold;
    let period = hold.hold_ticks() * joined.spec.tick_ns;
    // Woken at least every 10 ms between draws, so a stop or a silent executive is noticed soon.
    let nap = period.min(10_000_000);
    let ticks = joined.spec.ticks + 10_000;
    let mut k = 0;
    let mut now = first.epoch_ns;
    while hold.draw_cycle(k) <= ticks {
        let next_draw = (first.epoch_ns + k * period).saturating_sub(period / 2);
        now = (now + nap).min(next_draw);
        sleep_until_ns(now);
        if joined.next_order(&mut watch)?.is_some_and(|c| c.kind == ControlMsg::STOP) {
            return Ok(());
        }
        if now >= next_draw {
            generator.publish(hold.draw_cycle(k));
            k += 1;
        }
    }
    Err(ParticipantError::quiet(&watch))
}

/// Joins the run of `args`, draws on its cycles, and cleans up after dead nodes of the run.
pub fn run(args: &Args) -> Result<(), ParticipantError> {
    let run = RunId::new(&args.run)?;
    let wait = realtime::time::checked_seconds("--wait", args.wait).map_err(ParticipantError::Protocol)?;
    let joined = join(&run, Role::Disturbance, wait)?;
    for warning in joined.refusals() {
        realtime::diag!("disturbance: warning: {warning}");
    }
    let spec = joined.spec;
    let mut generator = Generator { draws: Draws::of(&spec), publisher: joined.bus.publisher(Topic::Disturbance)? };
    // Listening before announcing, so the executive's notifier is connected before the cycle.
    let wake = joined.bus.listener(Topic::DisturbanceWake)?;
    let first = joined.announce_until_released(wait)?;
    bus::port::connect(&generator.publisher);
    let result = match spec.mode {
        mode::LOCKSTEP => lockstep(&joined, &wake, &mut generator, first),
        _ => realtime(&joined, &mut generator, first),
    };
    joined.bus.clean_up_dead_nodes();
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_come_from_the_seeded_model_in_order_and_zeros_when_disabled() {
        let spec = RunSpecMsg { disturbance_enabled: 1, disturbance_seed: 7, disturbance_amplitude: 0.5, disturbance_hold_ticks: 100, ..RunSpecMsg::default() };
        let mut draws = Draws::of(&spec);
        let mut model = DisturbanceModel::new(7, 0.5);
        for k in 0..3 {
            let d = draws.next(draws.hold.draw_cycle(k));
            assert_eq!((d.seq, d.cycle, d.acceleration), (k, 100 * k, <[f64; 3]>::from(model.draw())));
        }
        let mut calm = Draws::of(&RunSpecMsg { disturbance_enabled: 0, ..spec });
        assert_eq!(calm.next(0).acceleration, [0.0; 3]);
    }
}
