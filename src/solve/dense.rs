//! One Householder QR of the transposed augmented Jacobian `J^T` ((m+1) x m), kept in a buffer
//! that is reused from point to point: it gives the tangent (the last column of `Q`, Eq. 24)
//! and the Moore-Penrose step `J^+ rho = Q_1 R^-T rho` (Eq. 25) from one factorisation,
//! without forming `Q` or `J J^T`.
//!
//! Also (in `lu`) [`Lu`]: nalgebra's LU with partial pivoting, the same pivots and the same
//! operations in the same order (so the same bits), on column slices, with a solve for columns
//! of the identity that skips the leading zeros of the forward substitution (the
//! shift-and-invert of the stability pencils and of the modes solves for many such columns).

use nalgebra::{DMatrix, DVector};

mod banded;
pub use banded::banded_order;
mod lu;
pub use lu::{lu_solve_in_place, Lu};

/// `$call` with the const `$r` equal to `$rows`, for the sizes of the small systems' harmonic
/// unknowns (`2n + 1` rows, `n < 12`): `true` where it ran, `false` for any other size.
macro_rules! fixed_rows {
    ($rows:expr, $r:ident => $call:expr) => {
        match $rows {
            3 => fixed_rows!(@ $r 3 $call),
            5 => fixed_rows!(@ $r 5 $call),
            7 => fixed_rows!(@ $r 7 $call),
            9 => fixed_rows!(@ $r 9 $call),
            11 => fixed_rows!(@ $r 11 $call),
            13 => fixed_rows!(@ $r 13 $call),
            15 => fixed_rows!(@ $r 15 $call),
            17 => fixed_rows!(@ $r 17 $call),
            19 => fixed_rows!(@ $r 19 $call),
            21 => fixed_rows!(@ $r 21 $call),
            23 => fixed_rows!(@ $r 23 $call),
            _ => false,
        }
    };
    (@ $r:ident $n:literal $call:expr) => {{
        const $r: usize = $n;
        $call;
        true
    }};
}

/// `A = J^T = Q R` by Householder reflections `H_k = I - tau_k v_k v_k^T`, in place: `R`
/// above the diagonal of `a` (its diagonal apart, in `diag`), each `v_k` on and below it.
#[derive(Clone, Debug)]
pub struct TallQr {
    /// `(m+1) x m`: filled by the caller with `J^T`, then factorised in place.
    pub a: DMatrix<f64>,
    tau: Vec<f64>,
    diag: Vec<f64>,
    work: Vec<f64>,
    /// The lowest row above the bottom one where each reflector can be nonzero.
    reach: Vec<usize>,
    /// Where the caller knows it: a row, above the bottom one, below which each column of `a`
    /// is zero (not looked for then).
    lowest: Option<Vec<usize>>,
    /// Whether `work` holds `Q e_m` of the last factorisation.
    null_made: bool,
}

/// One reflection `x <- x - tau (v . x) v`, `v` nonzero only in rows `first..first + v.len()`
/// and in the bottom row `last` (`bottom`).
struct Reflector<'v> {
    v: &'v [f64],
    bottom: f64,
    tau: f64,
    first: usize,
    last: usize,
}

impl Reflector<'_> {
    fn apply(&self, x: &mut [f64]) {
        let (k, r) = (self.first, self.first + self.v.len());
        let mut s = 0.0;
        for (v, x) in self.v.iter().zip(&x[k..r]) {
            s += v * x;
        }
        let s = self.tau * (s + self.bottom * x[self.last]);
        for (x, v) in x[k..r].iter_mut().zip(self.v) {
            *x -= s * v;
        }
        x[self.last] -= s * self.bottom;
    }

    /// [`apply`](Self::apply) to four columns, their sums interleaved (the same bits).
    fn apply4(&self, [a, b, c, d]: [&mut [f64]; 4]) {
        let (k, r) = (self.first, self.first + self.v.len());
        let (mut sa, mut sb, mut sc, mut sd) = (0.0, 0.0, 0.0, 0.0);
        let (a2, b2, c2, d2) = (&a[k..r], &b[k..r], &c[k..r], &d[k..r]);
        for i in 0..self.v.len() {
            let v = self.v[i];
            sa += v * a2[i];
            sb += v * b2[i];
            sc += v * c2[i];
            sd += v * d2[i];
        }
        let l = self.last;
        let (sa, sb) = (self.tau * (sa + self.bottom * a[l]), self.tau * (sb + self.bottom * b[l]));
        let (sc, sd) = (self.tau * (sc + self.bottom * c[l]), self.tau * (sd + self.bottom * d[l]));
        let (a2, b2) = (&mut a[k..r], &mut b[k..r]);
        for i in 0..self.v.len() {
            a2[i] -= sa * self.v[i];
            b2[i] -= sb * self.v[i];
        }
        let (c2, d2) = (&mut c[k..r], &mut d[k..r]);
        for i in 0..self.v.len() {
            c2[i] -= sc * self.v[i];
            d2[i] -= sd * self.v[i];
        }
        a[l] -= sa * self.bottom;
        b[l] -= sb * self.bottom;
        c[l] -= sc * self.bottom;
        d[l] -= sd * self.bottom;
    }
}

