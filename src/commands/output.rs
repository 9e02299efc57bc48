//! Where a run's results go (`run`, `paper`, `study`): the output flags, and the recording opened
//! as they ask (streamed to a viewer and saved, or saved only when no viewer answers).

use super::{bad_input, Failure};
use std::path::{Path, PathBuf};

/// Where `--connect` looks for a viewer when given no URL (Rerun's own default).
pub const DEFAULT_URL: &str = "rerun+http://127.0.0.1:9876/proxy";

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
    /// A recording only, no figure files: saved to `save`, or streamed by `connect`/`spawn` (and
    /// saved as `out/<name>.rrd`).
    pub fn recording_only(
        out: PathBuf,
        save: Option<PathBuf>,
        connect: Option<String>,
        spawn: bool,
        quiet: bool,
    ) -> Self {
        OutputArgs { out, save, connect, spawn, no_files: true, quiet, report_memory: false, open_tab: None }
    }
}

/// `host:port` of a gRPC URL such as `rerun+http://127.0.0.1:9876/proxy`.
fn host_port(url: &str) -> Option<String> {
    let rest = url.split("://").nth(1)?;
    let hp = rest.split('/').next()?;
    Some(if hp.contains(':') { hp.to_string() } else { format!("{hp}:9876") })
}

fn viewer_reachable(url: &str) -> bool {
    use std::net::ToSocketAddrs;
    let Some(hp) = host_port(url) else { return false };
    let Ok(mut addrs) = hp.to_socket_addrs() else { return false };
    addrs.any(|a| std::net::TcpStream::connect_timeout(&a, std::time::Duration::from_millis(500)).is_ok())
}

/// A recording being written, saved as `NAME.rrd.partial` until [`finish`]ed.
pub(super) type SavedRecording = mountfrf::sinks::files::atomic::InProgress;

/// Opens the recording as asked; a viewer that is not there falls back to a saved file. The
/// file is written under `NAME.rrd.partial`, so that a run killed midway leaves an earlier
/// complete `NAME.rrd` as it was: [`finish`] it once the stream is flushed.
pub(super) fn open_recording(
    out: &OutputArgs,
    default_name: &str,
) -> Result<(rerun::RecordingStream, String, SavedRecording), Failure> {
    let builder = || rerun::RecordingStreamBuilder::new("mountfrf");
    let save_to = |path: &Path| -> Result<(rerun::RecordingStream, String, SavedRecording), Failure> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| {
                bad_input(anyhow::anyhow!("cannot create the folder {} for the recording: {e}", dir.display()))
            })?;
        }
        let saved = SavedRecording::new(path);
        let rec = builder().save(&saved.partial).map_err(|e| {
            bad_input(anyhow::anyhow!(
                "cannot write the recording {}: {e} (choose another --save or --out)",
                path.display()
            ))
        })?;
        Ok((rec, format!("saved to {}", path.display()), saved))
    };
    let default_path = out.out.join(format!("{default_name}.rrd"));
    // Streaming to a viewer also saves the recording, so that nothing is lost if it goes away.
    let stream_and_save = |url: &str,
                           how: String|
     -> Result<(rerun::RecordingStream, String, SavedRecording), Failure> {
        let uri: rerun::external::re_uri::ProxyUri =
            url.parse().map_err(|e| bad_input(anyhow::anyhow!("--connect {url}: not a Rerun URL ({e})")))?;
        if let Some(dir) = default_path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| {
                bad_input(anyhow::anyhow!("cannot create the folder {} for the recording: {e}", dir.display()))
            })?;
        }
        let saved = SavedRecording::new(&default_path);
        let file = rerun::sink::FileSink::new(&saved.partial)
            .map_err(|e| bad_input(anyhow::anyhow!("cannot write the recording {}: {e}", default_path.display())))?;
        let rec = builder()
            .set_sinks((rerun::sink::GrpcSink::new(uri), file))
            .map_err(|e| anyhow::anyhow!("cannot open the recording stream: {e}"))?;
        Ok((rec, format!("{how}, and saved to {}", default_path.display()), saved))
    };
    if let Some(url) = &out.connect {
        if viewer_reachable(url) {
            return stream_and_save(url, format!("streamed to the viewer at {url}"));
        }
        eprintln!(
            "no Rerun viewer answers at {url} (start one with `rerun`, or `pip install rerun-sdk==0.36.3`); saving the recording to {} instead",
            default_path.display()
        );
        return save_to(&default_path);
    }
    if out.spawn {
        match rerun::spawn(&rerun::SpawnOptions::default()) {
            Ok(_) => return stream_and_save(DEFAULT_URL, "streamed to a spawned viewer".into()),
            Err(e) => {
                eprintln!(
                    "could not start a Rerun viewer ({e}); install it with `pip install rerun-sdk==0.36.3`. Saving the recording to {} instead",
                    default_path.display()
                );
                return save_to(&default_path);
            }
        }
    }
    save_to(out.save.as_deref().unwrap_or(&default_path))
}

