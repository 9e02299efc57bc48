//! What engineers ask of the solvers, one question a file: the force for a target `X_max` (the
//! inverse problem, `inverse`), the largest amplitudes of a sweep (`x_max`), the maxima of the
//! responses (`peaks`) and the modes they grow from (`mode_labels`), isolated branches from the level set (`isolated`), the
//! agreement of both methods (`agreement`, `level_set_check`), backbones with the Duffing and
//! asymmetric comparisons of Eqs. 34-35 (`backbone`), and the convergence study of Section 3.7
//! (`convergence`). Their items are re-exported here, so callers name them `analysis::...`.

mod agreement;
mod backbone;
pub mod chain;
mod convergence;
pub mod data_range;
pub mod decoupling;
mod error;
mod inverse;
pub mod isolated;
mod level_set_check;
pub mod mode_labels;
mod peaks;
pub mod plausible;
pub mod report;
pub mod response_quantity;
pub mod rig;
pub mod stepped;
pub mod study;
pub mod uncertainty;
pub mod watch;
mod x_max;

pub use agreement::{frozen_mount_check, Agreement, FrozenCheck, AGREEMENT_TOLERANCE};
pub use backbone::{backbone_direct, fit_classical_backbones, BackbonePoint, ClassicalBackbone};
pub use convergence::{largest_converging_force, ConvergenceRow};
pub use error::AnalysisError;
pub use inverse::{
    force_for_x_max, force_for_x_max_observed, force_for_x_max_or_interrupted, ForceForXMax, InverseEnd,
};
pub use isolated::{isolated_branches, validate_isolated_branches, BranchNote, IsolatedBranch};
pub use level_set_check::{
    check_against_level_set, check_against_level_set_until, compare_methods, level_grid_for, level_grid_taller,
    vertex_differences,
};
pub use mode_labels::{labelling_amplitude_pp_m, mode_labels};
pub use peaks::{linear_modes_hz, nearest_mode, peaks_labelled, peaks_of, response_modes_hz, Peak};
pub use x_max::{mount_x_maxima, sweep_observed, sweep_x_max, sweep_x_max_checked, x_max_of, XMax};
