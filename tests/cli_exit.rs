//! Exit codes and a reader that goes away, each through the real binary: 0 done, 1 a failure
//! that is nobody's input (a file that cannot be written, stdout full), 2 bad input, 3 an
//! incomplete result (a sweep that stops early, a target no force reaches); and a closed stdout
//! (`mountfrf sweep .. | head -3`) ends the run quietly with the status it would have had.

use std::process::{Command, Output, Stdio};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_mountfrf")
}

fn run(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(bin()).args(args).output().unwrap();
    (out.status.code(), format!("{}{}", String::from_utf8_lossy(&out.stderr), String::from_utf8_lossy(&out.stdout)))
}

/// Runs with stdout a pipe whose reading end is closed before the binary writes its first line
/// (a sweep computes for milliseconds before it prints).
fn run_with_stdout_closed(args: &[&str]) -> Output {
    let mut child = Command::new(bin()).args(args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    drop(child.stdout.take());
    child.wait_with_output().unwrap()
}

fn assert_quiet(what: &str, out: &Output, code: i32) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked") && !stderr.contains("Broken pipe"), "{what}: {stderr}");
    assert_eq!(out.status.code(), Some(code), "{what}: {stderr}");
}

#[test]
fn exit_0_when_done() {
    let (code, text) = run(&["sweep", "--system", "a", "--force", "100"]);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("reached the end of the band"), "{text}");
}

#[test]
fn exit_1_when_the_json_cannot_be_written() {
    let (code, text) = run(&["sweep", "--system", "a", "--force", "100", "--json", "/no/such/folder/case.json"]);
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains("cannot write /no/such/folder/case.json") && !text.contains("panicked"), "{text}");
}

#[test]
fn exit_1_when_stdout_is_full() {
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else {
        eprintln!("no /dev/full here: skipped");
        return;
    };
    let out = Command::new(bin()).arg("fit").stdout(full).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("cannot write the results to stdout") && !stderr.contains("panicked"), "{stderr}");
}

#[test]
fn exit_2_for_bad_input() {
    for args in [
        vec!["sweep", "--system", "a", "--force", "-5"],
        vec!["sweep", "--system", "a", "--x-max", "1", "--force-on", "chassis"],
        // Beyond where the order-3 fit of k_u is positive (4.015 mm p-p): the input's fault, as in a scenario.
        vec!["sweep", "--system", "a", "--x-max", "4.5"],
    ] {
        let (code, text) = run(&args);
        assert_eq!(code, Some(2), "{args:?}: {text}");
        assert!(!text.contains("panicked"), "{args:?}: {text}");
    }
    let (_, text) = run(&["sweep", "--system", "a", "--x-max", "4.5"]);
    assert!(text.contains("k_u(X) <= 0") && text.contains("4.015"), "{text}");
}

#[test]
fn exit_3_when_the_sweep_stops_early() {
    let (code, text) = run(&["sweep", "--system", "a", "--force", "800"]);
    assert_eq!(code, Some(3), "{text}");
    assert!(text.contains("largest force"), "{text}");
}

#[test]
fn exit_3_when_no_force_reaches_the_target() {
    // With the order-2 fit, X_max jumps past 2 mm p-p at about 292 N (from about 1.56 mm p-p).
    let args = [
        "sweep",
        "--system",
        "b",
        "--mount",
        "inertia-track",
        "--order",
        "2",
        "--force-on",
        "engine",
        "--x-max",
        "2.0",
    ];
    let (code, text) = run(&args);
    assert_eq!(code, Some(3), "{text}");
    assert!(text.contains("no force gives X_max = 2 mm p-p") && !text.contains("panicked"), "{text}");
}

#[test]
fn a_closed_stdout_ends_quietly_with_the_usual_status() {
    let out = run_with_stdout_closed(&["sweep", "--system", "a", "--force", "100"]);
    assert_quiet("sweep", &out, 0);
    let out = run_with_stdout_closed(&["sweep", "--system", "a", "--force", "800"]);
    assert_quiet("sweep stopping early", &out, 3);
    let out = run_with_stdout_closed(&["fit"]);
    assert_quiet("fit", &out, 0);
}

