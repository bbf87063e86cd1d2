//! Fault injection, like PX4's `failure` command: `executive run --fault KIND@SECONDS[:DURATION]`.
//!
//! Every fault is tied to attitude cycles, not to wall time, so in lockstep the same fault at the
//! same cycle gives the same flight every time. Data faults (`nan-state`, `nan-command`,
//! `drop-commands`) act on the tasks' own inputs and outputs: they are the flight's
//! ([`flight::faults`]). Process faults signal a process of the run once their frame is released,
//! before its first task starts (one `kill(2)` at the fault's first and last frame, the only
//! system calls this adds to the cycle, and only in runs that ask for it): the signal's cost is in
//! that frame's release latency, never in a task's execution time.

use flight::faults::{DataFault, DataFaults};
use realtime::signals::signal;
use std::fmt;
use std::str::FromStr;

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultKind {
    /// The executive's tasks read NaN in the plant state.
    NanState,
    /// The attitude task's command comes out NaN.
    NanCommand,
    /// No rotor command is sent.
    DropCommands,
    /// SIGSTOP of the plant, SIGCONT at the end of the window.
    FreezePlant,
    FreezeDisturbance,
    /// SIGKILL.
    KillPlant,
    KillDisturbance,
    KillBridge,
}

const KINDS: [(&str, FaultKind); 8] = [
    ("nan-state", FaultKind::NanState),
    ("nan-command", FaultKind::NanCommand),
    ("drop-commands", FaultKind::DropCommands),
    ("freeze-plant", FaultKind::FreezePlant),
    ("freeze-disturbance", FaultKind::FreezeDisturbance),
    ("kill-plant", FaultKind::KillPlant),
    ("kill-disturbance", FaultKind::KillDisturbance),
    ("kill-bridge", FaultKind::KillBridge),
];

impl FaultKind {
    pub fn name(self) -> &'static str {
        KINDS.iter().find(|(_, k)| *k == self).map_or("?", |(n, _)| n)
    }

    fn is_kill(self) -> bool {
        matches!(self, Self::KillPlant | Self::KillDisturbance | Self::KillBridge)
    }

    /// The fault on the tasks' data this is, if it is one.
    pub fn data(self) -> Option<DataFault> {
        match self {
            Self::NanState => Some(DataFault::NanState),
            Self::NanCommand => Some(DataFault::NanCommand),
            Self::DropCommands => Some(DataFault::DropCommands),
            _ => None,
        }
    }
}

/// A fault as given on the command line: from `at_s`, for `for_s` (absent: to the end of the run).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultSpec {
    pub kind: FaultKind,
    pub at_s: f64,
    pub for_s: Option<f64>,
}

impl fmt::Display for FaultSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}@{}", self.kind.name(), self.at_s)?;
        if let Some(d) = self.for_s {
            write!(f, ":{d}")?;
        }
        Ok(())
    }
}

impl FromStr for FaultSpec {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let names = || KINDS.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ");
        let (kind, when) = text.split_once('@').ok_or_else(|| format!("`{text}`: expected KIND@SECONDS[:DURATION]"))?;
        let kind = KINDS.iter().find(|(n, _)| *n == kind).map(|(_, k)| *k).ok_or_else(|| format!("unknown fault `{kind}` (one of {})", names()))?;
        let (at, duration) = match when.split_once(':') {
            Some((a, d)) => (a, Some(d)),
            None => (when, None),
        };
        let seconds = |what: &str, v: &str| -> Result<f64, String> {
            let x: f64 = v.parse().map_err(|_| format!("`{text}`: {what} `{v}` is not a number of seconds"))?;
            if x.is_finite() && x >= 0.0 { Ok(x) } else { Err(format!("`{text}`: {what} `{v}` must be a finite number of seconds, 0 or more")) }
        };
        let at_s = seconds("the start", at)?;
        let for_s = duration.map(|d| seconds("the duration", d)).transpose()?;
        if kind.is_kill() && for_s.is_some() {
            return Err(format!("`{text}`: a kill has no duration"));
        }
        Ok(Self { kind, at_s, for_s })
    }
}

/// A fault over attitude cycles `from..until`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Fault {
    pub kind: FaultKind,
    pub from_cycle: u64,
    pub until_cycle: u64,
}

impl Fault {
    /// `spec` on a run of `ticks` cycles of `tick_s`; an error if it starts after the run's end.
    pub fn of(spec: &FaultSpec, tick_s: f64, ticks: u64) -> Result<Self, String> {
        let from_cycle = (spec.at_s / tick_s).round() as u64;
        if from_cycle >= ticks {
            return Err(format!("--fault {spec}: starts at {} s, after the run's end ({} s)", spec.at_s, ticks as f64 * tick_s));
        }
        let until_cycle = match spec.for_s {
            _ if spec.kind.is_kill() => from_cycle + 1,
            Some(d) => (from_cycle + ((d / tick_s).round() as u64).max(1)).min(ticks + 1),
            None => ticks + 1,
        };
        Ok(Self { kind: spec.kind, from_cycle, until_cycle })
    }
}

