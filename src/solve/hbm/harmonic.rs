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
//!
//! Every sum belongs to one row `i` (its block sums and its `y`, `y_w`, `v`), so the entries
//! are taken row by row, each row's in the whole path's order (`k`, then column): the same
//! sums, with the row's six running sums in registers and its blocks in a small buffer that
//! its columns of `J^T` are written from at once.

use super::HbmProblem;
use crate::solve::modulus::magnitude;

/// The largest `k` + 1 the kernel serves (`w^k` in a fixed table: no bounds check per entry).
const POWERS: usize = 8;
/// The table sizes for variables `j < 32` (the corrector takes the kernel for `n < 12`):
/// `D_k q_j` by `j` and `k mod 4`, and a row's blocks by `j + 32 (k odd)`; indices are masked
/// into them.
const SIGNED: usize = 128;
const ROW_BLOCKS: usize = 64;
/// The most variables the fixed tables hold.
const MAX_VARIABLES: usize = 32;

/// One nonzero entry of an `A_k`, in row order: `k`, the index `signed` of `D_k q_j` in the
/// table of signed harmonics (`4 j + k mod 4`: for even `k` `(sign q_s, sign q_c)`, for odd
/// `k` `(-sign q_c, sign q_s)`, `sign` = [`d_sign`]'s: products with `+-1`, exact), the place
/// `block` of the block sum it adds to in its row (`j` for `alpha`, `j + MAX_VARIABLES` for
/// `beta`: apart, so that the row's output loads each as the one number an entry stored,
/// forwarded from the store; the two as neighbours were loaded at once, which waits for both
/// stores to reach the cache) and that sign, and the buffer of its value.
#[derive(Clone, Debug)]
struct Entry {
    k: usize,
    signed: usize,
    block: usize,
    sign: f64,
    /// The entry's value and derivative in `X` at the current amplitude.
    value: (f64, f64),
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

/// A varying entry whose polynomial an earlier varying entry of the same mount, `source` (its
/// index in `entries`), has exactly, or exactly negated (`sign`; system B's `-p` beside `p`):
/// Horner's sums of negated coefficients are the negated sums (rounding to nearest is
/// symmetric), up to the sign of an exact zero, which no sum the values enter can tell (each
/// starts at `+0`). Its value is the source's times `sign`, made after every source's.
#[derive(Clone, Debug)]
struct Copied {
    entry: usize,
    source: usize,
    sign: f64,
}

/// The kept unknowns' scaled system of one problem, and the buffers it fills on the way.
#[derive(Clone, Debug)]
pub struct HarmonicKernel {
    n: usize,
    /// Grouped by row (`row_ends[i]` ends row `i`'s), each row's in the order of
    /// [`HbmProblem`]'s pattern (`k`, then column): the order of the whole path's sums.
    entries: Vec<Entry>,
    row_ends: Vec<usize>,
    varying: Vec<Varying>,
    copied: Vec<Copied>,
    coeffs: Vec<f64>,
    /// Whether the kernel serves: every constant entry finite, `n` and the order within its
    /// tables (else it never serves and the whole path decides).
    serves: bool,
    /// Each mount's nonzero selector weights `(j, b)`.
    selectors: Vec<Vec<(usize, f64)>>,
    row_mount: Vec<usize>,
    /// The force's sine and cosine rows.
    phi: Vec<(f64, f64)>,
    /// Each mount's `(dX/dq_s, dX/dq_c)` of variable `j` (`2 s / h b`, `2 c / h b`; `(0, 0)`
    /// where the mount does not see it), and whether it sees it.
    dense_slopes: Vec<[(f64, f64); MAX_VARIABLES]>,
    sees: Vec<[bool; MAX_VARIABLES]>,
    /// The largest `k` of the `A_k`.
    order: usize,
    /// Buffers: each mount's `(s, c, |s + i c|, X)`, `D_k q_j` by `4 j + k mod 4`, each
    /// variable's scales of `q_s` and `q_c`, and a row's block sums (zero between rows: each
    /// is reset as it is read).
    harmonics: Vec<(f64, f64, f64, f64)>,
    signed: [[f64; 2]; SIGNED],
    scale_pairs: [(f64, f64); MAX_VARIABLES],
    row_blocks: [f64; ROW_BLOCKS],
}

/// `(w^k, k w^(k-1))` for every `k < POWERS`, each power exactly as `f64::powi` gives it
/// (compiler-builtins' `__powidf2`: square and multiply from the lowest bit of `k`, `r = 1`
/// times the first factor exact): the same products, straight-line, without the calls or the
/// loop over `k`'s bits. For `k = 7`, say: `r = 1 w`, then `r = w (w w)`, then
/// `r = (w w^2) ((w w) (w w))`.
#[inline(always)]
fn powers_of(w: f64) -> [(f64, f64); POWERS] {
    let (w2, w3) = (w * w, w * (w * w));
    let w4 = w2 * w2;
    let p = [1.0, w, w2, w3, w4, w * w4, w2 * w4, w3 * w4];
    let mut out = [(1.0, 0.0); POWERS];
    for k in 1..POWERS {
        out[k] = (p[k], k as f64 * p[k - 1]);
    }
    out
}

/// `D_k`'s harmonic part: `+-I` for even `k` (`sign`), `+-[[0, -1], [1, 0]]` for odd `k`.
fn d_sign(k: usize) -> (bool, f64) {
    (k % 2 == 1, if k % 4 < 2 { 1.0 } else { -1.0 })
}

impl HarmonicKernel {
    pub fn new(problem: &HbmProblem) -> Self {
        let system = problem.system;
        let n = system.dim();
        // The pattern's entries, stably grouped by row: each row keeps the pattern's order.
        let mut by_row: Vec<usize> = (0..problem.pattern.len()).collect();
        by_row.sort_by_key(|&e| problem.pattern[e].1);
        let mut place = vec![0; by_row.len()];
        for (new, &old) in by_row.iter().enumerate() {
            place[old] = new;
        }
        let (mut coeffs, mut varying, mut copied) = (Vec::new(), Vec::<Varying>::new(), Vec::new());
        let mut entries = Vec::with_capacity(by_row.len());
        let mut row_ends = vec![0; n];
        let mut serves = n <= MAX_VARIABLES && system.order() < POWERS;
        for &old in &by_row {
            let (k, i, j) = problem.pattern[old];
            let (odd, sign) = d_sign(k);
            let block = j % MAX_VARIABLES + MAX_VARIABLES * usize::from(odd);
            entries.push(Entry { k, signed: 4 * j + k % 4, block, sign, value: (0.0, 0.0) });
            row_ends[i] = entries.len();
        }
        // Rows without entries end where the row before them does.
        for i in 1..n {
            row_ends[i] = row_ends[i].max(row_ends[i - 1]);
        }
        // The varying entries in the pattern's order (a copy after its source).
        for (old, &(poly, mount)) in problem.entries.iter().enumerate() {
            let index = place[old];
            // A constant's Horner value is itself and its derivative zero, at any finite X.
            entries[index].value = (poly.coeffs[0], 0.0);
            if poly.coeffs.len() > 1 {
                let bits = |c: &[f64], sign: f64| c.iter().map(|x| (sign * x).to_bits()).collect::<Vec<_>>();
                let mine = bits(&poly.coeffs, 1.0);
                let same_as = varying.iter().filter(|e| e.mount == mount).find_map(|e| {
                    let theirs = &coeffs[e.start..e.start + e.len];
                    [1.0, -1.0].into_iter().find(|&sign| bits(theirs, sign) == mine).map(|sign| (e.entry, sign))
                });
                match same_as {
                    Some((source, sign)) => copied.push(Copied { entry: index, source, sign }),
                    None => {
                        varying.push(Varying { entry: index, start: coeffs.len(), len: poly.coeffs.len(), mount });
                        coeffs.extend_from_slice(&poly.coeffs);
                    }
                }
            } else {
                serves &= poly.coeffs[0].is_finite();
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
                let mut sees = [false; MAX_VARIABLES];
                sel.iter().filter(|&&(j, _)| j < MAX_VARIABLES).for_each(|&(j, _)| sees[j] = true);
                sees
            })
            .collect();
        HarmonicKernel {
            n,
            entries,
            row_ends,
            varying,
            copied,
            coeffs,
            serves,
            dense_slopes: vec![[(0.0, 0.0); MAX_VARIABLES]; selectors.len()],
            sees,
            selectors,
            row_mount: system.row_mount.clone(),
            phi: (0..n).map(|i| (problem.phi[3 * i + 1], problem.phi[3 * i + 2])).collect(),
            order: system.order(),
            harmonics: vec![(0.0, 0.0, 0.0, 0.0); system.mounts.len()],
            signed: [[0.0; 2]; SIGNED],
            scale_pairs: [(0.0, 0.0); MAX_VARIABLES],
            row_blocks: [0.0; ROW_BLOCKS],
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
        if !self.serves || !w.is_finite() {
            return false;
        }
        let (m2, stride) = (2 * n, 2 * n + 1);
        assert!(xi.len() == 3 * n && rows.len() >= 3 * n && jt.len() >= n * 2 * stride && res.len() >= m2);
        // D_k q_j by variable and k mod 4 (see Entry): the same products with +-1. The
        // tables' indices are masked (`j < n <= MAX_VARIABLES`: the masks change none), so
        // that the compiler knows them in range. On the way, whether every entry of `xi` is
        // finite: `x * 0` is zero exactly when `x` is.
        let mut infinite = 0.0;
        for (j, q) in xi.chunks_exact(3).enumerate() {
            let (s, c) = (q[1], q[2]);
            infinite += q[0] * 0.0 + s * 0.0 + c * 0.0;
            let d = 4 * (j % MAX_VARIABLES);
            self.signed[d] = [1.0 * s, 1.0 * c];
            self.signed[d + 1] = [-1.0 * c, 1.0 * s];
            self.signed[d + 2] = [-1.0 * s, -1.0 * c];
            self.signed[d + 3] = [1.0 * c, -1.0 * s];
            // The variables' scales of q_s and q_c, in a table like the slopes'.
            self.scale_pairs[j % MAX_VARIABLES] = (sx[3 * j + 1], sx[3 * j + 2]);
        }
        if infinite != 0.0 {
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
            let hyp = magnitude(s, c);
            *h = (s, c, hyp, 2.0 * hyp);
        }
        // The amplitudes' slopes, once per mount (the same products linearise_into makes per
        // row), by variable.
        for ((slopes, sel), &(s, c, h, _)) in self.dense_slopes.iter_mut().zip(&self.selectors).zip(&self.harmonics) {
            if h > 0.0 {
                for &(j, b) in sel {
                    slopes[j % MAX_VARIABLES] = (2.0 * s / h * b, 2.0 * c / h * b);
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
            self.entries[e.entry].value = (p, dp);
        }
        if finite != 0.0 {
            return false;
        }
        for e in &self.copied {
            let (p, dp) = self.entries[e.source].value;
            self.entries[e.entry].value = (e.sign * p, e.sign * dp);
        }
        // Finite powers (up to the order: no entry takes a higher one) make every term added
        // below that the whole path skips an exact zero; `x * 0` is zero exactly when `x` is
        // finite.
        let powers = powers_of(w);
        let infinite = powers[..=self.order % POWERS].iter().fold(0.0, |z, (p, dp)| z + (p * 0.0 + dp * 0.0));
        if infinite != 0.0 {
            return false;
        }
        let mut start = 0;
        // HbmProblem::apply_all_into and linearise_into's assembly, over the harmonic rows:
        // each sum gets the same terms in the same order (an exact zero skipped there is added
        // here, which changes no finite sum that starts at +0: a constant's `dv` is zero, and
        // so is `k w^(k-1)` at `k = 0`). By row i: its columns 2i, 2i + 1 of J^T, its two
        // residuals, its scales, where its entries end, its mount and its force.
        let each_row = jt.chunks_exact_mut(2 * stride).zip(res.chunks_exact_mut(2)).zip(rows.chunks_exact(3));
        let row_data = self.row_ends.iter().zip(&self.row_mount).zip(&self.phi);
        for (((cols, res), row_scales), ((&end, &mi), &(phi_s, phi_c))) in each_row.zip(row_data) {
            // Each pair: the sine and the cosine equation's sum (`y`, `y_w`, `v`), added to
            // side by side.
            let (mut y, mut y_w, mut v) = ([0.0; 2], [0.0; 2], [0.0; 2]);
            for e in &self.entries[start..end] {
                let (value, dv) = e.value;
                let (wk, wk_w) = powers[e.k % POWERS];
                let (a0, a_w, a_d) = (value * wk, value * wk_w, dv * wk);
                let dq = self.signed[e.signed % SIGNED];
                for c in 0..2 {
                    y[c] += a0 * dq[c];
                    y_w[c] += a_w * dq[c];
                    v[c] += a_d * dq[c];
                }
                self.row_blocks[e.block % ROW_BLOCKS] += a0 * e.sign;
            }
            let ([y_s, y_c], [yw_s, yw_c], [v_s, v_c]) = (y, y_w, v);
            start = end;
            let (rs, rc) = (row_scales[1], row_scales[2]);
            // Columns 2i and 2i + 1 of J^T: row i's sine and cosine equations, entry by entry:
            // the block's sum (`0 - beta`, not `-beta`: an entry no term reached is +0 on the
            // whole path), then the amplitude term of row i's mount where it sees variable
            // j, then the scales.
            let (col_s, col_c) = cols.split_at_mut(stride);
            let amplitude = self.harmonics[mi].2 > 0.0;
            let (slopes, sees) = (&self.dense_slopes[mi], &self.sees[mi]);
            let pairs = col_s[..m2].chunks_exact_mut(2).zip(col_c[..m2].chunks_exact_mut(2));
            for (j, (pair_s, pair_c)) in pairs.enumerate() {
                let t = j % MAX_VARIABLES;
                let (alpha, beta) = (self.row_blocks[t], self.row_blocks[MAX_VARIABLES + t]);
                (self.row_blocks[t], self.row_blocks[MAX_VARIABLES + t]) = (0.0, 0.0);
                let (mut ss, mut sc, mut cs, mut cc) = (alpha, 0.0 - beta, beta, alpha);
                if amplitude && sees[t] {
                    let (dx_ds, dx_dc) = slopes[t];
                    ss += v_s * dx_ds;
                    sc += v_s * dx_dc;
                    cs += v_c * dx_ds;
                    cc += v_c * dx_dc;
                }
                let (sx_s, sx_c) = self.scale_pairs[t];
                (pair_s[0], pair_s[1]) = (ss * sx_s * rs, sc * sx_c * rs);
                (pair_c[0], pair_c[1]) = (cs * sx_s * rc, cc * sx_c * rc);
            }
            col_s[m2] = yw_s * sw * rs;
            col_c[m2] = yw_c * sw * rc;
            res[0] = (y_s - phi_s) * rs;
            res[1] = (y_c - phi_c) * rc;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_powers_are_powis_to_the_bit() {
        // Signed zeros, subnormals, frequencies of every size, and ones whose powers overflow.
        let mut lcg = crate::solve::test_random::Lcg::new(0x5eed_0f_70e5);
        let mut ws = vec![0.0, -0.0, 1.0, -1.0, 5e-324, -1e-300, 1e-100, 1e45, -3e50, 1e200, f64::MAX];
        ws.extend((0..20_000).map(|i| lcg.signed() * 10f64.powi(i % 41 - 20)));
        for w in ws {
            let powers = powers_of(w);
            for (k, &(p, dp)) in powers.iter().enumerate() {
                // black_box: the call the whole path makes, not a product the compiler unrolls.
                let powi = |e: usize| w.powi(std::hint::black_box(e as i32));
                assert_eq!(p.to_bits(), powi(k).to_bits(), "{w:e}^{k}");
                let want = if k == 0 { 0.0 } else { k as f64 * powi(k - 1) };
                assert_eq!(dp.to_bits(), want.to_bits(), "{k} {w:e}^{}", k.saturating_sub(1));
            }
        }
    }
}
