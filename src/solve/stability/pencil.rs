//! The finite eigenvalues of a matrix polynomial `P(lambda) = sum_j lambda^j P_j`, the
//! perturbation equation of [`super`]: its diagonal blocks (the mean and the harmonics on a
//! branch without a mean response), each equilibrated and linearised into a companion pencil
//! whose infinite eigenvalues a real shift removes; the shift-inverted matrix on the nonzero
//! rows of the leading coefficient from an LU of `P(sigma)` alone.

use crate::solve::dense::Lu;
use crate::solve::modes::{real_eigenvalues, ConstantColumns};
use nalgebra::{Complex, DMatrix};

/// `|mu|` below this fraction of `|(C_0 + sigma C_1)^{-1} C_1|` counts as an infinite `lambda`.
/// The infinite eigenvalues form Jordan chains (the leading coefficient has rank 1 or 2), so
/// rounding moves them off zero by about `eps^(1/2)` to `eps^(1/3)` of the norm, far above
/// `eps`; the finite ones lie at `|mu| = 1 / |sigma - lambda|`, a few orders above this.
const INFINITE_EIGENVALUE: f64 = 1e-6;

/// The shifts `sigma / w` tried in turn until `C_0 + sigma C_1` is invertible: one, then about
/// `e` and `1 / e` (these rounded values, not the constants).
#[allow(clippy::approx_constant)]
const SHIFTS: [f64; 3] = [1.0, 2.7183, 0.3679];

/// The finite eigenvalues of the matrix polynomial `P(lambda) = sum_j lambda^j P_j`
/// (`coeffs = [P_0, P_1, ..]`), block by block: where a symmetric permutation makes every `P_j`
/// block upper triangular (the strongly connected components of the pattern of `sum_j |P_j|`,
/// [`diagonal_blocks`]), `det P = prod det P_ii`, so the finite eigenvalues, with their
/// multiplicities, are those of the diagonal blocks taken one by one
/// ([`block_eigenvalues`]). On a branch without a mean response the mean and the harmonic
/// unknowns form such blocks (a third and two thirds of the size: a third of the work of the
/// whole). `None` if a block has no shift that makes its pencil invertible (then neither has
/// the whole).
pub fn polynomial_eigenvalues(coeffs: &[DMatrix<f64>], w: f64) -> Option<Vec<Complex<f64>>> {
    let mut out = Vec::new();
    polynomial_eigenvalues_into(coeffs, w, &mut PencilWorkspace::default(), &mut out).then_some(out)
}

/// The buffers of [`polynomial_eigenvalues_into`], kept by a thread for every point it
/// computes: each grows to the largest block it meets and is reused after, so that a point
/// allocates nothing (but where a block has constant columns to eliminate or the QR does not
/// converge).
#[derive(Default)]
pub struct PencilWorkspace {
    blocks: Blocks,
    equilibrated: Equilibrated,
    block: BlockBuffers,
    /// The QR's copy of the matrix it decomposes.
    qr: Vec<f64>,
}

/// [`polynomial_eigenvalues`] into `out` (`false` where it gives `None`), over the buffers `ws`.
pub fn polynomial_eigenvalues_into(
    coeffs: &[DMatrix<f64>],
    w: f64,
    ws: &mut PencilWorkspace,
    out: &mut Vec<Complex<f64>>,
) -> bool {
    out.clear();
    ws.blocks.find(coeffs);
    let qr = &mut ws.qr;
    let mut eigenvalues_of = |a: &[f64], n: usize, mus: &mut Vec<Complex<f64>>| {
        real_eigenvalues::eigenvalues_into(a, n, qr, mus);
    };
    for b in 0..ws.blocks.ends.len() {
        ws.equilibrated.of(coeffs, ws.blocks.block(b), w);
        if !block_eigenvalues(&ws.equilibrated.coeffs, w, &mut ws.block, &mut eigenvalues_of, true, out) {
            return false;
        }
    }
    true
}

