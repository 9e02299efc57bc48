//! The inverse problem: the force whose connected branch reaches a target `X_max`, found by a
//! safeguarded secant iteration on `ln F` over whole sweeps.

use crate::analysis::error::AnalysisError;
use crate::analysis::x_max::sweep_x_max_checked;
use crate::model::system::System;
use crate::solve::continuation::{sweep, ContinuationSettings, NoObserver, Observer, StopReason, Sweep, TWO_PI};
use crate::solve::hbm::HbmProblem;
use crate::solve::linear::{level_function, linspace};

/// The solution of the inverse problem.
#[derive(Clone, Debug)]
pub struct ForceForXMax {
    pub force: f64,
    pub x_max_pp_m: f64,
    pub x_max_freq_hz: f64,
    pub sweep: Sweep,
    pub sweeps_run: usize,
}

/// Finds `F` such that the largest mount amplitude on the branch connected to the sweep's start
/// equals `target_pp_m`. Safeguarded secant iteration on `ln F` (the response is nearly
/// proportional to `F`), bracketed by bisection; a sweep that stops early counts as too large.
pub fn force_for_x_max(
    system: &System,
    target_pp_m: f64,
    settings: &ContinuationSettings,
) -> Result<ForceForXMax, AnalysisError> {
    force_for_x_max_observed(system, target_pp_m, settings, &mut NoObserver)
}

/// [`force_for_x_max`] with every step of every sweep it runs going to `observer`; an
/// interrupted sweep ends the iteration with [`AnalysisError::Interrupted`].
pub fn force_for_x_max_observed(
    system: &System,
    target_pp_m: f64,
    settings: &ContinuationSettings,
    observer: &mut dyn Observer,
) -> Result<ForceForXMax, AnalysisError> {
    match force_for_x_max_or_interrupted(system, target_pp_m, settings, observer)? {
        InverseEnd::Found(found) => Ok(found),
        InverseEnd::Interrupted { force, sweep, .. } => {
            let freq_hz = match sweep.stop {
                StopReason::Interrupted { freq_hz, .. } => freq_hz,
                _ => sweep.points.last().map_or(f64::NAN, |p| p.freq_hz()),
            };
            Err(AnalysisError::Interrupted { freq_hz, force_n: force })
        }
    }
}

/// How an observed search for the force ended: found, or interrupted by the observer (Ctrl-C)
/// in the sweep at a trial `force` (not the target's), whose points are kept.
#[derive(Clone, Debug)]
pub enum InverseEnd {
    Found(ForceForXMax),
    Interrupted { force: f64, sweep: Sweep, sweeps_run: usize },
}

/// [`force_for_x_max_observed`] that keeps the interrupted sweep (what a command writes when
/// the user stops it).
pub fn force_for_x_max_or_interrupted(
    system: &System,
    target_pp_m: f64,
    settings: &ContinuationSettings,
    observer: &mut dyn Observer,
) -> Result<InverseEnd, AnalysisError> {
    let f = first_force_guess(system, target_pp_m, settings)?;
    // h(ln F) = ln(X_max(F) / target): nearly linear with slope 1. Secant steps, kept inside
    // the bracket [lo, hi] (bisection in ln F when a step leaves it or a sweep stops early).
    let mut bracket = SecantBracket { lo: None, hi: None, prev: None, last_err: None, last_lo_x: 0.0 };
    let mut lf = f.ln();
    let mut runs = 0;
    for _ in 0..200 {
        runs += 1;
        let force = lf.exp();
        let problem = HbmProblem::new(system, force);
        let outcome = sweep(&problem, settings, observer);
        if let Ok(s) = &outcome {
            if matches!(s.stop, StopReason::Interrupted { .. }) || observer.interrupted() {
                return Ok(InverseEnd::Interrupted { force, sweep: outcome.unwrap(), sweeps_run: runs });
            }
        }
        if observer.interrupted() {
            return Err(AnalysisError::Interrupted { freq_hz: settings.freq_from_hz, force_n: force });
        }
        let h = match &outcome {
            Ok(s) if s.stop.is_completed() => {
                let (fx, xm) = verified_x_max(&problem, s, settings)
                    .ok_or(AnalysisError::Unverified { force_n: force, target_pp_mm: target_pp_m * 1e3 })?;
                let h = (xm / target_pp_m).ln();
                if h.abs() < 1e-11 {
                    return Ok(InverseEnd::Found(ForceForXMax {
                        force,
                        x_max_pp_m: xm,
                        x_max_freq_hz: fx,
                        sweep: outcome.unwrap(),
                        sweeps_run: runs,
                    }));
                }
                if h < 0.0 {
                    bracket.last_lo_x = xm;
                }
                h
            }
            Ok(s) => {
                bracket.last_err = Some(s.stop.describe());
                f64::INFINITY
            }
            Err(e) => {
                bracket.last_err = Some(e.to_string());
                f64::INFINITY
            }
        };
        lf = bracket.next(lf, h, target_pp_m)?;
    }
    Err(AnalysisError::Unreachable { target_pp_mm: target_pp_m * 1e3, why: "the iteration did not converge".into() })
}

