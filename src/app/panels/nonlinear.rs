//! Figs. 5(c,d), 8, 9, 10, 12(b), 14, 15: nonlinear responses for each `X_max` (or force) by
//! continuation, branches split at turning points, isolated branches from the level set, local
//! maxima, and the `(w, X)` level-set picture of every branch of `G(w, X) = F`.

use super::{
    finite_range, force_letter, freq_axis, level_label, response_label, response_value, sweep_curve, y_axis,
    PanelBuilder, PanelContext, PanelOutput,
};
use crate::analysis::response_quantity::{is_rotation, Quantity as MotionQuantity};
use crate::analysis::uncertainty::{bootstrap, bootstrap_tables, Bootstrap, UncertaintyReport};
use crate::analysis::{linear_modes_hz, mode_labels, AnalysisError, IsolatedBranch};
use crate::app::model_file::SampledMounts;
use crate::app::scenario::Quantity;
use crate::app::workspace::{IsolatedSearch, Model, Solution};
use crate::app::FigureError;
use crate::figure::{monotone_pieces, LevelSetLevel, LevelSetPicture, LineStyle, Series, SeriesRole};
use crate::model::table::MountTable;
use crate::solve::continuation::{local_maxima, local_maxima_weighted, Maximum};
use crate::solve::hbm::HbmProblem;
use crate::solve::stability::{branch_stability, BranchStability};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::sync::Arc;

/// What the levels of one panel share while they are drawn.
struct Levels {
    model: Arc<Model>,
    /// What the curves are computed as (`Amplitude` for velocity and acceleration panels,
    /// whose points `motion` then turns into the quantity).
    quantity: Quantity,
    motion: Option<Motion>,
    selector: Vec<f64>,
    modes: Vec<f64>,
    builder: PanelBuilder,
    rows: Vec<Value>,
    picture: LevelSetPicture,
    out: PanelOutput,
    /// The uncertainty bands' numbers, after the panel's table.
    band_notes: String,
    /// Whether the warning that isolated branches were not searched was given.
    not_searched_said: bool,
}

pub fn build(cx: &mut PanelContext) -> Result<PanelOutput, FigureError> {
    let model = cx.model()?;
    let quantity = cx.spec.quantity.unwrap_or(Quantity::Magnitude);
    let system = &model.system;
    let response = cx.spec.response.clone().unwrap_or_else(|| "xe".into());
    let selector = system.response(&response).expect("validated response").selector.clone();
    let label = format!("{}/{}", response_label(&response), force_letter(system));
    let motion = quantity.motion(cx.spec.accel_unit).map(|q| Motion { q, rotation: is_rotation(system, &selector) });
    let y = response_axis(quantity, motion.as_ref(), (&response, label), system, &selector);
    let quantity = if motion.is_some() { Quantity::Amplitude } else { quantity };
    let (levels, is_force) = super::panel_levels(cx.spec);
    let modes = linear_modes_hz(system, system.data_range_pp_m.map_or(1e-3, |r| r.0));
    let with_isolated = super::searches_isolated(cx.spec, cx.scenario, system);
    cx.workspace.prefetch(&model, &cx.settings, &levels, is_force, with_isolated);
    let mut out = PanelOutput::default();
    let _ = writeln!(out.markdown, "System: {}; response {}.\n", system.name, response_label(&response));
    if system.mounts.len() > 2 {
        let _ = writeln!(
            out.markdown,
            "{}; X_max is mount `{}`'s.\n",
            crate::analysis::report::NO_ISOLATED_SEARCH,
            system.mounts[system.target_mount()].name
        );
    } else if system.is_multi_mount() {
        let _ = writeln!(
            out.markdown,
            "X_max is mount `{}`'s. Isolated branches are searched on the two-mount level set: at each (frequency, X) of that mount the other mount's X is the one consistent with it (unique at every node, or the search is off and the notes say why), and each loop is traced by continuation; every point is checked with both mounts frozen at their X.\n",
            system.mounts[system.target_mount()].name
        );
    }
    let peak_unit =
        motion.as_ref().map_or("mm p-p".to_string(), |m| format!("{} {}", m.q.word(), m.q.unit(m.rotation)));
    let _ = writeln!(out.markdown, "| level | F (N, 0-p) | X_max (mm p-p) at (Hz) | local maxima of the response: Hz ({peak_unit}, mode) | sweep | isolated branches |\n|---|---|---|---|---|---|");
    let band = &cx.scenario.band;
    let picture = LevelSetPicture {
        title: format!("{} (w, X) level set: every branch of G(w, X) = F", cx.title),
        levels: Vec::new(),
        freq_range_hz: [band.from_hz, band.to_hz],
        x_range_pp_mm: [0.0, 0.0],
    };
    let builder = PanelBuilder::new(cx, freq_axis(cx.scenario), y, true);
    let mut st = Levels {
        model,
        quantity,
        motion,
        selector,
        modes,
        builder,
        rows: Vec::new(),
        picture,
        out,
        band_notes: String::new(),
        not_searched_said: false,
    };
    for (i, &level) in levels.iter().enumerate() {
        if cx.observer.cancelled() {
            break;
        }
        one_level(cx, &mut st, i, level, is_force)?;
    }
    st.out.markdown.push_str(&st.band_notes);
    st.out.summary.insert("levels".into(), Value::Array(st.rows));
    st.out.summary.insert("linear_modes_hz".into(), json!(st.modes));
    // Several mounts: no level set, so no picture of it.
    if cx.scenario.level_set && !st.picture.levels.is_empty() && !st.model.system.is_multi_mount() {
        let xs = st.picture.levels.iter().flat_map(|l| l.branches.iter().flat_map(|b| b.1.iter().map(|p| p[1])));
        st.picture.x_range_pp_mm = finite_range(xs.chain([0.0]), false);
        st.out.level_set = Some(st.picture);
    }
    st.out.panel = Some(st.builder.finish());
    Ok(st.out)
}

