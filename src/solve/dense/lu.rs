//! [`Lu`]: nalgebra's LU with partial pivoting, the same pivots and the same operations in the
//! same order (so the same bits), on column slices, with a solve for columns of the identity
//! that skips the leading zeros of the forward substitution; and [`lu_solve_in_place`], the
//! bordered corrector's solve without an allocation.

use nalgebra::DMatrix;

mod in_place;

/// `P A = L U` by partial pivoting, operation for operation that of `nalgebra::LU::new` (the
/// first largest `|a_ri|` as pivot, a column without one left as it is, the column of `L`
/// multiplied by `1 / u_ii`, each later column updated by `a_rk += (-u_ik) l_r`), and its solves
/// those of `LU::solve`: the results are nalgebra's to the bit, without its generic views.
#[derive(Clone, Debug, Default)]
pub struct Lu {
    n: usize,
    /// `L` below the diagonal (unit diagonal implied), `U` on and above, column-major.
    lu: Vec<f64>,
    /// The row swaps `(i, pivot)`, in order.
    swaps: Vec<(usize, usize)>,
}

impl Lu {
    /// Factorises the square matrix `a`.
    pub fn new(a: DMatrix<f64>) -> Self {
        let n = a.nrows();
        assert_eq!(n, a.ncols(), "LU of a non-square matrix");
        let mut lu: Vec<f64> = a.data.into();
        let mut swaps = Vec::new();
        factorise_lu(&mut lu, n, |i, piv| swaps.push((i, piv)));
        Lu { n, lu, swaps }
    }

    /// `A^-1 B`; `None` where `U` has a zero on its diagonal.
    pub fn solve(&self, b: &DMatrix<f64>) -> Option<DMatrix<f64>> {
        assert_eq!(b.nrows(), self.n, "LU solve: mismatched rows");
        let mut x = b.clone();
        self.solve_in_place(x.as_mut_slice()).then_some(x)
    }

    /// How many of the first columns of `L` are finite: through those the forward substitution
    /// may skip a column's leading zeros (`0 * inf` is NaN, not zero).
    fn finite_columns(&self) -> usize {
        let n = self.n;
        (0..n).position(|i| self.lu[i * n + i + 1..(i + 1) * n].iter().any(|l| !l.is_finite())).unwrap_or(n)
    }

    /// `A^-1 [e_r1, e_r2, ..]`, the columns of the inverse at `rows`; `None` where `U` has a zero
    /// on its diagonal. The same bits as [`Lu::solve`] of those columns of the identity.
    pub fn solve_unit_columns(&self, rows: &[usize]) -> Option<DMatrix<f64>> {
        let n = self.n;
        let finite_columns = self.finite_columns();
        let mut x = DMatrix::zeros(n, rows.len());
        for (col, &r) in x.as_mut_slice().chunks_exact_mut(n.max(1)).zip(rows) {
            // Where the swaps take row r.
            let at = self.swaps.iter().fold(r, |at, &(i, p)| match at {
                _ if at == i => p,
                _ if at == p => i,
                _ => at,
            });
            col[at] = 1.0;
            // Above `at` the column is +0 and stays so (each step adds a signed zero to +0).
            self.forward(col, at.min(finite_columns));
        }
        self.backward(x.as_mut_slice()).then_some(x)
    }

    /// `L^-1 b` in place from row `from` on (nalgebra's column-oriented substitution).
    fn forward(&self, b: &mut [f64], from: usize) {
        forward_lu(&self.lu, self.n, b, from);
    }

    /// `U^-1 b` in place for every column of `b` (nalgebra's column-oriented substitution);
    /// `false` at a zero on the diagonal.
    fn backward(&self, b: &mut [f64]) -> bool {
        b.chunks_exact_mut(self.n.max(1)).all(|col| backward_lu(&self.lu, self.n, col))
    }
}

/// [`Lu::new`]'s factorisation of the column-major `n x n` matrix `lu`, in place; `on_swap(i,
/// pivot)` is told each row swap as it is made.
#[inline(always)]
fn factorise_lu(lu: &mut [f64], n: usize, mut on_swap: impl FnMut(usize, usize)) {
    for i in 0..n {
        let col = &lu[i * n..(i + 1) * n];
        let (mut piv, mut largest) = (i, col[i].abs());
        for (r, v) in col.iter().enumerate().skip(i + 1) {
            if v.abs() > largest {
                (piv, largest) = (r, v.abs());
            }
        }
        let diag = col[piv];
        if diag == 0.0 {
            continue;
        }
        if piv != i {
            on_swap(i, piv);
            for c in lu.chunks_exact_mut(n) {
                c.swap(i, piv);
            }
        }
        let inv_diag = 1.0 / diag;
        let (left, right) = lu.split_at_mut((i + 1) * n);
        let coeffs = &mut left[i * n + i + 1..];
        coeffs.iter_mut().for_each(|l| *l *= inv_diag);
        for col in right.chunks_exact_mut(n) {
            let u = col[i];
            col[i + 1..].iter_mut().zip(coeffs.iter()).for_each(|(y, l)| *y += -u * l);
        }
    }
}