#[test]
fn a_closed_stdout_still_gets_the_files_written() {
    let dir = std::env::temp_dir().join(format!("mountfrf-cli-exit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let json = dir.join("case.json");
    let out = run_with_stdout_closed(&["sweep", "--system", "b", "--x-max", "1.0", "--json", json.to_str().unwrap()]);
    assert_quiet("sweep --json", &out, 0);
    let text = std::fs::read_to_string(&json).unwrap();
    assert!(text.contains("\"x_max_pp_mm\""), "{text}");
    let table = dir.join("est.params.toml");
    let spectra = concat!(env!("CARGO_MANIFEST_DIR"), "/data/synthetic_spectra_inertia_track.csv");
    let figures = dir.join("fit");
    let out = run_with_stdout_closed(&[
        "estimate",
        spectra,
        "--mount",
        "inertia-track",
        "--out",
        table.to_str().unwrap(),
        "--figures",
        figures.to_str().unwrap(),
    ]);
    assert_quiet("estimate", &out, 0);
    assert!(std::fs::read_to_string(&table).unwrap().contains("k_u"), "the parameter table is written");
    assert!(figures.is_dir(), "the fit figure is written");
    let _ = std::fs::remove_dir_all(&dir);
}

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("mountfrf-cli-exit-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn exit_2_when_an_output_would_overwrite_an_input() {
    let dir = scratch("inputs");
    let table = dir.join("it.toml");
    let table_text = include_str!("../data/inertia_track.toml");
    std::fs::write(&table, table_text).unwrap();
    let model = dir.join("engine.toml");
    let model_text = "name = \"engine\"\n[[body]]\nname = \"engine\"\nmass_kg = 120.0\n[[mount]]\nname = \"m\"\nbetween = [\"engine\", \"ground\"]\ntable = \"it.toml\"\n[[force]]\non = \"engine\"\namplitude_n = 100.0\n";
    std::fs::write(&model, model_text).unwrap();
    let (m, t) = (model.to_str().unwrap(), table.to_str().unwrap());
    // The same files by another spelling of their paths.
    let (m2, t2) = (
        format!("{}/./engine.toml", dir.display()),
        format!("{}/../{}/it.toml", dir.display(), dir.file_name().unwrap().to_string_lossy()),
    );
    for (args, path, what) in [
        (vec!["sweep", "--model", m, "--force-scale", "1", "--json", &m2], &m2, "the model file"),
        (vec!["sweep", "--model", m, "--force-scale", "1", "--json", &t2], &t2, "a mount table of the model file"),
        (
            vec!["sweep", "--system", "a", "--table", t, "--force", "100", "--json", &t2],
            &t2,
            "the mount table of --table",
        ),
        (
            vec!["study", "--model", m, "--force-scale", "1", "--vary", "force_scale=1,2", "--json", &m2],
            &m2,
            "the model file",
        ),
        (
            vec!["study", "--system", "a", "--table", t, "--force", "100", "--vary", "m_e_kg=100", "--json", t],
            &t.to_string(),
            "the mount table of --table",
        ),
    ] {
        let (code, text) = run(&args);
        assert_eq!(code, Some(2), "{args:?}: {text}");
        assert!(text.contains(&format!("--json {path}: this is {what}")), "{args:?}: {text}");
        assert!(!text.contains("F = ") && !text.contains("maxima of X"), "computed before refusing: {text}");
    }
    assert_eq!(std::fs::read_to_string(&model).unwrap(), model_text);
    assert_eq!(std::fs::read_to_string(&table).unwrap(), table_text);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_output_that_cannot_be_written_is_found_before_computing() {
    let dir = scratch("outputs");
    let figures = dir.join("figures");
    std::fs::create_dir_all(figures.join("study.svg")).unwrap();
    let a_file = dir.join("a_file");
    std::fs::write(&a_file, "x").unwrap();
    let below_a_file = a_file.join("figures");
    let study = ["study", "--system", "a", "--force", "100", "--vary", "m_e_kg=100,120", "--quiet"];
    for (extra, code, needle) in [
        (
            vec!["sweep", "--system", "a", "--force", "100", "--json", "/no/such/folder/case.json"],
            1,
            "cannot write /no/such/folder/case.json".to_string(),
        ),
        (vec!["--json", "/no/such/folder/study.json"], 1, "cannot write /no/such/folder/study.json".to_string()),
        (
            vec!["--figures", figures.to_str().unwrap()],
            1,
            format!("cannot write {}", figures.join("study.svg").display()),
        ),
        (vec!["--figures", below_a_file.to_str().unwrap()], 2, format!("--figures {}", below_a_file.display())),
    ] {
        let args: Vec<&str> = if extra[0] == "sweep" {
            extra.clone()
        } else {
            study.iter().copied().chain(extra.iter().copied()).collect()
        };
        let (got, text) = run(&args);
        assert_eq!(got, Some(code), "{args:?}: {text}");
        assert!(text.contains(&needle) && !text.contains("panicked"), "{args:?}: {text}");
        assert!(!text.contains("F = ") && !text.contains("maxima of X"), "computed before failing: {text}");
    }
    // A path that can be written is left as it was found: no file where there was none (the
    // sweep is solved, and no force reaches the target).
    let json = dir.join("case.json");
    let json_arg = json.to_str().unwrap();
    let (got, text) = run(&["sweep", "--system", "b", "--order", "2", "--x-max", "2.0", "--json", json_arg]);
    assert_eq!(got, Some(3), "{text}");
    assert!(!json.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn exit_2_when_two_scenarios_share_an_id() {
    let dir = scratch("ids");
    let text = "id = \"same\"\ntitle = \"T\"\n[model]\nsystem = \"a\"\nmount = \"inertia-track\"\n[[panel]]\nid = \"a\"\ntitle = \"fits\"\nkind = \"fit-table\"\norders = [3]\n";
    let (one, two) = (dir.join("one.toml"), dir.join("two.toml"));
    std::fs::write(&one, text).unwrap();
    std::fs::write(&two, text).unwrap();
    let out = dir.join("out");
    let (code, msg) =
        run(&["run", one.to_str().unwrap(), two.to_str().unwrap(), "--quiet", "--out", out.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{msg}");
    assert!(msg.contains("two.toml") && msg.contains("one.toml") && msg.contains("`same`"), "{msg}");
    assert!(!out.exists(), "nothing is written");
    // Each alone runs.
    let (code, msg) = run(&["run", one.to_str().unwrap(), "--quiet", "--no-files", "--out", out.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{msg}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_recording_asked_of_a_system_sweep_is_refused_not_ignored() {
    let dir = std::env::temp_dir().join(format!("mountfrf_sys_save_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rrd = dir.join("b.rrd");
    let (code, text) = run(&["sweep", "--system", "b", "--force", "100", "--save", rrd.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("--save/--connect/--spawn") && text.contains("mountfrf run"), "{text}");
    assert!(!rrd.exists() && !dir.join("b.rrd.partial").exists());
    std::fs::remove_dir_all(&dir).ok();
}
