//! `compare` and `calibrate` on records that `sweep --stepped-csv` made from a model with known
//! parameters: a record without a `direction` column (one steady response per frequency), a
//! several-mount model, a 6-DOF model with a rotation (mrad) and a transmitted force column,
//! each perturbed by a known factor on one column; Ctrl-C in `calibrate`; and a calibration's
//! recording read back.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mountfrf"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mountfrf_rig_records_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn run(c: &mut Command) -> String {
    let out = c.output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    String::from_utf8_lossy(&out.stdout).to_string() + &stderr
}

/// `sweep --model MODEL --force-scale 1 [band] --step-hz DF --stepped-csv`: the record's path
/// (the sweep's JSON beside it, `.json`).
fn stepped_record(model: &Path, band: &[&str], step: &str, name: &str) -> PathBuf {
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
fn perturbed(csv: &Path, column: &str, factor: f64, name: &str) -> PathBuf {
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
fn compare(model: &Path, record: &Path, name: &str) -> serde_json::Value {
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
fn assert_rms(c: &serde_json::Value, perturbed: &[(&str, f64)]) {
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
fn edited(text: &str, from: &str, to: &str, name: &str) -> PathBuf {
    assert_eq!(text.matches(from).count(), 1, "{from}");
    let path = tmp(name);
    std::fs::write(&path, text.replace(from, to)).unwrap();
    path
}

const RIG: &str = "data/rig/engine_mount.toml";

/// data/rig's model with the rig's true values (the record's header says which).
fn rig_truth() -> PathBuf {
    let text = std::fs::read_to_string(RIG).unwrap();
    let t = edited(&text, "mass_kg = 156.0", "mass_kg = 120.0", "truth0.toml");
    let t = edited(&std::fs::read_to_string(t).unwrap(), "2.6e4]", "2.0e4]", "truth1.toml");
    edited(&std::fs::read_to_string(t).unwrap(), "c_n_s_per_m = 210.0", "c_n_s_per_m = 300.0", "truth.toml")
}

#[test]
fn a_record_without_directions_is_compared_and_calibrated_and_says_which_branch() {
    let truth = rig_truth();
    let stepped = stepped_record(&truth, &["--from", "4", "--to", "12"], "0.05", "rig_truth.csv");
    // One steady response per frequency: the up sweep's rows, upward, and the down sweep's,
    // downward, each without the direction column.
    let text = std::fs::read_to_string(&stepped).unwrap();
    let rows: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).collect();
    let strip = |l: &str| {
        let mut c: Vec<&str> = l.split(',').collect();
        c.remove(1);
        c.join(",")
    };
    for (dir, expect) in [("up", "the largest"), ("down", "the smallest")] {
        let mut steady = strip(rows[0]) + "\n";
        for l in rows.iter().filter(|l| l.split(',').nth(1) == Some(dir)) {
            steady += &(strip(l) + "\n");
        }
        let record = tmp(&format!("steady_{dir}.csv"));
        std::fs::write(&record, steady).unwrap();
        let c = compare(&truth, &record, &format!("steady_{dir}.json"));
        assert_rms(&c, &[]);
        assert!(c["responses"].as_array().unwrap().iter().all(|r| r["direction"] == "steady"));
        // Between the two folds three responses: which one the model is on, on the steps
        // between the folds the sweep located.
        let m = c["multivalued"].as_array().unwrap();
        assert_eq!(m.len(), 1, "{m:?}");
        assert_eq!((m[0]["responses"].as_u64(), m[0]["branch"].as_str()), (Some(3), Some(expect)), "{m:?}");
        let ends = [m[0]["from_hz"].as_f64().unwrap(), m[0]["to_hz"].as_f64().unwrap()];
        let (lo, hi) = (ends[0].min(ends[1]), ends[0].max(ends[1]));
        let folds: Vec<f64> = json(&stepped.with_extension("json"))["turning_points"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t["freq_hz"].as_f64().unwrap())
            .collect();
        let (f_lo, f_hi) =
            (folds.iter().copied().fold(f64::INFINITY, f64::min), folds.iter().copied().fold(0.0, f64::max));
        assert!(f_lo <= lo && lo < f_lo + 0.05 && f_hi - 0.05 < hi && hi <= f_hi, "{lo} .. {hi}, folds {folds:?}");
        assert!(c["notes"].as_array().unwrap().iter().any(|n| n.as_str().unwrap().contains(expect)));
        if dir == "up" {
            // Calibrated from the catalogue values (30 % off) on the steady record alone.
            let out = tmp("steady_cal.json");
            run(bin()
                .args(["calibrate", "--model", RIG, "--force-scale", "1", "--measured"])
                .arg(&record)
                .args([
                    "--free",
                    "body.engine.mass_kg",
                    "--free",
                    "mount.lower.c_n_s_per_m",
                    "--free",
                    "mount.lower.k_n_per_m[2]=0:",
                ])
                .arg("--json")
                .arg(&out));
            let v = json(&out);
            assert_eq!(v["converged"], true);
            for (p, t) in v["parameters"].as_array().unwrap().iter().zip([120.0, 300.0, 2.0e4]) {
                let value = p["value"].as_f64().unwrap();
                assert!(((value - t) / t).abs() < 1e-4, "{}: {value} vs {t}", p["path"]);
            }
            assert!(v["comparison"]["multivalued"][0]["branch"] == "the largest");
        }
    }
}

#[test]
fn a_two_mount_record_and_a_six_dof_record_compare_to_the_factor_they_were_perturbed_by() {
    let chain = Path::new("data/models/two_mass_chain_hardening.toml");
    let record = stepped_record(chain, &["--from", "4", "--to", "20"], "0.1", "chain.csv");
    let header = std::fs::read_to_string(&record).unwrap();
    assert!(header.contains(",lower_pp_mm,lower_n,upper_pp_mm,upper_n,"), "both mounts' columns");
    let c0 = compare(chain, &record, "chain0.json");
    assert_rms(&c0, &[]);
    let off = perturbed(&record, "upper_pp_mm", 1.12, "chain_upper.csv");
    let c = compare(chain, &off, "chain1.json");
    assert_rms(&c, &[("upper_pp_mm", 1.12)]);
    // A factor on a column that is not the jump column leaves the record's jumps as they were.
    assert_eq!(c["jump_column"], "lower_pp_mm");
    assert!(!c["measured_jumps"].as_array().unwrap().is_empty());
    assert_eq!(c["measured_jumps"], c0["measured_jumps"]);

    let pt = Path::new("data/models/powertrain_3d.toml");
    let record = stepped_record(pt, &[], "0.25", "pt.csv");
    let off = perturbed(&record, "powertrain.ry_pp_mrad", 1.25, "pt_ry.csv");
    let off = perturbed(&off, "engine.w_n", 0.8, "pt_ry_w.csv");
    let c = compare(pt, &off, "pt.json");
    assert_rms(&c, &[("powertrain.ry_pp_mrad", 1.25), ("engine.w_n", 0.8)]);
    let units: Vec<&str> = c["responses"].as_array().unwrap().iter().map(|r| r["unit"].as_str().unwrap()).collect();
    assert!(units.contains(&"mrad") && units.contains(&"N") && units.contains(&"mm"), "{units:?}");
}

#[test]
fn calibrate_recovers_a_mass_of_the_two_mount_chain_from_20_percent_off() {
    let chain = Path::new("data/models/two_mass_chain_hardening.toml");
    let record = stepped_record(chain, &["--from", "4", "--to", "20"], "0.1", "chain_truth.csv");
    let text = std::fs::read_to_string(chain).unwrap();
    let start = edited(&text, "mass_kg = 2.0", "mass_kg = 2.4", "chain_off.toml");
    let out = tmp("chain_cal.json");
    run(bin()
        .args(["calibrate", "--force-scale", "1", "--free", "body.inner.mass_kg", "--model"])
        .arg(&start)
        .arg("--measured")
        .arg(&record)
        .arg("--json")
        .arg(&out));
    let v = json(&out);
    assert_eq!(v["converged"], true);
    let p = &v["parameters"][0];
    assert_eq!((p["path"].as_str(), p["start"].as_f64()), (Some("body.inner.mass_kg"), Some(2.4)));
    let value = p["value"].as_f64().unwrap();
    assert!((value - 2.0).abs() < 1e-6, "{value}");
    assert!(v["residual_rms_db"].as_f64().unwrap() < 1e-4);
}

/// `(iteration, residual_rms_db)` of the `calibration_iteration` timeline of a recording.
fn residual_history(rrd: &Path) -> Vec<(i64, f64)> {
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
            if chunk.entity_path().to_string() != "/calibration/residual_rms_db" {
                continue;
            }
            let component = chunk.components_identifiers().find(|c| c.as_str().ends_with("scalars")).unwrap();
            let values: Vec<f64> = chunk.iter_slices::<f64>(component).flat_map(|s| s.to_vec()).collect();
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

#[test]
fn the_recording_has_every_iteration_with_the_jsons_residuals() {
    let (out, rrd) = (tmp("rec_cal.json"), tmp("rec_cal.rrd"));
    run(bin()
        .args(["calibrate", "--model", RIG, "--force-scale", "1", "--measured", "data/rig/record.csv"])
        .args(["--free", "body.engine.mass_kg", "--free", "mount.lower.c_n_s_per_m"])
        .arg("--json")
        .arg(&out)
        .arg("--save")
        .arg(&rrd));
    let v = json(&out);
    let iterations = v["iterations"].as_i64().unwrap();
    let history: Vec<(i64, f64)> = v["calibration"]["history"]
        .as_array()
        .unwrap()
        .iter()
        .map(|h| (h["iteration"].as_i64().unwrap(), h["residual_rms_db"].as_f64().unwrap()))
        .collect();
    assert!(iterations >= 2);
    // Iteration 0 is the start, then one entry per iteration.
    assert_eq!(history.len() as i64, iterations + 1);
    let logged = residual_history(&rrd);
    assert_eq!(logged.iter().map(|t| t.0).collect::<Vec<_>>(), (0..=iterations).collect::<Vec<_>>());
    // The JSON is read back to within an ulp or so.
    for ((i, a), (j, b)) in logged.iter().zip(&history) {
        assert!(i == j && (a - b).abs() <= 1e-14 * b.abs(), "iteration {i}: {a} in the recording, {b} in the JSON");
    }
}

#[test]
fn ctrl_c_in_calibrate_keeps_the_best_point_and_exits_130() {
    // A fine record (8002 steps) so that an iteration takes a few tenths of a second.
    let record = stepped_record(&rig_truth(), &["--from", "4", "--to", "12"], "0.002", "fine.csv");
    let (out, model, rrd) = (tmp("int.json"), tmp("int.toml"), tmp("int.rrd"));
    let mut child = bin()
        .args(["calibrate", "--model", RIG, "--force-scale", "1", "--measured"])
        .arg(&record)
        .args([
            "--free",
            "body.engine.mass_kg",
            "--free",
            "mount.lower.c_n_s_per_m",
            "--free",
            "mount.lower.k_n_per_m[2]=0:",
        ])
        .arg("--json")
        .arg(&out)
        .arg("--out-model")
        .arg(&model)
        .arg("--save")
        .arg(&rrd)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    for line in lines.by_ref() {
        if line.unwrap().starts_with("  iteration   2:") {
            break;
        }
    }
    let sent = std::time::Instant::now();
    assert!(Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap().success());
    let rest: Vec<String> = lines.map_while(Result::ok).collect();
    let status = child.wait().unwrap();
    let seconds = sent.elapsed().as_secs_f64();
    assert_eq!(status.code(), Some(130), "{}", rest.join("\n"));
    assert!(seconds < 1.0, "stopped {seconds} s after Ctrl-C");
    let v = json(&out);
    assert_eq!((v["interrupted"].as_bool(), v["converged"].as_bool()), (Some(true), Some(false)));
    let iterations = v["iterations"].as_i64().unwrap();
    assert!((2..30).contains(&iterations), "{iterations}: the full run takes about 35");
    // The best point: below the start, the last iteration's, and in the model file written.
    let cal = &v["calibration"];
    assert!(cal["residual_rms_db"].as_f64().unwrap() < cal["start_residual_rms_db"].as_f64().unwrap());
    let last = cal["history"].as_array().unwrap().last().unwrap().clone();
    assert_eq!(last["iteration"].as_i64(), Some(iterations));
    let text = std::fs::read_to_string(&model).unwrap();
    for (i, p) in v["parameters"].as_array().unwrap().iter().enumerate() {
        let value = p["value"].as_f64().unwrap();
        assert_eq!(last["values"][i].as_f64(), Some(value));
        assert_eq!(mountfrf::app::rig_record::get_number(&text, p["path"].as_str().unwrap()), Ok(value));
    }
    // The recording is complete (renamed from its partial file) with the iterations so far.
    assert!(!rrd.with_extension("rrd.partial").exists());
    assert_eq!(residual_history(&rrd).len() as i64, iterations + 1);
}
