//! Where computed figures go: a Rerun recording (live or saved), and the terminal. The files
//! of a figure (SVG, PNG, CSV, JSON, markdown) are [`crate::sinks::files::export`]. Sinks see figures,
//! series and continuation steps, never the solvers' insides.

#[cfg(feature = "recording")]
pub mod blueprint;
pub mod files;
#[cfg(feature = "recording")]
pub mod opened;
pub mod progress;
#[cfg(feature = "recording")]
pub mod recording;
#[cfg(feature = "recording")]
pub mod rig_recording;
#[cfg(feature = "recording")]
pub mod space_recording;
#[cfg(feature = "recording")]
pub mod study_recording;
pub mod terminal;

/// The figure palette's colour `i` on the viewer's dark background: black becomes light grey
/// (the one change the viewer may make: a black curve would vanish there).
#[cfg(feature = "recording")]
pub(crate) fn viewer_colour(i: usize) -> [u8; 3] {
    match crate::figure::colour(i) {
        [0, 0, 0] => [230, 230, 230],
        c => c,
    }
}

/// An entity-path-safe name: letters, digits and `_`.
pub fn slug(s: &str) -> String {
    // Non-ASCII characters keep their code point so that `b` and `b′` stay apart.
    let mut out: String = s
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_string()
            } else if c.is_ascii() {
                "_".to_string()
            } else {
                format!("u{:04x}", c as u32)
            }
        })
        .collect();
    while out.contains("__") {
        out = out.replace("__", "_");
    }
    out.trim_matches('_').to_string()
}
