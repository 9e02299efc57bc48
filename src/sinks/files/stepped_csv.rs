//! `sweep --stepped-csv`: the stepped-sine curves on the rig's grid in a rig record's own format
//! (what `compare --measured` reads): `#` comment lines saying what made it, the header
//! `freq_hz,direction,` and one column per response (`NAME_pp_mm`, `NAME_pp_mrad`, `NAME_n`),
//! the up sweep's rows and then the down sweep's, in the rig's order. Numbers are written in
//! the shortest text that reads back to the same value; a step with no value is an empty cell.

use crate::analysis::rig::grid::SteppedGrid;

/// The record's text; `what` is the first comment line (the model and how the force was set).
pub fn stepped_csv(grid: &SteppedGrid, what: &str) -> String {
    let mut out = format!("# {what}\n");
    out.push_str(&format!(
        "# Stepped-sine prediction by `mountfrf sweep --step-hz {}`: F = {:e} N 0-p, {} .. {} Hz in steps of {} Hz, up then down ({} steps each);\n",
        grid.step_hz, grid.force_n, grid.from_hz, grid.to_hz, grid.step_hz, grid.steps_per_sweep
    ));
    out.push_str("# every step solved by Newton at its frequency on the branch the rig is on (one-term HBM), jumping at the folds.\n");
    for j in &grid.jumps {
        out.push_str(&format!("# jump, {} sweep: {}\n", j.sweep.label(), j.describe()));
    }
    for n in &grid.notes {
        out.push_str(&format!("# note: {n}\n"));
    }
    let units: Vec<String> = grid.columns.iter().zip(&grid.units).map(|(c, u)| format!("{c} ({u})")).collect();
    out.push_str(&format!("# columns: {}\n", units.join(", ")));
    out.push_str("freq_hz,direction");
    for c in &grid.columns {
        out.push(',');
        out.push_str(&super::export::field(c));
    }
    out.push('\n');
    for s in &grid.sweeps {
        for (f, row) in s.freq_hz.iter().zip(&s.values) {
            out.push_str(&format!("{f},{}", s.direction.label()));
            for v in row {
                out.push(',');
                if let Some(v) = v {
                    out.push_str(&format!("{v:e}"));
                }
            }
            out.push('\n');
        }
    }
    out
}
