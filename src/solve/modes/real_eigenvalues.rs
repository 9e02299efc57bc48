//! Every eigenvalue of a small dense real matrix, without Schur vectors: the matrix balanced by
//! powers of two (an exact similarity), reduced to upper Hessenberg form by Householder
//! reflections, then Francis double-shift QR (EISPACK's `hqr`) on the active window only.
//!
//! The stability of every branch point and the modes that label maxima need the eigenvalues
//! alone; nalgebra's Schur form updates the whole matrix at every bulge step and goes through
//! generic reflections, about three times the work here. Where the QR iteration does not
//! converge, nalgebra's Schur form is the fallback ([`eigenvalues`]).
//!
//! Balancing, the reduction and the QR are each compiled for the sizes 2 to 16 as constants
//! (`by_size!` of `solve`): the index arithmetic folds, the chunked column loops need no
//! division and bounds checks compare with constants or go (on sweep b's stability pencils of
//! 6, 7 and 12 unknowns: the QR 8 % fewer instructions, the reduction a third, balancing a
//! tenth). Each copy does the same operations in the same order.
//!
//! Aggressive early deflation (LAPACK's `dlaqr2`: a trailing window's Schur form, its spike
//! tested, its eigenvalues the next shifts) was tried on the 128 x 128 pencils of a chain of 32
//! masses: a fifth fewer double-shift sweeps per eigenvalue, but 1.5 times the instructions with
//! the window's Schur vectors and re-reduction (LAPACK itself starts it at `n = 75` and pays with
//! many shifts per sweep); the plain iteration stays.

use nalgebra::{Complex, DMatrix};
use std::ops::Range;

/// The eigenvalues of `a` (each complex pair as two conjugate entries), in no particular order.
pub fn eigenvalues(a: DMatrix<f64>) -> Vec<Complex<f64>> {
    let mut out = Vec::new();
    eigenvalues_into(a.as_slice(), a.nrows(), &mut Vec::new(), &mut out);
    out
}

/// [`eigenvalues`] of the column-major `n x n` matrix `a` into `out`, the QR on a copy in `h`
/// (both overwritten): for a caller in a loop, nothing allocated once they have held a matrix
/// of the size (but where the QR does not converge and nalgebra's Schur form takes over).
pub fn eigenvalues_into(a: &[f64], n: usize, h: &mut Vec<f64>, out: &mut Vec<Complex<f64>>) {
    if a.iter().all(|v| v.is_finite()) {
        h.clear();
        h.extend_from_slice(a);
        let mut square = Square { n, v: std::mem::take(h) };
        balance(&mut square);
        hessenberg(&mut square);
        let converged = hessenberg_eigenvalues(&mut square, out);
        *h = square.v;
        if converged {
            return;
        }
    }
    out.clear();
    out.extend(DMatrix::from_column_slice(n, n, a).complex_eigenvalues().iter().copied());
}

/// A square matrix, column-major.
struct Square {
    n: usize,
    v: Vec<f64>,
}

/// Diagonal similarity by powers of two (no rounding) that brings each row's and column's
/// off-diagonal sums within a factor of two (EISPACK's `balanc`): the eigenvalues' rounding
/// errors scale with the norm, which this lowers. Below [`KEPT_SUMS_FROM`] unknowns by the
/// loop as EISPACK writes it ([`balance_by_fresh_sums`]), from there with kept sums
/// ([`balance_by_kept_sums`]): the same scalings and bits either way.
fn balance(a: &mut Square) {
    match a.n < KEPT_SUMS_FROM {
        true => balance_by_fresh_sums(a),
        false => balance_by_kept_sums(a),
    }
}

/// The size from which [`balance_by_kept_sums`] costs fewer instructions than summing afresh at
/// every visit (measured on random matrices: about 2.5 times fewer at 12 and 1.7 at 8, as
/// many at 24, 1.2 times more at 32 and 1.5 at 48); the stability pencils of the paper's
/// systems are of 6 and 12.
const KEPT_SUMS_FROM: usize = 24;

