//! `disturbance`: the seeded wind generator as a participant of a run.
//!
//! It draws from the same [`DisturbanceModel`] as the in-process loop, at the same cycles (every
//! hold period), so a lockstep run reproduces the in-process one exactly. Lockstep: it sleeps on
//! an event until the executive wakes it on a tick where a draw is due. Real time: it publishes on
//! its own absolute clock, every hold period from the run's epoch, each draw half a period before
//! its cycle (so the plant has it when the cycle comes, and applies it from that cycle exactly, as
//! lockstep does). With the disturbance disabled it publishes zeros on the same cycles, so the
//! protocol is the same either way.

use bus::msg::{ControlMsg, DisturbanceMsg, Role, mode};
use bus::participant::{Joined, ParticipantError, join};
use bus::port::{Pub, send};
use realtime::time::{now_ns, sleep_until_ns};
use bus::{RunId, Topic};
use clap::Parser;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::ipc;
use plant::DisturbanceModel;
use std::time::Duration;

#[derive(Debug, Parser)]
#[command(name = "disturbance", about = "The seeded disturbance generator, a participant of an executive run")]
struct Args {
    /// Name of the run to join.
    #[arg(long)]
    run: String,
    /// How long to wait for the run's executive (s).
    #[arg(long, default_value_t = 60.0)]
    wait: f64,
}

struct Generator {
    draws: u64,
    model: Option<DisturbanceModel>,
    hold_ticks: u64,
    publisher: Pub<DisturbanceMsg>,
}

impl Generator {
    fn publish(&mut self, cycle: u64) {
        let acceleration = self.model.as_mut().map_or([0.0; 3], |m| m.draw().into());
        send(&self.publisher, DisturbanceMsg { seq: self.draws, cycle, published_ns: now_ns(), acceleration });
        self.draws += 1;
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
                ControlMsg::TICK if c.cycle % generator.hold_ticks == 0 => generator.publish(c.cycle),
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
    let period = generator.hold_ticks * joined.spec.tick_ns;
    // Woken at least every 10 ms between draws, so a stop or a silent executive is noticed soon.
    let nap = period.min(10_000_000);
    let ticks = joined.spec.ticks + 10_000;
    let mut k = 0;
    let mut now = first.epoch_ns;
    while k * generator.hold_ticks <= ticks {
        let next_draw = (first.epoch_ns + k * period).saturating_sub(period / 2);
        now = (now + nap).min(next_draw);
        sleep_until_ns(now);
        if joined.next_order(&mut watch)?.is_some_and(|c| c.kind == ControlMsg::STOP) {
            return Ok(());
        }
        if now >= next_draw {
            generator.publish(k * generator.hold_ticks);
            k += 1;
        }
    }
    Err(ParticipantError::quiet(&watch))
}

fn run(args: &Args) -> Result<(), ParticipantError> {
    let run = RunId::new(&args.run)?;
    let wait = realtime::time::checked_seconds("--wait", args.wait).map_err(ParticipantError::Protocol)?;
    let joined = join(&run, Role::Disturbance, wait)?;
    for warning in joined.refusals() {
        realtime::diag!("disturbance: warning: {warning}");
    }
    let spec = joined.spec;
    let mut generator = Generator {
        draws: 0,
        model: (spec.disturbance_enabled != 0).then(|| DisturbanceModel::new(spec.disturbance_seed, spec.disturbance_amplitude)),
        hold_ticks: u64::from(spec.disturbance_hold_ticks.max(1)),
        publisher: joined.bus.publisher(Topic::Disturbance)?,
    };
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

fn main() {
    bus::participant::exit(Role::Disturbance, run(&Args::parse()));
}
