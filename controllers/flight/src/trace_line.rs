//! A row of `trace.csv` as plain numbers: what a run's flight recorder carries from the cycle
//! (38 values and which of them are empty, in 42 words) and what every writer of the file
//! prints, so `sim`, a run and a recovered record write the same text for the same row.

use crate::failsafe::Action;
use crate::sinks::TraceRow;
use std::io::Write;

/// The file's first line.
pub const HEADER: &str = "t,x,y,z,x_ref,y_ref,z_ref,s_x,s_y,s_z,thrust_cmd,roll_cmd,pitch_cmd,w1_cmd,w2_cmd,w3_cmd,w4_cmd,failsafe,p,q,r,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z,roll,pitch,yaw,x_est,y_est,z_est,vx_est,vy_est,vz_est,roll_est,pitch_est,yaw_est";

/// Values before the `failsafe` column, and after it.
const BEFORE: usize = 17;
const VALUES: usize = 38;
/// Words a line takes in the record: its values, then its flags.
pub const WORDS: usize = 42;

/// One row: the values in the file's column order (the `failsafe` column apart), and which
/// optional groups it has.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceLine {
    pub values: [f64; VALUES],
    pub failsafe: Option<Action>,
    /// The IMU's gyro and accelerometer; the position estimate; the attitude estimate.
    pub imu: bool,
    pub position_estimate: bool,
    pub attitude_estimate: bool,
}

fn action_code(a: Option<Action>) -> u64 {
    match a {
        None => 0,
        Some(Action::Hold) => 1,
        Some(Action::Descend) => 2,
        Some(Action::RotorsOff) => 3,
    }
}

fn action_of(code: u64) -> Option<Action> {
    match code {
        1 => Some(Action::Hold),
        2 => Some(Action::Descend),
        3 => Some(Action::RotorsOff),
        _ => None,
    }
}

impl TraceLine {
    pub fn of(r: &TraceRow) -> Self {
        let (p, q, s, w) = (r.position, r.reference, r.sliding, r.rotor_cmd);
        let zero = plant::Vec3::zeros();
        let imu = r.imu.map_or((zero, zero), |i| (i.gyro, i.accel));
        let e = r.estimate;
        let pos = e.filter(|e| e.position_cycle.is_some()).map_or((zero, zero), |e| (e.position, e.velocity));
        let (att, est_att) = (controllers::euler_zyx(&r.attitude), e.map_or(zero, |e| controllers::euler_zyx(&e.attitude)));
        let rates = r.body_rates;
        let values = [
            r.t, p.x, p.y, p.z, q.x, q.y, q.z, s.x, s.y, s.z, r.thrust, r.roll_cmd, r.pitch_cmd, w[0], w[1], w[2], w[3],
            rates.x, rates.y, rates.z, imu.0.x, imu.0.y, imu.0.z, imu.1.x, imu.1.y, imu.1.z, att.x, att.y, att.z,
            pos.0.x, pos.0.y, pos.0.z, pos.1.x, pos.1.y, pos.1.z, est_att.x, est_att.y, est_att.z,
        ];
        Self { values, failsafe: r.failsafe, imu: r.imu.is_some(), position_estimate: e.is_some_and(|e| e.position_cycle.is_some()), attitude_estimate: e.is_some() }
    }

    /// Its words in the record: the values' bits, then the flags.
    pub fn to_words(&self) -> [u64; WORDS] {
        let mut w = [0u64; WORDS];
        for (word, v) in w.iter_mut().zip(self.values) {
            *word = v.to_bits();
        }
        w[VALUES] = action_code(self.failsafe) | u64::from(self.imu) << 8 | u64::from(self.position_estimate) << 9 | u64::from(self.attitude_estimate) << 10;
        w
    }

    pub fn from_words(w: &[u64; WORDS]) -> Self {
        let mut values = [0.0; VALUES];
        for (v, word) in values.iter_mut().zip(w) {
            *v = f64::from_bits(*word);
        }
        let flags = w[VALUES];
        Self { values, failsafe: action_of(flags & 0xff), imu: flags >> 8 & 1 != 0, position_estimate: flags >> 9 & 1 != 0, attitude_estimate: flags >> 10 & 1 != 0 }
    }

    /// The row as the file prints it (with its newline).
    pub fn write_csv(&self, w: &mut impl Write) -> std::io::Result<()> {
        let v = &self.values;
        for x in &v[..BEFORE] {
            write!(w, "{x},")?;
        }
        write!(w, "{}", self.failsafe.map_or("", Action::name))?;
        // p, q, r; the IMU's six; roll, pitch, yaw; the position estimate's six; its attitude's three.
        let groups: [(usize, usize, bool); 5] = [(17, 3, true), (20, 6, self.imu), (26, 3, true), (29, 6, self.position_estimate), (35, 3, self.attitude_estimate)];
        for (from, len, present) in groups {
            for x in &v[from..from + len] {
                if present {
                    write!(w, ",{x}")?;
                } else {
                    write!(w, ",")?;
                }
            }
        }
        writeln!(w)
    }
}
