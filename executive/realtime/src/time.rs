//! CLOCK_MONOTONIC: stamps and absolute-deadline sleeps.
//!
//! Stamps read the clock through the vDSO (no system call). Sleeps are `clock_nanosleep` with
//! `TIMER_ABSTIME`, as cyclictest does: a late wake-up does not shift later releases, so jitter
//! never accumulates into drift.

/// Now, in nanoseconds of CLOCK_MONOTONIC.
#[inline]
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    #[allow(unsafe_code)]
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// System time (CLOCK_REALTIME, ns since the Unix epoch) minus CLOCK_MONOTONIC, now: of five
/// readings of system time each between two of CLOCK_MONOTONIC, the one bracketed tightest.
/// ROS 2 stamps are system time; this moves the run's stamps there.
pub fn system_minus_monotonic_ns() -> i64 {
    let system_ns = || std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as i64);
    (0..5)
        .map(|_| {
            let before = now_ns() as i64;
            let system = system_ns();
            let after = now_ns() as i64;
            (system - (before + after) / 2, after - before)
        })
        .min_by_key(|r| r.1)
        .map_or(0, |r| r.0)
}

/// Sleeps until CLOCK_MONOTONIC reaches `deadline_ns` (returns at once if it has passed).
/// Restarts after signals, so only the deadline ends it.
#[inline]
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = libc::timespec { tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t, tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long };
    loop {
        // SAFETY: `ts` is a valid timespec; the remainder pointer may be null with TIMER_ABSTIME.
        #[allow(unsafe_code)]
        let rc = unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, std::ptr::null_mut()) };
        if rc != libc::EINTR {
            return;
        }
    }
}

/// Sleeps until `spin_ns` before the deadline, then spins to it: the sleep absorbs most of the
/// wait, the spin hides the kernel's wake-up latency (when it is smaller than `spin_ns`).
#[inline]
pub fn wait_until_ns(deadline_ns: u64, spin_ns: u64) {
    if spin_ns == 0 {
        return sleep_until_ns(deadline_ns);
    }
    sleep_until_ns(deadline_ns.saturating_sub(spin_ns));
    while now_ns() < deadline_ns {
        std::hint::spin_loop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absolute_sleep_never_returns_early() {
        for _ in 0..20 {
            let deadline = now_ns() + 200_000;
            sleep_until_ns(deadline);
            assert!(now_ns() >= deadline);
        }
        let deadline = now_ns() + 300_000;
        wait_until_ns(deadline, 100_000);
        assert!(now_ns() >= deadline);
    }

    #[test]
    fn a_past_deadline_returns_at_once() {
        let t = now_ns();
        sleep_until_ns(t.saturating_sub(1_000_000));
        assert!(now_ns() - t < 50_000_000, "returned within 50 ms even on a loaded machine");
    }
}

/// A duration given on a command line in seconds, checked: finite, not negative, and within
/// what `Duration` holds. The error names the option and the value.
pub fn checked_seconds(option: &str, seconds: f64) -> Result<std::time::Duration, String> {
    if !seconds.is_finite() || seconds < 0.0 {
        return Err(format!("{option} must be a finite number of seconds, 0 or more (got {seconds})"));
    }
    std::time::Duration::try_from_secs_f64(seconds).map_err(|_| format!("{option} is too long (got {seconds} s)"))
}

#[cfg(test)]
mod checked_tests {
    use super::checked_seconds;

    #[test]
    fn bad_durations_are_refused_by_name_and_value() {
        assert_eq!(checked_seconds("--wait", 1.5).unwrap(), std::time::Duration::from_millis(1500));
        for bad in [f64::INFINITY, f64::NAN, -1.0, 1e20] {
            let e = checked_seconds("--wait", bad).unwrap_err();
            assert!(e.contains("--wait") && e.contains(&bad.to_string()), "{e}");
        }
    }
}
