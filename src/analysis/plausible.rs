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

/// Why a sweep's start point is non-physical, and which way to move the force: the amplitudes
/// where every fit of the mount whose `parameter` is not positive are positive (scanned up to
/// ten times its data's largest amplitude), against its `X` at the start (`x_start_pp_mm`, the
/// target mount's). The force that brings `X` at the start to an end `X_e` of that range is the
/// level function `G(w, X_e)` there (the force whose response, the mount frozen at `X_e`, has
/// amplitude `X_e`).
pub fn non_physical_start(system: &System, force_n: f64, freq_hz: f64, x_start_pp_mm: f64, parameter: &str) -> String {
    let Some(c) = system.constraints.iter().find(|c| c.name == parameter) else {
        return format!("the start point at {freq_hz:.3} Hz has X = {x_start_pp_mm:.4} mm p-p where {parameter} <= 0");
    };
    let mount = &system.mounts[c.mount];
    let hi = mount.data_range_pp_m.map_or(10e-3, |r| 10.0 * r.1);
    let positive = |x: f64| system.constraints.iter().filter(|k| k.mount == c.mount).all(|k| k.poly.eval(x) > 0.0);
    let n = 4000;
    let xs: Vec<f64> = (1..=n).map(|i| hi * i as f64 / n as f64).collect();
    let ok: Vec<f64> = xs.iter().copied().filter(|&x| positive(x)).collect();
    let head = format!(
        "the start point at {freq_hz:.3} Hz with F = {force_n} N is non-physical: mount `{}`'s {parameter} <= 0 there",
        mount.name
    );
    let (Some(&lo), Some(&top)) = (ok.first(), ok.last()) else {
        return format!(
            "{head}, and its fits are positive nowhere up to {:.3} mm p-p: no force helps; change the mount's fit (a lower `order`)",
            hi * 1e3
        );
    };
    // The stretch of positive amplitudes nearest X (the fits may be positive on several).
    let x = x_start_pp_mm * 1e-3;
    let target = c.mount == system.target_mount();
    let (lo, top) = if target { nearest_stretch(&xs, &positive, x).unwrap_or((lo, top)) } else { (lo, top) };
    let range = format!("its fits are positive for X from {:.4} to {:.4} mm p-p", lo * 1e3, top * 1e3);
    if !target {
        return format!(
            "{head}; {range}: raise the force if that mount's X at the start is below it, lower it if above (X of the target mount there: {x_start_pp_mm:.4} mm p-p)"
        );
    }
    let force_at =
        |x_e: f64| crate::solve::linear::level_function(system, crate::solve::continuation::TWO_PI * freq_hz, x_e);
    if x < lo {
        format!(
            "{head} (X = {x_start_pp_mm:.4} mm p-p, below the amplitudes where {range}): raise the force, to at least about {:.4} N",
            force_at(lo)
        )
    } else {
        format!(
            "{head} (X = {x_start_pp_mm:.4} mm p-p, above the amplitudes where {range}): lower the force, to at most about {:.4} N",
            force_at(top)
        )
    }
}

/// The stretch `(lo, hi)` of the grid `xs` where `positive` holds that is nearest `x`.
fn nearest_stretch(xs: &[f64], positive: &dyn Fn(f64) -> bool, x: f64) -> Option<(f64, f64)> {
    let mut stretches: Vec<(f64, f64)> = Vec::new();
    let mut open: Option<f64> = None;
    for (i, &v) in xs.iter().enumerate() {
        match (positive(v), open) {
            (true, None) => open = Some(v),
            (false, Some(a)) => {
                stretches.push((a, xs[i - 1]));
                open = None;
            }
            _ => {}
        }
    }
    if let Some(a) = open {
        stretches.push((a, *xs.last()?));
    }
    let gap = |s: &(f64, f64)| if x < s.0 { s.0 / x } else { x / s.1 };
    stretches.into_iter().min_by(|a, b| gap(a).total_cmp(&gap(b)))
}