/// EISPACK's loop as it is: every visit sums column `i` and row `i` off the diagonal afresh,
/// each in the order of `j` (the two parts of each apart of the diagonal: `chain` and
/// `step_by` cost half as much again here).
fn balance_by_fresh_sums(a: &mut Square) {
    by_size!(a.n, |N| balance_by_fresh_sums_of::<N>(a));
}

/// [`balance_by_fresh_sums`] for `N` unknowns, or any number if `N` is 0.
fn balance_by_fresh_sums_of<const N: usize>(a: &mut Square) {
    let n = if N == 0 { a.n } else { N };
    assert_eq!(a.n, n, "a matrix of {} unknowns balanced as one of {n}", a.n);
    for _ in 0..100 {
        let mut done = true;
        for i in 0..n {
            let col = &a.v[i * n..(i + 1) * n];
            let mut c = 0.0;
            col[..i].iter().for_each(|x| c += x.abs());
            col[i + 1..].iter().for_each(|x| c += x.abs());
            let row = &a.v[i..];
            let mut r = 0.0;
            (0..i).for_each(|j| r += row[j * n].abs());
            (i + 1..n).for_each(|j| r += row[j * n].abs());
            let Some(f) = balance_step(c, r) else { continue };
            done = false;
            let g = 1.0 / f;
            (0..n).for_each(|j| a.v[i + j * n] *= g);
            a.v[i * n..(i + 1) * n].iter_mut().for_each(|x| *x *= f);
        }
        if done {
            break;
        }
    }
}

/// [`balance`] on larger matrices. The same scalings as EISPACK's loop, which sums row `i` and
/// column `i` afresh at every visit (about 14 sweeps of `2 n^2` additions on a chain's pencils, for some 40 scalings): here
/// every sum is kept up to date through the scalings (`O(n)` each, exact but for rounding) with
/// a bound on its error, and a visit sums afresh only where the decision could differ anywhere
/// within that bound ([`settled`]); the decision is a function of the two sums alone, so the
/// scalings, and the bits, are the loop's.
fn balance_by_kept_sums(a: &mut Square) {
    let n = a.n;
    if n == 0 {
        return;
    }
    // Column sums (each contiguous) and row sums (accumulated column by column: each row's
    // in the order of j, as the loop sums it), off the diagonal.
    let mut col: Vec<f64> = (0..n).map(|i| off_diagonal_column_sum(a, i)).collect();
    let mut row = vec![0.0; n];
    for (j, c) in a.v.chunks_exact(n).enumerate() {
        for (i, (r, x)) in row.iter_mut().zip(c).enumerate() {
            if i != j {
                *r += x.abs();
            }
        }
    }
    // Bounds on |estimate - sum of the moduli|.
    let fresh = |s: f64| SUM_ERROR * n as f64 * s;
    let mut col_err: Vec<f64> = col.iter().map(|&s| fresh(s)).collect();
    let mut row_err: Vec<f64> = row.iter().map(|&s| fresh(s)).collect();
    for _ in 0..100 {
        let mut done = true;
        for i in 0..n {
            let decision = match settled((col[i], col_err[i]), (row[i], row_err[i]), n) {
                Some(d) => d,
                None => {
                    // Column i off its diagonal, then row i off its diagonal, each summed in the
                    // order of j: the sums of EISPACK's loop, which interleaves them.
                    let c = off_diagonal_column_sum(a, i);
                    let r = a.v[i..].iter().step_by(n).enumerate().filter(|&(j, _)| j != i).map(|(_, x)| x.abs());
                    let r = r.fold(0.0, |s, x| s + x);
                    (col[i], row[i], col_err[i], row_err[i]) = (c, r, fresh(c), fresh(r));
                    balance_step(c, r)
                }
            };
            let Some(f) = decision else { continue };
            done = false;
            let g = 1.0 / f;
            // Row i times g changes column j's sum by |a(i, j)| (g - 1); column i times f row
            // j's by |a(j, i)| (f - 1).
            for (j, x) in a.v[i..].iter_mut().step_by(n).enumerate() {
                if j != i {
                    let d = x.abs() * (g - 1.0);
                    col[j] += d;
                    col_err[j] += SUM_ERROR * (col[j].abs() + 2.0 * d.abs()) + f64::MIN_POSITIVE;
                }
                *x *= g;
            }
            for (j, x) in a.v[i * n..(i + 1) * n].iter_mut().enumerate() {
                if j != i {
                    let d = x.abs() * (f - 1.0);
                    row[j] += d;
                    row_err[j] += SUM_ERROR * (row[j].abs() + 2.0 * d.abs()) + f64::MIN_POSITIVE;
                }
                *x *= f;
            }
            (col[i], col_err[i], row[i], row_err[i]) = (col[i] * f, col_err[i] * f, row[i] * g, row_err[i] * g);
        }
        if done {
            break;
        }
    }
}

