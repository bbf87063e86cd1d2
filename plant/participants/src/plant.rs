//! The quadrotor as a participant of a run.
//!
//! Lockstep: each order from the executive (`Tick(n)`, or rotor command n−1 itself) advances the
//! plant from cycle n−1 to n with that command and the disturbance in force at n−1, then
//! publishes state n.
//! Real time: from the run's epoch the plant runs its own absolute clock, like hardware: at each
//! tick k it publishes state k, and steps one tick with the disturbance in force at k. With
//! scheduled actuation (the spec's `actuation_delay_s` > 0) it applies command k at k + the
//! delay, as lockstep and the in-process flight do, if the command came in time (else the
//! previous holds, and it is counted); with latest actuation, the newest command from the tick on.
//!
//! Both modes step through [`PlantEngine::step_to`], behind the ESCs: a non-finite command, or
//! none for the spec's timeout, cuts the rotors. The plant leaves the run on STOP, on
//! SIGINT/SIGTERM/SIGHUP (the executive's death sends SIGTERM to a plant it started), or when
//! the executive has been silent past the spec's bound (a plant started by hand), and removes
//! what dead nodes of its run left behind on the way out.

use bus::msg::{AirframeMsg, ControlMsg, DisturbanceMsg, NO_CYCLE, PlantStateMsg, Role, RotorCommandMsg, RunSpecMsg, SensorSpecMsg, SensorsMsg, TriadMsg, mode, sensors};
use bus::participant::{Joined, ParticipantError, join};
use bus::port::{Pub, Sub, latest, send};
use bus::wait::Backoff;
use bus::{RunId, Topic};
use plant::sensors::{SensorReadings, TriadParams};
use plant::{Airframe, DisturbanceHold, ImuParams, PlantEngine, PlantTiming, PositionSensorParams, SensorSettings, Vec3};
use realtime::time::{now_ns, sleep_until_ns, wait_until_ns};
use std::time::Duration;

#[derive(Debug, clap::Parser)]
#[command(name = "plant", about = "The quadrotor plant, a participant of an executive run")]
pub struct Args {
    /// Name of the run to join (as given to `executive run --run`).
    #[arg(long)]
    pub run: String,
    /// How long to wait for the run's executive (s).
    #[arg(long, default_value_t = 60.0)]
    pub wait: f64,
}

/// The newest disturbance samples, so the plant can use the one in force at a given cycle even
/// when the next one has already arrived.
#[derive(Debug, Clone, Default)]
pub struct HeldDisturbance {
    recent: [DisturbanceMsg; 4],
    len: usize,
}

impl HeldDisturbance {
    /// Keeps `draw` (the newest first).
    pub fn push(&mut self, draw: DisturbanceMsg) {
        self.recent.rotate_right(1);
        self.recent[0] = draw;
        self.len = (self.len + 1).min(self.recent.len());
    }

    fn take_all(&mut self, sub: &Sub<DisturbanceMsg>) {
        while let Ok(Some(s)) = sub.receive() {
            self.push(*s);
        }
    }

    /// The acceleration in force at `cycle`: the newest sample drawn at or before it.
    pub fn at(&self, cycle: u64) -> Vec3 {
        self.recent[..self.len].iter().find(|d| d.cycle <= cycle).map_or_else(Vec3::zeros, |d| Vec3::from(d.acceleration))
    }

    /// Whether the sample drawn at `cycle` has come.
    pub fn has(&self, cycle: u64) -> bool {
        self.recent[..self.len].iter().any(|d| d.cycle == cycle)
    }
}

