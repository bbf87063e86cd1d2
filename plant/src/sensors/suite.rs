//! The sensor suite of one vehicle: an IMU on every tick and a position sensor at its own rate,
//! all noise derived from one run seed. This is the one call a plant loop makes per tick.

use super::{
    error::SensorConfigError,
    imu::{Imu, ImuParams, ImuSample},
    position::{PositionSample, PositionSensor, PositionSensorParams},
    truth::ImuTruth,
};
use crate::{Airframe, PlantState, Vec3};

/// What the sensors deliver on one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorReadings {
    /// The IMU sample of this tick.
    pub imu: ImuSample,
    /// The position sample that became available on this tick (taken `latency` ticks ago), if any.
    pub position: Option<PositionSample>,
}

/// An IMU and a position sensor on one tick, seeded together.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorSuite {
    imu: Imu,
    position: PositionSensor,
}

impl SensorSuite {
    /// The suite for a tick of `dt` seconds; each sensor draws from its own stream of `seed`.
    pub fn new(imu: &ImuParams, position: &PositionSensorParams, seed: u64, dt: f64) -> Result<Self, SensorConfigError> {
        Ok(Self { imu: Imu::new(imu, seed, dt)?, position: PositionSensor::new(position, seed, dt)? })
    }

    /// Tick `cycle`: `state` is the true state at `cycle · dt`, before the plant steps over the
    /// tick, and `disturbance` the disturbance acceleration (m/s², NED) held over it.
    #[inline]
    pub fn step(&mut self, cycle: u64, airframe: &Airframe, state: &PlantState, disturbance: &Vec3) -> SensorReadings {
        let truth = ImuTruth::from_plant(airframe, state, disturbance);
        SensorReadings { imu: self.imu.sample(cycle, &truth), position: self.position.step(cycle, state) }
    }

    pub fn imu(&self) -> &Imu {
        &self.imu
    }

    pub fn position(&self) -> &PositionSensor {
        &self.position
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{
        Quadrotor,
        sensors::presets::{imu_preset, position_preset},
    };

    #[test]
    fn a_hovering_plant_reads_minus_g_and_its_own_position_late() {
        let a = Airframe::default();
        let start = PlantState::hovering_at(Vec3::new(1.0, 2.0, -3.0), &a);
        let mut plant = Quadrotor::new(a, start, 1e-3);
        let mut sut =
            SensorSuite::new(&imu_preset("px4-iris").unwrap(), &position_preset("gnss").unwrap(), 11, 1e-3).unwrap();
        let (mut accel, mut fixes) = (Vec3::zeros(), 0);
        let n = 2000;
        for k in 0..n {
            let r = sut.step(k, &a, plant.state(), &Vec3::zeros());
            accel += r.imu.accel;
            if let Some(p) = r.position {
                assert_eq!(k, p.cycle + 100);
                assert!((p.position - start.position).amax() < 3.0, "0.5 m σ");
                fixes += 1;
            }
            plant.step(&[a.hover_rotor_speed(); 4], &Vec3::zeros(), 1e-3);
        }
        let mean = accel / n as f64 - sut.imu().accel_bias();
        assert!((mean - Vec3::new(0.0, 0.0, -a.gravity)).amax() < 0.01, "{mean:?}");
        assert_eq!(fixes, 19, "samples at 0, 100, …, 1800 delivered by tick 1999");
    }

    #[test]
    fn the_sensors_hold_no_heap_memory() {
        // No drop glue means no Vec, Box or String inside: the latency queue is an inline array
        // and sampling takes `&mut self` and returns `Copy` values, so no sample allocates.
        assert!(!std::mem::needs_drop::<SensorSuite>());
        assert!(!std::mem::needs_drop::<SensorReadings>());
    }

    #[test]
    fn the_imu_and_the_position_sensor_do_not_share_a_stream() {
        // Turning the position sensor's noise on leaves the IMU's samples as they were.
        let a = Airframe::default();
        let s = PlantState::hovering_at(Vec3::zeros(), &a);
        let imu = imu_preset("px4-iris").unwrap();
        let mut quiet = SensorSuite::new(&imu, &PositionSensorParams::default(), 5, 1e-3).unwrap();
        let mut noisy = SensorSuite::new(&imu, &position_preset("mocap").unwrap(), 5, 1e-3).unwrap();
        for k in 0..100 {
            assert_eq!(quiet.step(k, &a, &s, &Vec3::zeros()).imu, noisy.step(k, &a, &s, &Vec3::zeros()).imu);
        }
    }
}