/// `L^-1 b` in place from row `from` on, `L` the unit lower factor in `lu`.
#[inline(always)]
fn forward_lu(lu: &[f64], n: usize, b: &mut [f64], from: usize) {
    for i in from..n.saturating_sub(1) {
        let coeff = b[i];
        let l = &lu[i * n + i + 1..(i + 1) * n];
        b[i + 1..].iter_mut().zip(l).for_each(|(y, l)| *y += -coeff * l);
    }
}

/// `U^-1 b` in place for one column `b`, `U` the upper factor in `lu`; `false` at a zero on
/// the diagonal.
#[inline(always)]
fn backward_lu(lu: &[f64], n: usize, b: &mut [f64]) -> bool {
    for i in (0..n).rev() {
        let u = &lu[i * n..i * n + i + 1];
        if u[i] == 0.0 {
            return false;
        }
        let coeff = b[i] / u[i];
        b[i] = coeff;
        b[..i].iter_mut().zip(&u[..i]).for_each(|(y, u)| *y += -coeff * u);
    }
    true
}

/// `A x = b` in place for the column-major `n x n` matrix `a` (scratch: left as it is or
/// overwritten by its factors, the caller reads neither) and one right-hand side `b`
/// (overwritten by `x`): [`Lu::new`] and [`Lu::solve`] (so `nalgebra`'s
/// `a.lu().solve(&b)`, to the bit) without a single allocation, for a caller that solves in a
/// loop. `false` at a zero on `U`'s diagonal (where nalgebra gives `None`).
pub fn lu_solve_in_place(a: &mut [f64], n: usize, b: &mut [f64]) -> bool {
    // The corrector's bordered systems have 3 to 9 unknowns: nalgebra's LU of a fixed-size
    // matrix on the stack for those (the one generic algorithm, so the same operations in the
    // same order; unrolled, it costs about 1.9 K instructions at 5 unknowns, the loops below
    // 2.4 K).
    macro_rules! on_the_stack {
        ($($n:literal),*) => {
            match n {
                $($n => {
                    let m = nalgebra::SMatrix::<f64, $n, $n>::from_column_slice(&a[..$n * $n]);
                    match m.lu().solve(&nalgebra::SVector::<f64, $n>::from_column_slice(&b[..$n])) {
                        Some(x) => {
                            b[..$n].copy_from_slice(x.as_slice());
                            true
                        }
                        None => false,
                    }
                })*
                _ => lu_solve_n(a, n, b),
            }
        };
    }
    on_the_stack!(3, 4, 5, 6, 7, 8, 9)
}