/// A generous unit of rounding for the error bounds of [`balance`]'s kept sums (twice `f64`'s).
const SUM_ERROR: f64 = 2.0 * f64::EPSILON;

/// Column `i`'s moduli off the diagonal, summed in the order of the rows.
fn off_diagonal_column_sum(a: &Square, i: usize) -> f64 {
    let n = a.n;
    let c = &a.v[i * n..(i + 1) * n];
    c[..i].iter().chain(&c[i + 1..]).fold(0.0, |s, x| s + x.abs())
}

/// EISPACK's decision for one row and column from their off-diagonal sums `c` (column) and `r`
/// (row): the power of two `f` to scale the column by (and the row by `1 / f`), `None` where
/// they are left.
fn balance_step(mut c: f64, r: f64) -> Option<f64> {
    const RADIX: f64 = 2.0;
    if c == 0.0 || r == 0.0 {
        return None;
    }
    let s = c + r;
    let mut f = 1.0;
    let mut g = r / RADIX;
    while c < g {
        f *= RADIX;
        c *= RADIX * RADIX;
    }
    g = r * RADIX;
    while c > g {
        f /= RADIX;
        c /= RADIX * RADIX;
    }
    ((c + r) / f < 0.95 * s).then_some(f)
}

/// [`balance_step`] where it is the same for every pair of sums within the bounds of the kept
/// estimates `(c, c_err)`, `(r, r_err)` (widened by the rounding of a fresh sum of `n` terms and
/// a margin): `Some(decision)`, else `None` (sum afresh). The decision depends on the ratio
/// `c / r` alone (up to rounding), and each of its values holds on one interval of the ratio (the
/// power `f` falls as the ratio grows; for each `f`, scaling holds on one side of a threshold),
/// so the same decision at the least and the largest ratio is the decision throughout.
fn settled((c, c_err): (f64, f64), (r, r_err): (f64, f64), n: usize) -> Option<Option<f64>> {
    let wide = |s: f64, e: f64| 2.0 * (e + SUM_ERROR * n as f64 * (s + e)) + 1e-12 * s;
    let (dc, dr) = (wide(c, c_err), wide(r, r_err));
    let (c_lo, r_lo) = (c - dc, r - dr);
    if !(c_lo > 0.0 && r_lo > 0.0 && (c + dc).is_finite() && (r + dr).is_finite()) {
        return None;
    }
    let least = balance_step(c_lo, r + dr);
    (least == balance_step(c + dc, r_lo)).then_some(least)
}

/// Upper Hessenberg form by Householder reflections (an orthogonal similarity).
fn hessenberg(a: &mut Square) {
    by_size!(a.n, |N| hessenberg_of::<N>(a));
}

