//! The Rerun sink: every finished curve is sent at once (pieces as separate entities of one
//! series style, on the `frequency_hz` timeline where 1 s stands for 1 Hz), continuation steps
//! go to a monitor on the `continuation_step` timeline, each figure gets a markdown document and
//! a 2D level-set picture, and at the end a blueprint lays out one tab per figure.

use super::blueprint::{self, Node, ViewSpec};
use super::{slug, viewer_colour};

use crate::figure::{Figure, LevelSetPicture, Panel, Series, SeriesRole};
use crate::figure::{FigureStart, RunObserver};
use crate::solve::continuation::StepRecord;
use rerun::{RecordingStream, TimeColumn};

pub const FREQUENCY_TIMELINE: &str = "frequency_hz";
pub const AMPLITUDE_TIMELINE: &str = "amplitude_mm_pp";
pub const ORDER_TIMELINE: &str = "polynomial_order";
pub const STEP_TIMELINE: &str = "continuation_step";
/// The rig's steps of a stepped-sine panel: the up-sweep, then the down-sweep.
pub const RIG_TIMELINE: &str = "stepped_sine_step";

/// Which timeline a panel's x axis is on, and its value in seconds for an x.
pub fn timeline_of(panel: &Panel) -> &'static str {
    if panel.x_is_frequency {
        FREQUENCY_TIMELINE
    } else if panel.x.unit == "mm p-p" {
        AMPLITUDE_TIMELINE
    } else {
        ORDER_TIMELINE
    }
}

/// The value logged for a `y` of the panel: magnitudes (log axes) in dB re 1 unit.
pub fn logged_value(panel: &Panel, y: f64) -> f64 {
    if panel.y.log {
        20.0 * y.log10()
    } else {
        y
    }
}

pub fn logged_unit(panel: &Panel) -> String {
    if panel.y.log {
        format!("dB re 1 {}", panel.y.unit)
    } else {
        panel.y.unit.clone()
    }
}

/// Entity path of a panel and of a series piece.
pub fn panel_path(figure_id: &str, panel_id: &str) -> String {
    format!("{}/{}", slug(figure_id), slug(panel_id))
}

pub fn piece_path(figure_id: &str, panel_id: &str, series: &str, piece: usize) -> String {
    format!("{}/{}/p{piece}", panel_path(figure_id, panel_id), slug(series))
}

pub fn view_name(panel: &Panel) -> String {
    let unit = logged_unit(panel);
    if unit.is_empty() {
        panel.title.clone()
    } else {
        format!("{} [{}]", panel.title, unit)
    }
}

pub struct RecordingSink {
    pub rec: RecordingStream,
    step: i64,
    pending: Vec<(String, StepRecord)>,
    /// When the buffered steps were last sent: they go out every few tens of milliseconds, so a
    /// live viewer sees each curve grow while it is computed.
    last_flush: std::time::Instant,
    last_context: String,
    figures: Vec<(String, Node)>,
    errors: Vec<String>,
    /// Tab shown when the recording opens (a figure title such as `Fig. 8`).
    pub active_tab: Option<String>,
    /// Steps the rig has played per stepped-sine panel (the down-sweep continues the up-sweep).
    rig_steps: std::collections::HashMap<String, i64>,
    /// A viewer may be watching (the default): continuation steps go out every 50 ms and before
    /// each curve, and every figure is flushed before the run goes on, so that it sees each curve
    /// grow. `false` for a recording that is only saved: the steps go out in bulk at each
    /// figure's end (the same rows in far fewer chunks, which the file's writer and its footer
    /// index handle at a fraction of the cost) and flushes do not wait for the writer.
    pub live: bool,
}

/// Steps buffered at most before they are sent, when no viewer watches (`live` false).
const BULK_STEPS: usize = 16_384;

