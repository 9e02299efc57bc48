//! `mountfrf sweep`: one nonlinear frequency response, on the terminal and as JSON.

use super::system_flags::{ForceOnArg, SystemArg};
use super::{bad_input, incomplete, Failure};
use super::{build_mount, load_table, output_paths, MountArg};
use mountfrf::analysis::report::{analyse_watched, CaseReport, Forcing};
use mountfrf::analysis::AnalysisError;
use mountfrf::app::model_file::load_model;
use mountfrf::model::mount::QuasiLinearMount;
use mountfrf::model::system::{quarter_vehicle, Bodies, ForceOn, System, SystemKind};
use mountfrf::model::table::MountTable;
use mountfrf::solve::continuation::ContinuationSettings;
use std::path::PathBuf;

#[derive(clap::Args)]
// Negative numbers are values (and get the flag's own message), not unknown flags.
#[command(allow_negative_numbers = true)]
#[command(group(clap::ArgGroup::new("level").required(true).args(["x_max", "force", "force_scale"])))]
#[command(group(clap::ArgGroup::new("which").required(true).args(["system", "model"])))]
#[command(group(clap::ArgGroup::new("data").multiple(true).args(["table", "model"])))]
pub struct SweepArgs {
    /// Quarter-vehicle model of Fig. 1: a (engine on a rigid base) or b (engine-mount-chassis).
    #[arg(long, value_enum)]
    system: Option<SystemArg>,
    /// A model file (TOML: bodies, springs, mounts, forces; see data/models/).
    #[arg(long, conflicts_with_all = ["system", "table", "force_on"])]
    model: Option<PathBuf>,
    /// Model files: the mount whose largest X --x-max sets (default: the first in the file).
    #[arg(long, requires = "model")]
    target_mount: Option<String>,
    /// Model files: multiply every force of the file by S.
    #[arg(long, requires = "model")]
    force_scale: Option<f64>,
    #[arg(long, value_enum, default_value = "inertia-track")]
    mount: MountArg,
    /// Polynomial order of k_u(X) (the free decoupler fits all its parameters with this order).
    #[arg(long, default_value_t = 3)]
    order: usize,
    /// Where the force F cos wt acts (default engine; system A: always the engine).
    #[arg(long, value_enum)]
    force_on: Option<ForceOnArg>,
    /// Target largest mount amplitude on the connected branch, mm p-p (the force is solved for).
    #[arg(long)]
    x_max: Option<f64>,
    /// Force amplitude, N (0-p).
    #[arg(long)]
    force: Option<f64>,
    /// Start of the sweep, Hz (a start above --to sweeps downward).
    #[arg(long, default_value_t = 0.5)]
    from: f64,
    /// End of the sweep, Hz.
    #[arg(long, default_value_t = 50.0)]
    to: f64,
    /// A mount table of your own (TOML, as written by `mountfrf estimate`).
    #[arg(long)]
    table: Option<PathBuf>,
    /// Parametric bootstrap with N samples of the table's per-amplitude parameters (drawn from
    /// the estimate's covariance, `ln_covariance`, refitted, one sweep each at the nominal force).
    /// With --model: every table with `ln_covariance` (mounts on the same table share each sample).
    #[arg(long, value_name = "N", requires = "data")]
    uncertainty: Option<usize>,
    /// Seed of the bootstrap (the same seed gives the same result).
    #[arg(long, default_value_t = 1, requires = "uncertainty")]
    seed: u64,
    /// Write the full result as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Every point of every branch as CSV: branch, frequency, force, X, stability, each
    /// coordinate's amplitude and phase, each mount's X and transmitted force.
    #[arg(long)]
    csv: Option<PathBuf>,
    #[command(flatten)]
    response: super::response_flags::ResponseFlags,
    /// Model files: the decoupling table as decoupling.svg, .png and .csv in this folder.
    #[arg(long, value_name = "DIR", requires = "model")]
    figures: Option<PathBuf>,
    /// 6-DOF model files: save a recording with the 3-D view (the operating deflection shape on
    /// the frequency timeline, one cycle animated), the decoupling table and each axis's X.
    #[arg(long, value_name = "FILE.rrd", requires = "model", conflicts_with_all = ["connect", "spawn"])]
    save: Option<PathBuf>,
    /// 6-DOF model files: stream that recording to a running viewer (also saved to powertrain_3d.rrd).
    #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = super::output::DEFAULT_URL, requires = "model", conflicts_with = "spawn")]
    connect: Option<String>,
    /// 6-DOF model files: start a viewer and stream that recording to it.
    #[arg(long, requires = "model")]
    spawn: bool,
    /// No progress on stderr.
    #[arg(long)]
    quiet: bool,
    /// The stepped-sine curves on the rig's grid: --from to --to in steps of DF Hz, up then
    /// down, every step solved at its frequency on the branch the rig is on (JSON `stepped_grid`).
    #[arg(long, value_name = "DF")]
    step_hz: Option<f64>,
    /// Those curves as a rig record (the CSV `compare --measured` reads).
    #[arg(long, value_name = "F.csv", requires = "step_hz")]
    stepped_csv: Option<PathBuf>,
}

