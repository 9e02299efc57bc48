//! The level-set check on a fold whose two sides pass within one grid cell: the shipped
//! hardening rubber mount over 1-100 Hz at its file's force (the tip at 13.42 Hz, its stable
//! and unstable sides 0.005 Hz and 0.1 % in X apart, far inside a 0.12 Hz cell). A correct
//! continuation passes; one that misses the tip still fails.

use mountfrf::analysis::report::{analyse, Forcing};
use mountfrf::analysis::{check_against_level_set, compare_methods, level_grid_for};
use mountfrf::solve::continuation::{sweep, ContinuationSettings, NoObserver};
use mountfrf::solve::hbm::HbmProblem;

fn rubber() -> (mountfrf::model::system::System, f64) {
    let model =
        mountfrf::app::model_file::load_model(std::path::Path::new("data/models/rubber_mount_hardening.toml"), None)
            .unwrap();
    (model.system, model.first_force_n)
}

fn band() -> ContinuationSettings {
    ContinuationSettings { freq_from_hz: 1.0, freq_to_hz: 100.0, ..Default::default() }
}

#[test]
fn a_correct_sweep_over_a_narrow_fold_tip_passes_its_level_set_check() {
    let (system, force) = rubber();
    let case = analyse(&system, Forcing::ForceN(force), &band(), None, serde_json::Value::Null).unwrap();
    let a = case.report.agreement.as_ref().expect("a level-set check");
    assert!(a.within_tolerance, "{a:?}");
    assert!(a.x_max_relative_difference < 1e-9, "{a:?}");
    // The tip itself: X_max of the continuation on the arc, and the level set's placed by its
    // own equations, agree; it lies between the two turning points' frequencies.
    assert!((case.report.x_max_pp_mm - 2.8311).abs() < 1e-3, "{}", case.report.x_max_pp_mm);
    let folds: Vec<f64> = case.report.turning_points.iter().map(|t| t.freq_hz).collect();
    assert!(folds.iter().any(|&f| f > case.report.x_max_freq_hz && f - case.report.x_max_freq_hz < 0.05), "{folds:?}");
}

#[test]
fn a_sweep_that_misses_the_tip_still_fails_the_check() {
    let (system, force) = rubber();
    let settings = band();
    let problem = HbmProblem::new(&system, force);
    let full = sweep(&problem, &settings, &mut NoObserver).unwrap();
    let grid = level_grid_for(&system, &settings);
    let (agreement, branches) = check_against_level_set(&problem, &full, &grid, &settings, 2.8311e-3);
    assert!(agreement.is_some_and(|a| a.within_tolerance));
    // The same sweep cut 0.3 Hz before the tip: every point is a true solution, but its largest
    // X is not the response's.
    let mut cut = full.clone();
    let end = cut.points.iter().position(|p| p.freq_hz() > 13.1).unwrap();
    cut.points.truncate(end);
    cut.turning_points.clear();
    let a = compare_methods(&problem, &cut, &branches, &settings).expect("a comparison");
    assert!(!a.within_tolerance, "{a:?}");
    assert!(a.x_max_relative_difference > 1e-3, "{a:?}");
    assert!(a.x_max_level_set_pp_mm > a.x_max_continuation_pp_mm * (1.0 + 1e-3), "the level set reaches higher: {a:?}");
}
