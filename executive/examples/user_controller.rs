//! A user's own controller and task, flown by the executive without touching its crates.
//!
//! * The position task flies a PD law with feed-forward, written here, instead of the NTSMC:
//!   `U = p̈_ref − k_p e − k_d ė` (NED, the commanded acceleration), then the project's own
//!   extraction to thrust and attitude. Gains by a stated rule: each axis a second-order loop of
//!   natural frequency ω and damping ζ, `k_p = ω²`, `k_d = 2ζω`, with ω = 1.5 rad/s (well below
//!   the attitude loop's bandwidth) and ζ = 0.9.
//! * A third task, a 100 Hz health monitor (every tenth 1 ms frame, after position and attitude),
//!   reads the state and the last command and keeps what it saw: the largest tilt, the largest
//!   distance from the reference, the highest rotor speed commanded. Its figures appear in the
//!   run's report (`task_figures.health`), its timing beside the other tasks' (`timing.health`).
//!
//! It is the `executive` with these changes, every subcommand included: the last line below,
//! `executive::program!(UserFlight)`, makes the program. Its runs record that it flew them
//! (`flown_by` in the report and the timing script), and `replay`, `margin --from` and
//! `compare` fly them again with its law and tasks; `executive replay` of its run refuses, naming
//! it.
//!
//! ```sh
//! cargo build --release                      # the plant and disturbance binaries, for `run`
//! cargo run --release -p executive --example user_controller -- sim --scenario helix
//! cargo run --release -p executive --example user_controller -- run --mode lockstep --scenario helix
//! cargo run --release -p executive --example user_controller -- run --scenario helix --duration 10 --out /tmp/uc
//! cargo run --release -p executive --example user_controller -- replay /tmp/uc
//! cargo run --release -p executive --example user_controller -- margin --from /tmp/uc
//! ```

use executive::prelude::*;

/// PD with feed-forward of the reference's acceleration.
struct PdFeedForward {
    kp: f64,
    kd: f64,
    extraction: Extraction,
}

impl PdFeedForward {
    fn new(plan: &FlightPlan) -> Self {
        let (omega, zeta) = (1.5, 0.9);
        Self { kp: omega * omega, kd: 2.0 * zeta * omega, extraction: plan.control.position.extraction }
    }
}

impl PositionLaw for PdFeedForward {
    fn name(&self) -> &'static str {
        "pd-ff"
    }

    fn step(&mut self, state: &PlantState, reference: &RefSample) -> PositionOutput {
        let e = state.position - reference.position;
        let e_dot = state.velocity - reference.velocity;
        let accel_cmd: Vec3 = reference.acceleration - e * self.kp - e_dot * self.kd;
        PositionOutput { setpoint: self.extraction.extract(&accel_cmd, reference.yaw), sliding: Vec3::zeros(), accel_cmd }
    }
}

/// What the health monitor saw.
#[derive(Default)]
struct Health {
    runs: u64,
    max_tilt_deg: f64,
    max_distance_m: f64,
    max_rotor_cmd: f64,
}

impl Task for Health {
    type Reads = (State, Reference, Command);
    type Writes = ();

    fn name(&self) -> &'static str {
        "health"
    }

    fn release(&self) -> Release {
        Release::every_us(10_000, 1_000).after(ATTITUDE).budget_us(20)
    }

    fn run(&mut self, cx: &mut Cx<'_, Self::Reads, Self::Writes>) {
        self.runs += 1;
        let reference = cx.read(Reference).expect("a reference in every frame");
        if let Some(s) = cx.read(State) {
            // The body z axis's vertical component: 1 − 2(x² + y²) for a unit quaternion.
            let q = s.state.attitude.coords;
            let tilt = (1.0 - 2.0 * (q.x * q.x + q.y * q.y)).clamp(-1.0, 1.0).acos().to_degrees();
            self.max_tilt_deg = self.max_tilt_deg.max(tilt);
            self.max_distance_m = self.max_distance_m.max((s.state.position - reference.position).norm());
        }
        if let Some(c) = cx.read(Command) {
            self.max_rotor_cmd = c.iter().fold(self.max_rotor_cmd, |m, w| m.max(*w));
        }
    }

    fn figures(&self) -> Vec<(&'static str, f64)> {
        vec![("runs", self.runs as f64), ("max_tilt_deg", self.max_tilt_deg), ("max_distance_m", self.max_distance_m), ("max_rotor_cmd_rad_s", self.max_rotor_cmd)]
    }
}

/// This program's changes to the flight.
struct UserFlight;

impl Customisation for UserFlight {
    fn position_law(&self, plan: &FlightPlan) -> Option<Box<dyn PositionLaw>> {
        Some(Box::new(PdFeedForward::new(plan)))
    }

    fn tasks(&self, _plan: &FlightPlan) -> Vec<UserTask> {
        vec![UserTask::new(Health::default())]
    }
}

executive::program!(UserFlight);
