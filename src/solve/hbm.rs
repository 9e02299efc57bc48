//! The one-term harmonic balance engine for every system of shape
//! `rho(xi, w) = sum_k w^k (A_k(X) (x) I3)(I_n (x) D_k) xi - phi` (Eqs. 17, 18, 21, 29, 31),
//! with `xi = [q1_0, q1_s, q1_c, q2_0, ...]` (each variable `q0 + qs sin wt + qc cos wt`) and its
//! analytic Jacobians in `xi` and in `w`. Each row's coefficients take the amplitude of the
//! mount the row belongs to (`System::row_mount`), so several mounts each see their own `X_i`.

mod harmonic;

pub use harmonic::HarmonicKernel;

use crate::model::poly::Poly;
use crate::model::system::System;
use crate::solve::modulus::magnitude;
use nalgebra::{DMatrix, DVector};

/// `D_0 = I3` and the paper's `D_1, D_2, D_3`: the `k`th time derivative of
/// `[q0, qs, qc]` is `w^k D_k [q0, qs, qc]`.
pub fn d_matrix(k: usize) -> [[f64; 3]; 3] {
    match k % 4 {
        0 if k == 0 => [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        0 => [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        1 => [[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]],
        2 => [[0.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]],
        _ => [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]],
    }
}

/// One system at one force amplitude `F` (0-p, N): the HBM problem `rho(xi, w) = 0`.
#[derive(Clone, Debug)]
pub struct HbmProblem<'a> {
    pub system: &'a System,
    pub force: f64,
    d: Vec<[[f64; 3]; 3]>,
    /// The nonzero entries `(r, c, D_k[r][c])` of each `D_k`.
    d_nonzero: Vec<Vec<(usize, usize, f64)>>,
    phi: DVector<f64>,
    /// The entries `(k, i, j)` of the `A_k` that are not identically zero, by `k`, then column,
    /// then row (the order in which the dense loops met them, so that sums are the same to the
    /// bit).
    pattern: Vec<(usize, usize, usize)>,
    /// Each pattern entry's polynomial and the mount whose amplitude it takes.
    entries: Vec<(&'a Poly, usize)>,
}

/// `A_k` and `dA_k/dX` at the nonzero entries of the pattern: `(k, i, j, value, derivative)`.
type SparseCoefficients = Vec<(usize, usize, usize, f64, f64)>;

/// Residual and Jacobians at one point.
pub struct Linearisation {
    pub residual: DVector<f64>,
    pub d_xi: DMatrix<f64>,
    pub d_w: DVector<f64>,
}

impl Linearisation {
    /// Zeros for a problem of `m` unknowns: a buffer for [`HbmProblem::linearise_into`].
    pub fn zeros(m: usize) -> Self {
        Linearisation { residual: DVector::zeros(m), d_xi: DMatrix::zeros(m, m), d_w: DVector::zeros(m) }
    }
}

/// The buffers [`HbmProblem::linearise_into`] reuses: the mounts' amplitudes, the coefficients
/// at them and `sum_k w^k (A_k' ⊗ D_k) xi`.
#[derive(Default)]
pub struct HbmScratch {
    amplitudes: Vec<f64>,
    /// Each mount's sine and cosine components and their [`magnitude`].
    harmonics: Vec<(f64, f64, f64)>,
    coefficients: SparseCoefficients,
    v: Vec<f64>,
    /// `w^k` and `k w^(k-1)` by `k`.
    powers: Vec<(f64, f64)>,
    /// Where set ([`HbmScratch::structured`]): the flat indices of `d_xi`'s structural
    /// nonzeros, the only entries zeroed before each assembly once the buffer at address
    /// `primed` has been zeroed whole (every other entry is never written, so stays zero).
    structural: Vec<usize>,
    primed: usize,
}

impl HbmScratch {
    /// Buffers for a large system's problem: `d_xi` is zeroed at its structural nonzeros
    /// only, after the first call with a buffer zeroes it whole (a different buffer is
    /// zeroed whole again).
    pub fn structured(problem: &HbmProblem) -> Self {
        let m = problem.dim();
        let structural = problem
            .jacobian_structure()
            .iter()
            .enumerate()
            .flat_map(|(c, rows)| rows.iter().map(move |&r| c * m + r))
            .collect();
        HbmScratch { structural, ..Default::default() }
    }

    /// The mounts' amplitudes (m p-p) at the point of the last [`HbmProblem::linearise_into`]
    /// over these buffers, and the pattern's `A_k[i, j]` at them as `(k, i, j, value)`: by `k`,
    /// then column, then row (every other entry of the `A_k` is identically zero).
    pub fn coefficients(&self) -> (&[f64], impl Iterator<Item = (usize, usize, usize, f64)> + '_) {
        (&self.amplitudes, self.coefficients.iter().map(|&(k, i, j, v, _)| (k, i, j, v)))
    }
}

/// `(w^k, k w^(k-1))` for `k = 0..=order`, each exactly as `powi` gives it.
fn powers_into(w: f64, order: usize, out: &mut Vec<(f64, f64)>) {
    out.clear();
    out.extend((0..=order).map(|k| (w.powi(k as i32), if k == 0 { 0.0 } else { k as f64 * w.powi(k as i32 - 1) })));
}

impl<'a> HbmProblem<'a> {
    pub fn new(system: &'a System, force: f64) -> Self {
        let n = system.dim();
        let mut phi = DVector::zeros(3 * n);
        for (i, &f) in system.forcing.iter().enumerate() {
            phi[3 * i + 2] = f * force; // F cos wt: the cosine component
        }
        for (i, &f) in system.forcing_sin.iter().enumerate() {
            if f != 0.0 {
                phi[3 * i + 1] = f * force;
            }
        }
        let d: Vec<[[f64; 3]; 3]> = (0..=system.order()).map(d_matrix).collect();
        let d_nonzero = d
            .iter()
            .map(|dk| (0..9).map(|e| (e / 3, e % 3, dk[e / 3][e % 3])).filter(|&(_, _, v)| v != 0.0).collect())
            .collect();
        let mut pattern = Vec::new();
        for (k, ak) in system.coeffs.iter().enumerate() {
            for j in 0..n {
                for i in 0..n {
                    if !ak[i * n + j].is_zero() {
                        pattern.push((k, i, j));
                    }
                }
            }
        }
        let entries = pattern.iter().map(|&(k, i, j)| (&system.coeffs[k][i * n + j], system.row_mount[i])).collect();
        HbmProblem { system, force, d, d_nonzero, phi, pattern, entries }
    }

    pub fn dim(&self) -> usize {
        3 * self.system.dim()
    }

    /// Sine and cosine components of `selector . q`.
    pub fn harmonic(&self, xi: &DVector<f64>, selector: &[f64]) -> (f64, f64) {
        selector.iter().enumerate().fold((0.0, 0.0), |(s, c), (i, &b)| (s + b * xi[3 * i + 1], c + b * xi[3 * i + 2]))
    }

    /// Peak-to-peak amplitude of `selector . q` (m).
    pub fn amplitude_pp(&self, xi: &DVector<f64>, selector: &[f64]) -> f64 {
        let (s, c) = self.harmonic(xi, selector);
        2.0 * magnitude(s, c)
    }

    /// The mount amplitude `X` (m p-p) on which the parameters depend.
    pub fn mount_amplitude_pp(&self, xi: &DVector<f64>) -> f64 {
        self.amplitude_pp(xi, &self.system.amplitude)
    }

    /// Every mount's amplitude `X_i` (m p-p), in `System::mounts` order.
    pub fn mount_amplitudes_pp(&self, xi: &DVector<f64>) -> Vec<f64> {
        self.system.mounts.iter().map(|m| self.amplitude_pp(xi, &m.selector)).collect()
    }

    /// The first positivity constraint violated at the mounts' amplitudes of `xi`.
    pub fn violated_constraint(&self, xi: &DVector<f64>) -> Option<String> {
        if self.system.constraints.is_empty() {
            return None;
        }
        // On the stack for the usual few mounts: this runs at every predicted and corrected point.
        const FEW: usize = 8;
        let mounts = &self.system.mounts;
        if mounts.len() <= FEW {
            let mut xs = [0.0; FEW];
            for (x, m) in xs.iter_mut().zip(mounts) {
                *x = self.amplitude_pp(xi, &m.selector);
            }
            return self.system.violated_constraint_at(&xs[..mounts.len()]).map(|(name, _)| name.to_string());
        }
        let xs = self.mount_amplitudes_pp(xi);
        self.system.violated_constraint_at(&xs).map(|(name, _)| name.to_string())
    }

    /// The rows of `d rho / d xi` that [`linearise_into`](Self::linearise_into) can make
    /// nonzero, column by column (sorted): every other entry is an exact zero at every point.
    pub fn jacobian_structure(&self) -> Vec<Vec<usize>> {
        let n = self.system.dim();
        let mut cols = vec![Vec::new(); 3 * n];
        for &(k, i, j) in &self.pattern {
            for &(r, c, _) in &self.d_nonzero[k] {
                cols[3 * j + c].push(3 * i + r);
            }
        }
        for (mi, mount) in self.system.mounts.iter().enumerate() {
            for (j, _) in mount.selector.iter().enumerate().filter(|(_, &b)| b != 0.0) {
                for i in (0..n).filter(|&i| self.system.row_mount[i] == mi) {
                    for c in [3 * j + 1, 3 * j + 2] {
                        cols[c].extend(3 * i..3 * i + 3);
                    }
                }
            }
        }
        for rows in &mut cols {
            rows.sort_unstable();
            rows.dedup();
        }
        cols
    }

    /// The variables each variable's equations couple to, either way (the structure of the
    /// Jacobian by variables): `A_k`'s nonzero entries, and the amplitude dependence of a row
    /// whose coefficients vary with its mount's amplitude on the variables of that mount.
    pub fn variable_coupling(&self) -> Vec<Vec<usize>> {
        let n = self.system.dim();
        let mut out = vec![Vec::new(); n];
        let mut link = |i: usize, j: usize| {
            if i != j {
                out[i].push(j);
                out[j].push(i);
            }
        };
        let mut varies = vec![false; n];
        for (&(_, i, j), &(poly, _)) in self.pattern.iter().zip(&self.entries) {
            link(i, j);
            varies[i] |= poly.degree() > 0;
        }
        for (mi, mount) in self.system.mounts.iter().enumerate() {
            for i in (0..n).filter(|&i| varies[i] && self.system.row_mount[i] == mi) {
                for (j, _) in mount.selector.iter().enumerate().filter(|(_, &b)| b != 0.0) {
                    link(i, j);
                }
            }
        }
        for list in &mut out {
            list.sort_unstable();
            list.dedup();
        }
        out
    }

    /// `y = sum_k w^k (A_k ⊗ D_k) xi` with the dense matrices `A_k` given: the reference the
    /// sparse path must reproduce to the bit.
    #[cfg(test)]
    fn apply(&self, a: &[DMatrix<f64>], xi: &DVector<f64>, w: f64, derivative_in_w: bool) -> DVector<f64> {
        let n = self.system.dim();
        let mut out = DVector::zeros(3 * n);
        for (k, ak) in a.iter().enumerate() {
            let wk = if derivative_in_w {
                if k == 0 {
                    continue;
                }
                k as f64 * w.powi(k as i32 - 1)
            } else {
                w.powi(k as i32)
            };
            let dk = &self.d[k];
            for j in 0..n {
                let q = [xi[3 * j], xi[3 * j + 1], xi[3 * j + 2]];
                let dq = [
                    dk[0][0] * q[0] + dk[0][1] * q[1] + dk[0][2] * q[2],
                    dk[1][0] * q[0] + dk[1][1] * q[1] + dk[1][2] * q[2],
                    dk[2][0] * q[0] + dk[2][1] * q[1] + dk[2][2] * q[2],
                ];
                for i in 0..n {
                    let aij = ak[(i, j)] * wk;
                    if aij != 0.0 {
                        for c in 0..3 {
                            out[3 * i + c] += aij * dq[c];
                        }
                    }
                }
            }
        }
        out
    }

    /// `sum_k w^k (A_k ⊗ D_k) xi` (or its `w`-derivative) over the nonzero entries, with
    /// `A_k` (`derivative = false`) or `dA_k/dX` (`true`).
    fn apply_sparse(&self, a: &SparseCoefficients, xi: &DVector<f64>, w: f64, flags: (bool, bool)) -> DVector<f64> {
        let (derivative, derivative_in_w) = flags;
        let n = self.system.dim();
        let mut out = DVector::zeros(3 * n);
        for &(k, i, j, v, dv) in a {
            let wk = if derivative_in_w {
                if k == 0 {
                    continue;
                }
                k as f64 * w.powi(k as i32 - 1)
            } else {
                w.powi(k as i32)
            };
            let dk = &self.d[k];
            let aij = if derivative { dv } else { v } * wk;
            if aij == 0.0 {
                continue;
            }
            let q = [xi[3 * j], xi[3 * j + 1], xi[3 * j + 2]];
            for c in 0..3 {
                let dq = dk[c][0] * q[0] + dk[c][1] * q[1] + dk[c][2] * q[2];
                out[3 * i + c] += aij * dq;
            }
        }
        out
    }

    /// The three products [`linearise`](Self::linearise) needs in one pass over the entries:
    /// `y = sum_k w^k (A_k ⊗ D_k) xi`, its `w`-derivative `y_w` and
    /// `y_da = sum_k w^k (A_k' ⊗ D_k) xi`, written over the buffers given. Each receives the
    /// same additions in the same order as from [`apply_sparse`](Self::apply_sparse).
    fn apply_all_into(
        &self,
        a: &SparseCoefficients,
        (xi, powers): (&DVector<f64>, &[(f64, f64)]),
        (y, y_w, y_da): (&mut [f64], &mut [f64], &mut [f64]),
    ) {
        y.fill(0.0);
        y_w.fill(0.0);
        y_da.fill(0.0);
        for &(k, i, j, v, dv) in a {
            let (wk, wk_w) = powers[k];
            let (a0, a_w, a_d) = (v * wk, v * wk_w, dv * wk);
            if a0 == 0.0 && a_w == 0.0 && a_d == 0.0 {
                continue;
            }
            // D_k has one nonzero per row at most: the row's product is that entry's.
            for &(r, c, dkrc) in &self.d_nonzero[k] {
                let dq = dkrc * xi[3 * j + c];
                if a0 != 0.0 {
                    y[3 * i + r] += a0 * dq;
                }
                if k > 0 && a_w != 0.0 {
                    y_w[3 * i + r] += a_w * dq;
                }
                if a_d != 0.0 {
                    y_da[3 * i + r] += a_d * dq;
                }
            }
        }
    }

    /// The nonzero entries of `A_k` and `dA_k/dX_i`, row `i` at its own mount's amplitude.
    fn sparse_coefficients(&self, x_pp_m: &[f64]) -> SparseCoefficients {
        let mut out = Vec::with_capacity(self.pattern.len());
        self.sparse_coefficients_into(x_pp_m, &mut out);
        out
    }

    fn sparse_coefficients_into(&self, x_pp_m: &[f64], out: &mut SparseCoefficients) {
        out.clear();
        out.extend(self.pattern.iter().zip(&self.entries).map(|(&(k, i, j), &(poly, mount))| {
            let (v, d) = poly.eval_with_derivative(x_pp_m[mount]);
            (k, i, j, v, d)
        }));
    }

    /// `A_k(X)` and `dA_k/dX` evaluated with every mount at `x_pp_m`.
    pub fn coefficient_matrices(&self, x_pp_m: f64) -> (Vec<DMatrix<f64>>, Vec<DMatrix<f64>>) {
        self.coefficient_matrices_at(&vec![x_pp_m; self.system.mounts.len().max(1)])
    }

    /// `A_k` and `dA_k/dX_i` evaluated, row `i` at its own mount's amplitude `x_pp_m[row_mount[i]]`.
    pub fn coefficient_matrices_at(&self, x_pp_m: &[f64]) -> (Vec<DMatrix<f64>>, Vec<DMatrix<f64>>) {
        let n = self.system.dim();
        let mut a = Vec::with_capacity(self.system.coeffs.len());
        let mut da = Vec::with_capacity(self.system.coeffs.len());
        for ak in &self.system.coeffs {
            let mut m = DMatrix::zeros(n, n);
            let mut dm = DMatrix::zeros(n, n);
            for i in 0..n {
                let x = x_pp_m[self.system.row_mount[i]];
                for j in 0..n {
                    let (v, d) = ak[i * n + j].eval_with_derivative(x);
                    m[(i, j)] = v;
                    dm[(i, j)] = d;
                }
            }
            a.push(m);
            da.push(dm);
        }
        (a, da)
    }

    pub fn residual(&self, xi: &DVector<f64>, w: f64) -> DVector<f64> {
        let xs = self.mount_amplitudes_pp(xi);
        let a = self.sparse_coefficients(&xs);
        self.apply_sparse(&a, xi, w, (false, false)) - &self.phi
    }

    /// Residual with its analytic Jacobians: `d rho/d xi = sum_k w^k A_k ⊗ D_k + v (dX_i/d xi)^T`
    /// (each row with its own mount `i`) with `v = sum_k w^k (A_k' ⊗ D_k) xi`, and
    /// `d rho/d w = sum_k k w^(k-1) (A_k ⊗ D_k) xi`.
    pub fn linearise(&self, xi: &DVector<f64>, w: f64) -> Linearisation {
        let mut out = Linearisation::zeros(self.dim());
        self.linearise_into(xi, w, &mut out, &mut HbmScratch::default());
        out
    }

    /// [`linearise`](Self::linearise) over buffers of the right size, allocating nothing once
    /// `scratch` has served one call.
    pub fn linearise_into(&self, xi: &DVector<f64>, w: f64, out: &mut Linearisation, scratch: &mut HbmScratch) {
        let n = self.system.dim();
        scratch.amplitudes.clear();
        scratch.harmonics.clear();
        for m in &self.system.mounts {
            let (s, c) = self.harmonic(xi, &m.selector);
            let h = magnitude(s, c);
            scratch.harmonics.push((s, c, h));
            scratch.amplitudes.push(2.0 * h);
        }
        self.sparse_coefficients_into(&scratch.amplitudes, &mut scratch.coefficients);
        powers_into(w, self.d.len() - 1, &mut scratch.powers);
        let (a, powers) = (&scratch.coefficients, &scratch.powers);
        scratch.v.resize(3 * n, 0.0);
        let v = &mut scratch.v;
        self.apply_all_into(a, (xi, powers), (out.residual.as_mut_slice(), out.d_w.as_mut_slice(), v));
        out.residual -= &self.phi;
        let d_xi = &mut out.d_xi;
        let rows = 3 * n;
        let flat = d_xi.as_mut_slice();
        if scratch.structural.is_empty() || scratch.primed != flat.as_ptr() as usize {
            flat.fill(0.0);
            scratch.primed = flat.as_ptr() as usize;
        } else {
            scratch.structural.iter().for_each(|&e| flat[e] = 0.0);
        }
        for &(k, i, j, v, _) in a {
            let aij = v * powers[k].0;
            if aij == 0.0 {
                continue;
            }
            // Only D_k's nonzero entries: the others would add zeros.
            for &(r, c, dkrc) in &self.d_nonzero[k] {
                flat[(3 * j + c) * rows + 3 * i + r] += aij * dkrc;
            }
        }
        // Amplitude dependence: X_i = 2 sqrt(s^2 + c^2), s = b_i . q_s, c = b_i . q_c, for the
        // rows of mount i only.
        for (mi, mount) in self.system.mounts.iter().enumerate() {
            let (s, c, h) = scratch.harmonics[mi];
            if h <= 0.0 {
                continue;
            }
            for (j, &b) in mount.selector.iter().enumerate() {
                if b == 0.0 {
                    continue;
                }
                let dx_ds = 2.0 * s / h * b;
                let dx_dc = 2.0 * c / h * b;
                // Columns 3j + 1 and 3j + 2 of the column-major d_xi.
                let (c_s, c_c) = ((3 * j + 1) * rows, (3 * j + 2) * rows);
                for i in (0..n).filter(|&i| self.system.row_mount[i] == mi) {
                    for r in 3 * i..3 * i + 3 {
                        flat[c_s + r] += v[r] * dx_ds;
                        flat[c_c + r] += v[r] * dx_dc;
                    }
                }
            }
        }
    }

    /// The one-term HBM state for the linear response at a frozen amplitude: `q = Re(Z e^{iwt})`
    /// gives `q_s = -Im Z`, `q_c = Re Z`. Used for start guesses.
    pub fn state_from_complex(&self, z: &[nalgebra::Complex<f64>]) -> DVector<f64> {
        let mut xi = DVector::zeros(self.dim());
        for (i, zi) in z.iter().enumerate() {
            xi[3 * i + 1] = -zi.im;
            xi[3 * i + 2] = zi.re;
        }
        xi
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::reference::paper_system;
    use crate::model::system::{ForceOn, SystemKind};
    use crate::model::table::MountKind;

    #[test]
    fn each_row_of_every_d_k_has_one_nonzero_entry_at_most() {
        // apply_all_into relies on it: a row's product is its one entry's.
        for k in 0..12 {
            for row in d_matrix(k) {
                assert!(row.iter().filter(|v| **v != 0.0).count() <= 1, "D_{k}: {row:?}");
            }
        }
    }

    #[test]
    fn linearise_into_on_reused_buffers_equals_a_fresh_linearisation() {
        for system in systems() {
            let p = HbmProblem::new(&system, 150.0);
            let (mut out, mut scratch) = (Linearisation::zeros(p.dim()), HbmScratch::default());
            for (w, x) in [(40.0, 1e-4), (90.0, 3e-4), (12.0, 2e-5)] {
                let xi = DVector::from_fn(p.dim(), |i, _| x * (1.0 + i as f64).cos());
                p.linearise_into(&xi, w, &mut out, &mut scratch);
                let fresh = p.linearise(&xi, w);
                assert_eq!(out.residual, fresh.residual);
                assert_eq!(out.d_xi, fresh.d_xi);
                assert_eq!(out.d_w, fresh.d_w);
                let r = p.residual(&xi, w);
                assert!((&r - &fresh.residual).amax() <= 1e-15 * r.amax());
            }
        }
    }

    fn systems() -> Vec<System> {
        let mut v = Vec::new();
        for kind in [MountKind::InertiaTrack, MountKind::FreeDecoupler] {
            v.push(paper_system(SystemKind::A, kind, 3, ForceOn::Engine));
            for f in [ForceOn::Engine, ForceOn::Chassis] {
                v.push(paper_system(SystemKind::B, kind, 3, f));
            }
        }
        v
    }

    #[test]
    fn jacobians_match_finite_differences() {
        for sys in systems() {
            let p = HbmProblem::new(&sys, 150.0);
            let m = p.dim();
            let xi = DVector::from_fn(m, |i, _| {
                let scale =
                    if sys.variables[i / 3].kind == crate::model::system::VariableKind::Force { 300.0 } else { 6e-4 };
                scale * (0.3 + ((i * 7919) % 13) as f64 / 13.0) * if i % 2 == 0 { 1.0 } else { -1.0 }
            });
            let w = 2.0 * std::f64::consts::PI * 12.0;
            let lin = p.linearise(&xi, w);
            for j in 0..m {
                let h = 1e-6 * xi[j].abs().max(1e-9);
                let mut xp = xi.clone();
                let mut xm = xi.clone();
                xp[j] += h;
                xm[j] -= h;
                let fd = (p.residual(&xp, w) - p.residual(&xm, w)) / (2.0 * h);
                let col = lin.d_xi.column(j);
                let err = (&fd - col).norm();
                assert!(err <= 1e-6 * fd.norm().max(1e-3), "{}: column {j}: {err} vs {}", sys.name, fd.norm());
            }
            let hw = 1e-5 * w;
            let fd = (p.residual(&xi, w + hw) - p.residual(&xi, w - hw)) / (2.0 * hw);
            assert!((&fd - &lin.d_w).norm() <= 1e-7 * fd.norm(), "{}: d/dw", sys.name);
            assert!((&lin.residual - p.residual(&xi, w)).norm() == 0.0);
        }
    }

    #[test]
    fn the_jacobian_structure_holds_every_nonzero() {
        for sys in systems() {
            let p = HbmProblem::new(&sys, 150.0);
            let structure = p.jacobian_structure();
            let xi =
                DVector::from_fn(p.dim(), |i, _| 1e-4 * (1.0 + i as f64).sin() * if i % 3 == 0 { 1e5 } else { 1.0 });
            let lin = p.linearise(&xi, 2.0 * std::f64::consts::PI * 7.3);
            let mut nonzeros = 0;
            for c in 0..p.dim() {
                for r in 0..p.dim() {
                    if lin.d_xi[(r, c)] != 0.0 {
                        nonzeros += 1;
                        assert!(structure[c].contains(&r), "{}: ({r}, {c}) = {}", sys.name, lin.d_xi[(r, c)]);
                    }
                }
            }
            assert!(nonzeros > p.dim(), "{}: a Jacobian to test", sys.name);
        }
    }

    #[test]
    fn structured_scratch_on_a_reused_buffer_equals_a_fresh_linearisation() {
        for sys in systems() {
            let p = HbmProblem::new(&sys, 150.0);
            let (mut lin, mut scratch) = (Linearisation::zeros(p.dim()), HbmScratch::structured(&p));
            for step in 0..4 {
                let xi = DVector::from_fn(p.dim(), |i, _| 1e-4 * (1.0 + (i + 3 * step) as f64).sin());
                let w = 2.0 * std::f64::consts::PI * (3.0 + step as f64);
                p.linearise_into(&xi, w, &mut lin, &mut scratch);
                let fresh = p.linearise(&xi, w);
                assert_eq!((&lin.residual, &lin.d_xi, &lin.d_w), (&fresh.residual, &fresh.d_xi, &fresh.d_w));
            }
        }
    }

    #[test]
    fn sparse_path_equals_the_dense_one_to_the_bit() {
        for sys in systems() {
            let p = HbmProblem::new(&sys, 150.0);
            let xi =
                DVector::from_fn(p.dim(), |i, _| 1e-4 * (1.0 + i as f64).sin() * if i % 3 == 0 { 1e5 } else { 1.0 });
            let w = 2.0 * std::f64::consts::PI * 7.3;
            let (a, da) = p.coefficient_matrices_at(&p.mount_amplitudes_pp(&xi));
            let lin = p.linearise(&xi, w);
            assert_eq!(lin.residual, p.apply(&a, &xi, w, false) - &p.phi, "{}", sys.name);
            assert_eq!(lin.d_w, p.apply(&a, &xi, w, true), "{}", sys.name);
            let sparse = p.apply_sparse(&p.sparse_coefficients(&p.mount_amplitudes_pp(&xi)), &xi, w, (true, false));
            assert_eq!(sparse, p.apply(&da, &xi, w, false), "{}", sys.name);
        }
    }

    #[test]
    fn d_matrices_are_time_derivatives() {
        // D_2 = D_1^2, D_3 = D_1^3 on the harmonic part.
        let mul = |a: [[f64; 3]; 3], b: [[f64; 3]; 3]| {
            let mut c = [[0.0; 3]; 3];
            for i in 0..3 {
                for j in 0..3 {
                    for k in 0..3 {
                        c[i][j] += a[i][k] * b[k][j];
                    }
                }
            }
            c
        };
        assert_eq!(mul(d_matrix(1), d_matrix(1)), d_matrix(2));
        assert_eq!(mul(d_matrix(2), d_matrix(1)), d_matrix(3));
    }
}
