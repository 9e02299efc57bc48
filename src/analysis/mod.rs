//! What engineers ask of the solvers: the force for a target `X_max` (the inverse problem),
//! the whole response at that force (connected branch by continuation, isolated branches from
//! the level set), the agreement of both methods, backbones, the Duffing and asymmetric
//! comparisons (Eqs. 34-35), and the convergence study of Section 3.7.

pub mod decoupling;
pub mod isolated;
pub mod report;
pub mod stepped;
pub mod study;
pub mod uncertainty;

pub use isolated::{validate_isolated_branches, BranchNote};

use crate::model::system::System;
use crate::solve::continuation::{
    local_maxima, sweep, ContinuationError, ContinuationSettings, Maximum, NoObserver, Observer, StopReason, Sweep,
    Tracer, TurningPoint, TWO_PI,
};
use crate::solve::hbm::HbmProblem;
use crate::solve::levelset::{branch_mount_maxima, BranchKind, LevelBranch, LevelGrid, LevelPoint};
use crate::solve::linear::{level_function, linspace};
use serde::Serialize;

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
}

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
            if let StopReason::Interrupted { freq_hz, .. } = s.stop {
                return Err(AnalysisError::Interrupted { freq_hz, force_n: force });
            }
        }
        let h = match &outcome {
            Ok(s) if s.stop.is_completed() => {
                let (fx, xm) = verified_x_max(&problem, s, settings)
                    .ok_or(AnalysisError::Unverified { force_n: force, target_pp_mm: target_pp_m * 1e3 })?;
                let h = (xm / target_pp_m).ln();
                if h.abs() < 1e-11 {
                    return Ok(ForceForXMax {
                        force,
                        x_max_pp_m: xm,
                        x_max_freq_hz: fx,
                        sweep: outcome.unwrap(),
                        sweeps_run: runs,
                    });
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

/// A local maximum of a response, for reports.
#[derive(Clone, Debug, Serialize)]
pub struct Peak {
    pub response: String,
    pub freq_hz: f64,
    /// Response amplitude, mm p-p.
    pub x_pp_mm: f64,
    /// Mount amplitude there, mm p-p.
    pub mount_x_pp_mm: f64,
    /// Mode number (1, 2, 3 ...) by the nearest linear resonance, where known.
    pub mode: Option<usize>,
}

/// Maxima of every response of a sweep.
pub fn peaks_of(problem: &HbmProblem, s: &Sweep, settings: &ContinuationSettings, modes_hz: &[f64]) -> Vec<Peak> {
    let mut out = Vec::new();
    for r in &problem.system.responses {
        for m in local_maxima(problem, s, &r.selector, settings) {
            out.push(peak_from(&r.name, &m, modes_hz));
        }
    }
    out
}

fn peak_from(response: &str, m: &Maximum, modes_hz: &[f64]) -> Peak {
    Peak {
        response: response.to_string(),
        freq_hz: m.freq_hz,
        x_pp_mm: m.amplitude_pp_m * 1e3,
        mount_x_pp_mm: m.x_pp_m * 1e3,
        mode: nearest_mode(m.freq_hz, modes_hz),
    }
}

pub fn nearest_mode(freq_hz: f64, modes_hz: &[f64]) -> Option<usize> {
    modes_hz
        .iter()
        .enumerate()
        .min_by(|a, b| (a.1.ln() - freq_hz.ln()).abs().total_cmp(&(b.1.ln() - freq_hz.ln()).abs()))
        .map(|(i, _)| i + 1)
}

/// Damped natural frequencies of the system frozen at `x_pp_m`, for labelling modes.
pub fn linear_modes_hz(system: &System, x_pp_m: f64) -> Vec<f64> {
    crate::solve::linear::modes(system, x_pp_m).iter().map(|m| m.freq_hz).collect()
}

/// The resonances a response shows: the peaks of its linear FRF over `[from_hz, to_hz]`
/// (`points` frequencies) with every mount frozen at `x_pp_m`. Unlike [`linear_modes_hz`] it
/// leaves out modes the force does not excite or the response does not see (two identical
/// mounts in parallel: their fluid columns swinging against each other), so that "mode 2" of
/// a response means its second peak.
pub fn response_modes_hz(
    system: &System,
    selector: &[f64],
    x_pp_m: f64,
    band_hz: (f64, f64),
    points: usize,
) -> Vec<f64> {
    let freqs = linspace(band_hz.0, band_hz.1, points.max(3));
    let frf = crate::solve::linear::linear_frf(system, selector, &freqs, x_pp_m);
    frf.windows(3)
        .filter(|w| w[1].magnitude_m_per_n > w[0].magnitude_m_per_n && w[1].magnitude_m_per_n >= w[2].magnitude_m_per_n)
        .map(|w| w[1].freq_hz)
        .collect()
}

/// An isolated branch at the analysed force, with its largest mount amplitude.
#[derive(Clone, Debug, Serialize)]
pub struct IsolatedBranch {
    pub kind: BranchKind,
    pub points: Vec<LevelPoint>,
    pub max_freq_hz: f64,
    pub max_x_pp_mm: f64,
    /// Its maximum exceeds the connected branch's `X_max`: a steady state a sweep misses.
    pub exceeds_x_max: bool,
    pub reaches_amplitude_limit: bool,
    /// Its maximum lies beyond the amplitudes of the mount data (an extrapolated fit).
    pub beyond_data_range: bool,
    /// Traced by continuation from a level-set point, where that worked (method check).
    pub continuation_points: Option<usize>,
    /// The largest mount amplitude of that continuation trace (refined), mm p-p.
    pub continuation_max_x_pp_mm: Option<f64>,
    /// How the continuation trace ended (`the isolated branch closed on itself` ...).
    pub continuation_stop: Option<String>,
    /// Which solver produced `points`: `level_set` (vertices), or `continuation` once traced.
    pub method: &'static str,
    /// The maximum is placed exactly on the arc (`false`: a level-set vertex or computed point).
    pub max_refined: bool,
    /// Turning points of the traced branch, placed on the arc.
    pub turning_points: Vec<TurningPoint>,
    /// The connected branch's `X_max` at the same force, m p-p (what `exceeds_x_max` compares).
    pub connected_x_max_pp_m: f64,
    /// The level set's own vertices of the branch (kept when `points` become the trace's).
    pub vertices: Vec<LevelPoint>,
    /// Each point's amplitude of every mount (m p-p) where they differ (a two-mount level set);
    /// empty: every mount at the point's `X`.
    #[serde(skip)]
    pub mount_x_pp_m: Vec<Vec<f64>>,
}

impl IsolatedBranch {
    /// The receptance of `selector` at point `k` of `points`: the linear response with every
    /// mount frozen at its amplitude there (m/N, complex).
    pub fn receptance_at(&self, system: &System, k: usize, selector: &[f64]) -> Option<nalgebra::Complex<f64>> {
        let p = &self.points[k];
        let xs = self.mount_x_pp_m.get(k).cloned().unwrap_or_else(|| vec![p.x_pp_m; system.mounts.len().max(1)]);
        crate::solve::linear::Frozen::at_amplitudes(system, &xs).receptance(selector, TWO_PI * p.freq_hz)
    }
}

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

/// Compares a continuation sweep with the connected level-set branch at the same force
/// (`None` where the level set has none). Pieces of the connected branch that the grid cut
/// off as loops (a narrow fold tip between two grid amplitudes, say) count with it: a loop
/// every vertex of which lies on the continuation branch (to the tolerance) is the same
/// solutions, so its vertices are compared and its maxima taken for `X_max` too.
pub fn compare_methods(
    problem: &HbmProblem,
    s: &Sweep,
    branches: &[LevelBranch],
    settings: &ContinuationSettings,
) -> Option<Agreement> {
    let connected = branches.iter().find(|b| b.kind == BranchKind::Connected)?;
    let system = problem.system;
    let force = problem.force;
    let mut max_level_residual: f64 = 0.0;
    for p in &s.points {
        let g = level_function(system, p.w, p.x_pp_m);
        max_level_residual = max_level_residual.max((g - force).abs() / force);
    }
    let project = VertexProjection::new(problem, s, settings);
    let mut worst = (0.0, f64::NAN);
    let mut compared = 0;
    for v in &connected.points {
        let Some(d) = project.relative_x_difference(v) else { continue };
        compared += 1;
        if d > worst.0 {
            worst = (d, v.freq_hz);
        }
    }
    let tol = AGREEMENT_TOLERANCE;
    let mut pieces: Vec<&LevelBranch> = Vec::new();
    for b in branches.iter().filter(|b| b.kind != BranchKind::Connected && !b.points.is_empty()) {
        // Every vertex on the continuation branch, or the loop is not a piece of it (most
        // loops fail at their first vertex).
        let ds: Option<Vec<f64>> =
            b.points.iter().map(|v| project.relative_x_difference(v).filter(|&d| d <= tol)).collect();
        if let Some(ds) = ds {
            for (d, v) in ds.iter().zip(&b.points) {
                if *d > worst.0 {
                    worst = (*d, v.freq_hz);
                }
            }
            compared += ds.len();
            pieces.push(b);
        }
    }
    let (_, xm_cont) = sweep_x_max(problem, s, settings);
    let xm_level = std::iter::once(connected)
        .chain(pieces.iter().copied())
        .flat_map(|b| branch_mount_maxima(system, force, b).into_iter().chain(end_peaks(system, force, b, s)))
        .map(|p| p.x_pp_m)
        .chain(pieces.iter().flat_map(|b| b.points.iter().map(|p| p.x_pp_m)))
        .fold(0.0, f64::max);
    let x_max_relative_difference = (xm_level - xm_cont).abs() / xm_cont;
    Some(Agreement {
        max_level_residual,
        max_relative_x_difference: worst.0,
        worst_freq_hz: worst.1,
        x_max_relative_difference,
        x_max_continuation_pp_mm: xm_cont * 1e3,
        x_max_level_set_pp_mm: xm_level * 1e3,
        vertices_compared: compared,
        within_tolerance: compared > 0
            && max_level_residual <= tol
            && worst.0 <= tol
            && x_max_relative_difference <= tol,
        tolerance: tol,
        frozen_mounts: None,
        refined_grid: None,
    })
}

/// A branch's ends, each refined where the grid cut the curve short of a peak (a narrow fold
/// tip between two grid amplitudes): the largest X along the curve within a few grid steps of
/// the end, inside the sweep's band.
fn end_peaks(system: &System, force: f64, b: &LevelBranch, s: &Sweep) -> Vec<LevelPoint> {
    let (lo, hi) = s
        .points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.freq_hz()), hi.max(p.freq_hz())));
    let ends = [b.points.first(), b.points.last()];
    ends.into_iter()
        .flatten()
        .map(|end| {
            use crate::solve::levelset::{refine_fold_tip, refine_mount_peak};
            // Higher than the end, inside the band, and where the mount is physical (a branch
            // the grid cut at the amplitude limit must not climb beyond it).
            let inside = |r: &LevelPoint| {
                r.x_pp_m >= end.x_pp_m
                    && r.freq_hz >= lo
                    && r.freq_hz <= hi
                    && system.violated_constraint(r.x_pp_m).is_none()
            };
            let near = refine_mount_peak(system, force, end.freq_hz, end.x_pp_m, 10.0 * b.grid_step_hz)
                .filter(inside)
                .unwrap_or_else(|| end.clone());
            // The search along the curve ends close to the tip; Newton on the tip's equations
            // places it exactly.
            refine_fold_tip(system, force, near.freq_hz, near.x_pp_m)
                .filter(|r| inside(r) && r.x_pp_m >= near.x_pp_m)
                .unwrap_or(near)
        })
        .collect()
}

