//! `mountfrf bench`: the speed figures the project promises, measured in this build on this
//! machine — one system-B sweep, the level-set solve of the same case, the whole paper (compute
//! alone and with every output), and the peak memory.

use super::Failure;
use mountfrf::app::scenario::Scenario;
use mountfrf::app::{compute_figure, Workspace};
use mountfrf::figure::NoRunObserver;
use mountfrf::model::system::{ForceOn, System};
use mountfrf::solve::continuation::{sweep, ContinuationSettings, NoObserver};
use mountfrf::solve::hbm::HbmProblem;
use mountfrf::solve::levelset::{GridSettings, LevelGrid};
use std::path::Path;
use std::time::{Duration, Instant};

#[derive(clap::Args)]
pub struct BenchArgs {
    /// Repetitions of the single-sweep and level-set measurements.
    #[arg(long, default_value_t = 200)]
    pub repeat: usize,
    /// Repetitions of the whole-paper measurements.
    #[arg(long, default_value_t = 3)]
    pub paper_repeat: usize,
    /// Only the 1000-case study.
    #[arg(long)]
    pub study_only: bool,
    /// Only the continuation sweeps (system B's and the 6-DOF powertrain's).
    #[arg(long)]
    pub sweep_only: bool,
    /// Only the cost as the system grows: chains of N 2 kg masses on N hardening Kelvin-Voigt
    /// mounts (1 N on the last, 1-100 Hz, every check of `sweep --model`), for each N given
    /// (default 4,8,16,32).
    #[arg(long, num_args = 0.., value_delimiter = ',', value_name = "N")]
    pub chain: Option<Vec<usize>>,
}

fn median(v: Vec<Duration>) -> Duration {
    percentile(v, 0.5)
}