const ABOUT: &str = "# mountfrf recording\n\nNonlinear frequency responses of quarter-vehicle models with \
amplitude-sensitive hydraulic engine mounts (Lee & Singh), by one-term harmonic balance and pseudo-arclength \
continuation, checked against the fixed-amplitude level set.\n\n\
* **Frequency is on the timeline `frequency_hz`: 1 s on it stands for 1 Hz.** Select that timeline (it is \
selected when the recording opens) to see the response curves.\n\
* Fig. 4 (x = X, 1 s stands for 1 mm p-p) and the Section 3.7 study (x = polynomial order) are on the \
frequency timeline too, and on their own (`amplitude_mm_pp`, `polynomial_order`). The continuation monitor \
(frequency, X, step length, Newton iterations of every accepted step) is on `continuation_step`, and on \
`frequency_hz` as a scatter over all sweeps.\n\
* Magnitudes are logged in dB re 1 m/N (20 log10 of the receptance or normalized response in m/N); amplitudes \
in mm peak-to-peak; phases in degrees. The figures' SVG/PNG files show magnitudes on a log axis in m/N.\n\
* A branch that folds back in frequency is split at its turning points into pieces (`p0`, `p1` ...) that \
each run one way; isolated branches (found by the level set, not reachable by the sweep) are separate, \
thinner series labelled *isolated branch*.\n\
* Each figure's tab holds its notes (forces for each X_max, peaks, ad hoc errors) and a 2D picture of \
every branch of G(w, X) = F: x = frequency, y = X (up), isolated branches thinner.\n\
* Stepped-sine panels also play the rig's record step by step on the timeline `stepped_sine_step` \
(the up-sweep, then the down-sweep): scrub it to see the response jump at the folds.\n";

impl RecordingSink {
    pub fn new(rec: RecordingStream) -> Self {
        let _ = rec.log_static("about", &rerun::TextDocument::from_markdown(ABOUT));
        for (name, label) in [
            ("freq_hz", "frequency (Hz)"),
            ("x_pp_mm", "mount amplitude X (mm p-p)"),
            ("step_length", "step length"),
            ("newton_iters", "Newton iterations"),
        ] {
            let _ = rec.log_static(
                format!("monitor/{name}"),
                &rerun::SeriesPoints::new()
                    .with_names([label])
                    .with_marker_sizes([1.5])
                    .with_colors([rerun::Color::from_rgb(86, 180, 233)]),
            );
        }
        let _ = rec.log_static(
            "monitor/step_length/rejected",
            &rerun::SeriesPoints::new()
                .with_names(["rejected step (retried shorter)"])
                .with_marker_sizes([2.0])
                .with_colors([rerun::Color::from_rgb(213, 94, 0)]),
        );
        RecordingSink {
            rec,
            step: 0,
            pending: Vec::new(),
            last_flush: std::time::Instant::now(),
            last_context: String::new(),
            figures: Vec::new(),
            errors: Vec::new(),
            active_tab: None,
            rig_steps: std::collections::HashMap::new(),
            live: true,
        }
    }

    fn check(&mut self, r: Result<(), rerun::RecordingStreamError>) {
        if let Err(e) = r {
            if self.errors.len() < 5 {
                self.errors.push(e.to_string());
            }
        }
    }

    pub fn errors(&self) -> &[String] {
        &self.errors
    }

