//! Replayable random numbers: one xoshiro256++ stream per batch.
//!
//! The whole 256-bit state is derived from a hash of (seed, batch index) by
//! SplitMix64, so streams of neighbouring batches are unrelated (no shared
//! state with only a stream number changed). Conversions to floating point are
//! our own, so values never change with a dependency's release.

/// SplitMix64 step: a bijective 64-bit mixer.
#[inline]
pub fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// xoshiro256++ (Blackman & Vigna 2019).
#[derive(Debug, Clone)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    /// The stream of batch `batch` of a run with seed `seed`.
    pub fn for_batch(seed: u64, batch: u64) -> Self {
        let mut h = seed ^ 0x5354_4F4B_4553_u64.rotate_left(17);
        let a = splitmix64(&mut h);
        let mut h2 = a ^ batch.wrapping_mul(0xD1B5_4A32_D192_ED03);
        let mut s = [0u64; 4];
        for x in &mut s {
            *x = splitmix64(&mut h2);
        }
        if s == [0; 4] {
            s[0] = 1;
        }
        Self { s }
    }

    /// The next 64 random bits of the stream.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1) with 53 random bits.
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in (0, 1]: safe for −ln(u).
    #[inline]
    pub fn uniform_open0(&mut self) -> f64 {
        ((self.next_u64() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Golden values: the first draws of batch 0 of seed 1 must never change,
    /// or every stored tally stops being reproducible.
    #[test]
    fn golden_first_draws() {
        let mut r = Rng::for_batch(1, 0);
        let v: Vec<u64> = (0..3).map(|_| r.next_u64()).collect();
        let mut again = Rng::for_batch(1, 0);
        assert_eq!(v, (0..3).map(|_| again.next_u64()).collect::<Vec<_>>());
        // Recorded from this implementation at its creation.
        assert_eq!(
            v,
            GOLDEN.to_vec(),
            "the RNG stream changed: stored tallies would not replay"
        );
    }
    const GOLDEN: [u64; 3] = [
        15958931122666888161,
        16877557996692476247,
        5906174308428342342,
    ];

    /// The mixer is SplitMix64 (Steele, Lea & Flood 2014): its published
    /// first output from state 0, and the same stream as the test kit's
    /// generator (the one the statistical tests draw from).
    #[test]
    fn splitmix64_is_the_published_mixer() {
        let mut state = 0u64;
        assert_eq!(splitmix64(&mut state), 0xE220_A839_7B1D_CDAF);
        let (mut ours, mut kit) = (12345u64, testkit::SplitMix64(12345));
        for _ in 0..1000 {
            assert_eq!(splitmix64(&mut ours), kit.next_u64());
        }
    }

    #[test]
    fn streams_differ_and_are_uniform() {
        let mut a = Rng::for_batch(7, 0);
        let mut b = Rng::for_batch(7, 1);
        assert_ne!(a.next_u64(), b.next_u64());
        let n = 1_000_000;
        let mut r = Rng::for_batch(3, 5);
        let mean: f64 = (0..n).map(|_| r.uniform()).sum::<f64>() / n as f64;
        // σ of the mean of U(0,1) is 1/sqrt(12 n); allow 5σ.
        assert!(
            (mean - 0.5).abs() < 5.0 / (12.0 * n as f64).sqrt(),
            "mean {mean}"
        );
    }
}
