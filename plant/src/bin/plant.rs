//! `plant`: the quadrotor as a participant of a run.
//!
//! Lockstep: each `Tick(n)` from the executive advances the plant from cycle n−1 to n with the
//! rotor command computed from state n−1 and the disturbance held at n−1, then publishes state n.
//! Real time: from the run's epoch the plant runs its own absolute 1 kHz clock, like hardware:
//! at each tick it takes the newest rotor command, publishes the state, and integrates one tick.
//!
//! Started by `executive run`, or by hand (`plant --run NAME`) for a plant on another terminal.

use bus::msg::{ControlMsg, DisturbanceMsg, NO_CYCLE, PlantStateMsg, Role, RotorCommandMsg, RunSpecMsg, mode};
use bus::participant::{Joined, ParticipantError, join};
use bus::port::{Pub, Sub, latest, send};
use bus::time::{now_ns, sleep_until_ns};
use bus::wait::Backoff;
use bus::{RunId, Topic};
use clap::Parser;
use plant::{Airframe, PlantState, Quadrotor, Vec3};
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

fn message(state: &PlantState, cycle: u64, tick_ns: u64, command: Option<(u64, u64)>) -> PlantStateMsg {
    let q = state.attitude.coords;
    let (applied_command_cycle, applied_command_latency_ns) = command.unwrap_or((NO_CYCLE, 0));
    PlantStateMsg {
        cycle,
        time_ns: cycle * tick_ns,
        published_ns: now_ns(),
        applied_command_cycle,
        applied_command_latency_ns,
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

/// How long the plant waits for the executive in lockstep before giving up.
const QUIET: Duration = Duration::from_secs(10);

fn lockstep(joined: &Joined, ports: &Ports, quad: &mut Quadrotor, first: ControlMsg) -> Result<(), ParticipantError> {
    let dt = joined.spec.tick_ns as f64 * 1e-9;
    let mut held = HeldDisturbance::new();
    let mut pending = Some(first);
    loop {
        let control = match pending.take() {
            Some(c) => c,
            None => {
                let mut backoff = Backoff::new(QUIET);
                loop {
                    if let Ok(Some(c)) = joined.control.receive() {
                        break *c;
                    }
                    if !backoff.pause() {
                        return Err(ParticipantError::ExecutiveQuiet(QUIET));
                    }
                }
            }
        };
        match control.kind {
            ControlMsg::STOP => return Ok(()),
            ControlMsg::TICK if control.cycle == 0 => {
                send(&ports.state, message(quad.state(), 0, joined.spec.tick_ns, None));
            }
            ControlMsg::TICK => {
                let n = control.cycle;
                // The command for n − 1 was sent before tick n, so it is already queued.
                let command = latest(&ports.command)
                    .filter(|c| c.cycle == n - 1)
                    .ok_or_else(|| ParticipantError::Protocol(format!("tick {n} without the rotor command for cycle {}", n - 1)))?;
                held.take_all(&ports.disturbance);
                quad.step(&command.rotor_speeds, &held.at(n - 1), dt);
                let latency = now_ns().saturating_sub(command.state_published_ns);
                send(&ports.state, message(quad.state(), n, joined.spec.tick_ns, Some((command.cycle, latency))));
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
    let hover = quad.airframe().hover_rotor_speed();
    let mut command = [hover; 4];
    let mut held = HeldDisturbance::new();
    // Runs a little past the planned end, until the executive says stop.
    let last = spec.ticks + 10 * 1000;
    for k in 0..=last {
        sleep_until_ns(first.epoch_ns + k * spec.tick_ns);
        if latest(&joined.control).is_some_and(|c| c.kind == ControlMsg::STOP) {
            return Ok(());
        }
        let mut applied = None;
        if let Some(c) = latest(&ports.command) {
            command = c.rotor_speeds;
            applied = Some((c.cycle, now_ns().saturating_sub(c.state_published_ns)));
        }
        held.take_all(&ports.disturbance);
        send(&ports.state, message(quad.state(), k, spec.tick_ns, applied));
        quad.step(&command, &held.newest(), dt);
    }
    Err(ParticipantError::ExecutiveQuiet(Duration::from_secs(10)))
}

fn run(args: &Args) -> Result<(), ParticipantError> {
    let run = RunId::new(&args.run)?;
    let joined = join(&run, Role::Plant, Duration::from_secs_f64(args.wait.max(0.0)))?;
    for warning in joined.refusals() {
        eprintln!("plant: warning: {warning}");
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
    let first = joined.announce_until_released(Duration::from_secs_f64(args.wait.max(0.0)))?;
    match spec.mode {
        mode::LOCKSTEP => lockstep(&joined, &ports, &mut quad, first),
        _ => realtime(&joined, &ports, &mut quad, first),
    }
}

fn main() {
    let args = Args::parse();
    if let Err(e) = run(&args) {
        eprintln!("plant: error: {e}");
        std::process::exit(1);
    }
}
