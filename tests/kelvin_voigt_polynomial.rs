//! A Kelvin–Voigt mount whose stiffness is a polynomial in its own amplitude is a mount too: a
//! single mass on `k(X) = k (1 + b X^2)` written as a model file gives the same branch as the
//! Duffing-like reference system built by hand, and a polynomial that turns negative is a
//! constraint the sweep stops at.

use mountfrf::analysis::sweep_x_max;
use mountfrf::app::model_file::model_from_text;
use mountfrf::model::reference::duffing_like;
use mountfrf::solve::continuation::{sweep, ContinuationSettings, NoObserver};
use mountfrf::solve::hbm::HbmProblem;
use std::path::Path;

const M: f64 = 100.0;
const C: f64 = 300.0;
const K: f64 = 4.0e5;
const B_PER_M2: f64 = 2.0e4;

fn file(k_poly: &str) -> String {
    format!(
        "name = \"mass on a hardening spring\"\n[[body]]\nname = \"mass\"\nmass_kg = {M}\n\
         [[mount]]\nname = \"spring\"\nbetween = [\"mass\", \"ground\"]\nk_n_per_m = {k_poly}\nc_n_s_per_m = {C}\n\
         [[force]]\non = \"mass\"\namplitude_n = 50.0\n"
    )
}

#[test]
fn a_polynomial_kelvin_voigt_mount_matches_the_duffing_like_reference() {
    // X in mm p-p in the file: b X_m^2 = b 1e-6 X_mm^2.
    let text = file(&format!("[{K}, 0.0, {}]", K * B_PER_M2 * 1e-6));
    let model = model_from_text(&text, Path::new("kv.toml"), None).unwrap();
    let reference = duffing_like(M, C, K, B_PER_M2);
    let settings = ContinuationSettings { freq_from_hz: 2.0, freq_to_hz: 20.0, ..Default::default() };
    let x_max = |system| {
        let problem = HbmProblem::new(system, 50.0);
        let s = sweep(&problem, &settings, &mut NoObserver).unwrap();
        assert!(s.stop.is_completed(), "{}", s.stop.describe());
        sweep_x_max(&problem, &s, &settings)
    };
    let (fa, xa) = x_max(&model.system);
    let (fb, xb) = x_max(&reference);
    assert!(
        (xa / xb - 1.0).abs() < 1e-9 && (fa - fb).abs() < 1e-6,
        "file {xa} m at {fa} Hz, reference {xb} m at {fb} Hz"
    );
    // A constant stays a constant: the amplitude-independent mount has no constraints.
    let linear = model_from_text(&file(&format!("{K}")), Path::new("kv.toml"), None).unwrap();
    assert!(linear.system.constraints.is_empty());
    assert!(!model.system.constraints.is_empty(), "k(X) and c(X) are checked along the branch");
}

#[test]
fn a_softening_polynomial_that_turns_negative_is_a_constraint() {
    // k(X) = K (1 - X^2 / 4 mm^2): zero at X = 2 mm p-p.
    let text = file(&format!("[{K}, 0.0, {}]", -K / 4.0));
    let model = model_from_text(&text, Path::new("kv.toml"), None).unwrap();
    let (name, _) = model.system.violated_constraint(2.5e-3).expect("k(X) <= 0 at 2.5 mm");
    assert!(name.contains("k(X)"), "{name}");
    assert!(model.system.violated_constraint(1.0e-3).is_none());
    // A negative constant term is refused, naming the field.
    let e = model_from_text(&file("[-1.0, 3.0]"), Path::new("kv.toml"), None).unwrap_err().to_string();
    assert!(e.contains("mount[0].k_n_per_m"), "{e}");
}

/// The shipped hardening rubber mount swept from far below its resonance (many sub-bands of
/// 100:1): X_max is the same refined peak as from 1 Hz. The joined sweep used to keep the
/// first sub-band's scales, in which a 13 Hz event is located with a frequency unit of
/// 1e-28 Hz (the peak unrefined, 2e-4 Hz off) or, from 1e-300 Hz, not found at all (X_max at
/// 0 Hz).
#[test]
fn a_band_from_far_below_the_resonance_finds_the_same_peak() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/models/rubber_mount_hardening.toml");
    let model = mountfrf::app::model_file::load_model(&path, None).unwrap();
    let problem = HbmProblem::new(&model.system, model.first_force_n);
    let at = |from: f64| {
        let settings = ContinuationSettings { freq_from_hz: from, freq_to_hz: 50.0, ..Default::default() };
        let s = sweep(&problem, &settings, &mut NoObserver).unwrap();
        assert!(s.stop.is_completed());
        mountfrf::analysis::sweep_x_max_checked(&problem, &s, &settings)
    };
    let near = at(1.0);
    assert!((near.freq_hz - 13.4191).abs() < 1e-3 && near.refined, "{near:?}");
    for from in [1e-3, 1e-30, 1e-200] {
        let far = at(from);
        assert!(far.refined, "from {from} Hz: {far:?}");
        assert!((far.freq_hz / near.freq_hz - 1.0).abs() < 1e-9, "from {from} Hz: {far:?} vs {near:?}");
        assert!((far.x_pp_m / near.x_pp_m - 1.0).abs() < 1e-9, "from {from} Hz: {far:?} vs {near:?}");
    }
}
