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
    let (sut, _, _, _) = tasks.into_parts();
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
