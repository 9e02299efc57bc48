//! Modes of a system frozen at its amplitudes, in time polynomial in its size.
//!
//! - [`damped_modes`]: the roots `s` of `det(sum_k s^k A_k) = 0`, as the finite eigenvalues of a
//!   companion linearisation of the polynomial matrix (size `n K`), found by shift and invert:
//!   `(A - sigma B)^-1 B v = v / (s - sigma)`. A mount row without the highest power of `s`
//!   makes the pencil's `B` singular, and those infinite eigenvalues (`1 / (s - sigma) = 0`,
//!   perturbed by rounding) are told from true roots by the residual `sigma_min(P(s))`, which
//!   is at rounding level at a root and of the order of `1 / |s|` near infinity (and beyond
//!   16 MHz an eigenvalue is taken as infinite).
//! - [`undamped_modes`]: the pair `(K, M)` on the coordinates, with every mount at its static
//!   stiffness `N_0 / D_0`, and each mode's kinetic-energy distribution over the coordinates
//!   (the decoupling table of powertrain mounting).
//!
//! Both cost `O(n^3)`; the cofactor expansion of the characteristic polynomial they replace was
//! factorial in `n` (47 s at 14 coordinates).

use crate::model::system::{System, VariableKind};
use crate::solve::dense::Lu;
use nalgebra::{Complex, DMatrix};

pub mod real_eigenvalues;

/// The largest system (variables) whose modes are computed: the companion matrix of a larger
/// one (`n K` squared, dense) outgrows the time of a sweep by far.
pub const MAX_MODES_DIM: usize = 1500;

/// A mode of the system frozen at one amplitude: a root pair `s = -zeta wn +- i wd` of
/// `det(sum_k s^k A_k(X)) = 0`.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Mode {
    /// Damped natural frequency `Im(s) / 2 pi`, Hz.
    pub freq_hz: f64,
    /// Undamped natural frequency `|s| / 2 pi`, Hz.
    pub natural_freq_hz: f64,
    pub damping_ratio: f64,
}

/// Scale of `s` (rad/s) that keeps the linearisation's entries of one size.
const W_REF: f64 = 100.0;

/// Oscillatory modes (complex root pairs, `Im s > 0`) of the system whose coefficients are
/// `a[k][i * n + j]` (`A_k` evaluated), by frequency. Systems larger than [`MAX_MODES_DIM`]
/// give none.
pub fn damped_modes(a: &[Vec<f64>], n: usize) -> Vec<Mode> {
    if n == 0 || n > MAX_MODES_DIM {
        return Vec::new();
    }
    // Scaled coefficients A_k w_ref^k, without trailing zero powers.
    let mut scaled: Vec<Vec<f64>> =
        a.iter().enumerate().map(|(k, ak)| ak.iter().map(|v| v * W_REF.powi(k as i32)).collect()).collect();
    while scaled.len() > 1 && scaled.last().is_some_and(|ak| ak.iter().all(|&v| v == 0.0)) {
        scaled.pop();
    }
    let order = scaled.len() - 1;
    if order == 0 {
        return Vec::new();
    }
    // Variables without derivatives (a Kelvin-Voigt mount's force) eliminated: the same roots
    // from a pencil without their infinite eigenvalues, half the size for a chain of such mounts.
    let (mut scaled, n) = without_constant_columns(scaled, n);
    equilibrate(&mut scaled, n);
    let size = n * order;
    // First companion form: A v = s B v, v = [z, s z, .., s^(K-1) z].
    let mut big_a = DMatrix::<f64>::zeros(size, size);
    let mut big_b = DMatrix::<f64>::identity(size, size);
    for blk in 0..order - 1 {
        for i in 0..n {
            big_a[(blk * n + i, (blk + 1) * n + i)] = 1.0;
        }
    }
    let last = (order - 1) * n;
    for (k, ak) in scaled.iter().enumerate().take(order) {
        for i in 0..n {
            for j in 0..n {
                big_a[(last + i, k * n + j)] = -ak[i * n + j];
            }
        }
    }
    for i in 0..n {
        for j in 0..n {
            big_b[(last + i, last + j)] = scaled[order][i * n + j];
        }
    }
    // A shift that is no root: the system's roots lie in the left half-plane or near the
    // imaginary axis; two tries in case one lands on a root.
    // The zero rows `Z` of `B` (a mount row without the highest power of `s`): with
    // `X = (A - sigma B)^-1` and `R` the other rows, `X B = X[:, R] B[R, :]`, whose nonzero
    // eigenvalues are those of `B[R, :] X[:, R]` (`AB` and `BA` share them), a matrix without
    // the infinite eigenvalues the zero rows bring (no residual test for them, no Jordan chain
    // for the QR).
    let rows: Vec<usize> = (0..size).filter(|&r| big_b.row(r).iter().any(|v| *v != 0.0)).collect();
    for sigma in [0.7319, -2.113] {
        let Some(x_r) = Lu::new(&big_a - &big_b * sigma).solve_unit_columns(&rows) else { continue };
        let roots = real_eigenvalues::eigenvalues(big_b.select_rows(&rows) * x_r);
        let mut out: Vec<Mode> = roots
            .iter()
            .filter(|mu| mu.norm() > 0.0)
            .map(|mu| Complex::new(sigma, 0.0) + mu.inv())
            .filter(|t| t.im > 1e-9 && t.re.is_finite() && t.im.is_finite())
            .filter(|t| is_root(&scaled, n, *t))
            .map(|t| {
                let s = t * W_REF;
                Mode {
                    freq_hz: s.im / (2.0 * std::f64::consts::PI),
                    natural_freq_hz: s.norm() / (2.0 * std::f64::consts::PI),
                    damping_ratio: -s.re / s.norm(),
                }
            })
            .collect();
        out.sort_by(|a, b| a.freq_hz.total_cmp(&b.freq_hz));
        return out;
    }
    Vec::new()
}

