//! Method against method: continuation against the fixed-amplitude level set on every paper
//! case; invariance to sweep direction and units (Section 3.7); the inverse problem.

mod common;

use common::{paper_cases, settings, system};
use mountfrf::analysis::report::{analyse, Forcing};
use mountfrf::analysis::{force_for_x_max, sweep_x_max, AnalysisError};
use mountfrf::model::system::{ForceOn, SystemKind};
use mountfrf::model::table::MountKind;
use mountfrf::solve::continuation::{local_maxima, sweep, ContinuationSettings, NoObserver};
use mountfrf::solve::hbm::HbmProblem;
use mountfrf::solve::levelset::BranchKind;

#[test]
fn continuation_and_level_set_agree_on_every_paper_case() {
    let mut worst: f64 = 0.0;
    let mut cases = 0;
    for (name, sys, targets) in paper_cases() {
        let grid = mountfrf::analysis::level_grid_for(&sys, &settings());
        for x in targets {
            let case = match analyse(&sys, Forcing::XMaxPpMm(x), &settings(), Some(&grid), serde_json::Value::Null) {
                Ok(c) => c,
                // A target inside a jump of X_max(F) has no force: covered by its own test.
                Err(AnalysisError::Unreachable { .. }) => continue,
                Err(e) => panic!("{name} X_max {x}: {e}"),
            };
            let a = case.report.agreement.expect("a connected level-set branch");
            assert!(a.vertices_compared > 100, "{name} {x}: only {} vertices compared", a.vertices_compared);
            assert!(
                a.max_level_residual < 1e-9,
                "{name} {x}: continuation point off the level set by {}",
                a.max_level_residual
            );
            assert!(
                a.max_relative_x_difference < 1e-7,
                "{name} {x}: level-set vertex off the branch by {} at {} Hz",
                a.max_relative_x_difference,
                a.worst_freq_hz
            );
            assert!(a.x_max_relative_difference < 1e-6, "{name} {x}: X_max differs by {}", a.x_max_relative_difference);
            worst = worst.max(a.max_relative_x_difference).max(a.x_max_relative_difference);
            assert!(
                (case.report.x_max_pp_mm - x).abs() < 1e-8 * x,
                "{name}: X_max {} for target {x}",
                case.report.x_max_pp_mm
            );
            cases += 1;
        }
    }
    assert!(cases >= 30, "only {cases} cases compared");
    eprintln!("largest disagreement between continuation and level set: {worst:.3e} over {cases} cases");
}

#[test]
fn isolated_branches_of_system_b_are_found_and_flagged() {
    // System B, inertia track, n = 3, force on the engine: the level set holds closed branches
    // the sweep from 0.5 Hz never reaches, with maxima above the connected branch's X_max.
    let sys = system(SystemKind::B, MountKind::InertiaTrack, 2, ForceOn::Engine);
    let case = analyse(&sys, Forcing::XMaxPpMm(1.5), &settings(), None, serde_json::Value::Null).unwrap();
    let closed: Vec<_> = case.isolated.iter().filter(|b| b.kind == BranchKind::IsolatedClosed).collect();
    assert!(!closed.is_empty(), "no isolated closed branch found");
    for b in &closed {
        assert!(b.exceeds_x_max && b.max_x_pp_mm > 1.5, "isolated max {} mm", b.max_x_pp_mm);
        assert!(
            b.max_freq_hz > 10.0 && b.max_freq_hz < 25.0,
            "isolated branch near the third mode, got {} Hz",
            b.max_freq_hz
        );
        // Continuation started on the level-set branch goes round it and finds the same maximum.
        assert_eq!(b.continuation_stop.as_deref(), Some("the isolated branch closed on itself"), "{b:?}");
        let c = b.continuation_max_x_pp_mm.unwrap();
        assert!((c / b.max_x_pp_mm - 1.0).abs() < 1e-6, "continuation max {c} vs level set {}", b.max_x_pp_mm);
        // Every vertex satisfies G = F.
        for p in &b.points {
            let g = mountfrf::solve::linear::level_function(&sys, 2.0 * std::f64::consts::PI * p.freq_hz, p.x_pp_m);
            assert!((g / case.report.force_n - 1.0).abs() < 1e-9);
        }
    }
}

#[test]
fn a_target_inside_a_jump_of_x_max_is_reported_not_faked() {
    // At the force where the connected branch merges with an isolated one, X_max(F) jumps.
    let sys = system(SystemKind::B, MountKind::InertiaTrack, 2, ForceOn::Engine);
    match force_for_x_max(&sys, 2.0e-3, &settings()) {
        Err(AnalysisError::Unreachable { why, .. }) => assert!(why.contains("jumps"), "{why}"),
        Ok(r) => {
            // If reachable, it must really be X_max.
            assert!((r.x_max_pp_m / 2.0e-3 - 1.0).abs() < 1e-9);
        }
        Err(e) => panic!("{e}"),
    }
}

