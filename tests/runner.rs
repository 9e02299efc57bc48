//! The binary on shipped scenarios: the recording it saves is read back and its curves equal the
//! computed ones; a run that fails half-way leaves a valid recording with what was computed.

use mountfrf::app::scenario::Scenario;
use mountfrf::app::{compute_figure, Workspace};
use mountfrf::figure::Figure;
use mountfrf::figure::NoRunObserver;
use mountfrf::sinks::recording::{logged_value, piece_path, timeline_of};
use rerun::dataframe::external::re_chunk_store::{ChunkStore, ChunkStoreConfig};
use rerun::external::re_log_types::StoreKind;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_mountfrf")
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mountfrf-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Every scalar series of the recording: entity path -> (timeline name -> times ns, values).
type Logged = HashMap<String, Vec<(String, Vec<i64>, Vec<f64>)>>;

fn read_recording(path: &Path) -> (Logged, Vec<String>, bool) {
    let file = std::fs::File::open(path).unwrap();
    let stores = ChunkStore::handle_from_rrd_reader(&ChunkStoreConfig::DEFAULT, file).expect("a valid .rrd");
    let mut scalars: Logged = HashMap::new();
    let mut entities = Vec::new();
    let mut has_blueprint = false;
    for (id, store) in stores {
        if id.kind() == StoreKind::Blueprint {
            has_blueprint = true;
            continue;
        }
        let store = store.read();
        for chunk in store.iter_physical_chunks() {
            let entity = chunk.entity_path().to_string();
            entities.push(entity.clone());
            let component = chunk.components_identifiers().find(|c| c.as_str().ends_with("scalars"));
            let Some(component) = component else { continue };
            let values: Vec<f64> = chunk.iter_slices::<f64>(component).flat_map(|s| s.to_vec()).collect();
            for (name, col) in chunk.timelines() {
                scalars.entry(entity.clone()).or_default().push((
                    name.to_string(),
                    col.times_raw().to_vec(),
                    values.clone(),
                ));
            }
        }
    }
    (scalars, entities, has_blueprint)
}

fn computed(paths: &[&str]) -> Vec<Figure> {
    let mut ws = Workspace::default();
    paths
        .iter()
        .map(|p| compute_figure(&Scenario::from_file(Path::new(p)).unwrap(), &mut ws, &mut NoRunObserver).unwrap())
        .collect()
}