/// [`hessenberg`] for `N` unknowns, or any number if `N` is 0.
fn hessenberg_of<const N: usize>(a: &mut Square) {
    let n = if N == 0 { a.n } else { N };
    assert_eq!(a.n, n, "a matrix of {} unknowns reduced as one of {n}", a.n);
    // The reflection v and A v on the stack where the size is a constant.
    let ([mut v_n, mut s_n], mut any_size) = ([[0.0; N]; 2], vec![0.0; if N == 0 { 2 * n } else { 0 }]);
    let (v, s) = if N == 0 { any_size.split_at_mut(n) } else { (&mut v_n[..], &mut s_n[..]) };
    for k in 0..n.saturating_sub(2) {
        let col_k = &a.v[k * n..(k + 1) * n];
        let norm = col_k[k + 1..].iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm == 0.0 {
            continue;
        }
        let x0 = col_k[k + 1];
        let alpha = if x0 > 0.0 { -norm } else { norm };
        v[k + 1..].copy_from_slice(&col_k[k + 1..]);
        v[k + 1] -= alpha;
        let vk = &v[k + 1..];
        let vv: f64 = vk.iter().map(|x| x * x).sum();
        if vv == 0.0 {
            continue;
        }
        let beta = 2.0 / vv;
        // From the left, on rows k+1.. and columns k..: A <- (I - beta v v^T) A. Four columns at
        // a time: their dot products interleaved, each summed in its own order (the same bits,
        // four independent chains of additions instead of one waiting on the last).
        let mut quads = a.v[(k + 1) * n..].chunks_exact_mut(4 * n);
        for quad in &mut quads {
            let (c0, rest) = quad.split_at_mut(n);
            let (c1, rest) = rest.split_at_mut(n);
            let (c2, c3) = rest.split_at_mut(n);
            let cols = [&mut c0[k + 1..], &mut c1[k + 1..], &mut c2[k + 1..], &mut c3[k + 1..]];
            reflect_four_columns(vk, beta, cols);
        }
        for col in quads.into_remainder().chunks_exact_mut(n) {
            let col = &mut col[k + 1..];
            let d: f64 = vk.iter().zip(col.iter()).map(|(v, c)| v * c).sum::<f64>() * beta;
            col.iter_mut().zip(vk).for_each(|(c, v)| *c -= d * v);
        }
        let col_k = &mut a.v[k * n..(k + 1) * n];
        col_k[k + 1] = alpha;
        col_k[k + 2..].iter_mut().for_each(|x| *x = 0.0);
        // From the right, on every row and columns k+1..: A <- A (I - beta v v^T).
        // `s = A v`, four columns a pass over `s`, each row's sum in the order of the columns
        // (the same bits, a quarter of the loads and stores of `s`).
        s.iter_mut().for_each(|x| *x = 0.0);
        let mut quads = a.v[(k + 1) * n..].chunks_exact(4 * n);
        let mut v4 = vk.chunks_exact(4);
        for (quad, vj) in (&mut quads).zip(&mut v4) {
            let (c0, rest) = quad.split_at(n);
            let (c1, rest) = rest.split_at(n);
            let (c2, c3) = rest.split_at(n);
            for ((((s, a0), a1), a2), a3) in s.iter_mut().zip(c0).zip(c1).zip(c2).zip(c3) {
                let mut x = *s + a0 * vj[0];
                x += a1 * vj[1];
                x += a2 * vj[2];
                *s = x + a3 * vj[3];
            }
        }
        for (col, vj) in quads.remainder().chunks_exact(n).zip(v4.remainder()) {
            s.iter_mut().zip(col).for_each(|(s, c)| *s += c * vj);
        }
        for (col, vj) in a.v[(k + 1) * n..].chunks_exact_mut(n).zip(vk) {
            let f = beta * vj;
            col.iter_mut().zip(&*s).for_each(|(c, s)| *c -= f * s);
        }
    }
}

