//! The executive's tasks over iceoryx2, and the monitor that feeds the flight sinks.
//!
//! Each task has its own ports, as a task on a flight computer would: the position task reads
//! the plant state and publishes the attitude setpoint; the attitude task reads the state and the
//! setpoint and publishes the rotor command. Both delegate to the same pure cores as the
//! in-process loop ([`PositionCore`], [`AttitudeCore`]), fed the same values, so a lockstep run
//! reproduces it bit for bit. The monitor runs after the tasks of each frame (it is not a task):
//! it drains every new state into the flight sinks and watches the plant's liveness.

use super::flags::RunFlags;
use crate::dispatch::{LostReason, Stop, TaskSet};
use crate::flight::{AttitudeCore, Control, FlightSink, PositionCore, Sample};
use crate::plan::{ATTITUDE_TASK, POSITION_TASK, Plan};
use crate::schedule::TaskId;
use crate::timing::LatencyHistogram;
use bus::msg::{AttitudeSetpointMsg, DisturbanceMsg, NO_CYCLE, PlantStateMsg, ReferenceMsg, RotorCommandMsg};
use bus::port::{Pub, Sub, latest, send};
use bus::time::now_ns;
use controllers::{AttitudeSetpoint, PositionOutput};
use nalgebra::{Quaternion, UnitQuaternion};
use plant::{PlantState, Vec3, Vec4};
use std::sync::Arc;

/// The plant state carried by a sample, bit for bit (the quaternion is not renormalised).
#[inline]
pub fn plant_state(m: &PlantStateMsg) -> PlantState {
    let [x, y, z, w] = m.attitude;
    PlantState {
        position: Vec3::from(m.position),
        velocity: Vec3::from(m.velocity),
        attitude: UnitQuaternion::new_unchecked(Quaternion::new(w, x, y, z)),
        body_rates: Vec3::from(m.body_rates),
        rotor_speeds: Vec4::from(m.rotor_speeds),
    }
}

/// The ports the tasks and the monitor own.
#[derive(Debug)]
pub struct TaskPorts {
    pub position_state: Sub<PlantStateMsg>,
    pub setpoint_out: Pub<AttitudeSetpointMsg>,
    pub reference_out: Pub<ReferenceMsg>,
    pub attitude_state: Sub<PlantStateMsg>,
    pub setpoint_in: Sub<AttitudeSetpointMsg>,
    pub command_out: Pub<RotorCommandMsg>,
    pub monitor_state: Sub<PlantStateMsg>,
    pub monitor_disturbance: Sub<DisturbanceMsg>,
}

/// Counters the monitor keeps.
#[derive(Debug, Clone, Default)]
pub struct MonitorStats {
    /// From the plant publishing state k to the plant taking the command computed from it.
    pub sensor_to_actuator: LatencyHistogram,
    /// From the plant publishing state k to the attitude task sending the command for it.
    pub state_to_command: LatencyHistogram,
    /// States the monitor saw, and the newest cycle among them.
    pub states: u64,
    pub newest_cycle: Option<u64>,
    /// Attitude releases that found no state newer than the previous frame's.
    pub stale_inputs: u64,
    /// Samples that could not be sent.
    pub send_failures: u64,
    /// Setpoints and rotor commands sent (their sequence numbers).
    pub position_outputs: u64,
    pub commands: u64,
}

#[derive(Debug)]
pub struct ExecutiveTasks<S: FlightSink> {
    position: PositionCore,
    attitude: AttitudeCore,
    ports: TaskPorts,
    sink: S,
    flags: Arc<RunFlags>,
    /// Real time: how long the plant may stay silent (0 in lockstep, where the clock watches).
    silence_ns: u64,
    position_input: Option<PlantStateMsg>,
    attitude_input: Option<PlantStateMsg>,
    last_position: Option<(u64, PositionOutput)>,
    last_command: Option<(u64, [f64; 4], bool, AttitudeSetpoint)>,
    disturbance: Vec3,
    last_new_state_ns: u64,
    pub stats: MonitorStats,
}

impl<S: FlightSink> ExecutiveTasks<S> {
    pub fn new(plan: &Plan, ports: TaskPorts, sink: S, flags: Arc<RunFlags>, silence_ns: u64) -> Self {
        Self {
            position: PositionCore::new(plan),
            attitude: AttitudeCore::new(plan),
            ports,
            sink,
            flags,
            silence_ns,
            position_input: None,
            attitude_input: None,
            last_position: None,
            last_command: None,
            disturbance: Vec3::zeros(),
            last_new_state_ns: now_ns(),
            stats: MonitorStats::default(),
        }
    }

    pub fn into_sink(self) -> (S, MonitorStats) {
        (self.sink, self.stats)
    }