pub fn run(args: &SweepArgs) -> Result<u8, Failure> {
    if let Some(path) = &args.model {
        return run_model(args, path);
    }
    let kind = args.mount.into();
    let (table, name) = load_table(kind, args.table.as_deref())?;
    let mount = build_mount(&table, args.order, &name)?;
    let (system_kind, force_on) = placement(args)?;
    check_band(args)?;
    let forcing = forcing(args)?;
    let system = quarter_vehicle(system_kind, &mount, &Bodies::default(), force_on);
    check_target(&system, args)?;
    check_no_recording(args)?;
    check_json_path(args, &output_paths::table_input(args.table.as_deref()))?;
    let csv = args.stepped_csv.as_deref();
    super::stepped_grid::check(
        args.step_hz,
        csv,
        (args.from, args.to),
        &output_paths::table_input(args.table.as_deref()),
    )?;
    let settings = ContinuationSettings { freq_from_hz: args.from, freq_to_hz: args.to, ..Default::default() };
    let inputs = serde_json::json!({
        "system": format!("{:?}", args.system.unwrap_or(SystemArg::A)).to_lowercase(),
        "mount": kind.label(),
        "order": args.order,
        "force_on": force_on.label(),
        "x_max_pp_mm": args.x_max,
        "force_n": args.force,
        "from_hz": args.from,
        "to_hz": args.to,
        "table": name,
    });
    let started = std::time::Instant::now();
    let progress = super::interrupt::case_progress("sweep", args.quiet);
    let mut case = analyse_watched(&system, forcing, &settings, None, inputs, &progress).map_err(analysis_failure)?;
    progress.finish();
    case.report.notes.extend(mountfrf::analysis::plausible::warnings(&system, (args.from, args.to), args.x_max));
    data_range_notes(&mut case.report, &system, args);
    args.response.apply(&mut case, &system, &settings);
    super::stepped_grid::compute(args.step_hz, &system, &mut case.report, (args.from, args.to))?;
    if let Some(n) = args.uncertainty.filter(|_| !case.report.interrupted) {
        case.report.uncertainty =
            Some(bootstrap_case(args, (&table, &name), (system_kind, force_on), case.report.force_n, &settings, n)?);
    }
    let r = &case.report;
    print_summary(r, started.elapsed());
    print_results(r);
    for note in &r.notes {
        eprintln!("warning: {note}");
    }
    write_json(r, args.json.as_deref())?;
    write_csv(r, args.csv.as_deref())?;
    super::stepped_grid::finish(r, args.stepped_csv.as_deref())?;
    if let Some(code) = super::interrupt::interrupted_exit(r) {
        return Ok(code);
    }
    if !r.stop.is_completed() {
        // Say how far a sweep over this band can go.
        let row = mountfrf::analysis::largest_converging_force(&system, args.order, &settings, r.force_n);
        outln!(
            "  the largest force whose sweep completes the band is {:.3} N (X_max = {:.4} mm p-p){}",
            row.largest_force_n,
            row.x_max_pp_mm,
            if args.x_max.is_some() { "" } else { "; or ask for a target with --x-max" }
        );
    }
    let checked = r.agreement.as_ref().is_some_and(|a| a.within_tolerance);
    Ok(match (r.stop.is_completed(), checked) {
        (false, _) => 3,
        (true, false) => {
            eprintln!("the result failed its check against the level set (see above)");
            5
        }
        (true, true) => 0,
    })
}