    /// Sends the buffered continuation steps as columns.
    fn flush_steps(&mut self) {
        if self.pending.is_empty() {
            return;
        }
        let all_steps: Vec<i64> = (0..self.pending.len() as i64).map(|i| self.step + i).collect();
        self.step += self.pending.len() as i64;
        let mut results = Vec::new();
        // Accepted steps on the monitor; rejected ones (retried shorter) as their step length.
        for accepted in [true, false] {
            let rows: Vec<(i64, &StepRecord)> = all_steps
                .iter()
                .zip(&self.pending)
                .filter(|(_, (_, r))| r.accepted == accepted)
                .map(|(&i, (_, r))| (i, r))
                .collect();
            if rows.is_empty() {
                continue;
            }
            let steps: Vec<i64> = rows.iter().map(|(i, _)| *i).collect();
            let col = |f: &dyn Fn(&StepRecord) -> f64| rows.iter().map(|(_, r)| f(r)).collect::<Vec<f64>>();
            let series: Vec<(&str, Vec<f64>)> = if accepted {
                vec![
                    ("freq_hz", col(&|r| r.freq_hz)),
                    ("x_pp_mm", col(&|r| r.x_pp_mm)),
                    ("step_length", col(&|r| r.step_length)),
                    ("newton_iters", col(&|r| r.newton_iters as f64)),
                ]
            } else {
                vec![("step_length/rejected", col(&|r| r.step_length))]
            };
            let freqs = col(&|r| r.freq_hz);
            for (name, values) in series {
                let scalars = rerun::Scalars::new(values).columns_of_unit_batches();
                // On the step timeline, and on the frequency timeline as a scatter over all
                // sweeps (where the steps shrank, where Newton worked hard).
                let times = [
                    TimeColumn::new_sequence(STEP_TIMELINE, steps.clone()),
                    TimeColumn::new_duration_secs(FREQUENCY_TIMELINE, freqs.clone()),
                ];
                results.push(match scalars {
                    Ok(cols) => self.rec.send_columns(format!("monitor/{name}"), times, cols),
                    Err(e) => Err(e.into()),
                });
            }
        }
        let steps = all_steps;
        // The curve each run of steps belongs to, as a log line at its first step.
        let mut idx = Vec::new();
        let mut texts = Vec::new();
        let mut prev = self.last_context.clone();
        for (i, (ctx, _)) in self.pending.iter().enumerate() {
            if *ctx != prev {
                idx.push(steps[i]);
                texts.push(ctx.clone());
                prev = ctx.clone();
            }
        }
        self.last_context = prev;
        if !texts.is_empty() {
            let r = rerun::TextLog::update_fields().with_many_text(texts).columns_of_unit_batches();
            results.push(match r {
                Ok(cols) => self.rec.send_columns("monitor/log", [TimeColumn::new_sequence(STEP_TIMELINE, idx)], cols),
                Err(e) => Err(e.into()),
            });
        }
        self.pending.clear();
        self.last_flush = std::time::Instant::now();
        for r in results {
            self.check(r);
        }
    }

    fn log_series(
        &mut self,
        figure_id: &str,
        panel: &Panel,
        series: &Series,
    ) -> Result<(), rerun::RecordingStreamError> {
        let rgb = viewer_colour(series.colour);
        // Unstable segments: halfway to white and wider, over their curve (the viewer has no dashes).
        let light = |v: u8| ((v as u16 + 255) / 2) as u8;
        let rgba = match series.role {
            SeriesRole::Isolated => [rgb[0], rgb[1], rgb[2], 150],
            SeriesRole::Unstable => [light(rgb[0]), light(rgb[1]), light(rgb[2]), 255],
            SeriesRole::Branch => [rgb[0], rgb[1], rgb[2], 90],
            _ => [rgb[0], rgb[1], rgb[2], 255],
        };
        let color = rerun::Color::from_unmultiplied_rgba(rgba[0], rgba[1], rgba[2], rgba[3]);
        let label = format!("{} ({})", series.label, series.style.glyph());
        let timeline = timeline_of(panel);
        for (k, piece) in series.pieces.iter().enumerate() {
            if piece.is_empty() {
                continue;
            }
            let path = piece_path(figure_id, &panel.id, &series.name, k);
            if series.role.is_markers() {
                self.rec.log_static(
                    path.clone(),
                    &rerun::SeriesPoints::new()
                        .with_colors([color])
                        .with_names([if series.label.starts_with("○, local maxima at ") {
                            format!("{} (○ maxima)", series.label.trim_start_matches("○, local maxima at "))
                        } else {
                            series.label.clone()
                        }])
                        .with_markers([rerun::components::MarkerShape::Circle])
                        .with_marker_sizes([4.0]),
                )?;
            } else {
                let width = match series.role {
                    SeriesRole::Isolated => 1.0,
                    SeriesRole::Unstable => 3.5,
                    SeriesRole::Linear | SeriesRole::KOmega | SeriesRole::KelvinVoigt | SeriesRole::Classical => 1.5,
                    _ => 2.0,
                };
                self.rec.log_static(
                    path.clone(),
                    &rerun::SeriesLines::new().with_colors([color]).with_names([label.clone()]).with_widths([width]),
                )?;
            }
            let xs: Vec<f64> = piece.iter().map(|p| p[0]).collect();
            let ys: Vec<f64> = piece.iter().map(|p| logged_value(panel, p[1])).collect();
            // A timeline holds one value per time: points of a piece that share an x (a vertical
            // run at a turning point) would overwrite each other, so they are nudged by 1 ns.
            let mut ns: Vec<i64> = xs.iter().map(|x| (x * 1e9).round() as i64).collect();
            let ascending = ns.last() >= ns.first();
            for i in 1..ns.len() {
                if ascending && ns[i] <= ns[i - 1] {
                    ns[i] = ns[i - 1] + 1;
                } else if !ascending && ns[i] >= ns[i - 1] {
                    ns[i] = ns[i - 1] - 1;
                }
            }
            let secs: Vec<f64> = ns.iter().map(|&n| n as f64 * 1e-9).collect();
            // Panels whose x is not a frequency are on their own timeline and on the frequency
            // timeline too (the view name gives the unit), so that they show whichever is selected.
            let mut times = vec![TimeColumn::new_duration_secs(timeline, secs.clone())];
            if timeline != FREQUENCY_TIMELINE {
                times.push(TimeColumn::new_duration_secs(FREQUENCY_TIMELINE, secs));
            }
            self.rec.send_columns(path, times, rerun::Scalars::new(ys).columns_of_unit_batches()?)?;
        }
        Ok(())
    }

