//! The unit tests of [`super`]: the eigenvalues against nalgebra's and known spectra, the
//! sliced kernel and the balancing against reference loops, a settled decision within its
//! bounds (in a file of their own, which keeps the one they test under the line limit).

use super::*;

/// Each of `a` matched to a distinct one of `b` within `tol` (greedy nearest).
fn same_multiset(a: &[Complex<f64>], b: &[Complex<f64>], tol: f64) -> bool {
    if a.len() != b.len() {
        return false;
    }
    let mut used = vec![false; b.len()];
    a.iter().all(|x| {
        let best = (0..b.len()).filter(|&k| !used[k]).min_by(|&i, &j| (b[i] - x).norm().total_cmp(&(b[j] - x).norm()));
        best.is_some_and(|k| {
            used[k] = true;
            (b[k] - x).norm() <= tol
        })
    })
}

#[test]
fn the_eigenvalues_of_random_matrices_are_nalgebras() {
    // A small linear congruential generator: reproducible matrices of every size up to 40,
    // entries of mixed magnitude (as the equilibrated pencils have).
    let mut lcg = crate::solve::test_random::Lcg::new(0x2545_f491_4f6c_dd1d_u64);
    let mut next = move || lcg.signed();
    for n in 1..=40 {
        for _ in 0..3 {
            let a = DMatrix::from_fn(n, n, |_, _| {
                let v = next();
                v * 10f64.powi((3.0 * next()) as i32)
            });
            let norm = a.norm();
            let ours = eigenvalues(a.clone());
            let theirs: Vec<_> = a.complex_eigenvalues().iter().copied().collect();
            assert!(same_multiset(&ours, &theirs, 1e-8 * norm), "n = {n}: {ours:?} vs {theirs:?}");
        }
    }
}

#[test]
fn known_spectra_are_found() {
    // A companion matrix of (x - 1)(x - 2)(x^2 + 2x + 5) = x^4 - x^3 + x^2 - 11x + 10
    // ... roots 1, 2, -1 +- 2i; a rotation block; a diagonal with zeros (a Jordan-like block
    // of zeros, as the infinite eigenvalues give).
    let c = DMatrix::from_row_slice(
        4,
        4,
        &[1.0, -1.0, 11.0, -10.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0],
    );
    let expected = [Complex::new(1.0, 0.0), Complex::new(2.0, 0.0), Complex::new(-1.0, 2.0), Complex::new(-1.0, -2.0)];
    assert!(same_multiset(&eigenvalues(c), &expected, 1e-12), "companion");
    let jordan = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
    let e = eigenvalues(jordan);
    assert_eq!(e.len(), 3);
    assert!(e.iter().all(|l| l.norm() < 1e-12), "{e:?}");
    let rot = DMatrix::from_row_slice(2, 2, &[0.0, -3.0, 3.0, 0.0]);
    assert!(same_multiset(&eigenvalues(rot), &[Complex::new(0.0, 3.0), Complex::new(0.0, -3.0)], 1e-14));
    assert!(eigenvalues(DMatrix::zeros(0, 0)).is_empty());
}

/// The reference's loops, indexed as EISPACK writes them (row `i`, column `j`, 1-based).
mod reference {
    use super::super::Square;
    use std::ops::Range;

    pub fn balance(a: &mut Square) {
        let n = a.n;
        let at = |a: &Square, i: usize, j: usize| a.v[i + j * n];
        for _ in 0..100 {
            let mut done = true;
            for i in 0..n {
                let (mut r, mut c) = (0.0, 0.0);
                for j in (0..n).filter(|&j| j != i) {
                    c += at(a, j, i).abs();
                    r += at(a, i, j).abs();
                }
                if c == 0.0 || r == 0.0 {
                    continue;
                }
                let (s, mut f) = (c + r, 1.0);
                while c < r / 2.0 {
                    f *= 2.0;
                    c *= 4.0;
                }
                while c > r * 2.0 {
                    f /= 2.0;
                    c /= 4.0;
                }
                if (c + r) / f < 0.95 * s {
                    done = false;
                    (0..n).for_each(|j| a.v[i + j * n] *= 1.0 / f);
                    (0..n).for_each(|j| a.v[j + i * n] *= f);
                }
            }
            if done {
                break;
            }
        }
    }

