//! Every panel kind on model files, against systems A and B: the 240 kg engine on two
//! identical mounts at twice system A's force gives system A's ad hoc constants per mount, its
//! peaks, its backbone and its convergence limits; the bounce-pitch powertrain's two different
//! mounts get their own Kelvin–Voigt constants, each read from its own K(i w*, X_i); a fit
//! table of a Kelvin–Voigt mount is a warning, of a model with no table mount a clear error.

use mountfrf::app::model_file::load_model;
use nalgebra::Complex;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf()
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mountfrf_model_panels_{name}_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `mountfrf run` on scenario files into `out`.
fn run(scenarios: &[PathBuf], out: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mountfrf"))
        .arg("run")
        .args(scenarios)
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .output()
        .unwrap()
}

/// A figure's JSON and its panel `id`'s summary.
fn panel(out: &Path, figure: &str, id: &str) -> Value {
    let v: Value = serde_json::from_str(&std::fs::read_to_string(out.join(format!("{figure}.json"))).unwrap()).unwrap();
    v["summary"]["panels"].as_array().unwrap().iter().find(|p| p["id"] == id).unwrap_or_else(|| panic!("{id}")).clone()
}

fn num(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("{key} in {v}"))
}

fn close(a: f64, b: f64, rel: f64, what: &str) {
    assert!((a - b).abs() <= rel * a.abs().max(b.abs()), "{what}: {a} vs {b}");
}