/// [`polynomial_eigenvalues`] of the whole pencil at once by nalgebra's Schur form: the
/// reference the block-by-block eigenvalues are checked against.
pub fn polynomial_eigenvalues_whole(coeffs: &[DMatrix<f64>], w: f64) -> Option<Vec<Complex<f64>>> {
    let every: Vec<usize> = (0..coeffs[0].nrows()).collect();
    let mut equilibrated = Equilibrated::default();
    equilibrated.of(coeffs, &every, w);
    let mut schur = |a: &[f64], n: usize, mus: &mut Vec<Complex<f64>>| {
        mus.clear();
        mus.extend(DMatrix::from_column_slice(n, n, a).complex_eigenvalues().iter().copied());
    };
    let mut out = Vec::new();
    block_eigenvalues(&equilibrated.coeffs, w, &mut BlockBuffers::default(), &mut schur, false, &mut out).then_some(out)
}

/// The unknowns of each diagonal block of `P(lambda)` under the symmetric permutation that
/// makes it block upper triangular: the strongly connected components of the graph with an
/// edge `r -> c` wherever some `P_j[(r, c)] != 0` (Tarjan's algorithm, iterative). One block of
/// every unknown where everything couples.
pub fn diagonal_blocks(coeffs: &[DMatrix<f64>]) -> Vec<Vec<usize>> {
    let mut blocks = Blocks::default();
    blocks.find(coeffs);
    (0..blocks.ends.len()).map(|b| blocks.block(b).to_vec()).collect()
}

/// [`diagonal_blocks`] over kept buffers: Tarjan's state and the blocks found, their unknowns
/// one block after the other.
#[derive(Default)]
struct Blocks {
    coupled: Vec<bool>,
    /// The pattern of the blocks found before.
    previous: Vec<bool>,
    index: Vec<usize>,
    low: Vec<usize>,
    on_stack: Vec<bool>,
    stack: Vec<usize>,
    /// (node, first column of its next edge to look at)
    calls: Vec<(usize, usize)>,
    members: Vec<usize>,
    /// Where each block's unknowns end in `members`.
    ends: Vec<usize>,
}

impl Blocks {
    /// The unknowns of block `b`, sorted.
    fn block(&self, b: usize) -> &[usize] {
        &self.members[if b == 0 { 0 } else { self.ends[b - 1] }..self.ends[b]]
    }

    /// The blocks of [`diagonal_blocks`], in its order.
    fn find(&mut self, coeffs: &[DMatrix<f64>]) {
        let m = coeffs[0].nrows();
        let Blocks { coupled, previous, index, low, on_stack, stack, calls, members, ends } = self;
        // The pattern column by column (contiguous), then each row's edges by increasing column.
        std::mem::swap(coupled, previous);
        coupled.clear();
        coupled.resize(m * m, false);
        for p in coeffs {
            coupled.iter_mut().zip(p.as_slice()).for_each(|(e, v)| *e |= *v != 0.0);
        }
        // The blocks are those of the pattern alone: a point whose pattern is that of the point
        // before (every point of a branch, usually) has its blocks.
        if coupled == previous && !ends.is_empty() {
            return;
        }
        // Row r's next edge from column c on: the edges in the order of their columns.
        let next_edge = |r: usize, c: usize| (c..m).find(|&c| c != r && coupled[r + c * m]);
        const NONE: usize = usize::MAX;
        for (v, fill) in [(&mut *index, NONE), (&mut *low, 0)] {
            v.clear();
            v.resize(m, fill);
        }
        on_stack.clear();
        on_stack.resize(m, false);
        (stack.clear(), calls.clear(), members.clear(), ends.clear());
        let mut next = 0;
        for root in 0..m {
            if index[root] != NONE {
                continue;
            }
            calls.push((root, 0));
            index[root] = next;
            low[root] = next;
            next += 1;
            stack.push(root);
            on_stack[root] = true;
            while let Some(&mut (v, ref mut e)) = calls.last_mut() {
                if let Some(u) = next_edge(v, *e) {
                    *e = u + 1;
                    if index[u] == NONE {
                        index[u] = next;
                        low[u] = next;
                        next += 1;
                        stack.push(u);
                        on_stack[u] = true;
                        calls.push((u, 0));
                    } else if on_stack[u] {
                        low[v] = low[v].min(index[u]);
                    }
                    continue;
                }
                calls.pop();
                if let Some(&(parent, _)) = calls.last() {
                    low[parent] = low[parent].min(low[v]);
                }
                if low[v] == index[v] {
                    let start = members.len();
                    while let Some(u) = stack.pop() {
                        on_stack[u] = false;
                        members.push(u);
                        if u == v {
                            break;
                        }
                    }
                    members[start..].sort_unstable();
                    ends.push(members.len());
                }
            }
        }
    }
}

