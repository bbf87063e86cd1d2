//! A user's own attitude law, flown by the executive in place of the cascade PID: the geometric
//! tracking controller on SO(3) of Lee, Leok and McClamroch ("Geometric tracking control of a
//! quadrotor UAV on SE(3)", CDC 2010), its attitude part.
//!
//! With `R` the body-to-NED rotation, `R_d` the setpoint's (its roll, pitch and yaw, Z-Y-X), `Ω`
//! the body rates and `J` the nominal inertia, the errors are taken on the group itself, with no
//! Euler angles and so no singularity at ±90° of pitch:
//!
//! * `e_R = ½ (R_dᵀ R − Rᵀ R_d)^∨`, `e_Ω = Ω − Rᵀ R_d Ω_d` (here `Ω_d = 0`: the setpoint has no
//!   rates);
//! * `M = J (−k_R e_R − k_Ω e_Ω) + Ω × J Ω`.
//!
//! Gains by a stated rule: each axis a second-order loop, `k_R = ω²`, `k_Ω = 2ζω`, with ζ = 0.8,
//! ω = 8 rad/s in roll and pitch and 2 rad/s in yaw: a little stiffer than the cascade PID of the
//! paper's Table 3 (≈ 5.2 rad/s, ζ ≈ 0.58 in roll and pitch), and with no integrator.
//!
//! Beside it, a user's position estimator in place of the plan's: an α-β filter that takes only
//! the state's position (as a position sensor would give it) and the reference's acceleration,
//! and estimates the velocity the position task flies on, with no use of the plant's own
//! velocity. Per step of `h` (5 ms, the position task's period), on the position residual `r = p − p̂` after the prediction
//! `p̂ += v̂ h + ½ a h²`, `v̂ += a h`: `p̂ += α r`, `v̂ += (β / h) r`, with α = 0.6 and β = α² / (2 − α)
//! (the critically damped pair of Kalata's tracking index). It writes the position estimate the
//! position task reads, and reports how far its velocity was from the truth.
//!
//! It is the `executive` with these changes, every subcommand included; its runs are replayed,
//! priced and margined by this program (`flown_by` in a run's folder names it):
//!
//! ```sh
//! cargo build --release                      # the plant and disturbance binaries, for `run`
//! cargo run --release -p executive --example user_attitude -- sim --scenario helix
//! cargo run --release -p executive --example user_attitude -- run --scenario helix --duration 10 --out /tmp/ua
//! cargo run --release -p executive --example user_attitude -- replay /tmp/ua
//! cargo run --release -p executive --example user_attitude -- margin --from /tmp/ua
//! ```

use executive::prelude::*;

/// The geometric attitude controller (see the module header).
struct Geometric {
    inertia: Matrix3<f64>,
    k_r: Vec3,
    k_omega: Vec3,
}

impl Geometric {
    fn new(plan: &FlightPlan) -> Self {
        let zeta = 0.8;
        let omega = Vec3::new(8.0, 8.0, 2.0);
        Self { inertia: Matrix3::from_diagonal(&plan.control.attitude.inertia), k_r: omega.component_mul(&omega), k_omega: omega * (2.0 * zeta) }
    }
}

/// The vector of a skew-symmetric matrix.
fn vee(m: &Matrix3<f64>) -> Vec3 {
    Vec3::new(m[(2, 1)], m[(0, 2)], m[(1, 0)])
}

impl AttitudeLaw for Geometric {
    fn name(&self) -> &'static str {
        "geometric-so3"
    }

    fn step(&mut self, state: &PlantState, setpoint: &AttitudeSetpoint, _saturated: bool) -> Vec3 {
        let r = state.attitude.to_rotation_matrix().into_inner();
        let r_d = UnitQuaternion::from_euler_angles(setpoint.roll, setpoint.pitch, setpoint.yaw).to_rotation_matrix().into_inner();
        let e_r = vee(&(r_d.transpose() * r - r.transpose() * r_d)) * 0.5;
        let e_omega = state.body_rates;
        let alpha = -self.k_r.component_mul(&e_r) - self.k_omega.component_mul(&e_omega);
        self.inertia * alpha + state.body_rates.cross(&(self.inertia * state.body_rates))
    }
}

/// The α-β position estimator (see the module header), at the position task's rate, right before it.
struct AlphaBeta {
    period_us: u32,
    /// The estimate, from the first state on.
    belief: Option<PositionBelief>,
    /// The sum of squared velocity errors against the truth (m²/s²), and their count.
    velocity_error_sq: f64,
    steps: u64,
}

const ALPHA: f64 = 0.6;
const BETA: f64 = ALPHA * ALPHA / (2.0 - ALPHA);

impl AlphaBeta {
    fn new(plan: &FlightPlan) -> Self {
        let period_us = plan.control.position_release.period.us(plan.minor_us());
        Self { period_us, belief: None, velocity_error_sq: 0.0, steps: 0 }
    }
}

impl Task for AlphaBeta {
    type Reads = (State, Reference);
    type Writes = (PositionEstimate,);

    fn name(&self) -> &'static str {
        "alpha-beta"
    }

    fn release(&self) -> Release {
        Release::every_us(self.period_us, 1_000).before(POSITION).budget_us(20)
    }

    fn run(&mut self, cx: &mut Cx<'_, Self::Reads, Self::Writes>) {
        let Some(s) = cx.read(State) else { return };
        let measured = s.state.position;
        let a = cx.reference_at(s.cycle).acceleration;
        let belief = match self.belief {
            None => PositionBelief { cycle: s.cycle, position: measured, velocity: Vec3::zeros() },
            Some(b) => {
                let h = (s.cycle - b.cycle) as f64 * cx.tick_s();
                let (p, v) = (b.position + b.velocity * h + a * (0.5 * h * h), b.velocity + a * h);
                let r = measured - p;
                PositionBelief { cycle: s.cycle, position: p + r * ALPHA, velocity: v + r * (BETA / h) }
            }
        };
        self.velocity_error_sq += (belief.velocity - s.state.velocity).norm_squared();
        self.steps += 1;
        self.belief = Some(belief);
        cx.write(PositionEstimate, belief);
    }

    fn figures(&self) -> Vec<(&'static str, f64)> {
        vec![("velocity_error_rms_mps", (self.velocity_error_sq / self.steps.max(1) as f64).sqrt())]
    }
}

/// This program's changes to the flight.
struct UserFlight;

impl Customisation for UserFlight {
    fn attitude_law(&self, plan: &FlightPlan) -> Option<Box<dyn AttitudeLaw>> {
        Some(Box::new(Geometric::new(plan)))
    }

    fn position_estimator(&self, plan: &FlightPlan) -> Option<UserTask> {
        Some(UserTask::new(AlphaBeta::new(plan)))
    }
}

executive::program!(UserFlight);
