//! The other mount's amplitude enters the frozen system through one row: its force variable's
//! law `den(s, X_o) f - num(s, X_o) b . q = 0`. At a fixed frequency and target amplitude every
//! other row is fixed, so the solutions of those `n - 1` rows form the line `z = p + t y`, and
//! the other mount's row `c(X_o)` picks the point on it: `t = (F_r - c . p) / (c . y)` (the
//! Sherman-Morrison update of that row, exact). One factorisation per node, with the other
//! mount's row at a reference amplitude (`p` its response, `y` the response to a unit value
//! of that row's equation), then every scanned `X_o` costs the row's few entries instead of a
//! solve of the whole system.

use crate::model::poly::Poly;
use crate::model::system::System;
use nalgebra::Complex;

type C = Complex<f64>;

/// The most entries (`A_k` powers times the row's columns) a row update handles; a row with
/// more is solved as a whole system.
const MAX_ENTRIES: usize = 32;

/// Systems up to this size are factorised on the stack.
const STACK_DIM: usize = 8;

/// The other mount's row at one amplitude: `[k * cols + c]` is `A_k` at column `cols[c]`.
pub(super) type RowValues = [f64; MAX_ENTRIES];

/// Polynomials evaluated together at one `X` (Horner, every one as [`Poly::eval`] does it, so
/// the values are the same to the bit): `coeffs[d * count + e]` is polynomial `e`'s `X^d`,
/// zero above its degree.
struct PolyBank {
    count: usize,
    coeffs: Vec<f64>,
}

impl PolyBank {
    fn new(polys: &[&Poly]) -> Self {
        let count = polys.len();
        let degree = polys.iter().map(|p| p.degree()).max().unwrap_or(0);
        let mut coeffs = vec![0.0; (degree + 1) * count];
        for (e, p) in polys.iter().enumerate() {
            for (d, &c) in p.coeffs.iter().enumerate() {
                coeffs[d * count + e] = c;
            }
        }
        PolyBank { count, coeffs }
    }

    /// Every polynomial at `x` into `out[..count]`.
    fn eval_into(&self, x: f64, out: &mut [f64]) {
        let out = &mut out[..self.count];
        out.fill(0.0);
        for by_degree in self.coeffs.chunks_exact(self.count).rev() {
            for (o, &c) in out.iter_mut().zip(by_degree) {
                *o = *o * x + c;
            }
        }
    }
}

/// The structure that makes the update apply: which rows vary with which mount's amplitude,
/// and the values of the rows that vary with none.
pub(super) struct RowUpdate {
    n: usize,
    /// `(target, other)` mount.
    mounts: (usize, usize),
    /// `(k, i * n + j, value)` of every entry of `A_k` not zero in the rows whose coefficients
    /// do not depend on an amplitude, by `k`.
    base: Vec<(usize, usize, f64)>,
    /// `(k, i * n + j)` of every entry not zero as a polynomial in the target mount's rows
    /// that depend on its amplitude, by `k`, and those polynomials.
    target_entries: Vec<(usize, usize)>,
    target_polys: PolyBank,
    /// The other mount's row's polynomials, as [`RowValues`].
    row_polys: PolyBank,
    /// The other mount's one row that depends on its amplitude.
    row: usize,
    /// That row's columns with a coefficient not zero as a polynomial.
    cols: Vec<usize>,
}

/// One node `(w, X_t)`: the line of solutions of every row but the other mount's.
pub(super) struct Node {
    /// `s^k p_j` and `s^k y_j` at the row's columns (`[k * cols + c]`, as [`RowValues`]), so
    /// that `c(X_o) . p` is one real-complex dot product.
    p_powers: [C; MAX_ENTRIES],
    y_powers: [C; MAX_ENTRIES],
    entries: usize,
    /// The row's force weight `F_r`.
    f_row: C,
    /// `selector . p` and `selector . y` of the target mount and of the other.
    target: (C, C),
    other: (C, C),
}

/// The ratio of a node at one amplitude of the other mount, `r = X_o |H_t| / (X_t |H_o|)`:
/// both receptances share the denominator `c . y`, so `r^2` is `above / below` with no
/// complex division.
pub(super) struct Ratio {
    /// `X_o^2 |H_t|^2` and `X_t^2 |H_o|^2`, both times `|c . y|^2`.
    above: f64,
    below: f64,
    /// `H_t (c . y)` and `c . y`.
    h_t_scaled: C,
    scale: C,
}

