//! Named sensor parameter sets, so a configuration can say `imu = "px4-iris"` and a report can
//! name what it flew with. Every number says where it comes from; the assumptions are marked.
//!
//! * `"ideal"`: no errors (the defaults).
//! * `"px4-iris"`: the IMU of PX4 SITL's gazebo-classic iris — the `rotors_gazebo_imu_plugin`
//!   block of `models/iris/iris.sdf.jinja` in PX4/PX4-SITL_gazebo-classic (gyroscopeNoiseDensity
//!   0.00018665, gyroscopeRandomWalk 3.8785e-05, gyroscopeTurnOnBiasSigma 0.0087,
//!   accelerometerNoiseDensity 0.00186, accelerometerRandomWalk 0.006,
//!   accelerometerTurnOnBiasSigma 0.196). The random walks and turn-on σ are the plugin's own
//!   defaults (`include/gazebo_imu_plugin.h`, "for use with ADIS16448": 2 × 4 °/h/√h,
//!   2 × 3.0e-3 m/s³/√Hz, 0.5 °/s, 20 mg); the noise densities are the iris model's. The plugin
//!   neither saturates nor quantises, so neither does the preset; its bias correlation times
//!   (1000 s, 300 s) become a pure random walk here (see [`super::imu`]).
//! * `"icm-42688-p"`: TDK InvenSense ICM-42688-P datasheet (DS-000347), low-noise mode — gyro
//!   rate noise spectral density 0.0028 °/s/√Hz, accelerometer noise spectral density 70 µg/√Hz
//!   (the headline figure), full scale ±2000 °/s and ±16 g, 16-bit output:
//!   16.4 LSB/(°/s) and 2048 LSB/g. The range is the largest code, 32767 LSB (1998 °/s,
//!   15.9995 g): the nominal ±2000 °/s at 16.4 LSB/(°/s) would need code 32800. `g` for the
//!   datasheet's units is standard gravity, 9.80665 m/s². Assumptions, not from the datasheet
//!   (which gives tolerance bounds, not σ, and no random walk): turn-on bias σ 0.5 °/s and 20 mg,
//!   the gazebo plugin's defaults; random walks the ADIS16448 figures that plugin header doubles
//!   (4 °/h/√h = 1.9393e-5 rad/s²/√Hz, 3.0e-3 m/s³/√Hz), half the iris figures. Measure a real
//!   unit with [`super::allan`] before trusting them.
//! * Position `"mocap"`: 100 Hz, 1 mm per axis, 1 ms latency (one tick at 1 kHz), heading σ 0.1°
//!   (assumed for a marker-based system), no velocity output.
//! * Position `"gnss"`: 10 Hz, 0.5 m per axis, 100 ms latency, velocity σ 0.1 m/s per axis
//!   (assumed, the order of a u-blox M8/M9 speed accuracy), no heading.

use super::{imu::ImuParams, imu::TriadParams, position::PositionSensorParams};
use crate::Vec3;

/// The IMU presets [`imu_preset`] knows, for error messages and help.
pub const IMU_PRESETS: [&str; 3] = ["ideal", "px4-iris", "icm-42688-p"];

/// The position-sensor presets [`position_preset`] knows.
pub const POSITION_PRESETS: [&str; 3] = ["ideal", "mocap", "gnss"];

const DEG: f64 = std::f64::consts::PI / 180.0;
const STANDARD_GRAVITY: f64 = 9.80665;

/// The IMU parameters named `name`, or `None` for a name not in [`IMU_PRESETS`].
pub fn imu_preset(name: &str) -> Option<ImuParams> {
    match name {
        "ideal" => Some(ImuParams::default()),
        "px4-iris" => Some(ImuParams {
            gyro: TriadParams {
                noise_density: 1.8665e-4,
                random_walk: 3.8785e-5,
                turn_on_bias_sigma: 0.0087,
                ..Default::default()
            },
            accel: TriadParams { noise_density: 1.86e-3, random_walk: 6.0e-3, turn_on_bias_sigma: 0.196, ..Default::default() },
        }),
        "icm-42688-p" => {
            let gyro_lsb = DEG / 16.4;
            let accel_lsb = STANDARD_GRAVITY / 2048.0;
            Some(ImuParams {
                gyro: TriadParams {
                    noise_density: 0.0028 * DEG,
                    random_walk: 1.9393e-5,
                    turn_on_bias_sigma: 0.5 * DEG,
                    range: 32767.0 * gyro_lsb,
                    resolution: gyro_lsb,
                },
                accel: TriadParams {
                    noise_density: 70e-6 * STANDARD_GRAVITY,
                    random_walk: 3.0e-3,
                    turn_on_bias_sigma: 20e-3 * STANDARD_GRAVITY,
                    range: 32767.0 * accel_lsb,
                    resolution: accel_lsb,
                },
            })
        }
        _ => None,
    }
}

/// The position-sensor parameters named `name`, or `None` for a name not in [`POSITION_PRESETS`].
pub fn position_preset(name: &str) -> Option<PositionSensorParams> {
    match name {
        "ideal" => Some(PositionSensorParams::default()),
        "mocap" => Some(PositionSensorParams {
            rate_hz: Some(100.0),
            position_sigma: Vec3::repeat(1e-3),
            velocity_sigma: None,
            heading_sigma: Some(0.1 * DEG),
            latency_s: 1e-3,
        }),
        "gnss" => Some(PositionSensorParams {
            rate_hz: Some(10.0),
            position_sigma: Vec3::repeat(0.5),
            velocity_sigma: Some(Vec3::repeat(0.1)),
            heading_sigma: None,
            latency_s: 0.1,
        }),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_name_resolves_and_others_do_not() {
        for name in IMU_PRESETS {
            assert!(imu_preset(name).is_some(), "{name}");
        }
        for name in POSITION_PRESETS {
            assert!(position_preset(name).is_some(), "{name}");
        }
        assert!(imu_preset("iris").is_none());
        assert!(position_preset("gps").is_none());
    }

    #[test]
    fn the_datasheet_conversions_are_the_stated_ones() {
        let p = imu_preset("icm-42688-p").unwrap();
        assert!((p.gyro.noise_density - 4.8869e-5).abs() < 1e-9, "2.8 mdps/√Hz in rad/s/√Hz");
        assert!((p.accel.noise_density - 6.8647e-4).abs() < 1e-8, "70 µg/√Hz in m/s²/√Hz");
        assert!((p.gyro.range / DEG - 1997.99).abs() < 0.01);
        assert!((p.accel.range / STANDARD_GRAVITY - 15.9995).abs() < 1e-4);
    }
}
