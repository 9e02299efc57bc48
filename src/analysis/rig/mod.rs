//! A rig's stepped-sine record against a model: the record (`record`: what a shaker rig writes,
//! checked against the model's responses), the model's stepped prediction at the record's
//! frequencies on the branch the rig is on (`predict`), the comparison in dB with both sets of
//! jumps (`compare`), where the model is multivalued which response it is on (`multivalued`),
//! the least-squares calibration of named model fields (`calibrate`), and the stepped curves on
//! a rig's own grid for `sweep --step-hz` (`grid`).

pub mod calibrate;
pub mod compare;
pub mod grid;
pub mod multivalued;
pub mod predict;
pub mod record;

use crate::model::system::{System, VariableKind};
use crate::solve::hbm::HbmProblem;
use nalgebra::DVector;
use serde::Serialize;

/// The direction of one sweep of a record.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    Up,
    Down,
    /// No `direction` column: one steady response per frequency, stepped in the rows' order.
    Steady,
}

impl Direction {
    pub fn label(self) -> &'static str {
        match self {
            Direction::Up => "up",
            Direction::Down => "down",
            Direction::Steady => "steady",
        }
    }
}

/// What a measured column reads from the model's state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Quantity {
    /// A mount's (or amplitude-sensitive axis's) `X`, mm p-p.
    MountPp(usize),
    /// A constant Kelvin-Voigt axis's relative displacement, mm p-p.
    AxisPp(usize),
    /// A coordinate: a translation in mm p-p or a rotation in mrad p-p.
    CoordinatePp(usize),
    /// The 0-p force a mount passes (its force variable), N.
    MountForce(usize),
    /// The 0-p force `|k + i w c| d` of a constant axis, N.
    AxisForce(usize),
}

/// One measured column: its header and what it reads.
#[derive(Clone, Debug, PartialEq)]
pub struct Column {
    pub name: String,
    pub quantity: Quantity,
    /// The unit of the column (`mm`, `mrad`, `N`).
    pub unit: &'static str,
}

/// What `name` (a record's column header) reads from `system`, or why it reads nothing.
pub fn resolve_column(system: &System, name: &str) -> Result<Column, String> {
    let column = |quantity, unit| Ok(Column { name: name.to_string(), quantity, unit });
    if let Some(base) = name.strip_suffix("_pp_mm") {
        if let Some(i) = system.mounts.iter().position(|m| m.name == base) {
            return column(Quantity::MountPp(i), "mm");
        }
        if let Some(i) = system.linear_axes.iter().position(|a| a.name == base) {
            return column(Quantity::AxisPp(i), "mm");
        }
        if let Some(j) = system.variables.iter().position(|v| v.name == base && v.kind == VariableKind::Displacement) {
            return column(Quantity::CoordinatePp(j), "mm");
        }
        return Err(format!("the model has no mount, mount axis or translation `{base}` ({})", known(system)));
    }
    if let Some(base) = name.strip_suffix("_pp_mrad") {
        if let Some(j) = system.variables.iter().position(|v| v.name == base && v.kind == VariableKind::Rotation) {
            return column(Quantity::CoordinatePp(j), "mrad");
        }
        return Err(format!("the model has no rotation `{base}` ({})", known(system)));
    }
    if let Some(base) = name.strip_suffix("_n") {
        if let Some(i) = system.mounts.iter().position(|m| m.name == base) {
            if system.mount_row(i).is_some() {
                return column(Quantity::MountForce(i), "N");
            }
        }
        if let Some(i) = system.linear_axes.iter().position(|a| a.name == base) {
            return column(Quantity::AxisForce(i), "N");
        }
        return Err(format!("the model has no mount or mount axis `{base}` passing a force ({})", known(system)));
    }
    Err("unknown column: give NAME_pp_mm (a mount, mount axis or translation), NAME_pp_mrad (a rotation) or NAME_n (a transmitted force)".into())
}

/// The names a column may use, for messages.
fn known(system: &System) -> String {
    let mut names: Vec<String> = system.mounts.iter().map(|m| m.name.clone()).collect();
    names.extend(system.linear_axes.iter().map(|a| a.name.clone()));
    names.extend(system.variables.iter().filter(|v| v.kind != VariableKind::Force).map(|v| v.name.clone()));
    format!("it has {}", names.join(", "))
}

/// The value `column` reads from the state `xi` at `w` (rad/s), in the column's unit.
pub fn column_value(problem: &HbmProblem, quantity: Quantity, xi: &DVector<f64>, w: f64) -> f64 {
    let system = problem.system;
    match quantity {
        Quantity::MountPp(i) => problem.amplitude_pp(xi, &system.mounts[i].selector) * 1e3,
        Quantity::AxisPp(i) => problem.amplitude_pp(xi, &system.linear_axes[i].selector) * 1e3,
        Quantity::CoordinatePp(j) => 2.0 * xi[3 * j + 1].hypot(xi[3 * j + 2]) * 1e3,
        Quantity::MountForce(i) => {
            let f = system.mount_row(i).expect("a mount with a force variable");
            xi[3 * f + 1].hypot(xi[3 * f + 2])
        }
        Quantity::AxisForce(i) => {
            let a = &system.linear_axes[i];
            0.5 * problem.amplitude_pp(xi, &a.selector) * a.k_n_per_m.hypot(w * a.c_n_s_per_m)
        }
    }
}

/// One sweep of a record: its rows in the rig's order.
#[derive(Clone, Debug)]
pub struct RigSweep {
    pub direction: Direction,
    pub freq_hz: Vec<f64>,
    /// `values[row][column]`; `None` where the cell is empty (not measured at that step).
    pub values: Vec<Vec<Option<f64>>>,
    /// The file's line of each row (1-based), for messages.
    pub lines: Vec<usize>,
}

impl RigSweep {
    /// Whether the rig steps the frequency upward in this sweep.
    pub fn ascending(&self) -> bool {
        match self.direction {
            Direction::Up => true,
            Direction::Down => false,
            Direction::Steady => self.freq_hz.first() <= self.freq_hz.last(),
        }
    }
}

/// A rig record: its measured columns and its sweeps in the file's order.
#[derive(Clone, Debug)]
pub struct RigRecord {
    pub path: String,
    pub columns: Vec<Column>,
    pub sweeps: Vec<RigSweep>,
}

impl RigRecord {
    /// The number of measured values (the residuals of a calibration).
    pub fn measured_values(&self) -> usize {
        self.sweeps.iter().flat_map(|s| s.values.iter()).flatten().filter(|v| v.is_some()).count()
    }

    /// The column the jumps are read on: the target mount's `X` if measured, else the first.
    pub fn jump_column(&self, system: &System) -> usize {
        let target = system.target_mount();
        self.columns.iter().position(|c| c.quantity == Quantity::MountPp(target)).unwrap_or(0)
    }
}