/// The data faults among `faults`, for the flight's tasks.
pub fn data_faults(faults: &[Fault]) -> DataFaults {
    DataFaults::new(faults.iter().filter_map(|f| Some((f.kind.data()?, f.from_cycle, f.until_cycle))).collect())
}

/// The pids a process fault may signal (0: not known, nothing sent).
#[derive(Debug, Clone, Copy, Default)]
pub struct FaultTargets {
    pub plant: u32,
    pub disturbance: u32,
    pub bridge: u32,
}

/// The run's process faults, as the dispatcher applies them (data faults are in the list too, and
/// signal nothing).
#[derive(Debug, Clone, Default)]
pub struct Faults {
    faults: Vec<Fault>,
    targets: FaultTargets,
    /// Bit i: fault i has begun; has ended (a skipped frame delays neither, it never loses one).
    begun: u32,
    ended: u32,
}

impl Faults {
    pub fn new(faults: Vec<Fault>, targets: FaultTargets) -> Self {
        assert!(faults.len() <= 32, "at most 32 faults");
        Self { faults, targets, begun: 0, ended: 0 }
    }

    fn target(&self, kind: FaultKind) -> u32 {
        match kind {
            FaultKind::FreezePlant | FaultKind::KillPlant => self.targets.plant,
            FaultKind::FreezeDisturbance | FaultKind::KillDisturbance => self.targets.disturbance,
            FaultKind::KillBridge => self.targets.bridge,
            _ => 0,
        }
    }

    /// Applies the process faults due by `cycle`: a kill or a freeze once its window has begun,
    /// the resumption of a freeze once it has ended. Once per frame, before its tasks.
    #[inline]
    pub fn at_frame(&mut self, cycle: u64) {
        for i in 0..self.faults.len() {
            let (f, bit) = (self.faults[i], 1u32 << i);
            let pid = self.target(f.kind);
            let (kill, freeze) = (f.kind.is_kill(), matches!(f.kind, FaultKind::FreezePlant | FaultKind::FreezeDisturbance));
            if self.begun & bit == 0 && cycle >= f.from_cycle {
                self.begun |= bit;
                if kill {
                    signal(pid, libc::SIGKILL);
                } else if freeze {
                    signal(pid, libc::SIGSTOP);
                }
            }
            if self.begun & bit != 0 && self.ended & bit == 0 && cycle >= f.until_cycle {
                self.ended |= bit;
                if freeze {
                    signal(pid, libc::SIGCONT);
                }
            }
        }
    }

    /// The disturbance generator was killed as lost: its pid is no longer the run's to signal.
    pub fn forget_disturbance(&mut self) {
        self.targets.disturbance = 0;
    }

    /// Resumes every process a freeze still holds stopped (at the end of the run, whatever ended it).
    pub fn resume_all(&mut self) {
        for i in 0..self.faults.len() {
            let (f, bit) = (self.faults[i], 1u32 << i);
            if self.begun & bit != 0 && self.ended & bit == 0 && matches!(f.kind, FaultKind::FreezePlant | FaultKind::FreezeDisturbance) {
                signal(self.target(f.kind), libc::SIGCONT);
            }
        }
        self.ended = self.begun;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_and_bad_ones_name_the_offending_part() {
        let s: FaultSpec = "nan-state@2.5:0.1".parse().unwrap();
        assert_eq!(s, FaultSpec { kind: FaultKind::NanState, at_s: 2.5, for_s: Some(0.1) });
        assert_eq!("kill-plant@3".parse::<FaultSpec>().unwrap().for_s, None);
        for (bad, says) in [
            ("nan@1", "unknown fault `nan`"),
            ("nan-state", "expected KIND@SECONDS"),
            ("nan-state@x", "`x` is not a number"),
            ("nan-state@inf", "finite"),
            ("freeze-plant@1:-2", "`-2` must be"),
            ("kill-plant@1:2", "a kill has no duration"),
        ] {
            let e = bad.parse::<FaultSpec>().unwrap_err();
            assert!(e.contains(says), "{bad}: {e}");
        }
    }

    #[test]
    fn faults_map_to_cycle_windows_within_the_run() {
        let spec = |t: &str| t.parse::<FaultSpec>().unwrap();
        assert_eq!(Fault::of(&spec("nan-state@2:0.005"), 0.001, 10_000).unwrap(), Fault { kind: FaultKind::NanState, from_cycle: 2000, until_cycle: 2005 });
        assert_eq!(Fault::of(&spec("drop-commands@1"), 0.001, 10_000).unwrap().until_cycle, 10_001);
        assert_eq!(Fault::of(&spec("kill-plant@1"), 0.001, 10_000).unwrap().until_cycle, 1001);
        assert!(Fault::of(&spec("kill-plant@10"), 0.001, 10_000).unwrap_err().contains("after the run's end"));
        let faults = data_faults(&[Fault::of(&spec("nan-command@0.002:0.002"), 0.001, 100).unwrap(), Fault::of(&spec("kill-plant@0.05"), 0.001, 100).unwrap()]);
        let active: Vec<u64> = (0..6).filter(|c| faults.active(DataFault::NanCommand, *c)).collect();
        assert_eq!(active, [2, 3]);
        assert!(!faults.active(DataFault::NanState, 2));
    }
}
