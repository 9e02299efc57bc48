//! Units in JSON keys: every number `sweep` writes sits under a key that names its unit (or
//! under a parent that does, or is a count or ratio by name); the deprecated unit-less keys of
//! the README have a unit-suffixed twin with the same value (`estimate`'s parameters).

use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mountfrf_json_units_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn run_json(args: &[&str], name: &str) -> Value {
    let path = tmp(name);
    let out = Command::new(env!("CARGO_BIN_EXE_mountfrf"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .arg("--json")
        .arg(&path)
        .output()
        .unwrap();
    assert!(matches!(out.status.code(), Some(0) | Some(3)), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

/// Key suffixes that are units (`_hz`, `_pp_mm`, `_accel_g_0p` ...).
const UNIT_SUFFIXES: &[&str] =
    &["_hz", "_mm", "_mrad", "_n", "_deg", "_db", "_kg", "_0p", "_percent", "_per_hz", "_n_per_mm", "_s"];
/// Numbers with no unit: counts, indices, ratios and relative measures, flags.
const DIMENSIONLESS: &[&str] = &[
    "order",
    "mode",
    "points",
    "index",
    "after_index",
    "iterations",
    "newton_iterations",
    "jacobian_evaluations",
    "rejected_steps",
    "sweeps_run",
    "vertices_compared",
    "points_compared",
    "fast_growing_points",
    "tolerance",
    "max_level_residual",
    "max_relative_x_difference",
    "x_max_relative_difference",
    "max_relative_mismatch",
    "force_scale",
    "r",
    "energy",
    "samples",
    "seed",
    "completed",
    "non_physical",
    "failed",
];

fn numbers(v: &Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                path.push(k.clone());
                numbers(x, path, out);
                path.pop();
            }
        }
        Value::Array(a) => a.iter().for_each(|x| numbers(x, path, out)),
        Value::Number(_) => out.push(path.clone()),
        _ => {}
    }
}

fn unitless_keys(v: &Value) -> Vec<String> {
    let mut all = Vec::new();
    numbers(v, &mut Vec::new(), &mut all);
    // A unit on the key or on a parent (`mounts_pp_mm.front`); a count or ratio by the key's own name.
    let unit = |k: &String| UNIT_SUFFIXES.iter().any(|s| k.ends_with(s));
    let counted = |p: &Vec<String>| {
        p.last().is_some_and(|k| DIMENSIONLESS.contains(&k.as_str()) || k == "energy")
            || p.iter().any(|k| k == "energy")
    };
    let mut bad: Vec<String> =
        all.into_iter().filter(|p| !p.iter().any(unit) && !counted(p)).map(|p| p.join(".")).collect();
    bad.sort();
    bad.dedup();
    bad
}

#[test]
fn every_number_sweep_writes_has_a_unit_in_its_key() {
    let cases: [(&[&str], &str); 3] = [
        (&["sweep", "--system", "b", "--x-max", "1.5"], "b.json"),
        (
            &[
                "sweep",
                "--model",
                "data/models/powertrain_bounce_pitch.toml",
                "--x-max",
                "1",
                "--response",
                "acceleration",
            ],
            "pitch.json",
        ),
        (&["sweep", "--model", "data/models/powertrain_3d.toml", "--x-max", "1", "--response", "velocity"], "p3d.json"),
    ];
    for (args, name) in cases {
        let mut v = run_json(args, name);
        // `coordinates_pp` mixes mm and mrad: deprecated, `coordinates_pp_mm` / `_pp_mrad` beside it.
        for b in v["branches"].as_array_mut().unwrap() {
            for p in b["points"].as_array_mut().unwrap() {
                let p = p.as_object_mut().unwrap();
                if let Some(Value::Object(mixed)) = p.remove("coordinates_pp") {
                    for (k, x) in mixed {
                        let twin = if k.ends_with(".pitch")
                            || k.ends_with(".rx")
                            || k.ends_with(".ry")
                            || k.ends_with(".rz")
                        {
                            &p["coordinates_pp_mrad"][&k]
                        } else {
                            &p["coordinates_pp_mm"][&k]
                        };
                        assert_eq!(twin, &x, "{name}: {k}");
                    }
                }
            }
        }
        let bad = unitless_keys(&v);
        assert!(bad.is_empty(), "{name}: numbers under keys without a unit: {bad:?}");
    }
}

#[test]
fn estimates_parameters_have_twins_with_their_units() {
    let out = tmp("est.toml");
    let v = run_json(
        &[
            "estimate",
            "data/synthetic_spectra_inertia_track.csv",
            "--mount",
            "inertia-track",
            "--out",
            out.to_str().unwrap(),
        ],
        "est.json",
    );
    let expect = [
        ("k_r", "k_r_n_per_mm"),
        ("c_r", "c_r_n_s_per_m"),
        ("k_u", "k_u_n_per_mm"),
        ("m_ie", "m_ie_kg"),
        ("c_ie", "c_ie_n_s_per_m"),
    ];
    let amplitudes = v["amplitudes"].as_array().unwrap();
    assert!(!amplitudes.is_empty());
    for a in amplitudes {
        for (bare, with_unit) in expect {
            assert!(a[bare].is_number(), "{bare}");
            assert_eq!(a[bare], a[with_unit], "{bare} / {with_unit}");
            assert_eq!(a["std_error"][bare], a["std_error"][with_unit]);
            assert_eq!(a["ci95"][bare], a["ci95"][with_unit]);
        }
    }
}
