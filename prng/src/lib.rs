//! The stack's one pseudo-random generator: a 64-bit linear congruential generator with Knuth's
//! MMIX constants (x <- 6364136223846793005 x + 1442695040888963407 mod 2^64), seeded, so a
//! test's random cases, a bench's data and the synthetic EEG are the same on every machine.
//! Not for anything that must be unpredictable. The simulated range sensor keeps its own
//! xorshift64* noise, part of the scenario's recorded figures.
//!
//! The first outputs for seed 12345 are checked against Python's integer arithmetic
//! (`tools/reference/prng.py`).

/// The generator's multiplier.
pub const MULTIPLIER: u64 = 6364136223846793005;
/// The generator's increment.
pub const INCREMENT: u64 = 1442695040888963407;

/// A seeded LCG.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Lcg(pub u64);

impl Lcg {
    /// The generator whose state is `seed`.
    pub const fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next state.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_mul(MULTIPLIER).wrapping_add(INCREMENT);
        self.0
    }

    /// The next state's top 53 bits, as a float in [0, 2^53).
    pub fn next53(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        self.next53() / (1u64 << 53) as f64
    }

    /// Uniform in (0, 1): never 0, so its logarithm is finite.
    pub fn open_unit(&mut self) -> f64 {
        (self.next53() + 0.5) / (1u64 << 53) as f64
    }

    /// Uniform in [-1, 1).
    pub fn symmetric(&mut self) -> f64 {
        self.unit() * 2.0 - 1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// tools/reference/prng.py's output for seed 12345 (Python integers, mod 2^64).
    #[test]
    fn matches_the_reference_sequence() {
        let mut g = Lcg::new(12345);
        assert_eq!(g.next_u64(), 2021368500568277588);
        assert_eq!(g.next_u64(), 4895494634720187923);
        assert_eq!(g.next_u64(), 16336879138292273062);
        let mut g = Lcg::new(12345);
        assert_eq!(g.unit(), 0.10957860598549463);
        assert_eq!(g.unit(), 0.26538529591773785);
        let mut g = Lcg::new(12345);
        assert_eq!(g.symmetric(), 0.10957860598549463 * 2.0 - 1.0);
        let mut g = Lcg::new(0);
        for _ in 0..1000 {
            let (u, o) = (g.unit(), g.open_unit());
            assert!((0.0..1.0).contains(&u) && o > 0.0 && o < 1.0);
        }
    }
}
