//! A rig comparison (and a calibration) in a Rerun recording: on the `frequency_hz` timeline
//! (1 s stands for 1 Hz) each measured column's record as points and the model's stepped
//! prediction as a line, per sweep direction, with the residual in dB below; the jumps and the
//! numbers as markdown; a calibration's residual, parameters and current prediction over the
//! record per iteration on the `calibration_iteration` timeline, streamed while the fit runs
//! ([`record_iteration`]).

use crate::analysis::rig::calibrate::{CalibrationResult, IterationRecord};
use crate::analysis::rig::compare::Comparison;
use crate::analysis::rig::RigRecord;
use crate::sinks::blueprint::{self, Node, ViewSpec};
use crate::sinks::recording::FREQUENCY_TIMELINE;
use crate::sinks::study_recording::Canvas;
use rerun::{Color, RecordingStream, RecordingStreamError, TimeColumn};

pub const CALIBRATION_TIMELINE: &str = "calibration_iteration";

type R = Result<(), RecordingStreamError>;

fn view(class: &'static str, name: String, origin: &str) -> ViewSpec {
    ViewSpec {
        class,
        name,
        origin: origin.to_string(),
        contents: vec![format!("{origin}/**")],
        x_range_ns: None,
        y_range: None,
        legend_bottom_left: false,
        bounds_2d: None,
    }
}

fn colour(up: bool) -> Color {
    if up {
        Color::from_rgb(0, 114, 178)
    } else {
        Color::from_rgb(213, 94, 0)
    }
}

/// One series on the frequency timeline: `(freq_hz, value)` where the value is known.
fn series(rec: &RecordingStream, path: String, freq: &[f64], values: &[Option<f64>]) -> R {
    let (t, y): (Vec<f64>, Vec<f64>) = freq.iter().zip(values).filter_map(|(f, v)| v.map(|v| (*f, v))).unzip();
    rec.send_columns(
        path,
        [TimeColumn::new_duration_secs(FREQUENCY_TIMELINE, t)],
        rerun::Scalars::new(y).columns_of_unit_batches()?,
    )
}

/// Logs the comparison (and the calibration's iterations) and sends the layout.
pub fn record_rig(rec: &RecordingStream, title: &str, c: &Comparison, calibration: Option<&CalibrationResult>) -> R {
    let mut tabs = Vec::new();
    let columns: Vec<(String, &str)> = {
        let mut seen: Vec<(String, &str)> = Vec::new();
        for r in &c.responses {
            if !seen.iter().any(|(n, _)| *n == r.name) {
                seen.push((r.name.clone(), r.unit));
            }
        }
        seen
    };
    for (ci, (name, unit)) in columns.iter().enumerate() {
        let base = format!("rig/{}", crate::sinks::slug(name));
        for s in &c.steps {
            let dir = s.direction.label();
            let up = s.freq_hz.first() <= s.freq_hz.last();
            rec.log_static(
                format!("{base}/response/measured_{dir}"),
                &rerun::SeriesPoints::new()
                    .with_names([format!("measured, {dir}")])
                    .with_marker_sizes([2.5])
                    .with_colors([colour(up)]),
            )?;
            rec.log_static(
                format!("{base}/response/model_{dir}"),
                &rerun::SeriesLines::new()
                    .with_names([format!("model, {dir}")])
                    .with_widths([1.5])
                    .with_colors([colour(up)]),
            )?;
            rec.log_static(
                format!("{base}/residual_db/{dir}"),
                &rerun::SeriesPoints::new()
                    .with_names([format!("20 log10(model / measured), {dir}")])
                    .with_marker_sizes([2.0])
                    .with_colors([colour(up)]),
            )?;
            series(rec, format!("{base}/response/measured_{dir}"), &s.freq_hz, &s.measured[ci])?;
            series(rec, format!("{base}/response/model_{dir}"), &s.freq_hz, &s.model[ci])?;
            series(rec, format!("{base}/residual_db/{dir}"), &s.freq_hz, &s.residual_db[ci])?;
        }
        let response = view(
            "TimeSeries",
            format!("{name} ({unit}): measured points, model's stepped prediction"),
            &format!("{base}/response"),
        );
        let residual = view("TimeSeries", format!("{name}: residual (dB)"), &format!("{base}/residual_db"));
        tabs.push(Node::Vertical(name.clone(), vec![Node::View(response), Node::View(residual)], vec![2.0, 1.0]));
    }
    rec.log_static("rig/summary", &rerun::TextDocument::from_markdown(summary(title, c, calibration)))?;
    if calibration.is_some() {
        // The iterations themselves were streamed as they came (`record_iteration`).
        let cal_views = vec![
            Node::View(view(
                "TimeSeries",
                "calibration: RMS residual (dB) per iteration".into(),
                "calibration/residual_rms_db",
            )),
            Node::View(view(
                "TimeSeries",
                "calibration: each parameter over its start".into(),
                "calibration/relative_to_start",
            )),
        ];
        let mut fits = Vec::new();
        for (name, unit) in &columns {
            let origin = format!("calibration/fit/{}", crate::sinks::slug(name));
            let title = format!("calibration: {name} ({unit}) against Hz, the record and the current prediction");
            let mut v = view("2D", title, &origin);
            v.bounds_2d = Some(crate::sinks::study_recording::CANVAS_BOUNDS);
            fits.push(Node::View(v));
        }
        let mut rows = cal_views;
        rows.push(Node::Horizontal("calibration: the fit".into(), fits));
        tabs.push(Node::Vertical("Calibration".into(), rows, vec![1.0, 1.0, 2.0]));
    }
    tabs.push(Node::View(view("TextDocument", "Summary".into(), "rig/summary")));
    // A calibration opens on its fit, on its own timeline (the other tabs plot on the frequency
    // timeline: pick `frequency_hz` in the time panel for them).
    let (timeline, tab) =
        if calibration.is_some() { (CALIBRATION_TIMELINE, Some("Calibration")) } else { (FREQUENCY_TIMELINE, None) };
    blueprint::send(rec, &Node::Tabs("mountfrf rig".into(), tabs), timeline, tab)
}

