//! Isolated branches: the closed curves of the level set at the analysed force, each with its
//! largest mount amplitude, checked by the first solver: a closed curve of the level set counts as an
//! isolated branch only if continuation started on it closes on itself (or runs into the
//! amplitudes where the fit turns non-physical) without reaching either end of the band. A loop
//! that continuation follows to the band's end was not isolated (a coarse grid can join two
//! pieces of the connected branch that lie a cell apart into a loop); a trace that fails is
//! kept as level-set-only and said so. Traced branches get their maxima and turning points
//! refined on the arc, to the connected branch's tolerance.

use crate::model::system::System;
use crate::solve::continuation::{
    local_maxima, trace_isolated_from, ContinuationSettings, StopReason, Sweep, TurningPoint, TWO_PI,
};
use crate::solve::hbm::HbmProblem;
use crate::solve::levelset::{branch_mount_maxima, BranchKind, GridSettings, LevelBranch, LevelGrid, LevelPoint};
use crate::solve::two_mounts::TwoMountLevel;
use serde::Serialize;

/// Two points lie on one branch when closer than this in frequency (Hz) and in `ln X`.
const SAME_POINT_HZ: f64 = 0.05;
const SAME_POINT_LN_X: f64 = 0.01;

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
        self.frozen_at(system, k).receptance(selector, TWO_PI * self.points[k].freq_hz)
    }

    /// The system frozen as at point `k` (every mount at its amplitude there), for the
    /// receptances of several selectors at its frequency.
    pub fn frozen_at<'s>(&self, system: &'s System, k: usize) -> crate::solve::linear::Frozen<'s> {
        let p = &self.points[k];
        let xs = self.mount_x_pp_m.get(k).cloned().unwrap_or_else(|| vec![p.x_pp_m; system.mounts.len().max(1)]);
        crate::solve::linear::Frozen::at_amplitudes(system, &xs)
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
fn isolated_branch_of(system: &System, b: &LevelBranch, top: &LevelPoint, x_max_pp_m: f64) -> IsolatedBranch {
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

/// What became of a level-set loop that is not reported as isolated, or whose trace failed.
#[derive(Clone, Debug)]
pub struct BranchNote {
    pub freq_hz: f64,
    pub x_pp_mm: f64,
    pub text: String,
}

/// Traces every closed level-set branch from its highest vertex, keeps those that are isolated
/// (replacing their points by the trace's and refining their maximum), drops those that are
/// not, and returns a note for each dropped branch and each failed trace.
pub fn validate_isolated_branches(
    system: &System,
    force: f64,
    settings: &ContinuationSettings,
    connected: &Sweep,
    branches: &mut Vec<IsolatedBranch>,
) -> Vec<BranchNote> {
    let mounts = system.mounts.len().max(1);
    let every_mount_at = |_: f64, x: f64| Some(vec![x; mounts]);
    validate_isolated_branches_from(system, (force, settings), connected, branches, &every_mount_at)
}

/// [`validate_isolated_branches`] with each trace started from the linear response with every
/// mount frozen at `start(freq_hz, X)` (a two-mount level set knows the other mount's X).
pub fn validate_isolated_branches_from(
    system: &System,
    (force, settings): (f64, &ContinuationSettings),
    connected: &Sweep,
    branches: &mut Vec<IsolatedBranch>,
    start: &dyn Fn(f64, f64) -> Option<Vec<f64>>,
) -> Vec<BranchNote> {
    let problem = HbmProblem::new(system, force);
    branches.sort_by(|a, b| b.max_x_pp_mm.total_cmp(&a.max_x_pp_mm));
    let mut traced: Vec<Vec<LevelPoint>> = Vec::new();
    let mut notes = Vec::new();
    let mut keep = vec![true; branches.len()];
    for (i, b) in branches.iter_mut().enumerate() {
        if b.kind != BranchKind::IsolatedClosed {
            continue;
        }
        if traced.iter().any(|t| lies_on(&b.points, t, 0.25, 0.05)) {
            keep[i] = false; // a fragment of a branch traced already
            continue;
        }
        let Some(top) = b.points.iter().max_by(|p, q| p.x_pp_m.total_cmp(&q.x_pp_m)).cloned() else { continue };
        let at = |text: String| BranchNote { freq_hz: top.freq_hz, x_pp_mm: top.x_pp_m * 1e3, text };
        let traced_from = start(top.freq_hz, top.x_pp_m)
            .ok_or_else(|| "no amplitude of the other mount is consistent there".to_string())
            .and_then(|xs| trace_isolated_from(&problem, settings, top.freq_hz, &xs).map_err(|e| e.to_string()));
        let trace = match traced_from {
            Ok(t) => t,
            Err(e) => {
                b.continuation_stop = Some(format!("no trace: {e}"));
                notes.push(at(format!("continuation could not start on it ({e}): reported from the level set only")));
                continue;
            }
        };
        b.continuation_points = Some(trace.points.len());
        b.continuation_stop = Some(trace.stop.describe());
        match &trace.stop {
            StopReason::Closed => {
                let pts: Vec<LevelPoint> =
                    trace.points.iter().map(|p| LevelPoint { freq_hz: p.freq_hz(), x_pp_m: p.x_pp_m }).collect();
                refine(&problem, settings, &trace, b);
                b.points = pts.clone();
                b.method = "continuation";
                traced.push(pts);
            }
            StopReason::NonPhysical { .. } => refine(&problem, settings, &trace, b),
            StopReason::LeftBand { freq_hz, .. } => {
                keep[i] = false;
                let on_connected = trace.points.iter().filter(|p| near_any(p.freq_hz(), p.x_pp_m, connected)).count();
                let what = if 2 * on_connected > trace.points.len() {
                    "it lies on the connected branch".to_string()
                } else {
                    "it is part of a branch that reaches the band's end".to_string()
                };
                notes.push(at(format!(
                    "not isolated: continuation from it reaches the band's end at {freq_hz:.3} Hz, {what} (the level-set grid joined two pieces into a loop)"
                )));
            }
            other => {
                notes.push(at(format!("its trace failed ({}): reported from the level set only", other.describe())));
            }
        }
    }
    let mut k = keep.into_iter();
    branches.retain(|_| k.next().unwrap());
    notes
}

/// The trace's refined maxima and turning points become the branch's.
fn refine(problem: &HbmProblem, settings: &ContinuationSettings, trace: &Sweep, b: &mut IsolatedBranch) {
    let maxima = local_maxima(problem, trace, &problem.system.amplitude, settings);
    let best_point = trace.points.iter().max_by(|p, q| p.x_pp_m.total_cmp(&q.x_pp_m));
    let best = maxima.iter().filter(|m| m.refined).max_by(|p, q| p.x_pp_m.total_cmp(&q.x_pp_m));
    let (f, x, refined) = match (best, best_point) {
        (Some(m), Some(p)) if m.x_pp_m >= p.x_pp_m => (m.freq_hz, m.x_pp_m, true),
        (_, Some(p)) => (p.freq_hz(), p.x_pp_m, false),
        (Some(m), None) => (m.freq_hz, m.x_pp_m, true),
        (None, None) => return,
    };
    b.continuation_max_x_pp_mm = Some(x * 1e3);
    b.max_freq_hz = f;
    b.max_x_pp_mm = x * 1e3;
    b.max_refined = refined;
    b.exceeds_x_max = x > b.connected_x_max_pp_m * (1.0 + 1e-9);
    b.turning_points = trace.turning_points.clone();
}

/// Whether `(freq_hz, x_pp_m)` lies on the sweep: within `SAME_POINT_LN_X` in `ln X` of one of
/// its segments that spans that frequency (interpolated), or within `SAME_POINT_HZ` of a point.
fn near_any(freq_hz: f64, x_pp_m: f64, sweep: &Sweep) -> bool {
    let close = |x: f64| (x / x_pp_m).ln().abs() < SAME_POINT_LN_X;
    sweep.points.windows(2).any(|w| {
        let (fa, fb) = (w[0].freq_hz(), w[1].freq_hz());
        let (xa, xb) = (w[0].x_pp_m, w[1].x_pp_m);
        if (fa - freq_hz).abs() < SAME_POINT_HZ && close(xa) {
            return true;
        }
        if (freq_hz - fa) * (freq_hz - fb) > 0.0 || fa == fb {
            return false;
        }
        let t = (freq_hz - fa) / (fb - fa);
        close((xa.ln() + t * (xb.ln() - xa.ln())).exp())
    })
}

/// Whether every point of `pts` lies within the ellipse `(df / hz)^2 + (dlnX / ln_x)^2 < 1` of a
/// point of `on`.
fn lies_on(pts: &[LevelPoint], on: &[LevelPoint], hz: f64, ln_x: f64) -> bool {
    pts.iter().all(|v| {
        on.iter().any(|q| ((q.freq_hz - v.freq_hz) / hz).powi(2) + ((q.x_pp_m / v.x_pp_m).ln() / ln_x).powi(2) < 1.0)
    })
}

/// The isolated-branch search of a model with two mounts (see [`TwoMountLevel`]): its grid's
/// closed and open pieces besides the connected branch, each traced by continuation from the
/// point with both mounts' consistent amplitudes, and what was dropped.
pub struct TwoMountSearch {
    pub isolated: Vec<IsolatedBranch>,
    pub notes: Vec<BranchNote>,
    /// `(frequencies, amplitudes)` of the grid.
    pub grid: [usize; 2],
}

/// The two-mount level set of a model over a band (force-independent: one serves every
/// level), or why a search on it would not be sound (not two mounts, or a node where the other
/// mount has several consistent amplitudes).
pub fn two_mount_level_set(
    system: &System,
    settings: &ContinuationSettings,
) -> Result<(TwoMountLevel, LevelGrid), String> {
    two_mount_level_set_until(system, settings, &|| false)
}

/// The text of a two-mount level set that [`two_mount_level_set_until`] left unfinished.
pub const LEVEL_SET_INTERRUPTED: &str = "interrupted while its level set was computed";

/// [`two_mount_level_set`] that stops filling the grid once `cancelled` says so (every node
/// left is skipped at once) and then gives [`LEVEL_SET_INTERRUPTED`].
pub fn two_mount_level_set_until(
    system: &System,
    settings: &ContinuationSettings,
    cancelled: &(dyn Fn() -> bool + Sync),
) -> Result<(TwoMountLevel, LevelGrid), String> {
    let top = system.amplitude_limit(8e-3).map_or(8e-3, |(limit, _)| limit * (1.0 - 1e-9));
    let level = TwoMountLevel::new(system, 2.0 * top).ok_or("the search is made for models with two mounts")?;
    let gs =
        GridSettings { freq_from_hz: settings.freq_from_hz, freq_to_hz: settings.freq_to_hz, ..Default::default() };
    let unsound = |(f, x): (f64, f64)| {
        let other = &system.mounts[1 - system.target_mount()].name;
        format!(
            "at {f:.3} Hz, X = {:.4} mm p-p, mount `{other}` has several amplitudes consistent with it: a search over one of them would not be sound",
            x * 1e3
        )
    };
    // A grid 8 times coarser each way first (1/64 of the nodes): where it already finds a node
    // with several consistent amplitudes the search is not sound, and the fine grid, which
    // would be thrown away, is not computed.
    let coarse = GridSettings { freq_count: gs.freq_count / 8, x_count: gs.x_count / 8, ..gs };
    let node = |w: f64, x: f64| if cancelled() { f64::NAN } else { level.level(w, x) };
    LevelGrid::from_level(&coarse, top, &node);
    if let Some(node) = level.several_roots() {
        return Err(unsound(node));
    }
    let grid = LevelGrid::from_level(&gs, top, &node);
    if cancelled() {
        return Err(LEVEL_SET_INTERRUPTED.into());
    }
    if let Some(node) = level.several_roots() {
        return Err(unsound(node));
    }
    Ok((level, grid))
}

/// Searches a two-mount model for isolated branches at `force` on its level set `(level, grid)`
/// (from [`two_mount_level_set`]).
pub fn search_two_mounts(
    system: &System,
    (force, settings): (f64, &ContinuationSettings),
    (level, grid): (&TwoMountLevel, &LevelGrid),
    connected: &Sweep,
    x_max_pp_m: f64,
) -> TwoMountSearch {
    let mut isolated: Vec<IsolatedBranch> = grid
        .branches_with(&|w, x| level.level(w, x), force)
        .into_iter()
        .filter(|b| b.kind != BranchKind::Connected && b.points.len() >= 3)
        .map(|b| {
            let top = b.max_x().cloned().expect("a branch has points");
            isolated_branch_of(system, &b, &top, x_max_pp_m)
        })
        .collect();
    let start = |f: f64, x: f64| level.mount_amplitudes(f, x);
    let notes = validate_isolated_branches_from(system, (force, settings), connected, &mut isolated, &start);
    // Each point's other-mount amplitude, for the responses drawn and written along the branch
    // (NaN where none is consistent: no response there).
    for b in &mut isolated {
        b.mount_x_pp_m =
            b.points.iter().map(|p| start(p.freq_hz, p.x_pp_m).unwrap_or_else(|| vec![f64::NAN; 2])).collect();
    }
    TwoMountSearch { isolated, notes, grid: [grid.freqs_hz.len(), grid.xs_pp_m.len()] }
}
