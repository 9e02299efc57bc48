//! Ctrl-C and progress of `sweep`: an interrupted sweep stops within a second, writes what it
//! computed (marked `interrupted`) and exits 130; a long sweep tells its phases on stderr, a
//! `--quiet` one says nothing; and the analysis stops where its watch tells it to, keeping
//! exactly the points computed so far.

use mountfrf::analysis::report::{analyse, analyse_watched, Forcing};
use mountfrf::analysis::watch::{Phase, Watch};
use mountfrf::solve::continuation::{ContinuationSettings, StepRecord, StopReason};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_mountfrf")
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mountfrf_interrupt_{name}_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// How long `mountfrf args` takes when left alone (its files written as the run writes them).
fn time_alone(args: &[&str]) -> Duration {
    let started = Instant::now();
    let out = Command::new(bin()).args(args).stdout(Stdio::null()).stderr(Stdio::piped()).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    started.elapsed()
}

/// Runs `mountfrf args` and sends SIGINT at `share` of the time it takes alone (measured first:
/// the Ctrl-C comes inside the run however fast this machine or the program is), and gives the
/// exit code, the time from the signal to the exit and stderr. The run alone's `outputs` are
/// removed before the interrupted run, so that what is read after it is what it wrote.
fn interrupt_within(args: &[&str], share: f64, outputs: &[&Path]) -> (Option<i32>, Duration, String) {
    let alone = time_alone(args);
    for path in outputs {
        assert!(path.exists(), "the run alone writes {}", path.display());
        std::fs::remove_file(path).unwrap();
    }
    interrupt(args, alone.mul_f64(share))
}

/// Runs `mountfrf args`, sends SIGINT after `after`, and gives the exit code, the time from
/// the signal to the exit and stderr.
fn interrupt(args: &[&str], after: Duration) -> (Option<i32>, Duration, String) {
    let mut child = Command::new(bin()).args(args).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    let stderr = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || std::io::read_to_string(stderr).unwrap_or_default());
    std::thread::sleep(after);
    assert!(child.try_wait().unwrap().is_none(), "the case is slow enough to interrupt");
    let killed = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(killed.success());
    let signalled = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if signalled.elapsed() > Duration::from_secs(20) {
            child.kill().ok();
            panic!("still running 20 s after Ctrl-C");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    (status.code(), signalled.elapsed(), reader.join().unwrap())
}

/// A chain of `n` masses on hardening mounts in `dir`: 12 make a sweep of about a second, 16 of
/// a few (the shipped two-mass chain now takes about 0.15 s, too quick to interrupt or to show
/// progress).
fn long_model(dir: &Path, n: usize) -> PathBuf {
    let path = dir.join(format!("chain{n}.toml"));
    std::fs::write(&path, mountfrf::analysis::chain::chain_model_text(n)).unwrap();
    path
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).expect("the JSON is written")).expect("and parses")
}