/// A level-set vertex projected on a continuation branch: its exact HBM state (at a frozen
/// amplitude the response is linear), corrected onto the branch along the nearest point's
/// tangent.
struct VertexProjection<'p, 'a> {
    problem: &'p HbmProblem<'a>,
    sweep: &'p Sweep,
    tracer: Tracer<'p, 'a>,
    scaled: Vec<nalgebra::DVector<f64>>,
}

impl<'p, 'a> VertexProjection<'p, 'a> {
    fn new(problem: &'p HbmProblem<'a>, sweep: &'p Sweep, settings: &ContinuationSettings) -> Self {
        let tracer = Tracer::new(problem, sweep.scales.clone(), settings.clone());
        let scaled = sweep.points.iter().map(|p| tracer.scaled_of(p)).collect();
        VertexProjection { problem, sweep, tracer, scaled }
    }

    /// `|X - X_v| / X_v` between the vertex and its projection; `None` where it has none.
    fn relative_x_difference(&self, v: &LevelPoint) -> Option<f64> {
        let w = TWO_PI * v.freq_hz;
        let z = crate::solve::linear::unit_response(self.problem.system, w, v.x_pp_m)?;
        let zf: Vec<_> = z.iter().map(|c| c * self.problem.force).collect();
        let xi_v = self.problem.state_from_complex(&zf);
        let u_v = self.tracer.scaled_of(&crate::solve::continuation::BranchPoint {
            w,
            xi: xi_v,
            x_pp_m: v.x_pp_m,
            tangent: nalgebra::DVector::zeros(0),
            step: 0.0,
            newton_iters: 0,
        });
        let scaled = &self.scaled;
        // The nearest point (squared distances, no vector per candidate).
        let d2 = |a: &nalgebra::DVector<f64>| a.iter().zip(u_v.iter()).map(|(p, q)| (p - q) * (p - q)).sum::<f64>();
        let k = (0..scaled.len()).map(|a| (a, d2(&scaled[a]))).min_by(|x, y| x.1.total_cmp(&y.1))?.0;
        let t = &self.sweep.points[k].tangent;
        let h = t.dot(&(&u_v - &scaled[k]));
        let u = self.tracer.correct_on_arc(&scaled[k], t, h)?;
        let p = self.tracer.point(&u, t.clone(), h, 0);
        Some((p.x_pp_m - v.x_pp_m).abs() / v.x_pp_m)
    }
}

