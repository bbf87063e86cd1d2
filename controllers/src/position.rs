//! The 200 Hz position laws: non-singular terminal sliding mode (NTSMC) and a conventional
//! sliding mode (SMC) baseline, followed by the thrust/attitude extraction.
//!
//! Per axis the virtual control `U` is the commanded acceleration (`b = 1`, `f = 0` in the paper's
//! notation), with `e = p − p_c` and `ė = v − v_c`:
//!
//! * NTSMC (Feng, Yu & Man 2002): `s = e + sig(ė, p/q)/β`,
//!   `U = p̈_c − β(q/p)·sig(ė, 2 − p/q) − (D + η)·φ(s)`.
//! * SMC (docs/reproduction.md, reading 12): `s = ė + λe`, `U = p̈_c − λė − (D + η)·φ(s)`.
//!
//! With `φ` a boundary-layer function the error is ultimately bounded, not zero in finite time
//! (docs/reproduction.md, reading 4): the reaching law `ṡ = −K sgn(s)` the paper states does not
//! follow from its control; the control gives `ṡ = (p/(qβ))|ė|^(p/q−1)(d − (D+η)φ(s))`.

use crate::{
    Vec3,
    boundary::BoundaryFunction,
    extraction::{AttitudeSetpoint, Extraction},
    reference::RefSample,
    sig::sig,
};

/// NTSMC parameters of one axis (a row of the paper's Table 2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NtsmcAxis {
    pub beta: f64,
    /// Numerator of the exponent `p/q`; positive and odd.
    pub p: u32,
    /// Denominator of the exponent `p/q`; positive and odd, with `1 < p/q < 2`.
    pub q: u32,
    pub epsilon: f64,
    /// Bound `D` on the lumped disturbance of this axis (m/s²).
    pub d: f64,
    pub eta: f64,
}

impl NtsmcAxis {
    /// Sliding variable and commanded acceleration for error `e`, error rate `e_dot` and
    /// reference acceleration `acc_ref`.
    #[inline]
    pub fn law(&self, e: f64, e_dot: f64, acc_ref: f64, phi: BoundaryFunction) -> (f64, f64) {
        let ratio = f64::from(self.p) / f64::from(self.q);
        let s = e + sig(e_dot, ratio) / self.beta;
        let u = acc_ref
            - self.beta / ratio * sig(e_dot, 2.0 - ratio)
            - (self.d + self.eta) * phi.apply(s, self.epsilon);
        (s, u)
    }

    /// The SMC slope that gives the same on-surface speed at `|e| = 1 m`: `λ = β^(q/p)`
    /// (docs/reproduction.md, reading 12).
    pub fn equivalent_smc_lambda(&self) -> f64 {
        self.beta.powf(f64::from(self.q) / f64::from(self.p))
    }
}

/// Conventional SMC parameters of one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmcAxis {
    pub lambda: f64,
    pub epsilon: f64,
    pub d: f64,
    pub eta: f64,
}

impl SmcAxis {
    /// Sliding variable and commanded acceleration, as [`NtsmcAxis::law`].
    #[inline]
    pub fn law(&self, e: f64, e_dot: f64, acc_ref: f64, phi: BoundaryFunction) -> (f64, f64) {
        let s = e_dot + self.lambda * e;
        let u = acc_ref - self.lambda * e_dot - (self.d + self.eta) * phi.apply(s, self.epsilon);
        (s, u)
    }
}

/// The sliding-mode law flown by the position task, one parameter set per axis (x, y, z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PositionLaw {
    Ntsmc([NtsmcAxis; 3]),
    Smc([SmcAxis; 3]),
}

impl PositionLaw {
    /// The name used in configuration files and reports.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Ntsmc(_) => "ntsmc",
            Self::Smc(_) => "smc",
        }
    }
}

/// What one position step produces: the setpoint for the attitude task, and the intermediate
/// values that reports plot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionOutput {
    pub setpoint: AttitudeSetpoint,
    /// Sliding variable per axis.
    pub sliding: Vec3,
    /// Commanded acceleration `U` per axis (m/s², NED), before the tilt and thrust limits.
    pub accel_cmd: Vec3,
}

/// The position task's control law: sliding mode, then thrust and attitude extraction.
/// Stateless, so a step depends only on its inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionController {
    pub law: PositionLaw,
    pub boundary: BoundaryFunction,
    pub extraction: Extraction,
}

