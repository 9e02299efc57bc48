//! Fig. 6: the nonlinear response against the two ad hoc linear shortcuts, spectral `K(w)`
//! (every parameter frozen at `X_max`) and lookup-table Kelvin–Voigt (`k`, `c` read from
//! `K(w*, X_max)` at the nonlinear global peak), with the distance of their peaks to the
//! nonlinear ones.

use super::{force_letter, freq_axis, response_label, sweep_curve, y_axis, PanelBuilder, PanelContext, PanelOutput};
use crate::app::scenario::Quantity;
use crate::app::workspace::Model;
use crate::app::FigureError;
use crate::figure::{monotone_pieces, LineStyle, Series, SeriesRole};
use crate::model::mount::Transfer;
use crate::model::system::{system_a, system_b, ForceOn, System, SystemKind};
use crate::solve::continuation::{local_maxima, TWO_PI};
use crate::solve::hbm::HbmProblem;
use crate::solve::linear::{linear_frf, linspace};
use nalgebra::Complex;
use serde_json::{json, Value};
use std::fmt::Write as _;

pub fn build(cx: &mut PanelContext) -> Result<PanelOutput, FigureError> {
    let model = cx.model()?;
    let system = &model.system;
    let response = cx.spec.response.as_deref().unwrap_or("xe");
    let sel = system.response(response).expect("validated").selector.clone();
    let label = format!("{}/{}", response_label(response), force_letter(system));
    let mut b = PanelBuilder::new(cx, freq_axis(cx.scenario), y_axis(Quantity::Magnitude, label), true);
    let x = cx.spec.x_max_pp_mm[0];
    let context = format!("{} X_max = {x} mm p-p", cx.title);
    let solved = cx.workspace.solve(&model, &cx.settings, x, false, &context, cx.observer);
    let sol = solved.as_ref().as_ref().map_err(|e| cx.analysis_error(e.clone()))?;
    let mut out = PanelOutput::default();
    let agreement = cx.check(&mut out, context, sol);
    out.summary.insert("agreement".into(), agreement);
    let pts = sweep_curve(system, sol, &sel, Quantity::Magnitude);
    let line = |name: &str, label: &str, role, style, colour, pieces| Series {
        name: name.into(),
        label: label.into(),
        role,
        style,
        colour,
        pieces,
    };
    b.push(line("nonlinear", "K(w, X)", SeriesRole::Nonlinear, LineStyle::Solid, 0, monotone_pieces(&pts)), cx);
    // Spectral K(w): every parameter frozen at X_max.
    let band = &cx.scenario.band;
    let freqs = linspace(band.from_hz, band.to_hz, band.points);
    let magnitudes = |system: &System| -> Vec<[f64; 2]> {
        linear_frf(system, &sel, &freqs, x * 1e-3).iter().map(|p| [p.freq_hz, p.magnitude_m_per_n]).collect()
    };
    let kw = magnitudes(system);
    b.push(line("k_omega", "K(w)", SeriesRole::KOmega, LineStyle::Dashed, 1, vec![kw.clone()]), cx);
    // Kelvin-Voigt: k, c from K(i w*, X_max) at the nonlinear global peak.
    let problem = HbmProblem::new(system, sol.force);
    let nl_max = local_maxima(&problem, &sol.sweep, &sel, &cx.settings);
    let global = nl_max.iter().max_by(|a, c| a.amplitude_pp_m.total_cmp(&c.amplitude_pp_m));
    let f_star = global.map_or(sol.x_max_freq_hz, |m| m.freq_hz);
    let k_star = model.mount.transfer().eval(Complex::new(0.0, TWO_PI * f_star), x * 1e-3);
    let (k, c) = (k_star.re, k_star.im / (TWO_PI * f_star));
    let kvp = magnitudes(&kelvin_voigt_system(&model, k, c));
    b.push(
        line("kelvin_voigt", "Kelvin–Voigt model", SeriesRole::KelvinVoigt, LineStyle::DashDot, 2, vec![kvp.clone()]),
        cx,
    );
    let nl: Vec<(f64, f64)> = nl_max.iter().map(|m| (m.freq_hz, 0.5 * m.amplitude_pp_m / sol.force)).collect();
    let _ = writeln!(out.markdown, "X_max = {x} mm p-p: F = {:.3} N. Kelvin–Voigt constants from K(w*, X_max) at the nonlinear peak w* = {f_star:.3} Hz: k = {:.1} N/mm, c = {:.1} N s/m.\n", sol.force, k * 1e-3, c);
    let rows = peak_table(&mut out.markdown, &nl, &[("K(w)", &kw), ("Kelvin–Voigt", &kvp)]);
    out.summary.insert("force_n".into(), json!(sol.force));
    out.summary.insert("kelvin_voigt".into(), json!({"freq_hz": f_star, "k_n_per_mm": k * 1e-3, "c_n_s_per_m": c}));
    let nl_json: Vec<Value> = nl.iter().map(|p| json!({"freq_hz": p.0, "magnitude_m_per_n": p.1})).collect();
    out.summary.insert("nonlinear_peaks".into(), Value::Array(nl_json));
    out.summary.insert("ad_hoc_peaks".into(), Value::Array(rows));
    out.panel = Some(b.finish());
    Ok(out)
}

/// The panel's system with its mount replaced by a Kelvin–Voigt element `k + c s`.
fn kelvin_voigt_system(model: &Model, k: f64, c: f64) -> System {
    let kv_mount = Transfer::kelvin_voigt(k, c);
    match model.spec.system {
        Some(SystemKind::B) => {
            system_b(&kv_mount, Vec::new(), &model.spec.bodies(), model.spec.force_on.unwrap_or(ForceOn::Engine))
        }
        _ => system_a(&kv_mount, Vec::new(), model.spec.m_e_kg.unwrap_or(120.0)),
    }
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
            let _ = writeln!(md, "\n{name} misses {missing} of the {} nonlinear peaks.\n", nl.len());
        }
    }
    rows
}
