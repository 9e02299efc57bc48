//! Stepped-sine panels: for each X_max (or force) the response a shaker rig records sweeping
//! up and then down at constant force — the stable branch, a jump at each fold (arrows) — over
//! the continuation branch, drawn faint with its unstable part lighter and dashed.

use super::nonlinear::unstable_pieces;
use super::{freq_axis, level_label, PanelBuilder, PanelContext, PanelOutput};
use crate::analysis::stepped::{stepped_sine, SteppedPoint, SteppedSine, SweepDirection};
use crate::analysis::AnalysisError;
use crate::app::workspace::{Model, Solution};
use crate::app::FigureError;
use crate::figure::{monotone_pieces, Axis, LineStyle, Series, SeriesRole};
use crate::solve::hbm::HbmProblem;
use crate::solve::stability::branch_stability;
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::sync::Arc;

pub fn build(cx: &mut PanelContext) -> Result<PanelOutput, FigureError> {
    let model = cx.model()?;
    let (levels, is_force) = super::panel_levels(cx.spec);
    cx.workspace.prefetch(&model, &cx.settings, &levels, is_force, false);
    let mut out = PanelOutput::default();
    let _ = writeln!(out.markdown, "System: {}; stepped-sine sweeps at constant force.\n", model.system.name);
    out.markdown.push_str(
        "| level | F (N, 0-p) | sweep | jump at (Hz) | from X (mm p-p) | to X (mm p-p) |\n|---|---|---|---|---|---|\n",
    );
    // A model file's rig records the target mount's X (the one X_max sets): name it as the
    // amplitude panels name a mount's X.
    let label = match model.spec.file {
        Some(_) => format!("X {}", model.system.mounts[model.system.target_mount()].name),
        None => "X (mount)".into(),
    };
    let y = Axis { label, unit: "mm p-p".into(), range: [0.0, 0.0], log: false };
    let mut builder = PanelBuilder::new(cx, freq_axis(cx.scenario), y, true);
    let mut rows = Vec::new();
    for (i, &level) in levels.iter().enumerate() {
        if cx.observer.cancelled() {
            break;
        }
        let lab = level_label(cx.spec, level, &model.system);
        let context = format!("{} {}", cx.title, lab);
        let solved = cx.workspace.solve(&model, &cx.settings, level, is_force, &context, cx.observer);
        let sol = match solved.as_ref() {
            Ok(s) => s,
            Err(AnalysisError::Unreachable { target_pp_mm, why }) => {
                let w = format!("{}: no force gives X_max = {target_pp_mm} mm p-p ({why}); left out", cx.title);
                cx.warn(&mut out, w);
                rows.push(json!({ "label": lab, "reachable": false, "why": why }));
                continue;
            }
            Err(e) => return Err(cx.analysis_error(e.clone())),
        };
        let stepped = one_level(cx, &mut builder, &model, sol, (i, &lab));
        for n in &stepped.notes {
            cx.warn(&mut out, format!("{context}: {n}"));
        }
        let agreement = cx.check(&mut out, context, sol);
        for j in &stepped.jumps {
            let _ = writeln!(
                out.markdown,
                "| {lab} | {:.3} | {} | {:.3} | {:.4} | {:.4} |",
                sol.force,
                direction(j.sweep),
                j.freq_hz,
                j.from_x_pp_mm,
                j.to_x_pp_mm
            );
        }
        if stepped.jumps.is_empty() && stepped.modulated_hz.is_empty() {
            let _ = writeln!(out.markdown, "| {lab} | {:.3} | up and down | no jump | | |", sol.force);
        }
        for &(lo, hi) in &stepped.modulated_hz {
            let _ = writeln!(
                out.markdown,
                "| {lab} | {:.3} | up and down | no jump: modulated, not steady, from {lo:.3} to {hi:.3} Hz | | |",
                sol.force
            );
        }
        rows.push(json!({
            "label": lab,
            "reachable": true,
            "force_n": sol.force,
            "x_max_pp_mm": sol.x_max_pp_m * 1e3,
            "jumps": stepped.jumps,
            "stepped": stepped.stepped,
            "notes": stepped.notes,
            "agreement": agreement,
        }));
    }
    out.markdown.push_str(
        "\nThe rig follows the stable response (slow-flow stability of the one-term HBM, a describing-function criterion) and jumps at each fold to the other stable response at that frequency; the faint curve is the continuation branch, its unstable part lighter and dashed.\n",
    );
    out.summary.insert("levels".into(), Value::Array(rows));
    out.panel = Some(builder.finish());
    Ok(out)
}

fn direction(d: SweepDirection) -> &'static str {
    match d {
        SweepDirection::Up => "up",
        SweepDirection::Down => "down",
    }
}

/// The faint branch, its unstable part, both stepped records and their jumps for one level.
fn one_level(
    cx: &mut PanelContext,
    builder: &mut PanelBuilder,
    model: &Arc<Model>,
    sol: &Solution,
    (i, lab): (usize, &str),
) -> SteppedSine {
    let problem = HbmProblem::new(&model.system, sol.force);
    let stability = branch_stability(&problem, &sol.sweep);
    let stepped = stepped_sine(&problem, &sol.sweep, &stability, &cx.settings);
    let pts: Vec<[f64; 2]> = sol.sweep.points.iter().map(|p| [p.freq_hz(), p.x_pp_m * 1e3]).collect();
    let line =
        |name: String, label: String, role, style, colour, pieces| Series { name, label, role, style, colour, pieces };
    // Up and down in the level's pair of colours; the branch in grey (black, made faint).
    const GREY: usize = 6;
    let base = 2 * i;
    let branch = line(
        format!("branch_{i}"),
        format!("continuation branch, {lab}"),
        SeriesRole::Branch,
        LineStyle::Solid,
        GREY,
        monotone_pieces(&pts),
    );
    builder.push(branch, cx);
    let unstable = unstable_pieces(&pts, &stability);
    if !unstable.is_empty() {
        let s = line(
            format!("branch_{i}_unstable"),
            format!("{lab}, unstable"),
            SeriesRole::Unstable,
            LineStyle::FineDashed,
            GREY,
            unstable,
        );
        builder.push(s, cx);
    }
    let curve = |c: &[SteppedPoint]| c.iter().map(|p| [p.freq_hz, p.x_pp_mm]).collect::<Vec<_>>();
    for (k, (dir, rec)) in [(SweepDirection::Up, &stepped.stepped.up), (SweepDirection::Down, &stepped.stepped.down)]
        .into_iter()
        .enumerate()
    {
        let d = direction(dir);
        let style = if k == 0 { LineStyle::Solid } else { LineStyle::Dashed };
        let s = line(
            format!("stepped_{i}_{d}"),
            format!("{d} sweep, {lab}"),
            SeriesRole::Stepped,
            style,
            base + k,
            monotone_pieces(&curve(rec)),
        );
        builder.push(s, cx);
        let arrows: Vec<Vec<[f64; 2]>> = stepped
            .jumps
            .iter()
            .filter(|j| j.sweep == dir)
            .map(|j| vec![[j.freq_hz, j.from_x_pp_mm], [j.freq_hz, j.to_x_pp_mm]])
            .collect();
        if !arrows.is_empty() {
            let s = line(
                format!("jumps_{i}_{d}"),
                format!("jump, {d} sweep, {lab}"),
                SeriesRole::Jump,
                LineStyle::Solid,
                base + k,
                arrows,
            );
            builder.push(s, cx);
        }
    }
    stepped
}
