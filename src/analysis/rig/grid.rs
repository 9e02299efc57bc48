//! The model's stepped-sine curves on a rig's own grid (`sweep --step-hz`): from the band's
//! lower end to its upper end in steps of `step_hz`, up and then down, every step solved by
//! Newton at its frequency on the branch the rig is on and jumping where the rig jumps. It is
//! [`predict`](super::predict::predict) run on a record with no values: the same step loop that
//! `compare` and `calibrate` use, so a prediction written in the record's format and read back
//! by `compare --measured` reproduces itself.

use super::predict::{predict, PredictionError, RigJump};
use super::{column_value, resolve_column, Column, Direction, RigRecord, RigSweep};
use crate::model::system::{System, VariableKind};
use crate::solve::hbm::HbmProblem;
use serde::Serialize;

/// More steps than this per direction is a typo in the step, not a rig.
pub const MAX_STEPS: usize = 1_000_000;

/// A frequency of the grid, rounded to 1e-9 Hz so that it is written and read back exactly
/// (`{}` prints the shortest text that reads back to the same number).
fn grid_freq(lo: f64, step_hz: f64, i: usize) -> f64 {
    ((lo + i as f64 * step_hz) * 1e9).round() / 1e9
}

/// The rig's frequencies, `lo` upward in steps of `step_hz` while they stay within `hi` (to a
/// millionth of a step), or why `step_hz` is not a step.
pub fn grid_frequencies(lo: f64, hi: f64, step_hz: f64) -> Result<Vec<f64>, String> {
    if !(step_hz.is_finite() && step_hz > 0.0) {
        return Err(format!("{step_hz}: give a positive step in Hz"));
    }
    let steps = ((hi - lo) / step_hz + 1e-6).floor() + 1.0;
    if !(steps <= MAX_STEPS as f64) {
        return Err(format!(
            "{step_hz} Hz over {lo} .. {hi} Hz is {steps:.3e} steps per direction, more than {MAX_STEPS}: give a coarser step"
        ));
    }
    Ok((0..steps as usize).map(|i| grid_freq(lo, step_hz, i)).filter(|&f| f <= hi * (1.0 + 1e-12)).collect())
}

/// Every response a record may measure on `system`, once each, in a fixed order: each mount's
/// (and mount axis's) X and transmitted force, then each coordinate.
pub fn response_columns(system: &System) -> Vec<Column> {
    let mut names: Vec<String> = Vec::new();
    for (i, m) in system.mounts.iter().enumerate() {
        names.push(format!("{}_pp_mm", m.name));
        if system.mount_row(i).is_some() {
            names.push(format!("{}_n", m.name));
        }
    }
    for a in &system.linear_axes {
        names.push(format!("{}_pp_mm", a.name));
        names.push(format!("{}_n", a.name));
    }
    for v in &system.variables {
        match v.kind {
            VariableKind::Displacement => names.push(format!("{}_pp_mm", v.name)),
            VariableKind::Rotation => names.push(format!("{}_pp_mrad", v.name)),
            VariableKind::Force => {}
        }
    }
    let mut out: Vec<Column> = Vec::new();
    for name in names {
        // A coordinate named as a mount reads the mount: keep each quantity once.
        if let Ok(c) = resolve_column(system, &name) {
            if c.name == name && !out.iter().any(|o| o.name == c.name || o.quantity == c.quantity) {
                out.push(c);
            }
        }
    }
    out
}

/// One direction of the grid: the steps and every response's value (`values[row][column]`,
/// `None` past the branch's end or where Newton could not solve the step at its frequency).
#[derive(Clone, Debug, Serialize)]
pub struct GridSweep {
    pub direction: Direction,
    pub freq_hz: Vec<f64>,
    #[serde(skip)]
    pub values: Vec<Vec<Option<f64>>>,
}

