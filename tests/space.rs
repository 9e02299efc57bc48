//! Powertrains in space (SPEC section 8) and the modes' solver: a planar powertrain written as a
//! 3-D file gives the planar file's mount amplitudes; a 3-D model of constant Kelvin-Voigt axes
//! gives its exact linear response and the forces `K d` each axis passes; the decoupling table
//! sums to 1 and finds a decoupled mode whole; the damped modes agree with the roots of the
//! characteristic polynomial (small systems) and with the undamped pair `(K, M)` (no damping),
//! and a chain of 32 masses has its modes in polynomial time; bad 3-D files are named by field.

mod common;

use mountfrf::analysis::decoupling::decoupling_table;
use mountfrf::analysis::report::{analyse, Forcing};
use mountfrf::app::model_file::{load_model, model_from_text};
use mountfrf::model::system::{ForceOn, SystemKind};
use mountfrf::model::table::MountKind;
use mountfrf::solve::linear::{characteristic_polynomial, modes, Frozen};
use mountfrf::solve::modes::undamped_modes;
use std::path::{Path, PathBuf};
use std::process::Command;

fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data/models")
}

/// A planar engine in bounce and pitch on a hydraulic front mount and a Kelvin-Voigt rear one.
const PLANAR: &str = r#"
name = "planar"
[[body]]
name = "engine"
mass_kg = 180.0
inertia_kg_m2 = 9.0
[[mount]]
name = "front"
between = [{ body = "engine", x_m = 0.30 }, "ground"]
table = "../inertia_track.toml"
[[mount]]
name = "rear"
between = [{ body = "engine", x_m = -0.45 }, "ground"]
k_n_per_m = 3.0e5
c_n_s_per_m = 400.0
[[force]]
on = { body = "engine", x_m = 0.10 }
amplitude_n = 100.0
"#;

/// Its 3-D twin: the same mounts along z on the x axis, and four springs along x and y that
/// hold x, y, roll and yaw without touching bounce or pitch (pitch = -ry).
const TWIN: &str = r#"
name = "twin"
[[body]]
name = "engine"
mass_kg = 180.0
cg_m = [0.0, 0.0, 0.0]
inertia_kg_m2 = [[5.0, 0.0, 0.0], [0.0, 9.0, 0.0], [0.0, 0.0, 7.0]]
[[mount]]
name = "front"
between = [{ body = "engine", at_m = [0.30, 0.0, 0.0] }, "ground"]
w = { table = "../inertia_track.toml" }
[[mount]]
name = "rear"
between = [{ body = "engine", at_m = [-0.45, 0.0, 0.0] }, "ground"]
w = { k_n_per_m = 3.0e5, c_n_s_per_m = 400.0 }
[[mount]]
name = "left"
between = [{ body = "engine", at_m = [0.0, 0.5, 0.0] }, "ground"]
u = { k_n_per_m = 1.0e5, c_n_s_per_m = 50.0 }
[[mount]]
name = "right"
between = [{ body = "engine", at_m = [0.0, -0.5, 0.0] }, "ground"]
u = { k_n_per_m = 1.0e5, c_n_s_per_m = 50.0 }
[[mount]]
name = "top"
between = [{ body = "engine", at_m = [0.0, 0.0, 0.5] }, "ground"]
v = { k_n_per_m = 1.5e5, c_n_s_per_m = 50.0 }
[[mount]]
name = "bottom"
between = [{ body = "engine", at_m = [0.0, 0.0, -0.5] }, "ground"]
v = { k_n_per_m = 1.5e5, c_n_s_per_m = 50.0 }
[[force]]
on = { body = "engine", at_m = [0.10, 0.0, 0.0] }
direction = [0, 0, 2]
amplitude_n = 100.0
"#;

