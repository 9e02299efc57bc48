//! Why a figure could not be drawn or written.

use std::path::PathBuf;

/// Why a figure could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("figure {figure}: cannot draw {what}: {message}")]
    Draw { figure: String, what: String, message: String },
    #[error("the bundled font could not be loaded (assets/fonts/DejaVuSans.ttf is damaged)")]
    Font,
    #[error("cannot write {path}: {source} (check that the directory exists and is writable)")]
    Write { path: PathBuf, source: std::io::Error },
    #[error("cannot encode the PNG for {path}: {message}")]
    Encode { path: PathBuf, message: String },
}