/// The mounts that work outside their tables' amplitudes on the connected branch (JSON
/// `mounts_beyond_data_range`, a note per mount), and an `X_max` at an end of the band.
fn data_range_notes(r: &mut CaseReport, system: &mountfrf::model::system::System, args: &SweepArgs) {
    use mountfrf::analysis::data_range;
    let stretches =
        r.branches.first().map_or_else(Vec::new, |b| data_range::mounts_beyond_data_range(system, &b.points));
    r.notes.extend(data_range::warnings(&stretches));
    r.notes.extend(data_range::x_max_at_band_edge(r.x_max_freq_hz, (args.from, args.to), r.x_max_pp_mm));
    r.mounts_beyond_data_range = Some(stretches);
}

fn analysis_failure(e: AnalysisError) -> Failure {
    match e {
        AnalysisError::Unreachable { .. } => incomplete(e),
        AnalysisError::Unverified { .. } => Failure { code: 5, error: e.into() },
        AnalysisError::Invalid(_) => bad_input(e),
        e => e.into(),
    }
}

/// `--json` before the sweep: not an input, and writable.
fn check_json_path(args: &SweepArgs, inputs: &[(PathBuf, String)]) -> Result<(), Failure> {
    if let Some(json) = &args.json {
        output_paths::check_output("--json", json, inputs)?;
    }
    if let Some(csv) = &args.csv {
        output_paths::check_output("--csv", csv, inputs)?;
    }
    Ok(())
}

/// `--csv`: every point of every branch (`sinks::files::sweep_csv`).
fn write_csv(r: &CaseReport, path: Option<&std::path::Path>) -> Result<(), Failure> {
    if let Some(path) = path {
        mountfrf::sinks::files::atomic::write_atomic(path, mountfrf::sinks::files::sweep_csv::branches_csv(r))
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
        outln!("  wrote {}", path.display());
    }
    Ok(())
}

fn write_json(r: &CaseReport, path: Option<&std::path::Path>) -> Result<(), Failure> {
    if let Some(path) = path {
        let text = serde_json::to_string_pretty(&r)?;
        mountfrf::sinks::files::atomic::write_atomic(path, text)
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
        outln!("  wrote {}", path.display());
    }
    Ok(())
}

/// `sweep --model FILE.toml`: the file's system, its forces scaled by one factor (given, or
/// found so that the target mount's largest X on the connected branch is `--x-max`).
fn run_model(args: &SweepArgs, path: &std::path::Path) -> Result<u8, Failure> {
    if args.order != 3 || args.mount != MountArg::InertiaTrack {
        return Err(bad_input(anyhow::anyhow!(
            "--mount and --order belong to --system: a model file names each mount's table and order"
        )));
    }
    let model = load_model(path, args.target_mount.as_deref()).map_err(bad_input)?;
    check_band(args)?;
    let forcing = match (args.force_scale, args.force) {
        (Some(s), _) if s.is_finite() && s > 0.0 => Forcing::ForceN(s * model.first_force_n),
        (Some(s), _) => return Err(bad_input(anyhow::anyhow!("--force-scale {s}: give a positive factor"))),
        _ => forcing(args)?,
    };
    let system = &model.system;
    check_target(system, args)?;
    check_model_outputs(args, path, &model)?;
    let csv = args.stepped_csv.as_deref();
    super::stepped_grid::check(args.step_hz, csv, (args.from, args.to), &output_paths::model_inputs(path))?;
    let settings = ContinuationSettings { freq_from_hz: args.from, freq_to_hz: args.to, ..Default::default() };
    let target = &system.mounts[system.target_mount()].name;
    let inputs = serde_json::json!({
        "model": path.display().to_string(),
        "target_mount": target,
        "x_max_pp_mm": args.x_max,
        "force_scale": args.force_scale,
        "force_n": args.force,
        "from_hz": args.from,
        "to_hz": args.to,
    });
    let started = std::time::Instant::now();
    let progress = super::interrupt::case_progress("sweep", args.quiet);
    let mut case = analyse_watched(system, forcing, &settings, None, inputs, &progress).map_err(analysis_failure)?;
    progress.finish();
    case.report.notes.extend(model.warnings.iter().cloned());
    case.report.notes.extend(mountfrf::analysis::plausible::warnings(system, (args.from, args.to), args.x_max));
    data_range_notes(&mut case.report, system, args);
    args.response.apply(&mut case, system, &settings);
    super::stepped_grid::compute(args.step_hz, system, &mut case.report, (args.from, args.to))?;
    case.report.force_scale = Some(case.report.force_n / model.first_force_n);
    let table = mountfrf::analysis::decoupling::decoupling_table(system);
    if let Some(table) = &table {
        case.report.modes_at = Some(table.modes_at.clone());
        case.report.modes = table.modes.clone();
    }
    if let Some(n) = args.uncertainty.filter(|_| !case.report.interrupted) {
        let (report, notes) = bootstrap_model(args, (path, &model), case.report.force_n, &settings, n)?;
        case.report.uncertainty = Some(report);
        case.report.notes.extend(notes);
    }
    if let Some(a) = case.report.agreement.as_mut().filter(|a| a.frozen_mounts.is_none()) {
        // One mount: the level set checked the sweep; the frozen-mount check is reported too.
        let problem = mountfrf::solve::hbm::HbmProblem::new(system, case.report.force_n);
        a.frozen_mounts = Some(mountfrf::analysis::frozen_mount_check(&problem, &case.sweep));
    }
    let r = &case.report;
    print_model_case(r, started.elapsed(), target);
    write_json(r, args.json.as_deref())?;
    write_csv(r, args.csv.as_deref())?;
    super::stepped_grid::finish(r, args.stepped_csv.as_deref())?;
    write_model_outputs(args, path, &model, &case, table)?;
    let r = &case.report;
    if let Some(code) = super::interrupt::interrupted_exit(r) {
        return Ok(code);
    }
    let checked = r.agreement.as_ref().is_none_or(|a| a.within_tolerance);
    Ok(match (r.stop.is_completed(), checked) {
        (false, _) => 3,
        (true, false) => {
            eprintln!("the result failed its check against the second solver (see above)");
            5
        }
        (true, true) => 0,
    })
}

