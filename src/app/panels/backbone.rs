//! Fig. 16: backbones (the locus of one mode's local maxima over force levels, one sweep each)
//! of systems A and B, with Duffing (Eq. 32) and asymmetric (Eq. 33) backbones fitted to them.

use super::{finite_range, freq_axis, PanelBuilder, PanelContext, PanelOutput};
use crate::analysis::{fit_classical_backbones, linear_modes_hz, nearest_mode, response_modes_hz, ClassicalBackbone};
use crate::app::scenario::BackboneSpec;
use crate::app::FigureError;
use crate::figure::{monotone_pieces, Axis, LineStyle, Series, SeriesRole};
use crate::solve::continuation::local_maxima;
use crate::solve::hbm::HbmProblem;
use crate::solve::linear::linspace;
use serde_json::{json, Value};
use std::fmt::Write as _;

pub fn build(cx: &mut PanelContext) -> Result<PanelOutput, FigureError> {
    let mut b = PanelBuilder::new(cx, freq_axis(cx.scenario), b_axis(), true);
    let mut out = PanelOutput::default();
    let mut all = Vec::new();
    // The table's header goes in front once the backbones say their unit (mm, or mrad for a pitch).
    let header_at = out.markdown.len();
    let backbones = cx.spec.backbones.clone();
    let mut notes = String::new();
    let mut angles = Vec::new();
    for (k, bb) in backbones.iter().enumerate() {
        let Traced { pts, of_file, modes_hz, angle } = backbone_points(cx, &mut out, k, bb)?;
        angles.push(angle);
        if pts.is_empty() {
            let w = format!("{} {}: no local maximum of the response near mode {} at any level (the modes it labels by are at {} Hz): the backbone is empty", cx.title, bb.label, bb.mode, modes_text(&modes_hz));
            cx.warn(&mut out, w);
        }
        let series =
            Series::new(format!("backbone_{k}"), bb.label.clone(), SeriesRole::Backbone, k, monotone_pieces(&pts));
        b.push(series, cx);
        let label = format!("○, local maxima ({})", bb.label);
        b.push(Series::new(format!("backbone_{k}_maxima"), label, SeriesRole::Maxima, k, vec![pts.clone()]), cx);
        let fits = if cx.spec.classical { classical_fits(cx, &mut b, &mut out, k, bb, &pts) } else { Vec::new() };
        // Slope of the backbone (Hz per mm p-p): the paper calls A's a straight line with a negative slope.
        let xs: Vec<f64> = pts.iter().map(|p| p[0]).collect();
        let ys: Vec<f64> = pts.iter().map(|p| p[1]).collect();
        let slope = crate::model::poly::polyfit(&xs, &ys, 1).ok();
        let slope_of = |s: &crate::model::poly::PolyFit| s.poly.coeffs.get(1).copied().unwrap_or(0.0);
        if let Some(s) = &slope {
            let _ = writeln!(
                out.markdown,
                "| {} | straight-line fit: slope {:.4} {}/Hz, r = {:.4} | | | | | |",
                bb.label,
                slope_of(s),
                if angle { "mrad" } else { "mm" },
                s.r
            );
        }
        let mut entry = json!({"label": bb.label, "points": pts, "classical": fits, "line_slope_mm_per_hz": slope.as_ref().map(slope_of), "line_r": slope.as_ref().map(|s| s.r)});
        // What `points` holds, and a rotation's slope under its unit (in `line_slope_mm_per_hz`
        // it is mrad/Hz, deprecated there).
        entry["points_columns"] = json!(["freq_hz", if angle { "x_pp_mrad" } else { "x_pp_mm" }]);
        if angle {
            entry["line_slope_mrad_per_hz"] = json!(slope.as_ref().map(slope_of));
        }
        if of_file {
            // A model file: say how the backbone was made (systems A and B keep their keys).
            let _ = writeln!(notes, "\n{}: {METHOD}; mode {}: the response's resonances, the peaks of its linear FRF with every mount frozen at the target mount's smallest table amplitude, are at {} Hz; X_max is the target mount's.", bb.label, bb.mode, modes_text(&modes_hz));
            entry["method"] = json!(METHOD);
            entry["mode"] = json!(bb.mode);
            entry["response_modes_hz"] = json!(modes_hz);
        }
        all.push(entry);
    }
    let unit = if angles.iter().all(|a| !a) {
        "mm"
    } else if angles.iter().all(|a| *a) {
        "mrad"
    } else {
        "mm or mrad"
    };
    out.markdown.insert_str(
        header_at,
        &format!("| backbone | points | frequency range (Hz) | fit | beta (1/{unit} 0-p, or 1/{unit}^2) | w_n (Hz) | r |\n|---|---|---|---|---|---|---|\n"),
    );
    out.markdown.push_str(&notes);
    out.summary.insert("backbones".into(), Value::Array(all));
    if !angles.is_empty() && angles.iter().all(|&a| a) {
        b.panel.y.unit = "mrad p-p".into();
    }
    let mut panel = b.finish();
    // The backbones occupy part of the band: show that part (with some room for the fits).
    let xs = panel
        .series
        .iter()
        .filter(|s| s.role != SeriesRole::Classical)
        .flat_map(|s| s.pieces.iter().flatten().map(|p| p[0]));
    let r = finite_range(xs, false);
    let band = &cx.scenario.band;
    if r[1] > r[0] {
        let pad = 0.15 * (r[1] - r[0]);
        panel.x.range = [(r[0] - pad).max(band.from_hz), (r[1] + pad).min(band.to_hz)];
    }
    out.panel = Some(panel);
    Ok(out)
}

