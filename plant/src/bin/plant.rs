//! `plant`: the quadrotor as a participant of a run.
//!
//! Lockstep: each `Tick(n)` from the executive advances the plant from cycle n−1 to n with the
//! rotor command computed from state n−1 and the disturbance held at n−1, then publishes state n.
//! Real time: from the run's epoch the plant runs its own absolute 1 kHz clock, like hardware:
//! at each tick it takes the newest rotor command, publishes the state, and integrates one tick.
//!
//! Both modes pass every command through the ESCs ([`Esc`]): a non-finite command, or none for
//! the spec's timeout, cuts the rotors. The plant leaves the run on STOP, on SIGINT/SIGTERM/SIGHUP
//! (the executive's death sends SIGTERM to a plant it started), or when the executive has been
//! silent past the spec's bound (a plant started by hand), and removes what dead nodes of its run
//! left behind on the way out.
//!
//! Started by `executive run`, or by hand (`plant --run NAME`) for a plant on another terminal.

use bus::msg::{ControlMsg, DisturbanceMsg, NO_CYCLE, PlantStateMsg, Role, RotorCommandMsg, RunSpecMsg, mode};
use bus::participant::{Joined, ParticipantError, join};
use bus::port::{Pub, Sub, latest, send};
use bus::time::{now_ns, sleep_until_ns};
use bus::wait::Backoff;
use bus::{RunId, Topic};
use clap::Parser;
use plant::{Airframe, Esc, PlantState, Quadrotor, Vec3};
use std::time::Duration;

#[derive(Debug, Parser)]
#[command(name = "plant", about = "The quadrotor plant, a participant of an executive run")]
struct Args {
    /// Name of the run to join (as given to `executive run --run`).
    #[arg(long)]
    run: String,
    /// How long to wait for the run's executive (s).
    #[arg(long, default_value_t = 60.0)]
    wait: f64,
}

/// The newest disturbance samples, so the plant can use the one in force at a given cycle even
/// when the next one has already arrived.
struct HeldDisturbance {
    recent: [DisturbanceMsg; 4],
    len: usize,
}

impl HeldDisturbance {
    fn new() -> Self {
        Self { recent: [DisturbanceMsg::default(); 4], len: 0 }
    }

    fn take_all(&mut self, sub: &Sub<DisturbanceMsg>) {
        while let Ok(Some(s)) = sub.receive() {
            self.recent.rotate_right(1);
            self.recent[0] = *s;
            self.len = (self.len + 1).min(self.recent.len());
        }
    }

    /// The acceleration in force at `cycle`: the newest sample drawn at or before it.
    fn at(&self, cycle: u64) -> Vec3 {
        self.recent[..self.len].iter().find(|d| d.cycle <= cycle).map_or_else(Vec3::zeros, |d| Vec3::from(d.acceleration))
    }

    fn newest(&self) -> Vec3 {
        if self.len == 0 { Vec3::zeros() } else { Vec3::from(self.recent[0].acceleration) }
    }
}

fn airframe(spec: &RunSpecMsg) -> Airframe {
    Airframe {
        mass: spec.mass,
        gravity: spec.gravity,
        arm_length: spec.arm_length,
        thrust_coeff: spec.thrust_coeff,
        drag_coeff: spec.drag_coeff,
        inertia: Vec3::from(spec.inertia),
        motor_time_constant: spec.motor_time_constant,
        rotor_speed_min: spec.rotor_speed_min,
        rotor_speed_max: spec.rotor_speed_max,
    }
}

fn message(state: &PlantState, cycle: u64, tick_ns: u64, command: Option<(u64, u64)>, esc: &Esc) -> PlantStateMsg {
    let q = state.attitude.coords;
    let (applied_command_cycle, applied_command_latency_ns) = command.unwrap_or((NO_CYCLE, 0));
    PlantStateMsg {
        cycle,
        time_ns: cycle * tick_ns,
        published_ns: now_ns(),
        applied_command_cycle,
        applied_command_latency_ns,
        esc_timed_out_ticks: esc.timed_out_ticks,
        esc_non_finite_commands: esc.non_finite_commands,
        position: state.position.into(),
        velocity: state.velocity.into(),
        attitude: [q.x, q.y, q.z, q.w],
        body_rates: state.body_rates.into(),
        rotor_speeds: state.rotor_speeds.into(),
    }
}

struct Ports {
    state: Pub<PlantStateMsg>,
    command: Sub<RotorCommandMsg>,
    disturbance: Sub<DisturbanceMsg>,
}

