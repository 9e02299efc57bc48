//! A 6-DOF model in a Rerun recording: a 3-D view of its bodies (boxes at their CG), mounts
//! (markers with their local axes) and the ground. Scrubbing the `frequency_hz` timeline (1 s
//! stands for 1 Hz) shows the operating deflection shape at that frequency (the in-phase part,
//! magnified), each mount coloured by its amplitude over its largest on the branch; the timeline
//! `ods_cycle_deg` animates one cycle at the target axis's largest amplitude. The magnification,
//! the decoupling table and each mount axis's amplitude against frequency are beside it; more
//! curve sets (`sweep --response`: each coordinate's velocity or acceleration) go to a second tab.

use crate::analysis::report::{BranchEntry, CaseReport};
use crate::figure::space::{corners, displaced, OdsFrame, SpaceFigure};
use crate::sinks::blueprint::{self, Node, ViewSpec};
use crate::sinks::recording::FREQUENCY_TIMELINE;
use rerun::components::Radius;
use rerun::{Color, RecordingStream, RecordingStreamError};

/// The timeline of the cycle animation, in degrees of phase.
pub const CYCLE_TIMELINE: &str = "ods_cycle_deg";

type R = Result<(), RecordingStreamError>;

/// Blue (0) through red (1): a mount's amplitude over its largest.
fn heat(t: f64) -> Color {
    let t = t.clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
    Color::from_rgb(lerp(40.0, 220.0), lerp(90.0, 40.0), lerp(220.0, 30.0))
}

fn f32s(p: [f64; 3]) -> [f32; 3] {
    p.map(|v| v as f32)
}

/// A body's box as the twelve edges through its displaced corners.
fn box_edges(fig: &SpaceFigure, f: &OdsFrame, body: usize, phase: f64) -> Vec<Vec<[f32; 3]>> {
    let c: Vec<[f32; 3]> =
        corners(fig.bodies[body].half_size_m).into_iter().map(|r| f32s(displaced(fig, f, body, r, phase))).collect();
    // corners are ordered (x, y, z) in {-, +}^3: index = 4 ix + 2 iy + iz
    let edges = [(0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5), (2, 6), (3, 7)];
    edges.iter().map(|&(a, b)| vec![c[a], c[b]]).collect()
}

/// The bodies' boxes and the mounts' markers of one frame at one phase.
fn log_shape(rec: &RecordingStream, fig: &SpaceFigure, f: &OdsFrame, phase: f64) -> R {
    for (i, b) in fig.bodies.iter().enumerate() {
        rec.log(
            format!("space/bodies/{}", b.name),
            &rerun::LineStrips3D::new(box_edges(fig, f, i, phase))
                .with_colors([Color::from_rgb(70, 70, 70)])
                .with_radii([Radius::new_ui_points(1.5)]),
        )?;
        rec.log(
            format!("space/bodies/{}/cg", b.name),
            &rerun::Points3D::new([f32s(displaced(fig, f, i, [0.0; 3], phase))])
                .with_labels([b.name.clone()])
                .with_radii([Radius::new_ui_points(4.0)])
                .with_colors([Color::from_rgb(70, 70, 70)]),
        )?;
    }
    let (mut at, mut colours, mut labels) = (Vec::new(), Vec::new(), Vec::new());
    for (k, m) in fig.mounts.iter().enumerate() {
        let p = match m.body {
            Some((i, r)) => displaced(fig, f, i, r, phase),
            None => m.at_m,
        };
        at.push(f32s(p));
        colours.push(heat(f.mount_ratio[k]));
        labels.push(format!("{} {:.0} %", m.name, 100.0 * f.mount_ratio[k]));
    }
    rec.log(
        "space/mounts",
        &rerun::Points3D::new(at).with_colors(colours).with_labels(labels).with_radii([Radius::new_ui_points(9.0)]),
    )
}

