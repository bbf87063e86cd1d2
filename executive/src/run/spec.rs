//! A run's start and end as the participants see them: the spec published until both have
//! joined, and the STOP that ends their part.

use super::Mode;
use super::flags::RunFlags;
use super::stop::Stop;
use crate::plan::Plan;
use bus::msg::{AirframeMsg, ControlMsg, JoinMsg, Role, RunSpecMsg, SensorSpecMsg, TriadMsg, mode, sensors};
use bus::port::{Pub, send};
use bus::wait::Backoff;
use bus::{Bus, Topic};
use realtime::time::now_ns;
use std::time::Duration;

/// The airframe as it crosses to the plant.
fn airframe_msg(a: &plant::Airframe) -> AirframeMsg {
    AirframeMsg {
        mass: a.mass,
        gravity: a.gravity,
        arm_length: a.arm_length,
        thrust_coeff: a.thrust_coeff,
        drag_coeff: a.drag_coeff,
        inertia: a.inertia.into(),
        motor_time_constant: a.motor_time_constant,
        rotor_speed_min: a.rotor_speed_min,
        rotor_speed_max: a.rotor_speed_max,
    }
}

fn triad_msg(t: &plant::sensors::TriadParams) -> TriadMsg {
    TriadMsg { noise_density: t.noise_density, random_walk: t.random_walk, turn_on_bias_sigma: t.turn_on_bias_sigma, range: t.range, resolution: t.resolution }
}

/// The sensors as they cross to the plant (all zeros: none).
fn sensor_spec(settings: Option<&plant::SensorSettings>) -> SensorSpecMsg {
    let Some(s) = settings else { return SensorSpecMsg::default() };
    let p = &s.position;
    let outputs = p.velocity_sigma.map_or(0, |_| sensors::FIX_VELOCITY) | p.heading_sigma.map_or(0, |_| sensors::FIX_HEADING);
    SensorSpecMsg {
        enabled: 1,
        fix_outputs: outputs,
        seed: s.seed,
        gyro: triad_msg(&s.imu.gyro),
        accel: triad_msg(&s.imu.accel),
        fix_rate_hz: p.rate_hz.unwrap_or(0.0),
        fix_position_sigma: p.position_sigma.into(),
        fix_velocity_sigma: p.velocity_sigma.unwrap_or_default().into(),
        fix_heading_sigma: p.heading_sigma.unwrap_or(0.0),
        fix_latency_s: p.latency_s,
    }
}

/// Everything a participant needs to play its part in `plan` flown in `mode`.
pub fn run_spec(plan: &Plan, mode: Mode) -> RunSpecMsg {
    let f = &plan.flight;
    let p = &plan.realtime.participants;
    RunSpecMsg {
        mode: match mode {
            Mode::Lockstep => mode::LOCKSTEP,
            Mode::Realtime => mode::REALTIME,
        },
        disturbance_enabled: u32::from(f.disturbance.enabled),
        tick_ns: u64::from(f.minor_us()) * 1000,
        ticks: f.ticks,
        integration_step_s: f.vehicle.integration_step_s,
        airframe: airframe_msg(&f.vehicle.airframe),
        start_position: f.scenario.start.into(),
        disturbance_amplitude: f.disturbance.amplitude,
        disturbance_seed: f.disturbance.seed,
        disturbance_hold_ticks: f.disturbance.hold.hold_ticks() as u32,
        participant_priority: p.priority.map_or(0, i32::from),
        participant_cpu: p.cpu.map_or(RunSpecMsg::NO_CPU, |c| c as i32),
        lock_memory: u32::from(p.lock_memory),
        executive_silence_ms: plan.guards.executive_silence_ms,
        command_timeout_ticks: f.vehicle.command_timeout_ticks as u32,
        _pad: 0,
        actuation_delay_s: f.vehicle.actuation_delay_s,
        spin_ns: p.spin_ns,
        sensors: sensor_spec(f.sensors.as_ref()),
    }
}

/// Publishes the spec until both participants have announced themselves.
pub fn await_participants(bus: &Bus, spec: RunSpecMsg, flags: &RunFlags, timeout: Duration) -> Result<Vec<JoinMsg>, String> {
    let spec_out = bus.publisher::<RunSpecMsg>(Topic::RunSpec).map_err(|e| e.to_string())?;
    let joins = bus.subscriber::<JoinMsg>(Topic::Join).map_err(|e| e.to_string())?;
    let mut joined: Vec<JoinMsg> = Vec::new();
    let mut backoff = Backoff::new(timeout);
    let mut next_spec = 0;
    loop {
        if now_ns() >= next_spec {
            send(&spec_out, spec);
            next_spec = now_ns() + 10_000_000;
        }
        while let Ok(Some(j)) = joins.receive() {
            if !joined.iter().any(|k| k.role == j.role) {
                joined.push(*j);
            }
        }
        if joined.len() == 2 {
            return Ok(joined);
        }
        if let Err(Stop::ParticipantLost { participant, .. }) = flags.check(0) {
            return Err(format!("the {} ended before joining the run", participant.name()));
        }
        if flags.disturbance_lost().is_some() {
            return Err("the disturbance ended before joining the run".into());
        }
        if flags.signal.load(std::sync::atomic::Ordering::Relaxed) {
            return Err("interrupted while waiting for the participants".into());
        }
        if !backoff.pause() {
            let missing: Vec<&str> = [Role::Plant, Role::Disturbance].iter().filter(|r| !joined.iter().any(|j| j.role == **r as u32)).map(|r| r.name()).collect();
            return Err(format!("{} did not join run `{}` within {timeout:?}", missing.join(" and "), bus.run()));
        }
    }
}

/// Tells the participants admitted (`[plant, disturbance]` pids) that the run is over.
pub fn stop_participants(control: &Pub<ControlMsg>, admitted: [u32; 2]) {
    for _ in 0..3 {
        send(control, ControlMsg::stop().admitting(admitted));
    }
}
