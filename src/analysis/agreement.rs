//! How far the two solvers disagree, and the tolerance within which a result counts as checked:
//! continuation against the level set (one mount), or against every mount frozen at its own
//! amplitude (several mounts).

use crate::solve::continuation::Sweep;
use crate::solve::hbm::HbmProblem;
use serde::Serialize;

/// The largest relative disagreement of continuation and level set that a result may have and
/// still count as checked: `|G - F| / F`, `|dX| / X` at the level-set vertices, and `X_max`.
pub const AGREEMENT_TOLERANCE: f64 = 1e-6;

/// How far the two methods disagree on the connected branch.
#[derive(Clone, Debug, Serialize)]
pub struct Agreement {
    /// max over continuation points of `|G(w, X) - F| / F`.
    pub max_level_residual: f64,
    /// max over level-set vertices of the relative amplitude difference to the continuation
    /// branch at the same frequency (Newton from the nearest continuation point).
    pub max_relative_x_difference: f64,
    /// at which frequency that occurs
    pub worst_freq_hz: f64,
    /// `X_max` by the level set (refined peaks) relative to the continuation's.
    pub x_max_relative_difference: f64,
    /// `X_max` by continuation and by the level set, mm p-p.
    pub x_max_continuation_pp_mm: f64,
    pub x_max_level_set_pp_mm: f64,
    pub vertices_compared: usize,
    /// Every figure within [`AGREEMENT_TOLERANCE`] (and vertices were compared).
    pub within_tolerance: bool,
    pub tolerance: f64,
    /// Several mounts: every mount frozen at its `X_i` against the continuation (the level-set
    /// fields are then `null`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frozen_mounts: Option<FrozenCheck>,
    /// The level set was taken once more on a finer grid (the first grid's disagreed): its
    /// cells, `[frequencies, amplitudes]`. Absent where the first grid agreed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refined_grid: Option<[usize; 2]>,
}

impl Agreement {
    /// The disagreement when the level set has no branch from the band's start to compare with.
    pub fn no_level_branch() -> Agreement {
        Agreement {
            max_level_residual: f64::NAN,
            max_relative_x_difference: f64::NAN,
            worst_freq_hz: f64::NAN,
            x_max_relative_difference: f64::NAN,
            x_max_continuation_pp_mm: f64::NAN,
            x_max_level_set_pp_mm: f64::NAN,
            vertices_compared: 0,
            within_tolerance: false,
            tolerance: AGREEMENT_TOLERANCE,
            frozen_mounts: None,
            refined_grid: None,
        }
    }

    /// One line: `|G - F|/F 3.1e-14, |dX|/X 1.2e-13 (312 vertices), X_max 2.5000 / 2.5000 mm`.
    pub fn describe(&self) -> String {
        format!(
            "|G - F|/F {:.1e}, |dX|/X {:.1e} ({} vertices), X_max {:.4} mm (continuation) / {:.4} mm (level set){}",
            self.max_level_residual,
            self.max_relative_x_difference,
            self.vertices_compared,
            self.x_max_continuation_pp_mm,
            self.x_max_level_set_pp_mm,
            if self.within_tolerance {
                String::new()
            } else {
                format!(" — OUTSIDE the tolerance {:.0e}", self.tolerance)
            },
        ) + &self
            .refined_grid
            .map_or(String::new(), |[nf, nx]| format!(" (on a finer level-set grid, {nf} x {nx}: the first disagreed)"))
    }
}

/// The second solver for several mounts: at every converged point, every mount frozen at its
/// own `X_i` makes the system linear; its response must reproduce every `X_i = 2 |b_i . q|`.
#[derive(Clone, Debug, Serialize)]
pub struct FrozenCheck {
    /// max over points and mounts of `|X_i(linear) - X_i| / X_i`.
    pub max_relative_mismatch: f64,
    pub worst_freq_hz: f64,
    pub worst_mount: String,
    pub points_compared: usize,
}

/// [`FrozenCheck`] of a sweep.
pub fn frozen_mount_check(problem: &HbmProblem, s: &Sweep) -> FrozenCheck {
    let system = problem.system;
    let mut check = FrozenCheck {
        max_relative_mismatch: 0.0,
        worst_freq_hz: f64::NAN,
        worst_mount: String::new(),
        points_compared: 0,
    };
    for p in &s.points {
        let xs = problem.mount_amplitudes_pp(&p.xi);
        let Some(z) = crate::solve::linear::Frozen::at_amplitudes(system, &xs).unit_response(p.w) else {
            check.max_relative_mismatch = f64::INFINITY;
            continue;
        };
        check.points_compared += 1;
        for (m, &x) in system.mounts.iter().zip(&xs) {
            let h: nalgebra::Complex<f64> = m.selector.iter().zip(z.iter()).map(|(&b, zi)| zi * b).sum();
            let x_linear = 2.0 * problem.force * h.norm();
            let rel = if x > 0.0 { (x_linear - x).abs() / x } else { x_linear };
            if rel > check.max_relative_mismatch || rel.is_nan() {
                check.max_relative_mismatch = rel;
                check.worst_freq_hz = p.freq_hz();
                check.worst_mount = m.name.clone();
            }
        }
    }
    check
}

impl Agreement {
    /// The agreement of a several-mount sweep: no level set, the frozen-mount check only.
    pub fn frozen_only(check: &FrozenCheck, x_max_pp_mm: f64) -> Agreement {
        Agreement {
            max_level_residual: f64::NAN,
            max_relative_x_difference: check.max_relative_mismatch,
            worst_freq_hz: check.worst_freq_hz,
            x_max_relative_difference: f64::NAN,
            x_max_continuation_pp_mm: x_max_pp_mm,
            x_max_level_set_pp_mm: f64::NAN,
            vertices_compared: 0,
            within_tolerance: check.points_compared > 0 && check.max_relative_mismatch <= AGREEMENT_TOLERANCE,
            tolerance: AGREEMENT_TOLERANCE,
            frozen_mounts: Some(check.clone()),
            refined_grid: None,
        }
    }
}