#[test]
fn two_mounts_ad_hoc_and_convergence_carry_system_a_per_mount() {
    let out = temp("two");
    let scenarios = [
        root().join("data/scenarios/fig6.toml"),
        root().join("data/scenarios/sec3_7.toml"),
        root().join("data/models/scenarios/engine_two_mounts.toml"),
    ];
    let o = run(&scenarios, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Fig. 6(b) is system A at X_emax = 2.5 mm p-p; panel b of the file is the same X_max.
    let (a, two) = (panel(&out, "fig6", "b"), panel(&out, "engine_two_mounts", "b"));
    close(num(&two, "force_n"), 2.0 * num(&a, "force_n"), 1e-9, "force");
    let kv_a = &a["kelvin_voigt"];
    let mounts = two["kelvin_voigt_mounts"].as_array().unwrap();
    assert_eq!(mounts.iter().map(|m| m["mount"].as_str().unwrap()).collect::<Vec<_>>(), ["left", "right"]);
    for m in mounts {
        for key in ["freq_hz", "k_n_per_mm", "c_n_s_per_m"] {
            close(num(m, key), num(kv_a, key), 1e-9, &format!("{} {key}", m["mount"]));
        }
        close(num(m, "x_pp_mm"), 2.5, 1e-9, "frozen at system A's X_max");
    }
    // Same peaks; the two-mount engine moves as system A's under twice the force, so its
    // normalized magnitudes are half.
    for key in ["nonlinear_peaks", "ad_hoc_peaks"] {
        let (pa, p2) = (a[key].as_array().unwrap(), two[key].as_array().unwrap());
        assert_eq!(pa.len(), p2.len(), "{key}");
        assert!(!pa.is_empty(), "{key}");
        for (x, y) in pa.iter().zip(p2) {
            let f = if key == "ad_hoc_peaks" { "peak_hz" } else { "freq_hz" };
            close(num(x, f), num(y, f), 1e-9, key);
            close(0.5 * num(x, "magnitude_m_per_n"), num(y, "magnitude_m_per_n"), 1e-9, key);
        }
    }
    // Sec. 3.7(a) is system A: each row's limit, at twice the force (the bisection's resolution
    // is 2e-4 of the force; caps 5000 and 10000 N).
    let (ca, c2) = (panel(&out, "sec3_7", "a"), panel(&out, "engine_two_mounts", "e"));
    let (ra, r2) = (ca["convergence"].as_array().unwrap(), c2["convergence"].as_array().unwrap());
    assert_eq!(ra.len(), r2.len());
    for (x, y) in ra.iter().zip(r2) {
        close(2.0 * num(x, "largest_force_n"), num(y, "largest_force_n"), 5e-4, &format!("order {}", x["order"]));
    }
    // The fit table has both mounts by name, each with system A's fits.
    let fits = panel(&out, "engine_two_mounts", "fits");
    let names: Vec<&str> = fits["mounts"].as_array().unwrap().iter().map(|m| m["mount"].as_str().unwrap()).collect();
    assert_eq!(names, ["left", "right"]);
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn two_mounts_backbone_is_system_a_backbone() {
    let dir = temp("backbone");
    let file = root().join("data/models/engine_two_mounts.toml");
    let text = format!(
        r#"id = "bb"
title = "bb"
[[panel]]
id = "a"
title = "backbones"
kind = "backbone"
x_max_pp_mm = [0.25, 0.5, 1.0, 1.5, 2.0, 2.5]
[[panel.backbones]]
label = "system A"
system = "a"
mount = "inertia-track"
order = 3
response = "xe"
mode = 2
[[panel.backbones]]
label = "two mounts"
file = "{}"
response = "engine"
mode = 2
"#,
        file.display()
    );
    let path = dir.join("bb.toml");
    std::fs::write(&path, text).unwrap();
    let o = run(&[path], &dir.join("out"));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let p = panel(&dir.join("out"), "bb", "a");
    let bb = p["backbones"].as_array().unwrap();
    let pts = |i: usize| bb[i]["points"].as_array().unwrap().clone();
    let (a, two) = (pts(0), pts(1));
    assert_eq!(a.len(), 6, "one maximum of the second mode per level: {a:?}");
    assert_eq!(a.len(), two.len());
    for (x, y) in a.iter().zip(&two) {
        close(x[0].as_f64().unwrap(), y[0].as_f64().unwrap(), 1e-9, "backbone frequency");
        close(x[1].as_f64().unwrap(), y[1].as_f64().unwrap(), 1e-9, "backbone amplitude");
    }
    // The model file's backbone says how it was made; system A's keeps its keys.
    assert!(bb[1]["method"].as_str().unwrap().contains("continuation sweeps"));
    assert!(bb[0].get("method").is_none());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn powertrain_mounts_get_their_own_kelvin_voigt_constants() {
    let out = temp("powertrain");
    let o = run(&[root().join("data/models/scenarios/powertrain_bounce_pitch.toml")], &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let e = panel(&out, "powertrain_bounce_pitch", "e");
    let kv = e["kelvin_voigt_mounts"].as_array().unwrap();
    assert_eq!(kv.iter().map(|m| m["mount"].as_str().unwrap()).collect::<Vec<_>>(), ["front", "rear"]);
    let (front, rear) = (&kv[0], &kv[1]);
    assert!((num(front, "k_n_per_mm") / num(rear, "k_n_per_mm") - 1.0).abs() > 0.05, "{kv:?}");
    assert!((num(front, "c_n_s_per_m") / num(rear, "c_n_s_per_m") - 1.0).abs() > 0.05, "{kv:?}");
    // The front mount (the target) is frozen at X_max; the rear at its own largest X, which the
    // nonlinear panel b of the rear mount shows as its largest local maximum at X_max = 1 mm.
    close(num(front, "x_pp_mm"), 1.0, 1e-12, "front frozen at X_max");
    let b = panel(&out, "powertrain_bounce_pitch", "b");
    let level =
        b["levels"].as_array().unwrap().iter().find(|l| l["label"] == "X_max = 1 mm p-p at front").unwrap().clone();
    let rear_max = level["maxima"].as_array().unwrap().iter().map(|m| num(m, "x_pp_mm")).fold(0.0, f64::max);
    close(num(rear, "x_pp_mm"), rear_max, 1e-9, "rear frozen at its largest X");
    assert!(num(rear, "x_pp_mm") < 0.9, "the rear mount moves less than the front");
    // Each mount's k, c are its own table's K(i w*, X_i).
    let model = load_model(&root().join("data/models/powertrain_bounce_pitch.toml"), None).unwrap();
    for (m, j) in model.mounts.iter().zip(kv) {
        let f = num(j, "freq_hz");
        let k = m
            .model
            .as_ref()
            .unwrap()
            .0
            .transfer()
            .eval(Complex::new(0.0, 2.0 * std::f64::consts::PI * f), num(j, "x_pp_mm") * 1e-3);
        close(k.re * 1e-3, num(j, "k_n_per_mm"), 1e-12, &format!("{} k", m.name));
        close(k.im / (2.0 * std::f64::consts::PI * f), num(j, "c_n_s_per_m"), 1e-12, &format!("{} c", m.name));
    }
    // Sec. 3.7's units check on a pitching body: in mN and mm the mounts' lever arms scale with
    // the lengths (the pitch does not), so X_max is the same to rounding.
    let h = panel(&out, "powertrain_bounce_pitch", "h");
    let du = &h["direction_and_units"];
    let x = |key: &str| du[key][1].as_f64().unwrap();
    close(x("scaled_mm") * 1e-3, x("up"), 1e-9, "X_max in mN and mm");
    close(x("down"), x("up"), 1e-9, "X_max swept down");
    // Order 3 of the free decoupler goes non-physical at small X: no force converges, which is a
    // warning and no point at 0 N in the plot.
    let rows = h["convergence"].as_array().unwrap();
    let third = rows.iter().find(|r| r["order"] == 3).unwrap();
    assert_eq!(num(third, "largest_force_n"), 0.0);
    let md = std::fs::read_to_string(out.join("powertrain_bounce_pitch.md")).unwrap();
    let warnings = &md[md.find("## Warnings").expect("a warnings section")..];
    assert!(warnings.contains("order 3: no force converges"), "{warnings}");
    assert!(md.contains("## Checked with every mount frozen") && !md.contains("| NaN |"), "{md}");
    // The pitch backbones' classical fits are in 1/mrad.
    assert!(md.contains("beta (1/mrad 0-p, or 1/mrad^2)"), "{md}");
    let figure: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("powertrain_bounce_pitch.json")).unwrap()).unwrap();
    let drawn = figure["panels"].as_array().unwrap().iter().find(|p| p["id"] == "h").unwrap();
    let drawn_points: u64 = drawn["series"].as_array().unwrap().iter().map(|s| s["points"].as_u64().unwrap()).sum();
    assert_eq!(drawn_points, 2, "orders 1 and 2 only");
    for series in drawn["series"].as_array().unwrap() {
        assert!(series["y_extent"][0].as_f64().unwrap() > 0.0, "{series}");
    }
    let fits = panel(&out, "powertrain_bounce_pitch", "fits");
    let kinds: Vec<&str> = fits["mounts"].as_array().unwrap().iter().map(|m| m["kind"].as_str().unwrap()).collect();
    assert_eq!(kinds, ["inertia-track", "free-decoupler"]);
    std::fs::remove_dir_all(&out).ok();
}

/// A model with the engine on a table mount (`front`) and a Kelvin–Voigt mount (`rear`), or on
/// the Kelvin–Voigt mount only.
fn kelvin_voigt_model(dir: &Path, with_table: bool) -> PathBuf {
    let table = root().join("data/inertia_track.toml");
    let front = format!(
        "[[mount]]\nname = \"front\"\nbetween = [\"engine\", \"ground\"]\ntable = \"{}\"\norder = 3\n",
        table.display()
    );
    let text = format!(
        "name = \"engine on a table mount and a Kelvin-Voigt mount\"\n[[body]]\nname = \"engine\"\nmass_kg = 200.0\n{}[[mount]]\nname = \"rear\"\nbetween = [\"engine\", \"ground\"]\nk_n_per_m = 3e5\nc_n_s_per_m = 400.0\n[[force]]\non = \"engine\"\namplitude_n = 100.0\n",
        if with_table { front } else { String::new() }
    );
    let path = dir.join(if with_table { "mixed.toml" } else { "kv_only.toml" });
    std::fs::write(&path, text).unwrap();
    path
}

fn fit_table_scenario(dir: &Path, model: &Path, extra: &str) -> PathBuf {
    let text = format!(
        "id = \"kv\"\ntitle = \"kv\"\n[model]\nfile = \"{}\"\n[[panel]]\nid = \"fits\"\ntitle = \"fits\"\nkind = \"fit-table\"\n{extra}",
        model.display()
    );
    let path = dir.join("kv_scenario.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn a_kelvin_voigt_mount_has_no_fit_table() {
    let dir = temp("kv");
    // Only a Kelvin–Voigt mount: bad input, naming the scenario, the panel and why.
    let only = fit_table_scenario(&dir, &kelvin_voigt_model(&dir, false), "");
    let o = run(&[only.clone()], &dir.join("out1"));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("kv_scenario.toml") && stderr.contains("panel fits"), "{stderr}");
    assert!(stderr.contains("Kelvin-Voigt") && stderr.contains("no table mount"), "{stderr}");
    // A table mount and a Kelvin–Voigt mount: the table's fits and a warning for the other;
    // the ad hoc panel keeps the Kelvin–Voigt mount as it is and replaces only the table mount.
    let adhoc = "[[panel]]\nid = \"adhoc\"\ntitle = \"ad hoc\"\nkind = \"ad-hoc\"\nresponse = \"engine\"\nx_max_pp_mm = [1.0]\n";
    let mixed = fit_table_scenario(&dir, &kelvin_voigt_model(&dir, true), adhoc);
    let o = run(&[mixed], &dir.join("out2"));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    let v: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("out2/kv.json")).unwrap()).unwrap();
    let warnings: Vec<&str> = v["warnings"].as_array().unwrap().iter().map(|w| w.as_str().unwrap()).collect();
    assert!(
        warnings.iter().any(|w| w.contains("`rear` is a Kelvin–Voigt mount") && w.contains("no fit table")),
        "{warnings:?}"
    );
    let fits = panel(&dir.join("out2"), "kv", "fits");
    assert!(fits["mounts"][0]["fits"].as_array().is_some_and(|r| !r.is_empty()));
    assert!(fits["mounts"][1]["fits"].is_null());
    let md = std::fs::read_to_string(dir.join("out2/kv.md")).unwrap();
    assert!(md.contains("no fit table"), "the warning is in the markdown too");
    let a = panel(&dir.join("out2"), "kv", "adhoc");
    let kinds: Vec<&str> = a["frozen_mounts"].as_array().unwrap().iter().map(|m| m["kind"].as_str().unwrap()).collect();
    assert_eq!(kinds, ["table", "kelvin-voigt"]);
    assert_eq!(a["kelvin_voigt_mounts"].as_array().unwrap().len(), 1);
    std::fs::remove_dir_all(&dir).ok();
}

