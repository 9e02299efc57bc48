//! Report figures: a [`Figure`] drawn as one SVG or PNG laid out like the paper's panels, with
//! plotters (its SVG backend, and its bitmap backend for PNG with the bundled DejaVu Sans, so no
//! system font is needed at run time).
//!
//! Layout: the figure title and the caption's first sentence on top; panels in a grid (1, 2 and
//! 3 panels side by side, 4 as 2 x 2, more in rows of 3), each titled like the paper (`(b) Xc/Fe`),
//! axes titled with their units, log axes where [`Axis::log`], ranges from [`Axis::range`]; the
//! legend (the paper's keys) sits below the plots, shared under the grid when every panel has the
//! same keys, otherwise under each panel, so it never hides data. Warnings go in a footer.
//!
//! Drawing: lines get the paper's dash patterns (computed here in pixels, so SVG and PNG look the
//! same), clipped to the plot; maxima are open circles, data points filled circles (measured
//! points and the model line of one colour share one key, the dot on the line); isolated
//! branches are thinner, drawn over the connected curves with open squares along them, and say
//! "isolated" in the legend. Log axes are narrowed to the data (padded to 1, 2 or 5 x 10^k), so
//! no decade stays empty; headings, caption and keys show the ASCII `w` as ω.
//! In the SVG every series is a `<g id="series-{panel}-{name}" class="series role-{role}">` group
//! (every legend a `<g class="legend">`), so scripts and tests can find them.
//!
//! Level-set pictures ([`Figure::level_sets`]) are a separate image: [`level_set_figure`] turns
//! them into a figure `{id}_levelset` with one panel per picture.
//!
//! One file a part of the picture: `layout` places panels, legends and footer; `legend` builds
//! and draws the keys; `axes` and `ticks` choose ranges and ticks; `lines` turns lines and marks
//! into drawing operations (`geometry` clips them, `style` colours and dashes them); `panel`
//! draws one panel, `frame` the whole image; `svg` and `raster` (PNG) write it; `text` and
//! `font` say how text reads and looks.
//!
//! [`Figure`]: crate::figure::Figure
//! [`Figure::level_sets`]: crate::figure::Figure::level_sets
//! [`Axis::log`]: crate::figure::Axis::log
//! [`Axis::range`]: crate::figure::Axis::range

mod axes;
mod error;
mod font;
mod frame;
mod geometry;
mod layout;
mod legend;
mod level_set;
mod lines;
mod merge;
mod panel;
mod raster;
mod style;
mod svg;
mod text;
mod ticks;

pub use error::PlotError;
pub use layout::{image_size, PANEL_HEIGHT, PANEL_WIDTH};
pub use level_set::level_set_figure;
pub use raster::{render_png, render_png_bytes, render_rgba, render_svg_and_png, svg_to_png_bytes, svg_to_rgba};
pub use style::palette;
pub use svg::{render_svg, write_svg};
pub use text::{display_text, legend_label, panel_heading};
pub use ticks::{log_tick_label, tick_label};
