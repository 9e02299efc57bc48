//! Design studies: the engine mode softens with a heavier engine, a one-value study is the plain
//! sweep, malformed fields say what is wrong, and the thread count does not change the result.

use mountfrf::analysis::report::{analyse, Forcing};
use mountfrf::analysis::study::{Check, Study, StudyBase, StudyError, Vary};
use mountfrf::model::system::{Bodies, ForceOn, SystemKind};
use mountfrf::model::table::{paper_table, MountKind};
use mountfrf::solve::continuation::ContinuationSettings;

fn base(forcing: Forcing, check: Check) -> StudyBase {
    StudyBase {
        system: SystemKind::B,
        table: paper_table(MountKind::InertiaTrack),
        table_name: "data/inertia_track.toml".into(),
        order: 3,
        force_on: ForceOn::Engine,
        bodies: Bodies::default(),
        forcing,
        settings: ContinuationSettings::default(),
        check,
    }
}

fn study(forcing: Forcing, check: Check, vary: &[&str]) -> Result<Study, StudyError> {
    let vary = vary.iter().map(|v| Vary::parse(v)).collect::<Result<Vec<_>, _>>()?;
    Study::new(base(forcing, check), vary)
}

#[test]
fn a_heavier_engine_lowers_the_engine_mode_peak() {
    // At a small fixed force: the mount softens with amplitude, and at larger forces the lighter
    // engine's larger amplitude (softer mount) outweighs its smaller mass.
    let s = study(Forcing::ForceN(60.0), Check::LevelSet, &["m_e_kg=100:160:7"]).unwrap();
    let r = s.run(&|_| {});
    // The engine bouncing on the mount is the highest mode of system B.
    let peaks: Vec<f64> = r
        .cases
        .iter()
        .map(|c| {
            assert!(c.error.is_none() && c.completed, "{c:?}");
            assert!(c.agreement.as_ref().is_some_and(|a| a.within_tolerance), "{:?}", c.agreement);
            c.maxima.iter().map(|m| m.freq_hz).fold(0.0, f64::max)
        })
        .collect();
    eprintln!("engine mode peak frequencies (Hz) for m_e = 100..160 kg: {peaks:?}");
    assert!(peaks.windows(2).all(|w| w[1] < w[0]), "{peaks:?}");
    // Less than sqrt(100/160) = 0.79: the mount's dynamic stiffness rises with frequency.
    assert!(peaks[6] / peaks[0] < 0.98 && peaks[6] / peaks[0] > 0.79, "{peaks:?}");
}

#[test]
fn a_one_value_study_is_the_plain_sweep() {
    for forcing in [Forcing::XMaxPpMm(1.5), Forcing::ForceN(282.79)] {
        let s = study(forcing, Check::LevelSet, &["m_e_kg=120"]).unwrap();
        let r = s.run(&|_| {});
        let case = serde_json::to_value(&r.cases[0]).unwrap();
        let system = mountfrf::model::reference::system_b(3, ForceOn::Engine);
        let plain = analyse(&system, forcing, &ContinuationSettings::default(), None, serde_json::Value::Null).unwrap();
        let plain = serde_json::to_value(&plain.report).unwrap();
        for key in ["force_n", "x_max_pp_mm", "x_max_freq_hz", "maxima", "turning_points", "agreement"] {
            assert_eq!(case[key], plain[key], "{forcing:?}: {key}");
        }
        assert_eq!(case["values"], serde_json::json!({"m_e_kg": 120.0}));
    }
}

#[test]
fn malformed_study_fields_get_clear_errors() {
    let f = Forcing::ForceN(282.79);
    let msg = |forcing, v: &[&str]| study(forcing, Check::Residual, v).unwrap_err().to_string();
    for (forcing, vary, needle) in [
        (f, vec!["m_x_kg=1:2:3"], "unknown field `m_x_kg`"),
        (f, vec!["m_e_kg=100:160:0"], "zero steps"),
        (f, vec!["m_e_kg=-5,100"], "a mass must be positive"),
        (f, vec!["x_max_pp_mm=1,2"], "the force is given"),
        (Forcing::XMaxPpMm(1.5), vec!["force_n=1,2"], "X_max is the target"),
        (f, vec!["m_e_kg=100", "m_e_kg=120"], "varied twice"),
        (f, vec!["k_r.a1=1"], "coefficients a0 to a0"),
        (f, vec!["c_de.a0=1"], "no c_de"),
        (f, vec!["table.k_u_n_per_mm[9]=1"], "index 0 to"),
        (f, vec!["table.k_u_n_per_mm[0]=-1"], "not physical"),
        (f, vec!["m_e_kg=100:160:1000", "k_c_n_per_m=1e4:3e4:1001"], "more than 1000000 cases"),
    ] {
        let m = msg(forcing, &vary);
        assert!(m.contains(needle), "{vary:?}: {m}");
    }
}

