//! `sweep` says where a mount works outside its table's amplitudes: a note per mount with the
//! band, and JSON `mounts_beyond_data_range` from the connected branch's points.

use std::process::Command;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_mountfrf")
}

#[test]
fn a_small_force_puts_the_mount_below_its_data_and_says_where() {
    let json = std::env::temp_dir().join(format!("mountfrf-data-range-{}.json", std::process::id()));
    let out =
        Command::new(bin()).args(["sweep", "--system", "a", "--force", "2", "--json"]).arg(&json).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let list = doc["mounts_beyond_data_range"].as_array().expect("the list is in the JSON");
    assert!(!list.is_empty(), "{doc:#}");
    let lo = list[0]["data_range_pp_mm"][0].as_f64().unwrap();
    let x_max = doc["x_max_pp_mm"].as_f64().unwrap();
    assert!(x_max < lo, "this force keeps X below the data: {x_max} < {lo}");
    // The whole branch is below the data: one stretch over the band.
    assert_eq!(list.len(), 1, "{list:?}");
    assert!(list[0]["from_hz"].as_f64().unwrap() <= 0.5 + 1e-9 && list[0]["to_hz"].as_f64().unwrap() >= 50.0 - 1e-9);
    // The largest X among the branch's points, up to the exactly placed X_max.
    let top = list[0]["x_max_pp_mm"].as_f64().unwrap();
    assert!(top <= x_max * (1.0 + 1e-9) && top > 0.99 * x_max, "{top} against X_max {x_max}");
    let notes: Vec<String> = serde_json::from_value(doc["notes"].clone()).unwrap();
    assert_eq!(list[0]["mount"], "mount");
    assert!(
        notes.iter().any(|n| n.starts_with("the mount works outside") && n.contains("0.500 to 50.000 Hz")),
        "{notes:?}"
    );
    assert!(err.contains("works outside its table's amplitudes"), "{err}");
    std::fs::remove_file(&json).ok();
}
