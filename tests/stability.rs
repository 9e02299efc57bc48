//! Slow-flow stability on every paper case: it changes exactly at the folds the continuation
//! finds (between the two points that bracket each turning point), and wherever a frequency
//! has three responses on the connected branch, the middle one is the unstable one.

mod common;

use common::{paper_cases, settings};
use mountfrf::analysis::stepped::stepped_sine;
use mountfrf::analysis::{force_for_x_max, AnalysisError};
use mountfrf::solve::continuation::Sweep;
use mountfrf::solve::hbm::HbmProblem;
use mountfrf::solve::stability::{branch_stability, branch_stability_every_point, BranchStability, ChangeKind};

/// Every crossing of frequency `f` by the branch: `(x_pp_m, stable)`, stability from the nearer
/// of the two bracketing points (segments where it changes are skipped: the fold is there).
fn crossings(s: &Sweep, st: &BranchStability, f: f64) -> Option<Vec<(f64, bool)>> {
    let mut out = Vec::new();
    for i in 0..s.points.len() - 1 {
        let (a, b) = (&s.points[i], &s.points[i + 1]);
        let (fa, fb) = (a.freq_hz(), b.freq_hz());
        if (fa <= f && f < fb) || (fb <= f && f < fa) {
            if st.stable(i) != st.stable(i + 1) {
                return None;
            }
            let t = (f - fa) / (fb - fa);
            out.push((a.x_pp_m + t * (b.x_pp_m - a.x_pp_m), st.stable(i)));
        }
    }
    Some(out)
}

/// The connected branch of every paper case at each of its `X_max` that a force reaches:
/// `f(name, x_max_pp_mm, system, force, sweep)`.
fn each_paper_sweep(mut f: impl FnMut(&str, f64, &mountfrf::model::system::System, f64, &Sweep)) {
    for (name, sys, targets) in paper_cases() {
        for x in targets {
            match force_for_x_max(&sys, x * 1e-3, &settings()) {
                Ok(r) => f(&name, x, &sys, r.force, &r.sweep),
                Err(AnalysisError::Unreachable { .. }) => continue,
                Err(e) => panic!("{name} X_max {x}: {e}"),
            }
        }
    }
}

#[test]
fn stability_changes_at_the_folds_and_the_middle_response_is_unstable_on_every_paper_case() {
    let (mut cases, mut unstable, mut points, mut folds, mut triples, mut fast, mut jumps) = (0, 0, 0, 0, 0, 0, 0);
    each_paper_sweep(|name, x, sys, force, s| {
        let problem = HbmProblem::new(sys, force);
        let st = branch_stability(&problem, s);
        let odd: Vec<_> = st.changes.iter().filter(|c| c.kind != ChangeKind::Fold).collect();
        assert!(odd.is_empty(), "{name} X_max {x}: stability changes away from a fold: {odd:?}");
        assert!(st.stable(0), "{name} X_max {x}: the start is unstable");
        let count = st.points[0].eigenvalues.len();
        assert!(
            st.points.iter().filter(|p| p.computed).all(|p| p.eigenvalues.len() == count),
            "{name} X_max {x}: the number of finite eigenvalues changes along the branch"
        );
        // One change per fold, each between the two points that bracket it.
        assert_eq!(st.changes.len(), s.turning_points.len(), "{name} X_max {x}: {:?}", st.changes);
        for (c, t) in st.changes.iter().zip(&s.turning_points) {
            assert_eq!(c.after_index, t.after_index, "{name} X_max {x}: change {c:?} vs fold {t:?}");
        }
        for w in s.points.windows(2) {
            let f = 0.5 * (w[0].freq_hz() + w[1].freq_hz());
            let Some(c) = crossings(s, &st, f) else { continue };
            if c.len() == 3 {
                let mut c = c;
                c.sort_by(|a, b| a.0.total_cmp(&b.0));
                assert!(c[0].1 && !c[1].1 && c[2].1, "{name} X_max {x} at {f} Hz: {c:?}");
                triples += 1;
            }
        }
        // The rig jumps once at every fold (each fold ends the stable part one direction
        // follows), lands on the branch, and records stable points only.
        let rig = stepped_sine(&problem, s, &st, &settings());
        assert!(rig.notes.is_empty(), "{name} X_max {x}: {:?}", rig.notes);
        assert_eq!(rig.jumps.len(), s.turning_points.len(), "{name} X_max {x}: {:?}", rig.jumps);
        for j in &rig.jumps {
            assert!(s
                .turning_points
                .iter()
                .any(|t| t.freq_hz == j.freq_hz && (t.x_pp_mm - j.from_x_pp_mm).abs() < 1e-12));
        }
        jumps += rig.jumps.len();
        unstable += st.unstable_count();
        fast += st.points.iter().filter(|p| p.fast_unstable_pairs > 0).count();
        points += s.points.len();
        folds += s.turning_points.len();
        cases += 1;
    });
    assert!(cases >= 30, "only {cases} cases");
    assert!(folds > 0 && triples > 0, "no folds ({folds}) or no three-response frequencies ({triples})");
    eprintln!(
        "{cases} cases: {unstable} of {points} branch points unstable, {folds} folds, {triples} three-response checks, {jumps} stepped-sine jumps, {fast} points with a fast (|Im| >= w/2) growing pair"
    );
}