    /// A stepped-sine record played step by step on [`RIG_TIMELINE`]: the rig's frequency and
    /// the mount amplitude it reads, so that scrubbing shows the response jump.
    fn log_rig(&mut self, figure_id: &str, panel: &Panel, series: &Series) -> Result<(), rerun::RecordingStreamError> {
        let base = format!("{}_rig", panel_path(figure_id, &panel.id));
        let start = *self.rig_steps.get(&base).unwrap_or(&0);
        let points: Vec<[f64; 2]> = series.pieces.iter().flatten().copied().collect();
        let rgb = viewer_colour(series.colour);
        let color = rerun::Color::from_rgb(rgb[0], rgb[1], rgb[2]);
        let steps: Vec<i64> = (start..start + points.len() as i64).collect();
        self.rig_steps.insert(base.clone(), start + points.len() as i64);
        for (k, (name, unit)) in [("x_pp_mm", "X (mm p-p)"), ("freq_hz", "frequency (Hz)")].into_iter().enumerate() {
            let path = format!("{base}/{name}/{}", series.name);
            let label = format!("{}: {unit}", series.label);
            self.rec.log_static(
                path.clone(),
                &rerun::SeriesLines::new().with_colors([color]).with_names([label]).with_widths([2.0]),
            )?;
            let ys: Vec<f64> = points.iter().map(|p| p[1 - k]).collect();
            // One second per step, on the rig's timeline and on the frequency timeline the
            // recording opens on (as the other panels whose x is not a frequency): one axis range
            // serves both.
            let secs: Vec<f64> = steps.iter().map(|&n| n as f64).collect();
            let times = [
                TimeColumn::new_duration_secs(RIG_TIMELINE, secs.clone()),
                TimeColumn::new_duration_secs(FREQUENCY_TIMELINE, secs),
            ];
            self.rec.send_columns(path, times, rerun::Scalars::new(ys).columns_of_unit_batches()?)?;
        }
        Ok(())
    }