/// How the backbones of a model file are made (several mounts have no single level set).
const METHOD: &str =
    "continuation sweeps at every level of the panel, the local maxima of the response near the mode at each";

/// One backbone's points and what its notes say of it.
struct Traced {
    /// `[freq_hz, amplitude]`, mm p-p (mrad p-p for a pitch), sorted by frequency.
    pts: Vec<[f64; 2]>,
    of_file: bool,
    modes_hz: Vec<f64>,
    /// The response is a pitch angle.
    angle: bool,
}

fn modes_text(modes_hz: &[f64]) -> String {
    modes_hz.iter().map(|f| format!("{f:.3}")).collect::<Vec<_>>().join(", ")
}

/// The local maxima of backbone `bb`'s mode over the panel's levels, sorted by frequency. A
/// level whose sweep fails or stops early is left out with a warning.
fn backbone_points(
    cx: &mut PanelContext,
    out: &mut PanelOutput,
    k: usize,
    bb: &BackboneSpec,
) -> Result<Traced, FigureError> {
    let mspec = bb.model.over(&cx.model_spec);
    let model = cx.workspace.model(cx.scenario, &mspec, &format!("panel {} backbones[{k}]", cx.spec.id))?;
    let sel = model.system.response(&bb.response).map(|r| r.selector.clone()).ok_or_else(|| FigureError::Model {
        path: cx.path(),
        field: format!("panel {} backbones[{k}].response", cx.spec.id),
        message: format!("`{}` is not a response of {}", bb.response, model.system.name),
    })?;
    let of_file = model.spec.file.is_some();
    let x_lo = model.system.data_range_pp_m.map_or(1e-3, |r| r.0);
    let modes = if of_file {
        // A model file's extra mounts bring modes a response may not show: count its peaks.
        let band = &cx.scenario.band;
        response_modes_hz(&model.system, &sel, x_lo, (band.from_hz, band.to_hz), band.points)
    } else {
        linear_modes_hz(&model.system, x_lo)
    };
    let (levels, is_force) = super::backbone_levels(cx.spec);
    cx.workspace.prefetch(&model, &cx.settings, &levels, is_force, false);
    let mut pts: Vec<[f64; 2]> = Vec::new();
    for &x in &levels {
        let what = if is_force { format!("F = {x} N") } else { format!("X_max = {x} mm p-p") };
        let context = format!("{} {} {what}", cx.title, bb.label);
        let solved = cx.workspace.solve(&model, &cx.settings, x, is_force, &context, cx.observer);
        let sol = match solved.as_ref() {
            Ok(sol) => sol,
            Err(e) => {
                cx.warn(out, format!("{} {}: the level {what} is left out of the backbone: {e}", cx.title, bb.label));
                continue;
            }
        };
        cx.check(out, context.clone(), sol);
        if !sol.sweep.stop.is_completed() {
            let why = sol.sweep.stop.describe();
            cx.warn(
                out,
                format!(
                    "{} {}: the sweep at {what} did not complete ({why}); its maxima up to there are kept",
                    cx.title, bb.label
                ),
            );
        }
        let problem = HbmProblem::new(&model.system, sol.force);
        for m in local_maxima(&problem, &sol.sweep, &sel, &cx.settings) {
            if nearest_mode(m.freq_hz, &modes) == Some(bb.mode) {
                pts.push([m.freq_hz, m.amplitude_pp_m * 1e3]);
            }
        }
    }
    pts.sort_by(|a, c| a[0].total_cmp(&c[0]));
    let angle = super::angle_units(b_axis(), &model.system, &sel).unit != b_axis().unit;
    Ok(Traced { pts, of_file, modes_hz: modes, angle })
}