/// The buffers of [`block_eigenvalues`]: the column degrees, the top rows, the shift-inverted
/// matrix's and the eigenvalues `mu`.
#[derive(Default)]
struct BlockBuffers {
    degrees: Vec<usize>,
    top_rows: Vec<usize>,
    by_rows: ByRows,
    mus: Vec<Complex<f64>>,
}

/// The finite eigenvalues of one block `P(lambda) = sum_j lambda^j P_j` (its coefficients
/// [`Equilibrated`]), from a companion
/// pencil `C_0 + lambda C_1` built on the column degrees (column `c` of degree `d_c` brings the
/// states `v_c, lambda v_c, .., lambda^(d_c-1) v_c`, so a variable without a third derivative
/// adds no spurious infinite chain), and a real shift `sigma ~ w`: `mu = 1 / (sigma - lambda)`
/// are the eigenvalues of `(C_0 + sigma C_1)^{-1} C_1` (by `eigenvalues_of(a, n, mus)` of the
/// column-major `n x n` matrix `a`), `mu = 0` the infinite ones (`by_rows`: from the smaller
/// matrix on the nonzero rows of `C_1` where that is smaller). The finite ones are appended to
/// `out`; `false` if no shift makes `C_0 + sigma C_1` invertible.
fn block_eigenvalues(
    coeffs: &[DMatrix<f64>],
    w: f64,
    ws: &mut BlockBuffers,
    eigenvalues_of: &mut impl FnMut(&[f64], usize, &mut Vec<Complex<f64>>),
    by_rows: bool,
    out: &mut Vec<Complex<f64>>,
) -> bool {
    // Constant columns are eliminated where there are some and not only such
    // ([`ConstantColumns::of`], which asks that before it allocates): the usual block is not
    // copied.
    let eliminated;
    let coeffs = match ConstantColumns::of(coeffs) {
        Some(constant) => {
            eliminated = constant.reduce(coeffs);
            &eliminated[..]
        }
        None => coeffs,
    };
    let m = coeffs[0].nrows();
    let degree = |c: usize| coeffs.iter().rposition(|p| p.column(c).iter().any(|v| *v != 0.0)).unwrap_or(0);
    let BlockBuffers { degrees, top_rows, by_rows: small, mus } = ws;
    degrees.clear();
    degrees.extend((0..m).map(degree));
    let size = degrees.iter().map(|&d| d.max(1)).sum::<usize>();
    // A zero column of `C_1` is a zero column of `(C_0 + sigma C_1)^{-1} C_1`: with the states
    // ordered so, that matrix is block lower triangular with a zero block, whose `mu = 0` (the
    // infinite `lambda` of a variable without derivatives, such as a Kelvin-Voigt mount's force)
    // need no Schur form. Only the block of the other states (`K`) is decomposed. The nonzero
    // columns of `C_1` are the states of the columns of degree one or more (a chain state has
    // its one, the top state `lambda^(d_c-1) v_c` the column's nonzero `P_(d_c)[:, c]`).
    let kept = degrees.iter().filter(|&&d| d > 0).sum::<usize>();
    if kept == 0 {
        return true;
    }
    // Likewise the zero rows of `C_1`: with `X = (C_0 + sigma C_1)^{-1}` and `R` the nonzero rows,
    // `X C_1 = X[:, R] C_1[R, :]`, whose nonzero eigenvalues are those of `C_1[R, :] X[:, R]`
    // (`AB` and `BA` share them), of size `|R|`. A mount row without the highest derivative of
    // its columns is such a row: on the paper's systems `|R|` is the number of finite
    // eigenvalues, so the smaller matrix has no `mu = 0` (no Jordan chain for the QR to creep
    // along) at all. Where `|R| < |K|` (and `by_rows`) that one is decomposed
    // ([`ByRows::shift_inverted`]). `R`: every chain row, and the rows `r` of `P(lambda) v` with a
    // top coefficient `P_(d_c)[r, c] != 0`.
    top_rows.clear();
    top_rows.extend((0..m).filter(|&r| degrees.iter().enumerate().any(|(c, &d)| d > 0 && coeffs[d][(r, c)] != 0.0)));
    let chain_rows = size - m;
    if by_rows && chain_rows + top_rows.len() < kept {
        for sigma in SHIFTS.map(|s| s * w) {
            let Some(nr) = small.shift_inverted(coeffs, degrees, top_rows, sigma) else {
                continue;
            };
            eigenvalues_of(&small.out, nr, mus);
            finite_lambdas(mus, sigma, out);
            return true;
        }
        return false;
    }
    let (c0, c1) = companion(coeffs, degrees);
    let keep: Vec<usize> = (0..size).filter(|&c| c1.column(c).iter().any(|v| *v != 0.0)).collect();
    debug_assert_eq!(keep.len(), kept);
    let right = c1.select_columns(&keep);
    for sigma in SHIFTS.map(|s| s * w) {
        let Some(solved) = Lu::new(&c0 + &c1 * sigma).solve(&right) else {
            continue;
        };
        if solved.iter().any(|v| !v.is_finite()) {
            continue;
        }
        eigenvalues_of(solved.select_rows(&keep).as_slice(), keep.len(), mus);
        finite_lambdas(mus, sigma, out);
        return true;
    }
    false
}

