//! How many roots a real polynomial has on an interval, counted rather than scanned: the
//! polynomial in the Bernstein basis of the interval, whose coefficients' sign changes bound its
//! roots there from above, with the same parity (Descartes' rule in that basis); 0 or 1 change
//! is an exact count. Where more remain, the interval is split at its geometric mean (the
//! amplitudes live on a log scale) and each half counted, until every piece has at most one
//! change. A double root, or two roots closer than the splits can part, leaves a piece
//! undecided: that is said ([`RootCount::Cluster`]), not guessed.
//!
//! The coefficients are rounded: only an exact zero counts as zero, so a coefficient that
//! rounding pushed across zero can only add sign changes (more splitting, or a cluster said)
//! or remove a pair of them, which is a root pair no floating-point count (or scan) decides.

/// The highest degree counted (the polynomial's coefficients live on the stack).
pub(super) const MAX_DEGREE: usize = 24;

/// Halvings (in `ln x`) of a piece before it is declared undecided: 5 decades in 2^-30 of
/// themselves is far below any amplitude a fit resolves.
const MAX_DEPTH: u32 = 30;

/// The roots of a polynomial on an interval, counted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RootCount {
    /// Exactly this many distinct roots.
    Exactly(usize),
    /// At least two roots too close to part (or a double root): more than one, as far as a
    /// floating-point count can tell.
    Cluster,
}

/// The roots in `[a, b]` (`0 < a < b`) of `sum_k c[k] x^k`; `None` if the degree is above
/// [`MAX_DEGREE`] or the polynomial is zero.
pub fn roots_between(c: &[f64], a: f64, b: f64) -> Option<RootCount> {
    let degree = c.iter().rposition(|&v| v != 0.0)?;
    if degree > MAX_DEGREE || !(0.0 < a && a < b) || c.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let m = degree + 1;
    let mut bern = [0.0; MAX_DEGREE + 1];
    bernstein_on(&c[..m], a, b, &mut bern[..m]);
    let ends = (bern[0] == 0.0) as usize + (bern[m - 1] == 0.0) as usize;
    let inner = count_open(&bern[..m], a, b, 0)?;
    Some(match inner {
        Inner::Exactly(n) => RootCount::Exactly(n + ends),
        Inner::Cluster => RootCount::Cluster,
    })
}

enum Inner {
    Exactly(usize),
    Cluster,
}

/// The roots in the open interval `(a, b)` of the polynomial with Bernstein coefficients
/// `bern` there.
fn count_open(bern: &[f64], a: f64, b: f64, depth: u32) -> Option<Inner> {
    let changes = sign_changes(bern);
    if changes <= 1 {
        return Some(Inner::Exactly(changes));
    }
    if depth >= MAX_DEPTH {
        return Some(Inner::Cluster);
    }
    let mid = (a * b).sqrt();
    let m = bern.len();
    let (mut left, mut right) = ([0.0; MAX_DEGREE + 1], [0.0; MAX_DEGREE + 1]);
    split(bern, (mid - a) / (b - a), &mut left[..m], &mut right[..m]);
    let at_mid = (left[m - 1] == 0.0) as usize;
    match (count_open(&left[..m], a, mid, depth + 1)?, count_open(&right[..m], mid, b, depth + 1)?) {
        (Inner::Exactly(l), Inner::Exactly(r)) => Some(Inner::Exactly(l + r + at_mid)),
        _ => Some(Inner::Cluster),
    }
}

/// Sign changes of the coefficients, zeros skipped.
fn sign_changes(bern: &[f64]) -> usize {
    let mut last = 0.0;
    let mut changes = 0;
    for &v in bern.iter().filter(|&&v| v != 0.0) {
        if last != 0.0 && (v > 0.0) != (last > 0.0) {
            changes += 1;
        }
        last = v;
    }
    changes
}

/// The Bernstein coefficients on `[a, b]` of `sum_k c[k] x^k` (degree `c.len() - 1`).
fn bernstein_on(c: &[f64], a: f64, b: f64, out: &mut [f64]) {
    let n = c.len() - 1;
    // Taylor shift to `a`, then scale by the width: `q(t) = p(a + (b - a) t)`.
    let mut q = [0.0; MAX_DEGREE + 1];
    q[..=n].copy_from_slice(c);
    for i in 0..n {
        for j in (i..n).rev() {
            q[j] += a * q[j + 1];
        }
    }
    let h = b - a;
    let mut scale = 1.0;
    for v in q.iter_mut().take(n + 1) {
        *v *= scale;
        scale *= h;
    }
    // `b_i = sum_{j <= i} C(i, j) / C(n, j) q_j`.
    for (i, o) in out.iter_mut().enumerate() {
        let mut sum = 0.0;
        let mut ratio = 1.0; // C(i, j) / C(n, j), from j = 0
        for (j, &qj) in q.iter().enumerate().take(i + 1) {
            sum += ratio * qj;
            ratio *= (i - j) as f64 / (n - j) as f64;
        }
        *o = sum;
    }
}