    fn run_position(&mut self) {
        if let Some(s) = latest(&self.ports.position_state) {
            self.position_input = Some(s);
        }
        let Some(input) = self.position_input else { return };
        let state = plant_state(&input);
        let reference = self.position.reference_at(input.cycle);
        let out = self.position.step(&state, &reference);
        let sp = out.setpoint;
        let seq = self.stats.position_outputs;
        self.stats.position_outputs += 1;
        let msg = AttitudeSetpointMsg {
            seq,
            cycle: input.cycle,
            published_ns: now_ns(),
            thrust: sp.thrust,
            roll: sp.roll,
            pitch: sp.pitch,
            yaw: sp.yaw,
            sliding: out.sliding.into(),
            accel_cmd: out.accel_cmd.into(),
        };
        let flown = ReferenceMsg {
            seq,
            cycle: input.cycle,
            time_ns: input.time_ns,
            state_published_ns: input.published_ns,
            position: reference.position.into(),
            velocity: reference.velocity.into(),
            acceleration: reference.acceleration.into(),
            yaw: reference.yaw,
        };
        if !send(&self.ports.setpoint_out, msg) | !send(&self.ports.reference_out, flown) {
            self.stats.send_failures += 1;
        }
        self.last_position = Some((input.cycle, out));
    }

    fn run_attitude(&mut self) {
        match latest(&self.ports.attitude_state) {
            Some(s) => self.attitude_input = Some(s),
            None => self.stats.stale_inputs += 1,
        }
        if let Some(sp) = latest(&self.ports.setpoint_in) {
            self.attitude.set_setpoint(AttitudeSetpoint { thrust: sp.thrust, roll: sp.roll, pitch: sp.pitch, yaw: sp.yaw });
        }
        let Some(input) = self.attitude_input else { return };
        let mix = self.attitude.step(&plant_state(&input));
        let published_ns = now_ns();
        self.stats.state_to_command.record(published_ns.saturating_sub(input.published_ns));
        let msg = RotorCommandMsg {
            seq: self.stats.commands,
            cycle: input.cycle,
            state_published_ns: input.published_ns,
            published_ns,
            rotor_speeds: mix.rotor_speeds,
            saturated: u32::from(mix.saturated),
            _pad: 0,
        };
        self.stats.commands += 1;
        if !send(&self.ports.command_out, msg) {
            self.stats.send_failures += 1;
        }
        self.last_command = Some((input.cycle, mix.rotor_speeds, mix.saturated, *self.attitude.setpoint()));
    }

    /// Drains new states into the flight sinks; the final call after the last frame picks up the
    /// last state.
    pub fn monitor(&mut self, frame: u64) -> Result<(), Stop> {
        self.flags.frame.store(frame, std::sync::atomic::Ordering::Relaxed);
        if let Some(d) = latest(&self.ports.monitor_disturbance) {
            self.disturbance = Vec3::from(d.acceleration);
        }
        let mut got_new = false;
        while let Ok(Some(sample)) = self.ports.monitor_state.receive() {
            let m = *sample;
            got_new = true;
            self.stats.states += 1;
            self.stats.newest_cycle = Some(m.cycle);
            if m.applied_command_cycle != NO_CYCLE {
                self.stats.sensor_to_actuator.record(m.applied_command_latency_ns);
            }
            let control = self.last_command.filter(|c| c.0 == m.cycle).map(|(_, rotor_command, saturated, setpoint)| Control {
                position: self.last_position.filter(|p| p.0 == m.cycle).map(|p| p.1),
                setpoint,
                rotor_command,
                mixer_saturated: saturated,
                disturbance: self.disturbance,
            });
            let state = plant_state(&m);
            let reference = self.position.reference_at(m.cycle);
            let t = self.position.time_of(m.cycle);
            self.sink.record(&Sample { tick: m.cycle, t, state: &state, reference: &reference, control: control.as_ref() });
        }
        let now = now_ns();
        if got_new {
            self.last_new_state_ns = now;
        } else if self.silence_ns > 0 && now - self.last_new_state_ns > self.silence_ns {
            let for_ms = ((now - self.last_new_state_ns) / 1_000_000) as u32;
            return Err(Stop::ParticipantLost { participant: "plant", reason: LostReason::Silent { for_ms }, cycle: frame });
        }
        self.flags.check(frame)
    }
}

impl<S: FlightSink> TaskSet for ExecutiveTasks<S> {
    #[inline]
    fn run(&mut self, task: TaskId, _frame: u64) {
        match task {
            POSITION_TASK => self.run_position(),
            ATTITUDE_TASK => self.run_attitude(),
            _ => {}
        }
    }

    fn end_frame(&mut self, frame: u64) -> Result<(), Stop> {
        self.monitor(frame)
    }
}
