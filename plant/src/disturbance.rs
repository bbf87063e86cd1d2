//! The seeded disturbance model: uniform acceleration in ±A m/s² on each axis, redrawn every
//! hold period (docs/reproduction.md, reading 6). The holding is the schedule's job; this module
//! draws.
//!
//! The generator is xoshiro256** seeded through SplitMix64, written out here rather than taken
//! from a crate, so a seed gives the same wind on every machine and every dependency version: the
//! trajectory digest depends on it.

use crate::Vec3;

/// xoshiro256** (Blackman & Vigna), seeded with SplitMix64.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Xoshiro256StarStar {
    s: [u64; 4],
}

impl Xoshiro256StarStar {
    pub fn seed_from_u64(seed: u64) -> Self {
        let mut z = seed;
        let mut split_mix = || {
            z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut x = z;
            x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            x ^ (x >> 31)
        };
        Self { s: [split_mix(), split_mix(), split_mix(), split_mix()] }
    }

    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in `[0, 1)` from the top 53 bits.
    pub fn next_unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// The hold rule: the generator draws at cycle 0 and every `hold_ticks` cycles after, and each
/// draw is in force from its cycle until the next draw. The in-process flight, the lockstep clock
/// and both participants ask this one rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DisturbanceHold {
    hold_ticks: u64,
}

impl DisturbanceHold {
    /// Draws held `hold_ticks` ticks each (at least 1).
    pub fn new(hold_ticks: u64) -> Self {
        Self { hold_ticks: hold_ticks.max(1) }
    }

    pub fn hold_ticks(self) -> u64 {
        self.hold_ticks
    }

    /// Whether a draw is made at `cycle`.
    #[inline]
    pub fn draws_at(self, cycle: u64) -> bool {
        cycle % self.hold_ticks == 0
    }

    /// The cycle of the draw in force at `cycle`.
    #[inline]
    pub fn in_force(self, cycle: u64) -> u64 {
        cycle - cycle % self.hold_ticks
    }

    /// The cycle of the `k`-th draw.
    #[inline]
    pub fn draw_cycle(self, k: u64) -> u64 {
        k * self.hold_ticks
    }
}

/// Draws disturbance accelerations, uniform in `[−amplitude, amplitude)` per axis.
#[derive(Debug, Clone, PartialEq)]
pub struct DisturbanceModel {
    amplitude: f64,
    rng: Xoshiro256StarStar,
}

impl DisturbanceModel {
    pub fn new(seed: u64, amplitude: f64) -> Self {
        Self { amplitude, rng: Xoshiro256StarStar::seed_from_u64(seed) }
    }

    /// The next held value (m/s², NED), drawn x, then y, then z.
    pub fn draw(&mut self) -> Vec3 {
        let a = self.amplitude;
        let mut axis = || a * (2.0 * self.rng.next_unit() - 1.0);
        let x = axis();
        let y = axis();
        let z = axis();
        Vec3::new(x, y, z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_draw_is_in_force_from_its_cycle_to_the_next() {
        let hold = DisturbanceHold::new(100);
        assert!(hold.draws_at(0) && hold.draws_at(200) && !hold.draws_at(150));
        assert_eq!((hold.in_force(0), hold.in_force(99), hold.in_force(100), hold.in_force(250)), (0, 0, 100, 200));
        assert_eq!(hold.draw_cycle(3), 300);
        assert_eq!(DisturbanceHold::new(0).hold_ticks(), 1, "at least one tick");
    }

    #[test]
    fn xoshiro_matches_the_reference_sequence() {
        // SplitMix64 seeded with 0 gives the reference implementation's first outputs
        // 0xe220a8397b1dcdaf, 0x6e789e6aa1b965f4, ...; xoshiro256** from that state:
        let mut sm = Xoshiro256StarStar::seed_from_u64(0);
        assert_eq!(sm.s[0], 0xe220_a839_7b1d_cdaf);
        assert_eq!(sm.s[1], 0x6e78_9e6a_a1b9_65f4);
        let first = sm.next_u64();
        assert_eq!(first, 0x6e78_9e6a_a1b9_65f4u64.wrapping_mul(5).rotate_left(7).wrapping_mul(9));
    }

    #[test]
    fn same_seed_same_wind_other_seed_other_wind() {
        let mut a = DisturbanceModel::new(7, 0.5);
        let mut b = DisturbanceModel::new(7, 0.5);
        let mut c = DisturbanceModel::new(8, 0.5);
        let (da, db, dc) = (a.draw(), b.draw(), c.draw());
        assert_eq!(da, db);
        assert_ne!(da, dc);
    }

    #[test]
    fn draws_are_bounded_and_roughly_uniform() {
        let mut sut = DisturbanceModel::new(42, 0.5);
        let n = 20_000;
        let mut sum = Vec3::zeros();
        let mut sum_sq = Vec3::zeros();
        for _ in 0..n {
            let d = sut.draw();
            assert!(d.iter().all(|v| (-0.5..0.5).contains(v)));
            sum += d;
            sum_sq += d.component_mul(&d);
        }
        let mean = sum / n as f64;
        let var = sum_sq / n as f64 - mean.component_mul(&mean);
        // Uniform on ±0.5: mean 0, variance 1/12 ≈ 0.0833. Five standard errors of slack.
        assert!(mean.amax() < 5.0 * (1.0f64 / 12.0 / n as f64).sqrt());
        assert!((var.add_scalar(-1.0 / 12.0)).amax() < 0.004);
    }
}
