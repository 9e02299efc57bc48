//! `mountfrf compare`: a model file's stepped-sine response against a rig's record, in dB, with
//! both sets of jumps (`app::rig::compare_rig`); its figure and recording. The flags shared
//! with `calibrate` live here.

use super::{app_failure, bad_input, Failure};
use mountfrf::analysis::rig::compare::Comparison;
use mountfrf::analysis::rig::predict::RigJump;
use mountfrf::app::rig::{Loaded, RigRequest};
use std::path::{Path, PathBuf};

/// The model, its forcing, the record and where the results go: shared by `compare` and
/// `calibrate`.
#[derive(clap::Args)]
#[command(allow_negative_numbers = true)]
#[command(group(clap::ArgGroup::new("level").required(true).args(["force_scale", "force"])))]
pub struct RigArgs {
    /// The model file (TOML; see data/models/ and data/rig/).
    #[arg(long)]
    pub model: PathBuf,
    /// The mount a model's `X` and the record's jumps are read on (default: the first).
    #[arg(long)]
    pub target_mount: Option<String>,
    /// Multiply every force of the file by S (the rig's force over the file's).
    #[arg(long)]
    pub force_scale: Option<f64>,
    /// The first force's amplitude, N 0-p (the others scaled with it).
    #[arg(long)]
    pub force: Option<f64>,
    /// The rig's record (CSV: freq_hz, optional direction, NAME_pp_mm / NAME_pp_mrad / NAME_n).
    #[arg(long, value_name = "R.csv")]
    pub measured: PathBuf,
    /// Write everything as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// The figure (rig.svg, rig.png: measured over predicted, the residual in dB below) here.
    #[arg(long, value_name = "DIR")]
    pub figures: Option<PathBuf>,
    /// Save a recording (the same on the `frequency_hz` timeline).
    #[arg(long, value_name = "FILE.rrd", conflicts_with_all = ["connect", "spawn"])]
    pub save: Option<PathBuf>,
    /// Stream the recording to a running viewer.
    #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = super::output::DEFAULT_URL, conflicts_with = "spawn")]
    pub connect: Option<String>,
    /// Start a viewer and stream the recording to it.
    #[arg(long)]
    pub spawn: bool,
}

impl RigArgs {
    /// The request the shared flags make.
    pub fn request(&self) -> RigRequest {
        RigRequest {
            model: self.model.clone(),
            target_mount: self.target_mount.clone(),
            force_scale: self.force_scale,
            force_n: self.force,
            measured: self.measured.clone(),
            json: self.json.clone(),
            save: self.save.clone(),
        }
    }
}

#[derive(clap::Args)]
pub struct CompareArgs {
    #[command(flatten)]
    pub rig: RigArgs,
}

pub fn run(args: &CompareArgs) -> Result<u8, Failure> {
    let outcome = mountfrf::app::rig::compare_rig(&args.rig.request()).map_err(app_failure)?;
    let (loaded, comparison) = (&outcome.loaded, &outcome.comparison);
    outln!("{}", loaded.title());
    outln!(
        "  F = {:.4} N (0-p); {} sweeps, {} measured values; model solved in {:.1} ms",
        comparison.force_n,
        loaded.record.sweeps.len(),
        loaded.record.measured_values(),
        outcome.elapsed.as_secs_f64() * 1e3
    );
    print_comparison(comparison);
    write_json(args.rig.json.as_deref(), &outcome.document)?;
    write_outputs(&args.rig, loaded, comparison, None, open_rig_recording(&args.rig)?)?;
    Ok(0)
}

pub fn write_json(path: Option<&Path>, json: &serde_json::Value) -> Result<(), Failure> {
    if let Some(path) = path {
        let text = serde_json::to_string_pretty(json)?;
        mountfrf::sinks::files::atomic::write_atomic(path, text)
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
        outln!("  wrote {}", path.display());
    }
    Ok(())
}