impl Ratio {
    /// `ln r`.
    pub fn ln(&self) -> f64 {
        0.5 * (self.above / self.below).ln()
    }

    /// A number of the sign of `ln r` (zero where `r` is 1).
    pub fn sign(&self) -> f64 {
        self.above - self.below
    }

    /// `H_t`, m/N.
    pub fn h_t(&self) -> C {
        self.h_t_scaled / self.scale
    }
}

/// Whether any coefficient of row `i` depends on the amplitude.
fn row_varies(system: &System, i: usize) -> bool {
    let n = system.dim();
    system.coeffs.iter().any(|ak| (0..n).any(|j| ak[i * n + j].degree() > 0))
}

impl RowUpdate {
    /// `None` unless exactly one row of the other mount depends on its amplitude (then the
    /// caller solves the whole system at each scanned amplitude).
    pub(super) fn new(system: &System, target: usize, other: usize) -> Option<Self> {
        let n = system.dim();
        let varying: Vec<usize> = (0..n).filter(|&i| row_varies(system, i)).collect();
        let other_rows: Vec<usize> = varying.iter().copied().filter(|&i| system.row_mount[i] == other).collect();
        let [row] = other_rows[..] else { return None };
        let target_rows: Vec<usize> = varying.iter().copied().filter(|&i| system.row_mount[i] == target).collect();
        let cols: Vec<usize> = (0..n).filter(|&j| system.coeffs.iter().any(|ak| !ak[row * n + j].is_zero())).collect();
        if cols.len() * system.coeffs.len() > MAX_ENTRIES {
            return None;
        }
        let entries =
            || system.coeffs.iter().enumerate().flat_map(|(k, ak)| (0..n * n).map(move |ij| (k, ij, &ak[ij])));
        let base = entries()
            .filter(|(_, ij, p)| !varying.contains(&(ij / n)) && !p.is_zero())
            .map(|(k, ij, p)| (k, ij, p.eval(0.0)))
            .collect();
        let target_entries: Vec<(usize, usize)> = entries()
            .filter(|(_, ij, p)| target_rows.contains(&(ij / n)) && !p.is_zero())
            .map(|(k, ij, _)| (k, ij))
            .collect();
        let target_polys =
            PolyBank::new(&target_entries.iter().map(|&(k, ij)| &system.coeffs[k][ij]).collect::<Vec<_>>());
        let row_polys = PolyBank::new(
            &system.coeffs.iter().flat_map(|ak| cols.iter().map(move |&j| &ak[row * n + j])).collect::<Vec<_>>(),
        );
        Some(RowUpdate { n, mounts: (target, other), base, target_entries, target_polys, row_polys, row, cols })
    }

    /// The other mount's row at `x_o_pp_m` (the same polynomials, evaluated the same way, as a
    /// whole-system solve uses).
    pub(super) fn row_values(&self, x_o_pp_m: f64) -> RowValues {
        let mut out = [0.0; MAX_ENTRIES];
        self.row_polys.eval_into(x_o_pp_m, &mut out);
        out
    }

