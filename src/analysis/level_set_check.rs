//! The level-set check of a sweep: the level set's connected branch at the sweep's force on a
//! grid matching its band (taller or finer where needed), its vertices projected on the
//! continuation branch, and both `X_max` compared.

use crate::analysis::agreement::{Agreement, AGREEMENT_TOLERANCE};
use crate::analysis::x_max::sweep_x_max;
use crate::model::system::System;
use crate::solve::continuation::{ContinuationSettings, Sweep, Tracer, TWO_PI};
use crate::solve::hbm::HbmProblem;
use crate::solve::levelset::{branch_mount_maxima_amplitudes, BranchKind, LevelBranch, LevelGrid, LevelPoint};
use crate::solve::linear::LevelAt;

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
    let at = LevelAt::new(system);
    for p in &s.points {
        let g = at.level(p.w, p.x_pp_m);
        max_level_residual = max_level_residual.max((g - force).abs() / force);
    }
    let project = VertexProjection::new(problem, s, settings);
    let mut worst = (0.0, f64::NAN);
    let mut compared = 0;
    for (v, d) in connected.points.iter().zip(project.relative_x_differences(&connected.points)) {
        let Some(d) = d else { continue };
        compared += 1;
        if d > worst.0 {
            worst = (d, v.freq_hz);
        }
    }
    let tol = AGREEMENT_TOLERANCE;
    let lone = project.tracer();
    let mut pieces: Vec<&LevelBranch> = Vec::new();
    for b in branches.iter().filter(|b| b.kind != BranchKind::Connected && !b.points.is_empty()) {
        // Every vertex on the continuation branch, or the loop is not a piece of it (most
        // loops fail at their first vertex, so it is tried alone first).
        if project
            .relative_x_difference(&lone, &at, &mut nalgebra::DVector::zeros(0), &b.points[0])
            .is_none_or(|d| d > tol)
        {
            continue;
        }
        let ds: Option<Vec<f64>> =
            project.relative_x_differences(&b.points).into_iter().map(|d| d.filter(|&d| d <= tol)).collect();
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
    let top = level_set_top(system, force, connected, &pieces, s);
    let mut xm_level = top.as_ref().map_or(0.0, |p| p.x_pp_m);
    if (xm_level - xm_cont).abs() / xm_cont > tol {
        // The grid may have cut a narrow tip short (its two sides within one cell): Newton on
        // the level set's own equations from its highest point places the tip exactly.
        if let Some(p) = top.as_ref().and_then(|p| polished_top(system, force, p, s)) {
            xm_level = xm_level.max(p.x_pp_m);
        }
    }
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

/// The level set's highest point on the connected branch and the loops that are pieces of it:
/// among each one's refined peaks and ends, and the pieces' vertices.
fn level_set_top(
    system: &System,
    force: f64,
    connected: &LevelBranch,
    pieces: &[&LevelBranch],
    s: &Sweep,
) -> Option<LevelPoint> {
    std::iter::once(connected)
        .chain(pieces.iter().copied())
        .flat_map(|b| {
            // The peaks and the ends refined on either core, in the same order as one after
            // the other.
            let (peaks, ends) =
                rayon::join(|| branch_mount_maxima_amplitudes(system, force, b), || end_peaks(system, force, b, s));
            peaks.into_iter().chain(ends)
        })
        .chain(pieces.iter().flat_map(|b| b.points.iter().cloned()))
        .max_by(|a, b| a.x_pp_m.total_cmp(&b.x_pp_m))
}

/// Each vertex's `|X - X_v| / X_v` against the sweep's branch (as [`compare_methods`] measures
/// it: the vertex's HBM state projected on the branch from its nearest point), `None` where a
/// vertex has no projection.
pub fn vertex_differences(
    problem: &HbmProblem,
    s: &Sweep,
    settings: &ContinuationSettings,
    vertices: &[LevelPoint],
) -> Vec<Option<f64>> {
    VertexProjection::new(problem, s, settings).relative_x_differences(vertices)
}

/// The largest mount amplitude on `G = force` near the level set's highest point `top`,
/// placed by Newton on the level set's equations (`ln G = ln F`, `d(ln G)/df = 0`) from it,
/// or by a search along the curve reaching ten times as far as a vertex's own (the tip of a
/// fold whose two sides pass within one grid cell, which the grid does not see): `None` unless
/// higher than `top`, inside the sweep's band and physical. It uses nothing of the sweep but
/// its band.
fn polished_top(system: &System, force: f64, top: &LevelPoint, s: &Sweep) -> Option<LevelPoint> {
    use crate::solve::levelset::{refine_fold_tip, refine_mount_peak};
    let (lo, hi) = s
        .points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.freq_hz()), hi.max(p.freq_hz())));
    let inside = |r: &LevelPoint| {
        r.x_pp_m > top.x_pp_m && r.freq_hz >= lo && r.freq_hz <= hi && system.violated_constraint(r.x_pp_m).is_none()
    };
    let near = refine_mount_peak(system, force, top.freq_hz, top.x_pp_m, 0.05).filter(inside);
    let from = near.clone().unwrap_or_else(|| top.clone());
    let tip =
        refine_fold_tip(system, force, from.freq_hz, from.x_pp_m).filter(|r| inside(r) && r.x_pp_m >= from.x_pp_m);
    tip.or(near)
}

