//! The largest mount amplitude of a sweep (`X_max`), of the target mount or of every mount: the
//! refined local maxima and the end points of the branch.

use crate::model::system::System;
use crate::solve::continuation::{
    local_maxima, sweep, ContinuationError, ContinuationSettings, Maximum, Observer, Sweep,
};
use crate::solve::hbm::HbmProblem;
use serde::Serialize;

/// The largest mount amplitude on a sweep, where it is, and whether it was placed exactly.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct XMax {
    pub freq_hz: f64,
    pub x_pp_m: f64,
    /// `false` when the event refinement failed at that maximum and the largest computed point
    /// stands in (a lower bound).
    pub refined: bool,
}

/// The largest mount amplitude on a sweep: the refined local maxima and the end points (exact
/// points of the branch); a maximum whose refinement failed counts with its largest computed
/// point and says so.
pub fn sweep_x_max_checked(problem: &HbmProblem, s: &Sweep, settings: &ContinuationSettings) -> XMax {
    x_max_of(s, &local_maxima(problem, s, &problem.system.amplitude, settings))
}

/// [`sweep_x_max_checked`] from the sweep's local maxima of the mount amplitude, already found.
pub fn x_max_of(s: &Sweep, mount_maxima: &[Maximum]) -> XMax {
    let mut best = XMax { freq_hz: f64::NAN, x_pp_m: 0.0, refined: true };
    for p in [s.points.first(), s.points.last()].into_iter().flatten() {
        if p.x_pp_m > best.x_pp_m {
            best = XMax { freq_hz: p.freq_hz(), x_pp_m: p.x_pp_m, refined: true };
        }
    }
    for m in mount_maxima {
        if m.x_pp_m > best.x_pp_m {
            best = XMax { freq_hz: m.freq_hz, x_pp_m: m.x_pp_m, refined: m.refined };
        }
    }
    best
}

/// Every mount's largest amplitude on a sweep (in `System::mounts` order): its refined local
/// maxima and the end points, as [`sweep_x_max_checked`] does for the target mount.
pub fn mount_x_maxima(problem: &HbmProblem, s: &Sweep, settings: &ContinuationSettings) -> Vec<XMax> {
    let ends: Vec<_> = [s.points.first(), s.points.last()].into_iter().flatten().collect();
    problem
        .system
        .mounts
        .iter()
        .map(|m| {
            let mut best = XMax { freq_hz: f64::NAN, x_pp_m: 0.0, refined: true };
            for p in &ends {
                let x = problem.amplitude_pp(&p.xi, &m.selector);
                if x > best.x_pp_m {
                    best = XMax { freq_hz: p.freq_hz(), x_pp_m: x, refined: true };
                }
            }
            for mx in local_maxima(problem, s, &m.selector, settings) {
                if mx.amplitude_pp_m > best.x_pp_m {
                    best = XMax { freq_hz: mx.freq_hz, x_pp_m: mx.amplitude_pp_m, refined: mx.refined };
                }
            }
            best
        })
        .collect()
}

/// The largest mount amplitude on a sweep (refined maxima and the end points), with its
/// frequency: `(freq_hz, x_pp_m)` of [`sweep_x_max_checked`].
pub fn sweep_x_max(problem: &HbmProblem, s: &Sweep, settings: &ContinuationSettings) -> (f64, f64) {
    let m = sweep_x_max_checked(problem, s, settings);
    (m.freq_hz, m.x_pp_m)
}

/// Runs one sweep with an observer (for callers that watch progress).
pub fn sweep_observed(
    system: &System,
    force: f64,
    settings: &ContinuationSettings,
    observer: &mut dyn Observer,
) -> Result<Sweep, ContinuationError> {
    let problem = HbmProblem::new(system, force);
    sweep(&problem, settings, observer)
}
