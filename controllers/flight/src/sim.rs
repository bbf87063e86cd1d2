//! The in-process world: the flight's tasks over a plant stepped in memory, in virtual time,
//! through the same dispatcher and table as every run. The reference answer that a lockstep run
//! reproduces bit for bit, and the engine of `sim`, `reproduce` and the replays.
//!
//! A tick, as [`SimClock::release`] and the task set take it:
//!
//! 1. the plant steps from n − 1 to n with the command computed from state n − 1 (if one was
//!    sent: the ESCs hold the last otherwise) and the disturbance in force at n − 1, the command
//!    taking effect the actuation delay into the tick;
//! 2. on a disturbance tick, the next draw is made (in force from n);
//! 3. state n is published; the frame's tasks run on it in the table's order (position before
//!    attitude where both are due);
//! 4. the monitor records state n with what the controllers did with it.
//!
//! After the last frame one more release delivers the final state. No wall clock enters;
//! nothing allocates in the cycle.
//!
//! With a [`CommandDelay`] of m whole ticks ([`SimIo::delayed`]), step 1 applies the command
//! computed from state n − 1 − m instead, through a delay line sized before the first tick: what
//! `executive margin` flies to find how much more delay the flight takes.

use crate::io::{CommandSample, DisturbanceSample, FlightIo, NO_CYCLE, Seen, SetpointSample, StateSample, StateSource};
use crate::plan::FlightPlan;
use plant::{DisturbanceHold, DisturbanceModel, PlantEngine, PlantTiming, Vec3};
use scheduling::{Clock, VirtualTime};
use std::convert::Infallible;

/// The plant, the disturbance and the channels between the tasks, in memory.
#[derive(Debug, Clone)]
pub struct SimIo {
    time: VirtualTime,
    engine: PlantEngine,
    tick_ns: u64,
    model: Option<DisturbanceModel>,
    hold: DisturbanceHold,
    in_force: Vec3,
    draw: Option<DisturbanceSample>,
    /// The newest state, how many were published (for the readers' [`Seen`]), and whether the
    /// monitor has recorded it.
    state: Option<StateSample>,
    published: u64,
    unrecorded: bool,
    command: Option<CommandSample>,
    /// The commands on their way to the ESCs (empty: none, the plan's own timing).
    in_transit: DelayLine,
}

/// When the commands take effect: `ticks` whole ticks late, then `into_tick_s` into the tick (the
/// plant's actuation delay). The plan's own timing is 0 ticks and its actuation delay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandDelay {
    pub ticks: usize,
    pub into_tick_s: f64,
}

impl CommandDelay {
    /// The plan's own timing: [`SimIo::delayed`] with it is [`SimIo::new`], bit for bit.
    pub fn none(plan: &FlightPlan) -> Self {
        Self { ticks: 0, into_tick_s: plan.vehicle.actuation_delay_s }
    }

    /// The plan's actuation delay plus `extra_ns`, as D = m·tick + r with 0 ≤ r < tick. Whole
    /// nanoseconds, so that no rounding makes `extra_ns = 0` differ from [`Self::none`].
    pub fn extra(plan: &FlightPlan, extra_ns: u64) -> Self {
        let tick_ns = u64::from(plan.minor_us()) * 1000;
        let own_ns = (plan.vehicle.actuation_delay_s * 1e9).round() as u64;
        let total_ns = own_ns + extra_ns;
        let into_ns = total_ns % tick_ns;
        let into_tick_s = if into_ns == own_ns { plan.vehicle.actuation_delay_s } else { into_ns as f64 * 1e-9 };
        Self { ticks: (total_ns / tick_ns) as usize, into_tick_s }
    }
}

/// Commands in transit: each leaves `len` ticks after it entered. Primed with the hover command
/// the ESCs start on, as if the link had carried it before the flight began, so the ESCs' timeout
/// counts the commands the flight lost and not the line's latency: a delayed command is still a
/// command received. A command never sent (a dropped frame) travels as a gap.
#[derive(Debug, Clone)]
struct DelayLine {
    slots: Vec<Option<CommandSample>>,
}

