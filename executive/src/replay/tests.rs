//! The replay against timing known by construction: a script written by hand, with late
//! commands and an overrun at chosen frames, flown on derived answers; what it did, flown again
//! on recorded answers; and the late commands alone against the in-process flight with those
//! commands dropped (lockstep's bit-for-bit twin) — the same plant, held, by another road.

use super::script_file::ScriptFile;
use super::*;
use flight::faults::DataFault;
use flight::script::Nominal;
use flight::tasks::BuiltIn;
use scheduling::dispatch::flags;

const EPOCH: u64 = 1_000_000_000;
const MS: u64 = 1_000_000;

fn plan() -> Plan {
    let mut config = Config::default();
    config.scenario.duration_s = 2.0;
    Plan::new(config).unwrap()
}

/// A run of `plan` whose every frame is on time, but for the attitude releases of `late`
/// (starting 290 µs late, their commands sent 300 µs after their state: past the 200 µs
/// actuation instant, within the deadline) and
/// the frame `overrun` (if any), which ends 3.7 ms after its release.
fn run_with(late: &[u64], overrun: Option<u64>, faults: DataFaults) -> Run {
    let plan = plan();
    let table = plan.schedule(&BuiltIn).unwrap();
    let frames: Vec<&[usize]> = (0..u64::from(table.major_us() / table.minor_us())).map(|f| table.frame(f)).collect();
    let header = TimingScript { nominal: Some(Nominal { epoch_ns: EPOCH, minor_ns: MS, offset_ns: 0, by_state: true }), actuation_delay_ns: 200_000, ..TimingScript::default() };
    let mut script = header.on_time(plan.ticks(), &frames, &[500_000, 500_000]);
    let attitude = table.task_id("attitude").unwrap();
    for r in script.releases.iter_mut().filter(|r| r.task == attitude && late.contains(&r.frame)) {
        (r.start_ns, r.end_ns) = (r.release_ns + 290_000, r.release_ns + 300_000);
    }
    for (frame, end) in script.frame_ends.iter_mut() {
        if late.contains(frame) {
            *end = EPOCH + *frame * MS + 300_000;
        }
        if Some(*frame) == overrun {
            *end = EPOCH + *frame * MS + 3_700_000;
        }
    }
    let flown_by = crate::flown_by::FlownBy::of(&plan, &BuiltIn).unwrap();
    let file = ScriptFile { mode: "realtime".into(), flown_by, trajectory_digest: String::new(), faults: Vec::new(), deadlines_us: vec![500, 500], span: None, script };
    Run { dir: PathBuf::new(), plan, file, faults, custom: std::sync::Arc::new(BuiltIn), recorded: None }
}

/// The state cycles whose step held the previous command.
fn held(script: &TimingScript) -> Vec<u64> {
    script.late_commands().collect()
}

#[test]
fn late_commands_replay_as_the_in_process_flight_with_those_commands_dropped() {
    let late = [300, 301, 302, 777, 1500];
    let run = run_with(&late, None, DataFaults::default());
    let flown = run.fly(run.script(), Answers::Derived);
    assert_eq!(held(flown.answered.as_ref().unwrap()), late, "the plant held exactly the late commands");
    let dropped = Run { faults: DataFaults::new(late.iter().map(|&k| (DataFault::DropCommands, k, k + 1)).collect()), ..run_with(&[], None, DataFaults::default()) };
    assert_eq!(flown.digest, dropped.ideal().digest, "late and held is dropped and held, bit for bit");
    assert_ne!(flown.digest, run.ideal().digest, "and not the ideal flight");
}

#[test]
fn an_overrun_skips_the_hopeless_frames_and_what_the_replay_did_replays_bit_for_bit() {
    let late = [300, 900];
    let run = run_with(&late, Some(1200), DataFaults::default());
    let flown = run.fly(run.script(), Answers::Derived);
    let answered = flown.answered.clone().unwrap();
    // Frame 1200 ends 3.7 ms after its release: frames 1201-1203 can meet no deadline (500 µs)
    // any more and are skipped; 1204 runs. Their commands never went, so the plant held.
    let skipped: Vec<(u64, usize)> = answered.releases.iter().filter(|r| r.flags & flags::SKIPPED != 0).map(|r| (r.frame, r.task)).collect();
    assert_eq!(skipped, [(1201, 1), (1202, 1), (1203, 1)], "only the attitude task is due in those frames");
    assert_eq!(held(&answered), [300, 900, 1201, 1202, 1203]);
    assert!(answered.releases.iter().any(|r| r.frame == 1200 && r.flags & flags::OVERRUN != 0), "frame 1200 overran");

    let again = run.fly(&answered, Answers::Recorded);
    assert_eq!(again.divergence, None);
    assert_eq!(again.digest, flown.digest, "recorded answers fly what the derived ones did, bit for bit");
    let without = run_with(&late, None, DataFaults::default());
    assert_ne!(flown.digest, without.fly(without.script(), Answers::Derived).digest, "the skipped frames changed the flight");
}

#[test]
fn putting_every_late_release_on_time_gives_the_ideal_flight() {
    let late = [300, 301, 900];
    let mut run = run_with(&late, None, DataFaults::default());
    run.file.script.causes = vec!["known".into()];
    let attitude = run.plan.schedule(&BuiltIn).unwrap().task_id("attitude").unwrap();
    run.file.script.late = late.iter().map(|&frame| flight::script::LateEvent { frame, task: attitude, cause: 0 }).collect();
    let ideal = run.ideal();
    let b = by_cause::by_cause(&run, &ideal.cost);
    assert!(b.total_m != 0.0, "the late commands cost something: {b:?}");
    assert_eq!(b.causes[0].events, 3);
    assert_eq!(b.unexplained_m, 0.0, "with them on time the flight is the ideal one: {b:?}");
    assert_eq!(b.causes[0].delta_rmse_m, b.total_m, "one cause explains it all, with nothing left to interact");
}
