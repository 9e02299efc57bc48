//! Small frozen systems (up to [`STACK_DIM`] unknowns) solved on the stack: the matrix
//! `sum_k s^k A_k` summed from the coefficients' values, then Gaussian elimination with
//! partial pivoting, its loops unrolled for the system's size. [`Dense`] sums every entry
//! (no test per entry), [`solve_stack`] only the nonzero ones: the same bits (see
//! [`Dense::solve`]).

use nalgebra::Complex;
use std::cmp::Ordering;

/// Systems up to this size are solved on the stack (a body with pitch, a second body and two
/// mounts make 5 unknowns).
pub const STACK_DIM: usize = 8;

/// A small system's coefficient values fit this many numbers (orders x unknowns^2), up to
/// [`STACK_ORDERS`] matrices.
pub const STACK_VALUES: usize = 128;
pub const STACK_ORDERS: usize = 8;

type C = Complex<f64>;

/// A small system's coefficient values at one amplitude, `A_k`'s entry `i * n + j` at
/// `k * n * n + i * n + j` in `values` (written by the owner, then [`checked`](Self::checked)),
/// with its right-hand side: solved at any frequency by summing every entry, as
/// [`solve_small`] sums the nonzero ones (see [`Dense::solve`] for why the same bits).
#[derive(Clone, Debug)]
pub struct Dense {
    pub values: [f64; STACK_VALUES],
    n: usize,
    orders: usize,
    rhs: [C; STACK_DIM],
    /// Whether every value is finite (else the sums are left to [`solve_small`]).
    finite: bool,
}

impl Dense {
    /// Zero values for `n` unknowns and `orders` matrices (`None` where they do not fit), with
    /// the right-hand side `rhs` (its first `n` entries).
    pub fn new(n: usize, orders: usize, rhs: &[C]) -> Option<Dense> {
        if n == 0 || n > STACK_DIM || orders > STACK_ORDERS || orders * n * n > STACK_VALUES {
            return None;
        }
        let mut out = [C::new(0.0, 0.0); STACK_DIM];
        out[..n].copy_from_slice(&rhs[..n]);
        Some(Dense { values: [0.0; STACK_VALUES], n, orders, rhs: out, finite: true })
    }

    /// [`new`](Self::new) holding the values `a[k][i * n + j]`.
    pub fn of<A: AsRef<[f64]>>(n: usize, a: &[A], rhs: &[C]) -> Option<Dense> {
        let mut dense = Dense::new(n, a.len(), rhs)?;
        for (chunk, ak) in dense.values.chunks_exact_mut(n * n).zip(a) {
            chunk.copy_from_slice(&ak.as_ref()[..n * n]);
        }
        dense.checked();
        Some(dense)
    }

    /// To be called once `values` are written: notes whether they are all finite.
    pub fn checked(&mut self) {
        let len = self.orders * self.n * self.n;
        self.finite = self.values[..len].iter().all(|v| v.is_finite());
    }

    /// [`checked`](Self::checked) where the owner knows the answer (it wrote only some values
    /// and checked those).
    pub fn set_finite(&mut self, finite: bool) {
        self.finite = finite;
    }

    /// The response of the unknowns at `w` (written into `z`), as [`solve_small`] gives it from
    /// these values: `Some(false)` where the matrix is singular, `None` where summing every
    /// entry could give other numbers (a value not finite, or `w` so large that a power of `s`
    /// is not, or is neither real nor imaginary).
    ///
    /// Why the same bits: [`solve_small`] sums into each entry, from +0, the products of the
    /// nonzero values with the nonzero part of each `s^k`; here every value's product is
    /// added. The products it skips are finite times a signed zero: a signed zero, and adding
    /// one to +0 gives +0 and to a nonzero sum leaves it as it is (a sum from +0 is never -0).
    pub fn solve(&self, w: f64, z: &mut [C]) -> Option<bool> {
        if !self.finite {
            return None;
        }
        match self.n {
            1 => self.solve_n::<1, 2>(w, z),
            2 => self.solve_n::<2, 3>(w, z),
            3 => self.solve_n::<3, 4>(w, z),
            4 => self.solve_n::<4, 5>(w, z),
            5 => self.solve_n::<5, 6>(w, z),
            6 => self.solve_n::<6, 7>(w, z),
            7 => self.solve_n::<7, 8>(w, z),
            _ => self.solve_n::<STACK_DIM, { STACK_DIM + 1 }>(w, z),
        }
    }

