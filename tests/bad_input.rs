//! Bad input, each case run through the binary: a malformed scenario, table or spectra file, a
//! non-physical value, a target beyond where the fit is physical. Every case must end with a
//! non-zero exit code and a message naming the file and the field (or line), never a panic.

use std::path::{Path, PathBuf};
use std::process::Command;

const BASE: &str = r#"id = "case"
title = "Case"

[model]
system = "b"
mount = "inertia-track"
order = 3
force_on = "engine"

[band]
from_hz = 0.5
to_hz = 50.0
points = 200

[[panel]]
id = "a"
title = "X"
kind = "nonlinear"
response = "x"
quantity = "amplitude"
x_max_pp_mm = [1.0]

[[panel]]
id = "b"
title = "Xe/Fe"
kind = "linear-frf"
response = "xe"
frozen_x_pp_mm = [1.0]
"#;

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("mountfrf-bad-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_mountfrf")).args(args).output().unwrap();
    (out.status.code(), format!("{}{}", String::from_utf8_lossy(&out.stderr), String::from_utf8_lossy(&out.stdout)))
}

fn check(name: &str, file: &Path, (code, text): (Option<i32>, String), expect: &[&str]) {
    assert!(code.is_some_and(|c| c != 0), "{name}: exit code {code:?}\n{text}");
    assert!(!text.contains("panicked"), "{name}: panicked\n{text}");
    let fname = file.file_name().unwrap().to_string_lossy();
    assert!(text.contains(&*fname), "{name}: the message does not name {fname}:\n{text}");
    for e in expect {
        assert!(text.contains(e), "{name}: expected `{e}` in:\n{text}");
    }
}

