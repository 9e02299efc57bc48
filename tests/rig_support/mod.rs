//! Helpers of tests/rig_records.rs and tests/rig_interrupt.rs: the binary, records made by
//! `sweep --stepped-csv`, perturbed and compared, the rig's true model, and a recording's
//! calibration timeline read back.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

pub fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mountfrf"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

pub fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mountfrf_rig_records_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

pub fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

pub fn run(c: &mut Command) -> String {
    let out = c.output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    String::from_utf8_lossy(&out.stdout).to_string() + &stderr
}

/// `sweep --model MODEL --force-scale 1 [band] --step-hz DF --stepped-csv`: the record's path
/// (the sweep's JSON beside it, `.json`).
pub fn stepped_record(model: &Path, band: &[&str], step: &str, name: &str) -> PathBuf {
    let csv = tmp(name);
    run(bin()
        .args(["sweep", "--force-scale", "1", "--step-hz", step])
        .arg("--model")
        .arg(model)
        .args(band)
        .arg("--stepped-csv")
        .arg(&csv)
        .arg("--json")
        .arg(csv.with_extension("json")));
    csv
}

/// The record's text with `column` multiplied by `factor` (every row that has it).
pub fn perturbed(csv: &Path, column: &str, factor: f64, name: &str) -> PathBuf {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut index = None;
    let mut out = String::new();
    for line in text.lines() {
        if line.starts_with('#') {
            out.push_str(line);
        } else if index.is_none() {
            index = Some(line.split(',').position(|h| h == column).unwrap_or_else(|| panic!("{column} in {line}")));
            out.push_str(line);
        } else {
            let mut cells: Vec<String> = line.split(',').map(str::to_string).collect();
            let i = index.unwrap();
            if !cells[i].is_empty() {
                cells[i] = format!("{:e}", cells[i].parse::<f64>().unwrap() * factor);
            }
            out.push_str(&cells.join(","));
        }
        out.push('\n');
    }
    let path = tmp(name);
    std::fs::write(&path, out).unwrap();
    path
}

/// `compare --model MODEL --force-scale 1 --measured R`: the JSON's `comparison`.
pub fn compare(model: &Path, record: &Path, name: &str) -> serde_json::Value {
    let out = tmp(name);
    run(bin()
        .args(["compare", "--force-scale", "1", "--model"])
        .arg(model)
        .arg("--measured")
        .arg(record)
        .arg("--json")
        .arg(&out));
    json(&out)["comparison"].clone()
}

/// Every response's RMS is `20 log10 (1 / factor)` in size on the perturbed columns, 0 elsewhere.
pub fn assert_rms(c: &serde_json::Value, perturbed: &[(&str, f64)]) {
    let responses = c["responses"].as_array().unwrap();
    assert!(!responses.is_empty());
    for r in responses {
        let name = r["name"].as_str().unwrap();
        let expect = perturbed.iter().find(|(n, _)| *n == name).map_or(0.0, |(_, f)| 20.0 * f64::log10(*f));
        let rms = r["rms_db"].as_f64().unwrap();
        assert!((rms - expect.abs()).abs() < 1e-9, "{name} {}: {rms} dB, expected {expect}", r["direction"]);
    }
}

/// The model file `text` with `from` replaced by `to` (once), written to `name`.
pub fn edited(text: &str, from: &str, to: &str, name: &str) -> PathBuf {
    assert_eq!(text.matches(from).count(), 1, "{from}");
    let path = tmp(name);
    std::fs::write(&path, text.replace(from, to)).unwrap();
    path
}

pub const RIG: &str = "data/rig/engine_mount.toml";

/// `calibrate` of data/rig's model (the catalogue values) on `record`, its mass, damping and
/// hardening free.
pub fn calibrate_rig(record: &Path) -> Command {
    let mut c = bin();
    c.args(["calibrate", "--model", RIG, "--force-scale", "1", "--measured"]).arg(record);
    for free in ["body.engine.mass_kg", "mount.lower.c_n_s_per_m", "mount.lower.k_n_per_m[2]=0:"] {
        c.args(["--free", free]);
    }
    c
}

/// data/rig's model with the rig's true values (the record's header says which).
pub fn rig_truth() -> PathBuf {
    let text = std::fs::read_to_string(RIG).unwrap();
    let t = edited(&text, "mass_kg = 156.0", "mass_kg = 120.0", "truth0.toml");
    let t = edited(&std::fs::read_to_string(t).unwrap(), "2.6e4]", "2.0e4]", "truth1.toml");
    edited(&std::fs::read_to_string(t).unwrap(), "c_n_s_per_m = 210.0", "c_n_s_per_m = 300.0", "truth.toml")
}

/// `(iteration, residual_rms_db)` of the `calibration_iteration` timeline of a recording.
pub fn residual_history(rrd: &Path) -> Vec<(i64, f64)> {
    iteration_values(rrd, "/calibration/residual_rms_db", "scalars")
}

/// `(iteration, first value)` of each row of `entity`'s `component` (`scalars`, `strips`) on the
/// `calibration_iteration` timeline of a recording.
pub fn iteration_values(rrd: &Path, entity: &str, component: &str) -> Vec<(i64, f64)> {
    use rerun::dataframe::external::re_chunk_store::{ChunkStore, ChunkStoreConfig};
    use rerun::external::re_log_types::StoreKind;
    let stores =
        ChunkStore::handle_from_rrd_reader(&ChunkStoreConfig::DEFAULT, std::fs::File::open(rrd).unwrap()).unwrap();
    let mut out = Vec::new();
    for (id, store) in stores {
        if id.kind() == StoreKind::Blueprint {
            continue;
        }
        for chunk in store.read().iter_physical_chunks() {
            if chunk.entity_path().to_string() != entity {
                continue;
            }
            let Some(id) = chunk.components_identifiers().find(|c| c.as_str().ends_with(component)) else { continue };
            let values: Vec<f64> = if component == "scalars" {
                chunk.iter_slices::<f64>(id).flat_map(|s| s.to_vec()).collect()
            } else {
                vec![f64::NAN; chunk.num_rows()]
            };
            let times = chunk
                .timelines()
                .iter()
                .find(|(n, _)| n.as_str() == "calibration_iteration")
                .map(|(_, c)| c.times_raw().to_vec())
                .unwrap();
            out.extend(times.into_iter().zip(values));
        }
    }
    out.sort_by_key(|t| t.0);
    out
}
