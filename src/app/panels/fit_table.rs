//! Tables 2 and 4 as markdown: the r of every parameter's fit at each polynomial order, and
//! the coefficients (no plot).

use super::{PanelContext, PanelOutput};
use crate::app::scenario::ModelSpec;
use crate::app::FigureError;
use crate::model::table::MountKind;
use serde_json::{json, Value};
use std::fmt::Write as _;

pub fn build(cx: &mut PanelContext) -> Result<PanelOutput, FigureError> {
    let orders = if cx.spec.orders.is_empty() { vec![1, 2] } else { cx.spec.orders.clone() };
    let mut out = PanelOutput::default();
    let md = &mut out.markdown;
    let mut rows = Vec::new();
    let m0 = cx.model()?;
    let names: Vec<&str> = m0
        .mount
        .fits
        .iter()
        .filter(|f| f.fit.is_some() || m0.mount.kind == MountKind::FreeDecoupler)
        .map(|f| f.name)
        .collect();
    // The paper's column order (Table 4): k_r, c_r, k_u, m_ie, c_ie, c_de.
    let order = ["k_r", "c_r", "k_u", "m_ie", "c_ie", "c_de"];
    let mut names = names;
    names.sort_by_key(|n| order.iter().position(|o| o == n).unwrap_or(order.len()));
    md.push_str(&format!(
        "| order | {} |\n|---|{}\n",
        names.iter().map(|n| format!("r of {n}")).collect::<Vec<_>>().join(" | "),
        "---|".repeat(names.len())
    ));
    for &n in &orders {
        let m = cx.workspace.model(cx.scenario, &ModelSpec { order: Some(n), ..cx.model_spec.clone() }, &cx.field)?;
        let rs: Vec<f64> = names
            .iter()
            .map(|name| {
                m.mount.fits.iter().find(|f| f.name == *name).and_then(|f| f.fit.as_ref()).map_or(f64::NAN, |f| f.r)
            })
            .collect();
        let _ = writeln!(md, "| {n} | {} |", rs.iter().map(|r| format!("{r:.4}")).collect::<Vec<_>>().join(" | "));
        let coeffs: Vec<Value> = m
            .mount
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
        for f in r["fits"].as_array().unwrap() {
            let _ = writeln!(
                md,
                "- n = {}, {} [{}]: {}",
                r["order"],
                f["parameter"].as_str().unwrap(),
                f["unit"].as_str().unwrap(),
                f["coeffs"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|c| format!("{:.4}", c.as_f64().unwrap()))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
    out.summary.insert("fits".into(), Value::Array(rows));
    Ok(out)
}