impl TallQr {
    /// A buffer for the `m x (m+1)` Jacobians of `m` equations.
    pub fn new(m: usize) -> Self {
        TallQr {
            a: DMatrix::zeros(m + 1, m),
            tau: vec![0.0; m],
            diag: vec![0.0; m],
            work: vec![0.0; m + 1],
            reach: vec![0; m],
            lowest: None,
            null_made: false,
        }
    }

    /// The number of equations `m`.
    pub fn equations(&self) -> usize {
        self.a.ncols()
    }

    /// Tells [`factorise`](Self::factorise) that column `k` of every `a` it will be given is
    /// zero below row `lowest[k]` (the bottom row apart): an exact bound (a sparse Jacobian's
    /// structure), so that it need not look.
    pub fn set_lowest_rows(&mut self, lowest: Vec<usize>) {
        assert_eq!(lowest.len(), self.equations());
        self.lowest = Some(lowest);
    }

    /// Fills `a` with the transpose of `j` (`m x (m+1)`).
    pub fn set_transpose_of(&mut self, j: &DMatrix<f64>) {
        let m = j.nrows();
        if self.a.ncols() != m {
            *self = TallQr::new(m);
        }
        for r in 0..m {
            for c in 0..=m {
                self.a[(c, r)] = j[(r, c)];
            }
        }
    }

    /// Factorises `a` in place; `R`'s diagonal is kept apart, so `a` holds the reflectors.
    ///
    /// Exact zeros are skipped: column `k` of `a`, when its reflection is made, can be
    /// nonzero only in rows `k..=reach[k]` and the bottom row (the Jacobian's `w` column),
    /// `reach[k]` being the lowest nonzero row above the bottom one of columns `0..=k` as
    /// filled in (an exact bound: a reflection fills a column only within its own rows). The
    /// sums skip only exact zeros, in the same order, so a dense `a` gives the same numbers as
    /// the plain loops, and a banded one (a long chain, ordered by [`banded_order`]) costs
    /// `O(m^2 b)` instead of `O(m^3)`.
    pub fn factorise(&mut self) {
        let (rows, m) = self.a.shape();
        let last = rows - 1;
        self.null_made = false;
        if self.lowest.is_none() && fixed_rows!(rows, R => self.factorise_fixed::<R>()) {
            return;
        }
        let data = self.a.as_mut_slice();
        let mut bound = 0;
        for k in 0..m {
            let hi = match &self.lowest {
                Some(lowest) => lowest[k],
                None => data[k * rows..k * rows + last].iter().rposition(|&x| x != 0.0).unwrap_or(0),
            };
            bound = bound.max(hi).max(k);
            self.reach[k] = bound;
        }
        for k in 0..m {
            let r = self.reach[k];
            let (done, rest) = data.split_at_mut((k + 1) * rows);
            let col = &mut done[k * rows..];
            let Some(tau) = Self::reflector_of(col, k, r, (&mut self.tau[k], &mut self.diag[k])) else {
                continue;
            };
            let reflector = Reflector { v: &col[k..=r], bottom: col[last], tau, first: k, last };
            // Four columns at a time: their sums are independent chains that overlap, each
            // added in the same order as alone (the same bits).
            let mut quads = rest.chunks_exact_mut(4 * rows);
            for quad in &mut quads {
                let (a, bcd) = quad.split_at_mut(rows);
                let (b, cd) = bcd.split_at_mut(rows);
                let (c, d) = cd.split_at_mut(rows);
                reflector.apply4([a, b, c, d]);
            }
            for other in quads.into_remainder().chunks_exact_mut(rows) {
                reflector.apply(other);
            }
        }
    }

