//! A study in a Rerun recording. The timeline `study_step` counts the cases: scrubbing it shows
//! one case's curve, maxima and backbones over every case's curves drawn faint, marks the case on the plots
//! of peak frequency and peak amplitude against the varied value, and shows its values in a text
//! panel. Every case is drawn in full colour along the parameter (as in the SVG/PNG) on a 2D
//! view that shows on any timeline; the family is also a time series on the `frequency_hz`
//! timeline (1 s stands for 1 Hz), in a second tab, as that view is empty on `study_step`.

use crate::analysis::study::{StudyCase, StudyResult};
use crate::figure::colour_along;
use crate::figure::study::StudyFigure;
use crate::sinks::blueprint::{self, Node, ViewSpec};
use crate::sinks::files::study_plot::ticks;
use crate::sinks::recording::FREQUENCY_TIMELINE;
use rerun::components::Radius;
use rerun::{Color, RecordingStream, RecordingStreamError, TimeColumn};

pub const STUDY_TIMELINE: &str = "study_step";

type R = Result<(), RecordingStreamError>;

/// A 2D canvas: data `x` across 0..1000, `y` up 0..600 (scene `y` points down); also the
/// calibration's fit views (`rig_recording`).
#[derive(Clone, Copy)]
pub(crate) struct Canvas {
    pub x: [f64; 2],
    pub y: [f64; 2],
}

/// The scene region a [`Canvas`] with its axes needs (`ViewSpec::bounds_2d`).
pub(crate) const CANVAS_BOUNDS: [f64; 4] = [-170.0, 1080.0, -700.0, 90.0];

impl Canvas {
    pub fn to(&self, x: f64, y: f64) -> [f32; 2] {
        let tx = (x - self.x[0]) / (self.x[1] - self.x[0]);
        let ty = (y - self.y[0]) / (self.y[1] - self.y[0]);
        [(tx * 1000.0) as f32, (-ty * 600.0) as f32]
    }

    /// Frame, ticks, tick labels and axis titles under `base/axes`.
    pub fn axes(&self, rec: &RecordingStream, base: &str, x_title: &str, y_title: &str) -> R {
        let grey = |v: u8| Color::from_rgb(v, v, v);
        let frame = vec![[0.0f32, 0.0], [1000.0, 0.0], [1000.0, -600.0], [0.0, -600.0], [0.0, 0.0]];
        let (mut strips, mut labels, mut at) = (vec![frame], Vec::new(), Vec::new());
        for x in ticks(self.x) {
            let p = self.to(x, self.y[0]);
            strips.push(vec![p, [p[0], p[1] + 10.0]]);
            at.push([p[0], p[1] + 30.0]);
            labels.push(format!("{}", round(x)));
        }
        for y in ticks(self.y) {
            let p = self.to(self.x[0], y);
            strips.push(vec![p, [p[0] - 10.0, p[1]]]);
            at.push([p[0] - 60.0, p[1]]);
            labels.push(format!("{}", round(y)));
        }
        at.push([500.0, 70.0]);
        labels.push(x_title.to_string());
        at.push([120.0, -650.0]);
        labels.push(y_title.to_string());
        rec.log_static(
            format!("{base}/axes/lines"),
            &rerun::LineStrips2D::new(strips).with_colors([grey(150)]).with_radii([Radius::new_ui_points(0.6)]),
        )?;
        rec.log_static(
            format!("{base}/axes/labels"),
            &rerun::Points2D::new(at)
                .with_labels(labels)
                .with_radii([Radius::new_ui_points(0.5)])
                .with_colors([grey(210)]),
        )
    }
}