    /// The node `(w, X_t)` with the other mount's row at `reference` (its
    /// [`Self::row_values`]); `None` where that system is singular.
    pub(super) fn node(&self, system: &System, (w, x_t_pp_m): (f64, f64), reference: &RowValues) -> Option<Node> {
        let n = self.n;
        let s = C::new(0.0, w);
        let width = n + 2;
        let zero = C::new(0.0, 0.0);
        let (mut stack, mut heap) = ([zero; STACK_DIM * (STACK_DIM + 2)], Vec::new());
        let (mut stack_z, mut heap_z) = ([zero; 2 * STACK_DIM], Vec::new());
        let (m, z): (&mut [C], &mut [C]) = if n <= STACK_DIM {
            (&mut stack[..n * width], &mut stack_z[..2 * n])
        } else {
            heap.resize(n * width, zero);
            heap_z.resize(2 * n, zero);
            (&mut heap, &mut heap_z)
        };
        // `[A(s) | F | e_row]`, row-major.
        let mut powers = [C::new(1.0, 0.0); MAX_ENTRIES];
        let order = system.coeffs.len();
        for k in 1..order {
            powers[k] = powers[k - 1] * s;
        }
        let at = |ij: usize| (ij / n) * width + ij % n;
        for &(k, ij, v) in &self.base {
            m[at(ij)] += powers[k] * v;
        }
        let (mut stack_t, mut heap_t) = ([0.0; 4 * MAX_ENTRIES], Vec::new());
        let target: &mut [f64] = if self.target_entries.len() <= stack_t.len() {
            &mut stack_t
        } else {
            heap_t.resize(self.target_entries.len(), 0.0);
            &mut heap_t
        };
        self.target_polys.eval_into(x_t_pp_m, target);
        for (&(k, ij), &v) in self.target_entries.iter().zip(target.iter()) {
            if v != 0.0 {
                m[at(ij)] += powers[k] * v;
            }
        }
        for k in 0..order {
            for (c, &j) in self.cols.iter().enumerate() {
                let v = reference[k * self.cols.len() + c];
                if v != 0.0 {
                    m[self.row * width + j] += powers[k] * v;
                }
            }
        }
        for i in 0..n {
            m[i * width + n] = force_weight(system, i);
        }
        m[self.row * width + n + 1] = C::new(1.0, 0.0);
        if !solve_two(m, n, z) {
            return None;
        }
        let (p, y) = z.split_at(n);
        let dot = |sel: &[f64], v: &[C]| -> C { sel.iter().zip(v).map(|(&b, vi)| vi * b).sum() };
        let pair = |mount: usize| {
            let sel = &system.mounts[mount].selector;
            (dot(sel, p), dot(sel, y))
        };
        let mut node = Node {
            p_powers: [zero; MAX_ENTRIES],
            y_powers: [zero; MAX_ENTRIES],
            entries: system.coeffs.len() * self.cols.len(),
            f_row: force_weight(system, self.row),
            target: pair(self.mounts.0),
            other: pair(self.mounts.1),
        };
        for (k, sk) in powers.iter().take(order).enumerate() {
            for (c, &j) in self.cols.iter().enumerate() {
                node.p_powers[k * self.cols.len() + c] = sk * p[j];
                node.y_powers[k * self.cols.len() + c] = sk * y[j];
            }
        }
        Some(node)
    }
}

impl Node {
    /// The ratio with the other mount's row at `row` (its [`RowUpdate::row_values`] at
    /// `x_o_pp_m`); `None` where it is not finite (a singular system).
    pub(super) fn ratio(&self, row: &RowValues, x_t_pp_m: f64, x_o_pp_m: f64) -> Option<Ratio> {
        let (mut cp, mut cy) = (C::new(0.0, 0.0), C::new(0.0, 0.0));
        for i in 0..self.entries {
            cp += self.p_powers[i] * row[i];
            cy += self.y_powers[i] * row[i];
        }
        // `z = p + t y` with `t = u / (c . y)`, `u = F_r - c . p`: `H (c . y) = H_p (c . y) + u H_y`.
        let u = self.f_row - cp;
        let h_t_scaled = self.target.0 * cy + u * self.target.1;
        let h_o_scaled = self.other.0 * cy + u * self.other.1;
        let above = x_o_pp_m * x_o_pp_m * h_t_scaled.norm_sqr();
        let below = x_t_pp_m * x_t_pp_m * h_o_scaled.norm_sqr();
        // Both finite and positive: `r` is (its square overflows only beyond 1e154).
        let regular = cy.norm_sqr() > 0.0 && above > 0.0 && below > 0.0 && above.is_finite() && below.is_finite();
        regular.then_some(Ratio { above, below, h_t_scaled, scale: cy })
    }
}