/// The y axis: `|Xe/F| (m/N)`, `X front (mm p-p)`, `engine acceleration (g 0-p)` ...
fn response_axis(
    quantity: Quantity,
    motion: Option<&Motion>,
    (response, label): (&str, String),
    system: &crate::model::system::System,
    selector: &[f64],
) -> crate::figure::Axis {
    let y = if let Some(m) = motion {
        let mut axis = y_axis(quantity, format!("{} {}", super::amplitude_label(response, system), m.q.word()));
        axis.unit = m.q.unit(m.rotation).into();
        axis
    } else if quantity == Quantity::Amplitude {
        y_axis(quantity, super::amplitude_label(response, system))
    } else {
        y_axis(quantity, label)
    };
    super::angle_units(y, system, selector)
}

/// The curve, isolated branches, maxima, table row and level-set entry of one level.
fn one_level(cx: &mut PanelContext, st: &mut Levels, i: usize, level: f64, is_force: bool) -> Result<(), FigureError> {
    let model = st.model.clone();
    let system = &model.system;
    let lab = level_label(cx.spec, level, system);
    let context = format!("{} {}", cx.title, lab);
    let solved = cx.workspace.solve(&st.model, &cx.settings, level, is_force, &context, cx.observer);
    let sol = match solved.as_ref() {
        Ok(s) => s,
        Err(AnalysisError::Unreachable { target_pp_mm, why }) => {
            let w =
                format!("{}: no force gives X_max = {target_pp_mm} mm p-p ({why}); the curve is left out", cx.title);
            cx.warn(&mut st.out, w);
            let _ = writeln!(st.out.markdown, "| {lab} | — | unreachable: {why} | | | |");
            st.rows.push(json!({ "label": lab, "reachable": false, "why": why }));
            return Ok(());
        }
        Err(e) => return Err(cx.analysis_error(e.clone())),
    };
    let isolated = if cx.spec.isolated || cx.scenario.level_set {
        cx.workspace.isolated(&st.model, &cx.settings, sol)
    } else {
        Arc::new(IsolatedSearch::default())
    };
    for n in &isolated.notes {
        let w = format!("{context}: level-set loop at {:.3} Hz, X = {:.4} mm p-p: {}", n.freq_hz, n.x_pp_mm, n.text);
        cx.warn(&mut st.out, w);
    }
    if let Some(why) = &isolated.not_searched {
        if !st.not_searched_said {
            cx.warn(&mut st.out, format!("{}: isolated branches were not searched: {why}", cx.title));
            st.not_searched_said = true;
        }
    }
    let not_searched = isolated.not_searched.is_some() || system.mounts.len() > 2;
    let isolated = &isolated.branches;
    let pts = sweep_curve(system, sol, &st.selector, st.quantity);
    let pts = match &st.motion {
        Some(m) => m.curve(&pts),
        None => pts,
    };
    let s = Series::new(format!("level_{level}"), lab.clone(), SeriesRole::Nonlinear, i, monotone_pieces(&pts));
    st.builder.push(s, cx);
    let problem = HbmProblem::new(system, sol.force);
    let stability = branch_stability(&problem, &sol.sweep);
    let unstable = unstable_pieces(&pts, &stability);
    if !unstable.is_empty() {
        let s = Series {
            name: format!("level_{level}_unstable"),
            label: format!("{lab}, unstable"),
            role: SeriesRole::Unstable,
            style: LineStyle::FineDashed,
            colour: i,
            pieces: unstable,
        };
        st.builder.push(s, cx);
    }
    if !sol.sweep.stop.is_completed() {
        let w = format!("{} {lab}: {}", cx.title, sol.sweep.stop.describe());
        cx.warn(&mut st.out, w);
    }
    if cx.spec.isolated {
        push_isolated(cx, st, i, level, &lab, sol, isolated);
    }
    let maxima = match &st.motion {
        Some(m) => local_maxima_weighted(&problem, &sol.sweep, &st.selector, &cx.settings, m.q.power()),
        None => local_maxima(&problem, &sol.sweep, &st.selector, &cx.settings),
    };
    if cx.spec.maxima && st.quantity != Quantity::Phase {
        push_maxima(cx, st, i, level, &lab, sol, &maxima);
    }
    if let Some(samples) = cx.spec.uncertainty {
        push_band(cx, st, (i, &lab), sol, samples)?;
    }
    let agreement = cx.check(&mut st.out, context, sol);
    record_level(st, i, &lab, (sol, not_searched), &maxima, isolated);
    if let Some(Value::Object(row)) = st.rows.last_mut() {
        row.insert("agreement".into(), agreement);
        row.insert("x_max_refined".into(), json!(sol.x_max_refined));
    }
    Ok(())
}