fn round(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

fn padded(r: [f64; 2]) -> [f64; 2] {
    let d = (r[1] - r[0]).abs().max(r[1].abs() * 0.05).max(1e-9);
    [r[0] - 0.05 * d, r[1] + 0.05 * d]
}

fn rgb(c: [u8; 3], alpha: u8) -> Color {
    Color::from_unmultiplied_rgba(c[0], c[1], c[2], alpha)
}

/// The parameter's colour in the viewer: viridis without its darkest end, which vanishes on the
/// viewer's black background.
fn viewer_along(t: f64) -> [u8; 3] {
    colour_along(0.2 + 0.8 * t)
}

fn mode_colour(mode: Option<usize>) -> [u8; 3] {
    super::viewer_colour(mode.unwrap_or(0).saturating_sub(1))
}

/// Logs the whole study and sends its layout.
pub fn record_study(rec: &RecordingStream, fig: &StudyFigure, result: &StudyResult) -> R {
    let curves = Canvas { x: fig.freq_range_hz, y: fig.x_range_pp_mm };
    curves.axes(rec, "study/case", "frequency (Hz)", "mount amplitude X (mm p-p)")?;
    let values = padded(fig.value_range);
    let range = |k: usize| {
        let v = fig.maxima.iter().flat_map(|s| s.points.iter().map(move |p| p[k]));
        padded(v.fold([f64::INFINITY, f64::NEG_INFINITY], |a, v| [a[0].min(v), a[1].max(v)]))
    };
    let peaks = [
        ("study/peak_freq", Canvas { x: values, y: range(1) }, 1, "peak frequency (Hz)"),
        ("study/peak_x", Canvas { x: values, y: range(2) }, 2, "peak X (mm p-p)"),
    ];
    for (base, canvas, k, title) in &peaks {
        canvas.axes(rec, base, &fig.parameter_label, title)?;
        for s in &fig.maxima {
            let pts: Vec<[f32; 2]> = s.points.iter().map(|p| canvas.to(p[0], p[*k])).collect();
            let name = format!(
                "{base}/mode_{}{}",
                s.mode.map_or("unknown".into(), |m| m.to_string()),
                crate::sinks::slug(&s.others)
            );
            rec.log_static(
                name,
                &rerun::Points2D::new(pts)
                    .with_colors([rgb(mode_colour(s.mode), 255)])
                    .with_radii([Radius::new_ui_points(3.0)]),
            )?;
        }
    }
    log_family(rec, fig, &curves)?;
    for (curve, case) in fig.curves.iter().zip(result.cases.iter().filter(|c| c.error.is_none())) {
        rec.set_time_sequence(STUDY_TIMELINE, case.index as i64);
        let c = rgb(viewer_along(curve.t), 255);
        let strips: Vec<Vec<[f32; 2]>> =
            curve.pieces.iter().map(|p| p.iter().map(|q| curves.to(q[0], q[1])).collect()).collect();
        rec.log(
            "study/case/current",
            &rerun::LineStrips2D::new(strips).with_colors([c]).with_radii([Radius::new_ui_points(2.0)]),
        )?;
        let backbones: Vec<Vec<[f32; 2]>> =
            curve.backbones.iter().map(|b| b.iter().map(|q| curves.to(q[0], q[1])).collect()).collect();
        rec.log(
            "study/case/backbone",
            &rerun::LineStrips2D::new(backbones)
                .with_colors([Color::from_rgb(200, 200, 200)])
                .with_radii([Radius::new_ui_points(0.8)]),
        )?;
        let labels: Vec<String> =
            case.maxima.iter().map(|m| format!("{:.3} Hz, {:.4} mm", m.freq_hz, m.x_pp_mm)).collect();
        let pts: Vec<[f32; 2]> = case.maxima.iter().map(|m| curves.to(m.freq_hz, m.x_pp_mm)).collect();
        rec.log(
            "study/case/maxima",
            &rerun::Points2D::new(pts)
                .with_labels(labels)
                .with_colors([Color::from_rgb(235, 235, 235)])
                .with_radii([Radius::new_ui_points(4.0)]),
        )?;
        for (base, canvas, k, _) in &peaks {
            let pts: Vec<[f32; 2]> = case
                .maxima
                .iter()
                .map(|m| canvas.to(curve.value, if *k == 1 { m.freq_hz } else { m.x_pp_mm }))
                .collect();
            rec.log(
                format!("{base}/current"),
                &rerun::Points2D::new(pts)
                    .with_colors([Color::from_rgb(255, 255, 255)])
                    .with_radii([Radius::new_ui_points(6.0)]),
            )?;
        }
        rec.log("study/values", &rerun::TextDocument::from_markdown(case_markdown(case)))?;
    }
    rec.reset_time();
    send_layout(rec, fig, &curves)
}

/// Every case faint on the current-case canvas, and as a time series on the frequency timeline.
fn log_family(rec: &RecordingStream, fig: &StudyFigure, canvas: &Canvas) -> R {
    canvas.axes(rec, "study/every", "frequency (Hz)", "mount amplitude X (mm p-p)")?;
    for curve in &fig.curves {
        let colour = viewer_along(curve.t);
        let strips: Vec<Vec<[f32; 2]>> =
            curve.pieces.iter().map(|p| p.iter().map(|q| canvas.to(q[0], q[1])).collect()).collect();
        rec.log_static(
            format!("study/case/all/case_{:04}", curve.index),
            &rerun::LineStrips2D::new(strips.clone())
                .with_colors([rgb(colour, 70)])
                .with_radii([Radius::new_ui_points(0.6)]),
        )?;
        rec.log_static(
            format!("study/every/case_{:04}", curve.index),
            &rerun::LineStrips2D::new(strips)
                .with_colors([rgb(colour, 255)])
                .with_radii([Radius::new_ui_points(1.2)])
                .with_labels([curve.label.clone()])
                .with_show_labels(false),
        )?;
        for (k, piece) in curve.pieces.iter().enumerate() {
            let path = format!("study/family/case_{:04}/piece{k}", curve.index);
            rec.log_static(
                path.clone(),
                &rerun::SeriesLines::new()
                    .with_colors([rgb(colour, 255)])
                    .with_names([curve.label.clone()])
                    .with_widths([1.0]),
            )?;
            // One value per time: a vertical run at a turning point is nudged by 1 ns.
            let mut ns: Vec<i64> = piece.iter().map(|p| (p[0] * 1e9).round() as i64).collect();
            let up = ns.last() >= ns.first();
            for i in 1..ns.len() {
                if up && ns[i] <= ns[i - 1] {
                    ns[i] = ns[i - 1] + 1;
                } else if !up && ns[i] >= ns[i - 1] {
                    ns[i] = ns[i - 1] - 1;
                }
            }
            let secs: Vec<f64> = ns.iter().map(|&n| n as f64 * 1e-9).collect();
            let ys: Vec<f64> = piece.iter().map(|p| p[1]).collect();
            rec.send_columns(
                path,
                [TimeColumn::new_duration_secs(FREQUENCY_TIMELINE, secs)],
                rerun::Scalars::new(ys).columns_of_unit_batches()?,
            )?;
        }
    }
    Ok(())
}

/// The case's values, force, `X_max`, maxima and check, as markdown.
pub fn case_markdown(c: &StudyCase) -> String {
    let mut md = format!("## Case {}\n\n| field | value |\n|---|---|\n", c.index);
    for (k, v) in &c.values {
        md.push_str(&format!("| `{k}` | {v} |\n"));
    }
    md.push_str(&format!(
        "| force | {:.4} N (0-p) |\n| X_max | {:.4} mm p-p at {:.3} Hz |\n",
        c.force_n, c.x_max_pp_mm, c.x_max_freq_hz
    ));
    md.push_str("\n| maximum | frequency (Hz) | X (mm p-p) |\n|---|---|---|\n");
    for m in &c.maxima {
        md.push_str(&format!(
            "| mode {} | {:.3} | {:.4} |\n",
            m.mode.map_or("?".into(), |k| k.to_string()),
            m.freq_hz,
            m.x_pp_mm
        ));
    }
    md.push_str(&format!("\n{} turning points; {}\n", c.turning_points.len(), c.stop));
    if let Some(a) = &c.agreement {
        md.push_str(&format!("\nchecked against the level set ({:?}): {}\n", c.check, a.describe()));
    }
    md
}

fn view(class: &'static str, name: String, origin: &str, contents: Vec<String>) -> ViewSpec {
    ViewSpec {
        class,
        name,
        origin: origin.to_string(),
        contents,
        x_range_ns: None,
        y_range: None,
        legend_bottom_left: false,
        bounds_2d: None,
    }
}

fn send_layout(rec: &RecordingStream, fig: &StudyFigure, curves: &Canvas) -> R {
    let canvas_bounds = Some(CANVAS_BOUNDS);
    let mut case = view(
        "2D",
        "Study: the case at study_step (every case faint)".into(),
        "study/case",
        vec!["study/case/**".into()],
    );
    case.bounds_2d = canvas_bounds;
    let mut freq = view(
        "2D",
        format!("Study: peak frequency vs {}", fig.parameter_label),
        "study/peak_freq",
        vec!["study/peak_freq/**".into()],
    );
    freq.bounds_2d = canvas_bounds;
    let mut x =
        view("2D", format!("Study: peak X vs {}", fig.parameter_label), "study/peak_x", vec!["study/peak_x/**".into()]);
    x.bounds_2d = canvas_bounds;
    let mut every = view(
        "2D",
        format!("Study: every case, coloured by {}", fig.parameter_label),
        "study/every",
        vec!["study/every/**".into()],
    );
    every.bounds_2d = canvas_bounds;
    let mut family = view(
        "TimeSeries",
        "Study: every case, X (mm p-p) vs frequency (select the frequency_hz timeline)".into(),
        "study/family",
        vec!["study/family/**".into()],
    );
    // No time range: the view's axis is the selected timeline, `study_step` at first.
    family.y_range = Some(curves.y);
    let values = view("TextDocument", "Study: case values".into(), "study/values", vec!["study/values".into()]);
    let grid = Node::Grid(
        format!("Study of {}", fig.parameter_label),
        vec![Node::View(case), Node::View(freq), Node::View(every), Node::View(x), Node::View(values)],
        2,
    );
    // The time series in a tab of its own: on `study_step`, where the recording opens, it is empty.
    let series = Node::Grid("Study: every case on frequency_hz".into(), vec![Node::View(family)], 1);
    blueprint::send(rec, &Node::Tabs("mountfrf study".into(), vec![grid, series]), STUDY_TIMELINE, None)
}
