//! Values that are legal but probably not what was meant — a stiffness in N/mm written as N/m,
//! a target in m written as mm — found by where they put the system: its modes outside the band,
//! a target amplitude orders of magnitude away from the mount data. Warnings, not errors.

use crate::model::system::System;
use crate::solve::modes::undamped_modes;

/// The warnings for `system` swept over `band_hz`, aimed at `x_max_pp_mm` on its target mount
/// (where given).
pub fn warnings(system: &System, band_hz: (f64, f64), x_max_pp_mm: Option<f64>) -> Vec<String> {
    let mut out = Vec::new();
    let (lo, hi) = (band_hz.0.min(band_hz.1), band_hz.0.max(band_hz.1));
    let xs: Vec<f64> = system.mounts.iter().map(|m| m.data_range_pp_m.map_or(0.0, |r| r.0)).collect();
    if let Some(modes) = undamped_modes(system, &xs) {
        let below: Vec<String> = modes
            .iter()
            .enumerate()
            .filter(|(_, m)| m.freq_hz < lo)
            .map(|(k, m)| format!("mode {} at {:.3} Hz", k + 1, m.freq_hz))
            .collect();
        if !below.is_empty() {
            out.push(format!(
                "{} below the band ({lo} to {hi} Hz): the sweep does not see {}; a stiffness given in N/mm where N/m is meant (k_n_per_m = 2000 for 2000 N/mm), or a mass too large, puts modes there",
                below.join(", "),
                if below.len() == 1 { "it" } else { "them" }
            ));
        }
        if !modes.is_empty() && modes.iter().all(|m| m.freq_hz > hi) {
            out.push(format!(
                "every mode lies above the band (the first at {:.3} Hz, the band ends at {hi} Hz): is a stiffness too large or a mass too small by a unit?",
                modes[0].freq_hz
            ));
        }
    }
    if let (Some(x), Some((d_lo, d_hi))) = (x_max_pp_mm, system.data_range_pp_m) {
        let (d_lo, d_hi) = (d_lo * 1e3, d_hi * 1e3);
        if x < d_lo / 10.0 {
            out.push(format!(
                "--x-max {x} mm p-p is {:.0} times below the smallest amplitude of the target mount's data ({d_lo} mm p-p): the mount is extrapolated far below its data; is the target in m where mm is meant?",
                d_lo / x
            ));
        } else if x > 10.0 * d_hi {
            out.push(format!(
                "--x-max {x} mm p-p is {:.0} times the largest amplitude of the target mount's data ({d_hi} mm p-p): the fit is extrapolated far beyond its data",
                x / d_hi
            ));
        }
    }
    out
}
