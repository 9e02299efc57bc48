//! Fig. 4 and Table 2: `k_u(X)` fits of several polynomial orders over the table's points.

use super::{PanelBuilder, PanelContext, PanelOutput};
use crate::app::FigureError;
use crate::figure::{Axis, LineStyle, Series, SeriesRole};
use crate::solve::linear::linspace;
use std::fmt::Write as _;

pub fn build(cx: &mut PanelContext) -> Result<PanelOutput, FigureError> {
    let model = cx.model()?;
    let (_, t) = cx.target_table(&model)?;
    let axis = |label: &str, unit: &str| Axis { label: label.into(), unit: unit.into(), range: [0.0, 0.0], log: false };
    let mut b = PanelBuilder::new(cx, axis("X", "mm p-p"), axis("k_u", "N/mm"), false);
    let pts: Vec<[f64; 2]> = t.x_pp_mm.iter().zip(&t.k_u_n_per_mm).map(|(&x, &k)| [x, k]).collect();
    let table = Series {
        name: "table".into(),
        label: "estimated parameters (table)".into(),
        role: SeriesRole::Data,
        style: LineStyle::Solid,
        colour: 0,
        pieces: vec![pts],
    };
    b.push(table, cx);
    let orders = if cx.spec.orders.is_empty() { vec![1, 2, 3, 4] } else { cx.spec.orders.clone() };
    let lo = t.x_pp_mm.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = t.x_pp_mm.iter().cloned().fold(0.0, f64::max);
    let mut out = PanelOutput::default();
    let md = &mut out.markdown;
    md.push_str("| n | a0 | a1 | a2 | a3 | a4 | r |\n|---|---|---|---|---|---|---|\n");
    for (i, &n) in orders.iter().enumerate() {
        let fit = match crate::model::poly::polyfit(&t.x_pp_mm, &t.k_u_n_per_mm, n) {
            Ok(fit) => fit,
            Err(e) => {
                let _ = writeln!(md, "| {n} | no fit: {e} | | | | | |");
                out.warnings.push(format!("{}: the order-{n} fit of k_u is left out: {e}", cx.title));
                continue;
            }
        };
        let mut cells: Vec<String> = fit.poly.coeffs.iter().map(|c| format!("{c:.1}")).collect();
        cells.resize(5, String::new());
        let _ = writeln!(md, "| {n} | {} | {:.4} |", cells.join(" | "), fit.r);
        let xs = linspace(lo, hi, 200);
        let pts = xs.iter().map(|&x| [x, fit.poly.eval(x)]).collect();
        let label = ["first", "second", "third", "fourth", "fifth", "sixth"].get(n - 1).unwrap_or(&"higher");
        let s = Series {
            name: format!("order_{n}"),
            label: format!("k_u(X) of {label}-order polynomial"),
            role: SeriesRole::Fit,
            style: LineStyle::nth(i),
            colour: i + 1,
            pieces: vec![pts],
        };
        b.push(s, cx);
    }
    let warnings = std::mem::take(&mut out.warnings);
    for w in warnings {
        cx.warn(&mut out, w);
    }
    out.panel = Some(b.finish());
    Ok(out)
}
