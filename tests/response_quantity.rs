//! Response quantities: velocity `w X_pp / 2` and acceleration `w^2 X_pp / 2` (0-p) of a linear
//! single-dof system against its closed form (velocity peaks at `w_n`, acceleration at
//! `w_n / sqrt(1 - 2 zeta^2)`, displacement at `w_n sqrt(1 - 2 zeta^2)`), against finite
//! differences of the displacement's time history rebuilt from its amplitude and phase, and
//! `sweep --response` end to end (JSON, CSV, rotations in mrad).

use mountfrf::analysis::report::{analyse, Forcing};
use mountfrf::analysis::response_quantity::{add_to_case, AccelUnit, Motion, Quantity, STANDARD_GRAVITY_M_S2};
use mountfrf::app::model_file::load_model;
use mountfrf::solve::continuation::ContinuationSettings;
use std::f64::consts::TAU;
use std::path::PathBuf;
use std::process::Command;

const ZETA: f64 = 0.2;
const FN_HZ: f64 = 10.0;
const FORCE_N: f64 = 2.0;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mountfrf_quantity_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// A 1 kg mass on a linear Kelvin-Voigt mount (constant k, c): f_n = 10 Hz, zeta = 0.2.
fn sdof_file() -> PathBuf {
    let wn = TAU * FN_HZ;
    let path = tmp("sdof.toml");
    let text = format!(
        "name = \"linear single dof\"\n[[body]]\nname = \"mass\"\nmass_kg = 1.0\n[[mount]]\nname = \"spring\"\nbetween = [\"mass\", \"ground\"]\nk_n_per_m = [{}]\nc_n_s_per_m = {}\n[[force]]\non = \"mass\"\namplitude_n = {FORCE_N}\n",
        wn * wn,
        2.0 * ZETA * wn
    );
    std::fs::write(&path, text).unwrap();
    path
}

/// The exact linear displacement amplitude, m 0-p, at `w`.
fn receptance_0p(w: f64) -> f64 {
    let wn = TAU * FN_HZ;
    FORCE_N / ((wn * wn - w * w).hypot(2.0 * ZETA * wn * w))
}

fn maxima_of(q: Quantity) -> Vec<serde_json::Map<String, serde_json::Value>> {
    let model = load_model(&sdof_file(), None).unwrap();
    let settings = ContinuationSettings { freq_from_hz: 1.0, freq_to_hz: 40.0, ..Default::default() };
    let mut case = analyse(&model.system, Forcing::ForceN(FORCE_N), &settings, None, serde_json::json!({})).unwrap();
    add_to_case(&mut case, &model.system, &settings, q);
    case.report.quantity_maxima.into_iter().filter(|m| m["response"] == "mass").collect()
}

