//! Events along a branch, placed exactly on the arc by [`Tracer::locate_event`]: turning points
//! (`dw/ds = 0`) and the local maxima of any response.

use super::{BranchPoint, ContinuationSettings};
use super::{Sweep, Tracer};
use crate::solve::hbm::HbmProblem;
use serde::Serialize;

/// The event "tangent's frequency component": zero at turning points.
pub fn turning_event(_tracer: &Tracer, p: &BranchPoint) -> f64 {
    p.tangent[p.tangent.len() - 1]
}

/// Derivative along the arc of the amplitude of `selector . q` (up to a positive factor):
/// zero at its local maxima and minima.
pub fn amplitude_slope_event(selector: &[f64]) -> impl Fn(&Tracer, &BranchPoint) -> f64 + '_ {
    move |tracer: &Tracer, p: &BranchPoint| {
        let (s, c) = tracer.problem.harmonic(&p.xi, selector);
        let (mut ds, mut dc) = (0.0, 0.0);
        for (i, &b) in selector.iter().enumerate() {
            ds += b * p.tangent[3 * i + 1] * tracer.scales.xi[3 * i + 1];
            dc += b * p.tangent[3 * i + 2] * tracer.scales.xi[3 * i + 2];
        }
        s * ds + c * dc
    }
}

/// A refined local maximum of one response along a branch.
#[derive(Clone, Debug, Serialize)]
pub struct Maximum {
    pub freq_hz: f64,
    /// Response amplitude, m p-p.
    pub amplitude_pp_m: f64,
    /// Mount amplitude there, m p-p.
    pub x_pp_m: f64,
    pub index: usize,
    /// Every mount's amplitude there, m p-p (systems A and B: the one `x_pp_m`).
    #[serde(skip)]
    pub mount_x_pp_m: Vec<f64>,
    /// Placed exactly on the arc; `false` where the event could not be located and the larger
    /// of the two computed points that bracket it stands in.
    pub refined: bool,
}

/// Derivative along the arc of `w^power` times the amplitude of `selector . q` (up to a
/// positive factor): with one harmonic the velocity amplitude is `w X` (`power` 1) and the
/// acceleration's `w^2 X` (`power` 2). `d(w^2p A^2)/ds / (2 w^2p) = (s s' + c c') + p (s^2 + c^2) w'/w`.
pub fn weighted_amplitude_slope_event(selector: &[f64], power: i32) -> impl Fn(&Tracer, &BranchPoint) -> f64 + '_ {
    let slope = amplitude_slope_event(selector);
    move |tracer: &Tracer, p: &BranchPoint| {
        let (s, c) = tracer.problem.harmonic(&p.xi, selector);
        let dw = p.tangent[p.tangent.len() - 1] * tracer.scales.w;
        slope(tracer, p) + f64::from(power) * (s * s + c * c) * dw / p.w
    }
}

/// All local maxima of the amplitude of `selector . q` along a sweep, placed exactly.
pub fn local_maxima(
    problem: &HbmProblem,
    sweep: &Sweep,
    selector: &[f64],
    settings: &ContinuationSettings,
) -> Vec<Maximum> {
    maxima_by(problem, sweep, selector, settings, 0, &amplitude_slope_event(selector))
}

/// All local maxima of `w^power` times the amplitude of `selector . q` (velocity: 1,
/// acceleration: 2) along a sweep, placed exactly; they lie at other frequencies than the
/// displacement's. `amplitude_pp_m` stays the displacement amplitude at each maximum.
pub fn local_maxima_weighted(
    problem: &HbmProblem,
    sweep: &Sweep,
    selector: &[f64],
    settings: &ContinuationSettings,
    power: i32,
) -> Vec<Maximum> {
    if power == 0 {
        return local_maxima(problem, sweep, selector, settings);
    }
    maxima_by(problem, sweep, selector, settings, power, &weighted_amplitude_slope_event(selector, power))
}

fn maxima_by(
    problem: &HbmProblem,
    sweep: &Sweep,
    selector: &[f64],
    settings: &ContinuationSettings,
    power: i32,
    event: &dyn Fn(&Tracer, &BranchPoint) -> f64,
) -> Vec<Maximum> {
    let tracer = Tracer::new(problem, sweep.scales.clone(), settings.clone());
    let mut out = Vec::new();
    for i in 0..sweep.points.len().saturating_sub(1) {
        let (a, b) = (&sweep.points[i], &sweep.points[i + 1]);
        let (ga, gb) = (event(&tracer, a), event(&tracer, b));
        if ga > 0.0 && gb <= 0.0 {
            let located = if gb == 0.0 { Some(b.clone()) } else { tracer.locate_event(a, b, event) };
            let refined = located.is_some();
            let p = located.unwrap_or_else(|| {
                let amp = |p: &BranchPoint| problem.amplitude_pp(&p.xi, selector) * p.w.powi(power);
                if amp(a) >= amp(b) {
                    a.clone()
                } else {
                    b.clone()
                }
            });
            out.push(Maximum {
                freq_hz: p.freq_hz(),
                amplitude_pp_m: problem.amplitude_pp(&p.xi, selector),
                x_pp_m: p.x_pp_m,
                mount_x_pp_m: problem.mount_amplitudes_pp(&p.xi),
                index: i,
                refined,
            });
        }
    }
    out
}