    /// Column `k`'s reflector, made in place from its rows `k..=r` and the bottom one (`col`
    /// holds the whole column): `v` over them with `v_k` in `col[k]`, `tau` and `R`'s diagonal
    /// entry `diag`; `None` (`tau = 0`) for a zero column.
    #[inline(always)]
    fn reflector_of(col: &mut [f64], k: usize, r: usize, (tau_k, diag_k): (&mut f64, &mut f64)) -> Option<f64> {
        let last = col.len() - 1;
        let x0 = col[k];
        let mut sq = 0.0;
        for x in &col[k..=r] {
            sq += x * x;
        }
        let norm = (sq + col[last] * col[last]).sqrt();
        if norm == 0.0 {
            (*tau_k, *diag_k) = (0.0, 0.0);
            return None;
        }
        // alpha = -sign(x0) |x|: v = x - alpha e_k cannot cancel. v is kept unscaled (no
        // division per entry): v . v = -2 alpha v0, so tau = 2 / (v . v) = -1 / (alpha v0).
        let alpha = if x0 >= 0.0 { -norm } else { norm };
        let v0 = x0 - alpha;
        col[k] = v0;
        let tau = -1.0 / (alpha * v0);
        (*tau_k, *diag_k) = (tau, alpha);
        Some(tau)
    }

    /// [`factorise`](Self::factorise) of a small `a` whose size `R` (rows) the compiler knows:
    /// every row of each column, the ones `reach` would skip being exact zeros (adding their
    /// products leaves every sum as it is), so the same numbers.
    fn factorise_fixed<const R: usize>(&mut self) {
        let data = &mut self.a.as_mut_slice()[..R * (R - 1)];
        let last = R - 1;
        for k in 0..R - 1 {
            self.reach[k] = last - 1;
            let (done, rest) = data.split_at_mut((k + 1) * R);
            let col = &mut done[k * R..];
            let Some(tau) = Self::reflector_of(col, k, last - 1, (&mut self.tau[k], &mut self.diag[k])) else {
                continue;
            };
            let col: &[f64] = col;
            // Four columns at a time, then two: one load of each `v_i` serves every sum, each
            // added in the same order as alone (the same bits), and the chains overlap.
            let mut quads = rest.chunks_exact_mut(4 * R);
            for quad in &mut quads {
                let (ab, cd) = quad.split_at_mut(2 * R);
                let ((a, b), (c, d)) = (ab.split_at_mut(R), cd.split_at_mut(R));
                reflect4_fixed::<R>(col, tau, k, [a, b, c, d]);
            }
            let mut pairs = quads.into_remainder().chunks_exact_mut(2 * R);
            for pair in &mut pairs {
                let (x, y) = pair.split_at_mut(R);
                reflect2_fixed::<R>(col, tau, k, (x, y));
            }
            for other in pairs.into_remainder().chunks_exact_mut(R) {
                reflect_fixed::<R>(col, tau, k, other);
            }
        }
    }

    /// `y <- H_k y` for `k = last, ..., 0`: `y <- Q y`.
    fn apply_q(&self, y: &mut [f64]) {
        let rows = self.a.nrows();
        if self.lowest.is_none() && fixed_rows!(rows, R => self.apply_q_fixed::<R>(y)) {
            return;
        }
        let data = self.a.as_slice();
        for k in (0..self.equations()).rev() {
            let tau = self.tau[k];
            if tau == 0.0 {
                continue;
            }
            // v_k from row k down, as stored: rows k..=reach[k] and the bottom one.
            let col = &data[k * rows..(k + 1) * rows];
            let reflector =
                Reflector { v: &col[k..=self.reach[k]], bottom: col[rows - 1], tau, first: k, last: rows - 1 };
            reflector.apply(y);
        }
    }

    /// [`apply_q`](Self::apply_q) after [`factorise_fixed`](Self::factorise_fixed).
    fn apply_q_fixed<const R: usize>(&self, y: &mut [f64]) {
        let data = &self.a.as_slice()[..R * (R - 1)];
        for k in (0..R - 1).rev() {
            if self.tau[k] != 0.0 {
                reflect_fixed::<R>(&data[k * R..(k + 1) * R], self.tau[k], k, y);
            }
        }
    }