    fn log_level_set(
        &mut self,
        figure_id: &str,
        k: usize,
        pic: &LevelSetPicture,
    ) -> Result<String, rerun::RecordingStreamError> {
        let base = format!("{}/levelset{k}", slug(figure_id));
        let canvas = LevelSetCanvas::new(pic);
        self.log_level_set_axes(&base, &canvas)?;
        for level in &pic.levels {
            let rgb = viewer_colour(level.colour);
            for (b, (isolated, pts)) in level.branches.iter().enumerate() {
                let strip: Vec<[f32; 2]> = pts.iter().map(|&p| canvas.to(p)).collect();
                // Isolated branches: thinner and paler; one short label per level, on its
                // connected branch only.
                let (c, radius) = if *isolated {
                    (
                        [
                            (rgb[0] as u16 + 255) as u8 / 2,
                            (rgb[1] as u16 + 255) as u8 / 2,
                            (rgb[2] as u16 + 255) as u8 / 2,
                        ],
                        0.75,
                    )
                } else {
                    (rgb, 1.5)
                };
                let mut strips = rerun::LineStrips2D::new([strip])
                    .with_colors([rerun::Color::from_rgb(c[0], c[1], c[2])])
                    .with_radii([rerun::components::Radius::new_ui_points(radius)]);
                if !*isolated {
                    strips = strips
                        .with_labels([level.label.split(',').next().unwrap_or("").to_string()])
                        .with_show_labels(false);
                }
                let kind = if *isolated { "isolated" } else { "connected" };
                self.rec.log_static(format!("{base}/{}/{kind}{b}", slug(&level.label)), &strips)?;
            }
        }
        Ok(base)
    }

    /// The level-set canvas's frame, ticks, tick labels and axis titles.
    fn log_level_set_axes(&mut self, base: &str, canvas: &LevelSetCanvas) -> Result<(), rerun::RecordingStreamError> {
        let LevelSetCanvas { f0, f1, x1 } = *canvas;
        let frame = vec![[0.0f32, 0.0], [1000.0, 0.0], [1000.0, -600.0], [0.0, -600.0], [0.0, 0.0]];
        let mut ticks = Vec::new();
        let mut labels = Vec::new();
        let mut label_pos = Vec::new();
        for i in 0..=2 {
            let f = f0 + (f1 - f0) * i as f64 / 2.0;
            let p = canvas.to([f, 0.0]);
            ticks.push(vec![p, [p[0], p[1] + 10.0]]);
            label_pos.push([p[0], p[1] + 30.0]);
            labels.push(format!("{f:.1} Hz"));
            let x = x1 * i as f64 / 2.0;
            let q = canvas.to([f0, x]);
            ticks.push(vec![q, [q[0] - 10.0, q[1]]]);
            label_pos.push([q[0] - 80.0, q[1]]);
            labels.push(format!("{x:.2} mm"));
        }
        self.rec.log_static(
            format!("{base}/axes/frame"),
            &rerun::LineStrips2D::new([frame])
                .with_colors([rerun::Color::from_rgb(150, 150, 150)])
                .with_radii([rerun::components::Radius::new_ui_points(0.75)]),
        )?;
        self.rec.log_static(
            format!("{base}/axes/ticks"),
            &rerun::LineStrips2D::new(ticks)
                .with_colors([rerun::Color::from_rgb(150, 150, 150)])
                .with_radii([rerun::components::Radius::new_ui_points(0.5)]),
        )?;
        self.rec.log_static(
            format!("{base}/axes/labels"),
            &rerun::Points2D::new(label_pos)
                .with_labels(labels)
                .with_radii([rerun::components::Radius::new_ui_points(0.5)])
                .with_colors([rerun::Color::from_rgb(200, 200, 200)]),
        )?;
        self.rec.log_static(
            format!("{base}/axes/titles"),
            &rerun::Points2D::new([[750.0f32, 70.0], [120.0, -670.0]])
                .with_labels(["frequency (Hz)", "mount amplitude X (mm p-p)"])
                .with_radii([rerun::components::Radius::new_ui_points(0.5)])
                .with_colors([rerun::Color::from_rgb(220, 220, 220)]),
        )?;
        Ok(())
    }