/// `X_max` of a sweep, verified: placed exactly on the arc, or, where that failed, by the level
/// set's own refinement of the peak near the largest computed point (`None` if neither can).
fn verified_x_max(problem: &HbmProblem, s: &Sweep, settings: &ContinuationSettings) -> Option<(f64, f64)> {
    let m = sweep_x_max_checked(problem, s, settings);
    if m.refined {
        return Some((m.freq_hz, m.x_pp_m));
    }
    let reach = 0.5; // Hz (and ln X): a few continuation steps around the computed point
    crate::solve::levelset::refine_mount_peak(problem.system, problem.force, m.freq_hz, m.x_pp_m, reach)
        .filter(|p| p.x_pp_m >= m.x_pp_m * (1.0 - 1e-9))
        .map(|p| (p.freq_hz, p.x_pp_m))
}

/// The linear first guess of [`force_for_x_max`]: the smallest force that reaches the target
/// with X frozen there, after checking that the target can be reached at all.
fn first_force_guess(system: &System, target_pp_m: f64, settings: &ContinuationSettings) -> Result<f64, AnalysisError> {
    if !(target_pp_m.is_finite() && target_pp_m > 0.0) {
        return Err(AnalysisError::Invalid(format!("X_max must be positive, got {} mm p-p", target_pp_m * 1e3)));
    }
    if let Some((name, _)) = system.violated_constraint(target_pp_m) {
        return Err(AnalysisError::Unreachable {
            target_pp_mm: target_pp_m * 1e3,
            why: format!("{name} <= 0 at that amplitude"),
        });
    }
    let freqs = linspace(settings.freq_from_hz, settings.freq_to_hz, 400);
    let f = freqs.iter().map(|&fr| level_function(system, TWO_PI * fr, target_pp_m)).fold(f64::INFINITY, f64::min);
    if !f.is_finite() {
        return Err(AnalysisError::Unreachable { target_pp_mm: target_pp_m * 1e3, why: "singular system".into() });
    }
    Ok(f)
}

/// The safeguarded secant iteration of [`force_for_x_max`] on `h(ln F)`: the bracket so far,
/// the previous step, and what to say if X_max turns out to jump.
struct SecantBracket {
    /// (ln F, h < 0)
    lo: Option<(f64, f64)>,
    /// (ln F, h > 0, or +inf for a failed sweep)
    hi: Option<(f64, f64)>,
    prev: Option<(f64, f64)>,
    last_err: Option<String>,
    last_lo_x: f64,
}

impl SecantBracket {
    /// The next `ln F` after `h` at `lf`; an error once the bracket closes on a jump.
    fn next(&mut self, lf: f64, h: f64, target_pp_m: f64) -> Result<f64, AnalysisError> {
        if h < 0.0 {
            self.lo = Some((lf, h));
        } else {
            self.hi = Some((lf, h));
        }
        let mut next = match self.prev {
            Some((pl, ph)) if h.is_finite() && ph.is_finite() && ph != h => lf - h * (lf - pl) / (h - ph),
            _ if h.is_finite() => lf - h,
            _ => f64::NAN,
        };
        self.prev = Some((lf, h));
        match (self.lo, self.hi) {
            (Some((l, _)), Some((u, _))) => {
                if !(next > l && next < u) {
                    next = 0.5 * (l + u);
                }
                if (u - l) < 1e-10 {
                    return Err(AnalysisError::Unreachable {
                        target_pp_mm: target_pp_m * 1e3,
                        why: format!(
                            "X_max jumps at F = {:.6} N from {:.4} mm p-p{}",
                            l.exp(),
                            self.last_lo_x * 1e3,
                            self.last_err.as_ref().map(|e| format!(" ({e})")).unwrap_or_default()
                        ),
                    });
                }
            }
            (Some((l, _)), None) if !next.is_finite() || next <= l => next = l + 0.7,
            (None, Some((u, _))) if !next.is_finite() || next >= u => next = u - 0.7,
            _ => {}
        }
        Ok(next)
    }
}