/// The companion pencil `C_0 + lambda C_1` of [`block_eigenvalues`] on the column degrees:
/// first the chain rows `lambda (lambda^i v_c) - lambda^(i+1) v_c = 0`, then the `m` rows of
/// `P(lambda) v`.
fn companion(coeffs: &[DMatrix<f64>], degrees: &[usize]) -> (DMatrix<f64>, DMatrix<f64>) {
    let m = degrees.len();
    // State (c, i) = lambda^i v_c for i < max(d_c, 1) is number first[c] + i.
    let mut first = Vec::with_capacity(m);
    let mut size = 0;
    for &d in degrees {
        first.push(size);
        size += d.max(1);
    }
    let mut c0 = DMatrix::zeros(size, size);
    let mut c1 = DMatrix::zeros(size, size);
    let mut row = 0;
    for (c, &d) in degrees.iter().enumerate() {
        for i in 0..d.saturating_sub(1) {
            c1[(row, first[c] + i)] = 1.0;
            c0[(row, first[c] + i + 1)] = -1.0;
            row += 1;
        }
    }
    debug_assert_eq!(row, size - m);
    for r in 0..m {
        for (c, &d) in degrees.iter().enumerate() {
            for (j, pj) in coeffs.iter().enumerate().take(d.max(1)) {
                c0[(row + r, first[c] + j)] = pj[(r, c)];
            }
            if d > 0 {
                c1[(row + r, first[c] + d - 1)] = coeffs[d][(r, c)];
            }
        }
    }
    (c0, c1)
}

/// `lambda = sigma - 1 / mu` of the eigenvalues `mus` of a shift-inverted pencil, appended to
/// `out`, those with `|mu|` below [`INFINITE_EIGENVALUE`] of the largest (the infinite `lambda`)
/// left out.
fn finite_lambdas(mus: &[Complex<f64>], sigma: f64, out: &mut Vec<Complex<f64>>) {
    let tiny = INFINITE_EIGENVALUE * mus.iter().map(|mu| mu.norm()).fold(0.0, f64::max);
    out.extend(mus.iter().filter(|mu| mu.norm() > tiny).map(|mu| Complex::new(sigma, 0.0) - mu.inv()));
}