/// The stepped-sine curves on the grid (JSON `stepped_grid` of `sweep`).
#[derive(Clone, Debug, Serialize)]
pub struct SteppedGrid {
    pub step_hz: f64,
    pub from_hz: f64,
    pub to_hz: f64,
    pub force_n: f64,
    pub steps_per_sweep: usize,
    /// The columns as a record names them (`NAME_pp_mm`, `NAME_pp_mrad`, `NAME_n`).
    pub columns: Vec<String>,
    #[serde(skip)]
    pub units: Vec<&'static str>,
    #[serde(skip)]
    pub sweeps: Vec<GridSweep>,
    /// The model rig's jumps (at the folds, between the two steps around each).
    pub jumps: Vec<RigJump>,
    /// Steps Newton could not solve at their frequency on the rig's segment: left empty.
    pub unsolved_steps: usize,
    pub notes: Vec<String>,
    pub seconds: f64,
}

/// The stepped-sine curves of `system` at force `force_n` (the first force's amplitude, N 0-p)
/// over `lo .. hi` Hz in steps of `step_hz`, up then down.
pub fn stepped_on_grid(
    system: &System,
    force_n: f64,
    (lo, hi): (f64, f64),
    step_hz: f64,
) -> Result<SteppedGrid, PredictionError> {
    let started = std::time::Instant::now();
    let bad = |why: String| PredictionError { from_hz: lo, to_hz: hi, why };
    let up = grid_frequencies(lo, hi, step_hz).map_err(bad)?;
    if up.len() < 2 {
        return Err(bad(format!("a step of {step_hz} Hz leaves fewer than two steps in the band")));
    }
    let down: Vec<f64> = up.iter().rev().copied().collect();
    let columns = response_columns(system);
    let rig = |direction, freq_hz: Vec<f64>| RigSweep {
        direction,
        values: vec![Vec::new(); freq_hz.len()],
        lines: vec![0; freq_hz.len()],
        freq_hz,
    };
    let record = RigRecord {
        path: String::new(),
        columns: columns.clone(),
        sweeps: vec![rig(Direction::Up, up.clone()), rig(Direction::Down, down)],
    };
    let prediction = predict(system, force_n, &record)?;
    let problem = HbmProblem::new(system, force_n);
    let mut unsolved = 0;
    let sweeps = record
        .sweeps
        .iter()
        .zip(&prediction.sweeps)
        .map(|(rig, p)| {
            let values = p
                .states
                .iter()
                .map(|s| {
                    let s = s.as_ref().filter(|s| s.refined);
                    unsolved += usize::from(s.is_none());
                    columns.iter().map(|c| s.map(|s| column_value(&problem, c.quantity, &s.xi, s.w))).collect()
                })
                .collect();
            GridSweep { direction: rig.direction, freq_hz: rig.freq_hz.clone(), values }
        })
        .collect();
    let mut notes = prediction.notes();
    if unsolved > 0 {
        notes.push(format!("{unsolved} steps could not be solved at their frequency on the rig's segment of the branch (or lie past its end): their cells are left empty"));
    }
    Ok(SteppedGrid {
        step_hz,
        from_hz: lo,
        to_hz: hi,
        force_n,
        steps_per_sweep: up.len(),
        columns: columns.iter().map(|c| c.name.clone()).collect(),
        units: columns.iter().map(|c| c.unit).collect(),
        sweeps,
        jumps: prediction.jumps(),
        unsolved_steps: unsolved,
        notes,
        seconds: started.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_steps_from_the_lower_end_and_refuses_bad_steps() {
        let f = grid_frequencies(0.5, 50.0, 0.1).unwrap();
        assert_eq!(f.len(), 496);
        assert_eq!((f[0], f[1], f[495]), (0.5, 0.6, 50.0));
        assert_eq!(format!("{}", f[3]), "0.8");
        // A step that does not divide the band stops below its upper end.
        let f = grid_frequencies(1.0, 2.0, 0.3).unwrap();
        assert_eq!(f, vec![1.0, 1.3, 1.6, 1.9]);
        for bad in [0.0, -0.1, f64::NAN, f64::INFINITY, 1e-5] {
            assert!(grid_frequencies(0.5, 50.0, bad).is_err(), "{bad}");
        }
    }
}