/// The backbone panel's amplitude axis.
fn b_axis() -> Axis {
    Axis { label: "Amplitude".into(), unit: "mm p-p".into(), range: [0.0, 0.0], log: false }
}

/// Duffing and asymmetric backbones fitted (in 0-p amplitude, the classical formulas' X) to the
/// backbone's points and drawn in mm p-p; a fit that cannot be made is a warning.
fn classical_fits(
    cx: &mut PanelContext,
    b: &mut PanelBuilder,
    out: &mut PanelOutput,
    k: usize,
    bb: &BackboneSpec,
    pts: &[[f64; 2]],
) -> Vec<Value> {
    let fr = if pts.is_empty() { (f64::NAN, f64::NAN) } else { (pts[0][0], pts[pts.len() - 1][0]) };
    let half: Vec<(f64, f64)> = pts.iter().map(|p| (p[0], 0.5 * p[1])).collect();
    let fitted: Vec<ClassicalBackbone> = fit_classical_backbones(&half);
    if fitted.len() < 2 {
        let have: Vec<&str> = fitted.iter().map(|c| c.model).collect();
        cx.warn(out, format!("{} {}: of the Duffing and asymmetric fits only [{}] could be made from {} points (both need at least two maxima on a softening backbone)", cx.title, bb.label, have.join(", "), pts.len()));
    }
    let band = &cx.scenario.band;
    let mut fits = Vec::new();
    for (j, cb) in fitted.into_iter().enumerate() {
        let _ = writeln!(
            out.markdown,
            "| {} | {} | {:.3} – {:.3} | {} | {:.4e} | {:.3} | {:.4} |",
            bb.label,
            pts.len(),
            fr.0,
            fr.1,
            cb.model,
            cb.beta,
            cb.wn_hz,
            cb.r
        );
        let lo = (fr.0 * 0.9).max(band.from_hz);
        let curve: Vec<[f64; 2]> = linspace(lo, cb.wn_hz.min(band.to_hz), 200)
            .into_iter()
            .map(|f| [f, 2.0 * cb.amplitude(f)])
            .filter(|p| p[1].is_finite())
            .collect();
        let name =
            if cb.model == "duffing" { "Duffing's oscillator, Eq. (32)" } else { "asymmetric nonlinearity, Eq. (33)" };
        let s = Series {
            name: format!("backbone_{k}_{}", cb.model),
            label: format!("{name} fitted to {}", bb.label),
            role: SeriesRole::Classical,
            style: LineStyle::nth(2 + j),
            colour: 4 + 2 * k + j,
            pieces: vec![curve],
        };
        b.push(s, cx);
        fits.push(json!({"model": cb.model, "beta": cb.beta, "wn_hz": cb.wn_hz, "r": cb.r}));
    }
    fits
}