impl Node {
    /// The polynomial in `u = X_o / x_scale_pp_m` whose sign is [`Ratio::sign`]'s at every
    /// `X_o`: `u^2 |H_t c.y|^2 - (X_t / x_scale)^2 |H_o c.y|^2` (the ratio's `above - below`
    /// over `x_scale^2`), monomial coefficients from the constant up into `out`; `None` if its
    /// degree exceeds `out`. The row's entries are polynomials in `X_o`, so `c . p` and `c . y`
    /// are complex polynomials, and so are both scaled receptances.
    pub(super) fn consistency_poly(
        &self,
        update: &RowUpdate,
        x_t_pp_m: f64,
        x_scale_pp_m: f64,
        out: &mut [f64],
    ) -> Option<usize> {
        let bank = &update.row_polys;
        let terms = bank.coeffs.len() / bank.count.max(1);
        let degree = 2 * terms; // of the result: 2 (terms - 1) + 2
        if bank.count != self.entries || degree >= out.len() {
            return None;
        }
        let zero = C::new(0.0, 0.0);
        let (mut t, mut o) = ([zero; MAX_ENTRIES], [zero; MAX_ENTRIES]);
        let mut power = 1.0;
        for d in 0..terms {
            let by_entry = &bank.coeffs[d * bank.count..(d + 1) * bank.count];
            let (mut cp, mut cy) = (zero, zero);
            for (e, &v) in by_entry.iter().enumerate() {
                cp += self.p_powers[e] * v;
                cy += self.y_powers[e] * v;
            }
            let (cp, cy) = (cp * power, cy * power);
            // `H (c . y) = H_p (c . y) + (F_r - c . p) H_y`, term by term in `u`.
            let u = if d == 0 { self.f_row - cp } else { -cp };
            t[d] = self.target.0 * cy + u * self.target.1;
            o[d] = self.other.0 * cy + u * self.other.1;
            power *= x_scale_pp_m;
        }
        let ratio = x_t_pp_m / x_scale_pp_m;
        out[..=degree].fill(0.0);
        for i in 0..terms {
            for j in 0..terms {
                out[i + j + 2] += (t[i] * t[j].conj()).re;
                out[i + j] -= ratio * ratio * (o[i] * o[j].conj()).re;
            }
        }
        Some(degree)
    }
}

/// Complex force weight of row `i`: `forcing - i forcing_sin` (as the whole-system solve).
fn force_weight(system: &System, i: usize) -> C {
    let s = system.forcing_sin.get(i).copied().unwrap_or(0.0);
    C::new(system.forcing[i], if s == 0.0 { 0.0 } else { -s })
}

/// Solves `[A | b1 | b2]` (`m`: `n x (n + 2)`, row-major) by Gaussian elimination with partial
/// pivoting into `z = [x1, x2]`; `false` where `A` is singular or a solution is not finite.
fn solve_two(m: &mut [C], n: usize, z: &mut [C]) -> bool {
    let width = n + 2;
    for c in 0..n {
        let p = (c..n).max_by(|&x, &y| m[x * width + c].norm_sqr().total_cmp(&m[y * width + c].norm_sqr()));
        let Some(p) = p.filter(|&p| m[p * width + c].norm_sqr() != 0.0) else { return false };
        if p != c {
            for k in 0..width {
                m.swap(c * width + k, p * width + k);
            }
        }
        let inv = m[c * width + c].inv();
        for r in c + 1..n {
            let f = m[r * width + c] * inv;
            if f != C::new(0.0, 0.0) {
                for k in c..width {
                    let v = m[c * width + k];
                    m[r * width + k] -= f * v;
                }
            }
        }
    }
    for col in 0..2 {
        let zc = &mut z[col * n..(col + 1) * n];
        for r in (0..n).rev() {
            let mut acc = m[r * width + n + col];
            for k in r + 1..n {
                acc -= m[r * width + k] * zc[k];
            }
            zc[r] = acc / m[r * width + r];
        }
    }
    z.iter().all(|v| v.re.is_finite() && v.im.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bank's values are `Poly::eval`'s, to the bit, whatever the degrees.
    #[test]
    fn bank_evaluates_as_poly_eval() {
        let polys =
            [Poly::new(vec![1.5, -2.0, 0.25, 3e-3]), Poly::constant(-7.0), Poly::new(vec![0.0, 4.0]), Poly::zero()];
        let bank = PolyBank::new(&polys.iter().collect::<Vec<_>>());
        let mut out = [0.0; 4];
        for x in [0.0, 1e-7, 3.3e-3, 0.7, 12.0] {
            bank.eval_into(x, &mut out);
            for (o, p) in out.iter().zip(&polys) {
                assert_eq!(o.to_bits(), p.eval(x).to_bits(), "{x}");
            }
        }
    }
}