/// The airframe of a run's spec.
pub fn airframe(a: &AirframeMsg) -> Airframe {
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

fn triad(t: &TriadMsg) -> TriadParams {
    TriadParams { noise_density: t.noise_density, random_walk: t.random_walk, turn_on_bias_sigma: t.turn_on_bias_sigma, range: t.range, resolution: t.resolution }
}

/// The sensors of a run's spec (`None`: none).
pub fn sensor_settings(s: &SensorSpecMsg) -> Option<SensorSettings> {
    let has = |bit| s.fix_outputs & bit != 0;
    (s.enabled != 0).then(|| SensorSettings {
        imu: ImuParams { gyro: triad(&s.gyro), accel: triad(&s.accel) },
        position: PositionSensorParams {
            rate_hz: (s.fix_rate_hz > 0.0).then_some(s.fix_rate_hz),
            position_sigma: Vec3::from(s.fix_position_sigma),
            velocity_sigma: has(sensors::FIX_VELOCITY).then(|| Vec3::from(s.fix_velocity_sigma)),
            heading_sigma: has(sensors::FIX_HEADING).then_some(s.fix_heading_sigma),
            latency_s: s.fix_latency_s,
        },
        seed: s.seed,
    })
}

/// The plant of a run's spec, hovering at its start, with the spec's sensors.
pub fn engine_of(spec: &RunSpecMsg) -> Result<PlantEngine, ParticipantError> {
    let timing = PlantTiming {
        dt: spec.tick_ns as f64 * 1e-9,
        actuation_delay_s: spec.actuation_delay_s,
        command_timeout_ticks: u64::from(spec.command_timeout_ticks),
    };
    let engine = PlantEngine::new(airframe(&spec.airframe), Vec3::from(spec.start_position), spec.integration_step_s, timing);
    match sensor_settings(&spec.sensors) {
        Some(s) => engine.with_sensors(&s).map_err(|e| ParticipantError::Protocol(format!("the run's sensors: {e}"))),
        None => Ok(engine),
    }
}

/// The sensors' readings as they cross to the executive.
pub fn sensors_msg(readings: Option<&SensorReadings>) -> SensorsMsg {
    let Some(r) = readings else { return SensorsMsg::default() };
    let mut m = SensorsMsg { flags: sensors::IMU, imu_cycle: r.imu.cycle, imu_time: r.imu.time, gyro: r.imu.gyro.into(), accel: r.imu.accel.into(), ..SensorsMsg::default() };
    if let Some(f) = &r.position {
        m.flags |= sensors::FIX;
        (m.fix_cycle, m.fix_time, m.fix_position) = (f.cycle, f.time, f.position.into());
        if let Some(v) = f.velocity {
            m.flags |= sensors::FIX_VELOCITY;
            m.fix_velocity = v.into();
        }
        if let Some(h) = f.heading {
            m.flags |= sensors::FIX_HEADING;
            m.fix_heading = h;
        }
    }
    m
}

/// What the plant says about the command it applied over the tick that led to a state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Applied {
    pub cycle: u64,
    pub latency_ns: u64,
    pub slack_ns: u64,
}

/// Scheduled actuation's account in real time: inputs that missed their instant, and the first
/// cycle one did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timeliness {
    pub late_commands: u64,
    pub late_disturbances: u64,
    pub diverged_at_cycle: u64,
}

impl Timeliness {
    pub const ON_TIME: Self = Self { late_commands: 0, late_disturbances: 0, diverged_at_cycle: NO_CYCLE };

    /// An input of `cycle` missed its instant: a command, or else a disturbance draw.
    pub fn late(&mut self, cycle: u64, command: bool) {
        if command {
            self.late_commands += 1;
        } else {
            self.late_disturbances += 1;
        }
        self.diverged_at_cycle = self.diverged_at_cycle.min(cycle);
    }
}