fn lockstep(joined: &Joined, ports: &Ports, quad: &mut Quadrotor, first: ControlMsg) -> Result<(), ParticipantError> {
    let dt = joined.spec.tick_ns as f64 * 1e-9;
    let mut held = HeldDisturbance::new();
    let mut esc = Esc::new([quad.airframe().hover_rotor_speed(); 4], u64::from(joined.spec.command_timeout_ticks));
    let mut watch = joined.executive_watch();
    let mut pending = Some(first);
    loop {
        let control = match pending.take() {
            Some(c) => c,
            None => {
                // The executive sends tick n + 1 only after state n: one order at most is queued.
                let mut backoff = Backoff::new(Duration::from_millis(watch.bound_ms()));
                loop {
                    if let Some(c) = joined.next_order(&mut watch)? {
                        break c;
                    }
                    backoff.pause();
                }
            }
        };
        match control.kind {
            ControlMsg::STOP => return Ok(()),
            ControlMsg::TICK if control.cycle == 0 => {
                send(&ports.state, message(quad.state(), 0, joined.spec.tick_ns, None, &esc));
            }
            ControlMsg::TICK => {
                let n = control.cycle;
                // The command for n − 1, if the executive sent one, was sent before tick n, so it
                // is already queued; without it the ESCs hold the last one until they time out.
                let command = latest(&ports.command).filter(|c| c.cycle == n - 1);
                if let Some(c) = &command {
                    esc.receive(n, c.rotor_speeds);
                }
                held.take_all(&ports.disturbance);
                quad.step(&esc.output(n), &held.at(n - 1), dt);
                let applied = command.map(|c| (c.cycle, now_ns().saturating_sub(c.state_published_ns)));
                send(&ports.state, message(quad.state(), n, joined.spec.tick_ns, applied, &esc));
            }
            other => return Err(ParticipantError::Protocol(format!("unexpected control message {other} in lockstep"))),
        }
    }
}

fn realtime(joined: &Joined, ports: &Ports, quad: &mut Quadrotor, first: ControlMsg) -> Result<(), ParticipantError> {
    if first.kind != ControlMsg::START {
        return if first.kind == ControlMsg::STOP { Ok(()) } else { Err(ParticipantError::Protocol("real time must begin with START".into())) };
    }
    let spec = &joined.spec;
    let dt = spec.tick_ns as f64 * 1e-9;
    let mut esc = Esc::new([quad.airframe().hover_rotor_speed(); 4], u64::from(spec.command_timeout_ticks));
    let mut watch = joined.executive_watch();
    let mut held = HeldDisturbance::new();
    // Runs a little past the planned end, until the executive says stop.
    let last = spec.ticks + 10 * 1000;
    for k in 0..=last {
        sleep_until_ns(first.epoch_ns + k * spec.tick_ns);
        if joined.next_order(&mut watch)?.is_some_and(|c| c.kind == ControlMsg::STOP) {
            return Ok(());
        }
        let mut applied = None;
        if let Some(c) = latest(&ports.command) {
            esc.receive(k, c.rotor_speeds);
            applied = Some((c.cycle, now_ns().saturating_sub(c.state_published_ns)));
        }
        held.take_all(&ports.disturbance);
        send(&ports.state, message(quad.state(), k, spec.tick_ns, applied, &esc));
        quad.step(&esc.output(k), &held.newest(), dt);
    }
    Err(ParticipantError::quiet(&watch))
}

fn run(args: &Args) -> Result<(), ParticipantError> {
    let run = RunId::new(&args.run)?;
    let wait = bus::time::checked_seconds("--wait", args.wait).map_err(ParticipantError::Protocol)?;
    let joined = join(&run, Role::Plant, wait)?;
    for warning in joined.refusals() {
        bus::diag!("plant: warning: {warning}");
    }
    let spec = joined.spec;
    let airframe = airframe(&spec);
    let start = PlantState::hovering_at(Vec3::from(spec.start_position), &airframe);
    let mut quad = Quadrotor::new(airframe, start, spec.integration_step_s);
    let ports = Ports {
        state: joined.bus.publisher(Topic::PlantState)?,
        command: joined.bus.subscriber(Topic::RotorCommand)?,
        disturbance: joined.bus.subscriber(Topic::Disturbance)?,
    };
    let first = joined.announce_until_released(wait)?;
    let result = match spec.mode {
        mode::LOCKSTEP => lockstep(&joined, &ports, &mut quad, first),
        _ => realtime(&joined, &ports, &mut quad, first),
    };
    // A killed executive leaves its node behind: whoever leaves last cleans up.
    joined.bus.clean_up_dead_nodes();
    result
}

fn main() {
    bus::participant::exit(Role::Plant, run(&Args::parse()));
}