#[test]
fn recording_holds_the_computed_curves() {
    let dir = temp_dir("run");
    let scenarios = ["data/scenarios/fig9.toml", "data/scenarios/fig5.toml"];
    let out = Command::new(bin()).arg("run").args(scenarios).arg("--out").arg(&dir).arg("--quiet").output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rrd = dir.join("run.rrd");
    let (logged, entities, has_blueprint) = read_recording(&rrd);
    assert!(has_blueprint, "the recording carries its layout");
    for e in [
        "/about",
        "/fig9/notes",
        "/fig5/notes",
        "/monitor/freq_hz",
        "/monitor/step_length",
        "/monitor/newton_iters",
        "/fig9/levelset0/axes/frame",
    ] {
        assert!(entities.iter().any(|x| x == e), "missing entity {e}");
    }
    let mut compared = 0;
    for fig in computed(&scenarios) {
        for panel in &fig.panels {
            for series in &panel.series {
                for (k, piece) in series.pieces.iter().enumerate().filter(|(_, p)| !p.is_empty()) {
                    let path = format!("/{}", piece_path(&fig.id, &panel.id, &series.name, k));
                    let columns = logged.get(&path).unwrap_or_else(|| panic!("{path} not in the recording"));
                    let (timeline, times, values) = &columns[0];
                    assert_eq!(timeline, timeline_of(panel), "{path}");
                    assert_eq!(values.len(), piece.len(), "{path}");
                    // The store keeps rows sorted by time: compare in that order.
                    let mut expected: Vec<(f64, f64)> =
                        piece.iter().map(|p| (p[0], logged_value(panel, p[1]))).collect();
                    let descending = piece.len() > 1 && piece[piece.len() - 1][0] < piece[0][0];
                    if descending {
                        expected.reverse();
                    }
                    for (i, ((x, y), (t, v))) in expected.iter().zip(times.iter().zip(values)).enumerate() {
                        assert_eq!(v, y, "{path} point {i}");
                        assert!((*t as f64 * 1e-9 - x).abs() <= 1e-9 * (1.0 + i as f64), "{path} point {i}: x");
                    }
                    // Each piece runs one way along its timeline: no two points share a time.
                    assert!(times.windows(2).all(|w| w[1] > w[0]), "{path} zig-zags");
                    compared += 1;
                }
            }
        }
    }
    assert!(compared > 50, "only {compared} pieces compared");
    // The run wrote the report files too.
    for f in ["fig9.svg", "fig9.png", "fig9.md", "fig9.json", "fig5.svg"] {
        assert!(dir.join(f).exists(), "{f} missing");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_run_that_fails_half_way_leaves_a_valid_recording() {
    let dir = temp_dir("fail");
    let broken = dir.join("broken.toml");
    std::fs::write(
        &broken,
        "id = \"broken\"\ntitle = \"Broken\"\n[model]\nsystem = \"a\"\nmount = \"inertia-track\"\ntable = \"no_such_table.toml\"\n\
         [[panel]]\nid = \"a\"\ntitle = \"Xe\"\nkind = \"linear-frf\"\nresponse = \"xe\"\nfrozen_x_pp_mm = [1.0]\n",
    )
    .unwrap();
    let out = Command::new(bin())
        .arg("run")
        .arg("data/scenarios/fig6.toml")
        .arg(&broken)
        .arg("--out")
        .arg(&dir)
        .arg("--no-files")
        .output()
        .unwrap();
    // A table that is not there is bad input: exit code 2, after the good figure was computed.
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("broken.toml") && err.contains("no_such_table.toml"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let (logged, _, _) = read_recording(&dir.join("run.rrd"));
    assert!(logged.keys().any(|k| k.starts_with("/fig6/a/")), "fig6, computed before the failure, is in the recording");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_viewer_that_is_not_there_gives_a_saved_recording() {
    let dir = temp_dir("connect");
    // Nothing listens on this port.
    let out = Command::new(bin())
        .args(["run", "data/scenarios/fig4.toml", "--no-files", "--connect", "rerun+http://127.0.0.1:9/proxy", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no Rerun viewer answers") && err.contains("fig4.rrd"), "{err}");
    let (logged, _, _) = read_recording(&dir.join("fig4.rrd"));
    assert!(logged.keys().any(|k| k.starts_with("/fig4/a/")));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_unwritable_recording_path_is_a_clear_error() {
    let out = Command::new(bin())
        .args(["run", "data/scenarios/fig4.toml", "--no-files", "--save", "/proc/nope/x.rrd"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/proc/nope") && !err.contains("panicked"), "{err}");
}

#[test]
fn every_shipped_scenario_is_in_the_paper_run() {
    let mut on_disk: Vec<String> = std::fs::read_dir("data/scenarios")
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| format!("data/scenarios/{}", p.file_name().unwrap().to_string_lossy()))
        .collect();
    on_disk.sort();
    let mut compiled: Vec<String> = mountfrf::app::paper::SCENARIOS.iter().map(|(p, _)| p.to_string()).collect();
    compiled.sort();
    assert_eq!(on_disk, compiled);
    for (p, text) in mountfrf::app::paper::SCENARIOS {
        assert_eq!(std::fs::read_to_string(p).unwrap(), text, "{p} is compiled in as it is on disk");
    }
}

#[test]
fn ctrl_c_during_paper_keeps_what_was_computed() {
    use std::io::{BufRead, BufReader};
    let dir = temp_dir("interrupt");
    let mut child = Command::new(bin())
        .args(["paper", "--no-files", "--out"])
        .arg(&dir)
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let mut lines = BufReader::new(stderr).lines();
    // Interrupt once Fig. 8 has started (Figs. 3-7 are done by then).
    for line in lines.by_ref() {
        if line.unwrap().starts_with("Fig. 8") {
            break;
        }
    }
    let killed = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(killed.success());
    let rest: Vec<String> = lines.map_while(Result::ok).collect();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{}", rest.join("\n"));
    assert!(rest.iter().any(|l| l.contains("interrupted")), "{}", rest.join("\n"));
    assert!(!dir.join("paper.rrd.partial").exists(), "the interrupted recording is flushed and renamed");
    let (logged, _, has_blueprint) = read_recording(&dir.join("paper.rrd"));
    assert!(has_blueprint, "the layout is written on interrupt too");
    for fig in ["fig3", "fig5", "fig7"] {
        assert!(logged.keys().any(|k| k.starts_with(&format!("/{fig}/"))), "{fig} was computed before the interrupt");
    }
    assert!(!logged.keys().any(|k| k.starts_with("/fig16/")), "the run stopped");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn one_thread_or_many_give_identical_output() {
    let runs: Vec<PathBuf> = ["1", "4"]
        .iter()
        .map(|threads| {
            let dir = temp_dir(&format!("threads{threads}"));
            let out = Command::new(bin())
                .args([
                    "run",
                    "data/scenarios/fig9.toml",
                    "data/scenarios/fig16.toml",
                    "data/scenarios/sec3_7.toml",
                    "--quiet",
                    "--out",
                ])
                .arg(&dir)
                .env("RAYON_NUM_THREADS", threads)
                .output()
                .unwrap();
            assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
            dir
        })
        .collect();
    let mut compared = 0;
    for entry in std::fs::read_dir(&runs[0]).unwrap() {
        let p = entry.unwrap().path();
        let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("");
        if ["csv", "json", "md", "svg"].contains(&ext) {
            let a = std::fs::read(&p).unwrap();
            let b = std::fs::read(runs[1].join(p.file_name().unwrap())).unwrap();
            assert!(a == b, "{} differs between 1 and 4 threads", p.display());
            compared += 1;
        }
    }
    assert!(compared >= 12, "only {compared} files compared");
    for d in runs {
        std::fs::remove_dir_all(d).ok();
    }
}

#[test]
fn sweep_json_has_the_keys_scripts_read() {
    let dir = temp_dir("sweepjson");
    let json = dir.join("b.json");
    let out = Command::new(bin())
        .args(["sweep", "--system", "b", "--order", "2", "--force-on", "engine", "--x-max", "1.5", "--json"])
        .arg(&json)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!((v["x_max_pp_mm"].as_f64().unwrap() - 1.5).abs() < 1e-8);
    assert!(v["force_n"].as_f64().unwrap() > 0.0);
    assert_eq!(v["inputs"]["system"], "b");
    assert_eq!(v["inputs"]["order"], 2);
    let maxima = v["maxima"].as_array().unwrap();
    assert!(maxima.iter().all(|m| m["freq_hz"].is_f64() && m["x_pp_mm"].is_f64() && m.get("mode").is_some()));
    let branches = v["branches"].as_array().unwrap();
    let connected: Vec<_> = branches.iter().filter(|b| b["connected"] == true).collect();
    assert_eq!(connected.len(), 1);
    assert!(branches.iter().any(|b| b["connected"] == false), "system B, n = 2, X_max 1.5 mm has an isolated branch");
    for b in branches {
        for p in b["points"].as_array().unwrap() {
            for k in ["freq_hz", "x_pp_mm", "xe_pp_mm", "xc_pp_mm"] {
                assert!(p[k].is_f64(), "point lacks {k}: {p}");
            }
        }
    }
    for t in v["turning_points"].as_array().unwrap() {
        assert!(t["freq_hz"].is_f64() && t["x_pp_mm"].is_f64());
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_full_disk_is_a_clear_error() {
    if !Path::new("/dev/full").exists() {
        eprintln!("no /dev/full on this machine");
        return;
    }
    let out = Command::new(bin())
        .args(["run", "data/scenarios/fig4.toml", "--no-files", "--save", "/dev/full"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/dev/full") && err.contains("No space left") && !err.contains("panicked"), "{err}");
}

#[test]
fn a_viewer_that_goes_away_mid_stream_leaves_a_saved_recording() {
    // A "viewer" on loopback that accepts the connection and hangs up: the stream breaks.
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    listener.set_nonblocking(true).unwrap();
    let server = std::thread::spawn(move || {
        let until = std::time::Instant::now() + std::time::Duration::from_secs(20);
        while std::time::Instant::now() < until {
            match listener.accept() {
                Ok((s, _)) => drop(s),
                Err(_) => std::thread::sleep(std::time::Duration::from_millis(5)),
            }
        }
    });
    let dir = temp_dir("gone");
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let out = Command::new(bin())
        .args([
            "run",
            "data/scenarios/fig4.toml",
            "data/scenarios/fig6.toml",
            "--no-files",
            "--quiet",
            "--connect",
            &url,
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(4), "{err}");
    assert!(err.contains("went away") && !err.contains("panicked"), "{err}");
    let (logged, _, has_blueprint) = read_recording(&dir.join("run.rrd"));
    assert!(has_blueprint);
    assert!(logged.keys().any(|k| k.starts_with("/fig6/a/")), "the saved copy holds the figures");
    drop(server);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_recording_plays_the_stepped_sine_up_then_down_on_its_own_timeline() {
    let dir = temp_dir("stepped");
    let out = Command::new(bin())
        .arg("run")
        .arg("data/scenarios/stepped.toml")
        .arg("--out")
        .arg(&dir)
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (logged, _, _) = read_recording(&dir.join("stepped.rrd"));
    let rig = |dir: &str| {
        let (path, series) = logged
            .iter()
            .find(|(p, _)| {
                p.contains("_rig/x_pp_mm/") && p.ends_with(&format!("stepped_0_{dir}")) && p.contains("/a_rig")
            })
            .unwrap_or_else(|| panic!("a {dir} rig record in {:?}", logged.keys().collect::<Vec<_>>()));
        let (_, steps, xs) = series.iter().find(|(t, _, _)| t == "stepped_sine_step").expect("on the rig timeline");
        // And on the frequency timeline the recording opens on (one step per second), so that
        // its views are not empty there.
        let (_, on_freq, _) = series.iter().find(|(t, _, _)| t == "frequency_hz").expect("on the frequency timeline");
        assert_eq!(on_freq.len(), steps.len());
        (path.clone(), steps.clone(), xs.clone())
    };
    let (_, up_steps, up) = rig("up");
    let (_, down_steps, down) = rig("down");
    // One second (1e9 ns) per step.
    assert_eq!(up_steps[0], 0);
    assert_eq!(down_steps[0], up_steps.last().unwrap() + 1_000_000_000, "the down-sweep follows the up-sweep");
    // Each record jumps once, by more than 0.3 mm between two steps at one frequency.
    for xs in [&up, &down] {
        let jumps = xs.windows(2).filter(|w| (w[1] - w[0]).abs() > 0.3).count();
        assert_eq!(jumps, 1, "{xs:?}");
    }
}
