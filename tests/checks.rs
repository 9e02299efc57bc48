//! Every result checked: each nonlinear curve of every shipped figure carries its agreement with
//! the level set, within the stated tolerance, in the figure's JSON and markdown; a curve that
//! disagrees is marked.

use mountfrf::analysis::{compare_methods, level_grid_for, AGREEMENT_TOLERANCE};
use mountfrf::app::scenario::Scenario;
use mountfrf::app::{compute_figure, Workspace};
use mountfrf::figure::NoRunObserver;
use mountfrf::model::reference;
use mountfrf::model::system::ForceOn;
use mountfrf::solve::continuation::{sweep, ContinuationSettings, NoObserver};
use mountfrf::solve::hbm::HbmProblem;
use std::path::Path;

#[test]
fn every_nonlinear_curve_of_the_paper_agrees_with_the_level_set() {
    let mut ws = Workspace::default();
    let mut total = 0;
    for (path, text) in mountfrf::app::paper::SCENARIOS {
        let scenario = Scenario::from_toml_str(text, Path::new(path)).unwrap();
        let fig = compute_figure(&scenario, &mut ws, &mut NoRunObserver).unwrap();
        let has_nonlinear = scenario.panels.iter().any(|p| {
            use mountfrf::app::scenario::PanelKind::*;
            matches!(p.kind, Nonlinear | AdHoc | Backbone | Convergence | Stepped)
        });
        assert_eq!(has_nonlinear, !fig.checks.is_empty(), "{}: checks {}", fig.id, fig.checks.len());
        for c in &fig.checks {
            assert!(c.within_tolerance, "{}: {} disagrees: {c:?}", fig.id, c.curve);
            assert!(c.max_level_residual < AGREEMENT_TOLERANCE && c.max_relative_x_difference < AGREEMENT_TOLERANCE);
            let dx = (c.x_max_continuation_pp_mm / c.x_max_level_set_pp_mm - 1.0).abs();
            assert!(dx < AGREEMENT_TOLERANCE, "{}: X_max {dx:e}", c.curve);
        }
        if !fig.checks.is_empty() {
            assert!(fig.markdown.contains("## Checked against the level set"), "{}", fig.id);
            let json = mountfrf::sinks::files::export::json_document(&fig, &[]);
            assert_eq!(json["agreement"].as_array().unwrap().len(), fig.checks.len());
        }
        total += fig.checks.len();
    }
    // 5 levels x 4 panels (Fig. 8) and so on: well over a hundred curves in all.
    assert!(total > 100, "{total} curves checked");
}

#[test]
fn each_level_row_of_a_nonlinear_panel_carries_its_agreement() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/scenarios/fig9.toml");
    let fig =
        compute_figure(&Scenario::from_file(&path).unwrap(), &mut Workspace::default(), &mut NoRunObserver).unwrap();
    let panels = fig.summary["panels"].as_array().unwrap();
    let rows: Vec<_> = panels.iter().flat_map(|p| p["levels"].as_array().cloned().unwrap_or_default()).collect();
    assert!(rows.len() >= 10);
    for r in rows.iter().filter(|r| r["reachable"] == true) {
        let a = &r["agreement"];
        assert!(a["max_level_residual"].as_f64().unwrap() < 1e-10, "{r}");
        assert!(a["within_tolerance"].as_bool().unwrap());
        assert_eq!(r["x_max_refined"], true);
    }
}

#[test]
fn a_curve_off_the_level_set_is_marked() {
    let system = reference::system_b(3, ForceOn::Engine);
    let settings = ContinuationSettings::default();
    let force = 150.0;
    let mut s = sweep(&HbmProblem::new(&system, force), &settings, &mut NoObserver).unwrap();
    let branches = level_grid_for(&system, &settings).branches(&system, force);
    let good = compare_methods(&HbmProblem::new(&system, force), &s, &branches, &settings).unwrap();
    assert!(good.within_tolerance, "{}", good.describe());
    // The same branch with every amplitude 1 % too large: no longer on G = F.
    for p in &mut s.points {
        p.xi *= 1.01;
        p.x_pp_m *= 1.01;
    }
    let bad = compare_methods(&HbmProblem::new(&system, force), &s, &branches, &settings).unwrap();
    assert!(!bad.within_tolerance);
    assert!(bad.max_level_residual > 5e-3, "{}", bad.describe());
    assert!(bad.describe().contains("OUTSIDE the tolerance"));
}