/// A branch's ends, each refined where the grid cut the curve short of a peak (a narrow fold
/// tip between two grid amplitudes): the largest X along the curve within a few grid steps of
/// the end, inside the sweep's band.
fn end_peaks(system: &System, force: f64, b: &LevelBranch, s: &Sweep) -> Vec<LevelPoint> {
    let (lo, hi) = s
        .points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.freq_hz()), hi.max(p.freq_hz())));
    use rayon::prelude::*;
    let ends: Vec<&LevelPoint> = [b.points.first(), b.points.last()].into_iter().flatten().collect();
    ends.into_par_iter()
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
    settings: &'p ContinuationSettings,
    scaled: Vec<nalgebra::DVector<f64>>,
    /// The branch points' indices by their frequency.
    by_frequency: Vec<usize>,
}

impl<'p, 'a> VertexProjection<'p, 'a> {
    fn new(problem: &'p HbmProblem<'a>, sweep: &'p Sweep, settings: &'p ContinuationSettings) -> Self {
        let tracer = Tracer::new(problem, sweep.scales.clone(), settings.clone());
        let scaled: Vec<nalgebra::DVector<f64>> = sweep.points.iter().map(|p| tracer.scaled_of(p)).collect();
        let w = |a: usize| scaled[a][scaled[a].len() - 1];
        let mut by_frequency: Vec<usize> = (0..scaled.len()).collect();
        by_frequency.sort_by(|&a, &b| w(a).total_cmp(&w(b)));
        VertexProjection { problem, sweep, settings, scaled, by_frequency }
    }

    /// A tracer of the sweep's problem and scales, to correct with.
    fn tracer(&self) -> Tracer<'p, 'a> {
        Tracer::new(self.problem, self.sweep.scales.clone(), self.settings.clone())
    }

    /// [`relative_x_difference`](Self::relative_x_difference) of each vertex, in order, the
    /// vertices shared among the cores (a tracer and a kept amplitude each: their buffers are
    /// their own).
    fn relative_x_differences(&self, vertices: &[LevelPoint]) -> Vec<Option<f64>> {
        use rayon::prelude::*;
        vertices
            .par_iter()
            .with_min_len(16)
            .map_init(
                || (self.tracer(), LevelAt::new(self.problem.system), nalgebra::DVector::zeros(0)),
                |(tracer, at, offset), v| self.relative_x_difference(tracer, at, offset, v),
            )
            .collect()
    }