    /// [`apply_q_fixed`](Self::apply_q_fixed) to two vectors together (each one's sums in
    /// the same order as alone: the same bits), so that their chains of dependent steps
    /// overlap.
    fn apply_q2_fixed<const R: usize>(&self, y: &mut [f64], z: &mut [f64]) {
        let data = &self.a.as_slice()[..R * (R - 1)];
        for k in (0..R - 1).rev() {
            if self.tau[k] != 0.0 {
                reflect2_fixed::<R>(&data[k * R..(k + 1) * R], self.tau[k], k, (y, z));
            }
        }
    }

    /// [`min_norm_solve_with_null`](Self::min_norm_solve_with_null) after
    /// [`factorise_fixed`](Self::factorise_fixed): the same substitution and reflections, on
    /// the stack.
    fn min_norm_solve_fixed<const R: usize>(
        &mut self,
        rho: &DVector<f64>,
        du: &mut DVector<f64>,
        below: f64,
    ) -> Option<()> {
        let m = R - 1;
        let data = &self.a.as_slice()[..R * m];
        let mut y = [0.0f64; R];
        for i in 0..m {
            let mut s = rho[i];
            for (r, yk) in data[i * R..i * R + i].iter().zip(&y[..i]) {
                s -= r * yk;
            }
            if self.diag[i] == 0.0 {
                return None;
            }
            // Times the pivot's reciprocal, which waits for nothing: the substitution's chain
            // of dependent steps then waits for a product, not a division.
            y[i] = s * (1.0 / self.diag[i]);
        }
        // |Q y| = |y| (to rounding), and the step's largest entry is at most its norm.
        if y.iter().fold(0.0, |s, v| s + v * v) < below * below {
            let mut null = [0.0; R];
            null[R - 1] = 1.0;
            self.apply_q2_fixed::<R>(&mut y, &mut null);
            self.work.copy_from_slice(&null);
            self.null_made = true;
        } else {
            self.apply_q_fixed::<R>(&mut y);
        }
        let finite = y.iter().all(|v| v.is_finite());
        du.as_mut_slice().copy_from_slice(&y);
        finite.then_some(())
    }

    /// The unit null vector of `J`: `Q e_m`, the last column of `Q`.
    pub fn null_vector(&mut self) -> DVector<f64> {
        let mut t = DVector::from_column_slice(self.null_direction());
        let norm = t.norm();
        t /= norm;
        t
    }

    /// `Q e_m` before it is normalised (a caller that places it in a longer vector normalises
    /// that), in a buffer of the factorisation's.
    pub fn null_direction(&mut self) -> &[f64] {
        if self.null_made {
            return &self.work;
        }
        let rows = self.a.nrows();
        let mut y = std::mem::take(&mut self.work);
        y.iter_mut().for_each(|v| *v = 0.0);
        y[rows - 1] = 1.0;
        self.apply_q(&mut y);
        self.work = y;
        self.null_made = true;
        &self.work
    }

    /// The minimum-norm solution of `J du = rho`: `du = Q_1 R^-T rho`; `None` where `R` is
    /// singular (a zero pivot) or the result is not finite.
    pub fn min_norm_solve(&mut self, rho: &DVector<f64>, du: &mut DVector<f64>) -> Option<()> {
        self.min_norm_solve_with_null(rho, du, 0.0)
    }

    /// [`min_norm_solve`](Self::min_norm_solve) that, where the step's norm is below `below`
    /// (a caller that then wants the tangent: its step was the last), makes the null
    /// direction on the way (a small system's: `Q` applied to both vectors at once, their
    /// chains overlapping), for [`null_direction`](Self::null_direction) to hand out: the same
    /// numbers as made apart.
    pub fn min_norm_solve_with_null(&mut self, rho: &DVector<f64>, du: &mut DVector<f64>, below: f64) -> Option<()> {
        let m = self.equations();
        let mut fixed = None;
        if self.lowest.is_none() && fixed_rows!(m + 1, R => fixed = self.min_norm_solve_fixed::<R>(rho, du, below)) {
            return fixed;
        }
        // `work` is this solve's buffer.
        self.null_made = false;
        let mut y = std::mem::take(&mut self.work);
        // R^T y = rho, forward: R[k][i] is a[(k, i)] above the diagonal, diag[i] on it.
        let rows = self.a.nrows();
        for i in 0..m {
            let mut s = rho[i];
            // Column i of a, rows 0..i: R's column above its diagonal.
            for (r, yk) in self.a.as_slice()[i * rows..i * rows + i].iter().zip(&y[..i]) {
                s -= r * yk;
            }
            if self.diag[i] == 0.0 {
                self.work = y;
                return None;
            }
            y[i] = s * (1.0 / self.diag[i]);
        }
        y[m] = 0.0;
        self.apply_q(&mut y);
        let finite = y.iter().all(|v| v.is_finite());
        du.as_mut_slice().copy_from_slice(&y);
        self.work = y;
        finite.then_some(())
    }
}

