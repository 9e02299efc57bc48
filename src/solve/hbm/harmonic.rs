//! The corrector's system over the harmonic unknowns alone, straight from the coefficients:
//! the scaled residual and the scaled `J^T` of `rho(xi, w)` over `[q_s, q_c]` of every
//! variable (and `w`), while every mean is exactly zero.
//!
//! [`HbmProblem::linearise_into`] builds the whole `3n x 3n` Jacobian, which the corrector then
//! scans for the means' decoupling and copies, scaled, over the harmonic unknowns. With the
//! means zero and every number finite, the decoupling is certain (the means' rows and columns
//! hold exact zeros: `D_k` never couples a mean to a harmonic, and the amplitude terms of a
//! mean row are products with that row's `sum_k w^k (A_k' (x) D_k) xi`, a sum of products
//! with the zero means), so this kernel writes the kept entries only, each the very same sum
//! in the very same order as the whole path makes it (the same bits, tested): per block
//! `(i, j)`, `sum_k w^k A_k[i][j] D_k` in increasing `k`, then the row's amplitude term.

use super::HbmProblem;

/// One nonzero entry of an `A_k`: its place (row `i`, column `j`, block `i n + j`), `k`,
/// `D_k`'s harmonic part ([`d_sign`]), and whether it varies with its mount's amplitude.
#[derive(Clone, Debug)]
struct Entry {
    k: usize,
    i: usize,
    j: usize,
    block: usize,
    odd: bool,
    sign: f64,
    varies: bool,
}

/// A varying entry's polynomial: its coefficients `coeffs[start..start + len]` (lowest power
/// first), the mount whose amplitude it takes and its entry's index.
#[derive(Clone, Debug)]
struct Varying {
    entry: usize,
    start: usize,
    len: usize,
    mount: usize,
}

/// The kept unknowns' scaled system of one problem, and the buffers it fills on the way.
#[derive(Clone, Debug)]
pub struct HarmonicKernel {
    n: usize,
    /// In the order of [`HbmProblem`]'s pattern (`k`, then column, then row): the order of
    /// the whole path's sums.
    entries: Vec<Entry>,
    varying: Vec<Varying>,
    coeffs: Vec<f64>,
    /// Whether every constant entry is finite (else the kernel never serves).
    constants_finite: bool,
    /// Each mount's nonzero selector weights `(j, b)`, and a buffer beside each for
    /// `(dX/dq_s, dX/dq_c)` of variable `j` (`2 s / h b`, `2 c / h b`).
    selectors: Vec<Vec<(usize, f64)>>,
    slopes: Vec<Vec<(f64, f64)>>,
    row_mount: Vec<usize>,
    /// The force's sine and cosine rows.
    phi: Vec<(f64, f64)>,
    /// Buffers: each mount's `(s, c, hypot, X)`, each entry's value and derivative, `w^k` and
    /// `k w^(k-1)`, the blocks' `(alpha, beta)` (`sum_k w^k A_k D_k` is
    /// `[[alpha, -beta], [beta, alpha]]` on the harmonics), and by row the sine and cosine
    /// parts of `y`, `y_w` and `v = sum_k w^k (A_k' (x) D_k) xi`.
    harmonics: Vec<(f64, f64, f64, f64)>,
    values: Vec<(f64, f64)>,
    powers: Vec<(f64, f64)>,
    blocks: Vec<(f64, f64)>,
    rows: Vec<[f64; 6]>,
}

/// `D_k`'s harmonic part: `+-I` for even `k` (`sign`), `+-[[0, -1], [1, 0]]` for odd `k`.
fn d_sign(k: usize) -> (bool, f64) {
    (k % 2 == 1, if k % 4 < 2 { 1.0 } else { -1.0 })
}

