//! [`Lu`] over buffers it keeps: a factorisation and its solves for a caller that factorises
//! in a loop (the stability samples, a pencil per point), allocating nothing once the buffers
//! have held a factorisation of the size.

use super::{backward_lu, factorise_lu, forward_lu, Lu};

impl Lu {
    /// [`Lu::new`] of the column-major `n x n` matrix `a`, over this one's buffers.
    pub fn refactorise(&mut self, a: &[f64], n: usize) {
        assert_eq!(a.len(), n * n, "LU of a non-square matrix");
        self.n = n;
        self.lu.clear();
        self.lu.extend_from_slice(a);
        self.swaps.clear();
        let (lu, swaps) = (&mut self.lu, &mut self.swaps);
        by_size!(n, |N| factorise_lu(lu, if N == 0 { n } else { N }, |i, piv| swaps.push((i, piv))));
    }

    /// [`Lu::solve`] in place: `x` holds the right-hand sides column by column (`n` rows each)
    /// and is overwritten by the solutions; `false` where `U` has a zero on its diagonal.
    pub fn solve_in_place(&self, x: &mut [f64]) -> bool {
        // By size, as the stability pencils' are (2 to 16 unknowns).
        by_size!(self.n, |N| self.solve_in_place_of::<N>(x))
    }

    /// [`Lu::solve_in_place`] for `N` unknowns, or any number if `N` is 0.
    fn solve_in_place_of<const N: usize>(&self, x: &mut [f64]) -> bool {
        let n = if N == 0 { self.n } else { N };
        let finite_columns = self.finite_columns();
        for col in x.chunks_exact_mut(n.max(1)) {
            for &(i, p) in &self.swaps {
                col.swap(i, p);
            }
            // A column without -0 keeps its leading +0 through the steps above its first nonzero
            // entry, and every other entry too (each step adds a signed zero to it): those steps
            // are skipped. A -0 would become +0 there, so such a column is solved whole.
            let negative_zero = col.iter().any(|v| v.to_bits() == (-0.0f64).to_bits());
            let first = if negative_zero { 0 } else { col.iter().position(|v| *v != 0.0).unwrap_or(n) };
            forward_lu(&self.lu, n, col, first.min(finite_columns));
        }
        x.chunks_exact_mut(n.max(1)).all(|col| backward_lu(&self.lu, n, col))
    }
}
