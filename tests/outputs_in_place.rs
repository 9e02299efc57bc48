//! Outputs are replaced whole: a run leaves no `.partial` recording or temporary file behind, a
//! run that computes nothing leaves an earlier recording as it was, and a run of a study has one
//! recording, the study's.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_mountfrf")
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mountfrf-inplace-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

fn leftovers(dir: &Path) -> Vec<String> {
    names(dir).into_iter().filter(|n| n.ends_with(".partial") || n.contains(".tmp-")).collect()
}

#[test]
fn a_run_replaces_its_files_and_leaves_no_partial_or_temporary_file() {
    let dir = temp_dir("run");
    std::fs::write(dir.join("fig4.rrd"), "an earlier recording").unwrap();
    std::fs::write(dir.join("fig4.json"), "an earlier table").unwrap();
    let out =
        Command::new(bin()).args(["run", "data/scenarios/fig4.toml", "--quiet", "--out"]).arg(&dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(leftovers(&dir), Vec::<String>::new(), "{:?}", names(&dir));
    let rrd = std::fs::read(dir.join("fig4.rrd")).unwrap();
    assert!(rrd.len() > 1000 && !rrd.starts_with(b"an earlier"), "the recording was replaced");
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("fig4.json")).unwrap()).unwrap();
    assert_eq!(json["id"], "fig4");
    assert!(names(&dir).iter().any(|n| n.ends_with(".svg")) && names(&dir).iter().any(|n| n.ends_with(".png")));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_run_that_computes_nothing_leaves_the_earlier_recording_and_says_its_error_once() {
    let dir = temp_dir("broken");
    let broken = dir.join("broken.toml");
    std::fs::write(
        &broken,
        "id = \"broken\"\ntitle = \"Broken\"\n[model]\nsystem = \"a\"\nmount = \"inertia-track\"\ntable = \"no_such_table.toml\"\n\
         [[panel]]\nid = \"a\"\ntitle = \"Xe\"\nkind = \"linear-frf\"\nresponse = \"xe\"\nfrozen_x_pp_mm = [1.0]\n",
    )
    .unwrap();
    std::fs::write(dir.join("broken.rrd"), "an earlier recording").unwrap();
    let out = Command::new(bin()).arg("run").arg(&broken).arg("--out").arg(&dir).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.matches("no_such_table.toml").count(), 1, "the error is printed once:\n{err}");
    assert_eq!(std::fs::read_to_string(dir.join("broken.rrd")).unwrap(), "an earlier recording");
    assert_eq!(leftovers(&dir), Vec::<String>::new());

    // Without an earlier one, no empty recording is left.
    std::fs::remove_file(dir.join("broken.rrd")).unwrap();
    let out = Command::new(bin()).arg("run").arg(&broken).arg("--out").arg(&dir).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(!names(&dir).iter().any(|n| n.contains(".rrd")), "{:?}", names(&dir));
    assert!(String::from_utf8_lossy(&out.stdout).contains("no recording"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_study_scenario_has_one_recording() {
    let dir = temp_dir("study");
    let scenario = dir.join("tiny_study.toml");
    std::fs::write(
        &scenario,
        "id = \"tiny_study\"\ntitle = \"Tiny\"\ncaption = \"two cases\"\n[model]\nsystem = \"a\"\nmount = \"inertia-track\"\n\
         [study]\nforce_n = 10.0\ncheck = \"residual\"\n[[study.vary]]\nfield = \"m_e_kg\"\nvalues = [100.0, 120.0]\n",
    )
    .unwrap();
    let out = Command::new(bin()).arg("run").arg(&scenario).arg("--quiet").arg("--out").arg(&dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rrds: Vec<String> = names(&dir).into_iter().filter(|n| n.contains(".rrd")).collect();
    assert_eq!(rrds, vec!["tiny_study_study.rrd".to_string()]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("tiny_study_study.rrd"));
    std::fs::remove_dir_all(&dir).ok();
}