/// The buffers of [`ByRows::shift_inverted`]:
/// `C_1[R, :] (C_0 + sigma C_1)^{-1}[:, R]` of [`block_eigenvalues`]' companion pencil, from an
/// LU of the `m x m` matrix `P(sigma)` instead of the companion's: `R` is every chain row and
/// the rows `top_rows` of `P(lambda) v`. Solving `(C_0 + sigma C_1) y = b` along the chain rows
/// (`sigma y_(c,i) - y_(c,i+1) = b_(c,i)`) gives `y_(c,j) = sigma^j v_c - t_(c,j)` with
/// `t_(c,0) = 0`, `t_(c,j+1) = sigma t_(c,j) + b_(c,j)`; the rows of `P(lambda) v` then read
/// `P(sigma) v = b_P + sum_c (sum_(j<d_c) P_j[:, c] t_(c,j) + sigma P_(d_c)[:, c] t_(c,d_c-1))`.
/// For `b` the unit vector of chain row `(c, i)` that sum is
/// `sum_(j=i+1..=d_c) sigma^(j-1-i) P_j[:, c]` and `t_(c,j) = sigma^(j-1-i)` for `j > i`; for the
/// unit vector of a row of `P(lambda) v` it is zero. Row `(c, i)` of `C_1 y` is `y_(c,i)`, row
/// `r` of `P(lambda) v` is `sum_c P_(d_c)[r, c] y_(c,d_c-1)`. `None` where `P(sigma)` (so the
/// companion: `det (C_0 + sigma C_1) = +-det P(sigma)`) is singular.
#[derive(Default)]
struct ByRows {
    /// The chain rows `(c, i)`.
    chain: Vec<(usize, usize)>,
    /// `sigma^j`.
    pow: Vec<f64>,
    at_sigma: Vec<f64>,
    lu: Lu,
    /// The right-hand sides, then their solutions `v`.
    f: Vec<f64>,
    /// The columns of degree one or more, the top coefficients on the rows `top_rows` row by
    /// row, and a right-hand side's top states.
    lifted: Vec<usize>,
    tops: Vec<f64>,
    top_y: Vec<f64>,
    /// The result, `|R| x |R|`, column-major.
    out: Vec<f64>,
}

impl ByRows {
    /// The matrix into `self.out`, and its size `|R|`.
    fn shift_inverted(
        &mut self,
        coeffs: &[DMatrix<f64>],
        degrees: &[usize],
        top_rows: &[usize],
        sigma: f64,
    ) -> Option<usize> {
        // With the block's size a constant (2 to 16 unknowns) the column loops unroll.
        let m = degrees.len();
        by_size!(m, |M| self.shift_inverted_of::<M>(coeffs, (degrees, top_rows), sigma))
    }

