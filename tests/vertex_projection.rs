//! The level-set check projects every vertex on the continuation branch by correcting from the
//! branch's own points. The corrector starts on the cubic Hermite curve through the nearest
//! point and its neighbour (not at the nearest point's tangent), and stops where Newton's own
//! convergence puts the next update below 1e-16 (`Tracer::correct_on_arc_converged`): it must
//! land on the same solution as the tangent's start with the `1e-13` rule, the way the check
//! always measured it, to rounding, on
//! every paper case and on a strongly hardening single mass whose branch folds.

mod common;

use common::{paper_cases, settings};
use mountfrf::analysis::report::{analyse, Forcing};
use mountfrf::analysis::vertex_differences;
use mountfrf::model::reference::duffing_like;
use mountfrf::model::system::System;
use mountfrf::solve::continuation::{ContinuationSettings, Sweep, Tracer, TWO_PI};
use mountfrf::solve::hbm::HbmProblem;
use mountfrf::solve::levelset::{BranchKind, LevelPoint};
use mountfrf::solve::linear::unit_response;

/// The projection as the check made it before: the nearest point by brute force (the first
/// of equals), corrected from its tangent's point on the hyperplane through the vertex.
fn from_tangent(problem: &HbmProblem, s: &Sweep, settings: &ContinuationSettings, v: &LevelPoint) -> Option<f64> {
    let tracer = Tracer::new(problem, s.scales.clone(), settings.clone());
    let scaled: Vec<_> = s.points.iter().map(|p| tracer.scaled_of(p)).collect();
    let w = TWO_PI * v.freq_hz;
    let z = unit_response(problem.system, w, v.x_pp_m)?;
    let zf: Vec<_> = z.iter().map(|c| c * problem.force).collect();
    let u_v = tracer.to_scaled(&problem.state_from_complex(&zf), w);
    let d2 = |a: usize| scaled[a].iter().zip(u_v.iter()).map(|(x, y)| (x - y) * (x - y)).sum::<f64>();
    let k = (0..scaled.len()).filter(|&a| !d2(a).is_nan()).min_by(|&a, &b| d2(a).total_cmp(&d2(b)))?;
    let t = &s.points[k].tangent;
    let h = t.dot(&(&u_v - &scaled[k]));
    let u = tracer.correct_on_arc(&scaled[k], t, h)?;
    Some((tracer.point(&u, t.clone(), h, 0).x_pp_m - v.x_pp_m).abs() / v.x_pp_m)
}

/// Compares both projections of every vertex of the connected level-set branch of `system`
/// at `forcing`; returns how many were compared and the largest disagreement.
fn compare(name: &str, system: &System, forcing: Forcing, settings: &ContinuationSettings) -> (usize, f64) {
    let case =
        analyse(system, forcing, settings, None, serde_json::Value::Null).unwrap_or_else(|e| panic!("{name}: {e}"));
    let problem = HbmProblem::new(system, case.report.force_n);
    let grid = mountfrf::analysis::level_grid_for(system, settings);
    let branches = grid.branches(system, case.report.force_n);
    let connected = branches.iter().find(|b| b.kind == BranchKind::Connected).expect("a connected branch");
    let new = vertex_differences(&problem, &case.sweep, settings, &connected.points);
    let (mut compared, mut worst) = (0, 0.0f64);
    for (v, d) in connected.points.iter().zip(new) {
        let old = from_tangent(&problem, &case.sweep, settings, v);
        assert_eq!(d.is_some(), old.is_some(), "{name}: vertex {v:?} projected by one start only");
        if let (Some(d), Some(old)) = (d, old) {
            // Both corrections converge on the same solution; the figures are relative
            // differences, compared absolutely.
            assert!(
                (d - old).abs() <= 1e-13,
                "{name}: vertex at {} Hz: {d:e} from the Hermite start, {old:e} from the tangent's",
                v.freq_hz
            );
            worst = worst.max((d - old).abs());
            compared += 1;
        }
    }
    (compared, worst)
}

#[test]
fn the_hermite_start_projects_every_vertex_where_the_tangents_start_does() {
    let (mut compared, mut worst) = (0, 0.0f64);
    for (name, system, targets) in paper_cases() {
        let x = *targets.last().expect("a target");
        let (n, w) = compare(&name, &system, Forcing::XMaxPpMm(x), &settings());
        compared += n;
        worst = worst.max(w);
    }
    // A single mass on a spring hardening to several times its stiffness: a folding branch,
    // the neighbours of its points far from its tangents.
    let duffing = duffing_like(10.0, 60.0, 1e5, 2e5);
    let (n, w) = compare("hardening single mass", &duffing, Forcing::ForceN(20.0), &settings());
    assert!(n > 50, "{n} vertices of the hardening single mass compared");
    compared += n;
    worst = worst.max(w);
    assert!(compared > 2000, "{compared} vertices compared");
    eprintln!("{compared} vertices: Hermite and tangent starts within {worst:.2e}");
}