/// `x[i..i + 2] -= s (c0, c1)`, the loads before the stores (the compiler cannot tell a column
/// from `v`'s otherwise, and then makes no vector product and difference of the pair): each
/// entry's own operations, the same bits.
#[inline(always)]
fn minus_pair(x: &mut [f64], i: usize, s: f64, (c0, c1): (f64, f64)) {
    let (x0, x1) = (x[i], x[i + 1]);
    (x[i], x[i + 1]) = (x0 - s * c0, x1 - s * c1);
}

/// `x <- x - s v` over rows `k..R - 1` of each column of `xs` (`v = col`), two rows a time.
#[inline(always)]
fn minus_multiples<const R: usize>(col: &[f64], k: usize, xs: &mut [(&mut [f64], f64)]) {
    let last = R - 1;
    let mut i = k;
    while i + 1 < last {
        let c = (col[i], col[i + 1]);
        for (x, s) in xs.iter_mut() {
            minus_pair(x, i, *s, c);
        }
        i += 2;
    }
    if i < last {
        for (x, s) in xs.iter_mut() {
            x[i] -= *s * col[i];
        }
    }
    for (x, s) in xs.iter_mut() {
        x[last] -= *s * col[last];
    }
}

/// `x <- x - tau (v . x) v` with `v = col[k..]` (`R` rows): [`Reflector::apply`] over every
/// row from `k`, the same sums in the same order.
#[inline(always)]
fn reflect_fixed<const R: usize>(col: &[f64], tau: f64, k: usize, x: &mut [f64]) {
    let (col, x) = (&col[..R], &mut x[..R]);
    let last = R - 1;
    let mut s = 0.0;
    for i in k..last {
        s += col[i] * x[i];
    }
    let s = tau * (s + col[last] * x[last]);
    minus_multiples::<R>(col, k, &mut [(x, s)]);
}

/// [`reflect_fixed`] of two columns `x` and `y` together, each one's sums in the same order.
#[inline(always)]
fn reflect2_fixed<const R: usize>(col: &[f64], tau: f64, k: usize, (x, y): (&mut [f64], &mut [f64])) {
    let (col, x, y) = (&col[..R], &mut x[..R], &mut y[..R]);
    let last = R - 1;
    let (mut sx, mut sy) = (0.0, 0.0);
    for i in k..last {
        sx += col[i] * x[i];
        sy += col[i] * y[i];
    }
    let (sx, sy) = (tau * (sx + col[last] * x[last]), tau * (sy + col[last] * y[last]));
    minus_multiples::<R>(col, k, &mut [(x, sx), (y, sy)]);
}

