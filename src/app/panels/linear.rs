//! Figs. 5(a,b), 7, 12(a), 13: linear FRFs (receptance magnitude or phase) with the mount
//! parameters frozen at each amplitude.

use super::{force_letter, freq_axis, response_label, y_axis, PanelBuilder, PanelContext, PanelOutput};
use crate::app::scenario::Quantity;
use crate::app::FigureError;
use crate::figure::{Series, SeriesRole};
use crate::model::table::MountKind;
use crate::solve::linear::{linear_frf, linspace};

pub fn build(cx: &mut PanelContext) -> Result<PanelOutput, FigureError> {
    let model = cx.model()?;
    let quantity = cx.spec.quantity.unwrap_or(Quantity::Magnitude);
    let system = &model.system;
    let response = cx.spec.response.as_deref().unwrap_or("xe");
    let sel = &system.response(response).expect("validated response").selector;
    let label = format!("{}/{}", response_label(response), force_letter(system));
    let y = super::angle_units(y_axis(quantity, label), system, sel);
    let mut b = PanelBuilder::new(cx, freq_axis(cx.scenario), y, true);
    let band = &cx.scenario.band;
    let freqs = linspace(band.from_hz, band.to_hz, band.points);
    let it = model.target.as_ref().is_some_and(|(m, _)| m.kind == MountKind::InertiaTrack);
    for (i, &x) in cx.spec.frozen_x_pp_mm.iter().enumerate() {
        let frf = linear_frf(system, sel, &freqs, x * 1e-3);
        let pts = frf
            .iter()
            .map(|p| [p.freq_hz, if quantity == Quantity::Phase { p.phase_deg } else { p.magnitude_m_per_n }])
            .collect();
        let s = Series::new(
            format!("x_{x}"),
            if it { format!("k_u at X = {x} mm p-p") } else { format!("X = {x} mm p-p") },
            SeriesRole::Linear,
            i,
            vec![pts],
        );
        b.push(s, cx);
    }
    Ok(PanelOutput { panel: Some(b.finish()), ..Default::default() })
}