fn maxima_of(sys: &mountfrf::model::system::System, force: f64, s: &ContinuationSettings) -> Vec<(f64, f64)> {
    let p = HbmProblem::new(sys, force);
    let sw = sweep(&p, s, &mut NoObserver).unwrap();
    assert!(sw.stop.is_completed(), "{}", sw.stop.describe());
    let mut m: Vec<(f64, f64)> =
        local_maxima(&p, &sw, &sys.amplitude, s).iter().map(|m| (m.freq_hz, m.x_pp_m)).collect();
    let (f, x) = sweep_x_max(&p, &sw, s);
    m.push((f, x));
    m.sort_by(|a, b| a.0.total_cmp(&b.0));
    m
}

#[test]
fn sweeping_down_gives_the_same_maxima() {
    for (name, sys, force) in [
        ("A", system(SystemKind::A, MountKind::InertiaTrack, 3, ForceOn::Engine), 200.0),
        ("B engine", system(SystemKind::B, MountKind::InertiaTrack, 3, ForceOn::Engine), 150.0),
        ("B chassis fd", system(SystemKind::B, MountKind::FreeDecoupler, 2, ForceOn::Chassis), 400.0),
    ] {
        let up = maxima_of(&sys, force, &settings());
        let down = maxima_of(&sys, force, &ContinuationSettings { freq_from_hz: 50.0, freq_to_hz: 0.5, ..settings() });
        assert_eq!(up.len(), down.len(), "{name}: {up:?} vs {down:?}");
        for (a, b) in up.iter().zip(&down) {
            assert!((a.0 / b.0 - 1.0).abs() < 1e-9 && (a.1 / b.1 - 1.0).abs() < 1e-9, "{name}: {a:?} vs {b:?}");
        }
    }
}

#[test]
fn changing_units_gives_the_same_result() {
    // Section 3.7: N -> mN and m -> mm.
    let sys = system(SystemKind::B, MountKind::InertiaTrack, 3, ForceOn::Engine);
    let scaled = sys.rescaled(1e3, 1e3);
    let force = 180.0;
    let p = HbmProblem::new(&sys, force);
    let q = HbmProblem::new(&scaled, force * 1e3);
    let s1 = sweep(&p, &settings(), &mut NoObserver).unwrap();
    let s2 = sweep(&q, &settings(), &mut NoObserver).unwrap();
    assert_eq!(s1.points.len(), s2.points.len(), "the same steps in any units");
    for (a, b) in s1.points.iter().zip(&s2.points) {
        assert!((a.w / b.w - 1.0).abs() < 1e-9);
        assert!((a.x_pp_m * 1e3 / b.x_pp_m - 1.0).abs() < 1e-9, "{} vs {}", a.x_pp_m, b.x_pp_m);
    }
    let m1 = maxima_of(&sys, force, &settings());
    let m2 = maxima_of(&scaled, force * 1e3, &settings());
    for (a, b) in m1.iter().zip(&m2) {
        assert!((a.0 / b.0 - 1.0).abs() < 1e-9 && (a.1 * 1e3 / b.1 - 1.0).abs() < 1e-9, "{a:?} vs {b:?}");
    }
}

#[test]
fn inverse_problem_hits_the_target_x_max() {
    let sys = system(SystemKind::A, MountKind::InertiaTrack, 3, ForceOn::Engine);
    let mut last_force = 0.0;
    for x in [0.5, 1.0, 1.5, 2.0, 2.5] {
        let r = force_for_x_max(&sys, x * 1e-3, &settings()).unwrap();
        assert!((r.x_max_pp_m / (x * 1e-3) - 1.0).abs() < 1e-9);
        assert!(r.force > last_force, "force grows with X_max");
        last_force = r.force;
        // An independent check: a fresh sweep at that force reaches the same X_max.
        let p = HbmProblem::new(&sys, r.force);
        let s = sweep(&p, &settings(), &mut NoObserver).unwrap();
        let (_, xm) = sweep_x_max(&p, &s, &settings());
        assert!((xm / (x * 1e-3) - 1.0).abs() < 1e-9);
    }
}

#[test]
fn a_sweep_into_the_non_physical_range_stops_with_a_diagnosis() {
    let sys = system(SystemKind::A, MountKind::InertiaTrack, 3, ForceOn::Engine);
    let p = HbmProblem::new(&sys, 800.0);
    let s = sweep(&p, &settings(), &mut NoObserver).unwrap();
    match &s.stop {
        mountfrf::solve::continuation::StopReason::NonPhysical { parameter, limit_x_pp_mm, freq_hz, .. } => {
            assert_eq!(parameter, "k_u(X)");
            // k_u of Table 2, n = 3, vanishes near 4.015 mm p-p.
            assert!((limit_x_pp_mm - 4.0153).abs() < 1e-3, "{limit_x_pp_mm}");
            assert!(*freq_hz > 0.5 && *freq_hz < 50.0);
        }
        other => panic!("expected a non-physical stop, got {other:?}"),
    }
    assert!(s.points.len() > 5, "what was computed is kept");
    assert!(s.stop.describe().contains("k_u(X) <= 0"));
}