/// A model file's case on the terminal: the summary, the forces at `X_max`, the decoupling
/// table, the maxima, branches, jumps, the uncertainty and the notes.
fn print_model_case(r: &CaseReport, elapsed: std::time::Duration, target: &str) {
    print_summary(r, elapsed);
    outln!(
        "  force scale {:.6} on the file's forces; X is mount `{target}`; every mount near X_max: {}",
        r.force_scale.unwrap_or(f64::NAN),
        mounts_at_x_max(r)
    );
    outln!("  force each mount passes near X_max (N 0-p): {}", at_x_max(r, "transmitted_force_n", "N"));
    print_decoupling(r);
    print_results(r);
    for note in &r.notes {
        outln!("  note: {note}");
    }
}

/// The maxima (of X, of each response and of a chosen quantity), the branches, the jumps and
/// the uncertainty of a case.
fn print_results(r: &CaseReport) {
    print_maxima(r);
    super::response_flags::print_quantity_maxima(r);
    print_branches(r);
    print_jumps(r);
    print_uncertainty(r);
}

/// `--save`/`--connect`/`--spawn` of a `--system` sweep: refused, not ignored (its recording is
/// the 3-D view of a 6-DOF model file).
fn check_no_recording(args: &SweepArgs) -> Result<(), Failure> {
    if args.save.is_some() || args.connect.is_some() || args.spawn {
        return Err(bad_input(anyhow::anyhow!(
            "--save/--connect/--spawn: a sweep's recording is the 3-D view of a 6-DOF model file (--model); for system {} use `mountfrf run` with a scenario (data/scenarios/fig8.toml, say) or `mountfrf paper` for its recording",
            format!("{:?}", args.system.unwrap_or(SystemArg::A))
        )));
    }
    Ok(())
}

/// Before computing: `--json`, `--csv` and `--save` are no input and writable, and a
/// recording is asked of a 6-DOF model only.
fn check_model_outputs(
    args: &SweepArgs,
    path: &std::path::Path,
    model: &mountfrf::model::file::Model,
) -> Result<(), Failure> {
    let recording = args.save.is_some() || args.connect.is_some() || args.spawn;
    if recording && model.geometry.is_none() {
        return Err(bad_input(anyhow::anyhow!(
            "--save/--connect/--spawn: the 3-D view needs a 6-DOF model (bodies with a 3x3 inertia_kg_m2); {} is planar: use `mountfrf run` with a scenario on it for its recording",
            path.display()
        )));
    }
    let inputs = output_paths::model_inputs(path);
    check_json_path(args, &inputs)?;
    // A missing folder for the recording is created when it is opened.
    if let Some(rrd) = args.save.as_ref().filter(|p| p.parent().is_none_or(|d| d.as_os_str().is_empty() || d.is_dir()))
    {
        output_paths::check_output("--save", rrd, &inputs)?;
    }
    Ok(())
}