/// Isolated branches at the level's force. Branches whose maximum lies beyond the data's
/// amplitudes come from extrapolating the fit (typically up to where `k_u(X)` vanishes): they
/// are reported in the notes, not drawn.
fn push_isolated(
    cx: &mut PanelContext,
    st: &mut Levels,
    i: usize,
    level: f64,
    lab: &str,
    sol: &Solution,
    isolated: &[IsolatedBranch],
) {
    let model = st.model.clone();
    let system = &model.system;
    for (k, iso) in isolated.iter().enumerate().filter(|(_, b)| !b.beyond_data_range) {
        // Each point with every mount at its own amplitude there (two mounts: their level set's).
        let ipts: Vec<[f64; 2]> = (0..iso.points.len())
            .filter_map(|j| {
                let z = iso.receptance_at(system, j, &st.selector)?;
                Some([iso.points[j].freq_hz, response_value(st.quantity, z, sol.force)])
            })
            .collect();
        let ipts = match &st.motion {
            Some(m) => m.curve(&ipts),
            None => ipts,
        };
        let flags = if iso.exceeds_x_max { " (exceeds X_max)" } else { "" };
        let s = Series {
            name: format!("level_{level}_isolated_{k}"),
            label: format!("{lab}, isolated branch{flags}"),
            role: SeriesRole::Isolated,
            style: LineStyle::nth(i),
            colour: i,
            pieces: monotone_pieces(&ipts),
        };
        st.builder.push(s, cx);
    }
}