#[inline(always)]
fn lu_solve_n(a: &mut [f64], n: usize, b: &mut [f64]) -> bool {
    // The swaps go to `b` as they are made: `solve` applies the same ones in the same order
    // before its substitutions, and nothing else touches `b` meanwhile.
    factorise_lu(a, n, |i, piv| b.swap(i, piv));
    forward_lu(a, n, b, 0);
    backward_lu(a, n, b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    /// Bits of every entry, every NaN as one (their payloads are not part of the result).
    fn bits(m: &DMatrix<f64>) -> Vec<u64> {
        m.iter().map(|v| if v.is_nan() { f64::NAN.to_bits() } else { v.to_bits() }).collect()
    }

    #[test]
    fn lu_solves_are_nalgebras_to_the_bit() {
        // Matrices of every size up to 40 with entries of mixed magnitude, exact zeros (as
        // the companion pencils have, whole zero columns below the diagonal included),
        // repeated magnitudes (ties between pivot candidates) and an infinite entry.
        let mut lcg = crate::solve::test_random::Lcg::new(0x9e37_79b9_7f4a_7c15_u64);
        let mut next = move || lcg.signed();
        for n in 1..=40 {
            for trial in 0..5 {
                let mut a = DMatrix::from_fn(n, n, |_, _| match (next() * 4.0) as i32 {
                    0 => 0.0,
                    1 if trial == 3 => 0.5,
                    _ => next() * 10f64.powi((3.0 * next()) as i32),
                });
                // An infinite entry: no leading zeros may be skipped past the column of `L` it
                // makes infinite.
                if trial == 4 {
                    a[(n - 1, n / 2)] = f64::INFINITY;
                }
                let rows: Vec<usize> = (0..n).filter(|_| next() > -0.3).collect();
                // Right-hand sides with exact zeros of both signs (a -0 must not be skipped).
                let b = DMatrix::from_fn(n, 4, |_, j| match (next() * 3.0) as i32 {
                    _ if j == 1 && next() < 0.6 => 0.0,
                    0 if j > 0 => 0.0,
                    1 if j == 3 => -0.0,
                    _ => next(),
                });
                let ours = Lu::new(a.clone());
                let theirs = a.clone().lu();
                let (x, y) = (ours.solve(&b), theirs.solve(&b));
                assert_eq!(x.as_ref().map(bits), y.as_ref().map(bits), "n = {n}, trial {trial}: solve");
                let unit = DMatrix::from_fn(n, rows.len(), |i, k| if i == rows[k] { 1.0 } else { 0.0 });
                let (x, y) = (ours.solve_unit_columns(&rows), theirs.solve(&unit));
                assert_eq!(x.as_ref().map(bits), y.as_ref().map(bits), "n = {n}, trial {trial}: unit columns");
            }
        }
        // A -0 below a leading +0: nalgebra's first step turns it into +0 (-0 + (-0 * -0.5)),
        // which a solve skipping the leading zero would not.
        let a = DMatrix::from_row_slice(3, 3, &[2.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
        let b = DMatrix::from_column_slice(3, 1, &[0.0, -0.0, 5.0]);
        let (x, y) = (Lu::new(a.clone()).solve(&b).unwrap(), a.lu().solve(&b).unwrap());
        assert_eq!(bits(&x), bits(&y), "signed zeros: {x} vs {y}");
        assert_eq!(x[1].to_bits(), 0, "nalgebra's +0");
        // Singular: a zero column gives no solve, as nalgebra's.
        let mut a = DMatrix::from_fn(5, 5, |i, j| (i * 5 + j) as f64 + 1.0);
        a.column_mut(2).fill(0.0);
        assert!(Lu::new(a.clone()).solve(&DMatrix::identity(5, 5)).is_none());
        assert!(a.clone().lu().solve(&DMatrix::identity(5, 5)).is_none());
        assert!(Lu::new(a).solve_unit_columns(&[0, 3]).is_none());
    }

    /// Matrices with exact zeros of both signs, ties in `|a_ri|`, whole zero columns and
    /// singular ones: the in-place solve gives nalgebra's `LU::solve` to the bit (and `None`
    /// where it does), so the bordered corrector's numbers are those it always had.
    #[test]
    fn the_in_place_lu_solve_is_nalgebras_to_the_bit() {
        let mut lcg = crate::solve::test_random::Lcg::new(0x9e37_79b9_7f4a_7c15u64);
        let mut next = move || lcg.bits();
        let (mut solved, mut singular) = (0, 0);
        for trial in 0..4000 {
            let n = 1 + trial % 9;
            let mut a = DMatrix::from_fn(n, n, |_, _| match next() % 8 {
                0 => 0.0,
                1 => -0.0,
                2 => 1.0,
                3 => -1.0,
                _ => (next() as f64 / (1u64 << 53) as f64) * 2.0 - 1.0,
            });
            if trial % 13 == 0 {
                let c = (next() as usize) % n;
                a.column_mut(c).fill(0.0);
            }
            let b = DVector::from_fn(n, |_, _| if next() % 5 == 0 { -0.0 } else { next() as f64 / 1e15 - 4.0 });
            let mut lu = a.as_slice().to_vec();
            let mut x = b.as_slice().to_vec();
            let ok = lu_solve_in_place(&mut lu, n, &mut x);
            match a.clone().lu().solve(&b) {
                Some(want) => {
                    assert!(ok, "trial {trial}: nalgebra solves {a}");
                    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&x), bits(want.as_slice()), "trial {trial}: {a} {b}");
                    solved += 1;
                }
                None => {
                    assert!(!ok, "trial {trial}: nalgebra finds {a} singular");
                    singular += 1;
                }
            }
        }
        assert!(solved > 2000 && singular > 200, "{solved} solved, {singular} singular");
    }
}
