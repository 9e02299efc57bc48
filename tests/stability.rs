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
        fast += st.points.iter().filter(|p| p.fast_unstable_pairs.is_some_and(|k| k > 0)).count();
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
/// every point: the same slow-flow verdicts at every point (stable or not, unstable real
/// eigenvalues, unstable slow pairs), the same changes, and the same count of fast growing
/// pairs wherever the sampled one gives a count (every computed point, and those the computed
/// points on either side certify). Both as `branch_stability` samples this system and sampled
/// from every 16th point whatever its size (the samples' test on the small systems too).
/// Returns the share of points computed by `branch_stability`, and counts the points whose
/// fast count is left open and the stretches with a fast growing pair in `fast`.
fn sampled_matches_every_point(name: &str, problem: &HbmProblem, s: &Sweep, open: &mut [usize; 2]) -> f64 {
    use mountfrf::solve::stability::{branch_stability_sampled, PointStability, SAMPLE_STRIDE};
    let every = branch_stability_every_point(problem, s);
    assert!(every.points.iter().all(|p| p.computed && p.fast_unstable_pairs.is_some()));
    let mut share = 0.0;
    for (how, sampled) in [
        ("as sampled", branch_stability(problem, s)),
        ("from every 16th", branch_stability_sampled(problem, s, SAMPLE_STRIDE)),
    ] {
        for (i, (a, b)) in sampled.points.iter().zip(&every.points).enumerate() {
            let slow = |p: &PointStability| (p.stable(), p.unstable_real, p.unstable_complex_pairs);
            let at = format!("{name} {how}: point {i} of {} ({} Hz)", s.points.len(), s.points[i].freq_hz());
            assert_eq!(slow(a), slow(b), "{at}");
            match a.fast_unstable_pairs {
                Some(k) => assert_eq!(Some(k), b.fast_unstable_pairs, "{at}: fast pairs"),
                None => {
                    assert!(!a.computed, "{at}: a computed point without its fast count");
                    open[0] += 1;
                    open[1] += usize::from(b.fast_unstable_pairs.is_some_and(|k| k > 0));
                }
            }
            if a.computed {
                assert_eq!(a.eigenvalues, b.eigenvalues, "{at}");
            }
        }
        let key = |c: &mountfrf::solve::stability::StabilityChange| (c.after_index, c.kind, c.becomes_stable);
        assert_eq!(
            sampled.changes.iter().map(key).collect::<Vec<_>>(),
            every.changes.iter().map(key).collect::<Vec<_>>(),
            "{name} {how}"
        );
        let computed = sampled.points.iter().filter(|p| p.computed).count() as f64 / s.points.len() as f64;
        eprintln!("{name} {how}: {:.0} % of {} points computed", 100.0 * computed, s.points.len());
        if how == "as sampled" {
            share = computed;
        }
    }
    share
}

