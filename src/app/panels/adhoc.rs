//! Fig. 6: the nonlinear response against the two ad hoc linear shortcuts, spectral `K(w)`
//! (every parameter frozen at `X_max`) and lookup-table Kelvin–Voigt (`k`, `c` read from
//! `K(w*, X_max)` at the nonlinear global peak), with the distance of their peaks to the
//! nonlinear ones.
//!
//! A model file with several mounts: `K(w)` freezes *every* mount at its own largest amplitude
//! over the sweep, `X_i,max` (the target mount's is the panel's `X_max`): the analogue of the
//! paper's "frozen at X_max", the worst case each mount sees, which does not depend on the
//! response plotted; the amplitude each mount has at the peak is reported beside it.
//! Kelvin–Voigt replaces each table mount by `k_i + c_i s` from its own `K_i(i w*, X_i,max)` at
//! the nonlinear global peak `w*` of the response, so that both shortcuts agree at `w*` as they
//! do for one mount. Kelvin–Voigt mounts of the file are kept in both, frozen at their
//! `X_i,max`. With one mount all of this is the paper's construction, to the last bit.

use super::{force_letter, freq_axis, response_label, sweep_curve, y_axis, PanelBuilder, PanelContext, PanelOutput};
use crate::analysis::mount_x_maxima;
use crate::app::scenario::Quantity;
use crate::app::workspace::{Model, Solution};
use crate::app::FigureError;
use crate::figure::{monotone_pieces, LineStyle, Series, SeriesRole};
use crate::model::mount::Transfer;
use crate::model::system::System;
use crate::solve::continuation::{local_maxima, TWO_PI};
use crate::solve::hbm::HbmProblem;
use crate::solve::linear::{frozen_frf, linspace, Frozen};
use nalgebra::Complex;
use serde_json::{json, Value};
use std::fmt::Write as _;

/// How the shortcuts of a model file freeze its mounts (its markdown and JSON say so).
const FREEZING: &str = "every mount frozen at its own largest X over the sweep (X_i,max; the target mount's is the panel's X_max); Kelvin–Voigt k_i, c_i of each table mount from its own K_i(i w*, X_i,max) at the nonlinear global peak w*; Kelvin–Voigt mounts of the file kept as k(X), c(X) at their X_i,max";

/// One mount as the shortcuts freeze it.
struct FrozenMount {
    name: String,
    /// Where it is frozen: its largest X over the sweep, m p-p.
    x_pp_m: f64,
    /// Whether that largest X was placed exactly on the arc.
    refined: bool,
    /// Its X at the nonlinear global peak, m p-p (NaN without a peak).
    x_at_peak_pp_m: f64,
    /// `k` (N/m), `c` (N s/m) from `K(i w*, X)`; `None` for a Kelvin–Voigt mount of the file.
    kelvin_voigt: Option<(f64, f64)>,
}

