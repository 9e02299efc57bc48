//! `sweep --step-hz DF --stepped-csv F`: the stepped-sine curves on the rig's grid, written as a
//! rig record. Read back by `compare --measured`, they reproduce themselves; every step lies on
//! the level set `G(w, X) = F` at its frequency (the independent solver); the up sweep's jump
//! lies between the two steps around the fold the continuation located; a bad step is exit 2.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mountfrf"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mountfrf_rig_grid_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// A record's rows by direction: `(freq_hz, column -> value)`.
type Rows = BTreeMap<String, Vec<(f64, BTreeMap<String, f64>)>>;

fn read_csv(path: &Path) -> Rows {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(&header[..2], ["freq_hz", "direction"]);
    let mut rows: Rows = BTreeMap::new();
    for l in lines {
        let cells: Vec<&str> = l.split(',').collect();
        let values = header[2..].iter().zip(&cells[2..]).map(|(h, c)| (h.to_string(), c.parse().unwrap())).collect();
        rows.entry(cells[1].to_string()).or_default().push((cells[0].parse().unwrap(), values));
    }
    rows
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

const MODEL: &str = "data/rig/engine_mount.toml";

/// `compare --model model --force-scale 1 --measured record`: its responses (exit 0 asserted).
fn compared(model: &Path, record: &Path, out: &Path) -> Vec<serde_json::Value> {
    let c = bin()
        .arg("compare")
        .arg("--model")
        .arg(model)
        .args(["--force-scale", "1", "--measured"])
        .arg(record)
        .arg("--json")
        .arg(out)
        .output()
        .unwrap();
    assert_eq!(c.status.code(), Some(0), "{}", String::from_utf8_lossy(&c.stderr));
    json(out)["comparison"]["responses"].as_array().unwrap().clone()
}

#[test]
fn a_stepped_record_compares_to_itself_lies_on_the_level_set_and_jumps_at_the_fold() {
    let (csv, sweep_json, cmp_json) = (tmp("stepped.csv"), tmp("sweep.json"), tmp("cmp.json"));
    let out = bin()
        .args(["sweep", "--model", MODEL, "--force-scale", "1", "--from", "4", "--to", "12", "--step-hz", "0.05"])
        .arg("--stepped-csv")
        .arg(&csv)
        .arg("--json")
        .arg(&sweep_json)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let sweep = json(&sweep_json);
    let grid = &sweep["stepped_grid"];
    assert_eq!(grid["steps_per_sweep"], 161);
    assert_eq!(grid["unsolved_steps"], 0, "{grid}");
    let rows = read_csv(&csv);
    assert_eq!((rows["up"].len(), rows["down"].len()), (161, 161));
    assert_eq!((rows["up"][0].0, rows["up"][3].0, rows["up"][160].0), (4.0, 4.15, 12.0));

    // compare on the sweep's own record: the same prediction, to round-off.
    let responses = compared(Path::new(MODEL), &csv, &cmp_json);
    assert_eq!(responses.len(), 2 * grid["columns"].as_array().unwrap().len(), "every column, up and down");
    for r in &responses {
        assert_eq!(r["points"], 161, "{r}");
        assert!(r["rms_db"].as_f64().unwrap() < 1e-9, "{r}");
    }

    // Every step on the level set G(w, X) = F at its own frequency, both sweeps.
    let model = mountfrf::app::model_file::load_model(Path::new(MODEL), None).unwrap();
    let force = model.first_force_n;
    for (dir, steps) in &rows {
        for (f, v) in steps {
            let g = mountfrf::solve::linear::level_function(
                &model.system,
                2.0 * std::f64::consts::PI * f,
                v["lower_pp_mm"] * 1e-3,
            );
            assert!((g / force - 1.0).abs() < 1e-8, "{dir} {f} Hz: G = {g}, F = {force}");
        }
    }

    // The up sweep jumps once, between the two steps around the fold the sweep located.
    let up_jumps: Vec<&serde_json::Value> =
        grid["jumps"].as_array().unwrap().iter().filter(|j| j["sweep"] == "up").collect();
    assert_eq!(up_jumps.len(), 1, "{grid}");
    let fold = up_jumps[0]["freq_hz"].as_f64().unwrap();
    let located = sweep["turning_points"].as_array().unwrap().iter().map(|t| t["freq_hz"].as_f64().unwrap());
    assert!(located.clone().any(|t| (t - fold).abs() < 1e-6 * fold), "{fold} among {:?}", located.collect::<Vec<_>>());
    let up = &rows["up"];
    let change = |i: usize| 20.0 * (up[i + 1].1["lower_pp_mm"] / up[i].1["lower_pp_mm"]).log10();
    let biggest = (0..up.len() - 1).max_by(|&a, &b| change(a).abs().total_cmp(&change(b).abs())).unwrap();
    assert!(
        up[biggest].0 <= fold && fold < up[biggest + 1].0,
        "jump between {} and {} Hz, fold at {fold}",
        up[biggest].0,
        up[biggest + 1].0
    );
    assert!(change(biggest) < -6.0, "a jump down of {} dB", change(biggest));
    let from = up_jumps[0]["from_x_pp_mm"].as_f64().unwrap();
    assert!(up[biggest].1["lower_pp_mm"] <= from * (1.0 + 1e-9) && up[biggest + 1].1["lower_pp_mm"] < from);
}

#[test]
fn system_b_on_a_fine_grid_lies_on_the_level_set() {
    let (csv, json_path) = (tmp("b.csv"), tmp("b.json"));
    let out = bin()
        .args(["sweep", "--model", "data/models/system_b.toml", "--x-max", "2.5", "--step-hz", "0.1"])
        .arg("--stepped-csv")
        .arg(&csv)
        .arg("--json")
        .arg(&json_path)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let v = json(&json_path);
    let force = v["force_n"].as_f64().unwrap();
    let model = mountfrf::app::model_file::load_model(Path::new("data/models/system_b.toml"), None).unwrap();
    let rows = read_csv(&csv);
    assert_eq!((rows["up"].len(), rows["down"].len()), (496, 496));
    for (dir, steps) in &rows {
        for (f, v) in steps {
            let g = mountfrf::solve::linear::level_function(
                &model.system,
                2.0 * std::f64::consts::PI * f,
                v["mount_pp_mm"] * 1e-3,
            );
            assert!((g / force - 1.0).abs() < 1e-8, "{dir} {f} Hz: G = {g}, F = {force}");
        }
    }
}

#[test]
fn a_bad_step_is_exit_2_naming_the_flag() {
    for (which, step) in [("a", "0"), ("b", "-0.1"), ("b", "NaN"), ("b", "1e-6"), ("b", "100")] {
        let started = std::time::Instant::now();
        let out = bin().args(["sweep", "--system", which, "--x-max", "1.5", "--step-hz", step]).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{step}: {stderr}");
        assert!(stderr.contains("--step-hz"), "{step}: {stderr}");
        assert!(started.elapsed().as_secs_f64() < 5.0, "{step}: refused before the sweep");
    }
    let out = bin()
        .args(["sweep", "--model", MODEL, "--force-scale", "1", "--step-hz", "0", "--from", "4", "--to", "12"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--step-hz"));
    let out = bin().args(["sweep", "--system", "b", "--x-max", "1.5", "--stepped-csv", "x.csv"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "--stepped-csv needs --step-hz");
}

#[test]
fn a_mount_named_with_a_comma_and_quotes_is_one_column_written_and_read_back() {
    // The rig's model with its mount renamed: the name becomes column names of both CSVs.
    let text = std::fs::read_to_string(MODEL).unwrap().replace("\"lower\"", "\"lower, \\\"front\\\"\"");
    assert!(text.contains("name = \"lower, \\\"front\\\"\""), "renamed");
    let model = tmp("comma.toml");
    std::fs::write(&model, text).unwrap();
    let (csv, stepped, cmp_json) = (tmp("comma_sweep.csv"), tmp("comma_stepped.csv"), tmp("comma_cmp.json"));
    let out = bin()
        .arg("sweep")
        .arg("--model")
        .arg(&model)
        .args(["--force-scale", "1", "--from", "4", "--to", "12", "--step-hz", "0.1", "--csv"])
        .arg(&csv)
        .arg("--stepped-csv")
        .arg(&stepped)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    // Every row of the sweep's CSV has the header's cells, one of them the mount's amplitude.
    let mut reader = csv::ReaderBuilder::new().from_path(&csv).unwrap();
    let header = reader.headers().unwrap().clone();
    assert!(header.iter().any(|h| h == "lower, \"front\"_pp_mm"), "{header:?}");
    let mut rows = 0;
    for r in reader.records() {
        assert_eq!(r.unwrap().len(), header.len());
        rows += 1;
    }
    assert!(rows > 50, "{rows} rows");
    // The stepped record reads back as the rig record it is: the same prediction.
    let responses = compared(&model, &stepped, &cmp_json);
    assert!(!responses.is_empty());
    for r in &responses {
        assert_eq!(r["points"], 81, "{r}");
        assert!(r["rms_db"].as_f64().unwrap() < 1e-9, "{r}");
    }
}