#[test]
fn sampled_stability_is_that_of_every_point_on_every_paper_case_and_on_chains() {
    let (mut cases, mut share, mut open) = (0, 0.0, [0, 0]);
    each_paper_sweep(|name, x, sys, force, s| {
        share += sampled_matches_every_point(&format!("{name} X_max {x}"), &HbmProblem::new(sys, force), s, &mut open);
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
    for n in [4, 6, 8, 16] {
        let model = text(n).unwrap();
        let problem = HbmProblem::new(&model.system, model.first_force_n);
        let s = mountfrf::solve::continuation::sweep(&problem, &band, &mut mountfrf::solve::continuation::NoObserver)
            .unwrap();
        assert!(s.stop.is_completed() && s.turning_points.len() >= 2, "chain {n}: {:?}", s.stop);
        share += sampled_matches_every_point(&format!("chain of {n}"), &problem, &s, &mut open);
        cases += 1;
    }
    eprintln!(
        "{cases} cases: {:.0} % of the points computed on average; {} points without a count of fast pairs ({} of them with a fast growing pair)",
        100.0 * share / cases as f64,
        open[0],
        open[1]
    );
}

/// The backward error of `lambda` as an eigenvalue of `P(lambda) = sum_j lambda^j P_j`:
/// `sigma_min(P(lambda)) / sum_j |lambda|^j |P_j|` (Frobenius norms), each row and column of the
/// `P_j` first brought to a largest entry of one over the powers at `|lambda|` (force rows in N
/// against displacements in m differ by orders of magnitude).
fn backward_error(coeffs: &[nalgebra::DMatrix<f64>], lambda: nalgebra::Complex<f64>) -> f64 {
    use nalgebra::{Complex, DMatrix};
    let m = coeffs[0].nrows();
    let size = DMatrix::from_fn(m, m, |r, c| {
        coeffs.iter().zip(0..).map(|(p, j)| p[(r, c)].abs() * lambda.norm().powi(j)).sum::<f64>()
    });
    let inv = |v: f64| if v > 0.0 { 1.0 / v } else { 1.0 };
    let rows: Vec<f64> = (0..m).map(|r| inv(size.row(r).max())).collect();
    let cols: Vec<f64> = (0..m).map(|c| inv((0..m).map(|r| rows[r] * size[(r, c)]).fold(0.0, f64::max))).collect();
    let mut p = DMatrix::<Complex<f64>>::zeros(m, m);
    let mut scale = 0.0;
    let mut lk = Complex::new(1.0, 0.0);
    for pj in coeffs {
        let scaled = DMatrix::from_fn(m, m, |r, c| rows[r] * pj[(r, c)] * cols[c]);
        scale += scaled.norm() * lk.norm();
        p += scaled.map(|v| Complex::new(v, 0.0)) * lk;
        lk *= lambda;
    }
    p.singular_values().iter().copied().fold(f64::INFINITY, f64::min) / scale
}

/// The counts of a point.
fn counts(p: &mountfrf::solve::stability::PointStability) -> (bool, usize, usize, Option<usize>) {
    (p.stable(), p.unstable_real, p.unstable_complex_pairs, p.fast_unstable_pairs)
}

/// Every point of `s`: the eigenvalues block by block (`point_stability`: diagonal blocks, the
/// Hessenberg QR) against those of the whole pencil by nalgebra's Schur form
/// (`point_stability_whole`): the same number, each within `1e-7` of the larger of `w` and the
/// largest `|lambda|`, the same counts and the same sign of the largest slow real part. Returns
/// how many points were split into more than one block.
fn blocks_match_the_whole_pencil(name: &str, problem: &HbmProblem, s: &Sweep) -> usize {
    use mountfrf::solve::stability::{
        diagonal_blocks, perturbation_coefficients, point_stability, point_stability_whole,
    };
    let mut split = 0;
    for (i, p) in s.points.iter().enumerate() {
        if diagonal_blocks(&perturbation_coefficients(problem, &p.xi, p.w)).len() > 1 {
            split += 1;
        }
        let (a, b) = (point_stability(problem, &p.xi, p.w), point_stability_whole(problem, &p.xi, p.w));
        let at = format!("{name}: point {i} of {} ({} Hz)", s.points.len(), p.freq_hz());
        assert_eq!(counts(&a), counts(&b), "{at}");
        assert_eq!(a.max_real_part.is_nan(), b.max_real_part.is_nan(), "{at}");
        assert_eq!(a.eigenvalues.len(), b.eigenvalues.len(), "{at}: {:?} vs {:?}", a.eigenvalues, b.eigenvalues);
        let scale = b.eigenvalues.iter().map(|l| l.norm()).fold(p.w, f64::max);
        let mut used = vec![false; b.eigenvalues.len()];
        for l in &a.eigenvalues {
            let k = (0..used.len())
                .filter(|&k| !used[k])
                .min_by(|&x, &y| (b.eigenvalues[x] - l).norm().total_cmp(&(b.eigenvalues[y] - l).norm()))
                .expect("as many");
            used[k] = true;
            let far = (b.eigenvalues[k] - l).norm() > 1e-7 * scale;
            // Apart by more: an ill-conditioned eigenvalue (a near-double one), which each
            // method places to its rounding; both must then be eigenvalues to working
            // accuracy (backward error), the new one no worse than the reference's.
            if far {
                let coeffs = perturbation_coefficients(problem, &p.xi, p.w);
                let (ours, theirs) = (backward_error(&coeffs, *l), backward_error(&coeffs, b.eigenvalues[k]));
                assert!(
                    ours <= 1e-11 && ours <= 100.0 * theirs.max(1e-14),
                    "{at}: {l} (backward error {ours:.1e}) vs {} ({theirs:.1e})",
                    b.eigenvalues[k]
                );
            }
        }
    }
    split
}

#[test]
fn block_by_block_eigenvalues_are_the_whole_pencils_on_paper_cases_chains_and_duffing_models() {
    let (mut cases, mut split, mut points) = (0, 0, 0);
    each_paper_sweep(|name, x, sys, force, s| {
        split += blocks_match_the_whole_pencil(&format!("{name} X_max {x}"), &HbmProblem::new(sys, force), s);
        points += s.points.len();
        cases += 1;
    });
    assert!(cases >= 30, "only {cases} cases");
    // On the paper's branches there is no mean response: every point splits (mean, harmonics).
    assert_eq!(split, points, "paper cases: {split} of {points} points split");
    let band =
        mountfrf::solve::continuation::ContinuationSettings { freq_from_hz: 1.0, freq_to_hz: 100.0, ..settings() };
    for n in [4, 8] {
        let model = mountfrf::app::model_file::model_from_text(
            &mountfrf::analysis::chain::chain_model_text(n),
            std::path::Path::new("chain.toml"),
            None,
        )
        .unwrap();
        let problem = HbmProblem::new(&model.system, model.first_force_n);
        let s = mountfrf::solve::continuation::sweep(&problem, &band, &mut mountfrf::solve::continuation::NoObserver)
            .unwrap();
        assert!(s.stop.is_completed(), "chain {n}: {:?}", s.stop);
        blocks_match_the_whole_pencil(&format!("chain of {n}"), &problem, &s);
    }
    // Hardening and softening single masses down to small damping (folds, an unstable middle
    // branch); 10 Hz, 2 % to 0.1 % damping.
    let k: f64 = 3947.841760435743;
    for (zeta, b) in [(0.02, 1e5), (0.005, 1e5), (0.001, 3e4), (0.02, -2e4), (0.005, -1e4)] {
        let sys = mountfrf::model::reference::duffing_like(1.0, 2.0 * zeta * k.sqrt(), k, b);
        let problem = HbmProblem::new(&sys, 0.3);
        let band =
            mountfrf::solve::continuation::ContinuationSettings { freq_from_hz: 5.0, freq_to_hz: 25.0, ..settings() };
        let s = mountfrf::solve::continuation::sweep(&problem, &band, &mut mountfrf::solve::continuation::NoObserver)
            .unwrap();
        blocks_match_the_whole_pencil(&format!("duffing zeta {zeta} b {b}"), &problem, &s);
    }
}