    fn solve_n<const N: usize, const M: usize>(&self, w: f64, z: &mut [C]) -> Option<bool> {
        let powers = powers_of(w, self.orders)?;
        let (re, im) = assembled::<N>(&self.values, &powers, self.orders);
        let mut m = [[C::new(0.0, 0.0); M]; N];
        for i in 0..N {
            for j in 0..N {
                m[i][j] = C::new(re[i][j], im[i][j]);
            }
            m[i][N] = self.rhs[i];
        }
        Some(eliminate_and_solve::<N, M>(m, z))
    }
}

/// The nonzero part of each `s^k`, `s = i w`, `k < orders`, as [`solve_small`] forms the
/// powers (one product after another): `None` unless each is finite, and real for even `k`,
/// imaginary for odd `k` (the other part a signed zero).
pub(super) fn powers_of(w: f64, orders: usize) -> Option<[f64; STACK_ORDERS]> {
    let s = C::new(0.0, w);
    let mut powers = [0.0f64; STACK_ORDERS];
    let mut sk = C::new(1.0, 0.0);
    for (k, p) in powers.iter_mut().enumerate().take(orders) {
        let (part, other) = if k % 2 == 0 { (sk.re, sk.im) } else { (sk.im, sk.re) };
        if other != 0.0 || !part.is_finite() {
            return None;
        }
        *p = part;
        sk *= s;
    }
    Some(powers)
}

/// The real and imaginary parts of `sum_k s^k A_k` from the coefficient values (order `k`'s
/// `N * N` values row by row, as [`Dense`] holds them) and the nonzero parts of the `s^k`
/// ([`powers_of`]): the even powers into the real parts, the odd ones into the imaginary parts,
/// each entry summed from +0 by increasing `k`, each matrix as one run of `N * N` values (a
/// loop the compiler vectorises).
pub(super) fn assembled<const N: usize>(
    values: &[f64],
    powers: &[f64; STACK_ORDERS],
    orders: usize,
) -> ([[f64; N]; N], [[f64; N]; N]) {
    let (mut re, mut im) = ([[0.0f64; N]; N], [[0.0f64; N]; N]);
    let nn = N * N;
    for (part, first) in [(&mut re, 0), (&mut im, 1)] {
        let part = part.as_flattened_mut();
        for k in (first..orders).step_by(2) {
            let scale = powers[k];
            for (v, &x) in part.iter_mut().zip(&values[k * nn..(k + 1) * nn]) {
                *v += scale * x;
            }
        }
    }
    (re, im)
}

/// The response `z` (its first `n <= STACK_DIM` entries) of the system `sum_k s^k A_k` with
/// the coefficient values `a[k][i * n + j]` and right-hand side `rhs`; `false` where the
/// matrix is singular.
pub fn solve_stack<A: AsRef<[f64]>>(n: usize, a: &[A], rhs: impl Fn(usize) -> C, s: C, z: &mut [C]) -> bool {
    match n {
        1 => solve_small::<1, 2, A>(a, rhs, s, z),
        2 => solve_small::<2, 3, A>(a, rhs, s, z),
        3 => solve_small::<3, 4, A>(a, rhs, s, z),
        4 => solve_small::<4, 5, A>(a, rhs, s, z),
        5 => solve_small::<5, 6, A>(a, rhs, s, z),
        6 => solve_small::<6, 7, A>(a, rhs, s, z),
        7 => solve_small::<7, 8, A>(a, rhs, s, z),
        _ => solve_small::<STACK_DIM, { STACK_DIM + 1 }, A>(a, rhs, s, z),
    }
}

/// [`solve_stack`] for `N` unknowns (`M = N + 1`: the matrix with its right-hand side).
fn solve_small<const N: usize, const M: usize, A: AsRef<[f64]>>(
    a: &[A],
    rhs: impl Fn(usize) -> C,
    s: C,
    z: &mut [C],
) -> bool {
    let n = N;
    // Real and imaginary parts apart: each `s^k` is real or imaginary (its other part a
    // signed zero), and a sum that starts at +0 is left bit for bit as it is by adding a
    // zero, so only the nonzero part's products are summed (the same numbers as summing the
    // complex products, with a quarter of the multiplications).
    let (mut re, mut im) = ([[0.0f64; N]; N], [[0.0f64; N]; N]);
    let mut sk = C::new(1.0, 0.0);
    for ak in a {
        let ak = &ak.as_ref()[..n * n];
        if sk.re != 0.0 {
            add_scaled(&mut re, ak, sk.re);
        }
        if sk.im != 0.0 {
            add_scaled(&mut im, ak, sk.im);
        }
        sk *= s;
    }
    let mut m = [[C::new(0.0, 0.0); M]; N];
    for i in 0..n {
        for j in 0..n {
            m[i][j] = C::new(re[i][j], im[i][j]);
        }
        m[i][n] = rhs(i);
    }
    eliminate_and_solve::<N, M>(m, z)
}

