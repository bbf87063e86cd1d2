//! Benchmarks of the flight core: one controller step, one plant step, a whole 30 s helix.
//! Target on the two-core dev VM: the 30 s helix in under 15 ms (2000× real time).

use controllers::{AttitudeSetpoint, Reference, Vec3};
use criterion::{Criterion, criterion_group, criterion_main};
use executive::{
    config::{Config, ScenarioKind},
    plan::Plan,
    sim::simulate,
};
use nalgebra::UnitQuaternion;
use plant::{PlantState, Quadrotor};
use std::hint::black_box;

fn helix_plan(disturbed: bool) -> Plan {
    let mut c = Config::default();
    c.scenario.kind = ScenarioKind::Helix;
    c.disturbance.enabled = disturbed;
    Plan::new(c).unwrap()
}

fn controllers(c: &mut Criterion) {
    let plan = helix_plan(false);
    let reference = Reference::Helix { radius: 2.0, angular_rate: 0.5, climb_rate: 2.0 }.sample(3.3);
    let (pos, vel) = (Vec3::new(0.1, 1.9, -6.5), Vec3::new(0.8, -0.5, -2.1));
    c.bench_function("position step (NTSMC + extraction)", |b| {
        b.iter(|| plan.flight.control.position.step(black_box(&pos), black_box(&vel), black_box(&reference)))
    });
    let mut attitude = plan.flight.control.attitude.clone();
    let q = UnitQuaternion::from_euler_angles(0.05, -0.03, 0.2);
    let rates = Vec3::new(0.1, -0.2, 0.05);
    let sp = AttitudeSetpoint { thrust: 15.0, roll: 0.02, pitch: -0.04, yaw: 0.0 };
    c.bench_function("attitude step (cascade PID + mixer)", |b| {
        b.iter(|| {
            let torque = attitude.step(black_box(&q), black_box(&rates), black_box(&sp), true);
            plan.flight.control.mixer.mix(sp.thrust, &torque)
        })
    });
}

fn plant(c: &mut Criterion) {
    let a = plant::Airframe::default();
    let mut quad = Quadrotor::new(a, PlantState::hovering_at(Vec3::zeros(), &a), 1e-3);
    let cmd = [580.0, 575.0, 579.0, 576.0];
    c.bench_function("plant step (1 ms, one RK4 step)", |b| {
        b.iter(|| quad.step(black_box(&cmd), black_box(&Vec3::new(0.1, 0.0, -0.1)), 1e-3))
    });
}

fn whole_runs(c: &mut Criterion) {
    let mut g = c.benchmark_group("whole run");
    g.sample_size(20);
    for (name, disturbed) in [("helix 30 s (30 000 ticks)", false), ("helix 30 s, disturbed", true)] {
        let plan = helix_plan(disturbed);
        g.bench_function(name, |b| b.iter(|| simulate(black_box(&plan), false)));
    }
    g.finish();
}

criterion_group!(benches, controllers, plant, whole_runs);
criterion_main!(benches);