    /// Lays out the recording before anything is computed: a tab per figure to come with a view
    /// per panel (the axis ranges follow in the final layout), in the order of the final layout.
    /// A live viewer is sent it at once, so that it is readable from the first curve; a recording
    /// that is only saved is not (`live` false): the final layout replaces it before anyone can
    /// open the file, and sending it would add a second copy of every container and view (227 of
    /// `paper`'s 1658 chunks, each encoded and indexed in the footer, which is written last).
    pub fn plan(&mut self, figures: &[FigureStart]) {
        for f in figures {
            let views = f
                .panels
                .iter()
                .map(|(pid, title)| {
                    Node::View(ViewSpec {
                        class: "TimeSeries",
                        name: title.clone(),
                        origin: format!("/{}", panel_path(&f.id, pid)),
                        contents: vec!["$origin/**".into()],
                        x_range_ns: None,
                        y_range: None,
                        legend_bottom_left: false,
                        bounds_2d: None,
                    })
                })
                .collect();
            let node = figure_layout(&f.title, views, vec![notes_view(&f.id, &f.title)]);
            self.figures.push((f.id.clone(), node));
        }
        if self.live {
            self.send_blueprint();
        }
    }

    /// Sends the layout: an "About" tab, one tab per figure, the continuation monitor.
    pub fn send_blueprint(&mut self) {
        self.flush_steps();
        let mut tabs = vec![Node::View(ViewSpec {
            class: "TextDocument",
            name: "About this recording".into(),
            origin: "/about".into(),
            contents: vec!["$origin".into()],
            x_range_ns: None,
            y_range: None,
            legend_bottom_left: false,
            bounds_2d: None,
        })];
        tabs.extend(self.figures.iter().map(|(_, n)| n.clone()));
        // No x range: the same views serve the step and the frequency timelines.
        let monitor_range: Option<(i64, i64)> = None;
        let monitor_view = |name: &str, entity: &str| {
            Node::View(ViewSpec {
                class: "TimeSeries",
                name: format!("{name}: select the continuation_step timeline to see it per step (on frequency_hz: over frequency, all sweeps)"),
                origin: format!("/monitor/{entity}"),
                contents: vec!["$origin/**".into()],
                x_range_ns: monitor_range,
                y_range: None,
                legend_bottom_left: false,
                bounds_2d: None,
            })
        };
        tabs.push(Node::Vertical(
            "Continuation monitor".into(),
            vec![
                monitor_view("frequency (Hz)", "freq_hz"),
                monitor_view("mount amplitude X (mm p-p)", "x_pp_mm"),
                monitor_view("step length (scaled arc length)", "step_length"),
                monitor_view("Newton iterations", "newton_iters"),
                Node::View(ViewSpec {
                    class: "TextLog",
                    name: "Curves and notes".into(),
                    origin: "/monitor/log".into(),
                    contents: vec!["$origin".into()],
                    x_range_ns: None,
                    y_range: None,
                    legend_bottom_left: false,
                    bounds_2d: None,
                }),
            ],
            vec![1.0, 1.0, 1.0, 1.0, 1.2],
        ));
        let root = Node::Tabs("mountfrf".into(), tabs);
        let r = blueprint::send(&self.rec, &root, FREQUENCY_TIMELINE, self.active_tab.as_deref());
        self.check(r);
    }

    /// Flushes everything to the sink (the file stays valid at any point after this); without a
    /// viewer (`live` false) the stream's writer is asked to flush and the run goes on while it
    /// writes.
    pub fn flush(&mut self) {
        self.flush_steps();
        self.flush_stream();
    }

    fn flush_stream(&mut self) {
        let flushed = if self.live {
            self.rec.flush_with_timeout(std::time::Duration::from_secs(10))
        } else {
            self.rec.flush_async()
        };
        if let Err(e) = flushed {
            self.errors.push(e.to_string());
        }
    }