#[test]
fn isolated_branches_at_290_n_are_checked_by_continuation() {
    // System B, inertia track, n = 2, force on the engine, F = 290.10 N: the 400 x 180 grid joins
    // two pieces of the connected branch near 19.97 Hz into a small loop; continuation from it
    // runs to the band's ends, so it is not isolated. The real isolated branch (17.46-18.43 Hz)
    // gets its maximum refined on the arc: about 2.26348 mm p-p near 17.491 Hz (its level-set
    // vertices say 2.263393 mm at 17.4954 Hz).
    use mountfrf::analysis::{isolated_branches, sweep_x_max, validate_isolated_branches};
    use mountfrf::model::system::SystemKind;
    use mountfrf::model::table::MountKind;
    let system = reference::paper_system(SystemKind::B, MountKind::InertiaTrack, 2, ForceOn::Engine);
    let settings = ContinuationSettings::default();
    let force = 290.10;
    let problem = HbmProblem::new(&system, force);
    let s = sweep(&problem, &settings, &mut NoObserver).unwrap();
    let (_, x_max) = sweep_x_max(&problem, &s, &settings);
    let level = level_grid_for(&system, &settings).branches(&system, force);
    let mut iso = isolated_branches(&system, force, &level, x_max);
    let found_near_20 = iso.iter().any(|b| (b.max_freq_hz - 19.97).abs() < 0.1);
    let notes = validate_isolated_branches(&system, force, &settings, &s, &mut iso);
    assert!(iso.iter().all(|b| (b.max_freq_hz - 19.97).abs() > 0.1), "{iso:#?}");
    if found_near_20 {
        assert!(
            notes.iter().any(|n| n.text.starts_with("not isolated") && n.text.contains("connected branch")),
            "{notes:?}"
        );
    }
    let real: Vec<_> = iso.iter().filter(|b| b.max_freq_hz > 17.0 && b.max_freq_hz < 18.5).collect();
    assert_eq!(real.len(), 1, "{iso:#?}");
    let b = real[0];
    assert_eq!(b.method, "continuation");
    assert!(b.max_refined);
    assert!((b.max_x_pp_mm - 2.26348).abs() < 2e-5, "max {} mm", b.max_x_pp_mm);
    assert!((b.max_freq_hz - 17.491).abs() < 2e-3, "at {} Hz", b.max_freq_hz);
    assert!(b.max_x_pp_mm >= b.points.iter().map(|p| p.x_pp_m * 1e3).fold(0.0, f64::max) - 1e-9);
    assert!(!b.turning_points.is_empty(), "a closed branch turns twice at least");
}

#[test]
fn wide_bands_are_swept_to_their_end_at_physical_frequencies() {
    // Up to 100 kHz (and beyond) the sweep reaches the band's end, every point at w > 0, with
    // the same X_max as over 0.5-50 Hz (the resonances lie there), and the level set agrees.
    use mountfrf::analysis::{force_for_x_max, sweep_x_max};
    for system in [reference::system_a(3), reference::system_b(3, ForceOn::Engine)] {
        let base = ContinuationSettings::default();
        let problem = HbmProblem::new(&system, 100.0);
        let narrow = sweep(&problem, &base, &mut NoObserver).unwrap();
        let (f_n, x_n) = sweep_x_max(&problem, &narrow, &base);
        // Far beyond (1 GHz) a sweep may stop, but says where and why, and soon.
        let far = sweep(&problem, &base.clone().with_band(0.5, 1e9).unwrap(), &mut NoObserver).unwrap();
        assert!(far.points.len() < 5000 && far.points.iter().all(|p| p.w > 0.0), "{}", far.stop.describe());
        for to in [1e3, 1e4, 1e5] {
            let settings = base.clone().with_band(0.5, to).unwrap();
            let s = sweep(&problem, &settings, &mut NoObserver).unwrap();
            assert!(s.stop.is_completed(), "{} to {to} Hz: {}", system.name, s.stop.describe());
            assert!(s.points.iter().all(|p| p.w > 0.0));
            assert!((s.points.last().unwrap().freq_hz() / to - 1.0).abs() < 1e-12);
            assert!(s.points.len() < 2000, "{} points", s.points.len());
            let (f, x) = sweep_x_max(&problem, &s, &settings);
            assert!(
                (x / x_n - 1.0).abs() < 1e-9 && (f - f_n).abs() < 1e-6,
                "{to} Hz: X_max {x} at {f} vs {x_n} at {f_n}"
            );
            let branches = level_grid_for(&system, &settings).branches(&system, 100.0);
            let a = compare_methods(&problem, &s, &branches, &settings).unwrap();
            assert!(a.within_tolerance, "{} to {to} Hz: {}", system.name, a.describe());
        }
    }
    // The inverse problem over 0.5 Hz .. 1 GHz ends at once (it ran 44 s and failed before).
    let settings = ContinuationSettings::default().with_band(0.5, 1e9).unwrap();
    let r = force_for_x_max(&reference::system_a(3), 1e-3, &settings).unwrap();
    assert!((r.x_max_pp_m / 1e-3 - 1.0).abs() < 1e-9 && r.sweeps_run < 20);
}

