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

/// One nonzero entry of an `A_k`: its row `i`, `k`, the flat index `slot` of the block sum it
/// adds to (`2 (i n + j)` for `alpha`, `+ 1` for `beta`) with `D_k`'s harmonic sign
/// ([`d_sign`]), and the two components of `D_k q_j` it multiplies: `sign_s xi[from_s]` and
/// `sign_c xi[from_c]` (for even `k` `(sign q_s, sign q_c)`, for odd `k` `(-sign q_c, sign q_s)`:
/// products with `+-1`, exact).
#[derive(Clone, Debug)]
struct Entry {
    k: usize,
    i: usize,
    slot: usize,
    sign: f64,
    from_s: usize,
    sign_s: f64,
    from_c: usize,
    sign_c: f64,
}

/// A varying entry's polynomial: its coefficients `coeffs[start..start + len]` (lowest power
/// first), the mount whose amplitude it takes and its entry's index; or, where an earlier
/// varying entry of the same mount has exactly these coefficients or exactly their negatives
/// (system B's `-p` beside `p`), that entry's index in `varying` and the sign: Horner's sums of
/// negated coefficients are the negated sums (rounding to nearest is symmetric), up to the
/// sign of an exact zero, which no sum the values enter can tell (each starts at `+0`).
#[derive(Clone, Debug)]
struct Varying {
    entry: usize,
    start: usize,
    len: usize,
    mount: usize,
    same_as: Option<(usize, f64)>,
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
    /// Each mount's nonzero selector weights `(j, b)`.
    selectors: Vec<Vec<(usize, f64)>>,
    row_mount: Vec<usize>,
    /// The force's sine and cosine rows.
    phi: Vec<(f64, f64)>,
    /// Each mount's `(dX/dq_s, dX/dq_c)` of variable `j` (`2 s / h b`, `2 c / h b`; `(0, 0)`
    /// where the mount does not see it), and whether it sees it.
    dense_slopes: Vec<Vec<(f64, f64)>>,
    sees: Vec<Vec<bool>>,
    /// Buffers: each mount's `(s, c, hypot, X)`, each entry's value and derivative, `w^k` and
    /// `k w^(k-1)`, the blocks' `alpha, beta` interleaved (`sum_k w^k A_k D_k` is
    /// `[[alpha, -beta], [beta, alpha]]` on the harmonics), and by row the sine and cosine
    /// parts of `y`, `y_w` and `v = sum_k w^k (A_k' (x) D_k) xi`.
    harmonics: Vec<(f64, f64, f64, f64)>,
    values: Vec<(f64, f64)>,
    powers: Vec<(f64, f64)>,
    blocks: Vec<f64>,
    rows: Vec<[f64; 6]>,
}

/// `w^k` exactly as `f64::powi` gives it (compiler-builtins' `__powidf2`: square and multiply
/// from the lowest bit, `1 * w` exact), without the call.
#[inline(always)]
fn powi_bits(w: f64, k: usize) -> f64 {
    let (mut r, mut a, mut e) = (1.0, w, k);
    loop {
        if e & 1 == 1 {
            r *= a;
        }
        e >>= 1;
        if e == 0 {
            return r;
        }
        a *= a;
    }
}

/// `D_k`'s harmonic part: `+-I` for even `k` (`sign`), `+-[[0, -1], [1, 0]]` for odd `k`.
fn d_sign(k: usize) -> (bool, f64) {
    (k % 2 == 1, if k % 4 < 2 { 1.0 } else { -1.0 })
}