    /// Ends the recording: everything flushed and waited for, and a file's footer (its index)
    /// written, so that the file is complete before it is given its final name. A flush that
    /// fails (a writer stuck on a full disk) is an error and nothing more is waited for: the
    /// footer would wait for that writer for ever.
    pub fn finish(&mut self) {
        self.flush_steps();
        match self.rec.flush_with_timeout(std::time::Duration::from_secs(10)) {
            Ok(()) => self.rec.finalize_deferred_sinks(),
            Err(e) => self.errors.push(e.to_string()),
        }
    }
}

impl RunObserver for RecordingSink {
    fn figure_started(&mut self, scenario: &FigureStart) {
        let r = self.rec.log_static(
            format!("{}/notes", slug(&scenario.id)),
            &rerun::TextDocument::from_markdown(format!(
                "# {}\n\n{}\n\n(computing …)",
                scenario.title, scenario.caption
            )),
        );
        self.check(r);
    }

    fn step(&mut self, context: &str, record: &StepRecord) {
        self.pending.push((context.to_string(), record.clone()));
        let due = if self.live {
            self.pending.len() >= 256 || self.last_flush.elapsed() >= std::time::Duration::from_millis(50)
        } else {
            self.pending.len() >= BULK_STEPS
        };
        if due {
            self.flush_steps();
        }
    }

    fn series_done(&mut self, figure_id: &str, panel: &Panel, series: &Series) {
        // A live viewer sees a curve's steps before the curve.
        if self.live {
            self.flush_steps();
        }
        let r = self.log_series(figure_id, panel, series);
        self.check(r);
        if series.role == SeriesRole::Stepped {
            let r = self.log_rig(figure_id, panel, series);
            self.check(r);
        }
    }

    fn note(&mut self, _figure_id: &str, text: &str) {
        self.flush_steps();
        self.rec.set_time_sequence(STEP_TIMELINE, self.step);
        let r =
            self.rec.log("monitor/log", &rerun::TextLog::new(text.to_string()).with_level(rerun::TextLogLevel::WARN));
        self.check(r);
    }

    fn figure_done(&mut self, figure: &Figure) {
        self.flush_steps();
        let id = slug(&figure.id);
        let r =
            self.rec.log_static(format!("{id}/notes"), &rerun::TextDocument::from_markdown(figure.markdown.clone()));
        self.check(r);
        let mut views: Vec<Node> = Vec::new();
        for p in &figure.panels {
            let x_range = if p.x_is_frequency || p.x.range[1] > p.x.range[0] {
                Some(((p.x.range[0] * 1e9) as i64, (p.x.range[1] * 1e9) as i64))
            } else {
                None
            };
            let y = if p.y.log {
                [logged_value(p, p.y.range[0].max(1e-300)), logged_value(p, p.y.range[1].max(1e-300))]
            } else {
                p.y.range
            };
            views.push(Node::View(ViewSpec {
                class: "TimeSeries",
                name: if timeline_of(p) == FREQUENCY_TIMELINE {
                    view_name(p)
                } else {
                    format!(
                        "{} vs {} (1 s on the time axis stands for 1 {})",
                        view_name(p),
                        p.x.title(),
                        if p.x.unit.is_empty() { "unit" } else { p.x.unit.as_str() }
                    )
                },
                origin: format!("/{}", panel_path(&figure.id, &p.id)),
                contents: vec!["$origin/**".into()],
                x_range_ns: x_range,
                y_range: if y[1] > y[0] { Some(y) } else { None },
                // Top right: where falling magnitudes and phases leave room.
                legend_bottom_left: false,
                bounds_2d: None,
            }));
        }
        views.extend(rig_views(figure));
        for (k, pic) in figure.level_sets.iter().enumerate() {
            match self.log_level_set(&figure.id, k, pic) {
                Ok(base) => views.push(Node::View(ViewSpec {
                    class: "2D",
                    name: pic.title.clone(),
                    origin: format!("/{base}"),
                    contents: vec!["$origin/**".into()],
                    x_range_ns: None,
                    y_range: None,
                    legend_bottom_left: false,
                    bounds_2d: Some([-170.0, 1080.0, -700.0, 90.0]),
                })),
                Err(e) => self.errors.push(e.to_string()),
            }
        }
        views.push(notes_view(&figure.id, &figure.title));
        let n_panels = figure.panels.len();
        let extras = views.split_off(n_panels);
        let node = figure_layout(&figure.title, views, extras);
        // The final layout (with axis ranges) replaces the planned one.
        match self.figures.iter_mut().find(|(fid, _)| *fid == figure.id) {
            Some(entry) => entry.1 = node,
            None => self.figures.push((figure.id.clone(), node)),
        }
        self.flush_stream();
    }
}

