//! The fit figure of `mountfrf estimate`: the measured transfer-stiffness spectra beside the
//! quasi-linear model estimated from them, as in the paper's Figs. 3 and 11 (there (a) measured,
//! (b) model; here both in each panel, which shows the misfit at a glance): (a) `|K|` in N/mm
//! and (b) the loss angle in degrees against frequency, measured points as markers and the model
//! as a line of the same colour for each amplitude.
//!
//! The line is the model a sweep will use ([`QuasiLinearMount::from_table`] of the estimated
//! table at the estimate's order): Eq. (9) with the averages of `k_r, c_r, m_ie, c_ie` and
//! `k_u(X)` from its polynomial, or Eq. (27) with every parameter from its polynomial. Its
//! misfit therefore includes the averaging and the polynomial, on top of the per-amplitude fit's
//! own residual; the markdown table gives both.
//!
//! Pure: a [`Figure`] from values; files and recordings are the caller's.

use crate::estimate::{AmplitudeSpectrum, Estimate, Spectra};
use crate::figure::{Axis, Figure, LineStyle, Panel, Series, SeriesRole};
use crate::model::mount::{MountError, QuasiLinearMount};
use crate::model::table::MountKind;
use crate::solve::linear::linspace;
use nalgebra::Complex;
use std::f64::consts::PI;
use std::fmt::Write as _;

/// Id of the fit figure (its files are `{FIT_FIGURE_ID}.svg`, `.png`, ...).
pub const FIT_FIGURE_ID: &str = "stiffness_fit";

/// Points of each model line.
const LINE_POINTS: usize = 401;

/// The misfit of the quasi-linear model at one amplitude.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ModelMisfit {
    pub x_pp_mm: f64,
    pub points: usize,
    /// `sqrt(mean |K_model - K_measured|^2 / |K_measured|^2)` of the per-amplitude fit (from the
    /// estimate) and of the quasi-linear model.
    pub fit_rms_relative: Option<f64>,
    pub model_rms_relative: f64,
    pub model_max_relative: f64,
    /// Largest loss-angle difference model - measured, deg (signed, largest in magnitude).
    pub model_max_loss_angle_deg: f64,
}

/// The figure and the misfits it shows.
#[derive(Clone, Debug)]
pub struct FitFigure {
    pub figure: Figure,
    pub mount: QuasiLinearMount,
    pub misfits: Vec<ModelMisfit>,
}

/// The model of an estimate as a sweep uses it.
pub fn estimated_mount(est: &Estimate) -> Result<QuasiLinearMount, MountError> {
    QuasiLinearMount::from_table(&est.to_table(), est.order, &est.source)
}

fn s_of(freq_hz: f64) -> Complex<f64> {
    Complex::new(0.0, 2.0 * PI * freq_hz)
}

fn range_of(values: impl Iterator<Item = f64>) -> [f64; 2] {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return [0.0, 1.0];
    }
    let pad = 0.05 * (hi - lo).max(hi.abs() * 1e-3).max(1e-12);
    [if lo >= 0.0 && lo - pad < 0.0 { 0.0 } else { lo - pad }, hi + pad]
}

/// The last component of a path (a source name that is not a path stays as it is).
fn file_name(source: &str) -> String {
    std::path::Path::new(source).file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| source.into())
}

fn amplitude_name(x_pp_mm: f64) -> String {
    format!("{x_pp_mm}")
}

