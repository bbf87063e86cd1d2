//! Gaussian draws and per-sensor random streams, written out here for the same reason as the
//! disturbance generator: a seed must give the same sensor noise on every machine and every
//! dependency version, or the trajectory digest of a run with sensors stops being reproducible.
//!
//! The standard normal draw is Marsaglia's polar method on the crate's own xoshiro256**: two
//! uniforms in `[−1, 1)`, rejected unless `0 < s = u² + v² < 1`, give the two independent normals
//! `u·√(−2 ln s / s)` and `v·√(−2 ln s / s)`. It uses IEEE basic operations, `sqrt` (correctly
//! rounded by IEEE 754) and one `ln` per pair — no `sin`/`cos`, so the only libm function the
//! stream depends on is `ln`. The second normal of a pair is kept and returned by the next call,
//! so a stream's values depend only on its seed and on how many draws came before.
//!
//! Each sensor draws from its own stream ([`Stream`]), derived from one run seed with a SplitMix64
//! finaliser, so adding a draw to one sensor (or enabling it) never shifts another's noise.

use crate::Xoshiro256StarStar;

/// The independent noise streams of the sensor suite, one per sensor. The tag values are part of
/// the reproducibility contract: changing one changes every run's noise for that sensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stream {
    Gyroscope,
    Accelerometer,
    Position,
}

impl Stream {
    fn tag(self) -> u64 {
        match self {
            Self::Gyroscope => 1,
            Self::Accelerometer => 2,
            Self::Position => 3,
        }
    }
}

/// SplitMix64's output function (Steele, Lea & Flood 2014): a bijective 64-bit mixer.
#[inline]
fn mix64(mut x: u64) -> u64 {
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// The seed of `stream` for run seed `seed`: `mix64(seed ^ mix64(tag · γ))`, γ the golden-ratio
/// increment of SplitMix64. Mixing the tag first keeps streams of nearby seeds apart (a plain
/// `seed + tag` would make sensor 2 of seed 7 the sensor 1 of seed 8).
pub fn stream_seed(seed: u64, stream: Stream) -> u64 {
    mix64(seed ^ mix64(stream.tag().wrapping_mul(0x9E37_79B9_7F4A_7C15)))
}

/// Standard normal draws, N(0, 1), by the polar method over xoshiro256**.
#[derive(Debug, Clone, PartialEq)]
pub struct Gaussian {
    rng: Xoshiro256StarStar,
    spare: Option<f64>,
}

impl Gaussian {
    /// A generator seeded directly with `seed`.
    pub fn new(seed: u64) -> Self {
        Self { rng: Xoshiro256StarStar::seed_from_u64(seed), spare: None }
    }

    /// The generator of `stream` for run seed `seed`.
    pub fn for_stream(seed: u64, stream: Stream) -> Self {
        Self::new(stream_seed(seed, stream))
    }

    /// The next standard normal value.
    #[inline]
    pub fn draw(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        loop {
            let u = 2.0 * self.rng.next_unit() - 1.0;
            let v = 2.0 * self.rng.next_unit() - 1.0;
            let s = u * u + v * v;
            // Accepted with probability π/4; s = 0 would give ln 0.
            if s > 0.0 && s < 1.0 {
                let f = (-2.0 * s.ln() / s).sqrt();
                self.spare = Some(v * f);
                return u * f;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_draws_bit_for_bit() {
        let (mut a, mut b) = (Gaussian::new(42), Gaussian::new(42));
        for _ in 0..1000 {
            assert_eq!(a.draw().to_bits(), b.draw().to_bits());
        }
    }

    #[test]
    fn streams_of_one_seed_differ_and_nearby_seeds_do_not_share_streams() {
        let seeds = [7u64, 8];
        let streams = [Stream::Gyroscope, Stream::Accelerometer, Stream::Position];
        let mut all: Vec<u64> = seeds.iter().flat_map(|&s| streams.map(|t| stream_seed(s, t))).collect();
        all.sort_unstable();
        all.dedup();
        assert_eq!(all.len(), 6);
    }

    #[test]
    fn draws_have_zero_mean_unit_variance_and_gaussian_tails() {
        let mut sut = Gaussian::new(3);
        let n = 200_000;
        let (mut sum, mut sum_sq, mut beyond_2, mut beyond_3) = (0.0, 0.0, 0u32, 0u32);
        for _ in 0..n {
            let z = sut.draw();
            sum += z;
            sum_sq += z * z;
            beyond_2 += u32::from(z.abs() > 2.0);
            beyond_3 += u32::from(z.abs() > 3.0);
        }
        let mean = sum / f64::from(n);
        let var = sum_sq / f64::from(n) - mean * mean;
        // Five standard errors: mean 1/√n, variance √(2/n).
        assert!(mean.abs() < 5.0 / f64::from(n).sqrt(), "mean {mean}");
        assert!((var - 1.0).abs() < 5.0 * (2.0 / f64::from(n)).sqrt(), "variance {var}");
        // P(|z| > 2) = 0.0455, P(|z| > 3) = 0.0027.
        let (p2, p3) = (f64::from(beyond_2) / f64::from(n), f64::from(beyond_3) / f64::from(n));
        assert!((p2 - 0.0455).abs() < 0.003, "P(|z|>2) = {p2}");
        assert!((p3 - 0.0027).abs() < 0.0006, "P(|z|>3) = {p3}");
    }
}
