//! The level-set grid's nodes of a small system whose amplitude enters one row only (the
//! mount's equation: systems A and B, a model with one mount): at one frequency the other rows
//! do not depend on `X`, so they are eliminated once for a whole row of grid nodes
//! ([`RowSplit::eliminate`]), and each node costs only its own row ([`Eliminated::receptance`]).
//!
//! The other rows, with the amplitude's selector `b . z = h` in the varying row's place, are
//! eliminated with partial pivoting for two right-hand sides: their solution is `z = p + h q`,
//! and the varying row `a . z = f_r` gives `h = (f_r - a . p) / (a . q)` directly, the one
//! number `G` needs. Where a pivot cancels (below [`GUARD`] of the sizes it was formed from) the
//! elimination declines and the node is solved whole. tests/level_accuracy.rs compares both
//! with an accurate reference on the paper's systems.

use super::small::{assembled, powers_of, STACK_DIM, STACK_ORDERS, STACK_VALUES};
use crate::model::system::System;
use nalgebra::Complex;

type C = Complex<f64>;

const ZERO: C = C::new(0.0, 0.0);

/// Where a small system's amplitude enters: its one varying row (the last row if none
/// varies), with the force and the amplitude's selector.
#[derive(Clone, Debug)]
pub struct RowSplit {
    n: usize,
    orders: usize,
    row: usize,
    rhs: [C; STACK_DIM],
    selector: [f64; STACK_DIM],
}

/// The rows other than the varying one, eliminated at one frequency with the amplitude's
/// selector: the solution of them with `b . z = h` is `p + h q`.
#[derive(Clone, Debug)]
pub struct Eliminated {
    n: usize,
    orders: usize,
    row: usize,
    /// The nonzero part of each `s^k` (real for even `k`, imaginary for odd).
    powers: [f64; STACK_ORDERS],
    p: [C; STACK_DIM],
    q: [C; STACK_DIM],
    f_r: C,
}

impl RowSplit {
    /// The split of a system of 2 to [`STACK_DIM`] unknowns whose coefficients fit
    /// [`STACK_VALUES`] and vary with `X` in one row at most (`None` otherwise: several
    /// mounts, say), with its force weights `rhs` and the amplitude's selector.
    pub fn of(system: &System, rhs: &[C; STACK_DIM]) -> Option<RowSplit> {
        let (n, orders) = (system.dim(), system.coeffs.len());
        if !(2..=STACK_DIM).contains(&n) || orders == 0 || orders > STACK_ORDERS || orders * n * n > STACK_VALUES {
            return None;
        }
        let varies =
            |i: usize| system.coeffs.iter().any(|ak| ak[i * n..(i + 1) * n].iter().any(|p| p.coeffs.len() > 1));
        let mut rows = (0..n).filter(|&i| varies(i));
        let row = match (rows.next(), rows.next()) {
            (None, _) => n - 1,
            (Some(r), None) => r,
            _ => return None,
        };
        let mut selector = [0.0; STACK_DIM];
        selector[..n].copy_from_slice(system.amplitude.get(..n)?);
        Some(RowSplit { n, orders, row, rhs: *rhs, selector })
    }

    /// The other rows of the coefficient values `values` (laid out as
    /// [`Dense`](super::small::Dense) holds them) eliminated at `w`: `None` where that cannot
    /// be done well (a value of those rows or a power of `s` not finite, or the rows with the
    /// amplitude's selector singular or near it: the whole system is then solved as it is).
    pub fn eliminate(&self, values: &[f64], w: f64) -> Option<Eliminated> {
        match self.n {
            2 => self.eliminate_n::<2, 4>(values, w),
            3 => self.eliminate_n::<3, 5>(values, w),
            4 => self.eliminate_n::<4, 6>(values, w),
            5 => self.eliminate_n::<5, 7>(values, w),
            6 => self.eliminate_n::<6, 8>(values, w),
            7 => self.eliminate_n::<7, 9>(values, w),
            _ => self.eliminate_n::<STACK_DIM, { STACK_DIM + 2 }>(values, w),
        }
    }

