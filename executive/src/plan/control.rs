//! `[position]`, `[ntsmc]`, `[smc]` and `[attitude]`: the control laws, with the limits of the
//! extraction and the mixer.

use super::checks::{invalid, non_negative, positive, positive_odd, vec3};
use super::ConfigError;
use crate::config::{Config, ControllerKind, NtsmcAxisConfig, PidAxisConfig};
use controllers::{AttitudeController, AxisGains, Extraction, Mixer, NtsmcAxis, PositionController, PositionLaw, SmcAxis};
use plant::Airframe;

/// The laws as flown.
#[derive(Debug, Clone, PartialEq)]
pub struct Laws {
    pub position: PositionController,
    pub attitude: AttitudeController,
    pub mixer: Mixer,
    /// λ per axis (the SMC's; for the NTSMC, what the SMC would use).
    pub smc_lambda: [f64; 3],
}

fn ntsmc_axis(prefix: &str, c: &NtsmcAxisConfig) -> Result<NtsmcAxis, ConfigError> {
    let key = |k: &str| format!("{prefix}.{k}");
    let p = positive_odd(&key("p"), c.p)?;
    let q = positive_odd(&key("q"), c.q)?;
    let ratio = f64::from(p) / f64::from(q);
    if !(1.0 < ratio && ratio < 2.0) {
        return Err(invalid(&key("p"), format!("{p} (with q = {q}, p/q = {ratio:.4})"), "p/q must lie strictly between 1 and 2"));
    }
    Ok(NtsmcAxis {
        beta: positive(&key("beta"), c.beta)?,
        p,
        q,
        epsilon: positive(&key("epsilon"), c.epsilon)?,
        d: positive(&key("d"), c.d)?,
        eta: positive(&key("eta"), c.eta)?,
    })
}

fn position(c: &Config, airframe: &Airframe) -> Result<(PositionController, [f64; 3]), ConfigError> {
    let n = &c.ntsmc;
    let ntsmc = [ntsmc_axis("ntsmc.x", &n.x)?, ntsmc_axis("ntsmc.y", &n.y)?, ntsmc_axis("ntsmc.z", &n.z)?];
    let smc_lambda = match c.smc.lambda {
        Some(l) => vec3("smc.lambda", l, positive)?.into(),
        None => ntsmc.map(|a| a.equivalent_smc_lambda()),
    };
    let pc = &c.position;
    let law = match pc.controller {
        ControllerKind::Ntsmc => PositionLaw::Ntsmc(ntsmc),
        ControllerKind::Smc => PositionLaw::Smc(std::array::from_fn(|i| SmcAxis { lambda: smc_lambda[i], epsilon: ntsmc[i].epsilon, d: ntsmc[i].d, eta: ntsmc[i].eta })),
    };
    let max_tilt_deg = positive("position.max_tilt_deg", pc.max_tilt_deg)?;
    if max_tilt_deg >= 90.0 {
        return Err(invalid("position.max_tilt_deg", max_tilt_deg, "must be below 90"));
    }
    let thrust_min = non_negative("position.thrust_min", pc.thrust_min)?;
    let thrust_max = positive("position.thrust_max", pc.thrust_max)?;
    let weight = airframe.mass * airframe.gravity;
    if !(thrust_min < weight && weight < thrust_max) {
        return Err(invalid(
            "position.thrust_max",
            format!("{thrust_max} (thrust_min {thrust_min})"),
            format!("the thrust limits must bracket the weight m g = {weight:.3} N"),
        ));
    }
    let extraction = Extraction { mass: airframe.mass, gravity: airframe.gravity, max_tilt: max_tilt_deg.to_radians(), thrust_min, thrust_max };
    Ok((PositionController { law, boundary: pc.boundary.function(), extraction }, smc_lambda))
}

fn gains(axis: &str, g: &PidAxisConfig) -> Result<AxisGains, ConfigError> {
    let key = |k: &str| format!("attitude.{axis}.{k}");
    Ok(AxisGains { kp: non_negative(&key("kp"), g.kp)?, kwp: non_negative(&key("kwp"), g.kwp)?, kwi: non_negative(&key("kwi"), g.kwi)?, kwd: non_negative(&key("kwd"), g.kwd)? })
}

/// The laws of `c` for `airframe`, the attitude loop running every `tick_s`.
pub fn laws(c: &Config, airframe: &Airframe, tick_s: f64) -> Result<Laws, ConfigError> {
    let (position, smc_lambda) = position(c, airframe)?;
    let a = &c.attitude;
    let attitude = AttitudeController::new(
        [gains("roll", &a.roll)?, gains("pitch", &a.pitch)?, gains("yaw", &a.yaw)?],
        airframe.inertia,
        non_negative("attitude.integrator_limit", a.integrator_limit)?,
        tick_s,
        a.derivative.reading(),
    );
    let mixer = Mixer {
        arm_length: airframe.arm_length,
        thrust_coeff: airframe.thrust_coeff,
        drag_coeff: airframe.drag_coeff,
        rotor_speed_min: airframe.rotor_speed_min,
        rotor_speed_max: airframe.rotor_speed_max,
    };
    Ok(Laws { position, attitude, mixer, smc_lambda })
}
