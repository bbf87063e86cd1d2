//! The cycle, the one way every mode runs it: the table's frames through the dispatcher, then
//! one more release that delivers the final state to the monitor.

use crate::io::FlightIo;
use crate::plan::FlightPlan;
use crate::sample::FlightSink;
use crate::sim::{CommandDelay, SimClock, SimIo};
use crate::tasks::{Customisation, FlightTasks, TaskSetError};
use crate::faults::DataFaults;
use scheduling::{Clock, Dispatcher, OverrunPolicy, TaskSet, TimingSink};

/// Flies frames `0..ticks`, then releases frame `ticks` (the final state) and ends it; returns
/// the reason the clock, the world or the tasks stopped early, if they did.
pub fn fly<Io, C, T>(dispatcher: &mut Dispatcher<'_>, ticks: u64, clock: &mut C, tasks: &mut T, io: &mut Io, timing: &mut impl TimingSink) -> Option<C::Stop>
where
    Io: FlightIo,
    C: Clock<Io>,
    T: TaskSet<Io, Stop = C::Stop>,
{
    if let Some(stop) = dispatcher.run(0, ticks, clock, tasks, io, timing) {
        return Some(stop);
    }
    clock.release(ticks, io).and_then(|_| tasks.end_frame(ticks, io)).err()
}

/// Flies `plan` in-process, in virtual time, with `custom`'s changes, into `sink`; returns the
/// task set (its sink, statistics and failsafe) once it is over.
pub fn simulate<S: FlightSink>(plan: &FlightPlan, custom: &dyn Customisation, sink: S, timing: &mut impl TimingSink) -> Result<FlightTasks<S>, TaskSetError> {
    simulate_with(plan, custom, sink, DataFaults::default(), timing)
}

/// [`simulate`] with data faults.
pub fn simulate_with<S: FlightSink>(plan: &FlightPlan, custom: &dyn Customisation, sink: S, faults: DataFaults, timing: &mut impl TimingSink) -> Result<FlightTasks<S>, TaskSetError> {
    simulate_delayed(plan, custom, sink, faults, CommandDelay::none(plan), timing)
}

/// [`simulate_with`], the commands taking effect `delay` after their state instead of the plan's
/// actuation delay.
pub fn simulate_delayed<S: FlightSink>(plan: &FlightPlan, custom: &dyn Customisation, sink: S, faults: DataFaults, delay: CommandDelay, timing: &mut impl TimingSink) -> Result<FlightTasks<S>, TaskSetError> {
    let mut tasks = FlightTasks::new(plan, custom, sink, faults, false);
    let table = tasks.table()?;
    let mut dispatcher = Dispatcher::new(&table, OverrunPolicy::RunLate);
    let mut io = SimIo::delayed(plan, delay);
    let stopped = fly(&mut dispatcher, plan.ticks, &mut SimClock::new(plan), &mut tasks, &mut io, timing);
    match stopped {
        None => Ok(tasks),
        Some(never) => match never {},
    }
}