/// The shape at the target axis's largest amplitude, at the phase of its largest motion, drawn
/// statically (orange): visible wherever the timelines stand.
fn log_peak_shape(rec: &RecordingStream, fig: &SpaceFigure) -> R {
    let Some(f) = fig.frames.get(fig.peak_frame) else { return Ok(()) };
    let motion = |phase: f64| -> f64 {
        (0..fig.bodies.len())
            .flat_map(|i| corners(fig.bodies[i].half_size_m).into_iter().map(move |r| (i, r)))
            .map(|(i, r)| {
                let a = displaced(fig, f, i, r, phase);
                let rest = fig.bodies[i].cg_m;
                ((a[0] - rest[0] - r[0]).powi(2) + (a[1] - rest[1] - r[1]).powi(2) + (a[2] - rest[2] - r[2]).powi(2))
                    .sqrt()
            })
            .sum()
    };
    let phase =
        (0..36).map(|k| k as f64 * 10f64.to_radians()).max_by(|a, b| motion(*a).total_cmp(&motion(*b))).unwrap_or(0.0);
    for (i, b) in fig.bodies.iter().enumerate() {
        rec.log_static(
            format!("space/peak_shape/{}", b.name),
            &rerun::LineStrips3D::new(box_edges(fig, f, i, phase))
                .with_colors([Color::from_unmultiplied_rgba(235, 130, 20, 200)])
                .with_radii([Radius::new_ui_points(1.0)])
                .with_labels([format!("{}: ODS at {:.3} Hz, x{}", b.name, f.freq_hz, fig.magnification)]),
        )?;
    }
    Ok(())
}

/// The static scene: ground, mounts' axes at rest, the bodies' boxes at rest (faint).
fn log_static(rec: &RecordingStream, fig: &SpaceFigure) -> R {
    let (lo, hi) = fig.bodies.iter().fold(([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]), |(lo, hi), b| {
        (
            [lo[0].min(b.cg_m[0] - 2.0 * b.half_size_m[0]), lo[1].min(b.cg_m[1] - 2.0 * b.half_size_m[1])],
            [hi[0].max(b.cg_m[0] + 2.0 * b.half_size_m[0]), hi[1].max(b.cg_m[1] + 2.0 * b.half_size_m[1])],
        )
    });
    let z = fig.ground_z_m as f32;
    rec.log_static(
        "space/ground",
        &rerun::Boxes3D::from_centers_and_half_sizes(
            [[((lo[0] + hi[0]) / 2.0) as f32, ((lo[1] + hi[1]) / 2.0) as f32, z - 0.005]],
            [[((hi[0] - lo[0]) / 2.0) as f32, ((hi[1] - lo[1]) / 2.0) as f32, 0.005]],
        )
        .with_colors([Color::from_unmultiplied_rgba(160, 160, 150, 90)])
        .with_fill_mode(rerun::FillMode::Solid)
        .with_labels(["ground"]),
    )?;
    // No labels on the arrows: a mount's three arrows start at its marker, whose label names
    // it, and theirs fell on top of it and of each other (the notes give the colours' key).
    let (mut origins, mut vectors, mut colours) = (Vec::new(), Vec::new(), Vec::new());
    let axis_colour = [Color::from_rgb(200, 60, 60), Color::from_rgb(60, 160, 60), Color::from_rgb(60, 90, 210)];
    for m in &fig.mounts {
        for (k, axis) in m.axes.iter().enumerate() {
            let key = ["u", "v", "w"][k];
            let given = m.axis_names.iter().any(|n| n.ends_with(&format!(".{key}")));
            origins.push(f32s(m.at_m));
            vectors.push(axis.map(|v| (v * 0.12) as f32));
            colours.push(if given { axis_colour[k] } else { Color::from_unmultiplied_rgba(150, 150, 150, 120) });
        }
    }
    rec.log_static(
        "space/mount_axes",
        &rerun::Arrows3D::from_vectors(vectors)
            .with_origins(origins)
            .with_colors(colours)
            .with_radii([Radius::new_ui_points(1.0)]),
    )?;
    for b in &fig.bodies {
        rec.log_static(
            format!("space/rest/{}", b.name),
            &rerun::Boxes3D::from_centers_and_half_sizes([f32s(b.cg_m)], [f32s(b.half_size_m)])
                .with_colors([Color::from_unmultiplied_rgba(120, 150, 200, 60)])
                .with_radii([Radius::new_ui_points(0.5)]),
        )?;
    }
    Ok(())
}