/// Builds the fit figure of `est` over the spectra it came from.
pub fn fit_figure(spectra: &Spectra, est: &Estimate) -> Result<FitFigure, MountError> {
    let mount = estimated_mount(est)?;
    let groups = spectra.by_amplitude();
    let f_max = spectra.points.iter().map(|p| p.freq_hz).fold(0.0, f64::max);
    let f_max = if f_max > 0.0 { f_max } else { 50.0 };
    let freqs = linspace(0.0, f_max, LINE_POINTS);

    let mut magnitude = fit_panel("a", "(a) |K(ω, X)|", f_max, ("|K|", "N/mm"));
    let mut loss = fit_panel("b", "(b) Loss angle of K(ω, X)", f_max, ("Loss angle", "deg"));
    let mut misfits = Vec::new();
    for (k, g) in groups.iter().enumerate() {
        push_amplitude_series([&mut magnitude, &mut loss], k, g, &mount, &freqs);
        misfits.push(model_misfit(g, &mount, est));
    }
    for p in [&mut magnitude, &mut loss] {
        p.y.range = range_of(p.series.iter().flat_map(|s| s.pieces.iter().flatten().map(|q| q[1])));
    }

    let model_words = match est.mount {
        MountKind::InertiaTrack => {
            format!("Eq. (9), k_u(X) of order {}, k_r, c_r, m_ie, c_ie averaged", est.order)
        }
        MountKind::FreeDecoupler => format!("Eq. (27), every parameter of order {} in X", est.order),
    };
    // The image shows the caption up to " Key:"; the rest is for the markdown and the JSON.
    let caption = format!(
        "Markers: measured spectra; lines: the quasi-linear model estimated from them ({model_words}), as a sweep \
         uses it. Key: one colour and line style per amplitude X; spectra from {}; compare the paper's Figs. 3 \
         and 11 ((a) measured, (b) model).",
        est.source
    );
    let markdown = fit_markdown(est, &caption, &misfits);
    let summary = serde_json::json!({
        "mount": est.mount.label(),
        "source": est.source,
        "order": est.order,
        "model": model_words,
        "misfits": misfits,
    });
    let figure = Figure {
        id: FIT_FIGURE_ID.into(),
        title: format!("Estimated {} mount from {}", est.mount.label(), file_name(&est.source)),
        caption,
        panels: vec![magnitude, loss],
        level_sets: Vec::new(),
        markdown,
        summary,
        warnings: est.warnings.clone(),
        checks: Vec::new(),
    };
    Ok(FitFigure { figure, mount, misfits })
}

/// An empty panel against frequency up to `f_max` Hz, with y `(label, unit)`.
fn fit_panel(id: &str, title: &str, f_max: f64, (y_label, y_unit): (&str, &str)) -> Panel {
    Panel {
        id: id.into(),
        title: title.into(),
        x: Axis { label: "Frequency".into(), unit: "Hz".into(), range: [0.0, f_max], log: false },
        y: Axis { label: y_label.into(), unit: y_unit.into(), range: [0.0, 1.0], log: false },
        series: Vec::new(),
        x_is_frequency: true,
    }
}

/// The model's transfer stiffness at `freq_hz` and amplitude `x_pp_mm`, N/mm.
fn model_k_n_per_mm(mount: &QuasiLinearMount, freq_hz: f64, x_pp_mm: f64) -> Complex<f64> {
    mount.stiffness(s_of(freq_hz), x_pp_mm * 1e-3) * 1e-3
}

/// The measured points and the model line of the `k`th amplitude in the magnitude and the loss
/// panels.
fn push_amplitude_series(
    [magnitude, loss]: [&mut Panel; 2],
    k: usize,
    g: &AmplitudeSpectrum,
    mount: &QuasiLinearMount,
    freqs: &[f64],
) {
    let x = g.x_pp_mm;
    let name = amplitude_name(x);
    let measured_abs: Vec<[f64; 2]> = g.points.iter().map(|p| [p.freq_hz, p.abs_k_n_per_mm()]).collect();
    let measured_loss: Vec<[f64; 2]> = g.points.iter().map(|p| [p.freq_hz, p.loss_angle_deg()]).collect();
    let line: Vec<Complex<f64>> = freqs.iter().map(|&f| model_k_n_per_mm(mount, f, x)).collect();
    let model_abs: Vec<[f64; 2]> = freqs.iter().zip(&line).map(|(&f, kk)| [f, kk.norm()]).collect();
    let model_loss: Vec<[f64; 2]> = freqs.iter().zip(&line).map(|(&f, kk)| [f, kk.arg().to_degrees()]).collect();
    let measured = |pieces| Series {
        name: format!("measured_x_{name}"),
        label: format!("X = {x} mm p-p, measured"),
        role: SeriesRole::Data,
        style: LineStyle::Solid,
        colour: k,
        pieces: vec![pieces],
    };
    let model = |pieces| Series {
        name: format!("model_x_{name}"),
        label: format!("X = {x} mm p-p, model"),
        role: SeriesRole::Fit,
        style: LineStyle::nth(k),
        colour: k,
        pieces: vec![pieces],
    };
    magnitude.series.push(measured(measured_abs));
    magnitude.series.push(model(model_abs));
    loss.series.push(measured(measured_loss));
    loss.series.push(model(model_loss));
}

