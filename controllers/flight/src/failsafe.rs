//! The failsafe: a small latched state machine between the attitude task and the rotors, after PX4's failsafe framework (a trigger picks an action; actions escalate,
//! never relax) and Orocos's up/down overrun counter.
//!
//! Triggers: a non-finite value in a state or in a computed command; a stale state; a tilt beyond
//! the limit; the deadline-miss counter reaching its threshold; the plant's ESCs cutting the
//! rotors for want of commands; a lost participant. Actions, in increasing severity: hold the last good command,
//! ramp the thrust down to zero (rotor speed ∝ √thrust), rotors off. Whatever the phase, the
//! command that leaves here is finite.
//!
//! Pure: cycles in, rotor commands out; no clock, no I/O, no allocation.

/// What tripped the failsafe.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cause {
    NonFiniteState,
    NonFiniteCommand,
    StaleState,
    Tilt,
    DeadlineMisses,
    /// The plant reported its ESCs cut the rotors: commands stopped reaching it.
    CommandTimeout,
    /// The plant was lost: the run stops.
    ParticipantLost,
    /// The disturbance generator was lost: the vehicle is fine, the run's model of its world is
    /// not; the run flies on, coming down.
    DisturbanceLost,
}

impl Cause {
    pub fn name(self) -> &'static str {
        match self {
            Self::NonFiniteState => "non_finite_state",
            Self::NonFiniteCommand => "non_finite_command",
            Self::StaleState => "stale_state",
            Self::Tilt => "tilt",
            Self::DeadlineMisses => "deadline_misses",
            Self::CommandTimeout => "command_timeout",
            Self::ParticipantLost => "participant_lost",
            Self::DisturbanceLost => "disturbance_lost",
        }
    }

    /// The first action a cause calls for.
    fn action(self) -> Action {
        match self {
            // A bad sample or a late one may be a glitch: hold, then come down.
            Self::NonFiniteState | Self::NonFiniteCommand | Self::StaleState => Action::Hold,
            // The loop is alive but cannot keep time, or its world is gone: come down now.
            Self::DeadlineMisses | Self::DisturbanceLost => Action::Descend,
            // Flipping, or the rotors are already cut: nothing to save in the air.
            Self::Tilt | Self::CommandTimeout | Self::ParticipantLost => Action::RotorsOff,
        }
    }
}

/// What the failsafe does with the rotors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Action {
    Hold,
    Descend,
    RotorsOff,
}

impl Action {
    pub fn name(self) -> &'static str {
        match self {
            Self::Hold => "hold",
            Self::Descend => "descend",
            Self::RotorsOff => "rotors_off",
        }
    }
}

/// The failsafe's limits, in cycles of the attitude task.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FailsafeLimits {
    pub enabled: bool,
    pub stale_cycles: u64,
    /// cos of the tilt limit: the body z axis's vertical component below this trips it.
    pub min_cos_tilt: f64,
    pub miss_up: u32,
    pub miss_down: u32,
    pub miss_trip: u32,
    pub hold_cycles: u64,
    pub descent_cycles: u64,
}

/// The trip, as reported.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trip {
    pub cause: Cause,
    /// The attitude cycle at which it tripped.
    pub cycle: u64,
    /// The first action taken.
    pub action: Action,
}