/// `part[i][j] += scale * a[i * N + j]` over the nonzero entries of `a` (an entry that is zero
/// adds nothing to the complex sum either: the zero products are skipped there too).
fn add_scaled<const N: usize>(part: &mut [[f64; N]; N], a: &[f64], scale: f64) {
    for (row, a_row) in part.iter_mut().zip(a.chunks_exact(N)) {
        for (v, &x) in row.iter_mut().zip(a_row) {
            if x != 0.0 {
                *v += scale * x;
            }
        }
    }
}

/// Gaussian elimination with partial pivoting of the matrix `m` (its last column the
/// right-hand side), then back substitution into `z`; `false` where a pivot column is zero
/// or the response is not finite. Each column's step and each row's substitution is its own
/// instance with the column or row a constant, so that every loop has constant bounds and
/// unrolls (a loop over the columns leaves the triangular loops inside it rolled up, their
/// index arithmetic costing as much as the arithmetic itself at these sizes).
#[inline(always)]
fn eliminate_and_solve<const N: usize, const M: usize>(mut m: [[C; M]; N], z: &mut [C]) -> bool {
    const { assert!(N <= STACK_DIM) };
    let m = &mut m;
    let eliminated = eliminate_column::<N, M, 0>(m)
        && eliminate_column::<N, M, 1>(m)
        && eliminate_column::<N, M, 2>(m)
        && eliminate_column::<N, M, 3>(m)
        && eliminate_column::<N, M, 4>(m)
        && eliminate_column::<N, M, 5>(m)
        && eliminate_column::<N, M, 6>(m)
        && eliminate_column::<N, M, 7>(m);
    if !eliminated {
        return false;
    }
    // Back substitution from the last row up.
    let mut x = [C::new(0.0, 0.0); N];
    substitute_row::<N, M, 7>(m, &mut x);
    substitute_row::<N, M, 6>(m, &mut x);
    substitute_row::<N, M, 5>(m, &mut x);
    substitute_row::<N, M, 4>(m, &mut x);
    substitute_row::<N, M, 3>(m, &mut x);
    substitute_row::<N, M, 2>(m, &mut x);
    substitute_row::<N, M, 1>(m, &mut x);
    substitute_row::<N, M, 0>(m, &mut x);
    z[..N].copy_from_slice(&x);
    x.iter().all(|v| v.re.is_finite() && v.im.is_finite())
}

/// Column `COL`'s step: the row with the largest `|m[r][COL]|^2` from `COL` down (the last of
/// equals, as `max_by` takes it) swapped up, and the rows below it reduced; `false` where the
/// column is zero from `COL` down (nothing, `true`, for a column beyond the system).
#[inline(always)]
fn eliminate_column<const N: usize, const M: usize, const COL: usize>(m: &mut [[C; M]; N]) -> bool {
    if COL >= N {
        return true;
    }
    let c = COL;
    let mut p = c;
    for r in c + 1..N {
        if m[p][c].norm_sqr().total_cmp(&m[r][c].norm_sqr()) != Ordering::Greater {
            p = r;
        }
    }
    if m[p][c].norm_sqr() == 0.0 {
        return false;
    }
    m.swap(c, p);
    let inv = m[c][c].inv();
    for r in c + 1..N {
        let f = m[r][c] * inv;
        if f != C::new(0.0, 0.0) {
            // Column c below the pivot is never read again: only the columns right of it.
            let (top, bottom) = m.split_at_mut(r);
            let (pivot_row, row) = (&top[c], &mut bottom[0]);
            for k in c + 1..M {
                row[k] -= f * pivot_row[k];
            }
        }
    }
    true
}