/// Scenario variants: (name, text, words the message must contain).
fn scenario_cases() -> Vec<(&'static str, String, Vec<&'static str>)> {
    let r = |from: &str, to: &str| {
        assert!(BASE.contains(from), "{from}");
        BASE.replacen(from, to, 1)
    };
    vec![
        ("toml syntax", r("id = \"case\"", "id = \"case"), vec!["line"]),
        ("wrong type: order", r("order = 3", "order = \"three\""), vec!["order"]),
        ("wrong type: list", r("x_max_pp_mm = [1.0]", "x_max_pp_mm = \"1.0\""), vec!["x_max_pp_mm"]),
        ("wrong type: band", r("from_hz = 0.5", "from_hz = \"low\""), vec!["from_hz"]),
        ("missing id", r("id = \"case\"\n", ""), vec!["id"]),
        ("missing title", r("title = \"Case\"\n", ""), vec!["title"]),
        ("missing kind", r("kind = \"nonlinear\"\n", ""), vec!["kind"]),
        ("missing panel", BASE[..BASE.find("[[panel]]").unwrap()].to_string(), vec!["panel"]),
        ("unknown top key", r("title = \"Case\"", "title = \"Case\"\ncolour = 1"), vec!["colour"]),
        (
            "unknown panel key",
            r("quantity = \"amplitude\"", "quantity = \"amplitude\"\nrespons = \"x\""),
            vec!["respons"],
        ),
        ("unknown model key", r("order = 3", "order = 3\nstiffnes = 1"), vec!["stiffnes"]),
        ("unknown enum", r("mount = \"inertia-track\"", "mount = \"rubber\""), vec!["rubber"]),
        ("unknown system", r("system = \"b\"", "system = \"c\""), vec!["system"]),
        ("unknown response", r("response = \"x\"", "response = \"xq\""), vec!["response", "xq"]),
        ("unknown quantity", r("quantity = \"amplitude\"", "quantity = \"loudness\""), vec!["loudness"]),
        ("nan target", r("x_max_pp_mm = [1.0]", "x_max_pp_mm = [nan]"), vec!["x_max_pp_mm", "NaN"]),
        ("negative target", r("x_max_pp_mm = [1.0]", "x_max_pp_mm = [-1.0]"), vec!["x_max_pp_mm"]),
        ("empty targets", r("x_max_pp_mm = [1.0]", "x_max_pp_mm = []"), vec!["x_max_pp_mm"]),
        (
            "both targets and forces",
            r("x_max_pp_mm = [1.0]", "x_max_pp_mm = [1.0]\nforce_n = [100.0]"),
            vec!["x_max_pp_mm"],
        ),
        ("nan band", r("from_hz = 0.5", "from_hz = nan"), vec!["from_hz"]),
        ("band reversed", r("from_hz = 0.5\nto_hz = 50.0", "from_hz = 50.0\nto_hz = 0.5"), vec!["band", "low to high"]),
        ("zero frequency", r("from_hz = 0.5", "from_hz = 0.0"), vec!["from_hz"]),
        ("too few points", r("points = 200", "points = 1"), vec!["points"]),
        ("negative mass", r("order = 3", "order = 3\nm_e_kg = -120.0"), vec!["m_e_kg"]),
        ("nan chassis stiffness", r("order = 3", "order = 3\nk_c_n_per_m = nan"), vec!["k_c_n_per_m"]),
        ("order zero", r("order = 3", "order = 0"), vec!["order"]),
        (
            "order higher than the data allow",
            r("mount = \"inertia-track\"\norder = 3", "mount = \"free-decoupler\"\norder = 5"),
            vec!["order", "at most 4"],
        ),
        ("target where k_u <= 0", r("x_max_pp_mm = [1.0]", "x_max_pp_mm = [4.5]"), vec!["x_max_pp_mm", "k_u(X) <= 0"]),
        ("duplicate panel id", r("id = \"b\"", "id = \"a\""), vec!["id"]),
        ("bad id", r("id = \"case\"", "id = \"ca/se\""), vec!["id"]),
        ("missing table file", r("order = 3", "order = 3\ntable = \"no_such.toml\""), vec!["no_such.toml"]),
        ("linear panel without amplitudes", r("frozen_x_pp_mm = [1.0]", "frozen_x_pp_mm = []"), vec!["frozen_x_pp_mm"]),
        (
            "stepped sine of another response",
            r("kind = \"nonlinear\"\nresponse = \"x\"", "kind = \"stepped\"\nresponse = \"xe\""),
            vec!["response", "stepped-sine", "`x`"],
        ),
        (
            "a study beside panels",
            format!("{BASE}[study]\nforce_n = 60.0\n[[study.vary]]\nfield = \"m_e_kg\"\nvalues = [100.0, 120.0]\n"),
            vec!["study", "[[panel]]", "2 panel(s)"],
        ),
        (
            "a model file beside system",
            r("system = \"b\"", "system = \"b\"\nfile = \"engine.toml\""),
            vec!["model.system", "engine.toml"],
        ),
        (
            "a model file beside a panel's own bodies",
            r("mount = \"inertia-track\"\norder = 3\nforce_on = \"engine\"\n", "file = \"engine.toml\"\n")
                .replacen("system = \"b\"\n", "", 1)
                .replacen("response = \"x\"", "response = \"x\"\nm_e_kg = 100.0", 1),
            vec!["panel[0] (a).model.m_e_kg", "engine.toml"],
        ),
    ]
}

#[test]
fn every_malformed_scenario_field_is_a_clear_error() {
    let d = dir();
    let cases = scenario_cases();
    for (i, (name, text, expect)) in cases.iter().enumerate() {
        let f = d.join(format!("scenario_{i}.toml"));
        std::fs::write(&f, text).unwrap();
        let out = d.join(format!("out_{i}"));
        let r = run(&["run", f.to_str().unwrap(), "--no-files", "--quiet", "--out", out.to_str().unwrap()]);
        assert_eq!(r.0, Some(2), "{name}: bad input exits with 2\n{}", r.1);
        check(name, &f, r, expect);
    }
    eprintln!("{} malformed scenarios tried", cases.len());
}

const TABLE: &str = include_str!("../data/inertia_track.toml");