fn push_maxima(
    cx: &mut PanelContext,
    st: &mut Levels,
    i: usize,
    level: f64,
    lab: &str,
    sol: &Solution,
    maxima: &[Maximum],
) {
    let amplitude = st.quantity == Quantity::Amplitude;
    let mpts = maxima
        .iter()
        .map(|m| match &st.motion {
            Some(q) => [m.freq_hz, q.value(m)],
            None => [m.freq_hz, if amplitude { m.amplitude_pp_m * 1e3 } else { 0.5 * m.amplitude_pp_m / sol.force }],
        })
        .collect();
    let name = format!("level_{level}_maxima");
    let s = Series::new(name, format!("○, local maxima at {lab}"), SeriesRole::Maxima, i, vec![mpts]);
    st.builder.push(s, cx);
}

/// A velocity or acceleration panel's quantity, and whether its response is a rotation.
struct Motion {
    q: MotionQuantity,
    rotation: bool,
}

impl Motion {
    /// Points `[freq_hz, amplitude (mm or mrad p-p)]` as `[freq_hz, quantity]`.
    fn curve(&self, pts: &[[f64; 2]]) -> Vec<[f64; 2]> {
        pts.iter().map(|p| [p[0], self.q.value(p[1] * 1e-3, std::f64::consts::TAU * p[0], self.rotation)]).collect()
    }

    /// The quantity at a maximum.
    fn value(&self, m: &Maximum) -> f64 {
        self.q.value(m.amplitude_pp_m, std::f64::consts::TAU * m.freq_hz, self.rotation)
    }
}

/// A maximum's JSON row: `x_pp_mm` the displacement (a rotation's in mrad under this name,
/// deprecated there: `x_pp_mrad`), and a velocity or acceleration panel's value under its key.
fn maximum_row(st: &Levels, m: &Maximum, mode: Option<usize>) -> Value {
    let mut row =
        json!({"freq_hz": m.freq_hz, "x_pp_mm": m.amplitude_pp_m * 1e3, "mount_x_pp_mm": m.x_pp_m * 1e3, "mode": mode});
    if is_rotation(&st.model.system, &st.selector) {
        row["x_pp_mrad"] = json!(m.amplitude_pp_m * 1e3);
    }
    if let Some(q) = &st.motion {
        row[q.q.key(q.rotation)] = json!(q.value(m));
    }
    row
}

