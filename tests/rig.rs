//! `compare` and `calibrate` on the shipped rig record (data/rig/record.csv, made by an RK4 time
//! integration of the equivalent Duffing ODE, not by the HBM), from the catalogue model 30 % off.

use std::path::Path;
use std::process::Command;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mountfrf"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("mountfrf_rig_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

const MODEL: &str = "data/rig/engine_mount.toml";
const RECORD: &str = "data/rig/record.csv";

#[test]
fn calibrate_recovers_the_rigs_parameters_from_30_percent_off() {
    let json = tmp("cal.json");
    let out_model = tmp("fitted.toml");
    let started = std::time::Instant::now();
    let out = bin()
        .args(["calibrate", "--model", MODEL, "--force-scale", "1", "--measured", RECORD])
        .args([
            "--free",
            "body.engine.mass_kg",
            "--free",
            "mount.lower.c_n_s_per_m",
            "--free",
            "mount.lower.k_n_per_m[2]=0:",
        ])
        .arg("--json")
        .arg(&json)
        .arg("--out-model")
        .arg(&out_model)
        .output()
        .unwrap();
    let seconds = started.elapsed().as_secs_f64();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(stderr.contains("iteration   1:"), "progress per iteration on stderr: {stderr}");
    assert!(seconds < 20.0, "three parameters on 800 values took {seconds} s");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["converged"], true);
    // The truth the record was made with (its header says so); starts 30 % off.
    let truth =
        [("body.engine.mass_kg", 120.0), ("mount.lower.c_n_s_per_m", 300.0), ("mount.lower.k_n_per_m[2]", 2.0e4)];
    for (p, (path, t)) in v["parameters"].as_array().unwrap().iter().zip(truth) {
        assert_eq!(p["path"], path);
        let (value, start) = (p["value"].as_f64().unwrap(), p["start"].as_f64().unwrap());
        let ci = [p["ci95"][0].as_f64().unwrap(), p["ci95"][1].as_f64().unwrap()];
        assert!(((start - t) / t).abs() > 0.29, "{path}: the start {start} is 30 % off {t}");
        // Within reach of its interval: the one-term HBM differs from the time integration by
        // the neglected harmonics, a bias of a few half-widths at most, and under 2 %.
        let half = 0.5 * (ci[1] - ci[0]);
        assert!(ci[0] < value && value < ci[1] && half > 0.0, "{path}: {ci:?}");
        assert!((value - t).abs() < 5.0 * half, "{path}: {value} vs {t}, interval {ci:?}");
        assert!(((value - t) / t).abs() < 0.02, "{path}: {value} vs {t}");
    }
    assert!(v["residual_rms_db"].as_f64().unwrap() < 2.0);
    let corr = &v["correlation"];
    assert!((corr[0][0].as_f64().unwrap() - 1.0).abs() < 1e-12);
    // The fitted model keeps the file's comments and reads back with the fitted values.
    let fitted = std::fs::read_to_string(&out_model).unwrap();
    assert!(fitted.contains("# k(X) = k0 + a2 X^2") && fitted.contains("name = \"lower\""), "{fitted}");
    let c = bin()
        .args(["compare", "--model"])
        .arg(&out_model)
        .args(["--force-scale", "1", "--measured", RECORD])
        .output()
        .unwrap();
    assert_eq!(c.status.code(), Some(0), "{}", String::from_utf8_lossy(&c.stderr));
}

#[test]
fn compare_reports_both_sets_of_jumps_and_writes_the_figure() {
    let json = tmp("cmp.json");
    let figures = tmp("figs");
    let out = bin()
        .args(["compare", "--model", MODEL, "--force-scale", "1", "--measured", RECORD, "--json"])
        .arg(&json)
        .arg("--figures")
        .arg(&figures)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let c = &v["comparison"];
    let responses = c["responses"].as_array().unwrap();
    assert_eq!(responses.len(), 4, "two columns, two directions");
    for r in responses {
        for key in
            ["name", "direction", "rms_db", "median_abs_db", "max_db", "measured_peak", "model_peak", "between_jumps"]
        {
            assert!(!r[key].is_null(), "{key} in {r}");
        }
    }
    let sweeps = |k: &str| -> Vec<String> {
        c[k].as_array().unwrap().iter().map(|j| j["sweep"].as_str().unwrap().to_string()).collect()
    };
    assert_eq!(sweeps("measured_jumps"), ["up", "down"]);
    assert_eq!(sweeps("model_jumps"), ["up", "down"]);
    // The record's up jump lies between 8.94 and 8.99 Hz; the catalogue model jumps much later.
    let up = c["measured_jumps"][0]["freq_hz"].as_f64().unwrap();
    assert!((8.94..8.99).contains(&up), "{up}");
    assert!(c["model_jumps"][0]["freq_hz"].as_f64().unwrap() > 9.5);
    assert!(!responses[0]["between_jumps"].as_array().unwrap().is_empty());
    for f in ["rig.svg", "rig.png"] {
        assert!(Path::new(&figures).join(f).exists(), "{f}");
    }
}

#[test]
fn bad_records_name_the_file_line_and_column() {
    let cases = [
        (
            "freq_hz,direction,lower_pp_mm\n1,up,0.1\n2,up,abc\n3,up,1\n4,up,1\n5,up,1\n",
            "bad.csv:3: column `lower_pp_mm`",
        ),
        ("freq_hz,direction,upper_pp_mm\n1,up,0.1\n", "bad.csv:1: column `upper_pp_mm`"),
        (
            "freq_hz,direction,lower_pp_mm\n1,up,0.1\n3,up,0.1\n2,up,0.1\n4,up,1\n5,up,1\n",
            "bad.csv:4: column `freq_hz`",
        ),
        ("freq_hz,direction,lower_pp_mm\n1,up,0.1\n2,up,0.1\n", "at least 5"),
        ("freq_hz,lower_pp_mm\n1,0.1\n2,NaN\n3,1\n4,1\n5,1\n", "bad.csv:3: column `lower_pp_mm`"),
    ];
    for (text, expect) in cases {
        let path = tmp("bad.csv");
        std::fs::write(&path, text).unwrap();
        let out =
            bin().args(["compare", "--model", MODEL, "--force-scale", "1", "--measured"]).arg(&path).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{text}: {stderr}");
        assert!(stderr.contains(expect), "{text}: {stderr}");
    }
}
