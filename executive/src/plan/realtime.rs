//! `[realtime]` and `[lockstep]`: how a multi-process run keeps time, what its threads ask of the
//! kernel, and how long it waits for its participants. Optional settings are `Option`s here, not
//! the file's sentinels (a CPU of −1, a priority of 0).

use super::checks::invalid;
use super::ConfigError;
use crate::config::{Config, ReleaseKind};
use realtime::setup::RtRequest;
use scheduling::OverrunPolicy;
use std::time::Duration;

/// What releases a real-time frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReleasePlan {
    /// The clock: frame k at tick k + `offset_ns` (the sleep finished by the dispatcher's spin).
    Time { offset_ns: u64 },
    /// The plant's state k arriving, looked for from `margin_ns` before tick k for up to
    /// `window_ns` after it.
    Sensor { margin_ns: u64, window_ns: u64 },
}

impl ReleasePlan {
    pub fn kind(self) -> ReleaseKind {
        match self {
            Self::Time { .. } => ReleaseKind::Time,
            Self::Sensor { .. } => ReleaseKind::Sensor,
        }
    }
}

/// The participants' real-time settings (real-time runs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParticipantsPlan {
    pub cpu: Option<usize>,
    pub priority: Option<u8>,
    pub lock_memory: bool,
    /// The plant finishes its sleep to each tick with a spin this long.
    pub spin_ns: u64,
}

/// A real-time run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RealtimePlan {
    /// What the dispatcher thread (and `executive baseline`) asks of the kernel.
    pub dispatcher: RtRequest,
    /// The dispatcher finishes each sleep to a release with a spin this long (time release, and
    /// `executive baseline`).
    pub spin_ns: u64,
    pub participants: ParticipantsPlan,
    pub release: ReleasePlan,
    pub overrun_policy: OverrunPolicy,
    /// A plant that publishes nothing new for this long is lost.
    pub plant_silence: Duration,
    /// Sample what makes a release late, and explain each late release.
    pub cause_sampler: bool,
    /// Releases that start later than this are explained (`None`: later than their deadline).
    pub late_threshold_ns: Option<u64>,
}

/// A lockstep run's hand-offs, and both modes' wait for the participants.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LockstepPlan {
    pub hand_off_timeout: Duration,
    pub join_timeout: Duration,
}

fn priority(key: &str, p: i32) -> Result<Option<u8>, ConfigError> {
    match u8::try_from(p) {
        Ok(0) => Ok(None),
        Ok(p) if p <= 99 => Ok(Some(p)),
        _ => Err(invalid(key, p, "must be 0 (SCHED_OTHER) or a SCHED_FIFO priority 1-99")),
    }
}

fn cpu(key: &str, c: i32) -> Result<Option<usize>, ConfigError> {
    match c {
        -1 => Ok(None),
        c if c >= 0 => Ok(Some(c as usize)),
        _ => Err(invalid(key, c, "must be a CPU number, or -1 for no pinning")),
    }
}

fn below_period(key: &str, v: u32, period_us: u32) -> Result<u64, ConfigError> {
    if v >= period_us { Err(invalid(key, v, "must be less than the attitude period")) } else { Ok(u64::from(v) * 1000) }
}

/// The real-time plan on ticks of `tick_us`, with actuation `actuation_delay_us` after each tick
/// (`None`: the newest command at once).
pub fn realtime(c: &Config, tick_us: u32, actuation_delay_us: Option<u32>) -> Result<RealtimePlan, ConfigError> {
    let r = &c.realtime;
    let dispatcher_priority = priority("realtime.priority", r.priority)?;
    let participant_priority = priority("realtime.participant_priority", r.participant_priority)?;
    let dispatcher_cpu = cpu("realtime.cpu", r.cpu)?;
    let participant_cpu = cpu("realtime.participant_cpu", r.participant_cpu)?;
    if r.release_offset_us >= tick_us {
        return Err(invalid("realtime.release_offset_us", r.release_offset_us, "must be less than the attitude period"));
    }
    if let Some(d) = actuation_delay_us
        && c.schedule.release == ReleaseKind::Time
        && r.release_offset_us >= d
    {
        return Err(invalid(
            "realtime.release_offset_us",
            r.release_offset_us,
            format!("must be less than plant.actuation_delay_us ({d}) with a time release and scheduled actuation, or every command misses its instant"),
        ));
    }
    let margin_ns = below_period("realtime.sensor_margin_us", r.sensor_margin_us, tick_us)?;
    let window_ns = below_period("realtime.sensor_window_us", r.sensor_window_us, tick_us)?;
    let spin_ns = below_period("realtime.spin_us", r.spin_us, tick_us)?;
    let participant_spin_ns = below_period("realtime.participant_spin_us", r.participant_spin_us, tick_us)?;
    if r.plant_silence_ms == 0 {
        return Err(invalid("realtime.plant_silence_ms", 0, "must be positive"));
    }
    let release = match c.schedule.release {
        ReleaseKind::Time => ReleasePlan::Time { offset_ns: u64::from(r.release_offset_us) * 1000 },
        ReleaseKind::Sensor => ReleasePlan::Sensor { margin_ns, window_ns },
    };
    Ok(RealtimePlan {
        dispatcher: RtRequest { cpu: dispatcher_cpu, fifo: dispatcher_priority, lock_memory: r.lock_memory, timer_slack_ns: Some(1), cpu_dma_latency: r.cpu_dma_latency },
        spin_ns,
        participants: ParticipantsPlan { cpu: participant_cpu, priority: participant_priority, lock_memory: r.lock_memory, spin_ns: participant_spin_ns },
        release,
        overrun_policy: r.overrun_policy.policy(),
        plant_silence: Duration::from_millis(u64::from(r.plant_silence_ms)),
        cause_sampler: r.cause_sampler,
        late_threshold_ns: Some(u64::from(r.late_threshold_us) * 1000).filter(|&t| t > 0),
    })
}

pub fn lockstep(c: &Config) -> Result<LockstepPlan, ConfigError> {
    let l = &c.lockstep;
    if l.hand_off_timeout_ms == 0 {
        return Err(invalid("lockstep.hand_off_timeout_ms", 0, "must be positive"));
    }
    if l.join_timeout_ms == 0 {
        return Err(invalid("lockstep.join_timeout_ms", 0, "must be positive"));
    }
    Ok(LockstepPlan { hand_off_timeout: Duration::from_millis(u64::from(l.hand_off_timeout_ms)), join_timeout: Duration::from_millis(u64::from(l.join_timeout_ms)) })
}