pub fn build(cx: &mut PanelContext) -> Result<PanelOutput, FigureError> {
    let model = cx.model()?;
    let system = &model.system;
    let response = cx.spec.response.as_deref().unwrap_or("xe");
    let sel = system.response(response).expect("validated").selector.clone();
    let label = format!("{}/{}", response_label(response), force_letter(system));
    let axis = super::angle_units(y_axis(Quantity::Magnitude, label), system, &sel);
    let mut b = PanelBuilder::new(cx, freq_axis(cx.scenario), axis, true);
    let x = cx.spec.x_max_pp_mm[0];
    let context = format!("{} X_max = {x} mm p-p", cx.title);
    let solved = cx.workspace.solve(&model, &cx.settings, x, false, &context, cx.observer);
    let sol = solved.as_ref().as_ref().map_err(|e| cx.analysis_error(e.clone()))?;
    let mut out = PanelOutput::default();
    let agreement = cx.check(&mut out, context, sol);
    out.summary.insert("agreement".into(), agreement);
    let pts = sweep_curve(system, sol, &sel, Quantity::Magnitude);
    let file = model.spec.file.is_some();
    let line = |name: &str, label: &str, role, style, colour, pieces| Series {
        name: name.into(),
        label: label.into(),
        role,
        style,
        colour,
        pieces,
    };
    b.push(line("nonlinear", "K(w, X)", SeriesRole::Nonlinear, LineStyle::Solid, 0, monotone_pieces(&pts)), cx);
    // The nonlinear global peak w*, where Kelvin–Voigt reads k and c.
    let problem = HbmProblem::new(system, sol.force);
    let nl_max = local_maxima(&problem, &sol.sweep, &sel, &cx.settings);
    let chosen = cx.spec.adhoc_at_hz;
    let (f_star, at_peak) = w_star(&nl_max, chosen, sol.x_max_freq_hz);
    let mounts = frozen_mounts(cx, &model, sol, (x * 1e-3, f_star), at_peak.as_deref());
    let band = &cx.scenario.band;
    let freqs = linspace(band.from_hz, band.to_hz, band.points);
    let xs: Vec<f64> = mounts.iter().map(|m| m.x_pp_m).collect();
    let magnitudes = |system: &System| -> Vec<[f64; 2]> {
        let frozen = Frozen::at_amplitudes(system, &xs);
        frozen_frf(&frozen, &sel, &freqs).iter().map(|p| [p.freq_hz, p.magnitude_m_per_n]).collect()
    };
    let kw = magnitudes(system);
    let kw_label = if file { "K(w), every mount frozen at its X_max" } else { "K(w)" };
    b.push(line("k_omega", kw_label, SeriesRole::KOmega, LineStyle::Dashed, 1, vec![kw.clone()]), cx);
    let kvp = magnitudes(&kelvin_voigt_system(system, &mounts));
    let kv_label = match chosen {
        Some(f) => format!("Kelvin–Voigt, k and c at w* = {f_star:.2} Hz (the peak nearest {f} Hz)"),
        None if file => "Kelvin–Voigt, k and c per mount at w*".to_string(),
        None => "Kelvin–Voigt model".to_string(),
    };
    b.push(line("kelvin_voigt", &kv_label, SeriesRole::KelvinVoigt, LineStyle::DashDot, 2, vec![kvp.clone()]), cx);
    let nl: Vec<(f64, f64)> = nl_max.iter().map(|m| (m.freq_hz, 0.5 * m.amplitude_pp_m / sol.force)).collect();
    // Systems A and B: the one mount's k, c; a model file: the target mount's, where it has a
    // table (every mount's are in `kelvin_voigt_mounts`).
    let target_kv = mounts[system.target_mount()].kelvin_voigt;
    if file {
        mounts_markdown(&mut out.markdown, sol.force, x, f_star, &mounts);
    } else if let Some((k, c)) = target_kv {
        let _ = writeln!(out.markdown, "X_max = {x} mm p-p: F = {:.3} N. Kelvin–Voigt constants from K(w*, X_max) at the nonlinear peak w* = {f_star:.3} Hz: k = {:.1} N/mm, c = {:.1} N s/m.\n", sol.force, k * 1e-3, c);
    }
    if mounts.iter().all(|m| m.kelvin_voigt.is_none()) {
        let w = format!("{}: every mount is Kelvin–Voigt already (k, c in the model file): both shortcuts freeze them at their X, so K(w) and Kelvin–Voigt are the same curve", cx.title);
        cx.warn(&mut out, w);
    }
    let rows = peak_table(&mut out.markdown, &nl, &[("K(w)", &kw), ("Kelvin–Voigt", &kvp)]);
    out.summary.insert("force_n".into(), json!(sol.force));
    if let Some((k, c)) = target_kv {
        out.summary.insert("kelvin_voigt".into(), json!({"freq_hz": f_star, "k_n_per_mm": k * 1e-3, "c_n_s_per_m": c}));
    }
    if file {
        mounts_json(&mut out, f_star, &mounts);
    }
    let nl_json: Vec<Value> = nl.iter().map(|p| json!({"freq_hz": p.0, "magnitude_m_per_n": p.1})).collect();
    if let Some(f) = chosen {
        out.summary.insert("adhoc_at_hz".into(), json!({"asked_hz": f, "w_star_hz": f_star}));
    }
    out.summary.insert("nonlinear_peaks".into(), Value::Array(nl_json));
    out.summary.insert("ad_hoc_peaks".into(), Value::Array(rows));
    for m in mounts.iter().filter(|m| !m.refined) {
        let w = format!("{}: mount `{}`'s largest X ({:.4} mm p-p) could not be placed exactly (refined: false); K(w) and Kelvin–Voigt freeze it at the largest computed point", cx.title, m.name, m.x_pp_m * 1e3);
        cx.warn(&mut out, w);
    }
    out.panel = Some(b.finish());
    Ok(out)
}