    /// The index of the branch point nearest `u` (the first of equals), by squared distance.
    /// The candidates are met in order of their distance in frequency alone (a lower bound
    /// of the whole distance), outwards from `u`'s, until that bound exceeds the best so far;
    /// each candidate's sum is abandoned once it exceeds the best.
    fn nearest(&self, u: &nalgebra::DVector<f64>) -> Option<usize> {
        let m = u.len() - 1;
        let by_w = &self.by_frequency;
        let start = by_w.partition_point(|&a| self.scaled[a][m] < u[m]);
        let mut best: Option<(usize, f64)> = None;
        let consider = |a: usize, best: &mut Option<(usize, f64)>| {
            let bound = best.map_or(f64::INFINITY, |(_, d)| d);
            let mut d2 = 0.0;
            for (x, y) in self.scaled[a].iter().zip(u.iter()) {
                d2 += (x - y) * (x - y);
                if d2 > bound {
                    return;
                }
            }
            // The first of equals: the smaller index wins a tie.
            if d2.is_nan() || best.is_some_and(|(b, d)| d2 == d && b < a) {
                return;
            }
            *best = Some((a, d2));
        };
        let (mut lo, mut hi) = (start, start);
        loop {
            let bound = best.map_or(f64::INFINITY, |(_, d)| d);
            let gap = |a: usize| (self.scaled[a][m] - u[m]).powi(2);
            let down = (lo > 0).then(|| by_w[lo - 1]).filter(|&a| gap(a) <= bound);
            let up = (hi < by_w.len()).then(|| by_w[hi]).filter(|&a| gap(a) <= bound);
            match (down, up) {
                (None, None) => break,
                (Some(a), _) if up.is_none_or(|b| gap(a) <= gap(b)) => {
                    consider(a, &mut best);
                    lo -= 1;
                }
                (_, Some(b)) => {
                    consider(b, &mut best);
                    hi += 1;
                }
                _ => unreachable!("one side is left"),
            }
        }
        best.map(|(a, _)| a)
    }

    /// `|X - X_v| / X_v` between the vertex and its projection (corrected with `tracer`, one
    /// of this projection's problem and scales; the vertex's response from `at`, of its
    /// system; `offset` a buffer for the vertex's offset from the nearest point); `None`
    /// where it has none.
    fn relative_x_difference(
        &self,
        tracer: &Tracer,
        at: &LevelAt,
        offset: &mut nalgebra::DVector<f64>,
        v: &LevelPoint,
    ) -> Option<f64> {
        let w = TWO_PI * v.freq_hz;
        let z = at.unit_response(w, v.x_pp_m)?;
        let zf: Vec<_> = z.iter().map(|c| c * self.problem.force).collect();
        let xi_v = self.problem.state_from_complex(&zf);
        let u_v = tracer.to_scaled(&xi_v, w);
        let k = self.nearest(&u_v)?;
        let scaled = &self.scaled;
        let t = &self.sweep.points[k].tangent;
        // u_v - u_k in the buffer (the same differences as a new vector holds).
        offset.clone_from(&u_v);
        *offset -= &scaled[k];
        let h = t.dot(offset);
        let guess = self.along_branch(k, h).unwrap_or_else(|| {
            let uk = &scaled[k];
            nalgebra::DVector::from_fn(uk.len(), |i, _| uk[i] + t[i] * h)
        });
        let u = tracer.correct_on_arc_converged(&scaled[k], t, h, guess)?;
        let p = tracer.point(&u, t.clone(), h, 0);
        Some((p.x_pp_m - v.x_pp_m).abs() / v.x_pp_m)
    }

