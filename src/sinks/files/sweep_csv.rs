//! `sweep --csv`: every point of every branch of one analysed case as one CSV table, the columns
//! a spreadsheet reaches for: the branch (index, `connected` or `isolated`, the solver that made
//! it), frequency, the force, the target mount's X, stability (connected branch), and each
//! coordinate's amplitude (`NAME_pp_mm`, rotations `NAME_pp_mrad`) and phase (`NAME_phase_deg`),
//! each mount's X (`MOUNT_pp_mm`) and transmitted force (`MOUNT_force_n`, 0-p); with
//! `--response velocity|acceleration` each coordinate's and response's quantity in its unit
//! (`NAME_velocity_mm_s_0p`, `NAME_accel_m_s2_0p`, `NAME_accel_g_0p`, rotations
//! `NAME_velocity_mrad_s_0p`, `NAME_accel_rad_s2_0p`). A cell the
//! branch does not have (isolated branches carry no phases) is empty.

use super::export::field;
use crate::analysis::report::CaseReport;
use serde_json::{Map, Value};

/// Whether a coordinate's name is a rotation's.
fn is_rotation(name: &str) -> bool {
    [".pitch", ".rx", ".ry", ".rz"].iter().any(|s| name.ends_with(s))
}

/// A point's cells by column name.
fn cells(p: &Map<String, Value>) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    for (key, v) in p {
        match (key.as_str(), v) {
            ("mounts_pp_mm", Value::Object(m)) => {
                out.extend(m.iter().filter_map(|(k, v)| Some((format!("{k}_pp_mm"), v.as_f64()?))))
            }
            ("transmitted_force_n", Value::Object(m)) => {
                out.extend(m.iter().filter_map(|(k, v)| Some((format!("{k}_force_n"), v.as_f64()?))))
            }
            ("coordinates_pp", Value::Object(m)) => out.extend(m.iter().filter_map(|(k, v)| {
                let unit = if is_rotation(k) { "pp_mrad" } else { "pp_mm" };
                Some((format!("{k}_{unit}"), v.as_f64()?))
            })),
            ("coordinates_phase_deg", Value::Object(m)) => {
                out.extend(m.iter().filter_map(|(k, v)| Some((format!("{k}_phase_deg"), v.as_f64()?))))
            }
            // `--response`: `coordinates_accel_m_s2_0p` ... give `NAME_accel_m_s2_0p` ...
            (k, Value::Object(m)) if k.starts_with("coordinates_velocity_") || k.starts_with("coordinates_accel_") => {
                let unit = &k["coordinates_".len()..];
                out.extend(m.iter().filter_map(|(name, v)| Some((format!("{name}_{unit}"), v.as_f64()?))))
            }
            ("stable", Value::Bool(b)) => out.push(("stable".into(), if *b { 1.0 } else { 0.0 })),
            (k, Value::Number(n)) => out.push((k.to_string(), n.as_f64().unwrap_or(f64::NAN))),
            _ => {}
        }
    }
    out
}

/// The CSV text of `report`'s branches.
pub fn branches_csv(report: &CaseReport) -> String {
    let rows: Vec<(usize, &str, &str, Vec<(String, f64)>)> = report
        .branches
        .iter()
        .enumerate()
        .flat_map(|(i, b)| {
            let kind = if b.connected { "connected" } else { "isolated" };
            b.points.iter().map(move |p| (i, kind, b.method, cells(p)))
        })
        .collect();
    // Columns: the fixed ones first, then every other in the order first met.
    let mut columns: Vec<String> = ["freq_hz", "x_pp_mm", "stable"].iter().map(|s| s.to_string()).collect();
    for (_, _, _, c) in &rows {
        for (name, _) in c {
            if !columns.contains(name) {
                columns.push(name.clone());
            }
        }
    }
    let header: Vec<String> = columns.iter().map(|c| field(c)).collect();
    let mut out = format!("branch,kind,method,force_n,{}\n", header.join(","));
    for (i, kind, method, c) in rows {
        let line: Vec<String> = columns
            .iter()
            .map(|col| {
                c.iter().find(|(n, _)| n == col).map_or(String::new(), |(n, v)| match n.as_str() {
                    "stable" => format!("{}", *v == 1.0),
                    _ => format!("{v}"),
                })
            })
            .collect();
        out += &format!("{i},{kind},{method},{},{}\n", report.force_n, line.join(","));
    }
    out
}