fn jump_line(what: &str, j: &RigJump) {
    let between = j.between_hz.map_or(String::new(), |[a, b]| format!(" (between {a:.4} and {b:.4} Hz)"));
    outln!(
        "  {what} {:>6}: jump at {:.4} Hz{between} from {:.4} to {:.4}",
        j.sweep.label(),
        j.freq_hz,
        j.from_x_pp_mm,
        j.to_x_pp_mm
    );
}

/// The comparison on the terminal: one line per column and sweep, the jumps, the mismatches.
pub fn print_comparison(c: &Comparison) {
    outln!("  residual 20 log10(model / measured): {:.3} dB RMS over every value", c.rms_db);
    outln!(
        "  {:<18} {:>6} {:>8} {:>9} {:>9}  peak measured / model",
        "response",
        "sweep",
        "rms dB",
        "median|dB|",
        "max dB"
    );
    for r in &c.responses {
        let peak = |p: &Option<mountfrf::analysis::rig::compare::Peak>| {
            p.as_ref().map_or("-".to_string(), |p| format!("{:.4} {} at {:.3} Hz", p.amplitude, r.unit, p.freq_hz))
        };
        outln!(
            "  {:<18} {:>6} {:>8.3} {:>9.3} {:>9.2}  {} / {}",
            r.name,
            r.direction.label(),
            r.rms_db,
            r.median_abs_db,
            r.max_db,
            peak(&r.measured_peak),
            peak(&r.model_peak)
        );
        if let (Some(a), Some(b)) = (r.between_jumps.first(), r.between_jumps.last()) {
            outln!(
                "      {} steps between the model's jump and the record's differ by 10 dB or more ({:.4} .. {:.4} Hz)",
                r.between_jumps.len(),
                a.freq_hz,
                b.freq_hz
            );
        }
    }
    outln!("  jumps read on `{}` ({})", c.jump_column, c.jump_rule);
    for j in &c.measured_jumps {
        jump_line("record", j);
    }
    for j in &c.model_jumps {
        jump_line("model ", j);
    }
    for n in &c.notes {
        outln!("  note: {n}");
    }
}

/// An open recording: the stream, where it goes, and the file to finish.
pub type OpenRecording = mountfrf::sinks::opened::Opened;

/// The recording of `--save`/`--connect`/`--spawn`, if one is asked for.
pub fn open_rig_recording(args: &RigArgs) -> Result<Option<OpenRecording>, Failure> {
    if args.save.is_none() && args.connect.is_none() && !args.spawn {
        return Ok(None);
    }
    let flags = (args.save.as_deref(), args.connect.as_deref(), args.spawn);
    Ok(Some(super::output::open_recording(&super::output::destination_beside(args.figures.as_deref(), flags, "rig"))?))
}

/// `--figures` and the recording (`opened`, from [`open_rig_recording`]); `calibration` adds
/// its layout (its iterations were streamed while it ran).
pub fn write_outputs(
    args: &RigArgs,
    loaded: &Loaded,
    comparison: &Comparison,
    calibration: Option<&mountfrf::analysis::rig::calibrate::CalibrationResult>,
    opened: Option<OpenRecording>,
) -> Result<(), Failure> {
    let title = loaded.title();
    if let Some(dir) = &args.figures {
        std::fs::create_dir_all(dir)
            .map_err(|e| bad_input(anyhow::anyhow!("--figures {}: cannot create the folder: {e}", dir.display())))?;
        for p in mountfrf::sinks::files::rig_plot::write_files(&title, comparison, dir)? {
            outln!("  wrote {}", p.display());
        }
    }
    let Some(opened) = opened else { return Ok(()) };
    let written = mountfrf::sinks::rig_recording::record_rig(&opened.stream, &title, comparison, calibration);
    super::output::complete_recording(&opened, written)?;
    outln!("  recording {}", opened.destination);
    Ok(())
}
