//! `compare` and `calibrate` on records that `sweep --stepped-csv` made from a model with known
//! parameters: a record without a `direction` column (one steady response per frequency), a
//! several-mount model, a 6-DOF model with a rotation (mrad) and a transmitted force column,
//! each perturbed by a known factor on one column; and a calibration's recording read back
//! (Ctrl-C in `calibrate`: tests/rig_interrupt.rs, alone in its binary so that its timing is its own).

use std::path::Path;

mod rig_support;
use rig_support::*;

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
            run(calibrate_rig(&record).arg("--json").arg(&out));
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
    // The model's current prediction over the record, once per iteration, for each column.
    for column in ["lower_pp_mm", "lower_n"] {
        let lines = iteration_values(&rrd, &format!("/calibration/fit/{column}/model_up"), "strips");
        assert_eq!(lines.iter().map(|t| t.0).collect::<Vec<_>>(), (0..=iterations).collect::<Vec<_>>(), "{column}");
    }
    // The JSON is read back to within an ulp or so.
    for ((i, a), (j, b)) in logged.iter().zip(&history) {
        assert!(i == j && (a - b).abs() <= 1e-14 * b.abs(), "iteration {i}: {a} in the recording, {b} in the JSON");
    }
}