#[test]
fn system_a_at_2_5_mm_jumps_up_and_down_between_its_folds() {
    use mountfrf::analysis::report::{analyse, Forcing};
    use mountfrf::analysis::stepped::SweepDirection;
    let sys = mountfrf::model::reference::system_a(3);
    let case = analyse(&sys, Forcing::XMaxPpMm(2.5), &settings(), None, serde_json::Value::Null).unwrap();
    let r = &case.report;
    assert_eq!(r.jumps.len(), 2, "{:?}", r.jumps);
    let (up, down) = (&r.jumps[0], &r.jumps[1]);
    assert_eq!((up.sweep, down.sweep), (SweepDirection::Up, SweepDirection::Down));
    // Hysteresis: the down-sweep jumps at the lower fold, the up-sweep at the upper one.
    assert!(down.freq_hz < up.freq_hz && (18.0..22.0).contains(&down.freq_hz) && (18.0..22.0).contains(&up.freq_hz));
    let folds: Vec<f64> = r.turning_points.iter().map(|t| t.freq_hz).collect();
    assert!(
        folds.iter().any(|f| (f - up.freq_hz).abs() < 1e-12) && folds.iter().any(|f| (f - down.freq_hz).abs() < 1e-12)
    );
    let points = &r.branches[0].points;
    assert!(points.iter().all(|p| p["stable"].is_boolean()));
    assert!(points.iter().any(|p| p["stable"] == false));
    let json = serde_json::to_value(r).unwrap();
    assert!(
        json["stepped"]["up"].as_array().unwrap().len() > 50 && json["stepped"]["down"].as_array().unwrap().len() > 50
    );
    assert_eq!(json["jumps"][0]["sweep"], "up");
}

/// The sampled stability (eigenvalues where the counts can change) against the eigenvalues of
/// every point: the same counts at every point, the same changes. Returns the share of points
/// computed.
fn sampled_matches_every_point(name: &str, problem: &HbmProblem, s: &Sweep) -> f64 {
    let (sampled, every) = (branch_stability(problem, s), branch_stability_every_point(problem, s));
    assert!(every.points.iter().all(|p| p.computed));
    for (i, (a, b)) in sampled.points.iter().zip(&every.points).enumerate() {
        let counts = |p: &mountfrf::solve::stability::PointStability| {
            (p.stable(), p.unstable_real, p.unstable_complex_pairs, p.fast_unstable_pairs)
        };
        assert_eq!(counts(a), counts(b), "{name}: point {i} of {} ({} Hz)", s.points.len(), s.points[i].freq_hz());
        if a.computed {
            assert_eq!(a.eigenvalues, b.eigenvalues, "{name}: point {i}");
        }
    }
    let key = |c: &mountfrf::solve::stability::StabilityChange| (c.after_index, c.kind, c.becomes_stable);
    assert_eq!(
        sampled.changes.iter().map(key).collect::<Vec<_>>(),
        every.changes.iter().map(key).collect::<Vec<_>>(),
        "{name}"
    );
    let share = sampled.points.iter().filter(|p| p.computed).count() as f64 / s.points.len() as f64;
    eprintln!("{name}: {:.0} % of {} points computed", 100.0 * share, s.points.len());
    share
}

#[test]
fn sampled_stability_is_that_of_every_point_on_every_paper_case_and_on_chains() {
    let (mut cases, mut share) = (0, 0.0);
    each_paper_sweep(|name, x, sys, force, s| {
        share += sampled_matches_every_point(&format!("{name} X_max {x}"), &HbmProblem::new(sys, force), s);
        cases += 1;
    });
    assert!(cases >= 30, "only {cases} cases");
    // Chains of hardening Kelvin-Voigt mounts (`bench --chain`): folds at every resonance,
    // growing pairs away from the folds, fast pairs.
    let text = |n: usize| {
        mountfrf::app::model_file::model_from_text(
            &mountfrf::analysis::chain::chain_model_text(n),
            std::path::Path::new("chain.toml"),
            None,
        )
    };
    let band =
        mountfrf::solve::continuation::ContinuationSettings { freq_from_hz: 1.0, freq_to_hz: 100.0, ..settings() };
    for n in [4, 6, 8] {
        let model = text(n).unwrap();
        let problem = HbmProblem::new(&model.system, model.first_force_n);
        let s = mountfrf::solve::continuation::sweep(&problem, &band, &mut mountfrf::solve::continuation::NoObserver)
            .unwrap();
        assert!(s.stop.is_completed() && s.turning_points.len() >= 2, "chain {n}: {:?}", s.stop);
        share += sampled_matches_every_point(&format!("chain of {n}"), &problem, &s);
        cases += 1;
    }
    eprintln!("{cases} cases: {:.0} % of the points computed on average", 100.0 * share / cases as f64);
}