/// The numbers as markdown.
pub fn summary(title: &str, c: &Comparison, calibration: Option<&CalibrationResult>) -> String {
    let mut md = format!(
        "# {title}\n\nF = {:.4} N (0-p); residual 20 log10(model / measured): {:.3} dB RMS.\n\n",
        c.force_n, c.rms_db
    );
    md.push_str("| response | sweep | rms dB | median abs dB | max dB |\n|---|---|---|---|---|\n");
    for r in &c.responses {
        md.push_str(&format!(
            "| {} | {} | {:.3} | {:.3} | {:.2} |\n",
            r.name,
            r.direction.label(),
            r.rms_db,
            r.median_abs_db,
            r.max_db
        ));
    }
    md.push_str(&format!("\nJumps (read on `{}`: {}):\n\n", c.jump_column, c.jump_rule));
    for (what, jumps) in [("record", &c.measured_jumps), ("model", &c.model_jumps)] {
        for j in jumps {
            md.push_str(&format!(
                "- {what}, {}: {:.4} Hz, {:.4} to {:.4} mm p-p\n",
                j.sweep.label(),
                j.freq_hz,
                j.from_x_pp_mm,
                j.to_x_pp_mm
            ));
        }
    }
    if let Some(cal) = calibration {
        md.push_str(&format!("\n## Calibration\n\n{} iterations, converged: {}, residual {:.4} dB RMS (start {:.3}).\n\n| path | start | value | 95 % interval |\n|---|---|---|---|\n", cal.iterations, cal.converged, cal.residual_rms_db, cal.start_residual_rms_db));
        for p in &cal.parameters {
            md.push_str(&format!(
                "| {} | {} | {:.6} | {:.6} .. {:.6} |\n",
                p.path, p.start, p.value, p.ci95[0], p.ci95[1]
            ));
        }
        for w in &cal.warnings {
            md.push_str(&format!("\nwarning: {w}\n"));
        }
    }
    md
}

/// A column's fit view: frequency across the record's band, the column's unit up to 1.3 times
/// the record's largest value.
fn fit_canvas(record: &RigRecord, ci: usize) -> Canvas {
    let all = record.sweeps.iter().flat_map(|s| s.freq_hz.iter().copied());
    let (lo, hi) = all.fold((f64::INFINITY, 0.0f64), |(lo, hi), f| (lo.min(f), hi.max(f)));
    let top = record.sweeps.iter().flat_map(|s| s.values.iter().filter_map(|r| r[ci])).fold(0.0, f64::max);
    Canvas { x: [lo, hi.max(lo * (1.0 + 1e-9))], y: [0.0, (1.3 * top).max(f64::MIN_POSITIVE)] }
}

/// Points or a line of one sweep of one column on its canvas (values beyond it clipped to its top).
fn on_canvas(canvas: &Canvas, freq: &[f64], rows: &[Vec<Option<f64>>], ci: usize) -> Vec<[f32; 2]> {
    freq.iter().zip(rows).filter_map(|(f, row)| Some(canvas.to(*f, row[ci]?.min(canvas.y[1])))).collect()
}

/// Before a calibration's first iteration: each column's fit view, its axes and the record's
/// points (frequency in Hz across, the column's unit up).
pub fn record_fit_points(rec: &RecordingStream, record: &RigRecord) -> R {
    for (ci, c) in record.columns.iter().enumerate() {
        let base = format!("calibration/fit/{}", crate::sinks::slug(&c.name));
        let canvas = fit_canvas(record, ci);
        canvas.axes(rec, &base, "frequency (Hz)", &format!("{} ({})", c.name, c.unit))?;
        for s in &record.sweeps {
            let points = on_canvas(&canvas, &s.freq_hz, &s.values, ci);
            let dot = rerun::components::Radius::new_ui_points(2.0);
            let path = format!("{base}/measured_{}", s.direction.label());
            rec.log_static(path, &rerun::Points2D::new(points).with_radii([dot]).with_colors([colour(s.ascending())]))?;
        }
    }
    Ok(())
}

/// One iteration of a calibration as it happens, on the `calibration_iteration` timeline: the
/// RMS residual, each parameter over its start (`starts` in the parameters' order), and each
/// column's current prediction over the record.
pub fn record_iteration(
    rec: &RecordingStream,
    record: &RigRecord,
    starts: &[(String, f64)],
    it: &IterationRecord,
) -> R {
    rec.set_time_sequence(CALIBRATION_TIMELINE, it.iteration as i64);
    rec.log("calibration/residual_rms_db", &rerun::Scalars::new([it.residual_rms_db]))?;
    for ((path, start), v) in starts.iter().zip(&it.values) {
        let path = format!("calibration/relative_to_start/{}", crate::sinks::slug(path));
        rec.log(path, &rerun::Scalars::new([v / start]))?;
    }
    if let Some(model) = &it.model {
        for (ci, c) in record.columns.iter().enumerate() {
            let canvas = fit_canvas(record, ci);
            for (s, m) in record.sweeps.iter().zip(model) {
                let line = on_canvas(&canvas, &s.freq_hz, m, ci);
                let path = format!("calibration/fit/{}/model_{}", crate::sinks::slug(&c.name), s.direction.label());
                rec.log(path, &rerun::LineStrips2D::new([line]).with_colors([colour(s.ascending())]))?;
            }
        }
    }
    rec.reset_time();
    Ok(())
}