impl PositionController {
    /// One step from the measured position and velocity (NED) against the reference.
    pub fn step(&self, position: &Vec3, velocity: &Vec3, reference: &RefSample) -> PositionOutput {
        let e = position - reference.position;
        let e_dot = velocity - reference.velocity;
        let mut sliding = Vec3::zeros();
        let mut accel_cmd = Vec3::zeros();
        for i in 0..3 {
            let (s, u) = match &self.law {
                PositionLaw::Ntsmc(axes) => axes[i].law(e[i], e_dot[i], reference.acceleration[i], self.boundary),
                PositionLaw::Smc(axes) => axes[i].law(e[i], e_dot[i], reference.acceleration[i], self.boundary),
            };
            sliding[i] = s;
            accel_cmd[i] = u;
        }
        PositionOutput { setpoint: self.extraction.extract(&accel_cmd, reference.yaw), sliding, accel_cmd }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const TABLE2_X: NtsmcAxis = NtsmcAxis { beta: 1.1, p: 15, q: 13, epsilon: 0.2, d: 1.0, eta: 0.01 };
    const TABLE2_Z: NtsmcAxis = NtsmcAxis { beta: 2.0, p: 13, q: 11, epsilon: 0.1, d: 5.0, eta: 0.01 };

    #[test]
    fn lambda_rule_gives_the_values_in_the_notes() {
        assert!((TABLE2_X.equivalent_smc_lambda() - 1.086).abs() < 5e-4);
        assert!((TABLE2_Z.equivalent_smc_lambda() - 1.797).abs() < 1e-3, "notes truncate 1.7977");
    }

    #[test]
    fn ntsmc_on_the_surface_has_zero_sliding_variable() {
        // On s = 0: ė = −(β e)^(q/p) for e > 0.
        let axis = TABLE2_X;
        let e: f64 = 0.7;
        let e_dot = -(axis.beta * e).powf(f64::from(axis.q) / f64::from(axis.p));
        let (s, _) = axis.law(e, e_dot, 0.0, BoundaryFunction::Saturation);
        assert!(s.abs() < 1e-12, "s = {s}");
    }

    #[test]
    fn ntsmc_far_from_target_pushes_with_d_plus_eta() {
        let (s, u) = TABLE2_Z.law(5.0, 0.0, 0.0, BoundaryFunction::Saturation);
        assert_eq!(s, 5.0);
        assert!((u + 5.01).abs() < 1e-12);
    }

    proptest! {
        /// Along the closed loop `ë = U − p̈_c` (no disturbance), the NTSMC's `ṡ` is
        /// `−(p/(qβ))|ė|^(p/q−1)(D+η)φ(s)`: it never pushes `s` away from zero.
        #[test]
        fn ntsmc_sliding_variable_derivative_opposes_s(e in -5.0f64..5.0, e_dot in -5.0f64..5.0, a_ref in -3.0f64..3.0) {
            for axis in [TABLE2_X, TABLE2_Z] {
                let ratio = f64::from(axis.p) / f64::from(axis.q);
                let (s, u) = axis.law(e, e_dot, a_ref, BoundaryFunction::Saturation);
                let e_ddot = u - a_ref;
                let s_dot = e_dot + ratio / axis.beta * e_dot.abs().powf(ratio - 1.0) * e_ddot;
                prop_assert!(s * s_dot <= 1e-9, "s={s} s_dot={s_dot}");
            }
        }

        #[test]
        fn smc_sliding_variable_derivative_opposes_s(e in -5.0f64..5.0, e_dot in -5.0f64..5.0) {
            let axis = SmcAxis { lambda: 1.086, epsilon: 0.2, d: 1.0, eta: 0.01 };
            let (s, u) = axis.law(e, e_dot, 0.0, BoundaryFunction::PaperSigmoid);
            let s_dot = u + axis.lambda * e_dot;
            prop_assert!(s * s_dot <= 1e-12);
        }

        #[test]
        fn ntsmc_is_odd_in_the_error(e in -5.0f64..5.0, e_dot in -5.0f64..5.0) {
            let (s1, u1) = TABLE2_X.law(e, e_dot, 0.0, BoundaryFunction::PaperSigmoid);
            let (s2, u2) = TABLE2_X.law(-e, -e_dot, 0.0, BoundaryFunction::PaperSigmoid);
            prop_assert!((s1 + s2).abs() < 1e-12);
            prop_assert!((u1 + u2).abs() < 1e-12);
        }
    }
}