impl DelayLine {
    fn new(len: usize, primed: [f64; 4]) -> Self {
        let hover = CommandSample { seq: 0, cycle: NO_CYCLE, state_published_ns: 0, published_ns: 0, rotor_speeds: primed, saturated: false };
        Self { slots: vec![Some(hover); len] }
    }

    /// `entering` goes in on the step to tick `n` (n ≥ 1); out comes what went in `len` steps
    /// earlier.
    #[inline]
    fn pass(&mut self, n: u64, entering: Option<CommandSample>) -> Option<CommandSample> {
        if self.slots.is_empty() {
            return entering;
        }
        let slot = (n % self.slots.len() as u64) as usize;
        std::mem::replace(&mut self.slots[slot], entering)
    }
}

impl SimIo {
    pub fn new(plan: &FlightPlan) -> Self {
        Self::delayed(plan, CommandDelay::none(plan))
    }

    /// The world of `plan` with its commands taking effect `delay` after their state.
    pub fn delayed(plan: &FlightPlan, delay: CommandDelay) -> Self {
        let d = &plan.disturbance;
        let timing = PlantTiming { actuation_delay_s: delay.into_tick_s, ..plan.plant_timing() };
        let tick_ns = u64::from(plan.minor_us()) * 1000;
        Self {
            time: VirtualTime::default(),
            engine: engine_of(plan, timing),
            tick_ns,
            model: d.enabled.then(|| DisturbanceModel::new(d.seed, d.amplitude)),
            hold: d.hold,
            in_force: Vec3::zeros(),
            draw: None,
            state: None,
            published: 0,
            unrecorded: false,
            command: None,
            in_transit: DelayLine::new(delay.ticks, [plan.vehicle.airframe.hover_rotor_speed(); 4]),
        }
    }

    /// Steps the world to tick `n` (steps 1–3 of the module header).
    fn step_to(&mut self, n: u64) {
        let sent = self.command.take();
        let command = if n > 0 { self.in_transit.pass(n, sent) } else { sent };
        if n > 0 {
            self.engine.step_to(n, command.as_ref().map(|c| &c.rotor_speeds), &self.in_force);
        }
        if self.hold.draws_at(n) {
            // Disabled, the draws are zeros on the same cycles, as the generator's are.
            self.in_force = self.model.as_mut().map_or_else(Vec3::zeros, DisturbanceModel::draw);
            self.draw = Some(DisturbanceSample { cycle: n, acceleration: self.in_force.into() });
        }
        let applied = command.filter(|_| n > 0);
        let latency_ns = self.in_transit.slots.len() as u64 * self.tick_ns + (self.engine.timing().actuation_delay_s * 1e9).round() as u64;
        self.state = Some(sample_of(&mut self.engine, n, self.tick_ns, self.time.now_ns, applied.map(|c| (c.cycle, latency_ns))));
        self.published += 1;
        self.unrecorded = true;
    }
}

/// The plant of `plan`, hovering at its start, with its sensors. The plan was validated, so
/// building them cannot fail.
pub(crate) fn engine_of(plan: &FlightPlan, timing: PlantTiming) -> PlantEngine {
    let v = &plan.vehicle;
    let engine = PlantEngine::new(v.airframe, plan.scenario.start, v.integration_step_s, timing);
    match &plan.sensors {
        Some(s) => engine.with_sensors(s).expect("the plan's sensors were validated"),
        None => engine,
    }
}

