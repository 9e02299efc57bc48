//! The decoupling table of a mounting system: its undamped modes with every mount (axis) at its
//! static stiffness, and the kinetic-energy fraction of each coordinate in each mode
//! (`phi_j (M phi)_j / phi^T M phi`), the table powertrain mounting is designed by.

use crate::model::system::System;
use crate::solve::modes::undamped_modes;
use serde::Serialize;
use serde_json::{Map, Value};

/// One undamped mode and its energy distribution.
#[derive(Clone, Debug, Serialize)]
pub struct ModeEntry {
    pub freq_hz: f64,
    /// Kinetic-energy fraction per coordinate (sums to 1; off-diagonal inertia can make a term
    /// negative or above 1).
    pub energy: Map<String, Value>,
    /// The coordinate with the largest fraction: what the mode is called (bounce, pitch, ...).
    pub dominant: String,
}

/// The table: the modes, the coordinates in model order, and where the mounts were frozen.
#[derive(Clone, Debug, Serialize)]
pub struct DecouplingTable {
    pub modes_at: String,
    pub coordinates: Vec<String>,
    pub modes: Vec<ModeEntry>,
    /// `energy[mode][coordinate]`, in the order of `coordinates`.
    #[serde(skip)]
    pub energy: Vec<Vec<f64>>,
}

/// The amplitude each mount is frozen at for the table: its data's smallest (a table's), or 0
/// (a Kelvin-Voigt polynomial's), with the sentence that says so.
pub fn static_amplitudes(system: &System) -> (Vec<f64>, String) {
    let xs: Vec<f64> = system.mounts.iter().map(|m| m.data_range_pp_m.map_or(0.0, |r| r.0)).collect();
    let each: Vec<String> = system
        .mounts
        .iter()
        .zip(&xs)
        .map(|(m, x)| match m.data_range_pp_m {
            Some(_) => format!("`{}` at X = {:.3} mm p-p (its table's smallest)", m.name, x * 1e3),
            None => format!("`{}` at X = 0", m.name),
        })
        .collect();
    let linear = if system.linear_axes.is_empty() { "" } else { "; constant Kelvin-Voigt axes at their k" };
    (xs, format!("undamped, every mount at its static stiffness K(0, X): {}{linear}", each.join(", ")))
}

/// The decoupling table of `system`; `None` where its mass matrix is not positive definite.
pub fn decoupling_table(system: &System) -> Option<DecouplingTable> {
    let (xs, modes_at) = static_amplitudes(system);
    let modes = undamped_modes(system, &xs)?;
    let coordinates: Vec<String> = system
        .variables
        .iter()
        .filter(|v| v.kind != crate::model::system::VariableKind::Force)
        .map(|v| v.name.clone())
        .collect();
    let entries = modes
        .iter()
        .map(|m| {
            let dominant = (0..coordinates.len()).max_by(|&a, &b| m.energy[a].total_cmp(&m.energy[b])).unwrap_or(0);
            ModeEntry {
                freq_hz: m.freq_hz,
                energy: coordinates.iter().cloned().zip(m.energy.iter().map(|&e| Value::from(e))).collect(),
                dominant: coordinates.get(dominant).cloned().unwrap_or_default(),
            }
        })
        .collect();
    Some(DecouplingTable {
        modes_at,
        coordinates,
        modes: entries,
        energy: modes.into_iter().map(|m| m.energy).collect(),
    })
}