#[test]
fn every_malformed_table_is_a_clear_error() {
    let d = dir();
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        ("negative stiffness", TABLE.replacen("[528,", "[-528,", 1), vec!["k_r_n_per_mm", "column 1"]),
        ("nan mass", TABLE.replacen("[46.3,", "[nan,", 1), vec!["m_ie_kg"]),
        ("ragged column", TABLE.replacen("281,   246]", "281]", 1), vec!["k_u_n_per_mm", "6 values"]),
        (
            "empty table",
            TABLE.replace(|c: char| c.is_ascii_digit() || c == '.', "").replace(", ", "").replace("[,", "["),
            vec!["x_pp_mm"],
        ),
        ("unknown key", TABLE.replacen("mount =", "colour = 2\nmount =", 1), vec!["colour"]),
        (
            "missing column",
            TABLE.lines().filter(|l| !l.starts_with("c_ie")).collect::<Vec<_>>().join("\n"),
            vec!["c_ie_n_s_per_m"],
        ),
        ("wrong mount", TABLE.replacen("\"inertia-track\"", "\"free-decoupler\"", 1), vec!["c_de_n_s_per_m"]),
        ("repeated amplitude", TABLE.replacen("0.5,", "0.3,", 1), vec!["twice"]),
    ];
    for (i, (name, text, expect)) in cases.iter().enumerate() {
        let f = d.join(format!("table_{i}.toml"));
        std::fs::write(&f, text).unwrap();
        let r = run(&["sweep", "--system", "a", "--x-max", "1.0", "--table", f.to_str().unwrap()]);
        assert_eq!(r.0, Some(2), "{name}\n{}", r.1);
        check(name, &f, r, expect);
        let s = d.join(format!("table_scenario_{i}.toml"));
        std::fs::write(&s, BASE.replacen("order = 3", &format!("order = 3\ntable = \"table_{i}.toml\""), 1)).unwrap();
        let r = run(&["run", s.to_str().unwrap(), "--no-files", "--quiet", "--out", d.join("o").to_str().unwrap()]);
        assert_eq!(r.0, Some(2), "{name} (scenario)\n{}", r.1);
        check(name, &f, r, expect);
    }
    eprintln!("{} malformed tables tried, each by `sweep --table` and by a scenario", cases.len());
}

#[test]
fn bad_cli_values_are_clear_errors() {
    for (args, expect) in [
        // Negative numbers reach the flag's own check (not clap's "unexpected argument").
        (vec!["sweep", "--system", "a", "--x-max", "-1"], "--x-max -1: give a positive amplitude"),
        (vec!["sweep", "--system", "a", "--force", "-5"], "--force -5: give a positive force"),
        (
            vec!["sweep", "--model", "data/models/engine_two_mounts.toml", "--force-scale", "-1"],
            "--force-scale -1: give a positive factor",
        ),
        (
            vec!["study", "--system", "a", "--force", "-5", "--vary", "m_e_kg=100,120"],
            "--force -5: give a positive force",
        ),
        (vec!["sweep", "--system", "a", "--x-max", "1", "--from", "-3"], "--from -3"),
        (vec!["sweep", "--system", "a", "--force", "nan"], "--force"),
        (vec!["sweep", "--system", "a", "--x-max", "1", "--from", "0"], "--from"),
        (vec!["sweep", "--system", "a", "--x-max", "1", "--from", "20", "--to", "20"], "--from"),
        (vec!["sweep", "--system", "a", "--x-max", "1", "--force-on", "chassis"], "system A has no chassis"),
        (vec!["sweep", "--system", "a", "--x-max", "1", "--order", "9"], "order"),
        (vec!["sweep", "--system", "a"], "--x-max"),
        (vec!["run", "/no/such/scenario.toml"], "/no/such/scenario.toml"),
    ] {
        let (code, text) = run(&args);
        assert!(code.is_some_and(|c| c != 0), "{args:?}: {code:?}");
        assert!(text.contains(expect) && !text.contains("panicked"), "{args:?}: expected `{expect}` in\n{text}");
    }
}

#[test]
fn a_sweep_into_the_non_physical_range_says_how_far_it_got() {
    let (code, text) = run(&["sweep", "--system", "a", "--force", "800"]);
    assert_eq!(code, Some(3), "{text}");
    assert!(text.contains("k_u(X) <= 0") && text.contains("largest force"), "{text}");
}
