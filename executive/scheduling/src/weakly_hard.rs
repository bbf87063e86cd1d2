//! A task's weakly-hard profile, counted exactly over every release: the longest run of
//! consecutive deadline misses and of consecutive skipped releases, and for windows of K = 10,
//! 100 and 1000 consecutive releases the most misses any one window held. This is the form of
//! the (m, K) constraints of weakly-hard control (Bernat et al., IEEE TC 2001; Maggio et al.,
//! ECRTS 2020: stability under at most n consecutive misses): a loop shown to tolerate "at most
//! m misses in any K" is judged against these figures of a measured run.
//!
//! A miss is a release that ended after its deadline or was skipped: a skipped job, like a late
//! one, delivered nothing on time. The last 1024 outcomes are kept in a fixed bit ring, so each
//! release costs a few word operations and nothing is allocated.

/// The window lengths counted, in releases.
pub const WINDOWS: [usize; 3] = [10, 100, 1000];

const RING_BITS: usize = 1024;
const WORDS: usize = RING_BITS / 64;
// The outcome leaving a window must still be in the ring.
const _: () = assert!(WINDOWS[WINDOWS.len() - 1] < RING_BITS);

/// The profile of one task, fed one outcome per release.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WeaklyHard {
    ring: [u64; WORDS],
    releases: u64,
    in_window: [u32; WINDOWS.len()],
    max_in_window: [u32; WINDOWS.len()],
    consecutive_misses: u64,
    consecutive_skips: u64,
    max_consecutive_misses: u64,
    max_consecutive_skips: u64,
}

impl Default for WeaklyHard {
    fn default() -> Self {
        Self {
            ring: [0; WORDS],
            releases: 0,
            in_window: [0; WINDOWS.len()],
            max_in_window: [0; WINDOWS.len()],
            consecutive_misses: 0,
            consecutive_skips: 0,
            max_consecutive_misses: 0,
            max_consecutive_skips: 0,
        }
    }
}

impl WeaklyHard {
    fn bit(&self, release: u64) -> bool {
        let i = (release % RING_BITS as u64) as usize;
        self.ring[i / 64] >> (i % 64) & 1 == 1
    }

    /// Notes the next release: whether it missed its deadline, and whether it was skipped (a
    /// skipped release is a miss too).
    #[inline]
    pub fn note(&mut self, missed: bool, skipped: bool) {
        let miss = missed || skipped;
        let n = self.releases;
        for (w, &k) in WINDOWS.iter().enumerate() {
            if n >= k as u64 && self.bit(n - k as u64) {
                self.in_window[w] -= 1;
            }
            if miss {
                self.in_window[w] += 1;
            }
            self.max_in_window[w] = self.max_in_window[w].max(self.in_window[w]);
        }
        let i = (n % RING_BITS as u64) as usize;
        let mask = 1u64 << (i % 64);
        if miss { self.ring[i / 64] |= mask } else { self.ring[i / 64] &= !mask }
        self.releases += 1;
        self.consecutive_misses = if miss { self.consecutive_misses + 1 } else { 0 };
        self.consecutive_skips = if skipped { self.consecutive_skips + 1 } else { 0 };
        self.max_consecutive_misses = self.max_consecutive_misses.max(self.consecutive_misses);
        self.max_consecutive_skips = self.max_consecutive_skips.max(self.consecutive_skips);
    }

    pub fn max_consecutive_misses(&self) -> u64 {
        self.max_consecutive_misses
    }

    pub fn max_consecutive_skipped(&self) -> u64 {
        self.max_consecutive_skips
    }

    /// For each of [`WINDOWS`]: its length and the most misses any window of that many
    /// consecutive releases held (a run shorter than the window: all of it).
    pub fn windows(&self) -> [(usize, u32); WINDOWS.len()] {
        std::array::from_fn(|w| (WINDOWS[w], self.max_in_window[w]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The figures by brute force over the whole pattern.
    fn brute(pattern: &[(bool, bool)]) -> (u64, u64, [u32; 3]) {
        let miss: Vec<bool> = pattern.iter().map(|&(m, s)| m || s).collect();
        let longest = |v: &[bool]| v.split(|b| !b).map(<[bool]>::len).max().unwrap_or(0) as u64;
        let skips: Vec<bool> = pattern.iter().map(|&(_, s)| s).collect();
        let windows = WINDOWS.map(|k| {
            if miss.len() <= k {
                return miss.iter().filter(|&&b| b).count() as u32;
            }
            miss.windows(k).map(|w| w.iter().filter(|&&b| b).count() as u32).max().unwrap_or(0)
        });
        (longest(&miss), longest(&skips), windows)
    }

    fn fed(pattern: &[(bool, bool)]) -> WeaklyHard {
        let mut sut = WeaklyHard::default();
        for &(m, s) in pattern {
            sut.note(m, s);
        }
        sut
    }

    fn figures(w: &WeaklyHard) -> (u64, u64, [u32; 3]) {
        (w.max_consecutive_misses(), w.max_consecutive_skipped(), w.windows().map(|(_, n)| n))
    }

    #[test]
    fn known_patterns_give_their_figures() {
        // Nothing missed.
        assert_eq!(figures(&fed(&[(false, false); 5000])), (0, 0, [0, 0, 0]));
        // One burst of 7 misses, the last 3 of them skipped, at release 500 of 5000.
        let mut p = vec![(false, false); 5000];
        for (i, r) in p.iter_mut().enumerate().skip(500).take(7) {
            *r = (i < 504, i >= 504);
        }
        assert_eq!(figures(&fed(&p)), (7, 3, [7, 7, 7]));
        // A miss every 5th release: 2 in any 10, 20 in any 100, 200 in any 1000; never two in a row.
        let p: Vec<_> = (0..5000).map(|i| (i % 5 == 0, false)).collect();
        assert_eq!(figures(&fed(&p)), (1, 0, [2, 20, 200]));
        // Two bursts of 4 misses, 4 releases apart: a window of 10 holds 6 of the 8.
        let mut p = vec![(false, false); 300];
        for i in (100..104).chain(108..112) {
            p[i] = (true, false);
        }
        let got = figures(&fed(&p));
        assert_eq!(got, brute(&p));
        assert_eq!(got.2[0], 6, "releases 100..110 hold 4 + 2");
    }

    #[test]
    fn the_ring_wraps_exactly_over_long_random_patterns() {
        // A fixed xorshift, so the patterns are the same every run.
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        for density in [2u64, 10, 50, 300] {
            let p: Vec<(bool, bool)> = (0..20_000).map(|_| { let r = next(); (r % density == 0, r % (density * 7) == 1) }).collect();
            assert_eq!(figures(&fed(&p)), brute(&p), "one miss in about {density}");
        }
        // Shorter than the windows: the whole run counts.
        let p = [(true, false), (false, false), (true, true)];
        assert_eq!(figures(&fed(&p)), (1, 1, [2, 2, 2]));
    }
}