    /// [`eliminate`](Self::eliminate) for `N` unknowns (`M = N + 2`: the matrix with its two
    /// right-hand sides).
    fn eliminate_n<const N: usize, const M: usize>(&self, values: &[f64], w: f64) -> Option<Eliminated> {
        let (orders, row) = (self.orders, self.row);
        let powers = powers_of(w, orders)?;
        // The other rows with their force and the selector's row `b . z = h` in the varying
        // row's place, summed as the dense solve sums; right-hand sides `[f, 0]` and `[0, 1]`.
        let (re, im) = assembled::<N>(values, &powers, orders);
        let mut m = [[ZERO; M]; N];
        let mut size = [[0.0f64; M]; N];
        for (i, m_row) in m.iter_mut().enumerate() {
            if i == row {
                for j in 0..N {
                    m_row[j] = C::new(self.selector[j], 0.0);
                }
                m_row[N + 1] = C::new(1.0, 0.0);
            } else {
                for j in 0..N {
                    m_row[j] = C::new(re[i][j], im[i][j]);
                }
                m_row[N] = self.rhs[i];
            }
        }
        for (size_row, m_row) in size.iter_mut().zip(&m) {
            for (v, x) in size_row.iter_mut().zip(m_row) {
                *v = x.l1_norm();
            }
        }
        // Partial pivoting, each entry's size bound (the sum of the sizes of what was
        // subtracted from it) carried along: a pivot that cancelled to below `GUARD` of its
        // bound has lost digits the whole solve would keep, and declines.
        let mut inv = [ZERO; N];
        for c in 0..N {
            let mut p = c;
            for r in c + 1..N {
                if m[r][c].norm_sqr() > m[p][c].norm_sqr() {
                    p = r;
                }
            }
            let pivot = m[p][c];
            if !(pivot.l1_norm() > GUARD * size[p][c]) || !pivot.norm_sqr().is_finite() {
                return None;
            }
            m.swap(c, p);
            size.swap(c, p);
            inv[c] = pivot.inv();
            for r in c + 1..N {
                let f = m[r][c] * inv[c];
                if f != ZERO {
                    let fs = f.l1_norm();
                    for k in c + 1..M {
                        m[r][k] -= f * m[c][k];
                        size[r][k] += fs * size[c][k];
                    }
                }
            }
        }
        // Back substitution for both right-hand sides: z = p + h q.
        let (mut p, mut q) = ([ZERO; STACK_DIM], [ZERO; STACK_DIM]);
        for r in (0..N).rev() {
            let (mut ap, mut aq) = (m[r][N], m[r][N + 1]);
            for k in r + 1..N {
                ap -= m[r][k] * p[k];
                aq -= m[r][k] * q[k];
            }
            p[r] = ap * inv[r];
            q[r] = aq * inv[r];
        }
        let finite = |v: &C| v.re.is_finite() && v.im.is_finite();
        if !(p[..N].iter().all(finite) && q[..N].iter().all(finite)) {
            return None;
        }
        Some(Eliminated { n: N, orders, row, powers, p, q, f_r: self.rhs[row] })
    }
}

/// How far a pivot may cancel (its size over the sum of the sizes it was formed from) before
/// the elimination declines: past it, more digits are lost than the whole solve loses.
const GUARD: f64 = 1.0 / 16.0;

impl Eliminated {
    /// The amplitude's receptance `b . z` with the varying row of `values` (laid out as the
    /// values [`eliminate`](RowSplit::eliminate) read: its other rows may be of any amplitude
    /// whose constant coefficients are the same bits). `None` where a value of the row is not
    /// finite (solve the whole system); `Some(None)` where the matrix is singular or the
    /// response not finite.
    pub fn receptance(&self, values: &[f64]) -> Option<Option<C>> {
        match self.n {
            2 => self.receptance_n::<2>(values),
            3 => self.receptance_n::<3>(values),
            4 => self.receptance_n::<4>(values),
            5 => self.receptance_n::<5>(values),
            6 => self.receptance_n::<6>(values),
            7 => self.receptance_n::<7>(values),
            _ => self.receptance_n::<STACK_DIM>(values),
        }
    }

    fn receptance_n<const N: usize>(&self, values: &[f64]) -> Option<Option<C>> {
        // The row's entries, order by order (each part summed from +0 by increasing `k`, as the
        // dense solve sums them).
        let (mut re, mut im) = ([0.0f64; N], [0.0f64; N]);
        for k in 0..self.orders {
            let start = k * N * N + self.row * N;
            let row: &[f64; N] = values[start..start + N].try_into().expect("a row of N values");
            let (part, sums) = (self.powers[k], if k % 2 == 0 { &mut re } else { &mut im });
            for (v, &x) in sums.iter_mut().zip(row) {
                *v += part * x;
            }
        }
        if !(re.iter().all(|v| v.is_finite()) && im.iter().all(|v| v.is_finite())) {
            return None;
        }
        let (mut ap, mut aq) = (ZERO, ZERO);
        for j in 0..N {
            let a = C::new(re[j], im[j]);
            ap += a * self.p[j];
            aq += a * self.q[j];
        }
        // a . (p + h q) = f_r.
        if aq == ZERO {
            return Some(None);
        }
        let h = (self.f_r - ap) / aq;
        Some((h.re.is_finite() && h.im.is_finite()).then_some(h))
    }
}
