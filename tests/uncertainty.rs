//! The uncertainty of a result from the supplier's data: a parametric bootstrap of the
//! per-amplitude parameters within the estimate's covariance. The band contains the nominal
//! curve, narrows when the spectra are less noisy, is reproducible from its seed, and counts
//! what it leaves out.

use mountfrf::analysis::uncertainty::{bootstrap, Bootstrap, UncertaintyReport};
use mountfrf::estimate::{estimate, paper_synthetic_frequencies_hz, synthetic_spectra, NoiseModel};
use mountfrf::model::mount::QuasiLinearMount;
use mountfrf::model::system::{quarter_vehicle, Bodies, ForceOn, System, SystemKind};
use mountfrf::model::table::{paper_table, MountKind, MountTable};
use mountfrf::solve::continuation::{sweep, ContinuationSettings, NoObserver};
use mountfrf::solve::hbm::HbmProblem;

const FORCE: f64 = 200.0;

fn estimated(relative: f64) -> MountTable {
    let kind = MountKind::InertiaTrack;
    let spectra = synthetic_spectra(
        &paper_table(kind),
        &paper_synthetic_frequencies_hz(),
        NoiseModel { relative, seed: 7 },
        "synthetic",
    );
    estimate(&spectra, kind, 3).unwrap().to_table()
}

fn system_of(t: &MountTable) -> Result<System, String> {
    let mount = QuasiLinearMount::from_table(t, 3, "t").map_err(|e| e.to_string())?;
    Ok(quarter_vehicle(SystemKind::A, &mount, &Bodies::default(), ForceOn::Engine))
}

fn run(table: &MountTable, samples: usize, seed: u64) -> UncertaintyReport {
    let b = Bootstrap { samples, seed, grid_points: 200 };
    bootstrap(table, &system_of, FORCE, &ContinuationSettings::default(), &b).unwrap()
}

/// The nominal curve's mount amplitude (mm p-p) at `f`: its largest over the segments there.
fn nominal_at(table: &MountTable, f: f64) -> f64 {
    let system = system_of(table).unwrap();
    let s = sweep(&HbmProblem::new(&system, FORCE), &ContinuationSettings::default(), &mut NoObserver).unwrap();
    s.points
        .windows(2)
        .filter(|w| (f - w[0].freq_hz()) * (f - w[1].freq_hz()) <= 0.0 && w[0].freq_hz() != w[1].freq_hz())
        .map(|w| {
            let t = (f - w[0].freq_hz()) / (w[1].freq_hz() - w[0].freq_hz());
            (w[0].x_pp_m + t * (w[1].x_pp_m - w[0].x_pp_m)) * 1e3
        })
        .fold(f64::NAN, f64::max)
}

fn mean_relative_width(u: &UncertaintyReport) -> f64 {
    let w: Vec<f64> = (0..u.band.freq_hz.len()).map(|k| (u.band.p95[k] - u.band.p05[k]) / u.band.p50[k]).collect();
    w.iter().sum::<f64>() / w.len() as f64
}

#[test]
fn the_band_contains_the_nominal_curve_and_narrows_with_less_noise() {
    let (t1, t5) = (estimated(0.01), estimated(0.05));
    assert!(t1.ln_covariance.is_some() && t5.ln_covariance.is_some(), "estimate writes the covariance");
    let (u1, u5) = (run(&t1, 60, 3), run(&t5, 60, 3));
    for (t, u) in [(&t1, &u1), (&t5, &u5)] {
        assert_eq!((u.completed, u.non_physical, u.failed), (60, 0, 0), "{:?}", u.notes);
        let inside = (0..u.band.freq_hz.len())
            .filter(|&k| {
                let x = nominal_at(t, u.band.freq_hz[k]);
                x >= u.band.p05[k] * (1.0 - 1e-9) && x <= u.band.p95[k] * (1.0 + 1e-9)
            })
            .count();
        // The nominal estimate is one draw of the same distribution: inside the 5-95 % band at
        // (nearly) every frequency.
        assert!(inside as f64 >= 0.95 * u.band.freq_hz.len() as f64, "{inside} of {}", u.band.freq_hz.len());
        assert_eq!(u.peaks.len(), 2, "system A's two modes");
    }
    let (w1, w5) = (mean_relative_width(&u1), mean_relative_width(&u5));
    assert!(w5 > 3.0 * w1, "5 % noise: band {w5:.4}, 1 %: {w1:.4}");
    let (p1, p5) = (&u1.peaks[0].freq_hz, &u5.peaks[0].freq_hz);
    assert!(p5.p95 - p5.p05 > 3.0 * (p1.p95 - p1.p05), "first peak: {p1:?} vs {p5:?}");
}