/// The decoupling table and the drawing's magnification, as markdown.
pub fn notes_markdown(fig: &SpaceFigure) -> String {
    let mut md = format!(
        "# {}\n\nThe bodies are drawn at rest (faint), in orange at the target axis's largest amplitude (the phase of largest motion), and in grey in their operating deflection shape at the frequency on the `{FREQUENCY_TIMELINE}` timeline (1 s stands for 1 Hz): the in-phase part of the response, **displacements magnified {}x**. The timeline `{CYCLE_TIMELINE}` plays one cycle at {:.3} Hz, where the target axis is largest. Each mount is coloured by its largest axis amplitude over that axis's largest on the branch (blue 0 %, red 100 %); its arrows are its local axes u (red), v (green) and w (blue), grey where the model gives that axis no law.\n",
        fig.title,
        fig.magnification,
        fig.frames.get(fig.peak_frame).map_or(f64::NAN, |f| f.freq_hz)
    );
    if let Some(t) = &fig.decoupling {
        md += &format!("\n## Decoupling table\n\nKinetic energy % per coordinate; {}.\n\n", t.modes_at);
        md += &format!(
            "| mode | Hz | {} |\n|---|---|{}\n",
            t.coordinates.join(" | "),
            "---|".repeat(t.coordinates.len())
        );
        for (k, (m, row)) in t.modes.iter().zip(&t.energy).enumerate() {
            // -0.04 % reads as 0.0, not -0.0
            let cells: Vec<String> =
                row.iter().map(|e| format!("{:.1}", if (100.0 * e).abs() < 0.05 { 0.0 } else { 100.0 * e })).collect();
            md += &format!("| {} | {:.3} | {} |\n", k + 1, m.freq_hz, cells.join(" | "));
        }
    }
    md
}

/// Curves of one quantity against frequency beside the 3-D view, in a view of their own
/// (`sweep --response`: each coordinate's velocity or acceleration).
pub struct CurveSet {
    /// The view's name, with the unit: `coordinate acceleration (g 0-p)`.
    pub view: String,
    /// The entity under `space/`: `coordinates_accel_g_0p`.
    pub entity: String,
    /// The series' unit: `g 0-p`.
    pub unit: String,
    /// Name and `(freq_hz, value)` points.
    pub curves: Vec<(String, Vec<[f64; 2]>)>,
}

/// A sweep's case in the recording: [`record_space_with`] of each mount axis's X along its
/// connected branch and, with `sweep --response`, each coordinate's quantity (two views, the
/// translations' and the rotations'), all read from the report's points.
pub fn record_space_case(rec: &RecordingStream, fig: &SpaceFigure, report: &CaseReport) -> R {
    let curves = report.branches.first().and_then(|b| named_curves(b, "mounts_pp_mm")).unwrap_or_default();
    record_space_with(rec, fig, &curves, &quantity_curves(report))
}

/// Each name's `(freq_hz, value)` along `branch` of the points' object `entity`
/// (`mounts_pp_mm`, `coordinates_accel_g_0p`), in the first point's order; `None` where the
/// points have no such object.
fn named_curves(branch: &BranchEntry, entity: &str) -> Option<Vec<(String, Vec<[f64; 2]>)>> {
    let names = branch.points.first()?.get(entity)?.as_object()?;
    let curves = names
        .keys()
        .map(|name| {
            let pts = branch
                .points
                .iter()
                .filter_map(|p| Some([p["freq_hz"].as_f64()?, p[entity][name].as_f64()?]))
                .collect();
            (name.clone(), pts)
        })
        .collect();
    Some(curves)
}

/// `sweep --response`'s quantity of each coordinate along the connected branch, one set for the
/// translations and one for the rotations (`coordinates_accel_g_0p` ...).
fn quantity_curves(r: &CaseReport) -> Vec<CurveSet> {
    let (Some(q), Some(branch)) = (&r.response_quantity, r.branches.first()) else { return Vec::new() };
    let mut out = Vec::new();
    for (key, unit, what) in [("key", "unit", "translations"), ("key_of_rotations", "unit_of_rotations", "rotations")] {
        let (Some(key), Some(unit)) = (q[key].as_str(), q[unit].as_str()) else { continue };
        let entity = format!("coordinates_{key}");
        let Some(curves) = named_curves(branch, &entity) else { continue };
        let view = format!("{what}: {} ({unit})", q["quantity"].as_str().unwrap_or("?"));
        out.push(CurveSet { view, entity, unit: unit.to_string(), curves });
    }
    out
}

/// Logs the figure, each mount axis's amplitude against frequency (`curves`: name and
/// `(freq_hz, X mm p-p)` pieces) and a blueprint with the 3-D view first.
pub fn record_space(rec: &RecordingStream, fig: &SpaceFigure, curves: &[(String, Vec<[f64; 2]>)]) -> R {
    record_space_with(rec, fig, curves, &[])
}