/// Isolated branches of the level set at `force`, each with its maximum.
pub fn isolated_branches(
    system: &System,
    force: f64,
    branches: &[LevelBranch],
    x_max_pp_m: f64,
) -> Vec<IsolatedBranch> {
    branches
        .iter()
        .filter(|b| b.kind != BranchKind::Connected && b.points.len() >= 3)
        .map(|b| {
            let maxima = branch_mount_maxima(system, force, b);
            let top =
                maxima.into_iter().chain(b.max_x().cloned()).max_by(|a, c| a.x_pp_m.total_cmp(&c.x_pp_m)).unwrap();
            isolated_branch_of(system, b, &top, x_max_pp_m)
        })
        .collect()
}

/// A level-set branch as an isolated branch with its highest point `top` (not traced yet).
pub(crate) fn isolated_branch_of(
    system: &System,
    b: &LevelBranch,
    top: &LevelPoint,
    x_max_pp_m: f64,
) -> IsolatedBranch {
    IsolatedBranch {
        kind: b.kind,
        points: b.points.clone(),
        max_freq_hz: top.freq_hz,
        max_x_pp_mm: top.x_pp_m * 1e3,
        exceeds_x_max: top.x_pp_m > x_max_pp_m * (1.0 + 1e-9),
        reaches_amplitude_limit: b.reaches_amplitude_limit,
        beyond_data_range: system.data_range_pp_m.is_some_and(|(_, hi)| top.x_pp_m > hi * (1.0 + 1e-9)),
        continuation_points: None,
        continuation_max_x_pp_mm: None,
        continuation_stop: None,
        method: "level_set",
        max_refined: false,
        turning_points: Vec::new(),
        connected_x_max_pp_m: x_max_pp_m,
        vertices: b.points.clone(),
        mount_x_pp_m: Vec::new(),
    }
}