/// State `cycle` as published: the plant's state, what it applied over the tick that led to it,
/// its ESCs' counts, the run's timeliness and what its sensors read (sampled here, once a tick).
pub fn message(engine: &mut PlantEngine, cycle: u64, tick_ns: u64, applied: Option<Applied>, timeliness: &Timeliness) -> PlantStateMsg {
    let sensors = sensors_msg(engine.sense(cycle).as_ref());
    let state = engine.state();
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
        esc_timed_out_ticks: engine.esc().timed_out_ticks,
        esc_non_finite_commands: engine.esc().non_finite_commands,
        position: state.position.into(),
        velocity: state.velocity.into(),
        attitude: [q.x, q.y, q.z, q.w],
        body_rates: state.body_rates.into(),
        rotor_speeds: state.rotor_speeds.into(),
        sensors,
    }
}

/// Scheduled actuation in real time: the command the plant applies at state `cycle`'s instant,
/// if the newest one is for that state and was sent by the instant.
pub fn in_time(newest: Option<RotorCommandMsg>, cycle: u64, instant_ns: u64) -> Option<RotorCommandMsg> {
    newest.filter(|c| c.cycle == cycle && c.published_ns <= instant_ns)
}

struct Ports {
    state: Pub<PlantStateMsg>,
    command: Sub<RotorCommandMsg>,
    disturbance: Sub<DisturbanceMsg>,
}

/// What the plant does next in lockstep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Order {
    Stop,
    /// Step to cycle n, with rotor command n − 1 if the executive sent one.
    Step(u64, Option<RotorCommandMsg>),
}

/// What an order from the executive means, with `published` the newest state published (`None`
/// before state 0): stop, step to the next cycle (taking rotor command `published` from
/// `command`, asked only then: a command read for an order that is ignored would be lost, and
/// with it the order to step that it is), or nothing (a tick for a cycle already stepped to).
pub fn order_of(c: &ControlMsg, published: Option<u64>, command: impl FnOnce() -> Option<RotorCommandMsg>) -> Result<Option<Order>, ParticipantError> {
    let next = published.map_or(0, |p| p + 1);
    match c.kind {
        ControlMsg::STOP => Ok(Some(Order::Stop)),
        ControlMsg::TICK if c.cycle == next => Ok(Some(Order::Step(next, command().filter(|m| Some(m.cycle) == published)))),
        ControlMsg::TICK if c.cycle < next => Ok(None),
        other => Err(ParticipantError::Protocol(format!("unexpected control message {other} in lockstep"))),
    }
}

/// Polls of the rotor command per poll of the control queue, while the plant waits for its order.
const CONTROL_EVERY: u32 = 8;

/// Waits for the order to step past `published`. It comes as a `Tick(n)`, or, most cycles, as
/// rotor command n − 1 itself: in lockstep the command for the state just published is the order
/// for the next tick, so the plant steps while the executive is still recording the frame. The
/// executive ticks explicitly for cycle 0, where no command was sent, and where a disturbance is
/// drawn (the generator counts ticks), so a tick for a cycle already stepped to is ignored.
/// Command n − 1 is always sent before `Tick(n)`, so either order finds it queued.
fn next_step(joined: &Joined, ports: &Ports, watch: &mut bus::watch::ExecutiveWatch, published: Option<u64>, mut pending: Option<ControlMsg>) -> Result<Order, ParticipantError> {
    let mut backoff = Backoff::new(Duration::from_millis(watch.bound_ms()));
    // The command is what comes most cycles: it is polled every time, the control queue (and the
    // signal flag and the watch behind it) every few polls, which shortens each hand-off.
    let mut poll = 0u32;
    loop {
        if published.is_some()
            && let Some(command) = latest(&ports.command)
        {
            watch.heard(now_ns());
            if Some(command.cycle) == published {
                return Ok(Order::Step(published.map_or(0, |p| p + 1), Some(command)));
            }
        }
        if poll % CONTROL_EVERY == 0
            && let Some(c) = pending.take().map_or_else(|| joined.next_order(watch), |c| Ok(Some(c)))?
            && let Some(order) = order_of(&c, published, || latest(&ports.command))?
        {
            return Ok(order);
        }
        backoff.pause();
        poll = poll.wrapping_add(1);
    }
}

