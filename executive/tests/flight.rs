//! The flight loop as a whole: determinism, the schedule's order, and the controllers'
//! inverse models against the plant's forward model.

use controllers::{Mixer, Vec3};
use executive::{
    config::{Config, ScenarioKind},
    plan::Plan,
    sim::simulate,
};
use flight::sample::{FlightSink, Sample};
use flight::tasks::BuiltIn;
use plant::{Airframe, Vec4, rotor_wrench};
use proptest::prelude::*;

fn plan(edit: impl FnOnce(&mut Config)) -> Plan {
    let mut c = Config::default();
    edit(&mut c);
    Plan::new(c).unwrap()
}

#[test]
fn the_same_plan_flies_the_same_trajectory_bit_for_bit() {
    let p = plan(|c| {
        c.scenario.kind = ScenarioKind::Helix;
        c.disturbance.enabled = true;
    });
    assert_eq!(simulate(&p, false).report, simulate(&p, true).report, "tracing does not change the flight");
}

#[test]
fn the_seed_changes_a_disturbed_run_and_nothing_else() {
    let fly = |seed, disturbed| {
        simulate(
            &plan(|c| {
                c.disturbance.seed = seed;
                c.disturbance.enabled = disturbed;
                c.scenario.duration_s = 3.0;
            }),
            false,
        )
        .report
        .trajectory_digest
    };
    assert_ne!(fly(1, true), fly(2, true));
    assert_eq!(fly(1, false), fly(2, false));
}

/// Records on which ticks the position task ran and when the disturbance changed.
#[derive(Default)]
struct Schedule {
    position_ticks: Vec<u64>,
    disturbance_changes: Vec<u64>,
    last_disturbance: Option<Vec3>,
    samples: u64,
}

impl FlightSink for Schedule {
    fn record(&mut self, s: &Sample<'_>) {
        self.samples += 1;
        let Some(c) = s.control else { return };
        if c.position.is_some() {
            self.position_ticks.push(s.tick);
        }
        if self.last_disturbance != Some(c.disturbance) {
            self.disturbance_changes.push(s.tick);
            self.last_disturbance = Some(c.disturbance);
        }
    }
}

#[test]
fn position_runs_every_fifth_tick_and_the_disturbance_every_hundredth() {
    let p = plan(|c| {
        c.disturbance.enabled = true;
        c.scenario.duration_s = 1.0;
    });
    let tasks = flight::simulate(&p.flight, &BuiltIn, Schedule::default(), &mut ()).unwrap();
    let (sut, _, _) = tasks.into_parts();
    assert_eq!(sut.samples, 1001);
    assert_eq!(sut.position_ticks, (0..1000).step_by(5).collect::<Vec<u64>>());
    assert_eq!(sut.disturbance_changes, (0..1000).step_by(100).collect::<Vec<u64>>());
}

proptest! {
    /// The mixer (controllers) inverts the plant's rotor model (plant): two independent
    /// implementations of the "+" layout agree.
    #[test]
    fn mixer_inverts_the_plant_rotor_model(f in 5.0f64..30.0, tx in -0.3f64..0.3, ty in -0.3f64..0.3, tz in -0.02f64..0.02) {
        let a = Airframe::default();
        let mixer = Mixer {
            arm_length: a.arm_length,
            thrust_coeff: a.thrust_coeff,
            drag_coeff: a.drag_coeff,
            rotor_speed_min: a.rotor_speed_min,
            rotor_speed_max: a.rotor_speed_max,
        };
        let torque = Vec3::new(tx, ty, tz);
        let out = mixer.mix(f, &torque);
        prop_assume!(!out.saturated);
        let (thrust, tau) = rotor_wrench(&a, &Vec4::from(out.rotor_speeds));
        prop_assert!((thrust - f).abs() < 1e-9 * f);
        prop_assert!((tau - torque).norm() < 1e-10);
    }
}

/// The largest angle between the estimated and the true attitude (rad), over the samples from
/// `from_s` on, and how many samples carried an estimate.
#[derive(Default)]
struct AttitudeError {
    from_s: f64,
    max: f64,
    sum_sq: f64,
    estimates: u64,
}

impl FlightSink for AttitudeError {
    fn record(&mut self, s: &Sample<'_>) {
        let Some(e) = s.estimate else { return };
        self.estimates += 1;
        if s.t >= self.from_s {
            let angle = s.state.attitude.angle_to(&e.attitude);
            self.max = self.max.max(angle);
            self.sum_sq += angle * angle;
        }
    }
}

#[test]
fn on_the_helix_with_the_iris_imu_the_estimated_attitude_stays_within_a_few_degrees() {
    use executive::config::EstimatorKind;
    for disturbed in [false, true] {
        let p = plan(|c| {
            c.scenario.kind = ScenarioKind::Helix;
            c.disturbance.enabled = disturbed;
            c.sensors.enabled = true;
            c.estimator.kind = EstimatorKind::Complementary;
        });
        let error = AttitudeError { from_s: 2.0, ..AttitudeError::default() };
        let flown = flight::simulate(&p.flight, &BuiltIn, error, &mut ()).unwrap();
        let est = flown.estimation().expect("the estimator is in the flight");
        // Mocap fixes sampled every 10 ticks, 1 tick late: the one that arrives after the last
        // position-estimator run (tick 29 991) is never fused.
        assert_eq!((est.fixes_applied, est.fixes_rejected, est.ticks_dropped), (2999, 0, 0));
        let (error, ..) = flown.into_parts();
        assert_eq!(error.estimates, p.ticks(), "an estimate on every tick flown (not the final state, after the last frame)");
        // Measured (the angle between the two attitudes, from 2 s on): 4.45° at most, 2.33° RMS;
        // disturbed 4.54°, 2.29°. A drag-free rotor's
        // accelerometer reads thrust only, so the filter's tilt reference is the attitude that
        // gives the reference trajectory's acceleration: what the position law adds to it shows
        // as tilt error (with the accelerometer's turn-on bias, σ 1.1° of tilt).
        let samples = (p.ticks() - 2000) as f64;
        let rms = (error.sum_sq / samples).sqrt();
        assert!(error.max < 5.5f64.to_radians(), "disturbed {disturbed}: max {:.3}°", error.max.to_degrees());
        assert!(rms < 3f64.to_radians(), "disturbed {disturbed}: RMS {:.3}°", rms.to_degrees());
        assert!(rms > 0.1f64.to_radians(), "the estimate is not the truth");
    }
}