/// One point of a backbone.
#[derive(Clone, Debug, Serialize)]
pub struct BackbonePoint {
    pub freq_hz: f64,
    pub x_pp_mm: f64,
    pub force_n: f64,
    pub mode: Option<usize>,
}

/// The backbone of the mount amplitude traced directly: the points where `dG/dw = 0` with
/// `G` at a minimum in `w` (a peak of the response at force `G`), for amplitudes on a grid.
pub fn backbone_direct(
    system: &System,
    x_from_pp_m: f64,
    x_to_pp_m: f64,
    count: usize,
    from_hz: f64,
    to_hz: f64,
    modes_hz: &[f64],
) -> Vec<BackbonePoint> {
    let freqs = linspace(from_hz, to_hz, 800);
    let mut out = Vec::new();
    for k in 0..count {
        let x = x_from_pp_m + (x_to_pp_m - x_from_pp_m) * k as f64 / (count.max(2) - 1) as f64;
        if system.violated_constraint(x).is_some() {
            continue;
        }
        let gw = |f: f64| crate::solve::levelset::level_gradient(system, TWO_PI * f, x).0;
        let mut prev = gw(freqs[0]);
        for i in 1..freqs.len() {
            let cur = gw(freqs[i]);
            if prev < 0.0 && cur >= 0.0 {
                let f = crate::solve::levelset::bisect_root(&gw, freqs[i - 1], freqs[i]);
                out.push(BackbonePoint {
                    freq_hz: f,
                    x_pp_mm: x * 1e3,
                    force_n: level_function(system, TWO_PI * f, x),
                    mode: nearest_mode(f, modes_hz),
                });
            }
            prev = cur;
        }
    }
    out
}