/// `c <- c - beta (v . c) v` for four columns `c` of equal length, their dot products summed
/// side by side, each in the order of its rows: the bits of one column at a time.
#[inline(always)]
fn reflect_four_columns(v: &[f64], beta: f64, [c0, c1, c2, c3]: [&mut [f64]; 4]) {
    let mut d = [0.0; 4];
    for ((((v, a0), a1), a2), a3) in v.iter().zip(c0.iter()).zip(c1.iter()).zip(c2.iter()).zip(c3.iter()) {
        d[0] += v * a0;
        d[1] += v * a1;
        d[2] += v * a2;
        d[3] += v * a3;
    }
    let d = d.map(|d| d * beta);
    for ((((v, a0), a1), a2), a3) in
        v.iter().zip(c0.iter_mut()).zip(c1.iter_mut()).zip(c2.iter_mut()).zip(c3.iter_mut())
    {
        *a0 -= d[0] * v;
        *a1 -= d[1] * v;
        *a2 -= d[2] * v;
        *a3 -= d[3] * v;
    }
}

/// The eigenvalues of an upper Hessenberg matrix by Francis double-shift QR on the unreduced
/// window only (EISPACK's `hqr`, as in Numerical Recipes), with exceptional shifts at the 10th
/// and 20th iteration; `None` if an eigenvalue takes more than 60 iterations.
fn hessenberg_eigenvalues(a: &mut Square, out: &mut Vec<Complex<f64>>) -> bool {
    by_size!(a.n, |N| hessenberg_eigenvalues_of::<N>(a, out))
}

/// [`hessenberg_eigenvalues`] for `N` unknowns, or any number if `N` is 0.
fn hessenberg_eigenvalues_of<const N: usize>(a: &mut Square, out: &mut Vec<Complex<f64>>) -> bool {
    hessenberg_eigenvalues_by::<N, Sliced>(a, out)
}