#[test]
fn velocity_and_acceleration_maxima_of_a_linear_single_dof_lie_at_their_closed_forms() {
    let wn = TAU * FN_HZ;
    let velocity = maxima_of(Quantity { motion: Motion::Velocity, accel_unit: AccelUnit::default() });
    assert_eq!(velocity.len(), 1, "{velocity:?}");
    let f = velocity[0]["freq_hz"].as_f64().unwrap();
    assert!((f - FN_HZ).abs() < 1e-6 * FN_HZ, "velocity peaks at w_n: {f} Hz");
    // At w_n the velocity amplitude is F / c.
    let v = velocity[0]["velocity_mm_s_0p"].as_f64().unwrap();
    let exact = FORCE_N / (2.0 * ZETA * wn) * 1e3;
    assert!((v - exact).abs() < 1e-8 * exact, "{v} against F/c = {exact} mm/s");

    for unit in [AccelUnit::MetresPerSecondSquared, AccelUnit::G] {
        let accel = maxima_of(Quantity { motion: Motion::Acceleration, accel_unit: unit });
        assert_eq!(accel.len(), 1, "{accel:?}");
        let f = accel[0]["freq_hz"].as_f64().unwrap();
        let closed = FN_HZ / (1.0 - 2.0 * ZETA * ZETA).sqrt();
        assert!(
            (f - closed).abs() < 1e-6 * closed,
            "acceleration peaks at w_n / sqrt(1 - 2 zeta^2) = {closed} Hz: {f}"
        );
        let w = TAU * f;
        let exact_m_s2 = w * w * receptance_0p(w);
        // and equals 1 / (2 zeta sqrt(1 - zeta^2)) F / m there
        let peak = FORCE_N / (2.0 * ZETA * (1.0 - ZETA * ZETA).sqrt());
        assert!((exact_m_s2 - peak).abs() < 1e-9 * peak);
        let (key, scale) = match unit {
            AccelUnit::MetresPerSecondSquared => ("accel_m_s2_0p", 1.0),
            AccelUnit::G => ("accel_g_0p", 1.0 / STANDARD_GRAVITY_M_S2),
        };
        let a = accel[0][key].as_f64().unwrap_or_else(|| panic!("{key} in {:?}", accel[0]));
        assert!((a - peak * scale).abs() < 1e-8 * peak * scale, "{a} against {}", peak * scale);
        // The displacement there, p-p, is twice the 0-p receptance times F.
        let x = accel[0]["displacement_pp_mm"].as_f64().unwrap();
        assert!((x - 2e3 * receptance_0p(w)).abs() < 1e-8 * x);
    }
    // The displacement's own maximum lies below both, at w_n sqrt(1 - 2 zeta^2).
    let model = load_model(&sdof_file(), None).unwrap();
    let settings = ContinuationSettings { freq_from_hz: 1.0, freq_to_hz: 40.0, ..Default::default() };
    let case = analyse(&model.system, Forcing::ForceN(FORCE_N), &settings, None, serde_json::json!({})).unwrap();
    let d = case.report.response_maxima.iter().find(|p| p.response == "mass").unwrap();
    let closed = FN_HZ * (1.0 - 2.0 * ZETA * ZETA).sqrt();
    assert!((d.freq_hz - closed).abs() < 1e-6 * closed, "displacement peak {} Hz, closed form {closed}", d.freq_hz);
    assert!(d.x_pp_mrad.is_none(), "a translation has no mrad key");
}

fn run(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_mountfrf")).current_dir(env!("CARGO_MANIFEST_DIR")).args(args).output().unwrap()
}