fn lockstep(joined: &Joined, ports: &Ports, engine: &mut PlantEngine, first: ControlMsg) -> Result<(), ParticipantError> {
    let spec = &joined.spec;
    let hold = DisturbanceHold::new(u64::from(spec.disturbance_hold_ticks));
    let mut held = HeldDisturbance::default();
    let mut watch = joined.executive_watch();
    let mut published = None;
    let mut pending = Some(first);
    loop {
        let (n, applied) = match next_step(joined, ports, &mut watch, published, pending.take())? {
            Order::Stop => return Ok(()),
            Order::Step(0, _) => (0, None),
            Order::Step(n, command) => {
                // A new draw can only be the one made at n − 1; the executive waited for it
                // before it ordered this step.
                if hold.draws_at(n - 1) {
                    held.take_all(&ports.disturbance);
                }
                engine.step_to(n, command.as_ref().map(|c| &c.rotor_speeds), &held.at(n - 1));
                let applied = command.map(|c| Applied {
                    cycle: c.cycle,
                    latency_ns: if spec.actuation_delay_s > 0.0 { (spec.actuation_delay_s * 1e9).round() as u64 } else { now_ns().saturating_sub(c.state_published_ns) },
                    slack_ns: 0,
                });
                (n, applied)
            }
        };
        send(&ports.state, message(engine, n, spec.tick_ns, applied, &Timeliness::ON_TIME));
        published = Some(n);
    }
}

fn realtime(joined: &Joined, ports: &Ports, engine: &mut PlantEngine, first: ControlMsg) -> Result<(), ParticipantError> {
    if first.kind != ControlMsg::START {
        return if first.kind == ControlMsg::STOP { Ok(()) } else { Err(ParticipantError::Protocol("real time must begin with START".into())) };
    }
    let spec = &joined.spec;
    let delay_ns = (spec.actuation_delay_s * 1e9).round() as u64;
    let hold = DisturbanceHold::new(u64::from(spec.disturbance_hold_ticks));
    let mut watch = joined.executive_watch();
    let mut held = HeldDisturbance::default();
    let mut timeliness = Timeliness::ON_TIME;
    let mut applied = None;
    // Runs a little past the planned end, until the executive says stop.
    let last = spec.ticks + 10 * 1000;
    for k in 0..=last {
        wait_until_ns(first.epoch_ns + k * spec.tick_ns, spec.spin_ns);
        if joined.next_order(&mut watch)?.is_some_and(|c| c.kind == ControlMsg::STOP) {
            return Ok(());
        }
        let in_run = k < spec.ticks;
        // Latest: the newest command, whichever cycle it was computed for, from this tick on.
        let mut command = (delay_ns == 0).then(|| latest(&ports.command)).flatten();
        if let Some(c) = &command {
            applied = Some(Applied { cycle: c.cycle, latency_ns: now_ns().saturating_sub(c.state_published_ns), slack_ns: 0 });
        } else if delay_ns == 0 {
            applied = None;
        }
        let state = message(engine, k, spec.tick_ns, applied, &timeliness);
        send(&ports.state, state);
        if delay_ns > 0 {
            // Scheduled: command k, and only if it was sent within the delay of the state (the
            // deadline counts from the state's stamp, so this plant's own wake-up latency is
            // not charged to the executive).
            let instant = state.published_ns + delay_ns;
            sleep_until_ns(instant);
            command = in_time(latest(&ports.command), k, instant);
            applied = command.map(|c| Applied { cycle: k, latency_ns: delay_ns, slack_ns: instant - c.published_ns });
            if applied.is_none() && in_run {
                timeliness.late(k, true);
            }
        }
        held.take_all(&ports.disturbance);
        // The draw for this hold period is published half a period ahead: it must be here.
        if in_run && !held.has(hold.in_force(k)) {
            timeliness.late(k, false);
        }
        engine.step_to(k + 1, command.as_ref().map(|c| &c.rotor_speeds), &held.at(k));
    }
    Err(ParticipantError::quiet(&watch))
}

