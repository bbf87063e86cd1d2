//! The plant as every way of running steps it: the rigid body behind its ESCs, one tick at a
//! time, with the command computed from the state at the tick's start taking effect a fixed
//! delay into the tick (the previous command holds until then).
//!
//! The in-process flight, the `plant` participant in lockstep and in real time all step through
//! [`PlantEngine::step_to`], so the order of the operations (the ESCs' receive and output, the
//! switching RK4 step) is written once, and the three fly the same trajectory bit for bit from
//! the same commands. The sensors, when a run has them, are sampled here too
//! ([`PlantEngine::sense`]), so the in-process flight and the participant draw the same noise.

use crate::sensors::{ImuParams, PositionSensorParams, SensorConfigError, SensorReadings, SensorSuite};
use crate::{Airframe, Esc, PlantState, Quadrotor, Vec3};

/// The sensors a run flies with: their parameters and the seed of their noise.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorSettings {
    pub imu: ImuParams,
    pub position: PositionSensorParams,
    pub seed: u64,
}

/// The plant's timing and its ESCs' timeout, as a run sets them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantTiming {
    /// The tick (s).
    pub dt: f64,
    /// How far into a tick the tick's command takes effect (s; 0: at once).
    pub actuation_delay_s: f64,
    /// Ticks without a fresh command after which the ESCs cut the rotors (0: never).
    pub command_timeout_ticks: u64,
}

/// A plant in flight.
#[derive(Debug, Clone)]
pub struct PlantEngine {
    quad: Quadrotor,
    esc: Esc,
    /// What the ESCs put out over the previous tick: in force for the first
    /// `actuation_delay_s` of the next one.
    before: [f64; 4],
    timing: PlantTiming,
    /// The disturbance held over the last step: in force up to the newest state's instant.
    disturbance: Vec3,
    sensors: Option<SensorSuite>,
}

impl PlantEngine {
    /// Hovering at rest at `start`, the ESCs holding the hover speed.
    pub fn new(airframe: Airframe, start: Vec3, integration_step_s: f64, timing: PlantTiming) -> Self {
        let hover = airframe.hover_rotor_speed();
        let mut esc = Esc::new([hover; 4], timing.command_timeout_ticks);
        let before = esc.output(0);
        let state = PlantState::hovering_at(start, &airframe);
        Self { quad: Quadrotor::new(airframe, state, integration_step_s), esc, before, timing, disturbance: Vec3::zeros(), sensors: None }
    }

    /// This plant with `settings`' sensors, sampled on its own tick.
    pub fn with_sensors(mut self, settings: &SensorSettings) -> Result<Self, SensorConfigError> {
        self.sensors = Some(SensorSuite::new(&settings.imu, &settings.position, settings.seed, self.timing.dt)?);
        Ok(self)
    }

    /// The sensors' readings at the newest state, tick `cycle` (`None`: a plant without sensors).
    /// Called once per tick, for every tick, in order. The accelerometer reads the force in
    /// force up to that instant: the disturbance held over the step that led to it (none at
    /// tick 0), so a reading never waits for the draw made at its own tick, in any mode.
    #[inline]
    pub fn sense(&mut self, cycle: u64) -> Option<SensorReadings> {
        let sensors = self.sensors.as_mut()?;
        Some(sensors.step(cycle, self.quad.airframe(), self.quad.state(), &self.disturbance))
    }

    /// Steps from tick `n − 1` to tick `n` (n ≥ 1), with the command computed from state `n − 1`
    /// if one came in time (otherwise the ESCs hold the last one until they time out) and the
    /// disturbance in force at `n − 1`.
    #[inline]
    pub fn step_to(&mut self, n: u64, command: Option<&[f64; 4]>, disturbance: &Vec3) {
        if let Some(c) = command {
            self.esc.receive(n, *c);
        }
        let after = self.esc.output(n);
        self.quad.step_switching(&self.before, &after, disturbance, self.timing.actuation_delay_s, self.timing.dt);
        self.before = after;
        self.disturbance = *disturbance;
    }

    pub fn state(&self) -> &PlantState {
        self.quad.state()
    }

    pub fn esc(&self) -> &Esc {
        &self.esc
    }

    pub fn airframe(&self) -> &Airframe {
        self.quad.airframe()
    }

    pub fn timing(&self) -> PlantTiming {
        self.timing
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn engine(delay: f64) -> PlantEngine {
        PlantEngine::new(Airframe::default(), Vec3::zeros(), 0.001, PlantTiming { dt: 0.001, actuation_delay_s: delay, command_timeout_ticks: 3 })
    }

    #[test]
    fn a_step_is_the_switching_step_of_the_held_and_the_new_command() {
        let mut sut = engine(0.0002);
        let hover = Airframe::default().hover_rotor_speed();
        let mut quad = Quadrotor::new(Airframe::default(), PlantState::hovering_at(Vec3::zeros(), &Airframe::default()), 0.001);
        let wind = Vec3::new(0.1, 0.0, 0.0);
        let cmd = [hover + 10.0; 4];
        sut.step_to(1, Some(&cmd), &wind);
        quad.step_switching(&[hover; 4], &cmd, &wind, 0.0002, 0.001);
        assert_eq!(sut.state(), quad.state(), "bit for bit");
        sut.step_to(2, None, &wind);
        quad.step_switching(&cmd, &cmd, &wind, 0.0002, 0.001);
        assert_eq!(sut.state(), quad.state(), "a missing command holds the last");
    }

    #[test]
    fn commands_that_stop_coming_cut_the_rotors_after_the_timeout() {
        let mut sut = engine(0.0);
        sut.step_to(1, Some(&[600.0; 4]), &Vec3::zeros());
        for n in 2..=5 {
            sut.step_to(n, None, &Vec3::zeros());
        }
        assert_eq!(sut.esc().timed_out_ticks, 1, "4 ticks after the last command, cut");
    }

    #[test]
    fn sensing_is_seeded_and_reads_the_disturbance_of_the_step_that_led_here() {
        let settings = SensorSettings { imu: crate::sensors::imu_preset("px4-iris").unwrap(), position: PositionSensorParams::default(), seed: 3 };
        let mut a = engine(0.0).with_sensors(&settings).unwrap();
        let mut b = engine(0.0).with_sensors(&settings).unwrap();
        assert!(engine(0.0).sense(0).is_none(), "no sensors, no readings");
        let (r0, _) = (a.sense(0).unwrap(), b.sense(0));
        assert_eq!(r0.imu.cycle, 0);
        let wind = Vec3::new(2.0, 0.0, 0.0);
        a.step_to(1, None, &wind);
        b.step_to(1, None, &Vec3::zeros());
        let (ra, rb) = (a.sense(1).unwrap(), b.sense(1).unwrap());
        assert_eq!(ra.imu.cycle, 1);
        assert!((ra.imu.accel.x - rb.imu.accel.x - 2.0).abs() < 0.05, "the wind of the step is felt: {ra:?} {rb:?}");
        let mut c = engine(0.0).with_sensors(&SensorSettings { seed: 4, ..settings }).unwrap();
        assert_ne!(c.sense(0).unwrap().imu, r0.imu, "another seed, other noise");
    }
}