#[test]
fn ctrl_c_during_a_two_mount_sweep_writes_what_is_computed_and_exits_130() {
    let dir = temp_dir("two_mass");
    let (json_path, csv_path) = (dir.join("s.json"), dir.join("s.csv"));
    // Interrupted in its continuation or level set (both stop within a step or a block).
    let model = long_model(&dir, 12);
    let args = [
        "sweep",
        "--model",
        model.to_str().unwrap(),
        "--x-max",
        "1.5",
        "--json",
        json_path.to_str().unwrap(),
        "--csv",
        csv_path.to_str().unwrap(),
    ];
    let (code, took, stderr) = interrupt_within(&args, 0.3, &[&json_path, &csv_path]);
    assert_eq!(code, Some(130), "{stderr}");
    assert!(took < Duration::from_secs(1), "stopped {took:?} after Ctrl-C\n{stderr}");
    assert!(stderr.contains("interrupted"), "told on the terminal: {stderr}");
    let j = json(&json_path);
    assert_eq!(j["interrupted"], true);
    let points = j["branches"][0]["points"].as_array().unwrap();
    assert!(!points.is_empty(), "the points computed so far");
    assert_eq!(points.len() as u64, j["stats"]["points"].as_u64().unwrap());
    let note = j["notes"].as_array().unwrap().iter().filter_map(|n| n.as_str()).find(|n| n.starts_with("interrupted"));
    assert!(note.is_some_and(|n| n.contains("not run")), "the note names what was left out: {:?}", j["notes"]);
    let csv = std::fs::read_to_string(&csv_path).expect("the CSV is written");
    assert_eq!(csv.lines().count(), points.len() + 1, "one row per point of the connected branch and a header");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn ctrl_c_during_a_3d_sweep_keeps_a_finished_recording_and_its_figures() {
    let dir = temp_dir("space");
    let (json_path, rrd) = (dir.join("p.json"), dir.join("p.rrd"));
    let args = [
        "sweep",
        "--model",
        "data/models/powertrain_3d.toml",
        "--x-max",
        "1.5",
        "--from",
        "0.2",
        "--to",
        "400",
        "--json",
        json_path.to_str().unwrap(),
        "--save",
        rrd.to_str().unwrap(),
        "--figures",
        dir.to_str().unwrap(),
    ];
    // Ctrl-C comes early in the 3-D sweep.
    let (code, took, stderr) = interrupt_within(&args, 0.25, &[&json_path, &rrd, &dir.join("decoupling.svg")]);
    assert_eq!(code, Some(130), "{stderr}");
    assert!(took < Duration::from_secs(1), "stopped {took:?} after Ctrl-C\n{stderr}");
    assert_eq!(json(&json_path)["interrupted"], true);
    let size = std::fs::metadata(&rrd).expect("the recording takes its name").len();
    assert!(size > 1000, "a recording of {size} bytes");
    assert!(!dir.join("p.rrd.partial").exists(), "no partial recording is left");
    assert!(dir.join("decoupling.svg").exists(), "the figures asked for are written");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_long_sweep_tells_its_phases_on_stderr_and_a_quiet_one_says_nothing() {
    let dir = temp_dir("progress");
    // A chain long enough to run for more than the log's quiet first second on this machine
    // (16 masses took about 1.4 s in December 2026; more where the program has become faster).
    let model = [16, 20, 24, 32]
        .into_iter()
        .map(|n| long_model(&dir, n))
        .find(|m| {
            time_alone(&["sweep", "--model", m.to_str().unwrap(), "--x-max", "1.5", "--quiet"])
                > Duration::from_millis(1500)
        })
        .expect("a chain of at most 32 masses runs for more than 1.5 s");
    let run = |quiet: bool| {
        let mut cmd = Command::new(bin());
        cmd.args(["sweep", "--model", model.to_str().unwrap(), "--x-max", "1.5"]);
        if quiet {
            cmd.arg("--quiet");
        }
        let started = Instant::now();
        let out = cmd.output().unwrap();
        assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
        (String::from_utf8(out.stderr).unwrap(), started.elapsed())
    };
    let (stderr, took) = run(false);
    let lines: Vec<&str> = stderr.lines().filter(|l| l.starts_with("  sweep: ")).collect();
    // A log says nothing for a case's first second: the case must run longer than that.
    assert!(took > Duration::from_millis(1200), "the case is long enough to show progress: {took:?}");
    assert!(lines.len() >= 2, "a {took:?} sweep shows progress: {stderr}");
    assert!(lines.last().unwrap().contains("computed in"), "{stderr}");
    let phases = [Phase::Continuation, Phase::LevelSet, Phase::IsolatedBranches, Phase::Stability, Phase::Stepped];
    assert!(lines.iter().any(|l| phases.iter().any(|p| l.contains(p.describe()))), "the phases are named: {stderr}");
    let (quiet, _) = run(true);
    assert!(!quiet.lines().any(|l| l.starts_with("  sweep: ")), "--quiet: {quiet}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Stops after `steps` continuation steps, and remembers the phases it was told.
struct StopAfter {
    steps: usize,
    seen: AtomicUsize,
    phases: Mutex<Vec<Phase>>,
}

impl Watch for StopAfter {
    fn phase(&self, phase: Phase) {
        self.phases.lock().unwrap().push(phase);
    }
    fn step(&self, _record: &StepRecord) {
        self.seen.fetch_add(1, Ordering::SeqCst);
    }
    fn cancelled(&self) -> bool {
        self.seen.load(Ordering::SeqCst) >= self.steps
    }
}

#[test]
fn an_interrupted_analysis_keeps_the_points_computed_so_far_and_runs_no_later_phase() {
    use mountfrf::model::reference::paper_system;
    use mountfrf::model::system::{ForceOn, SystemKind};
    use mountfrf::model::table::MountKind;
    let system = paper_system(SystemKind::B, MountKind::InertiaTrack, 3, ForceOn::Engine);
    let settings = ContinuationSettings::default();
    let full = analyse(&system, Forcing::ForceN(60.0), &settings, None, serde_json::Value::Null).unwrap();
    assert!(!full.report.interrupted);
    let watch = StopAfter { steps: 25, seen: AtomicUsize::new(0), phases: Mutex::new(Vec::new()) };
    let cut =
        analyse_watched(&system, Forcing::ForceN(60.0), &settings, None, serde_json::Value::Null, &watch).unwrap();
    let r = &cut.report;
    assert!(r.interrupted);
    assert!(matches!(r.stop, StopReason::Interrupted { .. }), "{:?}", r.stop);
    assert!(cut.sweep.points.len() > 5 && cut.sweep.points.len() <= 26, "{} points", cut.sweep.points.len());
    // The same points as the uninterrupted sweep's first ones.
    for (a, b) in cut.sweep.points.iter().zip(&full.sweep.points) {
        assert!((a.freq_hz() - b.freq_hz()).abs() < 1e-12 && (a.x_pp_m - b.x_pp_m).abs() < 1e-15);
    }
    assert_eq!(*watch.phases.lock().unwrap(), vec![Phase::Continuation], "no check after the interrupt");
    assert!(r.agreement.is_none() && r.jumps.is_empty() && r.branches.len() == 1);
    let note = r.notes.iter().find(|n| n.starts_with("interrupted")).expect("a note");
    for left in ["level set check", "isolated-branch search", "stability", "stepped sine"] {
        assert!(note.contains(left), "{note}");
    }
    let json = serde_json::to_value(r).unwrap();
    assert_eq!(json["interrupted"], true);
    assert!(serde_json::to_value(&full.report).unwrap().get("interrupted").is_none(), "absent when complete");

    // With X_max as the target: the trial sweep of the search for the force, said so.
    let watch = StopAfter { steps: 250, seen: AtomicUsize::new(0), phases: Mutex::new(Vec::new()) };
    let cut =
        analyse_watched(&system, Forcing::XMaxPpMm(2.5), &settings, None, serde_json::Value::Null, &watch).unwrap();
    assert!(cut.report.interrupted && cut.report.sweeps_run >= 1);
    assert!(!cut.sweep.points.is_empty());
    let note = cut.report.notes.iter().find(|n| n.starts_with("interrupted")).unwrap();
    assert!(note.contains(&format!("trial force F = {:.6} N", cut.report.force_n)), "{note}");
}

/// Cancels as soon as `phase` is announced: that phase gives up at its next point or node.
struct StopAtPhase {
    phase: Phase,
    started: std::sync::atomic::AtomicBool,
}

impl StopAtPhase {
    fn new(phase: Phase) -> Self {
        StopAtPhase { phase, started: std::sync::atomic::AtomicBool::new(false) }
    }
}

impl Watch for StopAtPhase {
    fn phase(&self, phase: Phase) {
        if phase == self.phase {
            self.started.store(true, Ordering::SeqCst);
        }
    }
    fn cancelled(&self) -> bool {
        self.started.load(Ordering::SeqCst)
    }
}

#[test]
fn a_stop_during_the_stability_phase_leaves_it_out_and_runs_no_stepped_sine() {
    // A chain of 12 masses (36 unknowns a harmonic, the sampled stability of large systems).
    let model = std::env::temp_dir().join(format!("mountfrf_interrupt_chain_{}.toml", std::process::id()));
    let out = Command::new("python3")
        .args([Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/chain_model.py").to_str().unwrap(), "12"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    std::fs::write(&model, &out.stdout).unwrap();
    let model_file = mountfrf::app::model_file::load_model(&model, None).unwrap();
    std::fs::remove_file(&model).ok();
    let (system, force) = (model_file.system, model_file.first_force_n);
    let settings = ContinuationSettings::default();
    let watch = StopAtPhase::new(Phase::Stability);
    let cut =
        analyse_watched(&system, Forcing::ForceN(force), &settings, None, serde_json::Value::Null, &watch).unwrap();
    let r = &cut.report;
    assert!(r.interrupted, "a stop inside a phase marks the case interrupted");
    assert!(!cut.sweep.points.is_empty() && cut.stability.points.is_empty(), "no stability from a stopped phase");
    let note = r.notes.iter().find(|n| n.starts_with("interrupted")).expect("a note");
    assert!(note.contains("stability") && note.contains("stepped sine"), "{note}");
}

#[test]
fn a_stop_while_the_level_set_grid_computes_leaves_the_check_out_and_says_so() {
    use mountfrf::model::reference::paper_system;
    use mountfrf::model::system::{ForceOn, SystemKind};
    use mountfrf::model::table::MountKind;
    let system = paper_system(SystemKind::B, MountKind::InertiaTrack, 3, ForceOn::Engine);
    let settings = ContinuationSettings::default();
    let watch = StopAtPhase::new(Phase::LevelSet);
    let cut =
        analyse_watched(&system, Forcing::ForceN(282.79), &settings, None, serde_json::Value::Null, &watch).unwrap();
    let r = &cut.report;
    assert!(r.interrupted && !cut.sweep.points.is_empty());
    assert!(r.agreement.is_none() && r.branches.len() == 1, "no level-set check and no isolated branch");
    let note = r.notes.iter().find(|n| n.starts_with("interrupted")).expect("a note");
    assert!(note.contains("level set check") && note.contains("isolated-branch search"), "{note}");
}