/// [`eliminate_constant_columns`] on row-major coefficients `a[k][i * n + j]`: the eliminated
/// coefficients and their size.
fn without_constant_columns(a: Vec<Vec<f64>>, n: usize) -> (Vec<Vec<f64>>, usize) {
    let constant = |j: usize| a[1..].iter().all(|ak| (0..n).all(|i| ak[i * n + j] == 0.0));
    if !(0..n).any(constant) {
        return (a, n);
    }
    let coeffs: Vec<DMatrix<f64>> = a.iter().map(|ak| DMatrix::from_row_slice(n, n, ak)).collect();
    let reduced = eliminate_constant_columns(coeffs);
    let m = reduced[0].nrows();
    if m == n {
        return (a, n);
    }
    (reduced.iter().map(|q| q.transpose().as_slice().to_vec()).collect(), m)
}

/// `P(s) = sum_k s^k P_k` (`coeffs = [P_0, P_1, ..]`) with its constant columns `Z` (a variable
/// without derivatives, such as a Kelvin-Voigt mount's force) eliminated: with rows `R` where
/// `P_0[R, Z]` is invertible (the pivot rows of an elimination of those columns) and the others
/// `S`, `Q_k = P_k[S, K] - P_0[S, Z] P_0[R, Z]^{-1} P_k[R, K]`; `det P = +-det P_0[R, Z] det Q`,
/// so the finite roots are the same and the pencil smaller. Unchanged where there is no such
/// column or its block is singular.
pub fn eliminate_constant_columns(coeffs: Vec<DMatrix<f64>>) -> Vec<DMatrix<f64>> {
    match ConstantColumns::of(&coeffs) {
        Some(c) => c.reduce(&coeffs),
        None => coeffs,
    }
}

/// The split [`eliminate_constant_columns`] makes: the constant columns `z` and the others `k`,
/// the pivot rows `r` of `P_0[:, z]` and the others `s`, and `x = P_0[S, Z] P_0[R, Z]^{-1}`.
/// A solve `P(s) y = f` is the smaller one `Q(s) y_K = f_S - x f_R` and then
/// `y_Z = P_0[R, Z]^{-1} (f_R - P(s)[R, K] y_K)`.
pub struct ConstantColumns {
    pub z: Vec<usize>,
    pub k: Vec<usize>,
    pub r: Vec<usize>,
    pub s: Vec<usize>,
    pub x: DMatrix<f64>,
}

