//! A recording opened where the output flags ask: saved to a file, or streamed to a viewer (and
//! saved beside it, so that nothing is lost if the viewer goes away), a viewer that is not there
//! falling back to the file. The file is written under `NAME.rrd.partial` until it is complete,
//! so that a run killed midway leaves an earlier complete `NAME.rrd` as it was. The commands map
//! their flags to a [`Destination`]; this module knows Rerun's streams and sinks.

use crate::figure::RunObserver;
use crate::sinks::files::atomic::InProgress;
use crate::sinks::recording::RecordingSink;
use std::path::{Path, PathBuf};

/// Where Rerun's viewer listens by default (`--connect` with no URL).
pub const DEFAULT_URL: &str = "rerun+http://127.0.0.1:9876/proxy";

/// Where a recording goes, as the output flags say.
#[derive(Clone, Debug)]
pub struct Destination {
    /// `--save FILE.rrd`.
    pub save: Option<PathBuf>,
    /// `--connect [URL]`.
    pub connect: Option<String>,
    /// `--spawn`.
    pub spawn: bool,
    /// The file saved when none is given (`OUT/<name>.rrd`), and beside a viewer.
    pub default_path: PathBuf,
}

/// An open recording: its stream, where it goes (said to the user), the file to finish, and why
/// it fell back to a file when a viewer was asked for (a warning for the terminal).
pub struct Opened {
    pub stream: rerun::RecordingStream,
    pub destination: String,
    pub saved: InProgress,
    pub fallback: Option<String>,
}

/// A recording that cannot be opened or completed, said for the user; `bad_input` where the
/// flags point somewhere unusable (another path or URL is the remedy).
#[derive(Debug, thiserror::Error)]
#[error("{message}")]
pub struct RecordingError {
    pub message: String,
    pub bad_input: bool,
}

fn bad_input(message: String) -> RecordingError {
    RecordingError { message, bad_input: true }
}

fn failed(message: String) -> RecordingError {
    RecordingError { message, bad_input: false }
}

fn create_folder_of(path: &Path) -> Result<(), RecordingError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| {
            bad_input(format!("cannot create the folder {} for the recording {}: {e}", dir.display(), path.display()))
        })?;
    }
    Ok(())
}

/// A recording saved to `path` (its folder created), written under its partial name.
pub fn save_to(path: &Path) -> Result<Opened, RecordingError> {
    create_folder_of(path)?;
    let saved = InProgress::new(path);
    let stream = rerun::RecordingStreamBuilder::new("mountfrf").save(&saved.partial).map_err(|e| {
        bad_input(format!("cannot write the recording {}: {e} (choose another --save or --out)", path.display()))
    })?;
    Ok(Opened { stream, destination: format!("saved to {}", path.display()), saved, fallback: None })
}

/// Streams to the viewer at `url` and saves to `path` beside it.
fn stream_and_save(url: &str, how: String, path: &Path) -> Result<Opened, RecordingError> {
    let uri: rerun::external::re_uri::ProxyUri =
        url.parse().map_err(|e| bad_input(format!("--connect {url}: not a Rerun URL ({e})")))?;
    create_folder_of(path)?;
    let saved = InProgress::new(path);
    let file = rerun::sink::FileSink::new(&saved.partial)
        .map_err(|e| bad_input(format!("cannot write the recording {}: {e}", path.display())))?;
    let stream = rerun::RecordingStreamBuilder::new("mountfrf")
        .set_sinks((rerun::sink::GrpcSink::new(uri), file))
        .map_err(|e| failed(format!("cannot open the recording stream: {e}")))?;
    Ok(Opened { stream, destination: format!("{how}, and saved to {}", path.display()), saved, fallback: None })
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

/// Opens the recording `to` asks for; a viewer that is not there, or cannot be started, falls
/// back to the default file (and [`Opened::fallback`] says why). [`complete`] it at the end.
pub fn open(to: &Destination) -> Result<Opened, RecordingError> {
    let saved_instead = |why: String| -> Result<Opened, RecordingError> {
        let opened = save_to(&to.default_path)?;
        Ok(Opened { fallback: Some(why), ..opened })
    };
    if let Some(url) = &to.connect {
        if viewer_reachable(url) {
            return stream_and_save(url, format!("streamed to the viewer at {url}"), &to.default_path);
        }
        return saved_instead(format!(
            "no Rerun viewer answers at {url} (start one with `rerun`, or `pip install rerun-sdk==0.36.3`); saving the recording to {} instead",
            to.default_path.display()
        ));
    }
    if to.spawn {
        return match rerun::spawn(&rerun::SpawnOptions::default()) {
            Ok(_) => stream_and_save(DEFAULT_URL, "streamed to a spawned viewer".into(), &to.default_path),
            Err(e) => saved_instead(format!(
                "could not start a Rerun viewer ({e}); install it with `pip install rerun-sdk==0.36.3`. Saving the recording to {} instead",
                to.default_path.display()
            )),
        };
    }
    save_to(to.save.as_deref().unwrap_or(&to.default_path))
}

/// Gives a flushed recording its final name (`NAME.rrd.partial` becomes `NAME.rrd`).
pub fn finish(saved: &InProgress) -> Result<(), RecordingError> {
    saved.finish().map_err(|e| {
        failed(format!("cannot rename the recording {} to {}: {e}", saved.partial.display(), saved.path.display()))
    })
}

/// How long finishing a recording may go without its file growing before it counts as failed.
const RECORDING_FLUSH_STALL: std::time::Duration = std::time::Duration::from_secs(3);

/// Flushes `rec`, bounded: a file writer that died on a full disk can leave a blocking flush
/// waiting for ever (rerun 0.36). The flush goes on while the file `partial` grows, and counts
/// as failed once it has not grown for [`RECORDING_FLUSH_STALL`].
fn flush_while_growing(rec: &rerun::RecordingStream, partial: &Path) -> Result<(), rerun::sink::SinkFlushError> {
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
pub fn complete<E: std::fmt::Display>(opened: &Opened, written: Result<(), E>) -> Result<(), RecordingError> {
    let (rec, saved) = (&opened.stream, &opened.saved);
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
            Err(failed(format!(
                "writing the recording {path} failed midway ({e}): the recording there is valid but INCOMPLETE (what was written before the failure)"
            )))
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
            Err(failed(format!(
                "writing the recording {path} failed ({why}; is the disk full?): {removed}, an earlier {path} is left as it was"
            )))
        }
    }
}

/// One figure saved as a recording of its own at `rrd` (its folder created), opening on the
/// figure's tab.
pub fn save_figure(fig: &crate::figure::Figure, rrd: &Path) -> Result<(), RecordingError> {
    let opened = save_to(rrd)?;
    let mut sink = RecordingSink::new(opened.stream);
    sink.active_tab = Some(fig.title.clone());
    for panel in &fig.panels {
        for series in &panel.series {
            sink.series_done(&fig.id, panel, series);
        }
    }
    sink.figure_done(fig);
    sink.send_blueprint();
    sink.flush();
    if !sink.errors().is_empty() {
        return Err(failed(format!("writing the recording {}: {}", rrd.display(), sink.errors().join("; "))));
    }
    finish(&opened.saved)
}
