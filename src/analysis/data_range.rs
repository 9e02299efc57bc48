//! Where a mount works outside the amplitudes its table was measured at: each stretch of the
//! connected branch where a mount's `X` lies below or above its data, from the branch's points
//! (`mounts_pp_mm`), so that a result resting on an extrapolated fit says so; and an `X_max` that
//! the band's edge sets rather than a resonance.

use crate::model::system::System;
use serde::Serialize;
use serde_json::{Map, Value};

/// One stretch of the connected branch where `mount` is outside its data's amplitudes.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct BeyondDataRange {
    pub mount: String,
    /// Lowest and highest frequency of the stretch.
    pub from_hz: f64,
    pub to_hz: f64,
    /// The mount's smallest and largest `X` over the stretch.
    pub x_min_pp_mm: f64,
    pub x_max_pp_mm: f64,
    /// The amplitudes its table covers.
    pub data_range_pp_mm: [f64; 2],
}

/// Every stretch of the connected branch (its report `points`, each with `freq_hz` and
/// `mounts_pp_mm`) where a mount of `system` with a known data range has its `X` outside it,
/// mount by mount, in the branch's order.
pub fn mounts_beyond_data_range(system: &System, points: &[Map<String, Value>]) -> Vec<BeyondDataRange> {
    let mut out = Vec::new();
    for mount in &system.mounts {
        let Some((lo, hi)) = mount.data_range_pp_m else { continue };
        let range = [lo * 1e3, hi * 1e3];
        let outside = |x: f64| x < range[0] * (1.0 - 1e-9) || x > range[1] * (1.0 + 1e-9);
        let mut run: Option<BeyondDataRange> = None;
        for p in points {
            let freq = p.get("freq_hz").and_then(|v| v.as_f64());
            let x = p.get("mounts_pp_mm").and_then(|m| m.get(&mount.name)).and_then(|v| v.as_f64());
            let (Some(freq), Some(x)) = (freq, x) else { continue };
            if !outside(x) {
                out.extend(run.take());
                continue;
            }
            let r = run.get_or_insert(BeyondDataRange {
                mount: mount.name.clone(),
                from_hz: freq,
                to_hz: freq,
                x_min_pp_mm: x,
                x_max_pp_mm: x,
                data_range_pp_mm: range,
            });
            r.from_hz = r.from_hz.min(freq);
            r.to_hz = r.to_hz.max(freq);
            r.x_min_pp_mm = r.x_min_pp_mm.min(x);
            r.x_max_pp_mm = r.x_max_pp_mm.max(x);
        }
        out.extend(run);
    }
    out
}

/// One warning per mount that works outside its data: the stretches and amplitudes.
pub fn warnings(stretches: &[BeyondDataRange]) -> Vec<String> {
    let mut mounts: Vec<&str> = Vec::new();
    for s in stretches {
        if !mounts.contains(&s.mount.as_str()) {
            mounts.push(&s.mount);
        }
    }
    mounts
        .into_iter()
        .map(|name| {
            let own: Vec<&BeyondDataRange> = stretches.iter().filter(|s| s.mount == name).collect();
            let bands: Vec<String> = own
                .iter()
                .map(|s| {
                    let side = if s.x_max_pp_mm < s.data_range_pp_mm[0] { "below" } else { "beyond" };
                    format!(
                        "{:.3} to {:.3} Hz ({:.4} to {:.4} mm p-p, {side} it)",
                        s.from_hz, s.to_hz, s.x_min_pp_mm, s.x_max_pp_mm
                    )
                })
                .collect();
            let [lo, hi] = own[0].data_range_pp_mm;
            // Systems A and B name their one mount `mount`.
            let who = if name == "mount" { "the mount".to_string() } else { format!("mount {name}") };
            format!(
                "{who} works outside its table's amplitudes ({lo} to {hi} mm p-p) from {}: its fit is extrapolated there",
                bands.join(" and from ")
            )
        })
        .collect()
}

/// A warning when the largest `X` of the connected branch lies at the first or last frequency
/// of the band: then it is set by where the band ends, not by a resonance, and another band
/// gives another `X_max` (and, with `--x-max`, another force).
pub fn x_max_at_band_edge(x_max_freq_hz: f64, band_hz: (f64, f64), x_max_pp_mm: f64) -> Option<String> {
    let at = |edge: f64| (x_max_freq_hz - edge).abs() <= 1e-9 * edge.abs().max(1.0);
    let edge = if at(band_hz.0) {
        band_hz.0
    } else if at(band_hz.1) {
        band_hz.1
    } else {
        return None;
    };
    Some(format!(
        "X_max ({x_max_pp_mm:.4} mm p-p) lies at {edge} Hz, an end of the band: it is set by where the band ends, not by a resonance, and depends on the band (--from, --to)"
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn branch(points: &[(f64, f64)]) -> Vec<Map<String, Value>> {
        points
            .iter()
            .filter_map(|&(f, x)| match json!({"freq_hz": f, "mounts_pp_mm": {"mount": x}}) {
                Value::Object(m) => Some(m),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn stretches_outside_the_data_are_found_with_their_band() {
        let mut system = crate::model::reference::system_a(3);
        system.mounts[0].name = "mount".into();
        system.mounts[0].data_range_pp_m = Some((1.0e-3, 2.0e-3));
        let b = branch(&[(1.0, 0.12), (2.0, 0.59), (3.0, 1.5), (4.0, 2.5), (5.0, 3.0), (6.0, 1.2)]);
        let found = mounts_beyond_data_range(&system, &b);
        assert_eq!(found.len(), 2, "{found:?}");
        assert_eq!(
            (found[0].from_hz, found[0].to_hz, found[0].x_min_pp_mm, found[0].x_max_pp_mm),
            (1.0, 2.0, 0.12, 0.59)
        );
        assert_eq!((found[1].from_hz, found[1].to_hz, found[1].x_max_pp_mm), (4.0, 5.0, 3.0));
        assert_eq!(found[0].data_range_pp_mm, [1.0, 2.0]);
        let w = warnings(&found);
        assert_eq!(w.len(), 1, "one warning per mount");
        assert!(
            w[0].contains("1.000 to 2.000 Hz") && w[0].contains("below it") && w[0].contains("beyond it"),
            "{}",
            w[0]
        );
        assert!(x_max_at_band_edge(50.0, (0.5, 50.0), 1.0).is_some());
        assert!(x_max_at_band_edge(10.0, (0.5, 50.0), 1.0).is_none());
    }
}
