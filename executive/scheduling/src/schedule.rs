//! The static schedule: a table of minor frames built once, before any thread starts, from the
//! minor frame and the task set (period, offset, deadline, order, budget), and validated.
//!
//! The minor frame is given (the plant's tick: 1 ms by default); every period and offset is a
//! whole number of minor frames, and the major frame is the least common multiple of the periods
//! (5 ms for the default 1 kHz attitude and 200 Hz position tasks; 10 ms with a 100 Hz task
//! beside them). Inside a frame tasks run in ascending `order` (position before attitude, so
//! attitude flies the setpoint computed from the same state).

use crate::dispatch::MAX_TASKS_PER_FRAME;

/// Index of a task in the task set.
pub type TaskId = usize;

/// One periodic task. Times in microseconds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TaskSpec {
    pub name: &'static str,
    pub period_us: u32,
    pub offset_us: u32,
    /// Relative deadline: the release must finish within this long.
    pub deadline_us: u32,
    /// Order inside a frame (lower first).
    pub order: u8,
    /// Worst-case execution time assumed for the utilisation check.
    pub budget_us: u32,
}

/// Why a task set cannot be scheduled.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScheduleError {
    #[error("the task set is empty")]
    Empty,
    #[error("the minor frame must be positive")]
    NoMinorFrame,
    #[error("task `{task}`: {what} {value_us} µs is not a whole number of {minor_us} µs minor frames")]
    NotWholeFrames { task: &'static str, what: &'static str, value_us: u32, minor_us: u32 },
    #[error("task `{task}`: {what} must be positive")]
    Zero { task: &'static str, what: &'static str },
    #[error("task `{task}`: offset {offset_us} µs must be less than its period {period_us} µs")]
    Offset { task: &'static str, offset_us: u32, period_us: u32 },
    #[error("task `{task}`: deadline {deadline_us} µs exceeds its period {period_us} µs")]
    Deadline { task: &'static str, deadline_us: u32, period_us: u32 },
    #[error("the major frame ({major_us} µs) is longer than 1 s: the periods do not nest")]
    MajorTooLong { major_us: u64 },
    #[error("utilisation {utilisation:.3} exceeds 1")]
    Utilisation { utilisation: f64 },
    #[error("frame {frame} needs {needed_us} µs of budget in a {minor_us} µs minor frame")]
    FrameOverfull { frame: usize, needed_us: u32, minor_us: u32 },
    #[error("frame {frame} releases {tasks} tasks; at most {max} fit in one frame")]
    FrameCrowded { frame: usize, tasks: usize, max: usize },
}

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 { a } else { gcd(b, a % b) }
}

/// The validated table.
#[derive(Debug, Clone, PartialEq)]
pub struct ScheduleTable {
    tasks: Vec<TaskSpec>,
    minor_us: u32,
    /// Task ids due in each minor frame of one major frame, in dispatch order.
    frames: Vec<Vec<TaskId>>,
}

impl ScheduleTable {
    /// The table of `tasks` on minor frames of `minor_us`, or why they cannot be scheduled.
    pub fn new(minor_us: u32, tasks: Vec<TaskSpec>) -> Result<Self, ScheduleError> {
        if tasks.is_empty() {
            return Err(ScheduleError::Empty);
        }
        if minor_us == 0 {
            return Err(ScheduleError::NoMinorFrame);
        }
        for t in &tasks {
            if t.period_us == 0 {
                return Err(ScheduleError::Zero { task: t.name, what: "period" });
            }
            if t.deadline_us == 0 {
                return Err(ScheduleError::Zero { task: t.name, what: "deadline" });
            }
            if t.offset_us >= t.period_us {
                return Err(ScheduleError::Offset { task: t.name, offset_us: t.offset_us, period_us: t.period_us });
            }
            if t.deadline_us > t.period_us {
                return Err(ScheduleError::Deadline { task: t.name, deadline_us: t.deadline_us, period_us: t.period_us });
            }
            for (what, value_us) in [("period", t.period_us), ("offset", t.offset_us)] {
                if value_us % minor_us != 0 {
                    return Err(ScheduleError::NotWholeFrames { task: t.name, what, value_us, minor_us });
                }
            }
        }
        let minor = u64::from(minor_us);
        let major = tasks.iter().fold(1u64, |l, t| {
            let p = u64::from(t.period_us);
            l / gcd(l, p) * p
        });
        if major > 1_000_000 {
            return Err(ScheduleError::MajorTooLong { major_us: major });
        }
        let utilisation: f64 = tasks.iter().map(|t| f64::from(t.budget_us) / f64::from(t.period_us)).sum();
        if utilisation > 1.0 {
            return Err(ScheduleError::Utilisation { utilisation });
        }
        let frame_count = (major / minor) as usize;
        let mut frames = vec![Vec::new(); frame_count];
        for (f, frame) in frames.iter_mut().enumerate() {
            let start = f as u64 * minor;
            frame.extend(
                tasks
                    .iter()
                    .enumerate()
                    .filter(|(_, t)| start >= u64::from(t.offset_us) && (start - u64::from(t.offset_us)) % u64::from(t.period_us) == 0)
                    .map(|(id, _)| id),
            );
            frame.sort_by_key(|&id| (tasks[id].order, id));
            if frame.len() > MAX_TASKS_PER_FRAME {
                return Err(ScheduleError::FrameCrowded { frame: f, tasks: frame.len(), max: MAX_TASKS_PER_FRAME });
            }
            let needed: u32 = frame.iter().map(|&id| tasks[id].budget_us).sum();
            if u64::from(needed) > minor {
                return Err(ScheduleError::FrameOverfull { frame: f, needed_us: needed, minor_us: minor as u32 });
            }
        }
        Ok(Self { tasks, minor_us: minor as u32, frames })
    }