#[test]
fn the_same_seed_gives_the_same_result_and_another_seed_another() {
    let t = estimated(0.05);
    let (a, b, c) = (run(&t, 12, 11), run(&t, 12, 11), run(&t, 12, 12));
    assert_eq!(a, b);
    assert_ne!(a.band.p50, c.band.p50);
}

#[test]
fn a_table_without_covariance_and_non_physical_samples_are_said() {
    let paper = paper_table(MountKind::InertiaTrack);
    let b = Bootstrap { samples: 4, seed: 1, grid_points: 50 };
    let e = bootstrap(&paper, &system_of, FORCE, &ContinuationSettings::default(), &b).unwrap_err();
    assert!(e.to_string().contains("no `ln_covariance`"), "{e}");
    // A refit that says every sample is non-physical: counted, with a note, none dropped silently.
    let t = estimated(0.01);
    let refuse = |_: &MountTable| -> Result<System, String> { Err("k_u <= 0 at 3 mm p-p".into()) };
    let nominal_ok = |m: &MountTable| if m == &t { system_of(m) } else { refuse(m) };
    let u = bootstrap(&t, &nominal_ok, FORCE, &ContinuationSettings::default(), &b).unwrap();
    assert_eq!((u.completed, u.non_physical), (0, 4));
    assert!(u.notes.iter().all(|n| n.contains("non-physical refit")), "{:?}", u.notes);
}