/// `--figures`: the decoupling table's files; `--save`/`--connect`/`--spawn`: the 3-D recording.
fn write_model_outputs(
    args: &SweepArgs,
    path: &std::path::Path,
    model: &mountfrf::model::file::Model,
    case: &mountfrf::analysis::report::Case,
    table: Option<mountfrf::analysis::decoupling::DecouplingTable>,
) -> Result<(), Failure> {
    let title = model.system.name.clone();
    if let Some(dir) = &args.figures {
        std::fs::create_dir_all(dir)
            .map_err(|e| bad_input(anyhow::anyhow!("--figures {}: cannot create the folder: {e}", dir.display())))?;
        match &table {
            Some(t) => {
                for p in mountfrf::sinks::files::decoupling::write_files(&format!("{title}: decoupling table"), t, dir)?
                {
                    outln!("  wrote {}", p.display());
                }
            }
            None => eprintln!("warning: --figures: no decoupling table (the mass matrix is not positive definite)"),
        }
    }
    if args.save.is_none() && args.connect.is_none() && !args.spawn {
        return Ok(());
    }
    let Some(geometry) = &model.geometry else { return Ok(()) };
    let fig = mountfrf::figure::space::SpaceFigure::new(&title, geometry, &model.system, &case.sweep, table);
    let curves = axis_curves(&case.report);
    let out = super::output::OutputArgs::recording_only(
        args.figures.clone().unwrap_or_else(|| PathBuf::from(".")),
        args.save.clone(),
        args.connect.clone(),
        args.spawn,
        true,
    );
    let name = path.file_stem().map_or("model".into(), |s| s.to_string_lossy().to_string());
    let (rec, destination, saved) = super::output::open_recording(&out, &name)?;
    let quantities = super::response_flags::recording_curves(&case.report);
    let written = mountfrf::sinks::space_recording::record_space_with(&rec, &fig, &curves, &quantities);
    super::output::complete_recording(&rec, &saved, written)?;
    outln!("  recording {destination} (displacements magnified {}x in the 3-D view)", fig.magnification);
    Ok(())
}

/// Each mount axis's X (mm p-p) along the connected branch, from the report's points.
fn axis_curves(r: &CaseReport) -> Vec<(String, Vec<[f64; 2]>)> {
    let Some(branch) = r.branches.first() else { return Vec::new() };
    let names: Vec<String> = branch
        .points
        .first()
        .and_then(|p| p.get("mounts_pp_mm"))
        .and_then(|m| m.as_object())
        .map(|m| m.keys().cloned().collect())
        .unwrap_or_default();
    names
        .into_iter()
        .map(|name| {
            let pts = branch
                .points
                .iter()
                .filter_map(|p| Some([p["freq_hz"].as_f64()?, p["mounts_pp_mm"][&name].as_f64()?]))
                .collect();
            (name, pts)
        })
        .collect()
}

/// The undamped modes and their kinetic-energy distribution (the decoupling table).
fn print_decoupling(r: &CaseReport) {
    let Some(at) = &r.modes_at else { return };
    outln!("  undamped modes ({at}); kinetic energy % per coordinate:");
    for (k, m) in r.modes.iter().enumerate() {
        let big: Vec<String> = m
            .energy
            .iter()
            .filter(|(_, e)| e.as_f64().is_some_and(|e| e.abs() >= 0.05))
            .map(|(c, e)| format!("{c} {:.1}", e.as_f64().unwrap_or(f64::NAN) * 100.0))
            .collect();
        outln!("    {:2}: {:8.3} Hz  {}", k + 1, m.freq_hz, big.join(", "));
    }
}

/// Every mount's X (mm p-p) at the connected branch's point nearest `X_max`.
fn mounts_at_x_max(r: &CaseReport) -> String {
    at_x_max(r, "mounts_pp_mm", "mm")
}