fn in_models(text: &str, name: &str) -> mountfrf::model::file::Model {
    model_from_text(text, &models().join(name), None).unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[test]
fn a_planar_powertrain_as_a_3d_file_gives_the_planar_mount_amplitudes() {
    let planar = in_models(PLANAR, "planar.toml");
    let twin = in_models(TWIN, "twin.toml");
    // One amplitude-sensitive axis: the twin is a one-mount system like the planar file... but
    // the planar file's Kelvin-Voigt rear mount is a mount of its own, the twin's a linear axis.
    assert_eq!(twin.system.mounts.len(), 1);
    assert_eq!(twin.system.mounts[0].name, "front.w");
    assert_eq!(twin.system.linear_axes.len(), 5);
    // Frozen at one amplitude, every frequency: the same mount receptances.
    let fp = Frozen::new(&planar.system, 1e-3);
    let ft = Frozen::new(&twin.system, 1e-3);
    let rear_twin = &twin.system.linear_axes[0].selector;
    for f_hz in [0.7, 3.0, 8.5, 12.0, 17.3, 31.0, 49.0] {
        let w = 2.0 * std::f64::consts::PI * f_hz;
        for (a, b) in [
            (&planar.system.mounts[0].selector, &twin.system.mounts[0].selector),
            (&planar.system.mounts[1].selector, rear_twin),
        ] {
            let hp = fp.receptance(a, w).unwrap();
            let ht = ft.receptance(b, w).unwrap();
            assert!((hp - ht).norm() <= 1e-12 * hp.norm(), "{f_hz} Hz: {hp} vs {ht}");
        }
        // pitch = -ry
        let pitch = fp.receptance(&planar.system.response("engine.pitch").unwrap().selector, w).unwrap();
        let ry = ft.receptance(&twin.system.response("engine.ry").unwrap().selector, w).unwrap();
        assert!((pitch + ry).norm() <= 1e-12 * pitch.norm(), "{f_hz} Hz: pitch {pitch} vs ry {ry}");
    }
    // The nonlinear response: X_max, the maxima and every point's amplitudes agree.
    let settings = common::settings();
    let p = analyse(&planar.system, Forcing::ForceN(150.0), &settings, None, serde_json::Value::Null).unwrap();
    let t = analyse(&twin.system, Forcing::ForceN(150.0), &settings, None, serde_json::Value::Null).unwrap();
    let rel = |a: f64, b: f64| (a - b).abs() / a.abs().max(b.abs());
    assert!(
        rel(p.report.x_max_pp_mm, t.report.x_max_pp_mm) < 1e-9,
        "{} vs {}",
        p.report.x_max_pp_mm,
        t.report.x_max_pp_mm
    );
    assert_eq!(p.report.maxima.len(), t.report.maxima.len());
    for (a, b) in p.report.maxima.iter().zip(&t.report.maxima) {
        assert!(rel(a.freq_hz, b.freq_hz) < 1e-9 && rel(a.x_pp_mm, b.x_pp_mm) < 1e-9, "{a:?} vs {b:?}");
    }
    // Point by point, at the twin's frequencies, the planar sweep's mount amplitudes
    // interpolate to the twin's: compare on the twin's own points by a linear solve of the
    // planar system frozen at the twin's X (the rear mount is linear in both).
    for pt in t.sweep.points.iter().step_by(7) {
        let x = pt.x_pp_m;
        let hp = Frozen::new(&planar.system, x).receptance(&planar.system.mounts[0].selector, pt.w).unwrap();
        let planar_x = 2.0 * 150.0 * hp.norm();
        assert!(rel(planar_x, x) < 1e-9, "{} Hz: planar {planar_x} vs twin {x}", pt.freq_hz());
    }
    let twin_json = &t.report.branches[0].points[10];
    assert!(twin_json["mounts_pp_mm"]["rear.w"].as_f64().is_some(), "{twin_json:?}");
    assert!(twin_json["transmitted_force_n"]["front.w"].as_f64().is_some(), "{twin_json:?}");
    assert!(twin_json["coordinates_pp"]["engine.ry"].as_f64().is_some(), "{twin_json:?}");
}

/// Every axis a constant Kelvin-Voigt pair: the model is linear.
const LINEAR: &str = r#"
name = "linear"
[[body]]
name = "block"
mass_kg = 40.0
cg_m = [0.1, 0.0, 0.2]
inertia_kg_m2 = [[1.2, 0.1, 0.0], [0.1, 1.6, -0.05], [0.0, -0.05, 1.1]]
[[mount]]
name = "a"
between = [{ body = "block", at_m = [0.3, 0.2, 0.0] }, "ground"]
axes = [[0.8, 0.6, 0.0], [-0.6, 0.8, 0.0], [0, 0, 1]]
u = { k_n_per_m = 6e4, c_n_s_per_m = 60.0 }
v = { k_n_per_m = 5e4, c_n_s_per_m = 40.0 }
w = { k_n_per_m = 9e4, c_n_s_per_m = 80.0 }
[[mount]]
name = "b"
between = [{ body = "block", at_m = [-0.2, 0.25, 0.05] }, "ground"]
u = { k_n_per_m = 4e4, c_n_s_per_m = 30.0 }
v = { k_n_per_m = 4e4, c_n_s_per_m = 30.0 }
w = { k_n_per_m = 7e4, c_n_s_per_m = 60.0 }
[[mount]]
name = "c"
between = [{ body = "block", at_m = [0.0, -0.3, 0.1] }, "ground"]
u = { k_n_per_m = 5e4, c_n_s_per_m = 30.0 }
v = { k_n_per_m = 3e4, c_n_s_per_m = 30.0 }
w = { k_n_per_m = 8e4, c_n_s_per_m = 60.0 }
[[force]]
on = { body = "block", at_m = [0.2, 0.1, 0.3] }
direction = [0.2, -0.3, 1.0]
amplitude_n = 10.0
[[moment]]
on = "block"
axis = [0, 1, 0]
amplitude_n_m = 3.0
phase_deg = 60.0
"#;

#[test]
fn a_linear_3d_model_gives_its_exact_linear_response_and_each_axis_force() {
    let model = in_models(LINEAR, "linear.toml");
    let system = &model.system;
    // No amplitude-sensitive axis: the first axis carries the force variable, the rest are linear.
    assert_eq!(system.mounts.len(), 1);
    assert_eq!(system.linear_axes.len(), 8);
    let case = analyse(system, Forcing::ForceN(10.0), &common::settings(), None, serde_json::Value::Null).unwrap();
    assert!(case.report.stop.is_completed());
    let frozen = Frozen::new(system, 0.0);
    let mut checked = 0;
    for (pt, json) in case.sweep.points.iter().zip(&case.report.branches[0].points).step_by(5) {
        let z = frozen.unit_response(pt.w).unwrap();
        for axis in &system.linear_axes {
            let d: nalgebra::Complex<f64> = axis.selector.iter().zip(z.iter()).map(|(b, z)| z * *b * 10.0).sum();
            let x = json["mounts_pp_mm"][&axis.name].as_f64().unwrap() * 1e-3;
            assert!((x - 2.0 * d.norm()).abs() <= 1e-9 * x, "{}: {x} vs {}", axis.name, 2.0 * d.norm());
            let k = nalgebra::Complex::new(axis.k_n_per_m, pt.w * axis.c_n_s_per_m);
            let f = json["transmitted_force_n"][&axis.name].as_f64().unwrap();
            assert!((f - (k * d).norm()).abs() <= 1e-9 * f, "{}: {f} vs {}", axis.name, (k * d).norm());
            checked += 1;
        }
        // The force-variable axis: its force is K d too.
        let m = &system.mounts[0];
        let d: nalgebra::Complex<f64> = m.selector.iter().zip(z.iter()).map(|(b, z)| z * *b * 10.0).sum();
        let f = json["transmitted_force_n"][&m.name].as_f64().unwrap();
        let k = nalgebra::Complex::new(6e4, pt.w * 60.0);
        assert!((f - (k * d).norm()).abs() <= 1e-9 * f, "{}: {f} vs {}", m.name, (k * d).norm());
        for (name, c) in json["coordinates_pp"].as_object().unwrap() {
            let j = system.variables.iter().position(|v| &v.name == name).unwrap();
            let exact = 2.0 * 10.0 * z[j].norm() * 1e3;
            assert!((c.as_f64().unwrap() - exact).abs() <= 1e-9 * exact, "{name}");
            // the phase behind the force cos wt: arg of the exact complex response
            let phase = json["coordinates_phase_deg"][name].as_f64().unwrap();
            let d = (phase - z[j].arg().to_degrees() + 540.0).rem_euclid(360.0) - 180.0;
            assert!(d.abs() < 1e-6, "{name}: {phase} vs {}", z[j].arg().to_degrees());
        }
    }
    assert!(checked > 50);
    // The modes: undamped (K, M) beside the damped roots, and the energy table sums to 1.
    let table = decoupling_table(system).unwrap();
    assert_eq!(table.modes.len(), 6);
    for row in &table.energy {
        let sum: f64 = row.iter().sum();
        assert!((sum - 1.0).abs() < 1e-12, "{row:?}");
    }
    let damped = modes(system, 0.0);
    assert_eq!(damped.len(), 6);
    for (u, d) in table.modes.iter().zip(&damped) {
        // light damping: the undamped and damped natural frequencies are close
        assert!((u.freq_hz - d.natural_freq_hz).abs() < 0.02 * u.freq_hz, "{} vs {}", u.freq_hz, d.natural_freq_hz);
    }
}

#[test]
fn a_decoupled_mode_carries_all_its_energy_in_one_coordinate() {
    // The twin's bounce-pitch block is decoupled from x, y, roll and yaw: x (springs along x at
    // y = +-0.5 hold x and yaw, symmetric) is a pure mode.
    let twin = in_models(TWIN, "twin.toml");
    let table = decoupling_table(&twin.system).unwrap();
    let x = table.coordinates.iter().position(|c| c == "engine.x").unwrap();
    let pure = table.energy.iter().filter(|row| (row[x] - 1.0).abs() < 1e-12).count();
    assert_eq!(pure, 1, "{:?}", table.energy);
    // x mode: k = 2e5 on 180 kg
    let f = (2e5f64 / 180.0).sqrt() / (2.0 * std::f64::consts::PI);
    assert!(table.modes.iter().any(|m| (m.freq_hz - f).abs() < 1e-9 * f), "{f}");
}

#[test]
fn damped_modes_are_the_roots_of_the_characteristic_polynomial() {
    for (kind, mount) in [
        (SystemKind::A, MountKind::InertiaTrack),
        (SystemKind::B, MountKind::InertiaTrack),
        (SystemKind::A, MountKind::FreeDecoupler),
        (SystemKind::B, MountKind::FreeDecoupler),
    ] {
        let system = common::system(kind, mount, 3, ForceOn::Engine);
        for x in [0.3e-3, 1.0e-3, 2.5e-3] {
            let p = characteristic_polynomial(&system, x).rescaled(1.0, 1e-2);
            let d = p.degree();
            let mut c = nalgebra::DMatrix::<f64>::zeros(d, d);
            for i in 1..d {
                c[(i, i - 1)] = 1.0;
            }
            for i in 0..d {
                c[(i, d - 1)] = -p.coeffs[i] / p.coeffs[d];
            }
            let mut roots: Vec<f64> = c
                .complex_eigenvalues()
                .iter()
                .filter(|z| z.im > 1e-9)
                .map(|z| z.im * 100.0 / (2.0 * std::f64::consts::PI))
                .collect();
            roots.sort_by(f64::total_cmp);
            let found: Vec<f64> = modes(&system, x).iter().map(|m| m.freq_hz).collect();
            assert_eq!(roots.len(), found.len(), "{kind:?} {mount:?} {x}: {roots:?} vs {found:?}");
            for (a, b) in roots.iter().zip(&found) {
                assert!((a - b).abs() <= 1e-8 * a, "{kind:?} {mount:?} {x}: {a} vs {b}");
            }
        }
    }
}

/// A chain of `n` masses of 2 kg on `n` Kelvin-Voigt mounts, ground - m1 - m2 - ... - mn.
fn chain(n: usize, damping: f64) -> String {
    let mut s = String::from("name = \"chain\"\n");
    for i in 0..n {
        s += &format!("[[body]]\nname = \"m{i}\"\nmass_kg = 2.0\n");
    }
    for i in 0..n {
        let lower = if i == 0 { "\"ground\"".to_string() } else { format!("\"m{}\"", i - 1) };
        s += &format!(
            "[[mount]]\nname = \"k{i}\"\nbetween = [\"m{i}\", {lower}]\nk_n_per_m = [{}, 0.0, 50.0]\nc_n_s_per_m = {damping}\n",
            2e4 + 1e3 * i as f64
        );
    }
    s += &format!("[[force]]\non = \"m{}\"\namplitude_n = 1.0\n", n - 1);
    s
}

#[test]
fn modes_of_a_long_chain_come_in_polynomial_time_and_match_the_undamped_pair() {
    for n in [4, 16, 32] {
        let model = in_models(&chain(n, 0.0), "chain.toml");
        let started = std::time::Instant::now();
        let damped = modes(&model.system, 0.0);
        let elapsed = started.elapsed();
        let xs = vec![0.0; model.system.mounts.len()];
        let undamped = undamped_modes(&model.system, &xs).unwrap();
        assert_eq!(damped.len(), n, "N = {n}");
        for (d, u) in damped.iter().zip(&undamped) {
            assert!((d.freq_hz - u.freq_hz).abs() <= 1e-8 * u.freq_hz, "N = {n}: {} vs {}", d.freq_hz, u.freq_hz);
        }
        // not a timing test: a bound far above the cost, far below the factorial one
        assert!(elapsed.as_secs_f64() < 30.0, "N = {n}: {elapsed:?}");
    }
}

#[test]
fn the_shipped_3d_powertrain_builds_with_its_hydraulic_axis_as_the_one_mount() {
    let model = load_model(&models().join("powertrain_3d.toml"), None).unwrap();
    let s = &model.system;
    assert_eq!(s.mounts.len(), 1);
    assert_eq!(s.mounts[0].name, "engine.w");
    assert_eq!(s.variables.len(), 7);
    let table = decoupling_table(s).unwrap();
    assert_eq!(table.modes.len(), 6);
    for m in &table.modes {
        assert!(m.freq_hz > 2.0 && m.freq_hz < 40.0, "{m:?}");
    }
    let by_name = load_model(&models().join("powertrain_3d.toml"), Some("engine")).unwrap();
    assert_eq!(by_name.system.mounts[0].name, "engine.w");
    let err = load_model(&models().join("powertrain_3d.toml"), Some("transmission")).unwrap_err().to_string();
    assert!(err.contains("transmission.u") && err.contains("MOUNT.AXIS"), "{err}");
    // A constant axis named as the target gets its force variable.
    let rod = load_model(&models().join("powertrain_3d.toml"), Some("torque_rod.u")).unwrap();
    assert_eq!(rod.system.mounts[rod.system.target_mount()].name, "torque_rod.u");
}

fn bad(text: &str) -> String {
    match model_from_text(text, &models().join("bad.toml"), None) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_3d_files_are_named_by_field() {
    let cases: Vec<(String, &str)> = vec![
        (LINEAR.replace("[0.1, 1.6, -0.05]", "[0.2, 1.6, -0.05]"), "symmetric"),
        (LINEAR.replace("[[1.2, 0.1, 0.0]", "[[-1.2, 0.1, 0.0]"), "positive definite"),
        (LINEAR.replace("[-0.6, 0.8, 0.0]", "[0.6, 0.8, 0.0]"), "orthonormal"),
        (LINEAR.replace("[0, 0, 1]]\nu = { k_n_per_m = 6e4", "[0, 0, -1]]\nu = { k_n_per_m = 6e4"), "left-handed"),
        (LINEAR.replace("direction = [0.2, -0.3, 1.0]", "direction = [0, 0, 0]"), "force[0].direction"),
        (LINEAR.replace("axis = [0, 1, 0]", "axis = [0, 0, 0]"), "moment[0].axis"),
        (LINEAR.replace("at_m = [0.3, 0.2, 0.0]", "at_m = [0.3, 0.2]"), "mount[0].between[0].at_m"),
        (LINEAR.replace("w = { k_n_per_m = 9e4", "x = { k_n_per_m = 9e4"), "unknown field `x`"),
        // A third endpoint is no longer dropped in silence.
        (
            LINEAR.replace("at_m = [0.3, 0.2, 0.0] }, \"ground\"]", "at_m = [0.3, 0.2, 0.0] }, \"ground\", \"nosuch\"]"),
            "mount[0].between",
        ),
        (LINEAR.replace("name = \"b\"", "name = \"a\""), "mount[1].name"),
        // The moment cancelled by a second one half a turn behind, and no force left.
        (
            LINEAR.replace("[[force]]\non = { body = \"block\", at_m = [0.2, 0.1, 0.3] }\ndirection = [0.2, -0.3, 1.0]\namplitude_n = 10.0\n", "")
                + "[[moment]]\non = \"block\"\naxis = [0, 1, 0]\namplitude_n_m = 3.0\nphase_deg = 240.0\n",
            "the forces cancel",
        ),
        (
            LINEAR.replace("name = \"block\"\nmass_kg = 40.0", "name = \"block\"\nmass_kg = 40.0")
                + "[[body]]\nname = \"flat\"\nmass_kg = 3.0\ninertia_kg_m2 = 1.0\n",
            "body[1].inertia_kg_m2",
        ),
    ];
    for (text, want) in cases {
        let e = bad(&text);
        assert!(e.contains(want) && e.contains("bad.toml"), "want `{want}` in: {e}");
    }
    // Planar files refuse the keys of 6-DOF models.
    let e = bad(&PLANAR.replace("amplitude_n = 100.0", "amplitude_n = 100.0\ndirection = [0, 0, 1]"));
    assert!(e.contains("force[0].direction") && e.contains("6-DOF"), "{e}");
}

#[test]
fn sweep_of_the_shipped_3d_model_writes_the_new_keys() {
    let dir = std::env::temp_dir().join(format!("mountfrf_space_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let json = dir.join("p3d.json");
    let out = Command::new(env!("CARGO_BIN_EXE_mountfrf"))
        .args(["sweep", "--model"])
        .arg(models().join("powertrain_3d.toml"))
        .args(["--x-max", "1", "--target-mount", "engine.w", "--from", "3", "--to", "40", "--json"])
        .arg(&json)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("kinetic energy"), "{stdout}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!((v["x_max_pp_mm"].as_f64().unwrap() - 1.0).abs() < 1e-6);
    assert_eq!(v["modes"].as_array().unwrap().len(), 6);
    assert!(v["modes_at"].as_str().unwrap().contains("engine.w"));
    let p = &v["branches"][0]["points"][5];
    for key in ["powertrain.x", "powertrain.rz"] {
        assert!(p["coordinates_pp"][key].as_f64().is_some(), "{key}: {p}");
    }
    for key in ["engine.u", "engine.w", "transmission.v", "torque_rod.u"] {
        assert!(p["mounts_pp_mm"][key].as_f64().is_some(), "{key}: {p}");
        assert!(p["transmitted_force_n"][key].as_f64().unwrap() > 0.0, "{key}: {p}");
    }
    // --csv: one row per point of every branch, with each axis's X and force, and phases.
    let csv_path = dir.join("p3d.csv");
    let out = Command::new(env!("CARGO_BIN_EXE_mountfrf"))
        .args(["sweep", "--model"])
        .arg(models().join("powertrain_3d.toml"))
        .args(["--x-max", "1", "--from", "3", "--to", "40", "--csv"])
        .arg(&csv_path)
        .output()
        .unwrap();
    assert!(out.status.success());
    let csv = std::fs::read_to_string(&csv_path).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    for col in [
        "branch",
        "freq_hz",
        "force_n",
        "stable",
        "powertrain.ry_pp_mrad",
        "powertrain.z_phase_deg",
        "engine.w_pp_mm",
        "torque_rod.u_force_n",
    ] {
        assert!(header.contains(&col), "{col}: {header:?}");
    }
    let points: usize = v["branches"].as_array().unwrap().iter().map(|b| b["points"].as_array().unwrap().len()).sum();
    assert_eq!(csv.lines().count(), points + 1);
    std::fs::remove_dir_all(&dir).ok();
}

fn mountfrf(args: &[&str], dir: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_mountfrf")).args(args).current_dir(dir).output().unwrap()
}

#[test]
fn studies_uncertainty_and_the_recording_work_on_the_3d_model() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("mountfrf_space_study_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = root.join("data/models/powertrain_3d.toml");
    let model = model.to_str().unwrap();
    // Every kind of path the issue names: a CG coordinate, an axis coefficient, a moment.
    for vary in
        ["body.powertrain.cg_m[2]=0.10,0.14", "mount.engine.u.k_n_per_m=2e5,3e5", "moment[0].amplitude_n_m=30,50"]
    {
        let json = dir.join("study.json");
        let out = mountfrf(
            &["study", "--model", model, "--x-max", "1", "--vary", vary, "--quiet", "--json", json.to_str().unwrap()],
            &dir,
        );
        assert!(out.status.success(), "{vary}: {}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        let cases = v["cases"].as_array().unwrap();
        assert_eq!(cases.len(), 2, "{vary}");
        // each case hits its target, and the two cases differ
        for c in cases {
            assert!((c["x_max_pp_mm"].as_f64().unwrap() - 1.0).abs() < 1e-6, "{vary}: {c}");
        }
        assert!(cases[0]["force_n"] != cases[1]["force_n"], "{vary}: the field changed nothing");
    }
    // An integer setting is refused, naming it.
    let out = mountfrf(&["study", "--model", model, "--x-max", "1", "--vary", "mount.engine.w.order=2,3"], &dir);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("mount.engine.w.order"));
    // The bootstrap of the hydraulic axis's table.
    let text =
        std::fs::read_to_string(model).unwrap().replace("../inertia_track.toml", "../estimated_inertia_track.toml");
    let sampled = root.join("data/models").join(format!("p3d_uncertainty_{}.toml", std::process::id()));
    std::fs::write(&sampled, text).unwrap();
    let json = dir.join("unc.json");
    let out = mountfrf(
        &[
            "sweep",
            "--model",
            sampled.to_str().unwrap(),
            "--x-max",
            "1",
            "--uncertainty",
            "8",
            "--json",
            json.to_str().unwrap(),
        ],
        &dir,
    );
    std::fs::remove_file(&sampled).ok();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["uncertainty"]["completed"].as_u64(), Some(8));
    let peak = v["uncertainty"]["peaks"].as_array().unwrap().iter().find(|p| p["mode"] == 2).unwrap();
    let (lo, hi) = (peak["x_pp_mm"]["p05"].as_f64().unwrap(), peak["x_pp_mm"]["p95"].as_f64().unwrap());
    assert!(lo < hi && lo < 1.0 + 1e-3 && hi > 1.0 - 1e-3, "{peak}");
    // The 3-D recording and the decoupling files; a planar model has no 3-D view.
    let rrd = dir.join("p3d.rrd");
    let figures = dir.join("figures");
    let out = mountfrf(
        &[
            "sweep",
            "--model",
            model,
            "--x-max",
            "1",
            "--save",
            rrd.to_str().unwrap(),
            "--figures",
            figures.to_str().unwrap(),
        ],
        &dir,
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(std::fs::metadata(&rrd).unwrap().len() > 10_000);
    let csv = std::fs::read_to_string(figures.join("decoupling.csv")).unwrap();
    assert_eq!(csv.lines().count(), 7, "{csv}");
    assert!(csv.starts_with("mode,freq_hz,powertrain.x,powertrain.y,powertrain.z,powertrain.rx"), "{csv}");
    for row in csv.lines().skip(1) {
        let sum: f64 = row.split(',').skip(2).map(|c| c.parse::<f64>().unwrap()).sum();
        assert!((sum - 1.0).abs() < 1e-9, "{row}");
    }
    let planar = root.join("data/models/powertrain_bounce_pitch.toml");
    let out = mountfrf(
        &["sweep", "--model", planar.to_str().unwrap(), "--force-scale", "1", "--save", rrd.to_str().unwrap()],
        &dir,
    );
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("6-DOF"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_model_too_large_and_a_band_to_infinity_are_refused_at_once() {
    let dir = std::env::temp_dir().join(format!("mountfrf_space_size_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let big = dir.join("chain_400.toml");
    std::fs::write(&big, chain(400, 1.0)).unwrap();
    let started = std::time::Instant::now();
    let out = mountfrf(&["sweep", "--model", big.to_str().unwrap(), "--force-scale", "1"], &dir);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("800 variables") && err.contains("400 bodies"), "{err}");
    assert!(started.elapsed().as_secs_f64() < 20.0);
    let out = mountfrf(&["sweep", "--system", "b", "--force", "100", "--from", "1", "--to", "1e300"], &dir);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--to 1e300"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn every_panel_kind_runs_on_the_3d_model() {
    let dir = std::env::temp_dir().join(format!("mountfrf_space_panels_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = models().join("powertrain_3d.toml");
    let panels = [
        ("linear-frf", "response = \"powertrain.z\"\nfrozen_x_pp_mm = [0.5, 1.5]"),
        ("stiffness", "quantity = \"magnitude\""),
        ("ku-fit", "orders = [1, 2, 3]"),
        ("ad-hoc", "response = \"engine.w\"\nx_max_pp_mm = [1.0]"),
        ("backbone", "x_max_pp_mm = [0.5, 1.0, 1.5]\n[[panel.backbones]]\nlabel = \"engine.w\"\nresponse = \"engine.w\"\nmode = 2"),
        ("fit-table", "orders = [1, 2, 3]"),
        ("convergence", "orders = [1, 2, 3]"),
        ("nonlinear", "response = \"powertrain.rx\"\nx_max_pp_mm = [1.0]"),
        ("stepped", "x_max_pp_mm = [1.0]"),
    ];
    let mut text = format!(
        "id = \"p3d_all\"\ntitle = \"every panel\"\n[model]\nfile = {:?}\n[band]\nfrom_hz = 2.0\nto_hz = 40.0\n",
        model.to_str().unwrap()
    );
    for (i, (kind, rest)) in panels.iter().enumerate() {
        text += &format!("[[panel]]\nid = \"p{i}\"\ntitle = \"{kind}\"\nkind = \"{kind}\"\n{rest}\n");
    }
    let scenario = dir.join("all.toml");
    std::fs::write(&scenario, text).unwrap();
    let out =
        mountfrf(&["run", scenario.to_str().unwrap(), "--out", dir.join("out").to_str().unwrap(), "--quiet"], &dir);
    assert!(out.status.success(), "{}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("out/p3d_all.json")).unwrap()).unwrap();
    assert_eq!(v["summary"]["panels"].as_array().unwrap().len(), panels.len());
    assert_eq!(v["warnings"].as_array().map_or(0, |w| w.len()), 0, "{}", v["warnings"]);
    for c in v["agreement"].as_array().unwrap() {
        assert_eq!(c["within_tolerance"], true, "{c}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn values_probably_in_the_wrong_unit_are_warned_about() {
    let dir = std::env::temp_dir().join(format!("mountfrf_space_units_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // k = 2000 under a 150 kg engine (N/mm meant): the mode at 0.58 Hz, below a 1-50 Hz band;
    // a point 350 m along the body (mm meant).
    let text = r#"
name = "units"
[[body]]
name = "engine"
mass_kg = 150.0
inertia_kg_m2 = 8.0
[[mount]]
name = "front"
between = [{ body = "engine", x_m = 350.0 }, "ground"]
k_n_per_m = 2000.0
c_n_s_per_m = 20.0
[[mount]]
name = "rear"
between = [{ body = "engine", x_m = -0.3 }, "ground"]
k_n_per_m = 2000.0
c_n_s_per_m = 20.0
[[force]]
on = "engine"
amplitude_n = 1.0
"#;
    let file = dir.join("units.toml");
    std::fs::write(&file, text).unwrap();
    let json = dir.join("units.json");
    let out = mountfrf(
        &[
            "sweep",
            "--model",
            file.to_str().unwrap(),
            "--force-scale",
            "1",
            "--from",
            "1",
            "--json",
            json.to_str().unwrap(),
        ],
        &dir,
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("below the band") && stdout.contains("N/mm"), "{stdout}");
    assert!(stdout.contains("mount[0].between[0]: a point 350 m"), "{stdout}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(v["notes"].as_array().unwrap().iter().any(|n| n.as_str().unwrap().contains("below the band")));
    // --x-max in m where mm is meant, on system B's table (0.3 to 3 mm p-p)
    let out = mountfrf(&["sweep", "--system", "b", "--x-max", "0.001"], &dir);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("300 times below the smallest amplitude"), "{stderr}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_ad_hoc_panel_reads_k_and_c_where_it_is_told() {
    let dir = std::env::temp_dir().join(format!("mountfrf_space_adhoc_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = models().join("quarter_car_tyre.toml");
    let scenario = |extra: &str| {
        format!(
            "id = \"adhoc\"\ntitle = \"ad hoc\"\n[model]\nfile = {:?}\n[[panel]]\nid = \"c\"\ntitle = \"engine / F\"\nkind = \"ad-hoc\"\nresponse = \"engine\"\nx_max_pp_mm = [1.5]\n{extra}\n",
            model.to_str().unwrap()
        )
    };
    let run = |text: String| {
        let file = dir.join("adhoc.toml");
        std::fs::write(&file, text).unwrap();
        let out =
            mountfrf(&["run", file.to_str().unwrap(), "--out", dir.join("out").to_str().unwrap(), "--quiet"], &dir);
        (out.status.code(), String::from_utf8_lossy(&out.stderr).to_string())
    };
    let summary = || -> serde_json::Value {
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("out/adhoc.json")).unwrap()).unwrap();
        v["summary"]["panels"][0].clone()
    };
    assert_eq!(run(scenario("")).0, Some(0));
    let global = summary()["kelvin_voigt_mounts"][0]["freq_hz"].as_f64().unwrap();
    let peaks: Vec<f64> =
        summary()["nonlinear_peaks"].as_array().unwrap().iter().map(|p| p["freq_hz"].as_f64().unwrap()).collect();
    assert!(peaks.len() >= 2, "{peaks:?}");
    // the peak farthest from the global one, asked for by a frequency near it
    let other = *peaks.iter().max_by(|a, b| (*a - global).abs().total_cmp(&(*b - global).abs())).unwrap();
    assert_eq!(run(scenario(&format!("adhoc_at_hz = {}", other + 0.1))).0, Some(0));
    let s = summary();
    let w_star = s["kelvin_voigt_mounts"][0]["freq_hz"].as_f64().unwrap();
    assert!((w_star - other).abs() < 1e-9 && (w_star - global).abs() > 1.0, "{w_star} vs {other}, global {global}");
    assert!((s["adhoc_at_hz"]["w_star_hz"].as_f64().unwrap() - other).abs() < 1e-9);
    // outside the band, or on another panel kind: bad input naming the field
    let (code, err) = run(scenario("adhoc_at_hz = 500.0"));
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("adhoc_at_hz"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