/// The `q`-quantile of `v` (nearest rank; `v` not empty).
fn percentile(mut v: Vec<Duration>, q: f64) -> Duration {
    v.sort();
    v[((v.len() as f64 * q) as usize).min(v.len() - 1)]
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// CPU time of this process so far (user + system, Linux `/proc/self/stat`), in seconds: with
/// other work on the machine, wall time over CPU time says how much of the cores the bench got.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let after = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = after.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// Peak resident memory of this process (Linux `VmHWM`), in MiB.
pub fn peak_memory_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

pub fn run(args: &BenchArgs) -> Result<u8, Failure> {
    let repeat = args.repeat.max(1);
    outln!("mountfrf bench ({} threads available)", std::thread::available_parallelism().map_or(1, |n| n.get()));
    if args.study_only {
        return bench_study().map(|()| 0);
    }
    if let Some(sizes) = &args.chain {
        return bench_chains(if sizes.is_empty() { &[4, 8, 16, 32] } else { sizes }).map(|()| 0);
    }
    let per_point_b = bench_one_case(repeat, !args.sweep_only)?;
    bench_space(repeat, per_point_b)?;
    if args.sweep_only {
        return Ok(0);
    }
    bench_study()?;
    let scenarios: Vec<Scenario> = mountfrf::app::paper::SCENARIOS
        .iter()
        .map(|(p, text)| Scenario::from_toml_str(text, Path::new(p)).expect("shipped scenarios parse"))
        .collect();
    let paper_repeat = args.paper_repeat.max(1);
    bench_paper_compute(&scenarios, paper_repeat)?;
    bench_paper_run(paper_repeat)?;
    if let Some(p) = peak_memory_mib() {
        outln!("  this bench process: peak memory {p:.1} MiB");
    }
    Ok(0)
}

/// System B, inertia track n = 3, X_max = 1.5 mm p-p: the sweep, the level set, the inverse problem.
/// `all`: also the level set and the inverse problem's time.
fn bench_one_case(repeat: usize, all: bool) -> Result<f64, Failure> {
    let system = mountfrf::model::reference::system_b(3, ForceOn::Engine);
    let settings = ContinuationSettings::default();
    let t = Instant::now();
    let inverse = mountfrf::analysis::force_for_x_max(&system, 1.5e-3, &settings)?;
    let inverse_time = t.elapsed();
    let problem = HbmProblem::new(&system, inverse.force);
    let (times, points) = time_sweeps(&problem, &settings, repeat)?;
    let timings = Timings::of(&times);
    let m = timings.headline();
    outln!(
        "\nsystem B, inertia track n = 3, force on the engine, X_max = 1.5 mm p-p (F = {:.3} N), 0.5-50 Hz:",
        inverse.force
    );
    outln!(
        "  continuation sweep: {} over {repeat} runs after {WARM_UP_RUNS} untimed; {points} points, {:.2} us per point (wall {:.2})  [target <= 2 ms, <= 2.5 us per point]",
        timings.describe(),
        ms(m) * 1e3 / points as f64,
        ms(timings.wall_median) * 1e3 / points as f64
    );
    if all {
        bench_level_set(&system, inverse.force, repeat);
        outln!("  inverse problem (F for X_max): {:.3} ms, {} sweeps", ms(inverse_time), inverse.sweeps_run);
    }
    Ok(ms(m) * 1e3 / points as f64)
}

/// Sweeps run before the timed ones (caches, branch predictors, the allocator's free lists and
/// the core's clock settle), not counted.
const WARM_UP_RUNS: usize = 5;

/// One timed run: its wall time, and from the thread's scheduler statistics its time on a core
/// and its time spent runnable but waiting for one (another process had the core).
#[derive(Clone, Copy)]
struct Timed {
    wall: Duration,
    on_cpu: Option<Duration>,
    waited: Option<Duration>,
}

/// The calling thread's clocks: its time on a core (`CLOCK_THREAD_CPUTIME_ID`, exact to the
/// nanosecond) and its time spent runnable but waiting for a core (Linux
/// `/proc/thread-self/schedstat`, brought up to date at each context switch: a run that never
/// waited reads an unchanged figure), the file kept open and re-read at offset 0.
struct SchedClock(Option<std::fs::File>);

impl SchedClock {
    fn open() -> Self {
        SchedClock(std::fs::File::open("/proc/thread-self/schedstat").ok())
    }

    /// Nanoseconds on a core and waiting for one, so far.
    fn read(&self) -> Option<(u64, u64)> {
        use std::os::unix::fs::FileExt;
        let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
        // SAFETY: clock_gettime writes one timespec to the pointer it is given, a local here.
        if unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) } != 0 {
            return None;
        }
        let on_cpu = ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64;
        let mut buf = [0u8; 96];
        let n = self.0.as_ref()?.read_at(&mut buf, 0).ok()?;
        let text = std::str::from_utf8(&buf[..n]).ok()?;
        let waited = text.split_whitespace().nth(1)?.parse::<u64>().ok()?;
        Some((on_cpu, waited))
    }
}

/// The timed runs' figures: medians of the wall time and of the time on a core, the best wall
/// time, and how many runs waited for a core.
struct Timings {
    wall_median: Duration,
    wall_best: Duration,
    cpu_median: Option<Duration>,
    /// The tenth and ninetieth percentiles of the time on a core.
    cpu_spread: Option<(Duration, Duration)>,
    waited_runs: usize,
    runs: usize,
}

impl Timings {
    fn of(runs: &[Timed]) -> Self {
        let cpu: Option<Vec<Duration>> = runs.iter().map(|r| r.on_cpu).collect();
        Timings {
            wall_median: median(runs.iter().map(|r| r.wall).collect()),
            wall_best: runs.iter().map(|r| r.wall).min().unwrap_or_default(),
            cpu_spread: cpu.as_ref().map(|c| (percentile(c.clone(), 0.1), percentile(c.clone(), 0.9))),
            cpu_median: cpu.map(median),
            // A wait below 20 us is the scheduler's own bookkeeping, not another process.
            waited_runs: runs.iter().filter(|r| r.waited.is_some_and(|w| w > Duration::from_micros(20))).count(),
            runs: runs.len(),
        }
    }

    /// The headline: the median time on a core where the scheduler tells it (the machine may
    /// be shared: a run that waits for a core meanwhile is not slower code), else the median
    /// wall time.
    fn headline(&self) -> Duration {
        self.cpu_median.unwrap_or(self.wall_median)
    }

