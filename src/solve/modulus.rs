//! The modulus of a complex number without `hypot`'s library call where that cannot overflow or
//! lose digits: the harmonic amplitudes on the continuation's path (a tenth of system B's
//! continuation time went to `hypot`) and the level function's `|H|` at every grid node share it.

/// `|s + i c|`: `sqrt(s^2 + c^2)` where the sum of squares is far from overflow and underflow
/// (within two roundings of the exact value; `hypot` is within one), `hypot` elsewhere (and for
/// numbers not finite). Above `1e-290` the larger square is normal and a smaller one lost to
/// underflow is below `1e-17` of it; below `1e290` the sum is finite.
#[inline]
pub fn magnitude(s: f64, c: f64) -> f64 {
    let sq = s * s + c * c;
    if (1e-290..=1e290).contains(&sq) {
        sq.sqrt()
    } else {
        s.hypot(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Complex;

    #[test]
    fn magnitude_is_hypot_to_an_ulp_over_the_whole_range() {
        // Components from 1e-300 to 1e300 (the square root's range and hypot's beyond it),
        // ratios up to 1e40 apart, both signs: within 2 ulps of hypot (itself within one of
        // the exact value); zeros, infinities and NaN as hypot has them.
        let mut lcg = crate::solve::test_random::Lcg::new(41);
        let (mut by_root, mut by_hypot) = (0, 0);
        for _ in 0..200_000 {
            let s = lcg.signed() * 10f64.powf(300.0 * lcg.signed());
            let c = (s * lcg.signed() * 10f64.powf(20.0 * lcg.signed())).clamp(-f64::MAX, f64::MAX);
            let (m, h) = (magnitude(s, c), s.hypot(c));
            assert!((m - h).abs() <= 2.0 * f64::EPSILON * h, "|({s:e}, {c:e})| = {m:e}, hypot {h:e}");
            if (1e-290..=1e290).contains(&(s * s + c * c)) {
                by_root += 1
            } else {
                by_hypot += 1
            }
        }
        assert!(by_root > 1000 && by_hypot > 1000, "both ways taken: {by_root}, {by_hypot}");
        for (s, c) in [(0.0, 0.0), (-0.0, 0.0), (3.0, -4.0), (f64::MIN_POSITIVE, 0.0), (1e300, 1e300), (5e-324, 5e-324)]
        {
            assert_eq!(magnitude(s, c), s.hypot(c), "({s:e}, {c:e})");
        }
        assert_eq!(magnitude(f64::INFINITY, f64::NAN), f64::INFINITY);
        assert_eq!(magnitude(1.0, f64::NEG_INFINITY), f64::INFINITY);
        assert!(magnitude(f64::NAN, 1.0).is_nan());
    }

    /// The modulus by the sum of squares is `hypot`'s to two roundings over the whole range
    /// where it is taken, parts of any relative size and sign and zeros included; outside it
    /// (huge, tiny, infinite or NaN parts) it is `hypot`'s, bit for bit.
    #[test]
    fn the_modulus_is_hypots_to_two_roundings_and_hypot_outside_its_range() {
        let mut rng = crate::solve::test_random::Lcg::new(19);
        let mut taken = 0;
        for case in 0..20_000 {
            let big = rng.signed() * 10f64.powi((rng.unit() * 600.0) as i32 - 300);
            let small = match case % 4 {
                0 => 0.0,
                1 => big * rng.signed(),
                _ => big * rng.signed() * 10f64.powi(-((rng.unit() * 40.0) as i32)),
            };
            let h = if case % 2 == 0 { Complex::new(big, small) } else { Complex::new(small, big) };
            let (m, reference) = (magnitude(h.re, h.im), h.re.hypot(h.im));
            if (1e-150..=1e150).contains(&big.abs()) {
                taken += 1;
                assert!((m - reference).abs() <= 2.0 * f64::EPSILON * reference, "{h}: {m:e} vs {reference:e}");
            } else {
                assert_eq!(m.to_bits(), reference.to_bits(), "{h}");
            }
        }
        assert!(taken > 8_000, "{taken} moduli by the sum of squares");
        for h in [Complex::new(f64::INFINITY, f64::NAN), Complex::new(f64::NAN, 1.0), Complex::new(0.0, 0.0)] {
            let (m, reference) = (magnitude(h.re, h.im), h.re.hypot(h.im));
            assert!(m.to_bits() == reference.to_bits() || m.is_nan() && reference.is_nan(), "{h}: {m} vs {reference}");
        }
    }
}
