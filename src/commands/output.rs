//! Where a run's results go (`run`, `paper`, `study`): the output flags, and the recording opened
//! as they ask (streamed to a viewer and saved, or saved only when no viewer answers).

use super::{bad_input, Failure};
use mountfrf::sinks::files::atomic::InProgress;
pub use mountfrf::sinks::opened::DEFAULT_URL;
use mountfrf::sinks::opened::{self, Destination, Opened, RecordingError};
use std::path::{Path, PathBuf};

/// The output flags of `run`, `paper` and a scenario's study.
#[derive(clap::Args, Clone)]
pub struct OutputArgs {
    /// Folder for everything a run writes (recording, SVG, PNG, CSV, JSON, markdown).
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Save the recording to this .rrd file [default when no viewer is asked for: OUT/<name>.rrd].
    #[arg(long, value_name = "FILE.rrd", conflicts_with_all = ["connect", "spawn"])]
    pub save: Option<PathBuf>,
    /// Stream to a running Rerun viewer [default URL: rerun+http://127.0.0.1:9876/proxy].
    #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = DEFAULT_URL, conflicts_with = "spawn")]
    pub connect: Option<String>,
    /// Start a Rerun viewer and stream to it.
    #[arg(long)]
    pub spawn: bool,
    /// Skip the SVG/PNG/CSV/JSON/markdown files (recording only).
    #[arg(long)]
    pub no_files: bool,
    /// No progress lines on the terminal.
    #[arg(long)]
    pub quiet: bool,
    /// Print the peak memory of the run at the end.
    #[arg(long)]
    pub report_memory: bool,
    /// The tab the recording opens on, by figure title (e.g. "Fig. 8") [default: About].
    #[arg(long, value_name = "TITLE")]
    pub open_tab: Option<String>,
}

impl OutputArgs {
    /// Where the recording goes, `OUT/<default_name>.rrd` when no file is given.
    pub(super) fn destination(&self, default_name: &str) -> Destination {
        Destination {
            save: self.save.clone(),
            connect: self.connect.clone(),
            spawn: self.spawn,
            default_path: self.out.join(format!("{default_name}.rrd")),
        }
    }
}

/// Where a command without `--out` records (`--save`, `--connect`, `--spawn`): the file
/// `--save` names, else `<figures or .>/<name>.rrd`.
pub(super) fn destination_beside(
    figures: Option<&Path>,
    (save, connect, spawn): (Option<&Path>, Option<&str>, bool),
    name: &str,
) -> Destination {
    Destination {
        save: save.map(Path::to_path_buf),
        connect: connect.map(str::to_string),
        spawn,
        default_path: figures.unwrap_or(Path::new(".")).join(format!("{name}.rrd")),
    }
}

/// The recording's error as the command's: bad input where another path or URL is the remedy.
fn failure(e: RecordingError) -> Failure {
    if e.bad_input {
        bad_input(e)
    } else {
        e.into()
    }
}

/// Opens the recording `to` asks for; a viewer that is not there falls back to a saved file,
/// said on the terminal. [`complete_recording`] (or [`finish`]) it once written.
pub(super) fn open_recording(to: &Destination) -> Result<Opened, Failure> {
    let opened = opened::open(to).map_err(failure)?;
    if let Some(why) = &opened.fallback {
        eprintln!("{why}");
    }
    Ok(opened)
}

/// A recording saved to `path`, whatever the flags.
pub(super) fn save_recording(path: &Path) -> Result<Opened, Failure> {
    opened::save_to(path).map_err(failure)
}

/// One figure saved as its own recording.
pub(super) fn save_figure(fig: &mountfrf::figure::Figure, rrd: &Path) -> Result<(), Failure> {
    opened::save_figure(fig, rrd).map_err(failure)
}

/// Gives a flushed recording its final name (`NAME.rrd.partial` becomes `NAME.rrd`).
pub(super) fn finish(saved: &InProgress) -> Result<(), Failure> {
    opened::finish(saved).map_err(failure)
}

/// Ends a recording that `written` wrote ([`opened::complete`]: flushed and named, or the
/// partial file removed, never left).
pub(super) fn complete_recording<E: std::fmt::Display>(opened: &Opened, written: Result<(), E>) -> Result<(), Failure> {
    opened::complete(opened, written).map_err(failure)
}