/// The entries of a point's map `key` at the connected branch's point nearest `X_max`.
fn at_x_max(r: &CaseReport, key: &str, unit: &str) -> String {
    let Some(branch) = r.branches.first() else { return "-".into() };
    let nearest = branch.points.iter().min_by(|a, b| {
        let d = |p: &serde_json::Map<String, serde_json::Value>| {
            (p["freq_hz"].as_f64().unwrap_or(f64::NAN) - r.x_max_freq_hz).abs()
        };
        d(a).total_cmp(&d(b))
    });
    match nearest.and_then(|p| p.get(key)).and_then(|m| m.as_object()) {
        Some(m) => m
            .iter()
            .map(|(k, v)| format!("{k} {:.4} {unit}", v.as_f64().unwrap_or(f64::NAN)))
            .collect::<Vec<_>>()
            .join(", "),
        None => "-".into(),
    }
}

/// The system and where the force acts; system A has no chassis to push on.
fn placement(args: &SweepArgs) -> Result<(SystemKind, ForceOn), Failure> {
    let system_kind = match args.system {
        Some(SystemArg::A) | None => SystemKind::A,
        Some(SystemArg::B) => SystemKind::B,
    };
    let force_on = match args.force_on {
        Some(ForceOnArg::Engine) | None => ForceOn::Engine,
        Some(ForceOnArg::Chassis) => ForceOn::Chassis,
    };
    if matches!(system_kind, SystemKind::A) && matches!(force_on, ForceOn::Chassis) {
        return Err(bad_input(anyhow::anyhow!("--force-on chassis: system A has no chassis; use --system b")));
    }
    Ok((system_kind, force_on))
}

fn check_band(args: &SweepArgs) -> Result<(), Failure> {
    super::system_flags::check_band_hz(args.from, args.to)
}

fn forcing(args: &SweepArgs) -> Result<Forcing, Failure> {
    super::system_flags::forcing_of(args.x_max, args.force)
}

/// A target where the fit is non-physical is the input's fault, as in a scenario; one that no
/// force reaches for other reasons is found out only by solving (exit code 3).
fn check_target(system: &System, args: &SweepArgs) -> Result<(), Failure> {
    let Some(x) = args.x_max else { return Ok(()) };
    if let Some((name, _)) = system.violated_constraint(x * 1e-3) {
        let limit = system.amplitude_limit(x * 1e-3).map_or(0.0, |l| l.0 * 1e3);
        return Err(bad_input(anyhow::anyhow!(
            "--x-max {x}: X_max = {x} mm p-p lies where {name} <= 0 (the {} fit is positive only below {limit:.3} mm p-p): lower the target or change {}",
            if args.model.is_some() { "target mount's".to_string() } else { format!("order-{}", args.order) },
            if args.model.is_some() { "the mount's `order`" } else { "--order" }
        )));
    }
    Ok(())
}

/// The force, X_max and how the sweep went.
fn print_summary(r: &CaseReport, elapsed: std::time::Duration) {
    outln!("{}", r.system);
    outln!("  F = {:.4} N (0-p)   X_max = {:.4} mm p-p at {:.3} Hz", r.force_n, r.x_max_pp_mm, r.x_max_freq_hz);
    outln!(
        "  sweep: {} points, {} rejected steps, {} ({} sweeps, {:.1} ms)",
        r.stats.points,
        r.stats.rejected_steps,
        r.stop_description,
        r.sweeps_run,
        elapsed.as_secs_f64() * 1e3
    );
}

/// Local maxima of the mount amplitude and of every response, then the turning points.
fn print_maxima(r: &CaseReport) {
    // What the mode numbers below count: every mode of the system, excited or not (two
    // identical mounts in parallel bring a mode no force on the body excites).
    let modes: Vec<String> =
        r.linear_modes_hz.iter().enumerate().map(|(k, f)| format!("{}: {f:.3} Hz", k + 1)).collect();
    outln!("  modes of the system frozen at the data's smallest amplitude: {}", modes.join(", "));
    outln!("  local maxima of X (mount amplitude):");
    for m in &r.maxima {
        outln!(
            "    {:8.3} Hz  {:8.4} mm p-p  mode {}",
            m.freq_hz,
            m.x_pp_mm,
            m.mode.map_or("-".into(), |m| m.to_string())
        );
    }
    outln!("  local maxima of each response:");
    for p in &r.response_maxima {
        outln!(
            "    {:>3} {:8.3} Hz  {:9.4} {} p-p  (X = {:.4} mm)  mode {}",
            p.response,
            p.freq_hz,
            p.x_pp_mm,
            if mountfrf::model::space::is_rotation(&p.response) { "mrad" } else { "mm" },
            p.mount_x_pp_mm,
            p.mode.map_or("-".into(), |m| m.to_string())
        );
    }
    for t in &r.turning_points {
        outln!("  turning point at {:.4} Hz, X = {:.4} mm p-p", t.freq_hz, t.x_pp_mm);
    }
}

