//! Benchmarks of the flight core: one controller step, one plant step, a whole 30 s helix, and
//! the replay of a 30 s run on its timing script.
//! Targets on the two-core dev VM: the 30 s helix in under 15 ms (2000× real time); its replay
//! at most twice the in-process flight's time.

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

/// A 30 s real-time run's replay, against the in-process flight of the same plan with the same
/// sinks (the cost meter, the digest). The script is what a derived replay of on-time timing
/// did: every frame, release, read and state of a 30 s run.
fn replays(c: &mut Criterion) {
    use executive::replay::{Run, script_file::ScriptFile};
    use flight::replay::Answers;
    use flight::script::{Nominal, TimingScript};
    let plan = helix_plan(false);
    let table = plan.schedule(&flight::tasks::BuiltIn).unwrap();
    let frames: Vec<&[usize]> = (0..u64::from(table.major_us() / table.minor_us())).map(|f| table.frame(f)).collect();
    let deadlines: Vec<u64> = table.tasks().iter().map(|t| u64::from(t.deadline_us) * 1000).collect();
    let header = TimingScript { nominal: Some(Nominal { epoch_ns: 1_000_000_000, minor_ns: 1_000_000, offset_ns: 0, by_state: true }), actuation_delay_ns: 200_000, ..TimingScript::default() };
    let script = header.on_time(plan.ticks(), &frames, &deadlines);
    let flown_by = executive::flown_by::FlownBy::of(&plan, &flight::tasks::BuiltIn).unwrap();
    let file = ScriptFile { mode: "realtime".into(), flown_by, trajectory_digest: String::new(), faults: Vec::new(), deadlines_us: deadlines.iter().map(|d| d / 1000).collect(), span: None, script };
    let run = Run { dir: std::path::PathBuf::new(), plan, file, faults: Default::default(), custom: std::sync::Arc::new(flight::tasks::BuiltIn), recorded: None };
    let recorded = run.fly(run.script(), Answers::Derived).answered.unwrap();
    let mut g = c.benchmark_group("replay of a 30 s helix");
    g.sample_size(20);
    g.bench_function("in-process flight (the reference)", |b| b.iter(|| run.ideal()));
    g.bench_function("replay, recorded answers", |b| b.iter(|| run.fly(black_box(&recorded), Answers::Recorded)));
    g.bench_function("replay, derived answers", |b| b.iter(|| run.fly(black_box(&recorded), Answers::Derived)));
    g.finish();
}

criterion_group!(benches, controllers, plant, whole_runs, replays);
criterion_main!(benches);