/// A classical backbone fitted to points: Duffing, Eq. (34), `X^2 = 4/(3 beta) (1 - w^2/wn^2)`,
/// or the asymmetric oscillator, Eq. (35), `X = 3 pi/(8 beta) (1 - w^2/wn^2)`.
#[derive(Clone, Debug, Serialize)]
pub struct ClassicalBackbone {
    pub model: &'static str,
    pub beta: f64,
    pub wn_hz: f64,
    /// r of the linear fit in `w^2`.
    pub r: f64,
}

impl ClassicalBackbone {
    /// Amplitude (same unit as the fitted points) at `freq_hz`; `NaN` where it does not exist.
    pub fn amplitude(&self, freq_hz: f64) -> f64 {
        let q = 1.0 - (freq_hz / self.wn_hz).powi(2);
        match self.model {
            "duffing" => (4.0 / (3.0 * self.beta) * q).sqrt(),
            _ => 3.0 * std::f64::consts::PI / (8.0 * self.beta) * q,
        }
    }
}

/// Fits both classical backbones to `(freq_hz, amplitude)` points (amplitude 0-p, any unit).
pub fn fit_classical_backbones(points: &[(f64, f64)]) -> Vec<ClassicalBackbone> {
    let mut out = Vec::new();
    if points.len() < 2 {
        return out;
    }
    for (model, square) in [("duffing", true), ("asymmetric", false)] {
        let xs: Vec<f64> = points.iter().map(|p| (TWO_PI * p.0).powi(2)).collect();
        let ys: Vec<f64> = points.iter().map(|p| if square { p.1 * p.1 } else { p.1 }).collect();
        let Ok(fit) = crate::model::poly::polyfit(&xs, &ys, 1) else { continue };
        let (a, b) = (fit.poly.coeffs[0], fit.poly.coeffs.get(1).copied().unwrap_or(0.0));
        if a <= 0.0 || b >= 0.0 {
            continue; // not a softening backbone
        }
        let wn = (-a / b).sqrt();
        let beta = if square { 4.0 / (3.0 * a) } else { 3.0 * std::f64::consts::PI / (8.0 * a) };
        out.push(ClassicalBackbone { model, beta, wn_hz: wn / TWO_PI, r: fit.r });
    }
    out
}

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