/// Isolated branches from the level set, and how closely both methods agree.
fn print_branches(r: &CaseReport) {
    for b in r.branches.iter().filter(|b| !b.connected) {
        outln!(
            "  isolated branch ({:?}, {} points): max X = {:.4} mm p-p at {:.3} Hz{}{}{}",
            b.kind,
            b.points.len(),
            b.max_x_pp_mm,
            b.max_freq_hz,
            if b.exceeds_x_max { " — exceeds X_max: a steady state the sweep misses" } else { "" },
            if b.beyond_data_range { " (beyond the data's amplitudes)" } else { "" },
            if b.reaches_amplitude_limit { " (runs into the non-physical amplitude limit)" } else { "" },
        );
        outln!(
            "    points by {}{}",
            b.method.replace('_', " "),
            b.trace.as_ref().map(|t| format!("; continuation from it: {t}")).unwrap_or_default()
        );
    }
    for n in &r.isolated_notes {
        outln!("  note: {n}");
    }
    if !r.x_max_refined {
        outln!("  note: X_max could not be placed exactly; the largest computed point stands in (refined: false)");
    }
    let frozen = r.agreement.as_ref().and_then(|a| a.frozen_mounts.as_ref());
    if let Some(f) = frozen {
        outln!(
            "  every mount frozen at its X_i reproduces every X_i: largest relative mismatch {:.1e} (mount `{}` at {:.3} Hz) over {} points",
            f.max_relative_mismatch, f.worst_mount, f.worst_freq_hz, f.points_compared
        );
    }
    let outside = |a: &mountfrf::analysis::Agreement| {
        if a.within_tolerance {
            String::new()
        } else {
            format!(" — OUTSIDE the tolerance {:.0e}", a.tolerance)
        }
    };
    match r.agreement.as_ref().filter(|a| a.vertices_compared > 0 || frozen.is_none()) {
        Some(a) => outln!(
            "  continuation vs level set: |G - F|/F <= {:.1e}, |dX|/X <= {:.1e} over {} vertices, X_max differs by {:.1e}{}",
            a.max_level_residual,
            a.max_relative_x_difference,
            a.vertices_compared,
            a.x_max_relative_difference,
            outside(a)
        ),
        None if frozen.is_none() => {
            outln!("  continuation vs level set: the level set has no branch from the band's start to compare")
        }
        None => {
            if let Some(a) = &r.agreement {
                outln!("  frozen-mount check{}", if a.within_tolerance { ": within the tolerance" } else { " — OUTSIDE the tolerance" });
            }
        }
    }
}

/// Where the slow-flow stability changes away from a fold, and the stepped-sine jumps.
fn print_jumps(r: &CaseReport) {
    let unstable =
        r.branches.first().map_or(0, |b| b.points.iter().filter(|p| p.get("stable") == Some(&false.into())).count());
    if r.interrupted && r.branches.first().is_some_and(|b| b.points.iter().all(|p| !p.contains_key("stable"))) {
        return; // interrupted before the stability and stepped-sine phases (the notes say so)
    }
    outln!("  stability: {unstable} of {} points of the connected branch unstable", r.stats.points);
    if r.fast_growing_points > 0 {
        outln!(
            "    ({} points have a growing pair with |Im| >= w/2, outside the slow-flow criterion: not counted)",
            r.fast_growing_points
        );
    }
    // A growing oscillating pair (Hopf-like) is told once, by the stepped-sine note on the
    // modulated stretch; a real eigenvalue away from a fold here.
    for c in r.stability_changes.iter().filter(|c| c.kind == mountfrf::solve::stability::ChangeKind::RealNotAtFold) {
        outln!(
            "  stability changes away from a fold (a real eigenvalue crosses zero, a branch point) near {:.3} Hz, X = {:.4} mm p-p",
            c.freq_hz,
            c.x_pp_mm
        );
    }
    if r.jumps.is_empty() && r.stepped_notes.is_empty() {
        outln!("  stepped sine: no jumps (up and down sweeps record the same response)");
    }
    for j in &r.jumps {
        outln!(
            "  stepped sine {:>4}: jump at {:.4} Hz from {:.4} to {:.4} mm p-p",
            format!("{:?}", j.sweep).to_lowercase(),
            j.freq_hz,
            j.from_x_pp_mm,
            j.to_x_pp_mm
        );
    }
    for n in &r.stepped_notes {
        outln!("  stepped sine: {n}");
    }
}

