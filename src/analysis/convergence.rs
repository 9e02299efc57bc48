//! The convergence study of Section 3.7: the largest force at which a sweep of a given HBM
//! order still completes.

use crate::analysis::x_max::sweep_x_max;
use crate::model::system::System;
use crate::solve::continuation::{sweep, ContinuationSettings, NoObserver};
use crate::solve::hbm::HbmProblem;
use serde::Serialize;

/// One row of the Section 3.7 convergence study.
#[derive(Clone, Debug, Serialize)]
pub struct ConvergenceRow {
    pub order: usize,
    /// Largest force (N) at which the sweep over the band still completes.
    pub largest_force_n: f64,
    /// `X_max` reached at that force, mm p-p.
    pub x_max_pp_mm: f64,
    /// Why a sweep at a slightly larger force stops (or `None` if none failed below the cap).
    pub failure: Option<String>,
    /// The first force tried (N); `largest_force_n` is 0 where even it fails (not in the JSON:
    /// the row's `failure` says why).
    #[serde(skip)]
    pub smallest_force_tried_n: f64,
}

/// Bisects on the force for the largest that still completes a sweep (up to `force_cap`).
pub fn largest_converging_force(
    system: &System,
    order: usize,
    settings: &ContinuationSettings,
    force_cap: f64,
) -> ConvergenceRow {
    let ok = |f: f64| -> Result<(f64, f64), String> {
        let problem = HbmProblem::new(system, f);
        match sweep(&problem, settings, &mut NoObserver) {
            Ok(s) if s.stop.is_completed() => Ok(sweep_x_max(&problem, &s, settings)),
            Ok(s) => Err(s.stop.describe()),
            Err(e) => Err(e.to_string()),
        }
    };
    // Small forces always converge (Section 3.7): start at 20 N, double, then bisect.
    let mut lo = 20.0_f64.min(force_cap);
    let mut lo_x = match ok(lo) {
        Ok((_, x)) => x,
        Err(e) => {
            return ConvergenceRow {
                order,
                largest_force_n: 0.0,
                x_max_pp_mm: 0.0,
                failure: Some(e),
                smallest_force_tried_n: lo,
            }
        }
    };
    let mut hi = None;
    let mut failure = None;
    while hi.is_none() && lo < force_cap {
        let f = (lo * 2.0).min(force_cap);
        match ok(f) {
            Ok((_, x)) => {
                lo = f;
                lo_x = x;
            }
            Err(e) => {
                hi = Some(f);
                failure = Some(e);
            }
        }
    }
    if let Some(mut h) = hi {
        while (h - lo) > 2e-4 * h {
            let m = 0.5 * (lo + h);
            match ok(m) {
                Ok((_, x)) => {
                    lo = m;
                    lo_x = x;
                }
                Err(e) => {
                    h = m;
                    failure = Some(e);
                }
            }
        }
    }
    ConvergenceRow {
        order,
        largest_force_n: lo,
        x_max_pp_mm: lo_x * 1e3,
        failure,
        smallest_force_tried_n: 20.0_f64.min(force_cap),
    }
}
