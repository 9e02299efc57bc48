//! The solver layer: the one-term HBM engine with its analytic Jacobians, linear responses at a
//! frozen amplitude, the one small dense QR the corrector reuses, the fixed-amplitude level set `G(w, X) = F` (the second, independent
//! solver) and pseudo-arclength continuation with its settings, tracer, events and observer.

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