    /// Where the branch between point `k` and its neighbour on the side of `h` crosses the
    /// hyperplane `t_k . (u - u_k) = h`, on the cubic Hermite curve through both points with
    /// their unit tangents scaled by the chord: a start for the corrector off the branch by
    /// the fourth power of the step, where the tangent's point is off by its square. Built
    /// from the branch's own points only (never from the vertex), so the corrector still
    /// finds the branch's solution on the hyperplane. `None` where the neighbour does not lie
    /// beyond the hyperplane (the tangent's point serves there).
    fn along_branch(&self, k: usize, h: f64) -> Option<nalgebra::DVector<f64>> {
        let j = if h > 0.0 { k.checked_add(1).filter(|&j| j < self.scaled.len())? } else { k.checked_sub(1)? };
        let sigma = if j > k { 1.0 } else { -1.0 };
        let (uk, uj) = (&self.scaled[k], &self.scaled[j]);
        let (tk, tj) = (&self.sweep.points[k].tangent, &self.sweep.points[j].tangent);
        let chord = uj - uk;
        let len = chord.norm();
        let d = tk.dot(&chord);
        // The neighbour beyond the hyperplane, on the side the tangent points to.
        if !(h / d > 0.0 && h / d <= 1.0) {
            return None;
        }
        let (a, e) = (sigma * len * tk.dot(tk), sigma * len * tk.dot(tj));
        // t_k . (p(tau) - u_k) - h on the Hermite basis (h01: chord, h10: D0, h11: D1).
        let phi = |tau: f64| {
            let (t2, t3) = (tau * tau, tau * tau * tau);
            let v = (3.0 * t2 - 2.0 * t3) * d + (t3 - 2.0 * t2 + tau) * a + (t3 - t2) * e - h;
            let dv = (6.0 * tau - 6.0 * t2) * d + (3.0 * t2 - 4.0 * tau + 1.0) * a + (3.0 * t2 - 2.0 * tau) * e;
            (v, dv)
        };
        let mut tau = h / d;
        for _ in 0..8 {
            let (v, dv) = phi(tau);
            let step = v / dv;
            tau -= step;
            if !(tau.is_finite() && (-0.5..=1.5).contains(&tau)) {
                return None;
            }
            if step.abs() < 1e-15 {
                break;
            }
        }
        let (t2, t3) = (tau * tau, tau * tau * tau);
        let (h01, h10, h11) = (3.0 * t2 - 2.0 * t3, t3 - 2.0 * t2 + tau, t3 - t2);
        // uk + chord h01 + tk c10 + tj c11, summed left to right in each entry, in one vector.
        let (c10, c11) = (sigma * len * h10, sigma * len * h11);
        Some(nalgebra::DVector::from_fn(uk.len(), |i, _| uk[i] + chord[i] * h01 + tk[i] * c10 + tj[i] * c11))
    }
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
    check_against_level_set_until(problem, s, grid, settings, x_max_pp_m, &|| false).expect("never cancelled")
}

/// [`check_against_level_set`], or `None` once `cancelled` says so while a grid's nodes
/// compute (a large model's grid takes seconds: Ctrl-C must not wait for it).
pub fn check_against_level_set_until(
    problem: &HbmProblem,
    s: &Sweep,
    grid: &LevelGrid,
    settings: &ContinuationSettings,
    x_max_pp_m: f64,
    cancelled: &(dyn Fn() -> bool + Sync),
) -> Option<(Option<Agreement>, Vec<LevelBranch>)> {
    let (system, force) = (problem.system, problem.force);
    let taller = level_grid_taller(system, settings, grid, x_max_pp_m);
    let grid = taller.as_ref().unwrap_or(grid);
    let branches = grid.branches_until(system, force, cancelled)?;
    let agreement = compare_methods(problem, s, &branches, settings);
    if agreement.as_ref().is_none_or(|a| a.within_tolerance) {
        return Some((agreement, branches));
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
    let fine_branches = finer.branches_until(system, force, cancelled)?;
    Some(match compare_methods(problem, s, &fine_branches, settings) {
        Some(mut a) => {
            a.refined_grid = Some([finer.freqs_hz.len(), finer.xs_pp_m.len()]);
            (Some(a), fine_branches)
        }
        None => (agreement, branches),
    })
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