/// Gives a flushed recording its final name (`NAME.rrd.partial` becomes `NAME.rrd`).
pub(super) fn finish(saved: &SavedRecording) -> Result<(), Failure> {
    saved.finish().map_err(|e| {
        anyhow::anyhow!("cannot rename the recording {} to {}: {e}", saved.partial.display(), saved.path.display())
    })?;
    Ok(())
}

/// How long finishing a recording may go without its file growing before it counts as failed.
const RECORDING_FLUSH_STALL: std::time::Duration = std::time::Duration::from_secs(3);

/// Flushes `rec`, bounded: a file writer that died on a full disk can leave a blocking flush
/// waiting for ever (rerun 0.36). The flush goes on while the file `partial` grows, and counts
/// as failed once it has not grown for [`RECORDING_FLUSH_STALL`].
fn flush_while_growing(
    rec: &rerun::RecordingStream,
    partial: &std::path::Path,
) -> Result<(), rerun::sink::SinkFlushError> {
    let size = || std::fs::metadata(partial).map_or(0, |m| m.len());
    let mut last = size();
    loop {
        match rec.flush_with_timeout(RECORDING_FLUSH_STALL) {
            Err(rerun::sink::SinkFlushError::Timeout) if size() != last => last = size(),
            done => return done,
        }
    }
}

/// Ends a recording that `written` wrote: flushed and given its final name when all went
/// well. When writing failed midway, what was written is kept under the final name if it
/// flushes (a valid recording, and the error says it is incomplete); if it does not flush (a
/// full disk), the partial file is removed and the error says so. Never a `.partial` left.
pub(super) fn complete_recording<E: std::fmt::Display>(
    rec: &rerun::RecordingStream,
    saved: &SavedRecording,
    written: Result<(), E>,
) -> Result<(), Failure> {
    let flushed = flush_while_growing(rec, &saved.partial);
    if flushed.is_err() {
        // The stream's threads may be stuck on the dead writer: its last handle is never
        // dropped (dropping it would join them), so the process can still exit.
        std::mem::forget(rec.clone());
    }
    if flushed.is_ok() {
        // The file's footer (its index) is written before the file takes its final name.
        rec.finalize_deferred_sinks();
    }
    let path = saved.path.display();
    match (written, flushed) {
        (Ok(()), Ok(())) => finish(saved),
        (Err(e), Ok(())) => {
            finish(saved)?;
            Err(anyhow::anyhow!(
                "writing the recording {path} failed midway ({e}): the recording there is valid but INCOMPLETE (what was written before the failure)"
            )
            .into())
        }
        (written, Err(f)) => {
            let why = match written {
                Err(e) => format!("{e}; {f}"),
                Ok(()) => f.to_string(),
            };
            let removed = match saved.discard() {
                Ok(()) => format!("the partial file {} is removed", saved.partial.display()),
                Err(e) => format!("the partial file {} could not be removed ({e})", saved.partial.display()),
            };
            Err(anyhow::anyhow!(
                "writing the recording {path} failed ({why}; is the disk full?): {removed}, an earlier {path} is left as it was"
            )
            .into())
        }
    }
}