impl ConstantColumns {
    /// `None` where `coeffs` has no constant column, only such columns, or a singular block.
    pub fn of(coeffs: &[DMatrix<f64>]) -> Option<ConstantColumns> {
        let m = coeffs[0].nrows();
        // Counted before the columns are listed: most pencils have none, and allocate nothing.
        let nz = (0..m).filter(|&c| Self::constant(coeffs, c)).count();
        if nz == 0 || nz == m {
            return None;
        }
        let (z, k): (Vec<usize>, Vec<usize>) = (0..m).partition(|&c| Self::constant(coeffs, c));
        // Pivot rows of P_0[:, Z] by Gaussian elimination with partial pivoting, on the
        // columns (m entries each, contiguous): row r less f_r times the pivot row, column by
        // column (the pivot row does not change meanwhile: the same pivots as row by row).
        let mut a: Vec<f64> = coeffs[0].select_columns(&z).data.into();
        let mut rows: Vec<usize> = (0..m).collect();
        let mut f = vec![0.0; m];
        for j in 0..nz {
            let col = &a[j * m..(j + 1) * m];
            let p = (j..m).max_by(|&x, &y| col[x].abs().total_cmp(&col[y].abs())).expect("rows left");
            if col[p] == 0.0 {
                return None;
            }
            a.chunks_exact_mut(m).for_each(|c| c.swap(j, p));
            rows.swap(j, p);
            let col = &a[j * m..(j + 1) * m];
            let pivot = col[j];
            f[j + 1..].iter_mut().zip(&col[j + 1..]).for_each(|(f, v)| *f = v / pivot);
            // Column j is not looked at again.
            for c in a[(j + 1) * m..].chunks_exact_mut(m) {
                let top = c[j];
                c[j + 1..].iter_mut().zip(&f[j + 1..]).for_each(|(v, f)| *v -= f * top);
            }
        }
        let s = rows.split_off(nz);
        let r = rows;
        let p_rz = coeffs[0].select_rows(&r).select_columns(&z);
        let p_sz = coeffs[0].select_rows(&s).select_columns(&z);
        // X^T = P_0[R, Z]^{-T} P_0[S, Z]^T.
        let xt = Lu::new(p_rz.transpose()).solve(&p_sz.transpose())?;
        if xt.iter().any(|v| !v.is_finite()) {
            return None;
        }
        Some(ConstantColumns { z, k, r, s, x: xt.transpose() })
    }

    /// Whether column `c` of `P(s)` is constant (zero in every `P_k`, `k >= 1`).
    fn constant(coeffs: &[DMatrix<f64>], c: usize) -> bool {
        coeffs[1..].iter().all(|p| p.column(c).iter().all(|v| *v == 0.0))
    }

    /// The coefficients `Q_k` of the smaller polynomial.
    pub fn reduce(&self, coeffs: &[DMatrix<f64>]) -> Vec<DMatrix<f64>> {
        let (r, s, k) = (&self.r, &self.s, &self.k);
        coeffs
            .iter()
            .map(|p| p.select_rows(s).select_columns(k) - &self.x * p.select_rows(r).select_columns(k))
            .collect()
    }
}

/// Rows and columns scaled to unit largest entry over every power (the roots do not change).
fn equilibrate(a: &mut [Vec<f64>], n: usize) {
    for _ in 0..2 {
        for i in 0..n {
            let m = a.iter().flat_map(|ak| (0..n).map(move |j| ak[i * n + j].abs())).fold(0.0, f64::max);
            if m > 0.0 {
                a.iter_mut().for_each(|ak| (0..n).for_each(|j| ak[i * n + j] /= m));
            }
        }
        for j in 0..n {
            let m = a.iter().flat_map(|ak| (0..n).map(move |i| ak[i * n + j].abs())).fold(0.0, f64::max);
            if m > 0.0 {
                a.iter_mut().for_each(|ak| (0..n).for_each(|i| ak[i * n + j] /= m));
            }
        }
    }
}

/// Whether `t` (scaled by `W_REF`) is a root of `sum_k t^k A_k`: its backward error, the
/// smallest singular value of `P(t)` against the size of the terms, is at rounding level at a
/// root and of the order of `1 / |t|` at an infinite eigenvalue that rounding moved. Only large
/// `|t|` can be such, and only those are tested (the test costs `O(n^3)`); beyond `1e6`
/// (`|s| > 1e8` rad/s, 16 MHz) an eigenvalue is infinite to working precision.
fn is_root(a: &[Vec<f64>], n: usize, t: Complex<f64>) -> bool {
    if t.norm() < 50.0 {
        return true;
    }
    if t.norm() > 1e6 {
        return false;
    }
    let mut p = DMatrix::<Complex<f64>>::zeros(n, n);
    let mut tk = Complex::new(1.0, 0.0);
    let mut scale = 0.0;
    for ak in a {
        let norm = ak.iter().map(|v| v * v).sum::<f64>().sqrt();
        scale += norm * tk.norm();
        for i in 0..n {
            for j in 0..n {
                p[(i, j)] += tk * ak[i * n + j];
            }
        }
        tk *= t;
    }
    let sv = p.singular_values();
    let smallest = sv.iter().copied().fold(f64::INFINITY, f64::min);
    smallest <= 1e-10 * scale
}

