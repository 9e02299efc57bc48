//! Fig. 3(b), 11(b): the transfer stiffness `|K(w, X)|` or its loss angle, one curve per table
//! amplitude.

use super::{freq_axis, y_axis, PanelBuilder, PanelContext, PanelOutput};
use crate::app::scenario::Quantity;
use crate::app::FigureError;
use crate::figure::{Axis, Series, SeriesRole};
use crate::model::mount::{QuasiLinearMount, Transfer};
use crate::model::table::{MountKind, MountTable};
use crate::solve::continuation::TWO_PI;
use crate::solve::linear::linspace;
use nalgebra::Complex;

pub fn build(cx: &mut PanelContext) -> Result<PanelOutput, FigureError> {
    let model = cx.model()?;
    let quantity = cx.spec.quantity.unwrap_or(Quantity::Magnitude);
    let loss = matches!(quantity, Quantity::LossAngle | Quantity::Phase);
    let y = if loss {
        y_axis(Quantity::LossAngle, String::new())
    } else {
        Axis { label: "|K|".into(), unit: "N/mm".into(), range: [0.0, 0.0], log: false }
    };
    let mut b = PanelBuilder::new(cx, freq_axis(cx.scenario), y, true);
    let band = &cx.scenario.band;
    let freqs = linspace(band.from_hz, band.to_hz, band.points);
    let (target_mount, t) = cx.target_table(&model)?;
    for (k, &x) in t.x_pp_mm.iter().enumerate() {
        // Eq. (9) with the table's column at X (averages for the inertia track's other
        // parameters, as in Fig. 3b), or Eq. (27) with the column (Fig. 11b).
        let column = column_mount(t, k, target_mount);
        let pts: Vec<[f64; 2]> = freqs
            .iter()
            .map(|&f| {
                let kk = column.eval(Complex::new(0.0, TWO_PI * f), x * 1e-3);
                [f, if loss { kk.arg().to_degrees() } else { kk.norm() * 1e-3 }]
            })
            .collect();
        let s = Series::new(format!("x_{x}"), format!("X = {x} mm p-p"), SeriesRole::Fit, k, vec![pts]);
        b.push(s, cx);
    }
    Ok(PanelOutput { panel: Some(b.finish()), ..Default::default() })
}

/// The mount of one table column: per-amplitude parameters (inertia track: `k_u` from the
/// column, the other parameters averaged as the paper does).
fn column_mount(t: &MountTable, k: usize, fitted: &QuasiLinearMount) -> Transfer {
    let mut m = fitted.clone();
    let avg = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let c = crate::model::poly::Poly::constant;
    let pick = |v: &[f64], averaged: bool| if averaged { avg(v) } else { v[k] };
    let it = t.mount == MountKind::InertiaTrack;
    m.params.k_r = c(pick(&t.k_r_n_per_mm, it) * 1e3);
    m.params.c_r = c(pick(&t.c_r_n_s_per_m, it));
    m.params.k_u = c(t.k_u_n_per_mm[k] * 1e3);
    m.params.c_ie = c(pick(&t.c_ie_n_s_per_m, it));
    m.params.m_ie = c(pick(&t.m_ie_kg, it));
    m.params.c_de = t.c_de_n_s_per_m.as_ref().map(|v| c(v[k]));
    m.transfer()
}