/// Every mount as the shortcuts freeze it: the target at the panel's `X_max` (`x_pp_m`), the
/// others at their own largest X over the sweep; `k`, `c` of each table mount from its
/// `w*` (Hz) and every mount's X there: the nonlinear global peak, or with `adhoc_at_hz` the
/// peak nearest it (a vehicle's global peak is its body mode); `fallback` without a peak.
fn w_star(
    maxima: &[crate::solve::continuation::Maximum],
    chosen: Option<f64>,
    fallback: f64,
) -> (f64, Option<Vec<f64>>) {
    let peak = match chosen {
        Some(f) => maxima.iter().min_by(|a, c| (a.freq_hz - f).abs().total_cmp(&(c.freq_hz - f).abs())),
        None => maxima.iter().max_by(|a, c| a.amplitude_pp_m.total_cmp(&c.amplitude_pp_m)),
    };
    (peak.map_or(chosen.unwrap_or(fallback), |m| m.freq_hz), peak.map(|m| m.mount_x_pp_m.clone()))
}

/// `K(i w*, X)` at `f_star`.
fn frozen_mounts(
    cx: &PanelContext,
    model: &Model,
    sol: &Solution,
    (x_pp_m, f_star): (f64, f64),
    at_peak: Option<&[f64]>,
) -> Vec<FrozenMount> {
    let system = &model.system;
    let target = system.target_mount();
    let maxima = if system.is_multi_mount() {
        mount_x_maxima(&HbmProblem::new(system, sol.force), &sol.sweep, &cx.settings)
    } else {
        Vec::new()
    };
    let s = Complex::new(0.0, TWO_PI * f_star);
    model
        .mounts
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let (x, refined) = if i == target { (x_pp_m, true) } else { (maxima[i].x_pp_m, maxima[i].refined) };
            let kelvin_voigt = m.model.as_ref().map(|(mount, _)| {
                let k_star = mount.transfer().eval(s, x);
                (k_star.re, k_star.im / (TWO_PI * f_star))
            });
            let x_at_peak_pp_m = at_peak.and_then(|a| a.get(i).copied()).unwrap_or(f64::NAN);
            FrozenMount { name: m.name.clone(), x_pp_m: x, refined, x_at_peak_pp_m, kelvin_voigt }
        })
        .collect()
}

/// The system with every table mount replaced by its Kelvin–Voigt element `k + c s`.
fn kelvin_voigt_system(system: &System, mounts: &[FrozenMount]) -> System {
    let mut out = system.clone();
    for (i, m) in mounts.iter().enumerate() {
        if let Some((k, c)) = m.kelvin_voigt {
            out = out.with_mount_transfer(i, &Transfer::kelvin_voigt(k, c)).expect("a mount of the system");
        }
    }
    out
}

/// A model file's shortcuts: the convention and every mount's X and constants (markdown).
fn mounts_markdown(md: &mut String, force: f64, x: f64, f_star: f64, mounts: &[FrozenMount]) {
    let _ = writeln!(md, "X_max = {x} mm p-p: F = {force:.3} N; nonlinear global peak w* = {f_star:.3} Hz.\n\nShortcuts of this model: {FREEZING}.\n");
    md.push_str("| mount | kind | frozen at X_max (mm p-p) | X at w* (mm p-p) | Kelvin–Voigt k (N/mm) | c (N s/m) |\n|---|---|---|---|---|---|\n");
    for m in mounts {
        let (kind, k, c) = match m.kelvin_voigt {
            Some((k, c)) => ("table", format!("{:.1}", k * 1e-3), format!("{c:.1}")),
            None => ("Kelvin–Voigt (kept as k(X), c(X))", "—".into(), "—".into()),
        };
        let _ =
            writeln!(md, "| {} | {kind} | {:.4} | {:.4} | {k} | {c} |", m.name, m.x_pp_m * 1e3, m.x_at_peak_pp_m * 1e3);
    }
    md.push('\n');
}