/// [`hessenberg_eigenvalues`] with the bulge chase's two reflections given by `R` (the tests
/// give the reference's indexed loops, to check the sliced ones against them to the bit), for
/// matrices of `N` unknowns, or of any size if `N` is 0.
///
/// Long: one algorithm (deflation, shifts, bulge chase) whose scalars are shared across its
/// steps, kept in the reference's form so that it can be read against it; split, its pieces
/// would pass a dozen scalars each.
#[allow(clippy::many_single_char_names)]
#[inline(always)]
fn hessenberg_eigenvalues_by<const N: usize, R: Reflections>(a: &mut Square, out: &mut Vec<Complex<f64>>) -> bool {
    let n = if N == 0 { a.n } else { N };
    assert_eq!(a.n, n, "a matrix of {} unknowns in the iteration for {n}", a.n);
    out.clear();
    out.resize(n, Complex::new(0.0, 0.0));
    if n == 0 {
        return true;
    }
    let v = &mut a.v[..n * n];
    // 1-based indices as in the reference: a(i, j) is row i, column j.
    macro_rules! m {
        ($i:expr, $j:expr) => {
            v[($i - 1) + ($j - 1) * n]
        };
    }
    let mut anorm = 0.0;
    for i in 1..=n {
        for j in i.saturating_sub(1).max(1)..=n {
            anorm += m!(i, j).abs();
        }
    }
    let mut nn = n;
    let mut t = 0.0;
    let (mut p, mut q, mut r, mut s, mut w, mut x, mut y, mut z): (f64, f64, f64, f64, f64, f64, f64, f64);
    while nn >= 1 {
        let mut its = 0;
        loop {
            let mut l = nn;
            while l >= 2 {
                s = m!(l - 1, l - 1).abs() + m!(l, l).abs();
                if s == 0.0 {
                    s = anorm;
                }
                if m!(l, l - 1).abs() + s == s {
                    m!(l, l - 1) = 0.0;
                    break;
                }
                l -= 1;
            }
            x = m!(nn, nn);
            if l == nn {
                out[nn - 1] = Complex::new(x + t, 0.0);
                nn -= 1;
                break;
            }
            y = m!(nn - 1, nn - 1);
            w = m!(nn, nn - 1) * m!(nn - 1, nn);
            if l == nn - 1 {
                p = 0.5 * (y - x);
                q = p * p + w;
                z = q.abs().sqrt();
                x += t;
                if q >= 0.0 {
                    z = p + if p >= 0.0 { z } else { -z };
                    let lo = x + z;
                    let hi = if z != 0.0 { x - w / z } else { lo };
                    out[nn - 2] = Complex::new(lo, 0.0);
                    out[nn - 1] = Complex::new(hi, 0.0);
                } else {
                    out[nn - 2] = Complex::new(x + p, -z);
                    out[nn - 1] = Complex::new(x + p, z);
                }
                nn = nn.saturating_sub(2);
                break;
            }
            if its == 60 {
                return false;
            }
            if its == 10 || its == 20 {
                t += x;
                for i in 1..=nn {
                    m!(i, i) -= x;
                }
                s = m!(nn, nn - 1).abs() + m!(nn - 1, nn - 2).abs();
                x = 0.75 * s;
                y = x;
                w = -0.4375 * s * s;
            }
            its += 1;
            let mut mm = nn - 2;
            loop {
                z = m!(mm, mm);
                r = x - z;
                s = y - z;
                p = (r * s - w) / m!(mm + 1, mm) + m!(mm, mm + 1);
                q = m!(mm + 1, mm + 1) - z - r - s;
                r = m!(mm + 2, mm + 1);
                s = p.abs() + q.abs() + r.abs();
                p /= s;
                q /= s;
                r /= s;
                if mm == l {
                    break;
                }
                let u = m!(mm, mm - 1).abs() * (q.abs() + r.abs());
                let v = p.abs() * (m!(mm - 1, mm - 1).abs() + z.abs() + m!(mm + 1, mm + 1).abs());
                if u + v == v {
                    break;
                }
                mm -= 1;
            }
            for i in mm + 2..=nn {
                m!(i, i - 2) = 0.0;
                if i != mm + 2 {
                    m!(i, i - 3) = 0.0;
                }
            }
            for k in mm..nn {
                if k != mm {
                    p = m!(k, k - 1);
                    q = m!(k + 1, k - 1);
                    r = if k != nn - 1 { m!(k + 2, k - 1) } else { 0.0 };
                    x = p.abs() + q.abs() + r.abs();
                    if x != 0.0 {
                        p /= x;
                        q /= x;
                        r /= x;
                    }
                }
                s = (p * p + q * q + r * r).sqrt();
                if p < 0.0 {
                    s = -s;
                }
                if s == 0.0 {
                    continue;
                }
                if k == mm {
                    if l != mm {
                        m!(k, k - 1) = -m!(k, k - 1);
                    }
                } else {
                    m!(k, k - 1) = -s * x;
                }
                p += s;
                x = p / s;
                y = q / s;
                z = r / s;
                q /= p;
                r /= p;
                let three = k != nn - 1;
                R::rows(v, n, k - 1, k - 1..nn, three, [x, y, z], [q, r]);
                R::columns(v, n, k - 1, l - 1..nn.min(k + 3), three, [x, y, z], [q, r]);
            }
            if l >= nn - 1 {
                break;
            }
        }
    }
    true
}

/// The bulge chase's two reflections of a column-major `n x n` matrix `v`, each with its
/// Householder vector `[1, y, z] / x`-scaled as the reference keeps it (`[x, y, z]`, `[q, r]`).
/// Static methods of a type rather than functions passed in: as `impl Fn` arguments they were
/// not inlined (a call and the size's index arithmetic at run time, every bulge step).
trait Reflections {
    /// From the left on rows `row, row + 1` (and `row + 2` if `three`), columns `cols` (0-based).
    fn rows(v: &mut [f64], n: usize, row: usize, cols: Range<usize>, three: bool, xyz: [f64; 3], qr: [f64; 2]);
    /// From the right on columns `col, col + 1` (and `col + 2` if `three`), rows `rows`.
    fn columns(v: &mut [f64], n: usize, col: usize, rows: Range<usize>, three: bool, xyz: [f64; 3], qr: [f64; 2]);
}