impl HarmonicKernel {
    pub fn new(problem: &HbmProblem) -> Self {
        let system = problem.system;
        let n = system.dim();
        let (mut coeffs, mut varying, mut values) = (Vec::new(), Vec::<Varying>::new(), Vec::new());
        let mut entries = Vec::new();
        let mut constants_finite = true;
        for (index, (&(k, i, j), &(poly, mount))) in problem.pattern.iter().zip(&problem.entries).enumerate() {
            let (odd, sign) = d_sign(k);
            let ((from_s, sign_s), (from_c, sign_c)) =
                if odd { ((3 * j + 2, -sign), (3 * j + 1, sign)) } else { ((3 * j + 1, sign), (3 * j + 2, sign)) };
            let slot = 2 * (i * n + j) + usize::from(odd);
            entries.push(Entry { k, i, slot, sign, from_s, sign_s, from_c, sign_c });
            // A constant's Horner value is itself and its derivative zero, at any finite X.
            values.push((poly.coeffs[0], 0.0));
            if poly.coeffs.len() > 1 {
                let bits = |c: &[f64], sign: f64| c.iter().map(|x| (sign * x).to_bits()).collect::<Vec<_>>();
                let mine = bits(&poly.coeffs, 1.0);
                let same_as = varying.iter().enumerate().find_map(|(v, e)| {
                    let theirs = &coeffs[e.start..e.start + e.len];
                    let source = e.same_as.is_none() && e.mount == mount;
                    [1.0, -1.0].into_iter().find(|&sign| source && bits(theirs, sign) == mine).map(|sign| (v, sign))
                });
                varying.push(Varying { entry: index, start: coeffs.len(), len: poly.coeffs.len(), mount, same_as });
                coeffs.extend_from_slice(&poly.coeffs);
            } else {
                constants_finite &= poly.coeffs[0].is_finite();
            }
        }
        let selectors: Vec<Vec<(usize, f64)>> = system
            .mounts
            .iter()
            .map(|m| m.selector.iter().enumerate().filter(|(_, &b)| b != 0.0).map(|(j, &b)| (j, b)).collect())
            .collect();
        let sees = selectors
            .iter()
            .map(|sel| {
                let mut sees = vec![false; n];
                sel.iter().for_each(|&(j, _)| sees[j] = true);
                sees
            })
            .collect();
        HarmonicKernel {
            n,
            entries,
            varying,
            coeffs,
            constants_finite,
            dense_slopes: vec![vec![(0.0, 0.0); n]; selectors.len()],
            sees,
            selectors,
            row_mount: system.row_mount.clone(),
            phi: (0..n).map(|i| (problem.phi[3 * i + 1], problem.phi[3 * i + 2])).collect(),
            harmonics: vec![(0.0, 0.0, 0.0, 0.0); system.mounts.len()],
            values,
            powers: vec![(0.0, 0.0); system.order() + 1],
            blocks: vec![0.0; 2 * n * n],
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
        // The amplitudes' slopes, once per mount (the same products linearise_into makes per
        // row), by variable.
        for ((slopes, sel), &(s, c, h, _)) in self.dense_slopes.iter_mut().zip(&self.selectors).zip(&self.harmonics) {
            if h > 0.0 {
                for &(j, b) in sel {
                    slopes[j] = (2.0 * s / h * b, 2.0 * c / h * b);
                }
            }
        }
        // Values and derivatives by Horner (Poly::eval_with_derivative); `x * 0` is zero
        // exactly when `x` is finite.
        let mut finite = 0.0;
        for e in &self.varying {
            if let Some((source, sign)) = e.same_as {
                let (p, dp) = self.values[self.varying[source].entry];
                self.values[e.entry] = (sign * p, sign * dp);
                continue;
            }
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
            *pw = (powi_bits(w, k), if k == 0 { 0.0 } else { k as f64 * powi_bits(w, k - 1) });
        }
        // Finite powers make every term added below that the whole path skips an exact zero.
        if !self.powers.iter().all(|(p, dp)| p.is_finite() && dp.is_finite()) {
            return false;
        }
        self.blocks.fill(0.0);
        self.rows.fill([0.0; 6]);
        // HbmProblem::apply_all_into and linearise_into's assembly, over the harmonic rows:
        // each sum gets the same terms in the same order (an exact zero skipped there is added
        // here, which changes no finite sum that starts at +0: a constant's `dv` is zero, and
        // so is `k w^(k-1)` at `k = 0`).
        for (e, &(v, dv)) in self.entries.iter().zip(&self.values) {
            let (wk, wk_w) = self.powers[e.k];
            let (a0, a_w, a_d) = (v * wk, v * wk_w, dv * wk);
            let (dq_s, dq_c) = (e.sign_s * xi[e.from_s], e.sign_c * xi[e.from_c]);
            let row = &mut self.rows[e.i];
            row[0] += a0 * dq_s;
            row[1] += a0 * dq_c;
            row[2] += a_w * dq_s;
            row[3] += a_w * dq_c;
            row[4] += a_d * dq_s;
            row[5] += a_d * dq_c;
            self.blocks[e.slot] += a0 * e.sign;
        }
        let m2 = 2 * n;
        let stride = m2 + 1;
        for i in 0..n {
            let row = self.rows[i];
            let (p_s, p_c) = (2 * i, 2 * i + 1);
            let (rs, rc) = (rows[3 * i + 1], rows[3 * i + 2]);
            // Columns p_s and p_c of J^T: row i's sine and cosine equations, entry by entry:
            // the block's sum (`0 - beta`, not `-beta`: an entry no term reached is +0 on the
            // whole path), then the amplitude term of row i's mount where it sees variable
            // j, then the scales.
            let (col_s, col_c) = jt[p_s * stride..(p_c + 1) * stride].split_at_mut(stride);
            let mi = self.row_mount[i];
            let amplitude = self.harmonics[mi].2 > 0.0;
            let (slopes, sees) = (&self.dense_slopes[mi], &self.sees[mi]);
            for j in 0..n {
                let (alpha, beta) = (self.blocks[2 * (i * n + j)], self.blocks[2 * (i * n + j) + 1]);
                let (mut ss, mut sc, mut cs, mut cc) = (alpha, 0.0 - beta, beta, alpha);
                if amplitude && sees[j] {
                    let (dx_ds, dx_dc) = slopes[j];
                    ss += row[4] * dx_ds;
                    sc += row[4] * dx_dc;
                    cs += row[5] * dx_ds;
                    cc += row[5] * dx_dc;
                }
                let (sx_s, sx_c) = (sx[3 * j + 1], sx[3 * j + 2]);
                (col_s[2 * j], col_s[2 * j + 1]) = (ss * sx_s * rs, sc * sx_c * rs);
                (col_c[2 * j], col_c[2 * j + 1]) = (cs * sx_s * rc, cc * sx_c * rc);
            }
            let (phi_s, phi_c) = self.phi[i];
            col_s[m2] = row[2] * sw * rs;
            col_c[m2] = row[3] * sw * rc;
            res[p_s] = (row[0] - phi_s) * rs;
            res[p_c] = (row[1] - phi_c) * rc;
        }
        true
    }
}
