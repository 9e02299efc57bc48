//! The solver layer: the one-term HBM engine with its analytic Jacobians, linear responses at a
//! frozen amplitude, the one small dense QR the corrector reuses, the fixed-amplitude level set `G(w, X) = F` (the second, independent
//! solver) and pseudo-arclength continuation with its settings, tracer, events and observer.

/// `$f` with the size `$n` a constant `$N` from 2 to 16, and `0` (meaning any size) otherwise:
/// with the size a constant a small dense kernel's index arithmetic folds and its loops
/// unroll, each copy doing the same operations in the same order. Defined before the modules
/// below, so that each of them can use it.
macro_rules! by_size {
    ($n:expr, |$N:ident| $f:expr) => {
        by_size!(@ $n, $N, $f, 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16)
    };
    (@ $n:expr, $N:ident, $f:expr, $($size:literal)*) => {
        match $n {
            $($size => {
                const $N: usize = $size;
                $f
            })*
            _ => {
                const $N: usize = 0;
                $f
            }
        }
    };
}

pub mod continuation;
pub mod dense;
pub mod hbm;
pub mod least_squares;
pub mod levelset;
pub mod linear;
pub mod modes;
pub mod modulus;
pub mod stability;
#[cfg(test)]
mod test_random;
pub mod two_mounts;