    fn describe(&self) -> String {
        let wall = format!(
            "wall median {:.3} ms, best {:.3} ms; {} of {} runs waited for a core",
            ms(self.wall_median),
            ms(self.wall_best),
            self.waited_runs,
            self.runs
        );
        match self.cpu_median {
            Some(c) => {
                let (p10, p90) = self.cpu_spread.unwrap_or((c, c));
                format!("median {:.3} ms on a core (10-90 %: {:.3}-{:.3} ms; {wall})", ms(c), ms(p10), ms(p90))
            }
            None => format!("median {:.3} ms wall (best {:.3} ms)", ms(self.wall_median), ms(self.wall_best)),
        }
    }
}

/// `repeat` sweeps of `problem` after [`WARM_UP_RUNS`] untimed ones: each one's times, and
/// the points of a sweep.
fn time_sweeps(
    problem: &HbmProblem,
    settings: &ContinuationSettings,
    repeat: usize,
) -> Result<(Vec<Timed>, usize), Failure> {
    for _ in 0..WARM_UP_RUNS {
        sweep(problem, settings, &mut NoObserver)?;
    }
    let clock = SchedClock::open();
    let mut times = Vec::with_capacity(repeat);
    let mut points = 0;
    for _ in 0..repeat {
        let before = clock.read();
        let t = Instant::now();
        let s = sweep(problem, settings, &mut NoObserver)?;
        let wall = t.elapsed();
        let after = clock.read();
        let delta = before.zip(after).map(|((c0, w0), (c1, w1))| {
            (Duration::from_nanos(c1.saturating_sub(c0)), Duration::from_nanos(w1.saturating_sub(w0)))
        });
        times.push(Timed { wall, on_cpu: delta.map(|d| d.0), waited: delta.map(|d| d.1) });
        points = s.points.len();
    }
    Ok((times, points))
}

/// The shipped 6-DOF powertrain (`data/models/powertrain_3d.toml`), X_max = 1 mm p-p on its
/// hydraulic axis, 0.5-50 Hz: a sweep per point beside system B's (`per_point_b_us`).
fn bench_space(repeat: usize, per_point_b_us: f64) -> Result<(), Failure> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/models/powertrain_3d.toml");
    let model = mountfrf::app::model_file::load_model(&path, None).map_err(|e| anyhow::anyhow!("{e}"))?;
    let system = &model.system;
    let settings = ContinuationSettings::default();
    let inverse = mountfrf::analysis::force_for_x_max(system, 1e-3, &settings)?;
    let problem = HbmProblem::new(system, inverse.force);
    let (times, points) = time_sweeps(&problem, &settings, repeat)?;
    let timings = Timings::of(&times);
    let m = timings.headline();
    let per_point = ms(m) * 1e3 / points as f64;
    outln!(
        "
6-DOF powertrain (data/models/powertrain_3d.toml, {} unknowns per harmonic), X_max = 1 mm p-p on engine.w (force scale {:.4}), 0.5-50 Hz:",
        system.dim(),
        inverse.force / model.first_force_n
    );
    outln!(
        "  continuation sweep: {} over {repeat} runs; {points} points, {per_point:.2} us per point = {:.2}x system B's  [target <= 3x]",
        timings.describe(),
        per_point / per_point_b_us
    );
    Ok(())
}