/// The level-set grid matching a sweep's band.
/// A grid reaching twice `x_max_pp_m` where the sweep's largest amplitude lies above `grid`'s
/// top (a model whose mounts stay physical beyond the default 8 mm p-p): without it the level
/// set would stop short of the continuation's maximum. `None` where `grid` reaches high enough
/// (or stops where a constraint fails anyway).
pub fn level_grid_taller(
    system: &System,
    settings: &ContinuationSettings,
    grid: &LevelGrid,
    x_max_pp_m: f64,
) -> Option<LevelGrid> {
    let top = *grid.xs_pp_m.last()?;
    if x_max_pp_m <= top * (1.0 - 1e-9) {
        return None;
    }
    // The grid's top is where a constraint fails: a taller grid would stop there too.
    if system.amplitude_limit(2.0 * x_max_pp_m).is_some_and(|(limit, _)| limit <= top * (1.0 + 1e-6)) {
        return None;
    }
    let gs = crate::solve::levelset::GridSettings {
        freq_from_hz: settings.freq_from_hz,
        freq_to_hz: settings.freq_to_hz,
        x_to_pp_m: 2.0 * x_max_pp_m,
        ..Default::default()
    };
    Some(LevelGrid::new(system, &gs))
}

/// The level-set check of a sweep at its force on `grid` (a taller one where the sweep's
/// `X_max` lies above it), with the branches it used. Where it disagrees, the level set is
/// taken once more on a grid four times finer in X and twice in frequency: where two branches
/// run within a cell of each other (the two sides of a fold near a band end, say) the first
/// grid can join them wrongly, and the finer one separates them. The result says so
/// (`refined_grid`); a disagreement on the finer grid is reported as it is.
pub fn check_against_level_set(
    problem: &HbmProblem,
    s: &Sweep,
    grid: &LevelGrid,
    settings: &ContinuationSettings,
    x_max_pp_m: f64,
) -> (Option<Agreement>, Vec<LevelBranch>) {
    let (system, force) = (problem.system, problem.force);
    let taller = level_grid_taller(system, settings, grid, x_max_pp_m);
    let grid = taller.as_ref().unwrap_or(grid);
    let branches = grid.branches(system, force);
    let agreement = compare_methods(problem, s, &branches, settings);
    if agreement.as_ref().is_none_or(|a| a.within_tolerance) {
        return (agreement, branches);
    }
    let (nf, nx) = (2 * grid.freqs_hz.len().min(400), 4 * grid.xs_pp_m.len());
    let gs = crate::solve::levelset::GridSettings {
        freq_from_hz: settings.freq_from_hz,
        freq_to_hz: settings.freq_to_hz,
        freq_count: nf,
        x_from_pp_m: grid.xs_pp_m[0],
        x_to_pp_m: *grid.xs_pp_m.last().expect("a grid has amplitudes"),
        x_count: nx,
    };
    let finer = LevelGrid::new(system, &gs);
    let fine_branches = finer.branches(system, force);
    match compare_methods(problem, s, &fine_branches, settings) {
        Some(mut a) => {
            a.refined_grid = Some([finer.freqs_hz.len(), finer.xs_pp_m.len()]);
            (Some(a), fine_branches)
        }
        None => (agreement, branches),
    }
}

/// The level-set grid of [`compare_methods`] for a sweep's band (amplitudes up to 8 mm p-p, or
/// where a constraint fails).
pub fn level_grid_for(system: &System, settings: &ContinuationSettings) -> LevelGrid {
    let gs = crate::solve::levelset::GridSettings {
        freq_from_hz: settings.freq_from_hz,
        freq_to_hz: settings.freq_to_hz,
        ..Default::default()
    };
    LevelGrid::new(system, &gs)
}