/// Joins the run of `args`, plays the plant's part, and cleans up after dead nodes of the run.
pub fn run(args: &Args) -> Result<(), ParticipantError> {
    let run = RunId::new(&args.run)?;
    let wait = realtime::time::checked_seconds("--wait", args.wait).map_err(ParticipantError::Protocol)?;
    let joined = join(&run, Role::Plant, wait)?;
    for warning in joined.refusals() {
        realtime::diag!("plant: warning: {warning}");
    }
    let mut engine = engine_of(&joined.spec)?;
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
    let result = match joined.spec.mode {
        mode::LOCKSTEP => lockstep(&joined, &ports, &mut engine, first),
        _ => realtime(&joined, &ports, &mut engine, first),
    };
    // A killed executive leaves its node behind: whoever leaves last cleans up.
    joined.bus.clean_up_dead_nodes();
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    fn draw(cycle: u64, x: f64) -> DisturbanceMsg {
        DisturbanceMsg { seq: cycle / 100, cycle, published_ns: 0, acceleration: [x, 0.0, 0.0] }
    }

    #[test]
    fn the_disturbance_in_force_is_the_newest_drawn_at_or_before_the_cycle() {
        let mut held = HeldDisturbance::default();
        assert_eq!(held.at(5), Vec3::zeros(), "none drawn yet: calm");
        held.push(draw(0, 0.1));
        held.push(draw(100, 0.2));
        assert_eq!((held.at(99).x, held.at(100).x, held.at(150).x), (0.1, 0.2, 0.2), "the next draw, come early, waits for its cycle");
        assert!(held.has(100) && !held.has(200));
    }

    #[test]
    fn a_command_is_applied_only_for_its_own_state_and_by_its_instant() {
        let cmd = |cycle, published_ns| Some(RotorCommandMsg { cycle, published_ns, ..RotorCommandMsg::default() });
        assert!(in_time(cmd(7, 1_000), 7, 1_000).is_some());
        assert!(in_time(cmd(7, 1_001), 7, 1_000).is_none(), "late");
        assert!(in_time(cmd(6, 900), 7, 1_000).is_none(), "for the previous state");
        let mut t = Timeliness::ON_TIME;
        t.late(12, true);
        t.late(9, false);
        assert_eq!(t, Timeliness { late_commands: 1, late_disturbances: 1, diverged_at_cycle: 9 });
    }

    #[test]
    fn a_tick_orders_the_next_cycle_with_the_command_for_the_state_published() {
        let tick = |cycle| ControlMsg::tick(cycle);
        let cmd = Some(RotorCommandMsg { cycle: 4, ..RotorCommandMsg::default() });
        assert_eq!(order_of(&tick(5), Some(4), || cmd).unwrap(), Some(Order::Step(5, cmd)));
        assert_eq!(order_of(&tick(5), Some(4), || Some(RotorCommandMsg { cycle: 3, ..RotorCommandMsg::default() })).unwrap(), Some(Order::Step(5, None)), "a stale command is not applied");
        assert_eq!(order_of(&tick(0), None, || None).unwrap(), Some(Order::Step(0, None)));
        let taken = std::cell::Cell::new(false);
        let take = || {
            taken.set(true);
            cmd
        };
        assert_eq!(order_of(&tick(4), Some(4), take).unwrap(), None, "a tick for a cycle already stepped to is ignored");
        assert!(!taken.get(), "and the command queued, the order for the next step, is left for it");
        assert_eq!(order_of(&ControlMsg::stop(), Some(4), || cmd).unwrap(), Some(Order::Stop));
        assert!(order_of(&tick(7), Some(4), || cmd).is_err(), "a tick two cycles ahead is a protocol error");
    }
}