/// A 1000-case system-B study at a given force (engine mass times chassis stiffness, 40 x 25),
/// 0.5-50 Hz, on all cores, with the cheap check of every case (`--check residual`); then 100
/// cases with the full level-set check (`--check level-set`), whose grid costs most of a case;
/// then 1000 forces with the full check, where one grid serves every case.
fn bench_study() -> Result<(), Failure> {
    use mountfrf::analysis::report::Forcing;
    use mountfrf::analysis::study::{Check, Study, StudyBase, Vary};
    let threads = rayon::current_num_threads();
    outln!("\nstudies of system B (inertia track n = 3, F = 200 N unless varied, 0.5-50 Hz) on {threads} threads:");
    let grid = ["m_e_kg=100:160:40", "k_c_n_per_m=15e3:25e3:25"];
    let runs = [
        (Check::Residual, grid.to_vec(), "m_e x k_c, check residual ", "  [target: 1000 cases <= 2000 ms]"),
        (
            Check::LevelSet,
            vec!["m_e_kg=100:160:4", "k_c_n_per_m=15e3:25e3:25"],
            "m_e x k_c, check level-set",
            "  [target: 1000 cases <= 4 s]",
        ),
        (
            Check::LevelSet,
            vec!["force_n=100:250:200"],
            "force alone, check level-set (one grid)",
            "  [target: 1000 cases <= 4 s]",
        ),
    ];
    for (check, vary, name, target) in runs {
        let vary = vary.iter().map(|v| Vary::parse(v)).collect::<Result<Vec<_>, _>>().map_err(anyhow::Error::from)?;
        let base = StudyBase {
            system: mountfrf::model::system::SystemKind::B,
            table: mountfrf::model::table::paper_table(mountfrf::model::table::MountKind::InertiaTrack),
            table_name: "data/inertia_track.toml".into(),
            order: 3,
            force_on: ForceOn::Engine,
            bodies: Default::default(),
            forcing: Forcing::ForceN(200.0),
            settings: ContinuationSettings::default(),
            check,
        };
        let study = Study::new(base, vary).map_err(anyhow::Error::from)?;
        let (t, cpu0) = (Instant::now(), cpu_seconds());
        let r = study.run(&|_| {});
        let elapsed = t.elapsed();
        let cpu = cpu_seconds().zip(cpu0).map(|(b, a)| b - a);
        let ok =
            r.cases.iter().filter(|c| c.completed && c.agreement.as_ref().is_some_and(|a| a.within_tolerance)).count();
        let n = r.cases.len();
        outln!(
            "  {n:>4} cases, {name}: {:.0} ms wall, {} ({:.2} ms per case per thread; {:.1} s per 1000 cases), {ok} complete and checked{}",
            ms(elapsed),
            cpu.map_or("CPU ?".into(), |c| format!("CPU {:.0} ms = {:.0} % of {threads} cores", c * 1e3, 100.0 * c / (elapsed.as_secs_f64() * threads as f64))),
            ms(elapsed) * threads as f64 / n as f64,
            elapsed.as_secs_f64() * 1000.0 / n as f64,
            target
        );
    }
    Ok(())
}

/// Cost as the system grows: for each chain size, the whole `sweep --model` analysis (sweep,
/// stability at every point, maxima and their modes, frozen-mount check, stepped sine,
/// decoupling table) and the continuation sweep alone, with the time per point.
fn bench_chains(sizes: &[usize]) -> Result<(), Failure> {
    use mountfrf::analysis::report::{analyse, Forcing};
    outln!("\nchains of N 2 kg masses on N hardening Kelvin-Voigt mounts, 1 N on the last, 1-100 Hz (sweep --model, every check):");
    let settings = ContinuationSettings { freq_from_hz: 1.0, freq_to_hz: 100.0, ..Default::default() };
    let mut last: Option<(usize, f64)> = None;
    for &n in sizes.iter().filter(|&&n| n > 0) {
        let text = mountfrf::analysis::chain::chain_model_text(n);
        let model = mountfrf::app::model_file::model_from_text(&text, Path::new("chain.toml"), None)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let system = &model.system;
        let t = Instant::now();
        let s = sweep(&HbmProblem::new(system, model.first_force_n), &settings, &mut NoObserver)?;
        let sweep_time = t.elapsed();
        let t = Instant::now();
        let case = analyse(system, Forcing::ForceN(model.first_force_n), &settings, None, serde_json::Value::Null)?;
        let _ = mountfrf::analysis::decoupling::decoupling_table(system);
        let total = t.elapsed();
        let points = case.sweep.points.len().max(1);
        let per_point = ms(total) / points as f64;
        let growth = last.map_or(String::new(), |(m, p)| {
            format!(
                ", per point x{:.1} for N x{:.0} (N^{:.2})",
                per_point / p,
                n as f64 / m as f64,
                (per_point / p).ln() / (n as f64 / m as f64).ln()
            )
        });
        let target = match n {
            16 => "  [target <= 3 s]",
            32 => "  [target <= 10 s]",
            _ => "",
        };
        let computed = case.stability.points.iter().filter(|p| p.computed).count();
        outln!(
            "  N = {n:>3} ({} unknowns per harmonic): {:.0} ms, {points} points, {:.3} ms per point{growth}; the sweep alone {:.0} ms ({} points); stability's eigenvalues at {computed} points{target}",
            system.dim(),
            ms(total),
            per_point,
            ms(sweep_time),
            s.points.len()
        );
        last = Some((n, per_point));
    }
    Ok(())
}