/// How far the quasi-linear model is from the measured points of one amplitude.
fn model_misfit(g: &AmplitudeSpectrum, mount: &QuasiLinearMount, est: &Estimate) -> ModelMisfit {
    let x = g.x_pp_mm;
    let (mut sum, mut worst, mut worst_loss) = (0.0, 0.0f64, 0.0f64);
    for p in &g.points {
        let meas = p.k_n_per_mm();
        let m = model_k_n_per_mm(mount, p.freq_hz, x);
        let rel = (m - meas).norm() / meas.norm();
        sum += rel * rel;
        worst = worst.max(rel);
        let mut d = m.arg().to_degrees() - p.loss_angle_deg();
        d -= 360.0 * (d / 360.0).round();
        if d.abs() > worst_loss.abs() {
            worst_loss = d;
        }
    }
    let fit_rms = est
        .amplitudes
        .iter()
        .find(|a| (a.x_pp_mm - x).abs() <= 1e-9 * x.abs().max(1.0))
        .map(|a| a.rms_relative_residual);
    ModelMisfit {
        x_pp_mm: x,
        points: g.points.len(),
        fit_rms_relative: fit_rms,
        model_rms_relative: (sum / g.points.len().max(1) as f64).sqrt(),
        model_max_relative: worst,
        model_max_loss_angle_deg: worst_loss,
    }
}

fn fit_markdown(est: &Estimate, caption: &str, misfits: &[ModelMisfit]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Estimated {} mount: measured spectra and model\n", est.mount.label());
    let _ = writeln!(s, "{caption}\n");
    let _ = writeln!(
        s,
        "Misfit relative to |K_measured|: the per-amplitude fit of the estimate, and the quasi-linear model \
         (which adds the averaging and the polynomials in X).\n"
    );
    let _ = writeln!(
        s,
        "| X (mm p-p) | points | fit rms (%) | model rms (%) | model max (%) | model max loss-angle error (deg) |"
    );
    let _ = writeln!(s, "| ---: | ---: | ---: | ---: | ---: | ---: |");
    for m in misfits {
        let fit = m.fit_rms_relative.map(|v| format!("{:.3}", 100.0 * v)).unwrap_or_else(|| "–".into());
        let _ = writeln!(
            s,
            "| {} | {} | {fit} | {:.3} | {:.3} | {:+.2} |",
            m.x_pp_mm,
            m.points,
            100.0 * m.model_rms_relative,
            100.0 * m.model_max_relative,
            m.model_max_loss_angle_deg
        );
    }
    if !est.warnings.is_empty() {
        let _ = writeln!(s, "\n## Warnings\n");
        for w in &est.warnings {
            let _ = writeln!(s, "- {w}");
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::{estimate, paper_synthetic_frequencies_hz, synthetic_spectra, NoiseModel};
    use crate::model::table::paper_table;

    #[test]
    fn noise_free_spectra_lie_on_the_model_up_to_the_averaging() {
        for (kind, order) in [(MountKind::InertiaTrack, 3), (MountKind::FreeDecoupler, 2)] {
            let table = paper_table(kind);
            let spectra =
                synthetic_spectra(&table, &paper_synthetic_frequencies_hz(), NoiseModel::none(), "noise-free");
            let est = estimate(&spectra, kind, order).unwrap();
            let ff = fit_figure(&spectra, &est).unwrap();
            let fig = &ff.figure;
            assert_eq!(fig.panels.len(), 2);
            for p in &fig.panels {
                assert_eq!(p.series.len(), 2 * table.x_pp_mm.len());
                assert!(p.y.range[1] > p.y.range[0]);
                for pair in p.series.chunks(2) {
                    assert_eq!(pair[0].role, SeriesRole::Data);
                    assert_eq!(pair[1].role, SeriesRole::Fit);
                    assert_eq!(pair[0].colour, pair[1].colour);
                }
            }
            for m in &ff.misfits {
                assert!(m.fit_rms_relative.unwrap() < 1e-6, "{kind:?} {m:?}");
                // What remains is the paper's own simplification (averages, polynomials): a few %.
                assert!(m.model_rms_relative < 0.15, "{kind:?} {m:?}");
            }
            assert!(fig.markdown.contains("| X (mm p-p) |"));
        }
    }
}