    /// [`ByRows::shift_inverted`] for `M` unknowns, or any number if `M` is 0.
    fn shift_inverted_of<const M: usize>(
        &mut self,
        coeffs: &[DMatrix<f64>],
        (degrees, top_rows): (&[usize], &[usize]),
        sigma: f64,
    ) -> Option<usize> {
        let m = if M == 0 { degrees.len() } else { M };
        let ByRows { chain, pow, at_sigma, lu, f, lifted, tops, top_y, out } = self;
        chain.clear();
        chain.extend(degrees.iter().enumerate().flat_map(|(c, &d)| (0..d.saturating_sub(1)).map(move |i| (c, i))));
        let (nc, nr) = (chain.len(), chain.len() + top_rows.len());
        if nr == 0 {
            out.clear();
            return Some(0);
        }
        let top = degrees.iter().copied().max().unwrap_or(0);
        pow.clear();
        pow.extend((0..=top as i32).map(|j| sigma.powi(j)));
        // Column c of P_j, contiguous.
        let column = |j: usize, c: usize| &coeffs[j].as_slice()[c * m..(c + 1) * m];
        zeroed(at_sigma, m * m);
        for (c, col) in at_sigma.chunks_exact_mut(m).enumerate() {
            for (j, s) in pow.iter().enumerate().take(degrees[c] + 1) {
                col.iter_mut().zip(column(j, c)).for_each(|(a, p)| *a += s * p);
            }
        }
        zeroed(f, m * nr);
        for (col, &(c, i)) in f.chunks_exact_mut(m).zip(chain.iter()) {
            for j in i + 1..=degrees[c] {
                col.iter_mut().zip(column(j, c)).for_each(|(a, p)| *a += pow[j - 1 - i] * p);
            }
        }
        for (k, &r) in top_rows.iter().enumerate() {
            f[r + (nc + k) * m] = 1.0;
        }
        lu.refactorise(at_sigma, m);
        if !lu.solve_in_place(f) || f.iter().any(|x| !x.is_finite()) {
            return None;
        }
        let v = &f[..];
        lifted.clear();
        lifted.extend((0..m).filter(|&c| degrees[c] > 0));
        tops.clear();
        tops.extend(top_rows.iter().flat_map(|&r| lifted.iter().map(move |&c| coeffs[degrees[c]][(r, c)])));
        zeroed(out, nr * nr);
        zeroed(top_y, lifted.len());
        for (k, (out_k, v_k)) in out.chunks_exact_mut(nr).zip(v.chunks_exact(m)).enumerate() {
            // y_(c,j) of the k-th right-hand side.
            let source = chain.get(k).copied();
            let y = |c: usize, j: usize| {
                let t = match source {
                    Some((c0, i0)) if c0 == c && j > i0 => pow[j - 1 - i0],
                    _ => 0.0,
                };
                pow[j] * v_k[c] - t
            };
            for (o, &(c, i)) in out_k.iter_mut().zip(chain.iter()) {
                *o = y(c, i);
            }
            // The top states once for every row of `top_rows`.
            top_y.iter_mut().zip(lifted.iter()).for_each(|(t, &c)| *t = y(c, degrees[c] - 1));
            for (o, row) in out_k[nc..].iter_mut().zip(tops.chunks_exact(lifted.len())) {
                *o = row.iter().zip(top_y.iter()).map(|(t, y)| t * y).sum();
            }
        }
        Some(nr)
    }
}

/// `v` as `len` zeros, over its own storage.
fn zeroed(v: &mut Vec<f64>, len: usize) {
    v.clear();
    v.resize(len, 0.0);
}

/// `R P_j[b, b] C` on the unknowns `b` of a block, with diagonal `R, C` that bring every row and
/// column of `sum_j |P_j[b, b]| w^j` to a largest entry of one (force rows in N against
/// displacement columns in m differ by orders of magnitude); the eigenvalues do not change,
/// their rounding errors shrink. The block's entries are read where they are, not copied first;
/// the coefficients and the buffers are kept from block to block.
#[derive(Default)]
struct Equilibrated {
    coeffs: Vec<DMatrix<f64>>,
    powers: Vec<f64>,
    size: Vec<f64>,
    rows: Vec<f64>,
    cols: Vec<f64>,
}