/// The level set of the same case: grid and contour together, then the contour of a stored grid.
fn bench_level_set(system: &System, force: f64, repeat: usize) {
    let mut ltimes = Vec::with_capacity(repeat);
    let mut nbranches = 0;
    let mut vertices = 0;
    let lrepeat = (repeat / 10).max(3);
    for _ in 0..lrepeat {
        let t = Instant::now();
        let grid = LevelGrid::new(system, &GridSettings::default());
        let b = grid.branches(system, force);
        ltimes.push(t.elapsed());
        nbranches = b.len();
        vertices = b.iter().map(|x| x.points.len()).sum();
    }
    let grid = LevelGrid::new(system, &GridSettings::default());
    let mut ctimes = Vec::with_capacity(repeat);
    for _ in 0..repeat {
        let t = Instant::now();
        let _ = grid.branches(system, force);
        ctimes.push(t.elapsed());
    }
    let gs = GridSettings::default();
    outln!(
        "  level set: grid ({} x {} points) + contour, median {:.3} ms over {lrepeat} runs; contour of the stored grid alone {:.3} ms; {nbranches} branches, {vertices} vertices",
        gs.freq_count,
        gs.x_count,
        ms(median(ltimes)),
        ms(median(ctimes))
    );
}

/// Every figure of the paper computed in this process, no output.
fn bench_paper_compute(scenarios: &[Scenario], paper_repeat: usize) -> Result<(), Failure> {
    let mut compute = Vec::new();
    for _ in 0..paper_repeat {
        let t = Instant::now();
        let mut ws = Workspace::default();
        for s in scenarios {
            compute_figure(s, &mut ws, &mut NoRunObserver).map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        compute.push(t.elapsed());
    }
    outln!("\nthe whole paper ({} scenarios):", scenarios.len());
    outln!("  compute only: median {:.1} ms over {} runs  [target <= 500 ms]", ms(median(compute)), paper_repeat);
    Ok(())
}

/// `mountfrf paper` as a child process with every output, timed from outside.
fn bench_paper_run(paper_repeat: usize) -> Result<(), Failure> {
    let exe = std::env::current_exe().map_err(|e| anyhow::anyhow!("{e}"))?;
    let dir = std::env::temp_dir().join(format!("mountfrf-bench-{}", std::process::id()));
    let mut wall = Vec::new();
    let mut child_peak = None;
    for _ in 0..paper_repeat {
        let _ = std::fs::remove_dir_all(&dir);
        let t = Instant::now();
        let out = std::process::Command::new(&exe)
            .args(["paper", "--quiet", "--report-memory", "--out"])
            .arg(&dir)
            .output()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        wall.push(t.elapsed());
        if !out.status.success() {
            return Err(anyhow::anyhow!("the paper run failed: {}", String::from_utf8_lossy(&out.stderr)).into());
        }
        let stdout = String::from_utf8_lossy(&out.stdout);
        child_peak = stdout.lines().find_map(|l| l.strip_prefix("peak memory: ").map(|s| s.to_string()));
    }
    let rrd = std::fs::metadata(dir.join("paper.rrd")).map(|m| m.len()).unwrap_or(0);
    let files = std::fs::read_dir(&dir).map(|d| d.count()).unwrap_or(0);
    outln!(
        "  `mountfrf paper` (recording, SVG, PNG, CSV, JSON, markdown): median {:.1} ms wall over {} runs  [target <= 1000 ms]; {files} files, paper.rrd {:.0} KiB; peak memory {}",
        ms(median(wall)),
        paper_repeat,
        rrd as f64 / 1024.0,
        child_peak.unwrap_or_else(|| "?".into())
    );
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}