/// [`record_space`] with more curve sets, each in a view below the mount axes'.
pub fn record_space_with(
    rec: &RecordingStream,
    fig: &SpaceFigure,
    curves: &[(String, Vec<[f64; 2]>)],
    extra: &[CurveSet],
) -> R {
    log_static(rec, fig)?;
    log_peak_shape(rec, fig)?;
    rec.log_static("space/notes", &rerun::TextDocument::from_markdown(notes_markdown(fig)))?;
    let mut last_ns = i64::MIN;
    for f in &fig.frames {
        // One frame per time: frames at one frequency (a fold) keep the first.
        let ns = (f.freq_hz * 1e9).round() as i64;
        if ns <= last_ns {
            continue;
        }
        last_ns = ns;
        rec.set_duration_secs(FREQUENCY_TIMELINE, f.freq_hz);
        log_shape(rec, fig, f, 0.0)?;
    }
    rec.reset_time();
    if let Some(f) = fig.frames.get(fig.peak_frame) {
        for deg in (0..=360).step_by(10) {
            rec.set_time_sequence(CYCLE_TIMELINE, deg);
            log_shape(rec, fig, f, (deg as f64).to_radians())?;
        }
    }
    rec.reset_time();
    log_curves(rec, "space/curves", "X", "mm p-p", curves)?;
    for set in extra {
        log_curves(rec, &format!("space/{}", set.entity), "", &set.unit, &set.curves)?;
    }
    let view = |class: &'static str, name: &str, origin: &str| ViewSpec {
        class,
        name: name.into(),
        origin: origin.into(),
        contents: vec![format!("{origin}/**")],
        x_range_ns: None,
        y_range: None,
        legend_bottom_left: false,
        bounds_2d: None,
    };
    let space = view("3D", &format!("{}: operating deflection shape", fig.title), "space");
    let mut hidden = vec!["space/**".to_string(), "- space/curves/**".into(), "- space/notes".into()];
    hidden.extend(extra.iter().map(|set| format!("- space/{}/**", set.entity)));
    let space = ViewSpec { contents: hidden, ..space };
    let curves_view = view("TimeSeries", "mount axis amplitudes (mm p-p)", "space/curves");
    let notes = ViewSpec {
        contents: vec!["space/notes".into()],
        ..view("TextDocument", "magnification and decoupling table", "space/notes")
    };
    let layout = Node::Horizontal(
        "powertrain in space".into(),
        vec![
            Node::View(space),
            Node::Vertical("beside".into(), vec![Node::View(notes), Node::View(curves_view)], vec![1.0, 1.0]),
        ],
    );
    let mut tabs = vec![layout];
    // The extra curve sets in a tab of their own: the first tab keeps its look.
    if !extra.is_empty() {
        let views: Vec<Node> = extra
            .iter()
            .map(|set| Node::View(view("TimeSeries", &set.view, &format!("space/{}", set.entity))))
            .collect();
        let weights = vec![1.0; views.len()];
        tabs.push(Node::Vertical("response quantities".into(), views, weights));
    }
    blueprint::send(rec, &Node::Tabs("mountfrf".into(), tabs), FREQUENCY_TIMELINE, None)
}

/// Each curve as a series under `prefix/NAME`, named `LETTER NAME (UNIT)`, on the frequency
/// timeline (a fold's points nudged 1 ns apart: time must increase).
fn log_curves(rec: &RecordingStream, prefix: &str, letter: &str, unit: &str, curves: &[(String, Vec<[f64; 2]>)]) -> R {
    for (k, (name, points)) in curves.iter().enumerate() {
        let path = format!("{prefix}/{name}");
        let c = super::viewer_colour(k);
        rec.log_static(
            path.clone(),
            &rerun::SeriesLines::new()
                .with_colors([Color::from_rgb(c[0], c[1], c[2])])
                .with_names([format!("{letter} {name} ({unit})").trim_start().to_string()])
                .with_widths([1.5]),
        )?;
        let mut ns: Vec<i64> = points.iter().map(|p| (p[0] * 1e9).round() as i64).collect();
        for i in 1..ns.len() {
            if ns[i] <= ns[i - 1] {
                ns[i] = ns[i - 1] + 1;
            }
        }
        let secs: Vec<f64> = ns.iter().map(|&n| n as f64 * 1e-9).collect();
        let ys: Vec<f64> = points.iter().map(|p| p[1]).collect();
        rec.send_columns(
            path,
            [rerun::TimeColumn::new_duration_secs(FREQUENCY_TIMELINE, secs)],
            rerun::Scalars::new(ys).columns_of_unit_batches()?,
        )?;
    }
    Ok(())
}