/// The sliced reflections: [`reflect_rows`] and [`reflect_columns`].
struct Sliced;

impl Reflections for Sliced {
    #[inline(always)]
    fn rows(v: &mut [f64], n: usize, row: usize, cols: Range<usize>, three: bool, xyz: [f64; 3], qr: [f64; 2]) {
        reflect_rows(v, n, row, cols, three, xyz, qr);
    }
    #[inline(always)]
    fn columns(v: &mut [f64], n: usize, col: usize, rows: Range<usize>, three: bool, xyz: [f64; 3], qr: [f64; 2]) {
        reflect_columns(v, n, col, rows, three, xyz, qr);
    }
}

/// The bulge chase's reflection from the left on rows `row, row + 1` (and `row + 2` if
/// `three`), columns `cols` (0-based): per column `p = a0 + q a1 (+ r a2)`, then
/// `a2 -= p z`, `a1 -= p y`, `a0 -= p x`, in the reference's order of operations.
#[inline(always)]
fn reflect_rows(
    v: &mut [f64],
    n: usize,
    row: usize,
    cols: std::ops::Range<usize>,
    three: bool,
    [x, y, z]: [f64; 3],
    [q, r]: [f64; 2],
) {
    // Each column's rows by its offset rather than `chunks_exact_mut(n)`: 2 M of 21 M
    // instructions fewer in the iteration on sweep b's 455 pencils (measured on a replay).
    if three {
        for j in cols {
            let at = j * n + row;
            let [a0, a1, a2] = <&mut [f64; 3]>::try_from(&mut v[at..at + 3]).expect("three rows");
            let mut p = *a0 + q * *a1;
            p += r * *a2;
            *a2 -= p * z;
            *a1 -= p * y;
            *a0 -= p * x;
        }
    } else {
        for j in cols {
            let at = j * n + row;
            let [a0, a1] = <&mut [f64; 2]>::try_from(&mut v[at..at + 2]).expect("two rows");
            let p = *a0 + q * *a1;
            *a1 -= p * y;
            *a0 -= p * x;
        }
    }
}

/// The bulge chase's reflection from the right on columns `col, col + 1` (and `col + 2` if
/// `three`), rows `rows` (0-based): per row `p = x a0 + y a1 (+ z a2)`, then `a2 -= p r`,
/// `a1 -= p q`, `a0 -= p`, in the reference's order of operations.
#[inline(always)]
fn reflect_columns(
    v: &mut [f64],
    n: usize,
    col: usize,
    rows: std::ops::Range<usize>,
    three: bool,
    [x, y, z]: [f64; 3],
    [q, r]: [f64; 2],
) {
    let (c0, rest) = v[col * n..].split_at_mut(n);
    let (c1, c2) = rest.split_at_mut(n);
    let (c0, c1) = (&mut c0[rows.clone()], &mut c1[rows.clone()]);
    if three {
        for ((a0, a1), a2) in c0.iter_mut().zip(c1.iter_mut()).zip(c2[rows].iter_mut()) {
            let mut p = x * *a0 + y * *a1;
            p += z * *a2;
            *a2 -= p * r;
            *a1 -= p * q;
            *a0 -= p;
        }
    } else {
        for (a0, a1) in c0.iter_mut().zip(c1.iter_mut()) {
            let p = x * *a0 + y * *a1;
            *a1 -= p * q;
            *a0 -= p;
        }
    }
}

#[cfg(test)]
mod tests;
