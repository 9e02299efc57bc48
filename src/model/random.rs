//! A small, seedable random source for reproducible sampling (synthetic measurement noise,
//! parametric bootstrap of mount parameters): the same seed gives the same numbers on every
//! machine and thread count.

use std::f64::consts::PI;

/// splitmix64 (Steele, Lea, Flood 2014): a small, seeded, portable generator, so that generated
/// data are the same on every machine and need no `rand` crate.
#[derive(Clone, Debug)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in (0, 1]: the top 53 bits, plus one, over 2^53.
    pub fn next_f64(&mut self) -> f64 {
        ((self.next_u64() >> 11) + 1) as f64 / (1u64 << 53) as f64
    }

    /// Two independent standard normals by Box-Muller from two uniforms `u1, u2`:
    /// `sqrt(-2 ln u1) (cos 2 pi u2, sin 2 pi u2)`.
    pub fn normal_pair(&mut self) -> (f64, f64) {
        let u1 = self.next_f64();
        let u2 = self.next_f64();
        let r = (-2.0 * u1.ln()).sqrt();
        (r * (2.0 * PI * u2).cos(), r * (2.0 * PI * u2).sin())
    }
}