/// An undamped mode of `(K, M)` on the coordinates.
#[derive(Clone, Debug, serde::Serialize)]
pub struct UndampedMode {
    pub freq_hz: f64,
    /// Kinetic-energy fraction of each coordinate, `phi_j (M phi)_j / phi^T M phi` (sums to 1).
    pub energy: Vec<f64>,
    /// The mode shape over the coordinates, largest entry 1.
    pub shape: Vec<f64>,
}

/// The coordinates' mass matrix `M` (the `s^2` coefficients) and static stiffness `K` with
/// mount `i`'s force condensed at its amplitude `x_pp_m[i]` (`f = N_0 / D_0 b . q`), over the
/// variables that are displacements or rotations (their indices are returned too).
pub fn mass_and_static_stiffness(system: &System, x_pp_m: &[f64]) -> (DMatrix<f64>, DMatrix<f64>, Vec<usize>) {
    let n = system.dim();
    let coords: Vec<usize> = (0..n).filter(|&i| system.variables[i].kind != VariableKind::Force).collect();
    let nc = coords.len();
    let at = |k: usize, i: usize, j: usize, x: f64| system.coeffs.get(k).map_or(0.0, |ak| ak[i * n + j].eval(x));
    let row_x = |i: usize| x_pp_m.get(system.row_mount[i]).copied().unwrap_or(0.0);
    let mut m = DMatrix::<f64>::zeros(nc, nc);
    let mut k = DMatrix::<f64>::zeros(nc, nc);
    for (r, &i) in coords.iter().enumerate() {
        for (c, &j) in coords.iter().enumerate() {
            m[(r, c)] = at(2, i, j, row_x(i));
            k[(r, c)] = at(0, i, j, row_x(i));
        }
    }
    // Force variables: row f reads D_0 f + sum_j A_0[f, j] q_j = 0 (A_0[f, j] = -N_0 b_j), and
    // enters coordinate rows through A_0[i, f].
    for f in (0..n).filter(|&i| system.variables[i].kind == VariableKind::Force) {
        let x = row_x(f);
        let d0 = at(0, f, f, x);
        if d0 == 0.0 {
            continue;
        }
        for (r, &i) in coords.iter().enumerate() {
            let into = at(0, i, f, x);
            if into == 0.0 {
                continue;
            }
            for (c, &j) in coords.iter().enumerate() {
                k[(r, c)] -= into * at(0, f, j, x) / d0;
            }
        }
    }
    let k = (&k + k.transpose()) * 0.5;
    let m = (&m + m.transpose()) * 0.5;
    (m, k, coords)
}

/// Undamped modes of `(K, M)` with every mount at `x_pp_m[i]`, by frequency; `None` where `M` is
/// not positive definite.
pub fn undamped_modes(system: &System, x_pp_m: &[f64]) -> Option<Vec<UndampedMode>> {
    let (m, k, _) = mass_and_static_stiffness(system, x_pp_m);
    let nc = m.nrows();
    let l = m.clone().cholesky()?.l();
    let l_inv = l.clone().try_inverse()?;
    let c = &l_inv * &k * l_inv.transpose();
    let c = (&c + c.transpose()) * 0.5;
    let eig = nalgebra::SymmetricEigen::new(c);
    let mut order: Vec<usize> = (0..nc).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let modes = order
        .into_iter()
        .map(|r| {
            let lambda = eig.eigenvalues[r];
            let phi = l_inv.transpose() * eig.eigenvectors.column(r);
            let m_phi = &m * &phi;
            let total = phi.dot(&m_phi);
            let energy = (0..nc).map(|j| phi[j] * m_phi[j] / total).collect();
            let big = phi.iter().copied().fold(0.0_f64, |a, v| if v.abs() > a.abs() { v } else { a });
            let shape = phi.iter().map(|v| if big != 0.0 { v / big } else { *v }).collect();
            UndampedMode { freq_hz: lambda.max(0.0).sqrt() / (2.0 * std::f64::consts::PI), energy, shape }
        })
        .collect();
    Some(modes)
}