/// Row `ROW`'s back substitution (nothing for a row beyond the system).
#[inline(always)]
fn substitute_row<const N: usize, const M: usize, const ROW: usize>(m: &[[C; M]; N], x: &mut [C; N]) {
    if ROW >= N {
        return;
    }
    let r = ROW;
    let mut acc = m[r][N];
    for k in r + 1..N {
        acc -= m[r][k] * x[k];
    }
    x[r] = acc / m[r][r];
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solve::test_random::Lcg;

    /// Random sparse matrices (zeros of both signs) of every size and up to five orders: the
    /// dense sums give the skipping sums' bits (signed zeros included) at zero, tiny,
    /// ordinary and huge `w`, and decline only where `s^k` overflows.
    #[test]
    fn dense_sums_give_the_skipping_sums_bits() {
        let mut rng = Lcg::new(7);
        for case in 0..400 {
            let n = 1 + case % STACK_DIM;
            let orders = 1 + (case / STACK_DIM) % 5;
            let a: Vec<Vec<f64>> = (0..orders)
                .map(|_| {
                    (0..n * n)
                        .map(|_| {
                            let u = rng.unit();
                            if u < 0.4 {
                                0.0
                            } else if u < 0.45 {
                                -0.0
                            } else {
                                (rng.unit() - 0.5) * 10f64.powi((rng.unit() * 12.0) as i32 - 6)
                            }
                        })
                        .collect()
                })
                .collect();
            let rhs: Vec<C> = (0..n).map(|i| C::new(if i == case % n { 1.0 } else { 0.0 }, 0.0)).collect();
            let Some(dense) = Dense::of(n, &a, &rhs) else {
                assert!(orders * n * n > STACK_VALUES, "{n} unknowns, {orders} orders fit");
                continue;
            };
            for w in [0.0, 1e-200, 3.7, 314.0, 1e90, 1e200] {
                let (mut z0, mut z1) = ([C::new(0.0, 0.0); STACK_DIM], [C::new(9.0, 9.0); STACK_DIM]);
                let full = solve_stack(n, &a, |i| rhs[i], C::new(0.0, w), &mut z0[..n]);
                match dense.solve(w, &mut z1[..n]) {
                    Some(ok) => {
                        assert_eq!(ok, full, "case {case}, w = {w}");
                        if ok {
                            for (u, v) in z0[..n].iter().zip(&z1[..n]) {
                                assert_eq!((u.re.to_bits(), u.im.to_bits()), (v.re.to_bits(), v.im.to_bits()));
                            }
                        }
                    }
                    None => assert!(w >= 1e90, "declined at w = {w}, {orders} orders"),
                }
            }
        }
    }

    /// The elimination as one loop over the columns (the form it had before it was unrolled).
    fn looped<const N: usize, const M: usize>(mut m: [[C; M]; N], z: &mut [C]) -> bool {
        let n = N;
        for c in 0..n {
            let p = (c..n).max_by(|&x, &y| m[x][c].norm_sqr().total_cmp(&m[y][c].norm_sqr())).unwrap();
            if m[p][c].norm_sqr() == 0.0 {
                return false;
            }
            m.swap(c, p);
            let inv = m[c][c].inv();
            for r in c + 1..n {
                let f = m[r][c] * inv;
                if f != C::new(0.0, 0.0) {
                    let (top, bottom) = m.split_at_mut(r);
                    let (pivot_row, row) = (&top[c], &mut bottom[0]);
                    for k in c + 1..=n {
                        row[k] -= f * pivot_row[k];
                    }
                }
            }
        }
        let z = &mut z[..n];
        for r in (0..n).rev() {
            let mut acc = m[r][n];
            for k in r + 1..n {
                acc -= m[r][k] * z[k];
            }
            z[r] = acc / m[r][r];
        }
        z.iter().all(|v| v.re.is_finite() && v.im.is_finite())
    }

    /// Matrices with zeros, repeated entries (pivots of equal size: the last wins) and
    /// singular columns: the unrolled elimination gives the loop's bits and verdicts.
    fn unrolled_as_looped<const N: usize, const M: usize>(rng: &mut Lcg) {
        let pool = [C::new(1.0, 0.0), C::new(0.0, -1.0), C::new(2.5, 1e-3), C::new(0.0, 0.0)];
        for case in 0..300 {
            let mut m = [[C::new(0.0, 0.0); M]; N];
            for row in m.iter_mut() {
                for v in row.iter_mut() {
                    let u = rng.unit();
                    *v = if case % 3 == 0 && u < 0.7 {
                        pool[(rng.unit() * 4.0) as usize]
                    } else if u < 0.3 {
                        C::new(0.0, 0.0)
                    } else {
                        C::new(rng.signed(), rng.signed()) * 10f64.powi((rng.unit() * 8.0) as i32 - 4)
                    };
                }
            }
            let (mut z0, mut z1) = ([C::new(7.0, 7.0); N], [C::new(7.0, 7.0); N]);
            let (a, b) = (looped::<N, M>(m, &mut z0), eliminate_and_solve::<N, M>(m, &mut z1));
            assert_eq!(a, b, "case {case} of {N}");
            if a {
                for (u, v) in z0.iter().zip(&z1) {
                    assert_eq!((u.re.to_bits(), u.im.to_bits()), (v.re.to_bits(), v.im.to_bits()), "case {case}");
                }
            }
        }
    }

    #[test]
    fn unrolled_elimination_gives_the_loops_bits() {
        let mut rng = Lcg::new(11);
        unrolled_as_looped::<1, 2>(&mut rng);
        unrolled_as_looped::<2, 3>(&mut rng);
        unrolled_as_looped::<3, 4>(&mut rng);
        unrolled_as_looped::<4, 5>(&mut rng);
        unrolled_as_looped::<5, 6>(&mut rng);
        unrolled_as_looped::<8, 9>(&mut rng);
    }
}
