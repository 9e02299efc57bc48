//! Design studies of a model file: varied numbers by path give one case each with its maxima, a
//! one-value study is `sweep --model` at the same force, the thread count does not change the
//! result, and a bad field path is an input error naming it.

use mountfrf::analysis::report::{analyse, Forcing};
use mountfrf::analysis::study::Check;
use mountfrf::app::model_file::load_model;
use mountfrf::app::model_study::{ModelForcing, ModelStudy};
use mountfrf::solve::continuation::ContinuationSettings;
use std::path::{Path, PathBuf};
use std::process::Command;

fn model(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data/models").join(name)
}

fn study(name: &str, forcing: ModelForcing, vary: &[&str]) -> Result<ModelStudy, String> {
    let vary: Vec<String> = vary.iter().map(|v| v.to_string()).collect();
    ModelStudy::new(&model(name), None, forcing, &vary, ContinuationSettings::default(), Check::LevelSet)
}

#[test]
fn three_engine_masses_give_three_cases_with_maxima() {
    let s =
        study("powertrain_bounce_pitch.toml", ModelForcing::Scale(1.0), &["body.engine.mass_kg=150,180,210"]).unwrap();
    let r = s.run_until(&|_| {}, &|| false);
    assert_eq!(r.cases.len(), 3);
    for (c, m) in r.cases.iter().zip([150.0, 180.0, 210.0]) {
        assert!(c.error.is_none() && c.completed, "{c:?}");
        assert_eq!(c.values["body.engine.mass_kg"].as_f64(), Some(m));
        assert!(!c.maxima.is_empty(), "{c:?}");
        assert_eq!(c.check, Check::FrozenMounts);
        let a = c.agreement.as_ref().expect("the frozen-mount check");
        assert!(a.within_tolerance && a.frozen_mounts.is_some(), "{a:?}");
    }
    // The bounce mode (the first maximum) falls with the engine's mass.
    let f: Vec<f64> = r.cases.iter().map(|c| c.maxima[0].freq_hz).collect();
    assert!(f[0] > f[1] && f[1] > f[2], "{f:?}");
}

#[test]
fn a_one_value_study_is_sweep_model() {
    let path = model("powertrain_bounce_pitch.toml");
    for (forcing, vary) in [
        (ModelForcing::Scale(1.3), "body.engine.inertia_kg_m2=9"),
        (ModelForcing::XMaxPpMm(0.5), "spring[0].k_n_per_m=20e3"),
    ] {
        let s = study("powertrain_bounce_pitch.toml", forcing, &[vary]).unwrap();
        let c = &s.run_until(&|_| {}, &|| false).cases[0];
        let m = load_model(&path, None).unwrap();
        let f = match forcing {
            ModelForcing::Scale(k) => Forcing::ForceN(k * m.first_force_n),
            ModelForcing::XMaxPpMm(x) => Forcing::XMaxPpMm(x),
            ModelForcing::ForceN(f) => Forcing::ForceN(f),
        };
        let r = analyse(&m.system, f, &ContinuationSettings::default(), None, serde_json::json!({})).unwrap().report;
        assert!((c.force_n - r.force_n).abs() <= 1e-12 * r.force_n, "{} vs {}", c.force_n, r.force_n);
        assert!(
            (c.x_max_pp_mm - r.x_max_pp_mm).abs() <= 1e-12 * r.x_max_pp_mm,
            "{} vs {}",
            c.x_max_pp_mm,
            r.x_max_pp_mm
        );
        assert_eq!(c.maxima.len(), r.maxima.len());
        assert_eq!(c.turning_points.len(), r.turning_points.len());
    }
}

#[test]
fn the_thread_count_does_not_change_the_result() {
    let s = study(
        "engine_two_mounts.toml",
        ModelForcing::Scale(1.0),
        &["force[0].amplitude_n=80,120", "force_scale=1,1.5"],
    )
    .unwrap();
    let run = |n| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
        serde_json::to_string(&pool.install(|| s.run_until(&|_| {}, &|| false))).unwrap()
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn bad_entries_name_the_field_and_the_file() {
    let e = study("powertrain_bounce_pitch.toml", ModelForcing::Scale(1.0), &["body.engin.mass_kg=1,2"]).unwrap_err();
    assert!(
        e.contains("body.engin.mass_kg") && e.contains("powertrain_bounce_pitch.toml") && e.contains("engine"),
        "{e}"
    );
    let e = study("powertrain_bounce_pitch.toml", ModelForcing::Scale(1.0), &["mount.front.order=2,3"]).unwrap_err();
    assert!(e.contains("integer"), "{e}");
    let e = study("powertrain_bounce_pitch.toml", ModelForcing::Scale(1.0), &["x_max_pp_mm=0.4,0.5"]).unwrap_err();
    assert!(e.contains("--x-max"), "{e}");
    let e = study("powertrain_bounce_pitch.toml", ModelForcing::Scale(1.0), &["body.engine.mass_kg=-1,2"]).unwrap_err();
    assert!(e.contains("mass_kg"), "{e}");
}

#[test]
fn the_cli_exits_2_naming_a_bad_path_and_writes_the_study() {
    let file = model("powertrain_bounce_pitch.toml");
    let out = Command::new(env!("CARGO_BIN_EXE_mountfrf"))
        .args(["study", "--quiet", "--model"])
        .arg(&file)
        .args(["--force-scale", "1", "--vary", "spring[0].k_n_per_mm=1,2"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--vary") && err.contains("spring[0].k_n_per_mm") && err.contains("k_n_per_m"), "{err}");
    let dir = std::env::temp_dir().join(format!("study_model_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let json = dir.join("study.json");

    let out = Command::new(env!("CARGO_BIN_EXE_mountfrf"))
        .args(["study", "--quiet", "--model"])
        .arg(&file)
        .args(["--force-scale", "1", "--vary", "body.engine.mass_kg=160:200:3", "--figures"])
        .arg(&dir)
        .arg("--json")
        .arg(&json)
        .arg("--save")
        .arg(dir.join("study.rrd"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for f in ["study.svg", "study.png", "study.rrd"] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    std::fs::remove_dir_all(&dir).ok();
    let cases = doc["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 3);
    for c in cases {
        assert!(c["force_n"].as_f64().is_some() && c["x_max_pp_mm"].as_f64().is_some());
        assert!(
            !c["maxima"].as_array().unwrap().is_empty() && c["turning_points"].is_array() && c["agreement"].is_object()
        );
    }
    assert_eq!(doc["inputs"]["model"].as_str(), Some(file.display().to_string().as_str()));
}

#[test]
fn a_scenario_study_of_a_model_file_runs_its_cases() {
    let dir = std::env::temp_dir().join(format!("mountfrf-scenario-model-study-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let scenario =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/scenarios/beyond/study_powertrain_mass.toml");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_mountfrf"))
        .arg("run")
        .arg(&scenario)
        .args(["--quiet", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("study_powertrain_mass.json")).unwrap()).unwrap();
    let cases = j["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 3);
    let first_peak: Vec<f64> = cases
        .iter()
        .map(|c| {
            assert_eq!(c["check"], "frozen_mounts");
            assert_eq!(c["agreement"]["within_tolerance"], true);
            c["maxima"][0]["freq_hz"].as_f64().unwrap()
        })
        .collect();
    // A heavier engine: a lower first (bounce) mode.
    assert!(first_peak.windows(2).all(|w| w[1] < w[0]), "{first_peak:?}");
    assert!(dir.join("study_powertrain_mass_study.rrd").exists() && dir.join("study_powertrain_mass.png").exists());
    let _ = std::fs::remove_dir_all(dir);
}
