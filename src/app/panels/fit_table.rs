//! Tables 2 and 4 as markdown: the r of every parameter's fit at each polynomial order, and
//! the coefficients (no plot). A model file gets one such table per table mount, by name; its
//! Kelvin–Voigt mounts have no table to fit (a warning says so).

use super::{PanelContext, PanelOutput};
use crate::app::scenario::ModelSpec;
use crate::app::workspace::Model;
use crate::app::FigureError;
use crate::model::mount::QuasiLinearMount;
use crate::model::table::MountKind;
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::sync::Arc;

pub fn build(cx: &mut PanelContext) -> Result<PanelOutput, FigureError> {
    let orders = if cx.spec.orders.is_empty() { vec![1, 2] } else { cx.spec.orders.clone() };
    let mut out = PanelOutput::default();
    let m0 = cx.model()?;
    let models = orders
        .iter()
        .map(|&n| cx.workspace.model(cx.scenario, &ModelSpec { order: Some(n), ..cx.model_spec.clone() }, &cx.field))
        .collect::<Result<Vec<_>, _>>()?;
    if m0.spec.file.is_none() {
        let rows = mount_table(&mut out.markdown, &orders, &models, 0);
        out.summary.insert("fits".into(), Value::Array(rows));
        return Ok(out);
    }
    if m0.mounts.iter().all(|m| m.model.is_none()) {
        return Err(FigureError::Model {
            path: cx.path(),
            field: cx.field.clone(),
            message: "every mount of the model is Kelvin-Voigt (k, c given in the file): there is no table mount whose fits a fit table could show".into(),
        });
    }
    let mut mounts = Vec::new();
    for (i, m) in m0.mounts.iter().enumerate() {
        let Some((_, table)) = &m.model else {
            let w = format!("{}: mount `{}` is a Kelvin–Voigt mount (k, c in the model file): it has no parameter table to fit, so no fit table", cx.title, m.name);
            cx.warn(&mut out, w);
            mounts.push(json!({"mount": m.name, "kind": "kelvin-voigt", "fits": Value::Null}));
            continue;
        };
        let _ = write!(
            out.markdown,
            "### mount `{}` ({} table, {} amplitudes from {} to {} mm p-p)\n\n",
            m.name,
            table.mount.label(),
            table.x_pp_mm.len(),
            table.x_pp_mm.first().copied().unwrap_or(f64::NAN),
            table.x_pp_mm.last().copied().unwrap_or(f64::NAN)
        );
        let rows = mount_table(&mut out.markdown, &orders, &models, i);
        out.markdown.push('\n');
        if i == m0.system.target_mount() {
            out.summary.insert("fits".into(), Value::Array(rows.clone()));
        }
        mounts.push(json!({"mount": m.name, "kind": table.mount.label(), "fits": rows}));
    }
    out.summary.insert("mounts".into(), Value::Array(mounts));
    Ok(out)
}

/// Mount `i`'s model in `model` (a table mount).
fn mount_of(model: &Model, i: usize) -> &QuasiLinearMount {
    &model.mounts[i].model.as_ref().expect("a table mount").0
}

/// The r of every fitted parameter of mount `i` at each order (one model per order), then
/// the coefficients, as markdown; the JSON rows `{order, fits}`.
fn mount_table(md: &mut String, orders: &[usize], models: &[Arc<Model>], i: usize) -> Vec<Value> {
    let first = mount_of(&models[0], i);
    let mut names: Vec<&str> = first
        .fits
        .iter()
        .filter(|f| f.fit.is_some() || first.kind == MountKind::FreeDecoupler)
        .map(|f| f.name)
        .collect();
    // The paper's column order (Table 4): k_r, c_r, k_u, m_ie, c_ie, c_de.
    let order = ["k_r", "c_r", "k_u", "m_ie", "c_ie", "c_de"];
    names.sort_by_key(|n| order.iter().position(|o| o == n).unwrap_or(order.len()));
    md.push_str(&format!(
        "| order | {} |\n|---|{}\n",
        names.iter().map(|n| format!("r of {n}")).collect::<Vec<_>>().join(" | "),
        "---|".repeat(names.len())
    ));
    let mut rows = Vec::new();
    for (&n, model) in orders.iter().zip(models) {
        let mount = mount_of(model, i);
        let rs: Vec<f64> = names
            .iter()
            .map(|name| {
                mount.fits.iter().find(|f| f.name == *name).and_then(|f| f.fit.as_ref()).map_or(f64::NAN, |f| f.r)
            })
            .collect();
        let _ = writeln!(md, "| {n} | {} |", rs.iter().map(|r| format!("{r:.4}")).collect::<Vec<_>>().join(" | "));
        let coeffs: Vec<Value> = mount
            .fits
            .iter()
            .filter_map(|f| {
                f.fit.as_ref().map(|p| json!({"parameter": f.name, "unit": f.unit, "coeffs": p.poly.coeffs, "r": p.r}))
            })
            .collect();
        rows.push(json!({"order": n, "fits": coeffs}));
    }
    md.push_str("\nCoefficients (table units, X in mm p-p, lowest power first):\n\n");
    for r in &rows {
        for f in r["fits"].as_array().expect("an array") {
            let _ = writeln!(
                md,
                "- n = {}, {} [{}]: {}",
                r["order"],
                f["parameter"].as_str().unwrap_or_default(),
                f["unit"].as_str().unwrap_or_default(),
                f["coeffs"]
                    .as_array()
                    .expect("an array")
                    .iter()
                    .map(|c| format!("{:.4}", c.as_f64().unwrap_or(f64::NAN)))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
    rows
}
