//! `mountfrf sweep`: one nonlinear frequency response, on the terminal and as JSON. The
//! arguments become one [`SweepRequest`] for [`mountfrf::app::sweep::sweep`]; its result goes
//! to the terminal (`sweep_print`), the files and, for a 6-DOF model, a recording.

use super::sweep_print::{print_case, print_model_case, print_stepped_grid};
use super::system_flags::{ForceOnArg, SystemArg, SystemFlags};
use super::{app_failure, bad_input, Failure, MountArg};
use mountfrf::analysis::report::CaseReport;
use mountfrf::analysis::watch::{Phase, Watch};
use mountfrf::app::sweep::{SweepRequest, SweepResult, SweepWatch};
use mountfrf::sinks::progress::CaseProgress;
use mountfrf::solve::continuation::StepRecord;
use std::path::{Path, PathBuf};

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
    let request = request(args)?;
    let mut progress = Progress(Some(super::interrupt::case_progress("sweep", args.quiet)));
    let result = mountfrf::app::sweep::sweep(&request, &mut progress).map_err(app_failure)?;
    let r = result.report();
    match &result.model {
        None => print_case(r, result.elapsed),
        Some(m) => print_model_case(r, result.elapsed, &m.target),
    }
    write_json(r, args.json.as_deref())?;
    write_csv(r, args.csv.as_deref())?;
    print_stepped_grid(r);
    write_stepped_csv(r, args.stepped_csv.as_deref())?;
    write_model_outputs(args, &result)?;
    if let Some(code) = super::interrupt::interrupted_exit(r) {
        return Ok(code);
    }
    if let Some(row) = &result.largest_converging {
        // Say how far a sweep over this band can go.
        outln!(
            "  the largest force whose sweep completes the band is {:.3} N (X_max = {:.4} mm p-p){}",
            row.largest_force_n,
            row.x_max_pp_mm,
            if args.x_max.is_some() { "" } else { "; or ask for a target with --x-max" }
        );
    }
    // A model file with several mounts is checked by the frozen-mount check alone.
    let checked = r.agreement.as_ref().map_or(result.model.is_some(), |a| a.within_tolerance);
    Ok(match (r.stop.is_completed(), checked) {
        (false, _) => 3,
        (true, false) => {
            let against = if result.model.is_some() { "the second solver" } else { "the level set" };
            eprintln!("the result failed its check against {against} (see above)");
            5
        }
        (true, true) => 0,
    })
}

/// The request the arguments make.
fn request(args: &SweepArgs) -> Result<SweepRequest, Failure> {
    // `--table` conflicts with `--model` here (clap), so only these two can be given beside it.
    let system = args.system_flags().request("--mount and --order")?;
    Ok(SweepRequest {
        system,
        x_max_pp_mm: args.x_max,
        force_n: args.force,
        band_hz: (args.from, args.to),
        quantity: args.response.quantity(),
        uncertainty: args.uncertainty.map(|n| (n, args.seed)),
        step_hz: args.step_hz,
        json: args.json.clone(),
        csv: args.csv.clone(),
        stepped_csv: args.stepped_csv.clone(),
        recording: args.save.is_some() || args.connect.is_some() || args.spawn,
        save: args.save.clone(),
        notes: args.response.notes(),
    })
}

impl SweepArgs {
    /// The system flags, as `study` takes them (`--force-on` engine when not given).
    fn system_flags(&self) -> SystemFlags {
        SystemFlags {
            system: self.system,
            model: self.model.clone(),
            target_mount: self.target_mount.clone(),
            force_scale: self.force_scale,
            mount: self.mount,
            order: self.order,
            force_on: self.force_on.unwrap_or(ForceOnArg::Engine),
            x_max: self.x_max,
            force: self.force,
            from: self.from,
            to: self.to,
            table: self.table.clone(),
        }
    }
}

/// The case's progress on stderr until it is solved (Ctrl-C stops it).
struct Progress(Option<CaseProgress>);

impl Watch for Progress {
    fn phase(&self, phase: Phase) {
        if let Some(p) = &self.0 {
            p.phase(phase);
        }
    }

    fn step(&self, record: &StepRecord) {
        if let Some(p) = &self.0 {
            p.step(record);
        }
    }

    fn cancelled(&self) -> bool {
        self.0.as_ref().is_some_and(|p| p.cancelled())
    }
}

impl SweepWatch for Progress {
    fn solved(&mut self) {
        if let Some(p) = self.0.take() {
            p.finish();
        }
    }

    fn status(&mut self, line: &str) {
        eprintln!("{line}");
    }
}

/// Writes `text` to `path` (through a temporary file) and says so.
fn write_file(path: &Path, text: String) -> Result<(), Failure> {
    mountfrf::sinks::files::atomic::write_atomic(path, text)
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
    outln!("  wrote {}", path.display());
    Ok(())
}

fn write_json(r: &CaseReport, path: Option<&Path>) -> Result<(), Failure> {
    match path {
        Some(path) => write_file(path, serde_json::to_string_pretty(&r)?),
        None => Ok(()),
    }
}

/// `--csv`: every point of every branch (`sinks::files::sweep_csv`).
fn write_csv(r: &CaseReport, path: Option<&Path>) -> Result<(), Failure> {
    match path {
        Some(path) => write_file(path, mountfrf::sinks::files::sweep_csv::branches_csv(r)),
        None => Ok(()),
    }
}

/// `--stepped-csv`: the curves on the rig's grid as a rig record.
fn write_stepped_csv(r: &CaseReport, path: Option<&Path>) -> Result<(), Failure> {
    let (Some(g), Some(path)) = (&r.stepped_grid, path) else { return Ok(()) };
    let what = format!("{}; inputs {}", r.system, r.inputs);
    write_file(path, mountfrf::sinks::files::stepped_csv::stepped_csv(g, &what))
}

/// `--figures`: the decoupling table's files; `--save`/`--connect`/`--spawn`: the 3-D recording.
fn write_model_outputs(args: &SweepArgs, result: &SweepResult) -> Result<(), Failure> {
    let Some(m) = &result.model else { return Ok(()) };
    let title = m.model.system.name.clone();
    if let Some(dir) = &args.figures {
        std::fs::create_dir_all(dir)
            .map_err(|e| bad_input(anyhow::anyhow!("--figures {}: cannot create the folder: {e}", dir.display())))?;
        match &m.decoupling {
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
    let Some(geometry) = &m.model.geometry else { return Ok(()) };
    let case = &result.case;
    let fig =
        mountfrf::figure::space::SpaceFigure::new(&title, geometry, &m.model.system, &case.sweep, m.decoupling.clone());
    let name = m.path.file_stem().map_or("model".into(), |s| s.to_string_lossy().to_string());
    let flags = (args.save.as_deref(), args.connect.as_deref(), args.spawn);
    let opened =
        super::output::open_recording(&super::output::destination_beside(args.figures.as_deref(), flags, &name))?;
    let written = mountfrf::sinks::space_recording::record_space_case(&opened.stream, &fig, &case.report);
    super::output::complete_recording(&opened, written)?;
    outln!("  recording {} (displacements magnified {}x in the 3-D view)", opened.destination, fig.magnification);
    Ok(())
}