/// State `n` of `engine` as the tasks read it, published at `published_ns`, with the cycle of
/// the command applied over the step that led to it and its latency (ns); its sensors sampled
/// (once a tick, in order).
pub(crate) fn sample_of(engine: &mut PlantEngine, n: u64, tick_ns: u64, published_ns: u64, applied: Option<(u64, u64)>) -> StateSample {
    let sensors = engine.sense(n);
    let esc = engine.esc();
    StateSample {
        cycle: n,
        time_ns: n * tick_ns,
        published_ns,
        state: *engine.state(),
        applied_command_cycle: applied.map_or(NO_CYCLE, |a| a.0),
        applied_command_latency_ns: applied.map_or(0, |a| a.1),
        applied_command_slack_ns: 0,
        late_commands: 0,
        late_disturbances: 0,
        diverged_at_cycle: NO_CYCLE,
        esc_timed_out_ticks: esc.timed_out_ticks,
        esc_non_finite_commands: esc.non_finite_commands,
        sensors,
    }
}

impl AsRef<VirtualTime> for SimIo {
    fn as_ref(&self) -> &VirtualTime {
        &self.time
    }
}

impl StateSource for SimIo {
    #[inline]
    fn newest_state(&mut self, seen: &mut Seen) -> Option<StateSample> {
        if seen.0 == self.published {
            return None;
        }
        seen.0 = self.published;
        self.state
    }
}

impl FlightIo for SimIo {
    type Stop = Infallible;

    #[inline]
    fn take_unrecorded_state(&mut self, _up_to: u64) -> Option<StateSample> {
        std::mem::take(&mut self.unrecorded).then_some(self.state).flatten()
    }

    #[inline]
    fn take_disturbance(&mut self) -> Option<DisturbanceSample> {
        self.draw.take()
    }

    #[inline]
    fn publish_setpoint(&mut self, _setpoint: &SetpointSample) -> bool {
        true
    }

    #[inline]
    fn send_command(&mut self, command: &CommandSample) -> bool {
        self.command = Some(*command);
        true
    }

    #[inline]
    fn now_ns(&self) -> u64 {
        self.time.now_ns
    }

    #[inline]
    fn end_frame(&mut self, _frame: u64) -> Result<(), Infallible> {
        Ok(())
    }
}

/// The in-process clock: frame n is released at n minor frames of virtual time, once the world
/// has stepped to it.
#[derive(Debug, Clone, Copy)]
pub struct SimClock {
    minor_ns: u64,
}

impl SimClock {
    pub fn new(plan: &FlightPlan) -> Self {
        Self { minor_ns: u64::from(plan.minor_us()) * 1000 }
    }
}

impl Clock<SimIo> for SimClock {
    type Stop = Infallible;

    #[inline]
    fn release(&mut self, frame: u64, io: &mut SimIo) -> Result<u64, Infallible> {
        let at = frame * self.minor_ns;
        io.time.now_ns = at;
        io.step_to(frame);
        Ok(at)
    }

    fn nominal(&self, _frame: u64) -> Option<u64> {
        None
    }

    #[inline]
    fn now(&self, io: &SimIo) -> u64 {
        io.time.now_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn command(cycle: u64) -> Option<CommandSample> {
        Some(CommandSample { seq: cycle, cycle, state_published_ns: 0, published_ns: 0, rotor_speeds: [cycle as f64; 4], saturated: false })
    }

    #[test]
    fn a_delay_line_hands_each_command_on_its_length_later_and_a_gap_as_a_gap() {
        let mut sut = DelayLine::new(2, [400.0; 4]);
        let out: Vec<Option<u64>> = [command(0), command(1), None, command(3), command(4), command(5)].into_iter().enumerate().map(|(i, c)| sut.pass(i as u64 + 1, c).map(|c| c.cycle)).collect();
        assert_eq!(out, [Some(NO_CYCLE), Some(NO_CYCLE), Some(0), Some(1), None, Some(3)], "primed with the hover command, then two ticks late");
        let mut none = DelayLine::new(0, [400.0; 4]);
        assert_eq!(none.pass(1, command(7)), command(7), "no length, no delay");
    }
}