/// De Casteljau: `bern` on `[0, 1]` split at `t` into its coefficients on `[0, t]` and `[t, 1]`.
fn split(bern: &[f64], t: f64, left: &mut [f64], right: &mut [f64]) {
    let m = bern.len();
    let mut work = [0.0; MAX_DEGREE + 1];
    work[..m].copy_from_slice(bern);
    for r in 0..m {
        left[r] = work[0];
        right[m - 1 - r] = work[m - 1 - r];
        for i in 0..m - 1 - r {
            work[i] = (1.0 - t) * work[i] + t * work[i + 1];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `prod (x - r)` times `scale`, monomial coefficients from the constant up.
    fn from_roots(roots: &[f64], scale: f64) -> Vec<f64> {
        let mut c = vec![scale];
        for &r in roots {
            let mut next = vec![0.0; c.len() + 1];
            for (k, &v) in c.iter().enumerate() {
                next[k + 1] += v;
                next[k] -= r * v;
            }
            c = next;
        }
        c
    }

    #[test]
    fn counts_roots_it_is_given() {
        let (a, b) = (1e-5, 1.0);
        let cases: &[(&[f64], usize)] = &[
            (&[], 0),
            (&[0.3], 1),
            (&[2e-5, 0.5], 2),
            (&[3e-5, 3.3e-5, 0.2], 3),             // a close pair at the low end
            (&[0.4, 0.400001, 0.9, 2.0, -1.0], 3), // a pair 1e-6 apart; roots outside
            (&[1e-6, 0.05, 0.051, 0.052, 0.7, 0.71], 5),
            (&[1.5, 3.0], 0),
        ];
        for &(roots, expected) in cases {
            // A positive factor with no real root keeps the degree up and the count unchanged.
            let mut c = from_roots(roots, -3.7);
            let bump = [1.0, -0.2, 1.0]; // x^2 - 0.2 x + 1 > 0
            let mut d = vec![0.0; c.len() + 2];
            for (i, &u) in c.iter().enumerate() {
                for (j, &v) in bump.iter().enumerate() {
                    d[i + j] += u * v;
                }
            }
            c = d;
            assert_eq!(roots_between(&c, a, b), Some(RootCount::Exactly(expected)), "{roots:?}");
        }
    }

    #[test]
    fn a_double_root_is_a_cluster_not_one_or_zero() {
        // Exact in binary: the double root stays double through every split.
        let c = from_roots(&[0.25, 0.25], 1.0);
        assert_eq!(roots_between(&c, 1e-5, 1.0), Some(RootCount::Cluster));
        // Rounded: it may come out as two roots a hair apart, never as one.
        let c = from_roots(&[0.3, 0.3], 1.0);
        let n = roots_between(&c, 1e-5, 1.0);
        assert!(matches!(n, Some(RootCount::Cluster | RootCount::Exactly(2))), "{n:?}");
        // A pair split by a hair that rounding still resolves is counted as two.
        let c = from_roots(&[0.3, 0.3 + 1e-5], 1.0);
        assert_eq!(roots_between(&c, 1e-5, 1.0), Some(RootCount::Exactly(2)));
    }

    #[test]
    fn roots_at_the_ends_count() {
        // Roots and ends exact in binary, so the ends' values are exactly zero.
        let c = from_roots(&[0.25, 0.5, 1.0], 1.0);
        assert_eq!(roots_between(&c, 0.25, 1.0), Some(RootCount::Exactly(3)));
        assert_eq!(roots_between(&[0.0, 0.0], 1e-5, 1.0), None);
    }

    /// Against the sign changes of a dense scan, on polynomials with random roots well apart.
    #[test]
    fn agrees_with_a_dense_scan_where_roots_are_apart() {
        let mut lcg = crate::solve::test_random::Lcg::new(12345_u64);
        let mut rand = move || lcg.unit();
        for _ in 0..300 {
            let count = (rand() * 7.0) as usize;
            let mut roots: Vec<f64> = (0..count).map(|_| 1e-5_f64 * 1e5_f64.powf(rand() * 1.2)).collect();
            roots.sort_by(f64::total_cmp);
            if roots.windows(2).any(|w| w[1] / w[0] < 1.05) {
                continue;
            }
            let c = from_roots(&roots, 1.0 + rand());
            let eval = |x: f64| c.iter().rev().fold(0.0, |s, &v| s * x + v);
            let scan = 20000;
            let changes = (1..scan)
                .filter(|&k| {
                    let x = |k: usize| 1e-5 * 1e5_f64.powf(k as f64 / (scan - 1) as f64);
                    eval(x(k - 1)).signum() != eval(x(k)).signum()
                })
                .count();
            assert_eq!(roots_between(&c, 1e-5, 1.0), Some(RootCount::Exactly(changes)), "{roots:?}");
        }
    }
}