/// The level's markdown row, JSON row and level-set entry.
fn record_level(
    st: &mut Levels,
    i: usize,
    lab: &str,
    (sol, not_searched): (&Solution, bool),
    maxima: &[Maximum],
    isolated: &[IsolatedBranch],
) {
    let modes = mode_labels(&st.model.system, maxima, &st.selector);
    let peaks: Vec<String> = maxima
        .iter()
        .zip(&modes)
        .map(|(m, mode)| {
            let mode = mode.map_or("-".into(), |v| v.to_string());
            let value = st.motion.as_ref().map_or(m.amplitude_pp_m * 1e3, |q| q.value(m));
            format!("{:.3} ({value:.4}, {mode})", m.freq_hz)
        })
        .collect();
    let iso_text: Vec<String> = isolated
        .iter()
        .map(|b| {
            format!(
                "max {:.4} mm at {:.2} Hz{}{}",
                b.max_x_pp_mm,
                b.max_freq_hz,
                if b.exceeds_x_max { ", exceeds X_max" } else { "" },
                if b.beyond_data_range { ", beyond the data" } else { "" }
            )
        })
        .collect();
    let _ = writeln!(
        st.out.markdown,
        "| {lab} | {:.3} | {:.4} at {:.3} | {} | {} points, {} | {} |",
        sol.force,
        sol.x_max_pp_m * 1e3,
        sol.x_max_freq_hz,
        peaks.join("; "),
        sol.sweep.points.len(),
        sol.sweep.stop.describe(),
        if not_searched {
            "not searched (several mounts)".into()
        } else if iso_text.is_empty() {
            "none".into()
        } else {
            iso_text.join("; ")
        }
    );
    st.rows.push(json!({
        "label": lab,
        "reachable": true,
        "force_n": sol.force,
        "x_max_pp_mm": sol.x_max_pp_m * 1e3,
        "x_max_freq_hz": sol.x_max_freq_hz,
        "maxima": maxima.iter().zip(&modes).map(|(m, mode)| maximum_row(st, m, *mode)).collect::<Vec<_>>(),
        "turning_points": sol.sweep.turning_points.iter().map(|t| json!({"freq_hz": t.freq_hz, "x_pp_mm": t.x_pp_mm})).collect::<Vec<_>>(),
        "points": sol.sweep.points.len(),
        "stop": sol.sweep.stop.describe(),
        "isolated": isolated.iter().map(|b| json!({"max_x_pp_mm": b.max_x_pp_mm, "max_freq_hz": b.max_freq_hz, "exceeds_x_max": b.exceeds_x_max, "beyond_data_range": b.beyond_data_range, "kind": b.kind, "method": b.method, "refined": b.max_refined, "trace": b.continuation_stop, "turning_points": b.turning_points.iter().map(|t| json!({"freq_hz": t.freq_hz, "x_pp_mm": t.x_pp_mm, "refined": t.refined})).collect::<Vec<_>>()})).collect::<Vec<_>>(),
    }));
    // The second solver's own picture: the level set's vertices, not the continuation's points.
    let vertices =
        |pts: &[crate::solve::levelset::LevelPoint]| pts.iter().map(|p| [p.freq_hz, p.x_pp_m * 1e3]).collect();
    let mut branches: Vec<(bool, Vec<[f64; 2]>)> = vec![(false, vertices(&sol.level_set_connected))];
    for iso in isolated {
        branches.push((true, vertices(&iso.vertices)));
    }
    st.picture.levels.push(LevelSetLevel {
        label: format!("{lab}, F = {:.2} N", sol.force),
        force_n: sol.force,
        colour: i,
        branches,
    });
}

