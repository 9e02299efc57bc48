//! One Householder QR of the transposed augmented Jacobian `J^T` ((m+1) x m), kept in a buffer
//! that is reused from point to point: it gives the tangent (the last column of `Q`, Eq. 24)
//! and the Moore-Penrose step `J^+ rho = Q_1 R^-T rho` (Eq. 25) from one factorisation,
//! without forming `Q` or `J J^T`.

use nalgebra::{DMatrix, DVector};

/// `A = J^T = Q R` by Householder reflections `H_k = I - tau_k v_k v_k^T`, in place: `R`
/// above the diagonal of `a` (its diagonal apart, in `diag`), each `v_k` on and below it.
#[derive(Clone, Debug)]
pub struct TallQr {
    /// `(m+1) x m`: filled by the caller with `J^T`, then factorised in place.
    pub a: DMatrix<f64>,
    tau: Vec<f64>,
    diag: Vec<f64>,
    work: Vec<f64>,
}

impl TallQr {
    /// A buffer for the `m x (m+1)` Jacobians of `m` equations.
    pub fn new(m: usize) -> Self {
        TallQr { a: DMatrix::zeros(m + 1, m), tau: vec![0.0; m], diag: vec![0.0; m], work: vec![0.0; m + 1] }
    }

    /// The number of equations `m`.
    pub fn equations(&self) -> usize {
        self.a.ncols()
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
    pub fn factorise(&mut self) {
        let (rows, m) = self.a.shape();
        let data = self.a.as_mut_slice();
        for k in 0..m {
            let (done, rest) = data.split_at_mut((k + 1) * rows);
            let col = &mut done[k * rows + k..];
            let norm = col.iter().map(|x| x * x).sum::<f64>().sqrt();
            let x0 = col[0];
            if norm == 0.0 {
                self.tau[k] = 0.0;
                self.diag[k] = 0.0;
                continue;
            }
            // alpha = -sign(x0) |x|: v = x - alpha e_k cannot cancel. v is kept unscaled (no
            // division per entry): v . v = -2 alpha v0, so tau = 2 / (v . v) = -1 / (alpha v0).
            let alpha = if x0 >= 0.0 { -norm } else { norm };
            let v0 = x0 - alpha;
            col[0] = v0;
            let tau = -1.0 / (alpha * v0);
            self.tau[k] = tau;
            self.diag[k] = alpha;
            // Two columns at a time: their sums are independent chains that overlap, each
            // added in the same order as alone (the same bits).
            let mut pairs = rest.chunks_exact_mut(2 * rows);
            for pair in &mut pairs {
                let (a, b) = pair.split_at_mut(rows);
                let (a, b) = (&mut a[k..], &mut b[k..]);
                let (mut sa, mut sb) = (0.0, 0.0);
                for ((v, x), y) in col.iter().zip(a.iter()).zip(b.iter()) {
                    sa += v * x;
                    sb += v * y;
                }
                let (sa, sb) = (tau * sa, tau * sb);
                for ((v, x), y) in col.iter().zip(a.iter_mut()).zip(b.iter_mut()) {
                    *x -= sa * v;
                    *y -= sb * v;
                }
            }
            for other in pairs.into_remainder().chunks_exact_mut(rows) {
                let other = &mut other[k..];
                let s = tau * col.iter().zip(other.iter()).map(|(v, x)| v * x).sum::<f64>();
                other.iter_mut().zip(col.iter()).for_each(|(x, v)| *x -= s * v);
            }
        }
    }

    /// `y <- H_k y` for `k = last, ..., 0`: `y <- Q y`.
    fn apply_q(&self, y: &mut [f64]) {
        let rows = self.a.nrows();
        let data = self.a.as_slice();
        for k in (0..self.equations()).rev() {
            let tau = self.tau[k];
            if tau == 0.0 {
                continue;
            }
            // v_k from row k down, as stored.
            let v = &data[k * rows + k..(k + 1) * rows];
            let y = &mut y[k..];
            let s = tau * v.iter().zip(y.iter()).map(|(v, y)| v * y).sum::<f64>();
            y.iter_mut().zip(v).for_each(|(y, v)| *y -= s * v);
        }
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
        let rows = self.a.nrows();
        let mut y = std::mem::take(&mut self.work);
        y.iter_mut().for_each(|v| *v = 0.0);
        y[rows - 1] = 1.0;
        self.apply_q(&mut y);
        self.work = y;
        &self.work
    }

    /// The minimum-norm solution of `J du = rho`: `du = Q_1 R^-T rho`; `None` where `R` is
    /// singular (a zero pivot) or the result is not finite.
    pub fn min_norm_solve(&mut self, rho: &DVector<f64>, du: &mut DVector<f64>) -> Option<()> {
        let m = self.equations();
        let mut y = std::mem::take(&mut self.work);
        // R^T y = rho, forward: R[k][i] is a[(k, i)] above the diagonal, diag[i] on it.
        for i in 0..m {
            let mut s = rho[i];
            for k in 0..i {
                s -= self.a[(k, i)] * y[k];
            }
            if self.diag[i] == 0.0 {
                self.work = y;
                return None;
            }
            y[i] = s / self.diag[i];
        }
        y[m] = 0.0;
        self.apply_q(&mut y);
        let finite = y.iter().all(|v| v.is_finite());
        du.as_mut_slice().copy_from_slice(&y);
        self.work = y;
        finite.then_some(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn jacobian(m: usize, seed: u64) -> DMatrix<f64> {
        let mut s = seed;
        DMatrix::from_fn(m, m + 1, |_, _| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        })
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