#[test]
fn sweep_uncertainty_writes_its_json_and_refuses_a_table_without_covariance() {
    let dir = std::env::temp_dir().join(format!("mountfrf-unc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let table = dir.join("est.toml");
    std::fs::write(&table, estimated(0.02).to_toml_string()).unwrap();
    let json = dir.join("u.json");
    let bin = env!("CARGO_BIN_EXE_mountfrf");
    let out = std::process::Command::new(bin)
        .args(["sweep", "--system", "a", "--force", "200", "--uncertainty", "20", "--seed", "5"])
        .arg("--table")
        .arg(&table)
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let u = &j["uncertainty"];
    assert_eq!(u["samples"], 20);
    assert_eq!(u["non_physical"], 0);
    let peak = &u["peaks"][0];
    assert_eq!(peak["mode"], 1);
    let f = &peak["freq_hz"];
    assert!(
        f["p05"].as_f64().unwrap() <= f["p50"].as_f64().unwrap()
            && f["p50"].as_f64().unwrap() <= f["p95"].as_f64().unwrap()
    );
    for key in ["freq_hz", "p05", "p50", "p95"] {
        assert_eq!(u["band"][key].as_array().unwrap().len(), 400, "{key}");
    }
    // The paper's table has no covariance: a clear error, exit 2.
    let paper = dir.join("paper.toml");
    std::fs::write(&paper, paper_table(MountKind::InertiaTrack).to_toml_string()).unwrap();
    let out = std::process::Command::new(bin)
        .args(["sweep", "--system", "a", "--force", "200", "--uncertainty", "5"])
        .arg("--table")
        .arg(&paper)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("ln_covariance"));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_scenario_draws_the_band_and_refuses_it_where_it_means_nothing() {
    use mountfrf::app::scenario::Scenario;
    use mountfrf::app::{compute_figure, Workspace};
    use mountfrf::figure::{NoRunObserver, SeriesRole};
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/scenarios/beyond/uncertainty.toml");
    let fig =
        compute_figure(&Scenario::from_file(&path).unwrap(), &mut Workspace::default(), &mut NoRunObserver).unwrap();
    let bands: Vec<_> = fig.panels[0].series.iter().filter(|s| s.role == SeriesRole::Band).collect();
    assert_eq!(bands.len(), 3, "one band per force level");
    for b in &bands {
        assert_eq!(b.pieces.len(), 2, "lower and upper bound");
        assert!(b.pieces[0].iter().zip(&b.pieces[1]).all(|(lo, hi)| lo[0] == hi[0] && lo[1] <= hi[1]));
    }
    assert!(fig.markdown.contains("Uncertainty at F = 200 N"), "{}", fig.markdown);
    let text = std::fs::read_to_string(&path).unwrap().replace("quantity = \"amplitude\"", "quantity = \"magnitude\"");
    let e = Scenario::from_toml_str(&text, &path).unwrap_err().to_string();
    assert!(e.contains("uncertainty") && e.contains("mount amplitude"), "{e}");
}

/// `mountfrf ARGS --json JSON`, which must succeed, and the JSON it wrote.
fn sweep_json(args: &[&str], json: &std::path::Path) -> serde_json::Value {
    let out =
        std::process::Command::new(env!("CARGO_BIN_EXE_mountfrf")).args(args).arg("--json").arg(json).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap()
}

/// `sweep --model` with `--uncertainty`: a one-mount model file of system A on a table with
/// covariance gives the bootstrap of `sweep --system a --table` sample for sample; with a second
/// mount whose table has no covariance, that mount is kept nominal and the notes say so.
#[test]
fn model_file_uncertainty_equals_system_a_and_says_which_mounts_are_kept() {
    let dir = std::env::temp_dir().join(format!("mountfrf-unc-model-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let table = dir.join("est.toml");
    std::fs::write(&table, estimated(0.02).to_toml_string()).unwrap();
    let paper = dir.join("paper.toml");
    std::fs::write(&paper, paper_table(MountKind::InertiaTrack).to_toml_string()).unwrap();
    let one = dir.join("one.toml");
    std::fs::write(
        &one,
        "name = \"A\"\n[[body]]\nname = \"engine\"\nmass_kg = 120.0\n[[mount]]\nname = \"m\"\nbetween = [\"engine\", \"ground\"]\ntable = \"est.toml\"\norder = 3\n[[force]]\non = \"engine\"\namplitude_n = 1.0\n",
    )
    .unwrap();
    let bin = env!("CARGO_BIN_EXE_mountfrf");
    let run = sweep_json;
    let common = ["--force", "200", "--uncertainty", "12", "--seed", "3"];
    let a = run(
        &[&["sweep", "--system", "a", "--table", table.to_str().unwrap()][..], &common[..]].concat(),
        &dir.join("a.json"),
    );
    let m = run(&[&["sweep", "--model", one.to_str().unwrap()][..], &common[..]].concat(), &dir.join("m.json"));
    let (ua, um) = (&a["uncertainty"], &m["uncertainty"]);
    assert_eq!(um["completed"], 12);
    for (pa, pm) in ua["peaks"].as_array().unwrap().iter().zip(um["peaks"].as_array().unwrap()) {
        for q in ["freq_hz", "x_pp_mm"] {
            for p in ["p05", "p50", "p95"] {
                let (x, y) = (pa[q][p].as_f64().unwrap(), pm[q][p].as_f64().unwrap());
                assert!((x - y).abs() <= 1e-9 * x.abs(), "{q}.{p}: {x} vs {y}");
            }
        }
    }
    assert_eq!(ua["peaks"].as_array().unwrap().len(), um["peaks"].as_array().unwrap().len());
    // Two mounts in parallel: the second on the paper's table, which has no covariance.
    let two = dir.join("two.toml");
    std::fs::write(
        &two,
        "name = \"two\"\n[[body]]\nname = \"engine\"\nmass_kg = 240.0\n[[mount]]\nname = \"sampled\"\nbetween = [\"engine\", \"ground\"]\ntable = \"est.toml\"\norder = 3\n[[mount]]\nname = \"kept\"\nbetween = [\"engine\", \"ground\"]\ntable = \"paper.toml\"\norder = 3\n[[force]]\non = \"engine\"\namplitude_n = 1.0\n",
    )
    .unwrap();
    let t = run(&[&["sweep", "--model", two.to_str().unwrap()][..], &common[..]].concat(), &dir.join("t.json"));
    let notes: Vec<&str> = t["notes"].as_array().unwrap().iter().filter_map(|n| n.as_str()).collect();
    assert!(notes.iter().any(|n| n.contains("`kept`") && n.contains("ln_covariance")), "{notes:?}");
    let band = &t["uncertainty"]["band"];
    let width: f64 = band["p95"]
        .as_array()
        .unwrap()
        .iter()
        .zip(band["p05"].as_array().unwrap())
        .filter_map(|(h, l)| Some(h.as_f64()? - l.as_f64()?))
        .fold(0.0, f64::max);
    assert!(width > 0.0, "the sampled mount spreads the response");
    // No mount with covariance: a clear error, exit 2.
    let none = dir.join("none.toml");
    std::fs::write(&none, std::fs::read_to_string(&two).unwrap().replace("est.toml", "paper.toml")).unwrap();
    let out = std::process::Command::new(bin)
        .args(["sweep", "--model", none.to_str().unwrap(), "--force", "200", "--uncertainty", "4"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("none.toml") && err.contains("ln_covariance"), "{err}");
    let _ = std::fs::remove_dir_all(dir);
}

/// A scenario's uncertainty band on a model file: the table mounts with covariance are drawn,
/// the others kept (a warning names them); the band brackets the nominal curve's X_max, and a
/// band of a response other than the target mount's X (the other mount's) is refused, naming
/// the mount to give.
#[test]
fn a_scenario_band_on_a_model_file_draws_its_table_mounts() {
    use mountfrf::app::scenario::Scenario;
    use mountfrf::app::{compute_figure, Workspace};
    use mountfrf::figure::{NoRunObserver, SeriesRole};
    let dir = std::env::temp_dir().join(format!("mountfrf-unc-scenario-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("est.toml"), estimated(0.02).to_toml_string()).unwrap();
    std::fs::write(dir.join("paper.toml"), paper_table(MountKind::InertiaTrack).to_toml_string()).unwrap();
    std::fs::write(
        dir.join("two.toml"),
        "name = \"two\"\n[[body]]\nname = \"engine\"\nmass_kg = 240.0\n[[body]]\nname = \"base\"\nmass_kg = 60.0\n[[spring]]\nbetween = [\"base\", \"ground\"]\nk_n_per_m = 4e5\nc_n_s_per_m = 800.0\n[[mount]]\nname = \"sampled\"\nbetween = [\"engine\", \"ground\"]\ntable = \"est.toml\"\norder = 3\n[[mount]]\nname = \"kept\"\nbetween = [\"engine\", \"base\"]\ntable = \"paper.toml\"\norder = 3\n[[force]]\non = \"engine\"\namplitude_n = 1.0\n",
    )
    .unwrap();
    let scenario = |response: &str| {
        format!("id = \"u\"\ntitle = \"U\"\n[model]\nfile = \"two.toml\"\n[[panel]]\nid = \"a\"\ntitle = \"X\"\nkind = \"nonlinear\"\nresponse = \"{response}\"\nquantity = \"amplitude\"\nx_max_pp_mm = [1.5]\nuncertainty = 12\n")
    };
    let path = dir.join("u.toml");
    let fig = compute_figure(
        &Scenario::from_toml_str(&scenario("sampled"), &path).unwrap(),
        &mut Workspace::default(),
        &mut NoRunObserver,
    )
    .unwrap();
    let bands: Vec<_> = fig.panels[0].series.iter().filter(|s| s.role == SeriesRole::Band).collect();
    assert_eq!(bands.len(), 1);
    assert!(fig.warnings.iter().any(|w| w.contains("`kept`") && w.contains("ln_covariance")), "{:?}", fig.warnings);
    let u = &fig.summary["panels"][0]["uncertainty_0"];
    assert_eq!(u["completed"], 12, "{u}");
    let x = &u["peaks"][0]["x_pp_mm"];
    assert!(x["p05"].as_f64().unwrap() <= 1.5 && 1.5 <= x["p95"].as_f64().unwrap(), "{x}");
    let e = compute_figure(
        &Scenario::from_toml_str(&scenario("kept"), &path).unwrap(),
        &mut Workspace::default(),
        &mut NoRunObserver,
    )
    .err()
    .expect("a band of the other mount is refused")
    .to_string();
    assert!(e.contains("uncertainty") && e.contains("`sampled`"), "{e}");
    let _ = std::fs::remove_dir_all(dir);
}

/// Two mounts on one estimated table share each sample (one supplier estimate): the 240 kg
/// engine on two such mounts at twice system A's force gives system A's bootstrap percentiles,
/// sample for sample.
#[test]
fn mounts_on_one_table_share_each_sample() {
    let dir = std::env::temp_dir().join(format!("mountfrf-unc-shared-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("est.toml"), estimated(0.02).to_toml_string()).unwrap();
    let two = dir.join("two.toml");
    std::fs::write(
        &two,
        "name = \"two\"\n[[body]]\nname = \"engine\"\nmass_kg = 240.0\n[[mount]]\nname = \"left\"\nbetween = [\"engine\", \"ground\"]\ntable = \"est.toml\"\norder = 3\n[[mount]]\nname = \"right\"\nbetween = [\"engine\", \"ground\"]\ntable = \"est.toml\"\norder = 3\n[[force]]\non = \"engine\"\namplitude_n = 1.0\n",
    )
    .unwrap();
    let run = sweep_json;
    let table = dir.join("est.toml");
    let a = run(
        &[
            "sweep",
            "--system",
            "a",
            "--table",
            table.to_str().unwrap(),
            "--force",
            "150",
            "--uncertainty",
            "10",
            "--seed",
            "7",
        ],
        &dir.join("a.json"),
    );
    let m = run(
        &["sweep", "--model", two.to_str().unwrap(), "--force", "300", "--uncertainty", "10", "--seed", "7"],
        &dir.join("m.json"),
    );
    let (pa, pm) = (a["uncertainty"]["peaks"].as_array().unwrap(), m["uncertainty"]["peaks"].as_array().unwrap());
    assert!(!pa.is_empty());
    // The peaks of system A's modes 1 and 2 are the two-mount engine's 1 and 3 (its mode 2 is the
    // fluid columns swinging against each other, which the force does not excite).
    let pm: Vec<&serde_json::Value> = pm.iter().filter(|p| p["mode"] != 2).collect();
    assert_eq!(pa.len(), pm.len(), "{pa:?} vs {pm:?}");
    for (x, y) in pa.iter().zip(pm) {
        for q in ["freq_hz", "x_pp_mm"] {
            for p in ["p05", "p50", "p95"] {
                let (u, v) = (x[q][p].as_f64().unwrap(), y[q][p].as_f64().unwrap());
                assert!((u - v).abs() <= 1e-9 * u.abs(), "{q}.{p}: {u} vs {v}");
            }
        }
    }
    let _ = std::fs::remove_dir_all(dir);
}