impl Equilibrated {
    /// The equilibrated coefficients of the block `b` of `coeffs` into `self.coeffs`.
    fn of(&mut self, coeffs: &[DMatrix<f64>], b: &[usize], w: f64) {
        let m = b.len();
        let Equilibrated { coeffs: out, powers, size, rows, cols } = self;
        powers.clear();
        powers.extend((0..coeffs.len() as i32).map(|j| w.powi(j)));
        // Column-major, as the coefficients; each entry summed over j in order.
        zeroed(size, m * m);
        for (p, wj) in coeffs.iter().zip(powers.iter()) {
            for (s, &c) in size.chunks_exact_mut(m.max(1)).zip(b) {
                let col = p.column(c);
                s.iter_mut().zip(b).for_each(|(s, &r)| *s += col[r].abs() * wj);
            }
        }
        let inv = |v: f64| if v > 0.0 { 1.0 / v } else { 1.0 };
        rows.clear();
        rows.extend((0..m).map(|r| inv(size[r..].iter().step_by(m).fold(f64::NEG_INFINITY, |a, &b| a.max(b)))));
        cols.clear();
        cols.extend(
            size.chunks_exact(m.max(1)).map(|c| inv(c.iter().zip(rows.iter()).map(|(s, r)| r * s).fold(0.0, f64::max))),
        );
        out.truncate(coeffs.len());
        out.resize_with(coeffs.len(), || DMatrix::zeros(0, 0));
        for (q, p) in out.iter_mut().zip(coeffs) {
            // The matrix's storage kept: taken out, refilled column by column, put back.
            let mut v: Vec<f64> = std::mem::replace(q, DMatrix::zeros(0, 0)).data.into();
            zeroed(&mut v, m * m);
            for ((out, &c), col_scale) in v.chunks_exact_mut(m.max(1)).zip(b).zip(cols.iter()) {
                let col = p.column(c);
                out.iter_mut()
                    .zip(b)
                    .zip(rows.iter())
                    .for_each(|((o, &r), row_scale)| *o = row_scale * col[r] * col_scale);
            }
            *q = DMatrix::from_vec(m, m, v);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shift_inverted_rows_are_those_of_the_companions_lu() {
        // Random polynomial matrices of mixed column degrees (0 to 3), some top coefficients
        // zero in some rows (rows outside R), entries of mixed magnitude: the structured
        // C_1[R, :] (C_0 + sigma C_1)^{-1}[:, R] against the companion's LU, entry by entry.
        let mut lcg = crate::solve::test_random::Lcg::new(0x9e37_79b9_7f4a_7c15_u64);
        let mut next = move || lcg.signed();
        let mut cases = 0;
        for m in 1..=7 {
            for _ in 0..6 {
                let degrees: Vec<usize> = (0..m).map(|_| ((next() + 1.0) * 2.0) as usize).collect();
                let top = degrees.iter().copied().max().unwrap_or(0);
                let zero_row = (m > 1).then(|| ((next() + 1.0) * 0.5 * m as f64) as usize % m);
                let coeffs: Vec<DMatrix<f64>> = (0..=top)
                    .map(|j| {
                        DMatrix::from_fn(m, m, |r, c| match (j > degrees[c], j == degrees[c] && j > 0) {
                            (true, _) => 0.0,
                            (_, true) if Some(r) == zero_row => 0.0,
                            (_, true) if r == c => 1.0 + next().abs(),
                            _ => next() * 10f64.powi((2.0 * next()) as i32),
                        })
                    })
                    .collect();
                let top_rows: Vec<usize> = (0..m)
                    .filter(|&r| degrees.iter().enumerate().any(|(c, &d)| d > 0 && coeffs[d][(r, c)] != 0.0))
                    .collect();
                let (c0, c1) = companion(&coeffs, &degrees);
                let rows: Vec<usize> = (0..c1.nrows()).filter(|&r| c1.row(r).iter().any(|v| *v != 0.0)).collect();
                let mut by_rows = ByRows::default();
                for sigma in [0.7, 1.9, -1.3] {
                    let Some(nr) = by_rows.shift_inverted(&coeffs, &degrees, &top_rows, sigma) else {
                        continue;
                    };
                    let ours = DMatrix::from_column_slice(nr, nr, &by_rows.out);
                    let x = Lu::new(&c0 + &c1 * sigma).solve_unit_columns(&rows).expect("invertible");
                    let theirs = c1.select_rows(&rows) * x;
                    assert_eq!(ours.shape(), theirs.shape(), "m = {m}, degrees {degrees:?}");
                    let err = (&ours - &theirs).norm();
                    assert!(err <= 1e-10 * theirs.norm().max(1.0), "m = {m}, degrees {degrees:?}: {err:e}");
                    cases += 1;
                }
            }
        }
        assert!(cases > 100, "{cases} cases");
    }
}