#[derive(Debug, Clone)]
pub struct Failsafe {
    limits: FailsafeLimits,
    trip: Option<Trip>,
    /// The most severe action taken so far (what the run ended in), and the latest command's.
    worst: Option<Action>,
    acting: Option<Action>,
    misses: u32,
    last_good: [f64; 4],
    /// Trips seen while disabled (counted, never acted on).
    pub would_have_tripped: u64,
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl Failsafe {
    /// A failsafe whose "last good command" is `initial` until the loop sends one.
    pub fn new(limits: FailsafeLimits, initial: [f64; 4]) -> Self {
        Self { limits, trip: None, worst: None, acting: None, misses: 0, last_good: initial, would_have_tripped: 0 }
    }

    pub fn trip(&self) -> Option<Trip> {
        self.trip
    }

    /// The most severe action the failsafe reached (from its trip on, at least the first).
    pub fn worst_action(&self) -> Option<Action> {
        self.worst
    }

    /// What the failsafe did with the latest command (`None`: passed the computed one through).
    pub fn acting(&self) -> Option<Action> {
        self.acting
    }

    /// Trips with `cause` at `cycle` (the first trip latches; later ones are ignored).
    #[inline]
    pub fn raise(&mut self, cause: Cause, cycle: u64) {
        if !self.limits.enabled {
            self.would_have_tripped += 1;
            return;
        }
        if self.trip.is_none() {
            self.trip = Some(Trip { cause, cycle, action: cause.action() });
            self.worst = Some(cause.action());
        }
    }

    /// Feeds one release's timing into the up/down miss counter.
    #[inline]
    pub fn note_release(&mut self, missed: bool, cycle: u64) {
        let l = &self.limits;
        self.misses = if missed { self.misses.saturating_add(l.miss_up) } else { self.misses.saturating_sub(l.miss_down) };
        if l.miss_trip > 0 && self.misses >= l.miss_trip {
            self.raise(Cause::DeadlineMisses, cycle);
        }
    }

    /// Checks the state the attitude task of `cycle` flies on, taken at `state_cycle`; `attitude`
    /// is the quaternion (x, y, z, w). Returns false when the state cannot be flown on.
    #[inline]
    pub fn check_state(&mut self, cycle: u64, state_cycle: u64, values: &[f64], attitude: [f64; 4]) -> bool {
        if !finite(values) || !finite(&attitude) {
            self.raise(Cause::NonFiniteState, cycle);
            return false;
        }
        if self.limits.stale_cycles > 0 && cycle.saturating_sub(state_cycle) > self.limits.stale_cycles {
            self.raise(Cause::StaleState, cycle);
        }
        // Body z axis in the world, vertical component: 1 − 2(x² + y²) for a unit quaternion.
        let [x, y, _, _] = attitude;
        if 1.0 - 2.0 * (x * x + y * y) < self.limits.min_cos_tilt {
            self.raise(Cause::Tilt, cycle);
        }
        true
    }

    /// The command to send at `cycle`, given what the attitude task computed (`None` when it
    /// could not compute one). Always finite.
    #[inline]
    pub fn command(&mut self, cycle: u64, computed: Option<[f64; 4]>) -> [f64; 4] {
        if let Some(c) = computed
            && !finite(&c)
        {
            self.raise(Cause::NonFiniteCommand, cycle);
        }
        let Some(trip) = self.trip else {
            return match computed {
                Some(c) if finite(&c) => {
                    self.last_good = c;
                    c
                }
                _ => self.last_good,
            };
        };
        let l = &self.limits;
        let since = cycle.saturating_sub(trip.cycle);
        let descent_start = if trip.action == Action::Hold { l.hold_cycles } else { 0 };
        let action = match trip.action {
            Action::RotorsOff => Action::RotorsOff,
            _ if since < descent_start => Action::Hold,
            _ if since < descent_start + l.descent_cycles => Action::Descend,
            _ => Action::RotorsOff,
        };
        self.worst = self.worst.max(Some(action));
        self.acting = Some(action);
        match action {
            Action::Hold => self.last_good,
            Action::Descend => {
                let thrust_fraction = 1.0 - (since - descent_start) as f64 / l.descent_cycles as f64;
                let scale = thrust_fraction.max(0.0).sqrt();
                self.last_good.map(|w| w * scale)
            }
            Action::RotorsOff => [0.0; 4],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> FailsafeLimits {
        FailsafeLimits {
            enabled: true,
            stale_cycles: 5,
            min_cos_tilt: 60f64.to_radians().cos(),
            miss_up: 2,
            miss_down: 1,
            miss_trip: 10,
            hold_cycles: 3,
            descent_cycles: 4,
        }
    }

    const LEVEL: [f64; 4] = [0.0, 0.0, 0.0, 1.0];

    #[test]
    fn a_nan_state_holds_then_ramps_down_then_cuts_and_never_lets_a_nan_through() {
        let mut f = Failsafe::new(limits(), [400.0; 4]);
        assert_eq!(f.command(0, Some([500.0; 4])), [500.0; 4]);
        assert!(!f.check_state(1, 1, &[f64::NAN, 0.0], LEVEL));
        let out: Vec<[f64; 4]> = (1..=9).map(|c| f.command(c, Some([f64::NAN; 4]))).collect();
        assert_eq!(f.trip(), Some(Trip { cause: Cause::NonFiniteState, cycle: 1, action: Action::Hold }));
        assert_eq!(&out[..3], &[[500.0; 4]; 3], "held for hold_cycles");
        let ramp: Vec<f64> = out[3..7].iter().map(|c| c[0]).collect();
        let want: Vec<f64> = [1.0, 0.75, 0.5, 0.25].iter().map(|f: &f64| 500.0 * f.sqrt()).collect();
        assert_eq!(ramp, want, "thrust ramps linearly to zero");
        assert_eq!(&out[7..], &[[0.0; 4]; 2]);
        assert_eq!(f.worst_action(), Some(Action::RotorsOff));
        assert!(out.iter().flatten().all(|w| w.is_finite()));
    }

    #[test]
    fn a_nan_command_trips_at_its_cycle_and_the_last_good_one_is_held() {
        let mut f = Failsafe::new(limits(), [400.0; 4]);
        f.command(6, Some([510.0; 4]));
        assert_eq!(f.command(7, Some([1.0, f64::INFINITY, 1.0, 1.0])), [510.0; 4]);
        assert_eq!(f.trip().map(|t| (t.cause, t.cycle)), Some((Cause::NonFiniteCommand, 7)));
        assert_eq!(f.command(8, Some([600.0; 4])), [510.0; 4], "latched: a good command does not clear it");
    }

    #[test]
    fn tilt_and_stale_states_trip_with_their_causes() {
        let mut f = Failsafe::new(limits(), [400.0; 4]);
        let tilted_70 = {
            let h = 70f64.to_radians() / 2.0;
            [h.sin(), 0.0, 0.0, h.cos()]
        };
        let tilted_50 = {
            let h = 50f64.to_radians() / 2.0;
            [h.sin(), 0.0, 0.0, h.cos()]
        };
        assert!(f.check_state(3, 3, &[0.0], tilted_50));
        assert_eq!(f.trip(), None, "50° is within the 60° limit");
        f.check_state(4, 4, &[0.0], tilted_70);
        assert_eq!(f.trip(), Some(Trip { cause: Cause::Tilt, cycle: 4, action: Action::RotorsOff }));
        assert_eq!(f.command(4, Some([500.0; 4])), [0.0; 4]);

        let mut f = Failsafe::new(limits(), [400.0; 4]);
        f.check_state(15, 10, &[0.0], LEVEL);
        assert_eq!(f.trip(), None, "5 cycles old is the limit");
        f.check_state(16, 10, &[0.0], LEVEL);
        assert_eq!(f.trip().map(|t| (t.cause, t.cycle)), Some((Cause::StaleState, 16)));
    }

    #[test]
    fn the_miss_counter_rides_out_a_burst_and_trips_on_a_run_of_misses() {
        let mut f = Failsafe::new(limits(), [400.0; 4]);
        // Four misses (8), then on time: it decays. Then one release in two missed: it climbs by
        // one per pair, 4 by cycle 19; three more misses take it to 10.
        for c in 0..4 {
            f.note_release(true, c);
        }
        for c in 4..20 {
            f.note_release(c % 2 == 0 && c > 10, c);
        }
        assert_eq!(f.trip(), None);
        for c in 20..25 {
            f.note_release(true, c);
        }
        assert_eq!(f.trip(), Some(Trip { cause: Cause::DeadlineMisses, cycle: 22, action: Action::Descend }));
    }

    #[test]
    fn disabled_it_counts_but_never_acts() {
        let mut f = Failsafe::new(FailsafeLimits { enabled: false, ..limits() }, [400.0; 4]);
        f.check_state(1, 1, &[f64::NAN], LEVEL);
        assert_eq!(f.trip(), None);
        assert_eq!(f.would_have_tripped, 1);
        assert_eq!(f.command(2, Some([f64::NAN; 4])), [400.0; 4], "still never a NaN to the rotors");
    }
}