impl HarmonicKernel {
    pub fn new(problem: &HbmProblem) -> Self {
        let system = problem.system;
        let n = system.dim();
        let (mut coeffs, mut varying, mut values) = (Vec::new(), Vec::new(), Vec::new());
        let mut entries = Vec::new();
        for (index, (&(k, i, j), &(poly, mount))) in problem.pattern.iter().zip(&problem.entries).enumerate() {
            let (odd, sign) = d_sign(k);
            let varies = poly.coeffs.len() > 1;
            entries.push(Entry { k, i, j, block: i * n + j, odd, sign, varies });
            // A constant's Horner value is itself and its derivative zero, at any finite X.
            values.push((poly.coeffs[0], 0.0));
            if varies {
                varying.push(Varying { entry: index, start: coeffs.len(), len: poly.coeffs.len(), mount });
                coeffs.extend_from_slice(&poly.coeffs);
            }
        }
        let constants_finite = entries.iter().zip(&values).all(|(e, v)| e.varies || v.0.is_finite());
        let selectors: Vec<Vec<(usize, f64)>> = system
            .mounts
            .iter()
            .map(|m| m.selector.iter().enumerate().filter(|(_, &b)| b != 0.0).map(|(j, &b)| (j, b)).collect())
            .collect();
        HarmonicKernel {
            n,
            entries,
            varying,
            coeffs,
            constants_finite,
            slopes: selectors.iter().map(|sel| vec![(0.0, 0.0); sel.len()]).collect(),
            selectors,
            row_mount: system.row_mount.clone(),
            phi: (0..n).map(|i| (problem.phi[3 * i + 1], problem.phi[3 * i + 2])).collect(),
            harmonics: vec![(0.0, 0.0, 0.0, 0.0); system.mounts.len()],
            values,
            powers: vec![(0.0, 0.0); system.order() + 1],
            blocks: vec![(0.0, 0.0); n * n],
            rows: vec![[0.0; 6]; n],
        }
    }