/// The views of each stepped-sine panel's rig record: X and the frequency per step, one second
/// per step on the rig's timeline and on the frequency timeline.
fn rig_views(figure: &Figure) -> Vec<Node> {
    let mut views = Vec::new();
    for p in figure.panels.iter().filter(|p| p.series.iter().any(|s| s.role == SeriesRole::Stepped)) {
        // Every step of the records, up then down, on the frequency timeline's seconds.
        let steps: usize = p
            .series
            .iter()
            .filter(|s| s.role == SeriesRole::Stepped)
            .map(|s| s.pieces.iter().map(Vec::len).sum::<usize>())
            .sum();
        for (name, what) in [("x_pp_mm", "mount amplitude X (mm p-p)"), ("freq_hz", "frequency (Hz)")] {
            views.push(Node::View(ViewSpec {
                class: "TimeSeries",
                name: format!(
                    "the rig's {what} per step, up then down (1 s on the time axis stands for 1 step; scrub the {RIG_TIMELINE} timeline): {}",
                    view_name(p)
                ),
                origin: format!("/{}_rig/{name}", panel_path(&figure.id, &p.id)),
                contents: vec!["$origin/**".into()],
                x_range_ns: Some((0, steps.saturating_sub(1) as i64 * 1_000_000_000)),
                y_range: None,
                legend_bottom_left: false,
                bounds_2d: None,
            }));
        }
    }
    views
}

/// A figure's markdown notes as a view.
fn notes_view(figure_id: &str, title: &str) -> Node {
    Node::View(ViewSpec {
        class: "TextDocument",
        name: format!("{title} — numbers"),
        origin: format!("/{}/notes", slug(figure_id)),
        contents: vec!["$origin".into()],
        x_range_ns: None,
        y_range: None,
        legend_bottom_left: false,
        bounds_2d: None,
    })
}

/// A figure's tab: its panels in a grid, the level-set pictures and notes in a row below.
fn figure_layout(title: &str, views: Vec<Node>, extras: Vec<Node>) -> Node {
    let n_panels = views.len();
    let cols = match n_panels {
        0..=3 => n_panels.max(1) as u32,
        4 => 2,
        _ => 3,
    };
    if n_panels == 0 {
        Node::Grid(title.to_string(), extras, 1)
    } else {
        let rows = n_panels.div_ceil(cols as usize) as f32;
        Node::Vertical(
            title.to_string(),
            vec![
                Node::Grid(format!("{title} panels"), views, cols),
                Node::Horizontal(format!("{title} level set and numbers"), extras),
            ],
            vec![rows.max(1.0) * 1.6, 1.0],
        )
    }
}

/// A level-set picture's canvas: x = frequency over 1000 units, y = X over 600 units, drawn
/// upward.
#[derive(Clone, Copy)]
struct LevelSetCanvas {
    f0: f64,
    f1: f64,
    x1: f64,
}

impl LevelSetCanvas {
    fn new(pic: &LevelSetPicture) -> Self {
        let [f0, f1] = pic.freq_range_hz;
        let [_, x1] = pic.x_range_pp_mm;
        let x1 = if x1 > 0.0 { x1 } else { 1.0 };
        LevelSetCanvas { f0, f1, x1 }
    }

    fn to(&self, p: [f64; 2]) -> [f32; 2] {
        [(1000.0 * (p[0] - self.f0) / (self.f1 - self.f0)) as f32, (-600.0 * p[1] / self.x1) as f32]
    }
}
