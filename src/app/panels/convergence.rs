//! Section 3.7: convergence against the polynomial order (the largest force whose sweep
//! converges, order by order), and the same case swept down instead of up and in mN and mm.

use super::{PanelBuilder, PanelContext, PanelOutput};
use crate::analysis::{
    check_against_level_set, frozen_mount_check, largest_converging_force, level_grid_for, sweep_x_max, Agreement,
};
use crate::app::scenario::ModelSpec;
use crate::app::workspace::Model;
use crate::app::FigureError;
use crate::figure::{Axis, LineStyle, Series, SeriesRole};
use crate::model::system::System;
use crate::solve::continuation::{sweep, ContinuationSettings, NoObserver, Sweep};
use crate::solve::hbm::HbmProblem;
use serde_json::{json, Value};
use std::fmt::Write as _;

pub fn build(cx: &mut PanelContext) -> Result<PanelOutput, FigureError> {
    let orders = if cx.spec.orders.is_empty() { vec![1, 2, 3, 4] } else { cx.spec.orders.clone() };
    let cap = cx.spec.force_cap_n.unwrap_or(5000.0);
    let of_file = cx.model_spec.file.is_some();
    let x = Axis {
        label: if of_file { "Polynomial order n of every table mount's fits" } else { "Polynomial order n of k_u(X)" }
            .into(),
        unit: String::new(),
        range: [0.5, orders.len() as f64 + 0.5],
        log: false,
    };
    let y = Axis { label: "Largest force that converges".into(), unit: "N".into(), range: [0.0, 0.0], log: false };
    let mut b = PanelBuilder::new(cx, x, y, false);
    let mut out = PanelOutput::default();
    let _ = write!(
        out.markdown,
        "Sweep {} → {} Hz; largest force tried {cap} N.\n\n",
        cx.settings.freq_from_hz, cx.settings.freq_to_hz
    );
    let models = orders
        .iter()
        .map(|&n| cx.workspace.model(cx.scenario, &ModelSpec { order: Some(n), ..cx.model_spec.clone() }, &cx.field))
        .collect::<Result<Vec<_>, _>>()?;
    if of_file {
        file_notes(cx, &mut out, &models[0]);
    }
    out.markdown.push_str(
        "| order n | largest force that converges (N) | X_max there (mm p-p) | beyond it |\n|---|---|---|---|\n",
    );
    let computed: Vec<_> = {
        use rayon::prelude::*;
        let settings = &cx.settings;
        models
            .par_iter()
            .zip(orders.par_iter())
            .map(|(m, &n)| largest_converging_force(&m.system, n, settings, cap))
            .collect()
    };
    let mut rows = Vec::new();
    let mut pts = Vec::new();
    for (row, &n) in computed.into_iter().zip(&orders) {
        cx.observer.note(&cx.scenario.id, &format!("order {n}: largest converging force {:.2} N", row.largest_force_n));
        let beyond = row.failure.clone().unwrap_or_else(|| format!("no failure up to {cap} N"));
        if row.largest_force_n > 0.0 {
            let _ = writeln!(out.markdown, "| {n} | {:.3} | {:.4} | {beyond} |", row.largest_force_n, row.x_max_pp_mm);
            pts.push([n as f64, row.largest_force_n]);
        } else {
            // Not even the smallest force tried converges: there is no limit to draw.
            let _ = writeln!(out.markdown, "| {n} | none | | {beyond} |");
            let why = format!(
                "{}: order {n}: no force converges (not even {:.0} N), left out of the plot: {beyond}",
                cx.title, row.smallest_force_tried_n
            );
            cx.warn(&mut out, why);
        }
        rows.push(serde_json::to_value(&row).unwrap());
    }
    direction_and_units(cx, &mut out)?;
    out.summary.insert("convergence".into(), Value::Array(rows));
    // Orders that never failed are drawn apart: their value is the cap, not a limit.
    let (capped, limited): (Vec<[f64; 2]>, Vec<[f64; 2]>) = pts.into_iter().partition(|p| p[1] >= cap);
    for (name, label, colour, points) in [
        ("largest_force", "largest force whose sweep converges".to_string(), 1, limited),
        ("no_failure", format!("no failure up to {cap} N (the largest force tried)"), 2, capped),
    ] {
        if !points.is_empty() {
            let s = Series {
                name: name.into(),
                label,
                role: SeriesRole::Data,
                style: LineStyle::Solid,
                colour,
                pieces: vec![points],
            };
            b.push(s, cx);
        }
    }
    out.panel = Some(b.finish());
    Ok(out)
}