    pub fn tasks(&self) -> &[TaskSpec] {
        &self.tasks
    }

    /// The id of the task named `name`, if the table has it.
    pub fn task_id(&self, name: &str) -> Option<TaskId> {
        self.tasks.iter().position(|t| t.name == name)
    }

    pub fn minor_us(&self) -> u32 {
        self.minor_us
    }

    pub fn major_us(&self) -> u32 {
        self.minor_us * self.frames.len() as u32
    }

    /// The tasks released in minor frame `frame` (counted from the start of the run), in order.
    #[inline]
    pub fn frame(&self, frame: u64) -> &[TaskId] {
        &self.frames[(frame % self.frames.len() as u64) as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn task(name: &'static str, period_us: u32, order: u8) -> TaskSpec {
        TaskSpec { name, period_us, offset_us: 0, deadline_us: period_us, order, budget_us: 10 }
    }

    #[test]
    fn the_default_pair_gives_1_ms_minor_and_5_ms_major_frames() {
        let t = ScheduleTable::new(1000, vec![task("attitude", 1000, 1), task("position", 5000, 0)]).unwrap();
        assert_eq!((t.minor_us(), t.major_us()), (1000, 5000));
        assert_eq!(t.frame(0), &[1, 0], "position (order 0) before attitude");
        for f in 1..5 {
            assert_eq!(t.frame(f), &[0]);
        }
        assert_eq!(t.frame(5), &[1, 0]);
    }

    #[test]
    fn offsets_shift_releases() {
        let mut p = task("position", 5000, 0);
        p.offset_us = 2000;
        let t = ScheduleTable::new(1000, vec![task("attitude", 1000, 1), p]).unwrap();
        assert_eq!(t.frame(2), &[1, 0]);
        assert_eq!(t.frame(0), &[0]);
    }

    #[test]
    fn invalid_sets_are_refused_before_anything_runs() {
        assert_eq!(ScheduleTable::new(1000, vec![]), Err(ScheduleError::Empty));
        let mut late = task("a", 1000, 0);
        late.deadline_us = 2000;
        assert!(matches!(ScheduleTable::new(1000, vec![late]), Err(ScheduleError::Deadline { .. })));
        let mut fat = task("a", 1000, 0);
        fat.budget_us = 1200;
        assert!(matches!(ScheduleTable::new(1000, vec![fat]), Err(ScheduleError::Utilisation { .. })));
        let mut a = task("a", 1000, 0);
        let mut b = task("b", 2000, 1);
        a.budget_us = 600;
        b.budget_us = 600;
        assert!(matches!(ScheduleTable::new(1000, vec![a, b]), Err(ScheduleError::FrameOverfull { frame: 0, .. })));
        assert!(matches!(ScheduleTable::new(1, vec![task("a", 997, 0), task("b", 1009, 1)]), Err(ScheduleError::MajorTooLong { .. })));
        assert_eq!(
            ScheduleTable::new(1000, vec![task("a", 1000, 0), task("b", 3333, 1)]),
            Err(ScheduleError::NotWholeFrames { task: "b", what: "period", value_us: 3333, minor_us: 1000 })
        );
        let crowd: Vec<TaskSpec> = (0..9).map(|i| TaskSpec { budget_us: 1, ..task("t", 1000, i) }).collect();
        assert!(matches!(ScheduleTable::new(1000, crowd), Err(ScheduleError::FrameCrowded { tasks: 9, .. })));
    }

    proptest! {
        /// Every task appears in exactly `major / period` frames, at the frames its period and
        /// offset say.
        #[test]
        fn each_task_is_released_once_per_period(p1 in 1u32..6, p2 in 1u32..6, off in 0u32..5) {
            let mut b = task("b", p2 * 1000, 1);
            b.offset_us = (off % p2) * 1000;
            let t = ScheduleTable::new(1000, vec![task("a", p1 * 1000, 0), b.clone()]).unwrap();
            let frames = u64::from(t.major_us() / t.minor_us());
            for (id, spec) in t.tasks().iter().enumerate() {
                let releases: Vec<u64> = (0..frames).filter(|&f| t.frame(f).contains(&id)).collect();
                let expected: Vec<u64> = (0..frames)
                    .filter(|&f| {
                        let start = f * u64::from(t.minor_us());
                        start >= u64::from(spec.offset_us) && (start - u64::from(spec.offset_us)) % u64::from(spec.period_us) == 0
                    })
                    .collect();
                prop_assert_eq!(releases.len() as u64, u64::from(t.major_us() / spec.period_us));
                prop_assert_eq!(releases, expected);
            }
        }
    }
}