#[test]
fn one_thread_and_many_give_the_same_json() {
    let s = study(Forcing::ForceN(282.79), Check::LevelSet, &["m_e_kg=100:160:4", "k_u.a1=-700:-600:3"]).unwrap();
    assert_eq!(s.len(), 12);
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap().install(|| s.run(&|_| {}));
    let many = rayon::ThreadPoolBuilder::new().build().unwrap().install(|| s.run(&|_| {}));
    let (a, b) = (serde_json::to_string(&one).unwrap(), serde_json::to_string(&many).unwrap());
    assert_eq!(a, b);
    assert_eq!(
        one.cases[4].values,
        serde_json::from_str::<serde_json::Map<_, _>>(r#"{"m_e_kg":120.0,"k_u.a1":-650.0}"#).unwrap()
    );
}

#[test]
fn mount_coefficients_and_table_entries_change_the_response() {
    let s = study(Forcing::ForceN(282.79), Check::Residual, &["table.k_u_n_per_mm[0]=700,760"]).unwrap();
    let r = s.run(&|_| {});
    assert!(r.cases.iter().all(|c| c.error.is_none() && c.agreement.as_ref().unwrap().within_tolerance));
    assert_ne!(r.cases[0].x_max_pp_mm, r.cases[1].x_max_pp_mm);
}

fn mountfrf(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_mountfrf")).args(args).output().unwrap()
}

#[test]
fn the_cli_names_the_flag_and_value_of_a_malformed_vary() {
    for (vary, needle) in [
        ("m_q_kg=1:2:3", "unknown field `m_q_kg`"),
        ("m_e_kg=100:160:0", "zero steps"),
        ("m_e_kg=1:x:3", "TO `x` is not a number"),
        ("m_c_kg=-270", "a mass must be positive"),
        ("x_max_pp_mm=1,2", "the force is given"),
    ] {
        let out = mountfrf(&["study", "--system", "b", "--force", "282.79", "--vary", vary, "--quiet"]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{vary}: {err}");
        assert!(err.contains(&format!("--vary `{vary}`")) && err.contains(needle), "{vary}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn the_cli_writes_every_case_as_json() {
    let path = std::env::temp_dir().join(format!("mountfrf-study-{}.json", std::process::id()));
    let out = mountfrf(&[
        "study",
        "--system",
        "b",
        "--force",
        "60",
        "--vary",
        "m_e_kg=100,160",
        "--vary",
        "k_c_n_per_m=log:1e4:4e4:2",
        "--json",
        path.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("4/4 cases"));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(v["inputs"]["vary"], serde_json::json!(["m_e_kg=100,160", "k_c_n_per_m=log:1e4:4e4:2"]));
    let cases = v["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 4);
    assert_eq!(cases[1]["values"], serde_json::json!({"m_e_kg": 100.0, "k_c_n_per_m": 4e4}));
    for c in cases {
        for key in ["force_n", "x_max_pp_mm", "maxima", "turning_points", "agreement"] {
            assert!(!c[key].is_null(), "{key}: {c}");
        }
        assert!(c["maxima"][0]["freq_hz"].is_f64() && c["maxima"][0]["mode"].is_u64());
    }
    let _ = std::fs::remove_file(path);
}

#[test]
fn the_cli_draws_the_family_with_a_colour_bar_and_records_the_study() {
    let dir = std::env::temp_dir().join(format!("mountfrf-study-fig-{}", std::process::id()));
    let rrd = dir.join("study.rrd");
    let out = mountfrf(&[
        "study",
        "--system",
        "b",
        "--force",
        "60",
        "--vary",
        "m_e_kg=100:160:7",
        "--check",
        "residual",
        "--quiet",
        "--figures",
        dir.to_str().unwrap(),
        "--save",
        rrd.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let svg = std::fs::read_to_string(dir.join("study.svg")).unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    assert!(doc.descendants().any(|n| n.has_tag_name("linearGradient")), "a colour bar");
    let strokes: std::collections::BTreeSet<&str> =
        doc.descendants().filter(|n| n.has_tag_name("polyline")).filter_map(|n| n.attribute("stroke")).collect();
    assert!(strokes.len() >= 7 + 3, "one colour per case and per mode: {strokes:?}");
    assert!(svg.contains("peak frequency (Hz)") && svg.contains("engine mass (kg)"));
    assert!(svg.contains("engine mass 100 to 160 kg (7 values)"), "the title names the field with its unit");
    let png = std::fs::read(dir.join("study.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG") && png.len() > 10_000);
    assert!(std::fs::metadata(&rrd).unwrap().len() > 10_000);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_force_study_shares_one_level_set_grid_and_gets_the_same_cases() {
    let s = study(Forcing::ForceN(100.0), Check::LevelSet, &["force_n=100:280:4"]).unwrap();
    let shared = serde_json::to_value(s.run(&|_| {}).cases).unwrap();
    let alone: Vec<_> = s.grid().iter().enumerate().map(|(i, v)| s.solve_case(i, v)).collect();
    assert_eq!(shared, serde_json::to_value(alone).unwrap());
}

#[test]
fn the_recording_puts_one_case_per_study_step() {
    use rerun::dataframe::external::re_chunk_store::{ChunkStore, ChunkStoreConfig};
    use rerun::external::re_log_types::StoreKind;
    let dir = std::env::temp_dir().join(format!("mountfrf-study-rrd-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rrd = dir.join("s.rrd");
    let out = mountfrf(&[
        "study",
        "--system",
        "b",
        "--force",
        "60",
        "--vary",
        "m_e_kg=100:160:4",
        "--check",
        "residual",
        "--quiet",
        "--save",
        rrd.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let stores = ChunkStore::handle_from_rrd_reader(&ChunkStoreConfig::DEFAULT, std::fs::File::open(&rrd).unwrap())
        .expect("a valid .rrd");
    let mut steps: std::collections::BTreeMap<String, Vec<i64>> = Default::default();
    let mut has_blueprint = false;
    for (id, store) in stores {
        if id.kind() == StoreKind::Blueprint {
            has_blueprint = true;
            continue;
        }
        for chunk in store.read().iter_physical_chunks() {
            let entity = chunk.entity_path().to_string();
            let times =
                chunk.timelines().iter().find(|(n, _)| n.as_str() == "study_step").map(|(_, c)| c.times_raw().to_vec());
            steps.entry(entity).or_default().extend(times.unwrap_or_default());
        }
    }
    assert!(has_blueprint);
    for e in [
        "/study/case/current",
        "/study/case/maxima",
        "/study/case/backbone",
        "/study/values",
        "/study/peak_freq/current",
    ] {
        let mut t = steps.get(e).cloned().unwrap_or_else(|| panic!("{e} missing: {:?}", steps.keys()));
        t.sort();
        assert_eq!(t, vec![0, 1, 2, 3], "{e}");
    }
    for e in ["/study/family/case_0000/piece0", "/study/case/all/case_0003", "/study/peak_x/mode_3"] {
        assert!(steps.contains_key(e), "{e} missing: {:?}", steps.keys());
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn an_interrupted_study_keeps_every_case_in_its_place() {
    let s = study(Forcing::ForceN(60.0), Check::Residual, &["m_e_kg=100:160:3"]).unwrap();
    let r = s.run_until(&|_| {}, &|| true);
    assert_eq!(r.interrupted, 3);
    assert!(r
        .cases
        .iter()
        .enumerate()
        .all(|(i, c)| c.index == i && c.error.as_deref() == Some(mountfrf::analysis::study::NOT_SOLVED)));
}

#[test]
fn a_scenario_with_a_study_section_runs_the_study() {
    let dir = std::env::temp_dir().join(format!("mountfrf-scenario-study-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let scenario =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/scenarios/beyond/study_engine_mass.toml");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_mountfrf"))
        .arg("run")
        .arg(&scenario)
        .args(["--quiet", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    for f in ["study_engine_mass.json", "study_engine_mass.svg", "study_engine_mass.png", "study_engine_mass_study.rrd"]
    {
        assert!(dir.join(f).exists(), "{f}");
    }
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("study_engine_mass.json")).unwrap()).unwrap();
    let cases = j["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 21, "7 engine masses x 3 chassis springs");
    // At 60 N the engine mode's peak (mode 3) falls as the engine gets heavier, for every spring.
    for k_c in [15e3, 20e3, 25e3] {
        let f: Vec<f64> = cases
            .iter()
            .filter(|c| c["values"]["k_c_n_per_m"].as_f64() == Some(k_c))
            .map(|c| {
                c["maxima"].as_array().unwrap().iter().find(|m| m["mode"] == 3).unwrap()["freq_hz"].as_f64().unwrap()
            })
            .collect();
        assert_eq!(f.len(), 7);
        assert!(f.windows(2).all(|w| w[1] < w[0]), "k_c = {k_c}: {f:?}");
    }
    // A [study] without anything to vary: the file and the field are named, exit 2.
    let bad = dir.join("bad.toml");
    let text = std::fs::read_to_string(&scenario).unwrap();
    let cut = text.find("[[study.vary]]").unwrap();
    std::fs::write(&bad, &text[..cut]).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_mountfrf"))
        .arg("run")
        .arg(&bad)
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.toml") && err.contains("study.vary"), "{err}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn the_table_prints_each_value_under_its_own_heading() {
    // Given in the order opposite to the alphabetical one of the names.
    let out = mountfrf(&[
        "study",
        "--system",
        "b",
        "--force",
        "150",
        "--vary",
        "m_e_kg=100,140",
        "--vary",
        "c_c_n_s_per_m=1300",
        "--check",
        "residual",
        "--quiet",
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let lines: Vec<&str> = stdout.lines().collect();
    let head = lines.iter().position(|l| l.contains("m_e_kg")).unwrap_or_else(|| panic!("no heading: {stdout}"));
    let headings: Vec<&str> = lines[head].split_whitespace().take(2).collect();
    assert_eq!(headings, ["m_e_kg", "c_c_n_s_per_m"], "{stdout}");
    for (row, m_e) in lines[head + 1..head + 3].iter().zip(["100", "140"]) {
        let values: Vec<&str> = row.split_whitespace().take(2).collect();
        assert_eq!(values, [m_e, "1300"], "{stdout}");
    }
}