/// A model file's per-mount keys: `kelvin_voigt_mounts` (table mounts) and `frozen_mounts`.
fn mounts_json(out: &mut PanelOutput, f_star: f64, mounts: &[FrozenMount]) {
    let kv: Vec<Value> = mounts
        .iter()
        .filter_map(|m| {
            let (k, c) = m.kelvin_voigt?;
            Some(json!({"mount": m.name, "freq_hz": f_star, "x_pp_mm": m.x_pp_m * 1e3, "x_at_peak_pp_mm": m.x_at_peak_pp_m * 1e3, "k_n_per_mm": k * 1e-3, "c_n_s_per_m": c}))
        })
        .collect();
    let frozen: Vec<Value> = mounts
        .iter()
        .map(|m| {
            let kind = if m.kelvin_voigt.is_some() { "table" } else { "kelvin-voigt" };
            json!({"mount": m.name, "kind": kind, "x_pp_mm": m.x_pp_m * 1e3, "x_refined": m.refined, "x_at_peak_pp_mm": m.x_at_peak_pp_m * 1e3})
        })
        .collect();
    out.summary.insert("kelvin_voigt_mounts".into(), Value::Array(kv));
    out.summary.insert("frozen_mounts".into(), Value::Array(frozen));
    out.summary.insert("freezing".into(), json!(FREEZING));
}

/// Local maxima of a sampled curve.
fn peaks_of(pts: &[[f64; 2]]) -> Vec<(f64, f64)> {
    (1..pts.len() - 1)
        .filter(|&i| pts[i][1] > pts[i - 1][1] && pts[i][1] >= pts[i + 1][1])
        .map(|i| (pts[i][0], pts[i][1]))
        .collect()
}

/// The peaks of each ad hoc model beside the nearest nonlinear peak (markdown), as JSON rows.
fn peak_table(md: &mut String, nl: &[(f64, f64)], models: &[(&str, &[[f64; 2]])]) -> Vec<Value> {
    md.push_str("| model | peak (Hz) | magnitude (m/N) | vs nonlinear peak: Δf (Hz) | Δf (%) | Δ magnitude (%) |\n|---|---|---|---|---|---|\n");
    let mut rows = Vec::new();
    let mut notes = String::new();
    for (i, p) in nl.iter().enumerate() {
        let _ = writeln!(md, "| K(w, X) peak {} | {:.3} | {:.4e} | | | |", i + 1, p.0, p.1);
    }
    for &(name, curve) in models {
        let pk = peaks_of(curve);
        if pk.is_empty() {
            let _ = writeln!(md, "| {name} | no peak in the band | | | | |");
        }
        for p in &pk {
            let near = nl.iter().min_by(|a, c| (a.0 - p.0).abs().total_cmp(&(c.0 - p.0).abs()));
            if let Some(n) = near {
                let df = p.0 - n.0;
                let (df_pc, dmag_pc) = (100.0 * df / n.0, 100.0 * (p.1 / n.1 - 1.0));
                let _ = writeln!(md, "| {name} | {:.3} | {:.4e} | {df:+.3} | {df_pc:+.2} | {dmag_pc:+.2} |", p.0, p.1);
                rows.push(json!({"model": name, "peak_hz": p.0, "magnitude_m_per_n": p.1, "nonlinear_peak_hz": n.0, "df_hz": df, "df_percent": df_pc, "dmag_percent": dmag_pc}));
            }
        }
        let missing = nl.len().saturating_sub(pk.len());
        if missing > 0 {
            let _ = writeln!(notes, "\n{name} misses {missing} of the {} nonlinear peaks.\n", nl.len());
        }
    }
    // After the table, so that no note splits it.
    md.push_str(&notes);
    rows
}
