//! Ctrl-C in `calibrate`, alone in its test binary so that its timing is its own: the run
//! stops within a second, keeps the best point, writes the JSON (`interrupted: true`), the
//! model file with the best values and the recording, and exits 130.

mod rig_support;
use rig_support::*;
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

#[test]
fn ctrl_c_in_calibrate_keeps_the_best_point_and_exits_130() {
    // A fine record (8002 steps) so that an iteration takes a few tenths of a second.
    let record = stepped_record(&rig_truth(), &["--from", "4", "--to", "12"], "0.002", "fine.csv");
    let (out, model, rrd) = (tmp("int.json"), tmp("int.toml"), tmp("int.rrd"));
    let mut child = calibrate_rig(&record)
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
        // (serde_json reads a float back to within an ulp)
        let written = mountfrf::app::rig_record::get_number(&text, p["path"].as_str().unwrap()).unwrap();
        assert!((written - value).abs() <= 1e-14 * value.abs(), "{written} in the model file, {value} in the JSON");
    }
    // The recording is complete (renamed from its partial file) with the iterations so far.
    assert!(!rrd.with_extension("rrd.partial").exists());
    assert_eq!(residual_history(&rrd).len() as i64, iterations + 1);
}