/// The runs of slow-flow unstable points of a curve, each widened to the midpoints towards its
/// stable neighbours (where the fold lies, to the step), split so that each runs one way in `x`.
pub(super) fn unstable_pieces(pts: &[[f64; 2]], stability: &BranchStability) -> Vec<Vec<[f64; 2]>> {
    let mid = |a: [f64; 2], b: [f64; 2]| [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
    let mut out = Vec::new();
    let mut run: Vec<[f64; 2]> = Vec::new();
    for (i, &p) in pts.iter().enumerate() {
        if !stability.stable(i) {
            if run.is_empty() && i > 0 {
                run.push(mid(pts[i - 1], p));
            }
            run.push(p);
        } else if !run.is_empty() {
            run.push(mid(pts[i - 1], p));
            out.extend(monotone_pieces(&std::mem::take(&mut run)));
        }
    }
    if !run.is_empty() {
        out.extend(monotone_pieces(&run));
    }
    out
}

/// The bootstrap of a panel's model at `force`: systems A and B draw their one table; a model
/// file draws every table mount with `ln_covariance` (the notes say which are kept nominal).
fn band_bootstrap(
    cx: &PanelContext,
    model: &Model,
    force: f64,
    b: &Bootstrap,
) -> Result<(UncertaintyReport, Vec<String>), String> {
    if let Some(path) = &model.spec.file {
        let sampled = SampledMounts::of(path, &model.mounts, model.spec.target_mount.as_deref(), model.spec.order)
            .map_err(|e| e.to_string())?;
        let build = |tables: &[MountTable]| sampled.system(tables);
        let u = bootstrap_tables(&sampled.nominal(), &build, force, &cx.settings, b).map_err(|e| e.to_string())?;
        return Ok((u, sampled.notes.clone()));
    }
    let (target_mount, target_table) = cx.target_table(model).map_err(|e| e.to_string())?;
    let (spec, order) = (model.spec.clone(), target_mount.order);
    let build = |t: &MountTable| -> Result<crate::model::system::System, String> {
        let mount = crate::model::mount::QuasiLinearMount::from_table(t, order, "sample").map_err(|e| e.to_string())?;
        let system = crate::app::workspace::system_of(&spec, &mount);
        let hi = t.x_pp_mm.iter().cloned().fold(0.0, f64::max) * 1e-3;
        match system.violated_constraint(hi) {
            Some((p, _)) => Err(format!("{p} <= 0 within the data's amplitudes")),
            None => Ok(system),
        }
    };
    let u = bootstrap(target_table, &build, force, &cx.settings, b).map_err(|e| e.to_string())?;
    Ok((u, Vec::new()))
}

/// The uncertainty band of a level: `samples` parametric-bootstrap draws of the model's
/// table(s), refitted, swept at the level's force; drawn as a shaded band, with its numbers in
/// the notes.
fn push_band(
    cx: &mut PanelContext,
    st: &mut Levels,
    (i, lab): (usize, &str),
    sol: &Solution,
    samples: usize,
) -> Result<(), FigureError> {
    let model = st.model.clone();
    let field = || format!("panel {} uncertainty", cx.spec.id);
    if st.selector != model.system.amplitude {
        let what = match &model.spec.file {
            Some(_) => format!("the target mount `{}`", model.system.mounts[model.system.target_mount()].name),
            None => "`x` (system A: `xe`)".to_string(),
        };
        return Err(FigureError::Model {
            path: cx.path(),
            field: field(),
            message: format!("the band is of the mount amplitude the sweep follows: give `response` = {what}"),
        });
    }
    let b = Bootstrap { samples, seed: cx.spec.seed.unwrap_or(1), grid_points: 400 };
    let (u, notes) = band_bootstrap(cx, &model, sol.force, &b).map_err(|message| FigureError::Model {
        path: cx.path(),
        field: field(),
        message,
    })?;
    for n in notes {
        cx.warn(&mut st.out, format!("{} {lab}: {n}", cx.title));
    }
    let lower: Vec<[f64; 2]> =
        u.band.freq_hz.iter().zip(&u.band.p05).map(|(&f, &x)| [f, x]).filter(|p| p[1].is_finite()).collect();
    let upper: Vec<[f64; 2]> =
        u.band.freq_hz.iter().zip(&u.band.p95).map(|(&f, &x)| [f, x]).filter(|p| p[1].is_finite()).collect();
    let label = format!("{lab}, 5-95 % band ({} samples)", u.completed);
    let s = Series {
        name: format!("level_{i}_band"),
        label,
        role: SeriesRole::Band,
        style: LineStyle::Solid,
        colour: i,
        pieces: vec![lower, upper],
    };
    st.builder.push(s, cx);
    let _ = writeln!(
        st.band_notes,
        "\nUncertainty at {lab} (F = {:.3} N, {} samples, seed {}): {} complete, {} non-physical refits, {} failed sweeps.\n",
        sol.force, u.samples, u.seed, u.completed, u.non_physical, u.failed
    );
    for p in &u.peaks {
        let _ = writeln!(
            st.band_notes,
            "- mode {}: {:.3} [{:.3} .. {:.3}] Hz, X = {:.4} [{:.4} .. {:.4}] mm p-p (median [5 % .. 95 %])",
            p.mode, p.freq_hz.p50, p.freq_hz.p05, p.freq_hz.p95, p.x_pp_mm.p50, p.x_pp_mm.p05, p.x_pp_mm.p95
        );
    }
    if u.non_physical + u.failed > 0 {
        let w = format!(
            "{} {lab}: {} of {} bootstrap samples left out ({} non-physical refits, {} failed sweeps)",
            cx.title,
            u.non_physical + u.failed,
            u.samples,
            u.non_physical,
            u.failed
        );
        cx.warn(&mut st.out, w);
    }
    st.out.summary.insert(format!("uncertainty_{i}"), serde_json::to_value(&u).expect("plain numbers"));
    Ok(())
}
