//! Model files: systems A and B as files give today's numbers, the new shipped models solve and
//! pass their checks (twice system A's force on the 240 kg engine with two mounts gives system
//! A's X; every mount frozen at its X_i reproduces X_i), Jacobians of several-mount systems
//! against finite differences, bad files named by file and field, and `sweep --model` end to end.

mod common;

use mountfrf::analysis::{force_for_x_max, frozen_mount_check};
use mountfrf::app::model_file::load_model;
use mountfrf::model::file::{Model, ModelFile};
use mountfrf::model::system::{ForceOn, System, SystemKind, VariableKind};
use mountfrf::model::table::MountKind;
use mountfrf::solve::continuation::{local_maxima, sweep, NoObserver};
use mountfrf::solve::hbm::HbmProblem;
use nalgebra::DVector;
use std::path::{Path, PathBuf};
use std::process::Command;

fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data/models")
}

fn model(name: &str) -> Model {
    load_model(&models().join(name), None).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn same_coefficients(a: &System, b: &System) {
    assert_eq!(a.dim(), b.dim());
    assert_eq!(a.coeffs.len(), b.coeffs.len());
    for (k, (ak, bk)) in a.coeffs.iter().zip(&b.coeffs).enumerate() {
        for (ij, (p, q)) in ak.iter().zip(bk).enumerate() {
            assert_eq!(p.coeffs, q.coeffs, "A_{k}[{ij}]");
        }
    }
    assert_eq!(a.amplitude, b.amplitude);
    assert_eq!(a.forcing, b.forcing);
}

#[test]
fn systems_a_and_b_as_files_give_todays_numbers() {
    let settings = common::settings();
    let cases = [
        ("system_a.toml", common::system(SystemKind::A, MountKind::InertiaTrack, 3, ForceOn::Engine), 1.0),
        ("system_b.toml", common::system(SystemKind::B, MountKind::InertiaTrack, 3, ForceOn::Engine), 1.5),
    ];
    for (file, reference, x_mm) in cases {
        let from_file = model(file).system;
        same_coefficients(&from_file, &reference);
        let a = force_for_x_max(&reference, x_mm * 1e-3, &settings).unwrap();
        let b = force_for_x_max(&from_file, x_mm * 1e-3, &settings).unwrap();
        assert!((a.force - b.force).abs() <= 1e-12 * a.force, "{file}: F {} vs {}", a.force, b.force);
        assert!((a.x_max_pp_m - b.x_max_pp_m).abs() <= 1e-12 * a.x_max_pp_m, "{file}: X_max");
        assert!((a.x_max_freq_hz - b.x_max_freq_hz).abs() <= 1e-12 * a.x_max_freq_hz, "{file}: f at X_max");
        assert_eq!(a.sweep.points.len(), b.sweep.points.len(), "{file}");
        for (p, q) in a.sweep.points.iter().zip(&b.sweep.points) {
            assert!((p.x_pp_m - q.x_pp_m).abs() <= 1e-12 * p.x_pp_m.max(1e-9), "{file} at {} Hz", p.freq_hz());
        }
    }
}

#[test]
fn twice_system_a_force_on_two_mounts_gives_system_a() {
    let settings = common::settings();
    let a = common::system(SystemKind::A, MountKind::InertiaTrack, 3, ForceOn::Engine);
    let two = model("engine_two_mounts.toml").system;
    assert!(two.is_multi_mount());
    let ra = force_for_x_max(&a, 1e-3, &settings).unwrap();
    let pa = HbmProblem::new(&a, ra.force);
    let p2 = HbmProblem::new(&two, 2.0 * ra.force);
    let s2 = sweep(&p2, &settings, &mut NoObserver).unwrap();
    let (_, x2) = mountfrf::analysis::sweep_x_max(&p2, &s2, &settings);
    assert!((x2 - ra.x_max_pp_m).abs() < 1e-9 * ra.x_max_pp_m, "X_max {x2} vs {}", ra.x_max_pp_m);
    let peaks = |p: &HbmProblem, s| -> Vec<(f64, f64)> {
        local_maxima(p, s, &p.system.amplitude, &settings).iter().map(|m| (m.freq_hz, m.x_pp_m)).collect()
    };
    let (ma, m2) = (peaks(&pa, &ra.sweep), peaks(&p2, &s2));
    assert_eq!(ma.len(), m2.len(), "{ma:?} vs {m2:?}");
    for ((fa, xa), (f2, x2)) in ma.iter().zip(&m2) {
        assert!((fa - f2).abs() < 1e-6 * fa && (xa - x2).abs() < 1e-8 * xa, "peak {fa} {xa} vs {f2} {x2}");
    }
    // The other mount carries the same amplitude everywhere.
    for p in &s2.points {
        let xs = p2.mount_amplitudes_pp(&p.xi);
        assert!((xs[0] - xs[1]).abs() <= 1e-9 * xs[0], "{xs:?}");
    }
}

#[test]
fn new_models_pass_the_frozen_mount_check() {
    let settings = common::settings();
    for file in
        ["quarter_car_tyre.toml", "engine_two_mounts.toml", "powertrain_bounce_pitch.toml", "powertrain_3d.toml"]
    {
        let m = model(file);
        let r = force_for_x_max(&m.system, 1e-3, &settings).unwrap_or_else(|e| panic!("{file}: {e}"));
        assert!((r.x_max_pp_m - 1e-3).abs() < 1e-9, "{file}");
        let p = HbmProblem::new(&m.system, r.force);
        let check = frozen_mount_check(&p, &r.sweep);
        assert!(check.points_compared == r.sweep.points.len(), "{file}");
        assert!(check.max_relative_mismatch < 1e-9, "{file}: {check:?}");
    }
}

#[test]
fn several_mount_jacobians_match_finite_differences() {
    for file in
        ["quarter_car_tyre.toml", "engine_two_mounts.toml", "powertrain_bounce_pitch.toml", "powertrain_3d.toml"]
    {
        let sys = model(file).system;
        let p = HbmProblem::new(&sys, 150.0);
        let m = p.dim();
        let xi = DVector::from_fn(m, |i, _| {
            let scale = match sys.variables[i / 3].kind {
                VariableKind::Force => 300.0,
                VariableKind::Rotation => 2e-3,
                VariableKind::Displacement => 6e-4,
            };
            scale * (0.3 + ((i * 7919) % 13) as f64 / 13.0) * if i % 2 == 0 { 1.0 } else { -1.0 }
        });
        let w = 2.0 * std::f64::consts::PI * 9.0;
        let lin = p.linearise(&xi, w);
        for j in 0..m {
            let h = 1e-6 * xi[j].abs().max(1e-9);
            let (mut xp, mut xm) = (xi.clone(), xi.clone());
            xp[j] += h;
            xm[j] -= h;
            let fd = (p.residual(&xp, w) - p.residual(&xm, w)) / (2.0 * h);
            let err = (&fd - lin.d_xi.column(j)).norm();
            assert!(err <= 1e-6 * fd.norm().max(1e-3), "{file}: column {j}: {err} vs {}", fd.norm());
        }
        let hw = 1e-5 * w;
        let fd = (p.residual(&xi, w + hw) - p.residual(&xi, w - hw)) / (2.0 * hw);
        assert!((&fd - &lin.d_w).norm() <= 1e-7 * fd.norm(), "{file}: d/dw");
    }
}

const BASE: &str = r#"
name = "t"
[[body]]
name = "engine"
mass_kg = 120.0
inertia_kg_m2 = 5.0
[[body]]
name = "chassis"
mass_kg = 270.0
[[spring]]
between = ["chassis", "ground"]
k_n_per_m = 20e3
[[mount]]
name = "front"
between = [{ body = "engine", x_m = 0.3 }, "chassis"]
table = "it.toml"
[[mount]]
name = "rear"
between = [{ body = "engine", x_m = -0.3 }, "chassis"]
k_n_per_m = 1e5
c_n_s_per_m = 100.0
[[force]]
on = "engine"
amplitude_n = 10.0
"#;

fn build(text: &str) -> Result<Model, String> {
    let resolve = |p: &str| -> Result<(String, String), String> {
        if p == "it.toml" {
            Ok((include_str!("../data/inertia_track.toml").to_string(), p.to_string()))
        } else {
            Err("No such file or directory".into())
        }
    };
    let file = ModelFile::from_toml_str(text, "my.toml").map_err(|e| e.to_string())?;
    file.build("my.toml", None, &resolve).map_err(|e| e.to_string())
}

#[test]
fn bad_model_files_name_file_and_field() {
    assert!(build(BASE).is_ok(), "{:?}", build(BASE).err());
    let cases = [
        (
            BASE.replace(r#"between = ["chassis", "ground"]"#, r#"between = ["chasis", "ground"]"#),
            "spring[0].between[0]",
            "unknown body `chasis`",
        ),
        (BASE.replace("mass_kg = 270.0", "mass_kg = 0.0"), "body[1].mass_kg", "positive"),
        (BASE.replace("mass_kg = 120.0", "mass_kg = -1.0"), "body[0].mass_kg", "positive"),
        (
            BASE.replace(r#"x_m = -0.3 }, "chassis"]"#, r#"x_m = -0.3 }, { body = "engine", x_m = 0.1 }]"#),
            "mount[1].between",
            "itself",
        ),
        (BASE.replace(r#"table = "it.toml""#, r#"table = "missing.toml""#), "mount[0].table", "missing.toml"),
        (BASE.replace("k_n_per_m = 20e3", "k_n_per_m = 0.0"), "body", "no path to ground"),
        (
            BASE.replace("colour", "x").replace("mass_kg = 270.0", "mass_kg = 270.0\ncolour = 1"),
            "colour",
            "unknown field",
        ),
    ];
    for (text, field, what) in cases {
        let err = build(&text).err().unwrap_or_else(|| panic!("no error for {field}"));
        assert!(err.contains("my.toml") && err.contains(field) && err.contains(what), "{err}");
    }
    // A pitch nothing holds: one mount at the centre of gravity only.
    let text = BASE.replace("x_m = -0.3", "x_m = 0.0").replace("x_m = 0.3", "x_m = 0.0");
    let err = build(&text).err().unwrap();
    assert!(err.contains("engine.pitch") && err.contains("no path to ground"), "{err}");
}

#[test]
fn sweep_model_cli_writes_every_mount_and_coordinate() {
    let json = std::env::temp_dir().join(format!("mountfrf_model_{}.json", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_mountfrf"))
        .args(["sweep", "--model"])
        .arg(models().join("powertrain_bounce_pitch.toml"))
        .args(["--x-max", "0.5", "--target-mount", "rear", "--json"])
        .arg(&json)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("isolated branches were not searched"), "{stdout}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    std::fs::remove_file(&json).ok();
    let scale = v["force_scale"].as_f64().unwrap();
    assert!((v["force_n"].as_f64().unwrap() - 100.0 * scale).abs() < 1e-9 * scale);
    assert!((v["x_max_pp_mm"].as_f64().unwrap() - 0.5).abs() < 1e-8);
    let point = &v["branches"][0]["points"][10];
    let rear = point["mounts_pp_mm"]["rear"].as_f64().unwrap();
    assert!((point["x_pp_mm"].as_f64().unwrap() - rear).abs() < 1e-12, "{point}");
    assert!(point["mounts_pp_mm"]["front"].as_f64().is_some());
    for c in ["engine", "engine.pitch", "chassis"] {
        assert!(point["coordinates_pp"][c].as_f64().is_some(), "{c}: {point}");
    }
    let frozen = &v["agreement"]["frozen_mounts"];
    assert!(frozen["max_relative_mismatch"].as_f64().unwrap() < 1e-9, "{frozen}");
    // --force-scale multiplies the file's forces.
    let out = Command::new(env!("CARGO_BIN_EXE_mountfrf"))
        .args(["sweep", "--model"])
        .arg(models().join("engine_two_mounts.toml"))
        .args(["--force-scale", "0.5"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && stdout.contains("F = 50.0000 N"), "{stdout}");
}

#[test]
fn a_bad_model_file_is_bad_input_naming_file_and_field() {
    let dir = std::env::temp_dir().join(format!("mountfrf_bad_model_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.toml");
    std::fs::write(&path, BASE.replace(r#"table = "it.toml""#, r#"table = "nowhere.toml""#)).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_mountfrf"))
        .args(["sweep", "--model"])
        .arg(&path)
        .args(["--x-max", "1"])
        .output()
        .unwrap();
    std::fs::remove_dir_all(&dir).ok();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("bad.toml") && stderr.contains("mount[0].table") && stderr.contains("nowhere.toml"),
        "{stderr}"
    );
}

#[test]
fn the_model_scenarios_run_and_check_every_curve() {
    let out_dir = std::env::temp_dir().join(format!("mountfrf_model_scenarios_{}", std::process::id()));
    let scenarios = models().join("scenarios");
    let files = ["quarter_car_tyre.toml", "engine_two_mounts.toml", "powertrain_bounce_pitch.toml"];
    let out = Command::new(env!("CARGO_BIN_EXE_mountfrf"))
        .arg("run")
        .args(files.iter().map(|f| scenarios.join(f)))
        .arg("--out")
        .arg(&out_dir)
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for f in files {
        let id = f.trim_end_matches(".toml");
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out_dir.join(format!("{id}.json"))).unwrap()).unwrap();
        let checks = v["agreement"].as_array().unwrap();
        assert!(!checks.is_empty(), "{id}");
        for c in checks {
            assert!(c["within_tolerance"].as_bool().unwrap(), "{id}: {c}");
            assert!(c["max_relative_x_difference"].as_f64().unwrap() < 1e-9, "{id}: {c}");
        }
        let md = std::fs::read_to_string(out_dir.join(format!("{id}.md"))).unwrap();
        // One mount: the level set; two: the two-mount level set, sound for the engine on two
        // mounts; the powertrain's rear mount has several consistent amplitudes somewhere.
        assert_eq!(md.contains("not searched (several mounts)"), id == "powertrain_bounce_pitch", "{id}");
        if id == "engine_two_mounts" {
            assert!(md.contains("searched on the two-mount level set") && md.contains("max 4.0153 mm"), "{md}");
        }
    }
    std::fs::remove_dir_all(&out_dir).ok();
}

#[test]
fn a_scenario_response_the_model_lacks_is_bad_input() {
    let dir = std::env::temp_dir().join(format!("mountfrf_bad_response_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(models().join("scenarios/engine_two_mounts.toml"))
        .unwrap()
        .replace("../engine_two_mounts.toml", &models().join("engine_two_mounts.toml").display().to_string())
        .replace(r#"response = "left""#, r#"response = "xe""#);
    let path = dir.join("s.toml");
    std::fs::write(&path, text).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_mountfrf"))
        .arg("run")
        .arg(&path)
        .arg("--out")
        .arg(dir.join("out"))
        .arg("--quiet")
        .output()
        .unwrap();
    std::fs::remove_dir_all(&dir).ok();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("s.toml") && stderr.contains("response") && stderr.contains("left, right"), "{stderr}");
}

/// System A or B as a model file for one of the paper's cases: the shipped file with its table,
/// order and force placement changed.
fn paper_case_as_file(name: &str) -> System {
    let words: Vec<&str> = name.split_whitespace().collect();
    let (file, table, order) = (
        if words[0] == "A" { "system_a.toml" } else { "system_b.toml" },
        if words[1] == "it" { "../inertia_track.toml" } else { "../free_decoupler.toml" },
        words[2].trim_start_matches('n'),
    );
    let mut text = std::fs::read_to_string(models().join(file))
        .unwrap()
        .replace(r#"table = "../inertia_track.toml""#, &format!(r#"table = "{table}""#))
        .replace("order = 3", &format!("order = {order}"));
    if words.get(3) == Some(&"chassis") {
        text = text.replace("[[force]]\non = \"engine\"", "[[force]]\non = \"chassis\"");
    }
    let folder = models();
    let resolve = |p: &str| -> Result<(String, String), String> {
        std::fs::read_to_string(folder.join(p)).map(|t| (t, p.to_string())).map_err(|e| e.to_string())
    };
    ModelFile::from_toml_str(&text, file).unwrap().build(file, None, &resolve).unwrap().system
}

#[test]
fn every_paper_case_as_a_model_file_gives_the_same_numbers() {
    let settings = common::settings();
    for (name, reference, levels) in common::paper_cases() {
        let from_file = paper_case_as_file(&name);
        same_coefficients(&from_file, &reference);
        for x_mm in [levels[0], *levels.last().unwrap()] {
            let a = force_for_x_max(&reference, x_mm * 1e-3, &settings).unwrap();
            let b = force_for_x_max(&from_file, x_mm * 1e-3, &settings).unwrap();
            assert!((a.force - b.force).abs() <= 1e-12 * a.force, "{name} {x_mm}: F {} vs {}", a.force, b.force);
            assert!((a.x_max_pp_m - b.x_max_pp_m).abs() <= 1e-12 * a.x_max_pp_m, "{name} {x_mm}: X_max");
        }
    }
}

/// Isolated branches of a model with two mounts, on the two-mount level set (the other mount's
/// X solved at every node): the 240 kg engine on two mounts at twice system A's force has
/// system A's isolated branch (an open one, up to where k_u turns non-physical), vertex for
/// vertex; the bounce-pitch powertrain, where the rear mount has several consistent amplitudes
/// at some nodes, says that the search would not be sound there.
#[test]
fn two_mount_models_are_searched_for_isolated_branches() {
    let dir = std::env::temp_dir().join(format!("mountfrf_two_mount_iso_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let sweep = |args: &[&str], name: &str| -> (String, serde_json::Value) {
        let json = dir.join(name);
        let out = Command::new(env!("CARGO_BIN_EXE_mountfrf")).args(args).arg("--json").arg(&json).output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout).to_string();
        assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
        (stdout, serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap())
    };
    let (_, a) = sweep(&["sweep", "--system", "a", "--force", "165.4383"], "a.json");
    let two = models().join("engine_two_mounts.toml");
    let (stdout, m) = sweep(&["sweep", "--model", two.to_str().unwrap(), "--force", "330.8766"], "two.json");
    assert!(stdout.contains("searched on the two-mount level set"), "{stdout}");
    let isolated = |v: &serde_json::Value| -> Vec<serde_json::Value> {
        v["branches"].as_array().unwrap().iter().filter(|b| b["connected"] == false).cloned().collect()
    };
    let (ia, im) = (isolated(&a), isolated(&m));
    assert_eq!(ia.len(), 1, "system A has one isolated branch at this force");
    assert_eq!(ia.len(), im.len());
    for (x, y) in ia.iter().zip(&im) {
        assert_eq!(x["kind"], y["kind"]);
        for key in ["max_x_pp_mm", "max_freq_hz"] {
            let (u, v) = (x[key].as_f64().unwrap(), y[key].as_f64().unwrap());
            assert!((u - v).abs() <= 1e-9 * u.abs(), "{key}: {u} vs {v}");
        }
        let (pa, pm) = (x["points"].as_array().unwrap(), y["points"].as_array().unwrap());
        assert_eq!(pa.len(), pm.len());
        for (p, q) in pa.iter().zip(pm) {
            for key in ["freq_hz", "x_pp_mm"] {
                let (u, v) = (p[key].as_f64().unwrap(), q[key].as_f64().unwrap());
                assert!((u - v).abs() <= 1e-7 * u.abs(), "vertex {key}: {u} vs {v}");
            }
        }
    }
    let pt = models().join("powertrain_bounce_pitch.toml");
    let (stdout, _) = sweep(&["sweep", "--model", pt.to_str().unwrap(), "--x-max", "1"], "pt.json");
    assert!(
        stdout.contains("not searched") && stdout.contains("several amplitudes") && stdout.contains("`rear`"),
        "{stdout}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Two Kelvin-Voigt mounts under a pitching engine: the base of the mistakes below.
const TWO_MOUNTS: &str = r#"name = "two mounts"
[[body]]
name = "engine"
mass_kg = 120.0
inertia_kg_m2 = 5.0
[[mount]]
name = "front"
between = [{ body = "engine", x_m = 0.3 }, "ground"]
k_n_per_m = 1e5
c_n_s_per_m = 100.0
[[mount]]
name = "rear"
between = [{ body = "engine", x_m = -0.3 }, "ground"]
k_n_per_m = 1e5
c_n_s_per_m = 100.0
[[force]]
on = "engine"
amplitude_n = 10.0
"#;

#[test]
fn what_a_new_user_gets_wrong_in_a_model_file_is_bad_input_naming_the_field() {
    let dir = std::env::temp_dir().join(format!("mountfrf_new_user_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let base = dir.join("base.toml");
    std::fs::write(&base, TWO_MOUNTS).unwrap();
    assert!(load_model(&base, None).is_ok(), "{:?}", load_model(&base, None).err());
    let r = |from: &str, to: &str| {
        assert!(TWO_MOUNTS.contains(from), "{from}");
        TWO_MOUNTS.replacen(from, to, 1)
    };
    let cases = [
        (r("name = \"rear\"", "name = \"front\""), "mount[1].name", "unique"),
        (r("name = \"rear\"", "name = \"re\\nar\""), "mount[1].name", "control character '\\n'"),
        (r("name = \"engine\"", "name = \"eng\\tine\""), "body[0].name", "control character '\\t'"),
        (r("name = \"two mounts\"", "name = \"two\\u0007mounts\""), "field `name`", "control character '\\u{7}'"),
        (TWO_MOUNTS.to_string() + "[[body]]\nname = \"engine\"\nmass_kg = 10.0\n", "body[1].name", "unique"),
        (r("x_m = -0.3 }, \"ground\"]", "x_m = -0.3 }, \"ground\", \"nosuch\"]"), "mount[1].between", "3 endpoints"),
        (
            TWO_MOUNTS.to_string() + "[[spring]]\nbetween = [\"engine\", \"ground\", \"engine\"]\nk_n_per_m = 1e3\n",
            "spring[0].between",
            "3 endpoints",
        ),
        (
            r("between = [{ body = \"engine\", x_m = 0.3 }, \"ground\"]", "between = [\"engine\"]"),
            "mount[0].between",
            "1 endpoints",
        ),
        (r("amplitude_n = 10.0", "amplitude_n = 10.0\nphase_deg = nan"), "force[0].phase_deg", "finite phase"),
        (
            TWO_MOUNTS.to_string() + "[[force]]\non = \"engine\"\namplitude_n = 10.0\nphase_deg = 180.0\n",
            "force",
            "the forces cancel",
        ),
    ];
    for (i, (text, field, what)) in cases.iter().enumerate() {
        let path = dir.join(format!("mistake_{i}.toml"));
        std::fs::write(&path, text).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_mountfrf"))
            .args(["sweep", "--model"])
            .arg(&path)
            .args(["--force", "10"])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{field}: {stderr}");
        let named = format!("mistake_{i}.toml");
        assert!(
            stderr.contains(&named) && stderr.contains(field) && stderr.contains(what),
            "{field}, {what}: {stderr}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}
