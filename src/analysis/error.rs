//! Why an analysis gave no answer: the continuation failed, no force reaches the target, the
//! target itself is invalid, the maximum could not be verified, or the user interrupted.

use crate::solve::continuation::ContinuationError;

#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum AnalysisError {
    #[error(transparent)]
    Continuation(#[from] ContinuationError),
    #[error("no force gives X_max = {target_pp_mm} mm p-p: {why}")]
    Unreachable { target_pp_mm: f64, why: String },
    #[error("invalid target: {0}")]
    Invalid(String),
    #[error("the maximum of the sweep at F = {force_n:.4} N (target X_max = {target_pp_mm} mm p-p) could not be placed exactly, and the level set does not confirm it: no force is returned unverified")]
    Unverified { force_n: f64, target_pp_mm: f64 },
    #[error("interrupted at {freq_hz:.3} Hz while sweeping with F = {force_n:.3} N")]
    Interrupted { freq_hz: f64, force_n: f64 },
    /// The start point is non-physical: which mount, and which way to move the force
    /// (`plausible::non_physical_start`).
    #[error("{0}")]
    NonPhysicalStart(String),
}

impl AnalysisError {
    /// A sweep's error at `force`: a non-physical start says which mount and which way.
    pub fn of_sweep(system: &crate::model::system::System, force_n: f64, e: ContinuationError) -> AnalysisError {
        match e {
            ContinuationError::StartNonPhysical { freq_hz, x_pp_mm, parameter } => AnalysisError::NonPhysicalStart(
                crate::analysis::plausible::non_physical_start(system, force_n, freq_hz, x_pp_mm, &parameter),
            ),
            e => AnalysisError::Continuation(e),
        }
    }
}
