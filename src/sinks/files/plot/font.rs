//! The bundled font (DejaVu Sans), registered with plotters and given to resvg, and the text
//! sizes of the figures.

use super::error::PlotError;
use plotters::prelude::*;
use std::sync::OnceLock;

/// The bundled font (DejaVu Sans, Bitstream Vera licence: `assets/fonts/LICENSE-DejaVu.txt`).
static FONT_TTF: &[u8] = include_bytes!("../../../../assets/fonts/DejaVuSans.ttf");

/// The family name under which the font is registered; SVG viewers read it as a CSS list.
pub(super) const FAMILY: &str = "DejaVu Sans, sans-serif";
/// Text sizes (px): title, caption, panel title, axis title, tick labels, legend, footer.
pub(super) const SIZE_TITLE: f64 = 26.0;
pub(super) const SIZE_CAPTION: f64 = 17.0;
pub(super) const SIZE_PANEL_TITLE: f64 = 21.0;
pub(super) const SIZE_AXIS_TITLE: f64 = 18.0;
pub(super) const SIZE_TICK: f64 = 16.0;
pub(super) const SIZE_LEGEND: f64 = 17.0;
pub(super) const SIZE_FOOTER: f64 = 15.0;

/// Registers the bundled font with plotters once per process.
pub(super) fn ensure_font() -> Result<(), PlotError> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        let a = plotters::style::register_font(FAMILY, FontStyle::Normal, FONT_TTF).is_ok();
        let b = plotters::style::register_font(FAMILY, FontStyle::Bold, FONT_TTF).is_ok();
        a && b
    });
    if ok {
        Ok(())
    } else {
        Err(PlotError::Font)
    }
}

pub(super) fn font(size: f64) -> FontDesc<'static> {
    FontDesc::new(FontFamily::Name(FAMILY), size, FontStyle::Normal)
}

pub(super) fn text_width(text: &str, size: f64) -> f64 {
    font(size).box_size(text).map(|(w, _)| w as f64).unwrap_or(text.chars().count() as f64 * size * 0.6)
}

/// The font database of the PNG renderer: the bundled font only, as every generic family.
pub(super) fn font_options() -> &'static resvg::usvg::Options<'static> {
    static OPTIONS: OnceLock<resvg::usvg::Options<'static>> = OnceLock::new();
    OPTIONS.get_or_init(|| {
        let mut opt = resvg::usvg::Options { font_family: "DejaVu Sans".into(), ..Default::default() };
        let db = opt.fontdb_mut();
        db.load_font_data(FONT_TTF.to_vec());
        db.set_sans_serif_family("DejaVu Sans");
        db.set_serif_family("DejaVu Sans");
        db.set_monospace_family("DejaVu Sans");
        opt
    })
}