#[test]
fn sweep_json_says_how_each_branch_was_found_and_checked() {
    let json = std::env::temp_dir().join(format!("mountfrf-checks-{}.json", std::process::id()));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_mountfrf"))
        .args(["sweep", "--system", "b", "--mount", "inertia-track", "--order", "2", "--force-on", "engine"])
        .args(["--force", "290.10", "--json", json.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("not isolated"), "{stdout}");
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let branches = j["branches"].as_array().unwrap();
    assert_eq!(branches.len(), 2, "the connected branch and one isolated branch: {branches:#?}");
    let iso = &branches[1];
    assert_eq!(iso["method"], "continuation");
    assert_eq!(iso["trace"], "the isolated branch closed on itself");
    assert_eq!(iso["refined"], true);
    assert!(iso["turning_points"].as_array().unwrap().len() >= 2);
    assert!((iso["max_x_pp_mm"].as_f64().unwrap() - 2.26348).abs() < 2e-5);
    assert_eq!(j["isolated_notes"].as_array().unwrap().len(), 1);
    assert_eq!(j["x_max_refined"], true);
    assert!(j["maxima"].as_array().unwrap().iter().all(|m| m["refined"] == true));
    assert!(j["turning_points"].as_array().unwrap().iter().all(|t| t["refined"] == true));
    assert_eq!(j["agreement"]["within_tolerance"], true);
    let _ = std::fs::remove_file(json);
}

fn computed(toml: &str) -> mountfrf::figure::Figure {
    let scenario = Scenario::from_toml_str(toml, Path::new("test.toml")).unwrap();
    compute_figure(&scenario, &mut Workspace::default(), &mut NoRunObserver).unwrap()
}

#[test]
fn left_out_fits_and_backbone_levels_are_warnings_not_silence() {
    // Table 1 has a handful of amplitudes: a fit of order 12 cannot be made.
    let fig = computed(
        "id = \"t\"\ntitle = \"T\"\ncaption = \"\"\n[model]\nmount = \"inertia-track\"\n\
         [[panel]]\nid = \"a\"\ntitle = \"k_u\"\nkind = \"ku-fit\"\norders = [1, 2, 12]\n",
    );
    assert_eq!(fig.panels[0].series.len(), 3, "the table and two fits");
    assert!(fig.warnings.iter().any(|w| w.contains("order-12 fit of k_u is left out")), "{:?}", fig.warnings);
    assert!(fig.markdown.contains("| 12 | no fit:"), "{}", fig.markdown);
    // A backbone over levels one of which no force reaches (system B, n = 2, X_max = 2.0 mm:
    // X_max jumps over it): that level is named, the others kept.
    let fig = computed(
        "id = \"b\"\ntitle = \"B\"\ncaption = \"\"\n[model]\nmount = \"inertia-track\"\norder = 2\n\
         [[panel]]\nid = \"a\"\ntitle = \"backbone\"\nkind = \"backbone\"\nclassical = true\nx_max_pp_mm = [1.0, 1.5, 2.0]\n\
         [[panel.backbones]]\nlabel = \"B\"\nsystem = \"b\"\nforce_on = \"engine\"\nresponse = \"x\"\nmode = 3\n",
    );
    let w = fig.warnings.join("\n");
    assert!(w.contains("X_max = 2 mm p-p is left out of the backbone"), "{w}");
    // A mode no maximum belongs to (system A has two): an empty backbone, and no fits, said so.
    let fig = computed(
        "id = \"c\"\ntitle = \"C\"\ncaption = \"\"\n[model]\nmount = \"inertia-track\"\norder = 3\n\
         [[panel]]\nid = \"a\"\ntitle = \"backbone\"\nkind = \"backbone\"\nclassical = true\nforce_n = [50.0, 100.0, 150.0]\n\
         [[panel.backbones]]\nlabel = \"A\"\nsystem = \"a\"\nresponse = \"xe\"\nmode = 5\n",
    );
    assert!(
        fig.warnings
            .iter()
            .any(|w| w.contains("of the Duffing and asymmetric fits only [] could be made from 0 points")),
        "{:?}",
        fig.warnings
    );
}

/// The Duffing-like mass (closed form: `a^2 [(K(a) - m w^2)^2 + (c w)^2] = F^2` with
/// `K(a) = k (1 + 4 b a^2)` is largest in `a` where its `w`-derivative vanishes,
/// `K(a) - m w^2 = c^2 / (2 m)`): the level set agrees with continuation at a sharp fold tip that falls
/// between two grid amplitudes, and beyond the default grid's 8 mm p-p (a taller grid is made),
/// and both give the closed form's X_max.
#[test]
fn fold_tips_and_amplitudes_beyond_the_default_grid_agree_with_the_closed_form() {
    use mountfrf::analysis::level_grid_taller;
    let (m, c, k, b) = (1.0, 2.5132741228718345, 3947.841760435743, 1e5);
    let system = reference::duffing_like(m, c, k, b);
    // 0.3 N: the fold tip at 2.83 mm p-p near 13 Hz; 3 N: beyond 8 mm p-p near 29 Hz.
    for (force, to_hz) in [(0.3, 25.0), (3.0, 40.0)] {
        let settings = ContinuationSettings { freq_from_hz: 5.0, freq_to_hz: to_hz, ..Default::default() };
        // Closed form: bisect a^2 [(c^2 / 2m)^2 + c^2 w^2] = F^2, m w^2 = K(a) - c^2 / 2m, for a (0-p).
        let g = |a: f64| {
            let d = c * c / (2.0 * m);
            let w2 = (k * (1.0 + 4.0 * b * a * a) - d) / m;
            a * a * (d * d + c * c * w2) - force * force
        };
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if g(mid) > 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let x_closed = 2.0 * 0.5 * (lo + hi);
        assert!(force < 1.0 || x_closed > 8e-3, "the second case reaches beyond the default grid");
        let problem = HbmProblem::new(&system, force);
        let s = sweep(&problem, &settings, &mut NoObserver).unwrap();
        let grid = level_grid_for(&system, &settings);
        let taller = level_grid_taller(&system, &settings, &grid, x_closed);
        assert_eq!(taller.is_some(), x_closed > 8e-3, "F = {force}: X = {x_closed}");
        let branches = taller.as_ref().unwrap_or(&grid).branches(&system, force);
        let a = compare_methods(&problem, &s, &branches, &settings).unwrap();
        assert!(a.within_tolerance, "F = {force} N: {}", a.describe());
        for (what, x) in [("continuation", a.x_max_continuation_pp_mm), ("level set", a.x_max_level_set_pp_mm)] {
            assert!((x * 1e-3 / x_closed - 1.0).abs() < 1e-7, "F = {force} N, {what}: {x} mm vs {} mm", x_closed * 1e3);
        }
    }
}

/// A hardening resonance cut by the band's end (the fold lies beyond 25 Hz): near the end the
/// upper and middle branches run within a grid cell of each other and the default grid joins
/// them wrongly; the check takes the level set once more on a finer grid, says so, and agrees.
#[test]
fn branches_a_cell_apart_are_separated_by_the_finer_grid() {
    use mountfrf::analysis::check_against_level_set;
    let system = reference::duffing_like(1.0, 2.5132741228718345, 3947.841760435743, 1e5);
    let settings = ContinuationSettings { freq_from_hz: 5.0, freq_to_hz: 25.0, ..Default::default() };
    let problem = HbmProblem::new(&system, 2.0);
    let s = sweep(&problem, &settings, &mut NoObserver).unwrap();
    let grid = level_grid_for(&system, &settings);
    let first = compare_methods(&problem, &s, &grid.branches(&system, 2.0), &settings).unwrap();
    assert!(!first.within_tolerance, "the default grid joins the branches: {}", first.describe());
    let x_max = s.points.iter().map(|p| p.x_pp_m).fold(0.0, f64::max);
    let (a, _) = check_against_level_set(&problem, &s, &grid, &settings, x_max);
    let a = a.unwrap();
    assert!(a.within_tolerance, "{}", a.describe());
    assert_eq!(a.refined_grid, Some([800, 720]));
    assert!(a.describe().contains("finer level-set grid"));
    assert!((a.x_max_level_set_pp_mm / a.x_max_continuation_pp_mm - 1.0).abs() < 1e-9);
}