    /// The scaled residual `res[p] = rho[r] rows[r]` and the scaled `J^T`,
    /// `jt[p (2n + 1) + q] = (d rho[r] / d xi[c]) sx[c] rows[r]` (`jt[p (2n + 1) + 2n]`: the
    /// `w` column, times `sw`), over the harmonic unknowns `r = 3 i + 1 + p % 2` of equation
    /// `p = 2 i + ..` and `c` of unknown `q` alike, at a state `xi` whose means are zero.
    /// `false` (nothing meant) where a number is not finite: the whole path then decides.
    ///
    /// Long: one pass that must make every sum in the whole path's order (amplitudes,
    /// coefficients, the entries' terms, then each row's amplitude terms and scaling); split,
    /// its buffers would be handed from piece to piece for no gain in reading.
    pub fn scaled_system_into(
        &mut self,
        (xi, w): (&[f64], f64),
        (sx, sw, rows): (&[f64], f64, &[f64]),
        (jt, res): (&mut [f64], &mut [f64]),
    ) -> bool {
        let n = self.n;
        if !xi.iter().all(|x| x.is_finite()) || !w.is_finite() {
            return false;
        }
        // Each mount's amplitude: the fold of HbmProblem::harmonic (a zero weight adds an
        // exact zero to a finite sum, so it is left out).
        for (h, sel) in self.harmonics.iter_mut().zip(&self.selectors) {
            let (mut s, mut c) = (0.0, 0.0);
            for &(j, b) in sel {
                s += b * xi[3 * j + 1];
                c += b * xi[3 * j + 2];
            }
            let hyp = s.hypot(c);
            *h = (s, c, hyp, 2.0 * hyp);
        }
        // The amplitudes' slopes, once per mount (the same products linearise_into makes per row).
        for ((slopes, sel), &(s, c, h, _)) in self.slopes.iter_mut().zip(&self.selectors).zip(&self.harmonics) {
            if h > 0.0 {
                for (slope, &(_, b)) in slopes.iter_mut().zip(sel) {
                    *slope = (2.0 * s / h * b, 2.0 * c / h * b);
                }
            }
        }
        // Values and derivatives by Horner (Poly::eval_with_derivative); `x * 0` is zero
        // exactly when `x` is finite.
        let mut finite = 0.0;
        for e in &self.varying {
            let x = self.harmonics[e.mount].3;
            let (mut p, mut dp) = (0.0, 0.0);
            for &c in self.coeffs[e.start..e.start + e.len].iter().rev() {
                dp = dp * x + p;
                p = p * x + c;
            }
            finite += p * 0.0 + dp * 0.0;
            self.values[e.entry] = (p, dp);
        }
        if finite != 0.0 || !self.constants_finite {
            return false;
        }
        for (k, pw) in self.powers.iter_mut().enumerate() {
            *pw = (w.powi(k as i32), if k == 0 { 0.0 } else { k as f64 * w.powi(k as i32 - 1) });
        }
        self.blocks.fill((0.0, 0.0));
        self.rows.fill([0.0; 6]);
        // HbmProblem::apply_all_into and linearise_into's assembly, over the harmonic rows:
        // each sum gets the same terms in the same order (an exact zero skipped there is added
        // here, which changes no finite sum that starts at +0).
        for (e, &(v, dv)) in self.entries.iter().zip(&self.values) {
            let (wk, wk_w) = self.powers[e.k];
            let a0 = v * wk;
            let (qs, qc) = (xi[3 * e.j + 1], xi[3 * e.j + 2]);
            let (dq_s, dq_c) = if e.odd { (-e.sign * qc, e.sign * qs) } else { (e.sign * qs, e.sign * qc) };
            let row = &mut self.rows[e.i];
            row[0] += a0 * dq_s;
            row[1] += a0 * dq_c;
            if e.k > 0 {
                let a_w = v * wk_w;
                row[2] += a_w * dq_s;
                row[3] += a_w * dq_c;
            }
            // A constant's `dv` is zero: its terms of `v` are exact zeros.
            if e.varies {
                let a_d = dv * wk;
                row[4] += a_d * dq_s;
                row[5] += a_d * dq_c;
            }
            let block = &mut self.blocks[e.block];
            if e.odd {
                block.1 += a0 * e.sign;
            } else {
                block.0 += a0 * e.sign;
            }
        }
        let m2 = 2 * n;
        let stride = m2 + 1;
        for i in 0..n {
            let row = self.rows[i];
            let (p_s, p_c) = (2 * i, 2 * i + 1);
            // Columns p_s and p_c of J^T: row i's sine and cosine equations. `0 - beta`, not
            // `-beta`: an entry no term reached is +0 on the whole path.
            let (col_s, col_c) = jt[p_s * stride..(p_c + 1) * stride].split_at_mut(stride);
            for j in 0..n {
                let (alpha, beta) = self.blocks[i * n + j];
                (col_s[2 * j], col_s[2 * j + 1]) = (alpha, 0.0 - beta);
                (col_c[2 * j], col_c[2 * j + 1]) = (beta, alpha);
            }
            // The amplitude terms of row i's mount, after the block's sum.
            let mi = self.row_mount[i];
            if self.harmonics[mi].2 > 0.0 {
                for (&(j, _), &(dx_ds, dx_dc)) in self.selectors[mi].iter().zip(&self.slopes[mi]) {
                    col_s[2 * j] += row[4] * dx_ds;
                    col_s[2 * j + 1] += row[4] * dx_dc;
                    col_c[2 * j] += row[5] * dx_ds;
                    col_c[2 * j + 1] += row[5] * dx_dc;
                }
            }
            let (phi_s, phi_c) = self.phi[i];
            for (col, p, r, y, y_w, phi) in
                [(col_s, p_s, 3 * i + 1, row[0], row[2], phi_s), (col_c, p_c, 3 * i + 2, row[1], row[3], phi_c)]
            {
                let rs = rows[r];
                for j in 0..n {
                    col[2 * j] = col[2 * j] * sx[3 * j + 1] * rs;
                    col[2 * j + 1] = col[2 * j + 1] * sx[3 * j + 2] * rs;
                }
                col[m2] = y_w * sw * rs;
                res[p] = (y - phi) * rs;
            }
        }
        true
    }
}