/// `mountfrf ARGS --json TMP/name`, which must succeed, and its JSON.
fn run_json(args: &[&str], name: &str) -> serde_json::Value {
    let path = tmp(name);
    let mut all: Vec<&str> = args.to_vec();
    all.extend(["--json", path.to_str().unwrap()]);
    let out = run(&all);
    assert_eq!(out.status.code(), Some(0), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    json(&path)
}

fn json(path: &PathBuf) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The largest second time derivative of `(pp / 2) cos(w t - phase)` by central differences
/// over one period: the acceleration amplitude, independent of the `w^2 X / 2` formula.
fn fd_acceleration_0p(pp: f64, phase_deg: f64, w: f64) -> f64 {
    let q = |t: f64| 0.5 * pp * (w * t - phase_deg.to_radians()).cos();
    let (n, period) = (2000, TAU / w);
    let h = period / n as f64;
    (0..n).map(|i| i as f64 * h).map(|t| ((q(t + h) - 2.0 * q(t) + q(t - h)) / (h * h)).abs()).fold(0.0, f64::max)
}

#[test]
fn sweep_response_acceleration_writes_each_coordinates_acceleration_to_json_and_csv() {
    let model = sdof_file();
    let (j, c) = (tmp("sdof_accel.json"), tmp("sdof_accel.csv"));
    let out = run(&[
        "sweep",
        "--model",
        model.to_str().unwrap(),
        "--force",
        &FORCE_N.to_string(),
        "--from",
        "1",
        "--to",
        "40",
        "--response",
        "acceleration",
        "--accel-unit",
        "g",
        "--json",
        j.to_str().unwrap(),
        "--csv",
        c.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("local maxima of each response's acceleration (g 0-p"), "{stdout}");
    let v = json(&j);
    assert_eq!(v["response_quantity"]["quantity"], "acceleration");
    assert_eq!(v["response_quantity"]["unit"], "g 0-p");
    let points = v["branches"][0]["points"].as_array().unwrap();
    let mut checked = 0;
    for p in points.iter().step_by(7) {
        let f = p["freq_hz"].as_f64().unwrap();
        let w = TAU * f;
        let pp_m = p["coordinates_pp_mm"]["mass"].as_f64().unwrap() * 1e-3;
        let phase = p["coordinates_phase_deg"]["mass"].as_f64().unwrap();
        let g = p["coordinates_accel_g_0p"]["mass"].as_f64().unwrap();
        let fd = fd_acceleration_0p(pp_m, phase, w) / STANDARD_GRAVITY_M_S2;
        assert!((g - fd).abs() < 1e-5 * fd, "{f} Hz: {g} g against finite differences {fd}");
        // the linear closed form
        let exact = w * w * receptance_0p(w) / STANDARD_GRAVITY_M_S2;
        assert!((g - exact).abs() < 1e-7 * exact, "{f} Hz: {g} g against {exact}");
        // the mount's relative displacement is the coordinate here: the same value beside `x_pp_mm`
        assert!((p["x_accel_g_0p"].as_f64().unwrap() - g).abs() < 1e-9 * g);
        checked += 1;
    }
    assert!(checked > 10);
    let text = std::fs::read_to_string(&c).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "mass_accel_g_0p").unwrap_or_else(|| panic!("{header:?}"));
    let fcol = header.iter().position(|h| *h == "freq_hz").unwrap();
    let row: Vec<&str> = text.lines().nth(1).unwrap().split(',').collect();
    let w = TAU * row[fcol].parse::<f64>().unwrap();
    let g: f64 = row[col].parse().unwrap();
    let exact = w * w * receptance_0p(w) / STANDARD_GRAVITY_M_S2;
    assert!((g - exact).abs() < 1e-7 * exact, "CSV {g} against {exact}");
}

#[test]
fn rotations_are_keyed_in_mrad_velocities_and_maxima() {
    let v = run_json(
        &["sweep", "--model", "data/models/powertrain_bounce_pitch.toml", "--x-max", "1", "--response", "velocity"],
        "pitch_velocity.json",
    );
    let p = &v["branches"][0]["points"][10];
    let rotations = p["coordinates_velocity_mrad_s_0p"].as_object().expect("rotations' velocities in mrad/s");
    assert!(rotations.keys().all(|k| k.ends_with(".pitch")) && !rotations.is_empty(), "{rotations:?}");
    let translations = p["coordinates_velocity_mm_s_0p"].as_object().unwrap();
    assert!(translations.keys().all(|k| !k.ends_with(".pitch")), "{translations:?}");
    // Amplitudes in maps of one unit each, the same numbers as the mixed `coordinates_pp`.
    for (k, x) in p["coordinates_pp_mrad"].as_object().unwrap() {
        assert!(k.ends_with(".pitch"));
        assert_eq!(x, &p["coordinates_pp"][k]);
        let w = TAU * p["freq_hz"].as_f64().unwrap();
        let vel = rotations[k].as_f64().unwrap();
        assert!((vel - 0.5 * w * x.as_f64().unwrap()).abs() <= 1e-12 * vel.abs().max(1e-300));
    }
    for (k, x) in p["coordinates_pp_mm"].as_object().unwrap() {
        assert!(!k.ends_with(".pitch"));
        assert_eq!(x, &p["coordinates_pp"][k]);
    }
    // Maxima of a pitch: `x_pp_mrad`, the same value as the deprecated `x_pp_mm`; none on translations.
    let maxima = v["response_maxima"].as_array().unwrap();
    let pitch: Vec<_> = maxima.iter().filter(|m| m["response"].as_str().unwrap().ends_with(".pitch")).collect();
    assert!(!pitch.is_empty(), "{maxima:?}");
    for m in &pitch {
        assert_eq!(m["x_pp_mrad"], m["x_pp_mm"]);
        assert!(m["x_pp_mrad"].as_f64().unwrap() > 0.0);
    }
    assert!(maxima
        .iter()
        .filter(|m| !m["response"].as_str().unwrap().ends_with(".pitch"))
        .all(|m| m.get("x_pp_mrad").is_none()));
    // Velocity maxima of the pitch, keyed in mrad/s.
    let vmax: Vec<_> = v["quantity_maxima"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m["response"].as_str().unwrap().ends_with(".pitch"))
        .collect();
    assert!(
        !vmax.is_empty() && vmax.iter().all(|m| m["velocity_mrad_s_0p"].as_f64().is_some_and(|x| x > 0.0)),
        "{vmax:?}"
    );
}

#[test]
fn an_acceleration_panel_draws_the_maxima_sweep_response_reports() {
    let out_dir = tmp("scenario_out");
    let out = run(&[
        "run",
        "data/scenarios/beyond/powertrain_acceleration.toml",
        "--out",
        out_dir.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let fig = json(&out_dir.join("powertrain_acceleration.json"));
    let panels = fig["panels"].as_array().unwrap();
    let units: Vec<&str> = panels.iter().map(|p| p["y"]["unit"].as_str().unwrap()).collect();
    assert_eq!(units, ["g 0-p", "mm/s 0-p", "rad/s² 0-p"]);
    assert_eq!(panels[0]["y"]["label"], "engine acceleration");
    // The panel's maxima at X_max = 1 mm p-p against `sweep --response acceleration` at the same target.
    let level = &fig["summary"]["panels"][0]["levels"][1];
    let v = run_json(
        &[
            "sweep",
            "--model",
            "data/models/powertrain_bounce_pitch.toml",
            "--x-max",
            "1",
            "--response",
            "acceleration",
            "--accel-unit",
            "g",
        ],
        "pitch_accel_g.json",
    );
    let from_sweep: Vec<(f64, f64)> = v["quantity_maxima"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m["response"] == "engine")
        .map(|m| (m["freq_hz"].as_f64().unwrap(), m["accel_g_0p"].as_f64().unwrap()))
        .collect();
    let from_panel: Vec<(f64, f64)> = level["maxima"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| (m["freq_hz"].as_f64().unwrap(), m["accel_g_0p"].as_f64().unwrap()))
        .collect();
    assert!(from_panel.len() >= 2, "{level}");
    assert_eq!(from_panel.len(), from_sweep.len(), "{from_panel:?} vs {from_sweep:?}");
    for ((fp, ap), (fs, as_)) in from_panel.iter().zip(&from_sweep) {
        assert!((fp - fs).abs() < 1e-9 * fs && (ap - as_).abs() < 1e-9 * as_, "{fp} Hz {ap} g vs {fs} Hz {as_} g");
    }
    // The acceleration's maxima are not the displacement's: the body mode's peak moves up.
    let d = v["response_maxima"].as_array().unwrap().iter().find(|m| m["response"] == "engine").unwrap();
    assert!(from_sweep[0].0 > d["freq_hz"].as_f64().unwrap() * 1.05, "{from_sweep:?} vs {d}");
    // The pitch panel's maxima in rad/s² with the displacement in mrad.
    for m in fig["summary"]["panels"][2]["levels"][0]["maxima"].as_array().unwrap() {
        assert!(m["accel_rad_s2_0p"].as_f64().is_some_and(|a| a > 0.0) && m["x_pp_mrad"] == m["x_pp_mm"], "{m}");
    }
}

#[test]
fn response_quantities_are_refused_where_they_do_not_apply() {
    use mountfrf::app::scenario::Scenario;
    let head = "id = \"t\"\ntitle = \"T\"\n[model]\nsystem = \"a\"\nmount = \"inertia-track\"\n[[panel]]\nid = \"a\"\ntitle = \"X\"\nresponse = \"xe\"\n";
    let parse =
        |extra: &str| Scenario::from_toml_str(&format!("{head}{extra}"), std::path::Path::new("t.toml")).map(|_| ());
    let e =
        parse("kind = \"linear-frf\"\nfrozen_x_pp_mm = [1.0]\nquantity = \"acceleration\"\n").unwrap_err().to_string();
    assert!(e.contains("t.toml") && e.contains("quantity") && e.contains("nonlinear"), "{e}");
    let e = parse("kind = \"nonlinear\"\nx_max_pp_mm = [1.0]\nquantity = \"velocity\"\naccel_unit = \"g\"\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("accel_unit") && e.contains("acceleration"), "{e}");
    let e =
        parse("kind = \"nonlinear\"\nx_max_pp_mm = [1.0]\nquantity = \"acceleration\"\naccel_unit = \"furlongs\"\n")
            .unwrap_err()
            .to_string();
    assert!(e.contains("furlongs") && e.contains("m_s2") && e.contains("g"), "{e}");
    assert!(
        parse("kind = \"nonlinear\"\nx_max_pp_mm = [1.0]\nquantity = \"acceleration\"\naccel_unit = \"g\"\n").is_ok()
    );
    // On the command line: an unknown quantity is exit 2; --accel-unit without acceleration a note.
    let out = run(&["sweep", "--system", "a", "--x-max", "1", "--response", "jerk"]);
    assert_eq!(out.status.code(), Some(2));
    let v = run_json(
        &["sweep", "--system", "a", "--x-max", "1", "--response", "velocity", "--accel-unit", "g"],
        "a_velocity.json",
    );
    assert!(
        v["notes"].as_array().unwrap().iter().any(|n| n.as_str().unwrap().contains("--accel-unit")),
        "{}",
        v["notes"]
    );
    assert!(v["quantity_maxima"].as_array().unwrap().iter().all(|m| m["velocity_mm_s_0p"].is_number()));
    // System A's engine: xe_velocity_mm_s_0p beside xe_pp_mm on every point.
    for p in v["branches"][0]["points"].as_array().unwrap() {
        let w = TAU * p["freq_hz"].as_f64().unwrap();
        let expect = 0.5 * w * p["xe_pp_mm"].as_f64().unwrap();
        assert!((p["xe_velocity_mm_s_0p"].as_f64().unwrap() - expect).abs() <= 1e-12 * expect);
    }
}

/// A recording's scalar series (as `tests/runner.rs` reads them) and colours (RGBA), by entity
/// path, its blueprint left out.
struct Recorded {
    scalars: std::collections::HashMap<String, Vec<f64>>,
    colours: std::collections::HashMap<String, Vec<u32>>,
}

fn recorded(path: &std::path::Path) -> Recorded {
    use rerun::dataframe::external::re_chunk_store::{ChunkStore, ChunkStoreConfig};
    use rerun::external::re_log_types::StoreKind;
    let file = std::fs::File::open(path).unwrap();
    let stores = ChunkStore::handle_from_rrd_reader(&ChunkStoreConfig::DEFAULT, file).expect("a valid .rrd");
    let mut out = Recorded { scalars: Default::default(), colours: Default::default() };
    for (id, store) in stores {
        if id.kind() == StoreKind::Blueprint {
            continue;
        }
        for chunk in store.read().iter_physical_chunks() {
            let entity = chunk.entity_path().to_string();
            for c in chunk.components_identifiers() {
                if c.as_str().ends_with("scalars") {
                    let values = chunk.iter_slices::<f64>(c).flat_map(|s| s.to_vec());
                    out.scalars.entry(entity.clone()).or_default().extend(values);
                } else if c.as_str().ends_with("colors") {
                    let values = chunk.iter_slices::<u32>(c).flat_map(|s| s.to_vec());
                    out.colours.entry(entity.clone()).or_default().extend(values);
                }
            }
        }
    }
    out
}

#[test]
fn the_3d_recording_of_sweep_response_has_each_coordinates_acceleration() {
    let rrd = tmp("p3d_accel.rrd");
    let v = run_json(
        &[
            "sweep",
            "--model",
            "data/models/powertrain_3d.toml",
            "--x-max",
            "1",
            "--response",
            "acceleration",
            "--save",
            rrd.to_str().unwrap(),
        ],
        "p3d_accel.json",
    );
    let Recorded { scalars: logged, colours } = recorded(&rrd);
    let points = v["branches"][0]["points"].as_array().unwrap();
    // Each coordinate's acceleration, and (under `space/curves`) each mount axis's X.
    let mount_axis = points[0]["mounts_pp_mm"].as_object().unwrap().keys().next().unwrap().clone();
    for (map, name, entity_map) in [
        ("coordinates_accel_m_s2_0p", "powertrain.x", "coordinates_accel_m_s2_0p"),
        ("coordinates_accel_rad_s2_0p", "powertrain.ry", "coordinates_accel_rad_s2_0p"),
        ("mounts_pp_mm", mount_axis.as_str(), "space/curves"),
    ] {
        let entity = logged
            .iter()
            .find(|(k, _)| k.contains(entity_map) && k.ends_with(name))
            .unwrap_or_else(|| panic!("{map}/{name} in {:?}", logged.keys().collect::<Vec<_>>()));
        let json: Vec<f64> = points.iter().map(|p| p[map][name].as_f64().unwrap()).collect();
        assert_eq!(entity.1.len(), json.len(), "{}", entity.0);
        for (a, b) in entity.1.iter().zip(&json) {
            assert!((a - b).abs() <= 1e-12 * b.abs().max(1e-300), "{}: {a} vs {b}", entity.0);
        }
    }
    // Every curve beside the 3-D view shows on the viewer's dark background: none is black
    // (the palette's seventh colour, which the viewer draws light grey; 7 mount axes here).
    let curves: Vec<_> = colours.iter().filter(|(k, _)| k.starts_with("/space/curves")).collect();
    assert!(curves.len() >= 7, "{:?}", colours.keys().collect::<Vec<_>>());
    for (entity, rgba) in curves {
        assert!(rgba.iter().all(|c| c >> 8 != 0), "{entity}: a black curve {rgba:x?}");
    }
}
