//! `plant`: the quadrotor as a participant of a run.
//!
//! Lockstep: each order from the executive (`Tick(n)`, or rotor command n−1 itself) advances the
//! plant from cycle n−1 to n with that command and the disturbance held at n−1, then publishes
//! state n.
//! Real time: from the run's epoch the plant runs its own absolute 1 kHz clock, like hardware:
//! at each tick k it publishes state k, and integrates one tick with the disturbance drawn for
//! the cycle. With scheduled actuation (the spec's `actuation_delay_s` > 0) it applies command k
//! at k + the delay, as lockstep and `sim` do, if the command came in time (else the previous
//! holds, and it is counted); with latest actuation, the newest command from the tick on.
//!
//! Lockstep integrates the same sub-steps: the previous command until the delay, then command k.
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
use realtime::time::{now_ns, sleep_until_ns, wait_until_ns};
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

    /// Whether the sample drawn at `cycle` has come.
    fn has(&self, cycle: u64) -> bool {
        self.recent[..self.len].iter().any(|d| d.cycle == cycle)
    }
}

fn airframe(spec: &RunSpecMsg) -> Airframe {
    let a = &spec.airframe;
    Airframe {
        mass: a.mass,
        gravity: a.gravity,
        arm_length: a.arm_length,
        thrust_coeff: a.thrust_coeff,
        drag_coeff: a.drag_coeff,
        inertia: Vec3::from(a.inertia),
        motor_time_constant: a.motor_time_constant,
        rotor_speed_min: a.rotor_speed_min,
        rotor_speed_max: a.rotor_speed_max,
    }
}

/// What the plant says about the command it applied over the tick that led to a state.
#[derive(Debug, Clone, Copy)]
struct Applied {
    cycle: u64,
    latency_ns: u64,
    slack_ns: u64,
}

/// Scheduled actuation's account in real time: inputs that missed their instant, and the first
/// cycle one did.
#[derive(Debug, Clone, Copy)]
struct Timeliness {
    late_commands: u64,
    late_disturbances: u64,
    diverged_at_cycle: u64,
}

impl Timeliness {
    const ON_TIME: Self = Self { late_commands: 0, late_disturbances: 0, diverged_at_cycle: NO_CYCLE };

    fn late(&mut self, cycle: u64, command: bool) {
        if command {
            self.late_commands += 1;
        } else {
            self.late_disturbances += 1;
        }
        self.diverged_at_cycle = self.diverged_at_cycle.min(cycle);
    }
}