/// A stepped-sine panel records the target mount's X: another response is a clear error naming
/// the scenario, the field and the mount to give.
#[test]
fn a_stepped_panel_of_a_model_file_records_the_target_mount() {
    let dir = temp("stepped_response");
    let model = root().join("data/models/powertrain_bounce_pitch.toml");
    let scenario = dir.join("stepped_rear.toml");
    std::fs::write(
        &scenario,
        format!(
            "id = \"s\"\ntitle = \"S\"\n[model]\nfile = \"{}\"\n[band]\nfrom_hz = 0.5\nto_hz = 50.0\npoints = 200\n[[panel]]\nid = \"a\"\ntitle = \"rear\"\nkind = \"stepped\"\nresponse = \"rear\"\nx_max_pp_mm = [1.0]\n",
            model.display()
        ),
    )
    .unwrap();
    let o = run(&[scenario.clone()], &dir.join("out"));
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("stepped_rear.toml") && err.contains("response") && err.contains("`front`"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A model with one Kelvin–Voigt (rubber) mount whose stiffness is a polynomial in X, and no
/// table: the panels that need no table run, each curve agrees with the level set (a fold tip
/// between grid amplitudes and X beyond 8 mm p-p included), the stepped sine jumps both ways;
/// a panel that reads a table mount's fits is a clear error.
#[test]
fn a_rubber_mount_model_without_tables_runs_every_panel_that_needs_none() {
    let out = temp("rubber");
    let o = run(&[root().join("data/models/scenarios/rubber_mount_hardening.toml")], &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("rubber_mount_hardening.json")).unwrap()).unwrap();
    let checks = v["agreement"].as_array().unwrap();
    assert!(checks.len() >= 9, "{checks:?}");
    assert!(checks.iter().all(|c| c["within_tolerance"] == true), "{checks:?}");
    let x_max = checks.iter().map(|c| c["x_max_level_set_pp_mm"].as_f64().unwrap()).fold(0.0, f64::max);
    assert!(x_max > 8.0, "the 3 N curve reaches beyond the default grid: {x_max}");
    let b = panel(&out, "rubber_mount_hardening", "b");
    let jumps = b["levels"][0]["jumps"].as_array().unwrap();
    assert!(jumps.iter().any(|j| j["sweep"] == "up") && jumps.iter().any(|j| j["sweep"] == "down"), "{jumps:?}");
    // Stiffness reads the target mount's table: there is none.
    let dir = temp("rubber_stiffness");
    let scenario = dir.join("stiffness.toml");
    let model = root().join("data/models/rubber_mount_hardening.toml");
    std::fs::write(
        &scenario,
        format!("id = \"k\"\ntitle = \"K\"\n[model]\nfile = \"{}\"\n[[panel]]\nid = \"a\"\ntitle = \"K\"\nkind = \"stiffness\"\n", model.display()),
    )
    .unwrap();
    let o = run(&[scenario], &dir.join("out"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("stiffness.toml") && err.contains("Kelvin-Voigt") && err.contains("no table mount"), "{err}");
    std::fs::remove_dir_all(&out).ok();
    std::fs::remove_dir_all(&dir).ok();
}

/// A study of the rubber mount at X_max = 10 mm p-p (beyond the default level-set grid): every
/// case passes the full level-set check (before the taller grid, every case was "OUTSIDE").
#[test]
fn a_study_beyond_the_default_grid_checks_every_case() {
    let dir = temp("rubber_study");
    let json = dir.join("study.json");
    let o = Command::new(env!("CARGO_BIN_EXE_mountfrf"))
        .args(["study", "--model"])
        .arg(root().join("data/models/rubber_mount_hardening.toml"))
        .args([
            "--x-max",
            "10",
            "--vary",
            "body.mass.mass_kg=0.8,1.0,1.2",
            "--from",
            "5",
            "--to",
            "40",
            "--quiet",
            "--json",
        ])
        .arg(&json)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let cases = v["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 3);
    for c in cases {
        assert_eq!(c["agreement"]["within_tolerance"], true, "{c}");
        assert!((c["x_max_pp_mm"].as_f64().unwrap() - 10.0).abs() < 1e-6, "{c}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// `[band] log_axis = true`: every panel's frequency axis is logarithmic; without it (the
/// shipped scenarios) linear.
#[test]
fn band_log_axis_makes_the_frequency_axes_logarithmic() {
    let out = temp("log_axis");
    let model = root().join("data/models/quarter_car_tyre.toml");
    let scenario = |id: &str, band_line: &str| {
        format!(
            "id = \"{id}\"\ntitle = \"Log axis\"\n[model]\nfile = {:?}\n[band]\nfrom_hz = 0.5\nto_hz = 50.0\n{band_line}\n\
             [[panel]]\nid = \"a\"\ntitle = \"wheel, frozen mount\"\nkind = \"linear-frf\"\nresponse = \"wheel\"\nfrozen_x_pp_mm = [0.5]\n",
            model.display().to_string()
        )
    };
    let (with, without) = (out.join("with.toml"), out.join("without.toml"));
    std::fs::write(&with, scenario("log_freq", "log_axis = true")).unwrap();
    std::fs::write(&without, scenario("linear_freq", "")).unwrap();
    let o = run(&[with, without], &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let x_log = |id: &str| {
        let v: Value = serde_json::from_str(&std::fs::read_to_string(out.join(format!("{id}.json"))).unwrap()).unwrap();
        v["panels"][0]["x"]["log"].as_bool().unwrap()
    };
    assert!(x_log("log_freq"));
    assert!(!x_log("linear_freq"));
    assert!(out.join("log_freq.png").exists());
    std::fs::remove_dir_all(&out).ok();
}