/// `--uncertainty N`: the bootstrap of the table at the case's force.
fn bootstrap_case(
    args: &SweepArgs,
    (table, name): (&MountTable, &str),
    (system_kind, force_on): (SystemKind, ForceOn),
    force: f64,
    settings: &ContinuationSettings,
    samples: usize,
) -> Result<mountfrf::analysis::uncertainty::UncertaintyReport, Failure> {
    use mountfrf::analysis::uncertainty::{bootstrap, Bootstrap};
    if table.ln_covariance.is_none() {
        return Err(bad_input(anyhow::anyhow!(
            "--uncertainty: {name} has no `ln_covariance` (the estimate's covariance per amplitude): write the table with `mountfrf estimate --out`"
        )));
    }
    let order = args.order;
    let build = |t: &MountTable| -> Result<System, String> {
        let mount = QuasiLinearMount::from_table(t, order, name).map_err(|e| e.to_string())?;
        let system = quarter_vehicle(system_kind, &mount, &Bodies::default(), force_on);
        let hi = t.x_pp_mm.iter().cloned().fold(0.0, f64::max) * 1e-3;
        match system.violated_constraint(hi) {
            Some((p, _)) => Err(format!("{p} <= 0 within the data's amplitudes (up to {:.3} mm p-p)", hi * 1e3)),
            None => Ok(system),
        }
    };
    eprintln!("uncertainty: {samples} bootstrap samples (seed {}) ...", args.seed);
    bootstrap(table, &build, force, settings, &Bootstrap { samples, seed: args.seed, grid_points: 400 })
        .map_err(|e| bad_input(anyhow::anyhow!("--uncertainty: {e}")))
}

/// `sweep --model F --uncertainty N`: the bootstrap of every table mount whose table has
/// `ln_covariance` (one draw per table, shared by the mounts on it), the others kept at their nominal fits,
/// which the notes say.
fn bootstrap_model(
    args: &SweepArgs,
    (path, model): (&std::path::Path, &mountfrf::model::file::Model),
    force: f64,
    settings: &ContinuationSettings,
    samples: usize,
) -> Result<(mountfrf::analysis::uncertainty::UncertaintyReport, Vec<String>), Failure> {
    use mountfrf::analysis::uncertainty::{bootstrap_tables, Bootstrap};
    use mountfrf::app::model_file::SampledMounts;
    let sampled = SampledMounts::of(path, &model.mounts, args.target_mount.as_deref(), None)
        .map_err(|e| bad_input(anyhow::anyhow!("--uncertainty: {e}")))?;
    let build = |tables: &[MountTable]| sampled.system(tables);
    let nominal = sampled.nominal();
    let names: Vec<String> = sampled
        .drawn
        .iter()
        .map(|(group, _)| group.iter().map(|&i| model.mounts[i].name.as_str()).collect::<Vec<_>>().join(" + "))
        .collect();
    eprintln!("uncertainty: {samples} bootstrap samples (seed {}) of mount(s) {} ...", args.seed, names.join(", "));
    let report =
        bootstrap_tables(&nominal, &build, force, settings, &Bootstrap { samples, seed: args.seed, grid_points: 400 })
            .map_err(|e| bad_input(anyhow::anyhow!("--uncertainty: {e}")))?;
    Ok((report, sampled.notes))
}

/// The bootstrap's peaks and what was left out.
fn print_uncertainty(r: &CaseReport) {
    let Some(u) = &r.uncertainty else { return };
    outln!(
        "  uncertainty ({} samples, seed {}): {} complete, {} non-physical refits, {} sweeps that did not complete",
        u.samples,
        u.seed,
        u.completed,
        u.non_physical,
        u.failed
    );
    for p in &u.peaks {
        outln!(
            "    mode {}: {:.3} [{:.3} .. {:.3}] Hz, X = {:.4} [{:.4} .. {:.4}] mm p-p  (median [5 % .. 95 %], {} samples)",
            p.mode, p.freq_hz.p50, p.freq_hz.p05, p.freq_hz.p95, p.x_pp_mm.p50, p.x_pp_mm.p05, p.x_pp_mm.p95, p.samples
        );
    }
    for n in &u.notes {
        outln!("    note: {n}");
    }
}