    // Indexed as the reference is: the point of the copy.
    #[allow(clippy::needless_range_loop)]
    pub fn hessenberg(a: &mut Square) {
        let n = a.n;
        let (mut v, mut s) = (vec![0.0; n], vec![0.0; n]);
        for k in 0..n.saturating_sub(2) {
            let norm = (k + 1..n).map(|i| a.v[i + k * n] * a.v[i + k * n]).sum::<f64>().sqrt();
            if norm == 0.0 {
                continue;
            }
            let alpha = if a.v[k + 1 + k * n] > 0.0 { -norm } else { norm };
            (k + 1..n).for_each(|i| v[i] = a.v[i + k * n]);
            v[k + 1] -= alpha;
            let vv: f64 = (k + 1..n).map(|i| v[i] * v[i]).sum();
            if vv == 0.0 {
                continue;
            }
            let beta = 2.0 / vv;
            for j in k + 1..n {
                let d: f64 = (k + 1..n).map(|i| v[i] * a.v[i + j * n]).sum::<f64>() * beta;
                (k + 1..n).for_each(|i| a.v[i + j * n] -= d * v[i]);
            }
            a.v[k + 1 + k * n] = alpha;
            (k + 2..n).for_each(|i| a.v[i + k * n] = 0.0);
            s.iter_mut().for_each(|x| *x = 0.0);
            for j in k + 1..n {
                (0..n).for_each(|i| s[i] += a.v[i + j * n] * v[j]);
            }
            for j in k + 1..n {
                let f = beta * v[j];
                (0..n).for_each(|i| a.v[i + j * n] -= f * s[i]);
            }
        }
    }

    /// One line (a column for the reflection from the left, a row for the one from the
    /// right) of the bulge chase as the reference writes it, at the 0-based indices `at`:
    /// `p = c0 a0 + c1 a1 (+ c2 a2)`, `a2 -= p d2`, `a1 -= p d1`, `a0 -= p d0`, where a
    /// coefficient of one is the reference's missing factor (multiplying by one is exact).
    fn reflect(v: &mut [f64], at: [usize; 3], three: bool, [c0, c1, c2]: [f64; 3], [d0, d1, d2]: [f64; 3]) {
        let mut p = c0 * v[at[0]] + c1 * v[at[1]];
        if three {
            p += c2 * v[at[2]];
            v[at[2]] -= p * d2;
        }
        v[at[1]] -= p * d1;
        v[at[0]] -= p * d0;
    }

    /// The reflections by the reference's 1-based loops.
    pub struct Loops;

    impl super::super::Reflections for Loops {
        /// [`super::super::reflect_rows`] by the reference's 1-based loop: rows `k, k + 1, k + 2`
        /// with `k = row + 1`, columns `cols.start + 1..=cols.end`.
        fn rows(v: &mut [f64], n: usize, row: usize, cols: Range<usize>, three: bool, xyz: [f64; 3], [q, r]: [f64; 2]) {
            let k = row + 1;
            for j in cols.start + 1..=cols.end {
                let at = [0, 1, 2].map(|t| (k + t - 1) + (j - 1) * n);
                reflect(v, at, three, [1.0, q, r], xyz);
            }
        }

        /// [`super::super::reflect_columns`] by the reference's 1-based loop: columns
        /// `k, k + 1, k + 2` with `k = col + 1`, rows `rows.start + 1..=rows.end`.
        fn columns(
            v: &mut [f64],
            n: usize,
            col: usize,
            rows: Range<usize>,
            three: bool,
            xyz: [f64; 3],
            [q, r]: [f64; 2],
        ) {
            let k = col + 1;
            for i in rows.start + 1..=rows.end {
                let at = [0, 1, 2].map(|t| (i - 1) + (k + t - 1) * n);
                reflect(v, at, three, xyz, [1.0, q, r]);
            }
        }
    }
}

