//! `executive baseline`: a bare absolute-sleep loop at the attitude period, on the dispatcher's
//! CPU, priority and settings, with no work and no IPC. Its wake-up latency is what this machine
//! gives any periodic thread; the executive's release latency is judged against it.

use crate::plan::Plan;
use crate::run::report::Distribution;
use scheduling::timing::LatencyHistogram;
use realtime::time::{now_ns, wait_until_ns};
use serde::Serialize;

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BaselineReport {
    pub period_us: u32,
    pub cycles: u64,
    pub policy: &'static str,
    pub priority: i32,
    pub cpu: Option<usize>,
    /// Wake-up latency: actual wake-up − absolute deadline.
    pub latency_us: Distribution,
    /// Wake-ups later than one period, and later than the attitude task's deadline.
    pub over_one_period: u64,
    pub over_deadline: u64,
    /// The raw iceoryx2 round trip between this process and another, measured before the loop
    /// (see [`crate::round_trip`]); `null` with `round_trip_error` saying why when it could not be.
    pub round_trip_us: Option<Distribution>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub round_trip_error: Option<String>,
}

/// Runs the loop for `cycles` periods on a thread set up like the dispatcher.
pub fn baseline(plan: &Plan, cycles: u64) -> BaselineReport {
    let round_trip = crate::round_trip::measure();
    let plan = plan.clone();
    let report = std::thread::Builder::new()
        .name("baseline".into())
        .spawn(move || {
            let rt = realtime::setup::apply(&plan.realtime.dispatcher);
            let cpu = rt.pinned_cpu();
            let (policy, priority) = realtime::setup::current_policy();
            let period = u64::from(plan.flight.minor_us()) * 1000;
            let spin = plan.realtime.spin_ns;
            let mut histogram = LatencyHistogram::default();
            let deadline_ns = u64::from(plan.flight.control.attitude_release.deadline_us) * 1000;
            let (mut over, mut over_deadline) = (0, 0);
            let start = now_ns() + 10 * period;
            for k in 0..cycles {
                let deadline = start + k * period;
                wait_until_ns(deadline, spin);
                let late = now_ns().saturating_sub(deadline);
                histogram.record(late);
                over += u64::from(late > period);
                over_deadline += u64::from(late > deadline_ns);
            }
            BaselineReport {
                period_us: plan.flight.minor_us(),
                cycles,
                policy,
                priority,
                cpu,
                latency_us: Distribution::of(&histogram).expect("at least one cycle"),
                over_one_period: over,
                over_deadline,
                round_trip_us: None,
                round_trip_error: None,
            }
        })
        .expect("a thread starts")
        .join()
        .expect("the baseline loop does not panic");
    BaselineReport { round_trip_error: round_trip.as_ref().err().cloned(), round_trip_us: round_trip.ok(), ..report }
}