fn message(state: &PlantState, cycle: u64, tick_ns: u64, applied: Option<Applied>, esc: &Esc, timeliness: &Timeliness) -> PlantStateMsg {
    let q = state.attitude.coords;
    let a = applied.unwrap_or(Applied { cycle: NO_CYCLE, latency_ns: 0, slack_ns: 0 });
    PlantStateMsg {
        cycle,
        time_ns: cycle * tick_ns,
        published_ns: now_ns(),
        applied_command_cycle: a.cycle,
        applied_command_latency_ns: a.latency_ns,
        applied_command_slack_ns: a.slack_ns,
        late_commands: timeliness.late_commands,
        late_disturbances: timeliness.late_disturbances,
        diverged_at_cycle: timeliness.diverged_at_cycle,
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

/// What the plant does next in lockstep.
enum Order {
    Stop,
    /// Step to cycle n, with rotor command n − 1 if the executive sent one.
    Step(u64, Option<RotorCommandMsg>),
}

/// Waits for the order to step past `published` (the newest state published; `None` before
/// state 0). It comes as a `Tick(n)`, or, most cycles, as rotor command n − 1 itself: in lockstep
/// the command for the state just published is the order for the next tick, so the plant steps
/// while the executive is still recording the frame. The executive ticks explicitly for cycle 0,
/// where no command was sent, and where a disturbance is drawn (the generator counts ticks), so
/// a tick for a cycle already stepped to is ignored. Command n − 1 is always sent before
/// `Tick(n)`, so either order finds it queued.
fn next_step(joined: &Joined, ports: &Ports, watch: &mut bus::watch::ExecutiveWatch, published: Option<u64>, mut pending: Option<ControlMsg>) -> Result<Order, ParticipantError> {
    let next = published.map_or(0, |c| c + 1);
    let mut backoff = Backoff::new(Duration::from_millis(watch.bound_ms()));
    loop {
        if let Some(c) = pending.take().map_or_else(|| joined.next_order(watch), |c| Ok(Some(c)))? {
            match c.kind {
                ControlMsg::STOP => return Ok(Order::Stop),
                ControlMsg::TICK if c.cycle == next => {
                    let command = latest(&ports.command).filter(|m| Some(m.cycle) == published);
                    return Ok(Order::Step(next, command));
                }
                ControlMsg::TICK if c.cycle < next => {}
                other => return Err(ParticipantError::Protocol(format!("unexpected control message {other} in lockstep"))),
            }
        }
        if published.is_some()
            && let Some(command) = latest(&ports.command)
        {
            watch.heard(now_ns());
            if Some(command.cycle) == published {
                return Ok(Order::Step(next, Some(command)));
            }
        }
        backoff.pause();
    }
}

fn lockstep(joined: &Joined, ports: &Ports, quad: &mut Quadrotor, first: ControlMsg) -> Result<(), ParticipantError> {
    let spec = &joined.spec;
    let dt = spec.tick_ns as f64 * 1e-9;
    let mut held = HeldDisturbance::new();
    let mut esc = Esc::new([quad.airframe().hover_rotor_speed(); 4], u64::from(spec.command_timeout_ticks));
    // The ESCs' output over the previous tick: in force for the first `actuation_delay_s` of the
    // next one (scheduled actuation; with none the switch is at the tick's start).
    let mut before = esc.output(0);
    let mut watch = joined.executive_watch();
    let mut published = None;
    let mut pending = Some(first);
    loop {
        match next_step(joined, ports, &mut watch, published, pending.take())? {
            Order::Stop => return Ok(()),
            Order::Step(0, _) => {
                send(&ports.state, message(quad.state(), 0, spec.tick_ns, None, &esc, &Timeliness::ON_TIME));
                published = Some(0);
            }
            Order::Step(n, command) => {
                // Without the command for n − 1 the ESCs hold the last one until they time out.
                if let Some(c) = &command {
                    esc.receive(n, c.rotor_speeds);
                }
                held.take_all(&ports.disturbance);
                let after = esc.output(n);
                quad.step_switching(&before, &after, &held.at(n - 1), spec.actuation_delay_s, dt);
                before = after;
                let applied = command.map(|c| Applied {
                    cycle: c.cycle,
                    latency_ns: if spec.actuation_delay_s > 0.0 { (spec.actuation_delay_s * 1e9).round() as u64 } else { now_ns().saturating_sub(c.state_published_ns) },
                    slack_ns: 0,
                });
                send(&ports.state, message(quad.state(), n, spec.tick_ns, applied, &esc, &Timeliness::ON_TIME));
                published = Some(n);
            }
        }
    }
}

fn realtime(joined: &Joined, ports: &Ports, quad: &mut Quadrotor, first: ControlMsg) -> Result<(), ParticipantError> {
    if first.kind != ControlMsg::START {
        return if first.kind == ControlMsg::STOP { Ok(()) } else { Err(ParticipantError::Protocol("real time must begin with START".into())) };
    }
    let spec = &joined.spec;
    let dt = spec.tick_ns as f64 * 1e-9;
    let delay_ns = (spec.actuation_delay_s * 1e9).round() as u64;
    let mut esc = Esc::new([quad.airframe().hover_rotor_speed(); 4], u64::from(spec.command_timeout_ticks));
    let mut before = esc.output(0);
    let mut watch = joined.executive_watch();
    let mut held = HeldDisturbance::new();
    let mut timeliness = Timeliness::ON_TIME;
    let mut applied = None;
    let hold = u64::from(spec.disturbance_hold_ticks.max(1));
    // Runs a little past the planned end, until the executive says stop.
    let last = spec.ticks + 10 * 1000;
    for k in 0..=last {
        let tick_ns = first.epoch_ns + k * spec.tick_ns;
        wait_until_ns(tick_ns, spec.spin_ns);
        if joined.next_order(&mut watch)?.is_some_and(|c| c.kind == ControlMsg::STOP) {
            return Ok(());
        }
        let in_run = k < spec.ticks;
        if delay_ns == 0 {
            // Latest: the newest command, whichever cycle it was computed for, from this tick on.
            applied = latest(&ports.command).map(|c| {
                esc.receive(k, c.rotor_speeds);
                Applied { cycle: c.cycle, latency_ns: now_ns().saturating_sub(c.state_published_ns), slack_ns: 0 }
            });
        }
        let state = message(quad.state(), k, spec.tick_ns, applied, &esc, &timeliness);
        send(&ports.state, state);
        if delay_ns > 0 {
            // Scheduled: command k, and only if it was sent within the delay of the state (the
            // deadline counts from the state's stamp, so this plant's own wake-up latency is
            // not charged to the executive).
            let instant = state.published_ns + delay_ns;
            sleep_until_ns(instant);
            let command = latest(&ports.command).filter(|c| c.cycle == k && c.published_ns <= instant);
            applied = command.map(|c| {
                esc.receive(k, c.rotor_speeds);
                Applied { cycle: k, latency_ns: delay_ns, slack_ns: instant - c.published_ns }
            });
            if applied.is_none() && in_run {
                timeliness.late(k, true);
            }
        }
        held.take_all(&ports.disturbance);
        // The draw for this hold period is published half a period ahead: it must be here.
        if in_run && !held.has(k - k % hold) {
            timeliness.late(k, false);
        }
        let after = esc.output(k);
        quad.step_switching(&before, &after, &held.at(k), spec.actuation_delay_s, dt);
        before = after;
    }
    Err(ParticipantError::quiet(&watch))
}

fn run(args: &Args) -> Result<(), ParticipantError> {
    let run = RunId::new(&args.run)?;
    let wait = realtime::time::checked_seconds("--wait", args.wait).map_err(ParticipantError::Protocol)?;
    let joined = join(&run, Role::Plant, wait)?;
    for warning in joined.refusals() {
        realtime::diag!("plant: warning: {warning}");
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
    // The executive's ports all exist now: connect to them before the first tick.
    bus::port::connect(&ports.state);
    bus::port::connect(&ports.command);
    bus::port::connect(&ports.disturbance);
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