#[test]
fn the_sliced_kernel_gives_the_bits_of_the_reference_loops() {
    // Random matrices of every size up to 64 and shift-inverted companion pencils (a chain
    // of ones above blocks of mixed magnitude, exact zeros, as the stability pencils have):
    // balancing, the Hessenberg reduction and the eigenvalues, each to the bit.
    let mut lcg = crate::solve::test_random::Lcg::new(0x5851_f42d_4c95_7f2d_u64);
    let mut next = move || lcg.signed();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
    let cbits = |e: &[Complex<f64>]| e.iter().flat_map(|c| [c.re.to_bits(), c.im.to_bits()]).collect::<Vec<u64>>();
    let mut cases = 0;
    for n in 1..=64 {
        for kind in 0..2 {
            let a = match kind {
                0 => DMatrix::from_fn(n, n, |_, _| next() * 10f64.powi((3.0 * next()) as i32)),
                _ => {
                    let m = (n / 3).max(1);
                    let c = DMatrix::from_fn(n, n, |i, j| match i < n - m {
                        true => f64::from(u8::from(j == i + 1)),
                        false if next() < -0.4 => 0.0,
                        false => next() * 10f64.powi((4.0 * next()) as i32),
                    });
                    let shifted = &c + DMatrix::identity(n, n) * 1.7;
                    match shifted.lu().solve(&DMatrix::identity(n, n)) {
                        Some(inv) if inv.iter().all(|v| v.is_finite()) => inv,
                        _ => continue,
                    }
                }
            };
            let (mut ours, mut theirs) =
                (Square { n, v: a.as_slice().to_vec() }, Square { n, v: a.as_slice().to_vec() });
            balance(&mut ours);
            reference::balance(&mut theirs);
            assert_eq!(bits(&ours.v), bits(&theirs.v), "n = {n}, kind {kind}: balance");
            hessenberg(&mut ours);
            reference::hessenberg(&mut theirs);
            assert_eq!(bits(&ours.v), bits(&theirs.v), "n = {n}, kind {kind}: Hessenberg form");
            let (mut e, mut r) = (Vec::new(), Vec::new());
            assert!(hessenberg_eigenvalues(&mut ours, &mut e), "n = {n}, kind {kind}: no convergence");
            assert!(hessenberg_eigenvalues_by::<0, reference::Loops>(&mut theirs, &mut r), "n = {n}, kind {kind}");
            assert_eq!(cbits(&e), cbits(&r), "n = {n}, kind {kind}: eigenvalues");
            // And the eigenvalues are right: nalgebra's within rounding.
            let theirs: Vec<_> = a.complex_eigenvalues().iter().copied().collect();
            assert!(same_multiset(&e, &theirs, 1e-7 * a.norm()), "n = {n}, kind {kind}");
            cases += 1;
        }
    }
    assert!(cases > 120, "{cases} cases");
}

/// Balancing sums afresh at every visit below `KEPT_SUMS_FROM` (24) and from there keeps its
/// row and column sums through the scalings, summing afresh only where the decision is close;
/// matrices whose sums tie with the thresholds exactly (entries small powers of two and
/// zeros: ratios of exactly 1/2, 2, ...) and of widely mixed magnitude, of sizes on both
/// sides of it up to 130 (the size of a chain's pencils), give the reference loop's bits.
#[test]
fn balancing_with_kept_sums_gives_the_bits_of_the_loop() {
    let mut lcg = crate::solve::test_random::Lcg::new(0x2d35_8dcc_aa6c_78a5_u64);
    let mut next = move || lcg.signed();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
    let mut scaled = 0;
    for n in (1..=40).chain([64, 97, 130]) {
        for kind in 0..3 {
            let a = DMatrix::from_fn(n, n, |_, _| match kind {
                0 => [0.0, 0.0, 0.5, 1.0, 1.0, 2.0, 4.0, -1.0][((next() + 1.0) * 4.0) as usize % 8],
                1 => next() * 10f64.powi((12.0 * next()) as i32),
                _ => next().signum() * 2f64.powi((20.0 * next()) as i32),
            });
            let (mut ours, mut theirs) =
                (Square { n, v: a.as_slice().to_vec() }, Square { n, v: a.as_slice().to_vec() });
            balance(&mut ours);
            reference::balance(&mut theirs);
            assert_eq!(bits(&ours.v), bits(&theirs.v), "n = {n}, kind {kind}");
            scaled += usize::from(ours.v != a.as_slice());
        }
    }
    assert!(scaled > 60, "{scaled} matrices scaled");
}

/// A decision taken from kept sums is the one of every pair of sums within their bounds:
/// sums at and next to the decision's thresholds (ratios 1/2 and 2 of the power's choice,
/// the 0.95 rule's for f = 2 and 1/2) are left to a fresh sum, and far from them settled.
#[test]
fn a_settled_decision_holds_within_the_bounds() {
    let n = 100;
    let (mut settled_count, mut fresh_count) = (0, 0);
    for ratio in [0.5, 2.0, 0.125, 8.0, 0.9 / 2.1, 0.525 / 0.225, 1.0, 0.3, 5.0, 1e-3, 1e3] {
        for r in [1.0, 3.7e-5, 6.1e8] {
            for k in -8..=8 {
                let c = ratio * r * (1.0 + k as f64 * 1e-15);
                let (ce, re) = (1e-14 * c, 3e-15 * r);
                let Some(d) = settled((c, ce), (r, re), n) else {
                    fresh_count += 1;
                    continue;
                };
                settled_count += 1;
                let (dc, dr) = (ce + 2.0 * f64::EPSILON * n as f64 * c, re + 2.0 * f64::EPSILON * n as f64 * r);
                for (x, y) in [(c - dc, r + dr), (c + dc, r - dr), (c - dc, r - dr), (c + dc, r + dr), (c, r)] {
                    assert_eq!(balance_step(x, y), d, "ratio {ratio}, c {c}, r {r}");
                }
            }
        }
    }
    assert!(settled_count > 150 && fresh_count > 20, "{settled_count} settled, {fresh_count} fresh");
}