/// Section 3.7's direction and units check: F = 100 N, n = 3, swept up, down, and in mN and mm.
/// A sweep that fails is a warning, and the check is left out.
fn direction_and_units(cx: &mut PanelContext, out: &mut PanelOutput) -> Result<(), FigureError> {
    // The paper's n = 3; a model file's own orders (or the scenario's, if it sets one).
    let (order, n_text) = match (&cx.model_spec.file, cx.model_spec.order) {
        (None, _) => (Some(3), "n = 3".to_string()),
        (Some(_), Some(o)) => (Some(o), format!("n = {o}")),
        (Some(_), None) => (None, "the file's orders".to_string()),
    };
    let m = cx.workspace.model(cx.scenario, &ModelSpec { order, ..cx.model_spec.clone() }, &cx.field)?;
    let settings = cx.settings.clone();
    let force = 100.0;
    let up = sweep(&HbmProblem::new(&m.system, force), &settings, &mut NoObserver);
    let down_settings = ContinuationSettings {
        freq_from_hz: settings.freq_to_hz,
        freq_to_hz: settings.freq_from_hz,
        ..settings.clone()
    };
    let down = sweep(&HbmProblem::new(&m.system, force), &down_settings, &mut NoObserver);
    let scaled = m.system.rescaled(1e3, 1e3);
    let units = sweep(&HbmProblem::new(&scaled, force * 1e3), &settings, &mut NoObserver);
    let (u, d, s) = match (up, down, units) {
        (Ok(u), Ok(d), Ok(s)) => (u, d, s),
        (up, down, units) => {
            let failed: Vec<String> = [("up", up.err()), ("down", down.err()), ("in mN and mm", units.err())]
                .into_iter()
                .filter_map(|(what, e)| e.map(|e| format!("the sweep {what}: {e}")))
                .collect();
            cx.warn(out, format!("{}: the direction and units check is left out ({})", cx.title, failed.join("; ")));
            return Ok(());
        }
    };
    // The swept-up curve against the level set; the other two are the same curve, compared
    // with it below (the level-set grid is laid out in SI, so the mN/mm system is not gridded).
    let a = level_set_agreement(&m.system, force, &u, &settings);
    let v = cx.check_agreement(out, format!("{} F = {force} N, {n_text}, swept up", cx.title), &a);
    out.summary.insert("agreement_up".into(), v);
    let xm =
        |sys: &System, sw: &Sweep, st: &ContinuationSettings, f: f64| sweep_x_max(&HbmProblem::new(sys, f), sw, st);
    let a = xm(&m.system, &u, &settings, force);
    let bd = xm(&m.system, &d, &down_settings, force);
    let c = xm(&scaled, &s, &settings, force * 1e3);
    let _ = writeln!(
        out.markdown,
        "\nF = {force} N, {n_text}: X_max = {:.10} mm p-p at {:.6} Hz sweeping up; {:.10} mm at {:.6} Hz sweeping down (relative difference {:.1e}); {:.10} mm at {:.6} Hz in mN and mm (relative difference {:.1e}).",
        a.1 * 1e3, a.0, bd.1 * 1e3, bd.0, (bd.1 / a.1 - 1.0).abs(), c.1, c.0, (c.1 * 1e-3 / a.1 - 1.0).abs()
    );
    // `up`, `down`: [freq_hz, X_max in m p-p]; `scaled_mm`: [freq_hz, X_max in mm p-p] (the
    // system in mN and mm); the same under keys with their units beside.
    out.summary.insert(
        "direction_and_units".into(),
        json!({"force_n": force, "up": a, "down": bd, "scaled_mm": c,
            "up_freq_hz": a.0, "up_x_max_pp_mm": a.1 * 1e3, "down_freq_hz": bd.0, "down_x_max_pp_mm": bd.1 * 1e3,
            "scaled_freq_hz": c.0, "scaled_x_max_pp_mm": c.1}),
    );
    Ok(())
}

/// What the rows mean for a model file: every table mount takes the row's order, the forces
/// are the first force's amplitude, `X_max` the target mount's; its Kelvin–Voigt mounts have
/// no order (a warning: they are the same in every row).
fn file_notes(cx: &mut PanelContext, out: &mut PanelOutput, model: &Model) {
    let target = &model.system.mounts[model.system.target_mount()].name;
    let tables: Vec<&str> = model.mounts.iter().filter(|m| m.model.is_some()).map(|m| m.name.as_str()).collect();
    let _ = writeln!(
        out.markdown,
        "Model file: each row sets the order of every table mount ({}); F is the first force's amplitude (every force scaled with it), X_max mount `{target}`'s.\n",
        tables.join(", ")
    );
    let kv: Vec<&str> = model.mounts.iter().filter(|m| m.model.is_none()).map(|m| m.name.as_str()).collect();
    if !kv.is_empty() {
        let w = format!(
            "{}: the Kelvin–Voigt mount(s) {} have no polynomial fit to vary; they are the same in every order",
            cx.title,
            kv.join(", ")
        );
        cx.warn(out, w);
    }
}

/// A sweep against the level set of its own system and band (a fresh grid: the scaled system
/// of the units check is not a model of the run); with several mounts, against every mount
/// frozen at its X_i (there is no level set).
fn level_set_agreement(system: &System, force: f64, sweep: &Sweep, settings: &ContinuationSettings) -> Agreement {
    if system.is_multi_mount() {
        let problem = HbmProblem::new(system, force);
        let x_max = sweep_x_max(&problem, sweep, settings).1;
        return Agreement::frozen_only(&frozen_mount_check(&problem, sweep), x_max * 1e3);
    }
    let problem = HbmProblem::new(system, force);
    let x_max = sweep_x_max(&problem, sweep, settings).1;
    check_against_level_set(&problem, sweep, &level_grid_for(system, settings), settings, x_max)
        .0
        .unwrap_or_else(Agreement::no_level_branch)
}