/// [`reflect_fixed`] of four columns together, each one's sums in the same order.
#[inline(always)]
fn reflect4_fixed<const R: usize>(col: &[f64], tau: f64, k: usize, [a, b, c, d]: [&mut [f64]; 4]) {
    let (col, a, b, c, d) = (&col[..R], &mut a[..R], &mut b[..R], &mut c[..R], &mut d[..R]);
    let last = R - 1;
    let (mut sa, mut sb, mut sc, mut sd) = (0.0, 0.0, 0.0, 0.0);
    for i in k..last {
        let v = col[i];
        sa += v * a[i];
        sb += v * b[i];
        sc += v * c[i];
        sd += v * d[i];
    }
    let v = col[last];
    let (sa, sb) = (tau * (sa + v * a[last]), tau * (sb + v * b[last]));
    let (sc, sd) = (tau * (sc + v * c[last]), tau * (sd + v * d[last]));
    minus_multiples::<R>(col, k, &mut [(a, sa), (b, sb), (c, sc), (d, sd)]);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn jacobian(m: usize, seed: u64) -> DMatrix<f64> {
        let mut lcg = crate::solve::test_random::Lcg::new(seed);
        DMatrix::from_fn(m, m + 1, |_, _| lcg.signed())
    }

    /// The factorisation as it was before exact zeros were skipped: every row, two columns
    /// at a time (the reference the skipping one must reproduce to the bit).
    fn plain_factorise(a: &mut DMatrix<f64>) -> (Vec<f64>, Vec<f64>) {
        let (rows, m) = a.shape();
        let (mut tau, mut diag) = (vec![0.0; m], vec![0.0; m]);
        let data = a.as_mut_slice();
        for k in 0..m {
            let (done, rest) = data.split_at_mut((k + 1) * rows);
            let col = &mut done[k * rows + k..];
            let norm = col.iter().map(|x| x * x).sum::<f64>().sqrt();
            let x0 = col[0];
            if norm == 0.0 {
                continue;
            }
            let alpha = if x0 >= 0.0 { -norm } else { norm };
            let v0 = x0 - alpha;
            col[0] = v0;
            tau[k] = -1.0 / (alpha * v0);
            diag[k] = alpha;
            for other in rest.chunks_exact_mut(rows) {
                let other = &mut other[k..];
                let s = tau[k] * col.iter().zip(other.iter()).map(|(v, x)| v * x).sum::<f64>();
                other.iter_mut().zip(col.iter()).for_each(|(x, v)| *x -= s * v);
            }
        }
        (tau, diag)
    }

    fn plain_apply_q(a: &DMatrix<f64>, tau: &[f64], y: &mut [f64]) {
        let rows = a.nrows();
        for k in (0..a.ncols()).rev() {
            let v = &a.as_slice()[k * rows + k..(k + 1) * rows];
            let y = &mut y[k..];
            let s = tau[k] * v.iter().zip(y.iter()).map(|(v, y)| v * y).sum::<f64>();
            y.iter_mut().zip(v).for_each(|(y, v)| *y -= s * v);
        }
    }

    /// `J` with only a band of half-width `b` about the diagonal kept, the `w` column full.
    fn banded(m: usize, b: usize, seed: u64) -> DMatrix<f64> {
        let mut j = jacobian(m, seed);
        for r in 0..m {
            for c in 0..m {
                if r.abs_diff(c) > b {
                    j[(r, c)] = 0.0;
                }
            }
        }
        j
    }

    #[test]
    fn skipping_exact_zeros_gives_the_plain_factorisation_to_the_bit() {
        // Among them sizes of the fixed-size path (2n + 1 rows: 3, 7, 11, 15, 23), dense and
        // banded, against the plain loops and the path told every row.
        let cases = [
            jacobian(9, 11),
            jacobian(14, 12),
            jacobian(5, 17),
            jacobian(2, 18),
            jacobian(6, 19),
            jacobian(10, 20),
            banded(22, 2, 21),
            banded(40, 3, 13),
            banded(64, 5, 14),
            {
                let mut j = banded(30, 2, 15);
                j[(29, 0)] = 0.7; // one entry far off the band: the bound must cover it
                j[(3, 3)] = 0.0;
                j
            },
        ];
        for j in cases {
            let m = j.nrows();
            let mut qr = TallQr::new(m);
            qr.set_transpose_of(&j);
            let mut plain = qr.a.clone();
            qr.factorise();
            let fresh = qr.clone();
            let (tau, diag) = plain_factorise(&mut plain);
            assert_eq!(qr.tau, tau);
            assert_eq!(qr.diag, diag);
            for k in 0..m {
                for r in k..=m {
                    assert_eq!(qr.a[(r, k)], plain[(r, k)], "m = {m}: a[({r}, {k})]");
                }
            }
            // Told the rows below which each column is zero (loosely, or exactly): the same.
            let exact = (0..m).map(|k| (0..m).rev().find(|&r| j[(k, r)] != 0.0).unwrap_or(0)).collect();
            for lowest in [vec![m - 1; m], exact] {
                let mut told = TallQr::new(m);
                told.set_lowest_rows(lowest);
                told.set_transpose_of(&j);
                told.factorise();
                assert_eq!((&told.a, &told.tau, &told.diag), (&qr.a, &qr.tau, &qr.diag), "m = {m}");
                // The fixed-size path's minimum-norm step (qr) is the general one's (told).
                let rho = DVector::from_fn(m, |i, _| (0.7 * i as f64 + 0.3).cos());
                let (mut du, mut du_told) = (DVector::zeros(m + 1), DVector::zeros(m + 1));
                assert_eq!(qr.min_norm_solve(&rho, &mut du), told.min_norm_solve(&rho, &mut du_told));
                let bits = |v: &DVector<f64>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&du), bits(&du_told), "m = {m}: minimum-norm step");
            }
            let mut y = vec![0.0; m + 1];
            y[m] = 1.0;
            plain_apply_q(&plain, &tau, &mut y);
            assert_eq!(qr.null_direction(), &y[..]);
            // The step with the null direction made on the way (a small system's: Q applied to
            // both at once), and without it: the same bits, the direction the plain loops'.
            let rho = DVector::from_fn(m, |i, _| (0.3 * i as f64 - 1.1).sin());
            let (mut alone, mut paired, mut du, mut du_paired) = (fresh.clone(), fresh, vec![], vec![]);
            for (qr, du, below) in [(&mut alone, &mut du, 0.0), (&mut paired, &mut du_paired, f64::INFINITY)] {
                let mut step = DVector::zeros(m + 1);
                qr.min_norm_solve_with_null(&rho, &mut step, below).unwrap();
                *du = step.iter().map(|x| x.to_bits()).collect();
            }
            assert_eq!(du, du_paired, "m = {m}: the step made with the null direction");
            assert_eq!((alone.null_made, paired.null_made), (false, m % 2 == 0 && m < 23), "m = {m}: made on the way");
            assert_eq!((alone.null_direction(), paired.null_direction()), (&y[..], &y[..]), "m = {m}");
            let t = qr.null_vector();
            assert!((&j * &t).amax() < 1e-12, "m = {m}: J t = {}", (&j * &t).amax());
        }
    }

    #[test]
    fn null_vector_is_the_last_column_of_nalgebras_q_and_is_in_the_null_space() {
        for (m, seed) in [(3, 1), (9, 2), (12, 3), (1, 4)] {
            let j = jacobian(m, seed);
            let mut qr = TallQr::new(m);
            qr.set_transpose_of(&j);
            qr.factorise();
            let t = qr.null_vector();
            assert!((t.norm() - 1.0).abs() < 1e-14);
            assert!((&j * &t).amax() < 1e-13, "J t = {}", (&j * &t).amax());
            let mut jt = DMatrix::zeros(m + 1, m + 1);
            jt.view_mut((0, 0), (m + 1, m)).copy_from(&j.transpose());
            let q = jt.qr().q();
            let t_ref: DVector<f64> = q.column(m).into_owned();
            let t_ref = &t_ref / t_ref.norm() * t_ref.dot(&t).signum();
            assert!((&t - &t_ref).amax() < 1e-13);
        }
    }

    #[test]
    fn min_norm_step_equals_the_moore_penrose_formula() {
        for (m, seed) in [(3, 5), (9, 6), (12, 7)] {
            let j = jacobian(m, seed);
            let rho = DVector::from_fn(m, |i, _| (i as f64 + 1.0).sin());
            let mut qr = TallQr::new(m);
            qr.set_transpose_of(&j);
            qr.factorise();
            let mut du = DVector::zeros(m + 1);
            qr.min_norm_solve(&rho, &mut du).unwrap();
            let reference = j.transpose() * (&j * j.transpose()).lu().solve(&rho).unwrap();
            assert!((&du - &reference).amax() < 1e-12 * reference.amax(), "{du} vs {reference}");
            assert!((&j * &du - &rho).amax() < 1e-13);
        }
    }

    #[test]
    fn a_rank_deficient_jacobian_is_refused() {
        let mut j = jacobian(4, 8);
        for c in 0..5 {
            j[(3, c)] = 2.0 * j[(1, c)];
        }
        let mut qr = TallQr::new(4);
        qr.set_transpose_of(&j);
        qr.factorise();
        let mut du = DVector::zeros(5);
        let rho = DVector::from_element(4, 1.0);
        // Exactly dependent rows give a zero (or roundoff-sized) last pivot: either refused or
        // a huge step, never a silent ordinary one.
        match qr.min_norm_solve(&rho, &mut du) {
            None => {}
            Some(()) => assert!(du.amax() > 1e10, "{du}"),
        }
    }
}
