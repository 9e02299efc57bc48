//! Mount parameter tables (the paper's Tables 1 and 3, or a user's own): one column per
//! excitation amplitude, units in the field names. Parsing is strict: unknown keys, ragged
//! columns, non-finite or non-positive values are errors that name the field and the column.

use serde::{Deserialize, Serialize};

/// Which quasi-linear model the table parameterises.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Hash)]
#[serde(rename_all = "kebab-case")]
pub enum MountKind {
    /// Eq. (9): inertia track only.
    InertiaTrack,
    /// Eq. (27): inertia track and free decoupler.
    FreeDecoupler,
}

impl MountKind {
    pub fn label(self) -> &'static str {
        match self {
            MountKind::InertiaTrack => "inertia-track",
            MountKind::FreeDecoupler => "free-decoupler",
        }
    }
}

/// A parameter table as a person writes it (N/mm, N s/m, kg, mm p-p).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MountTable {
    pub mount: MountKind,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    pub x_pp_mm: Vec<f64>,
    pub k_r_n_per_mm: Vec<f64>,
    pub c_r_n_s_per_m: Vec<f64>,
    pub k_u_n_per_mm: Vec<f64>,
    pub c_ie_n_s_per_m: Vec<f64>,
    pub m_ie_kg: Vec<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub c_de_n_s_per_m: Option<Vec<f64>>,
    /// Per column, the covariance of the logarithms of the estimated parameters (`ln k_r, ln c_r,
    /// ln k_u, ln m_ie, ln c_ie`, and `ln c_de` for the free decoupler), as `mountfrf estimate`
    /// writes it: what `--uncertainty` samples from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ln_covariance: Option<Vec<Vec<Vec<f64>>>>,
}

#[derive(Debug, thiserror::Error)]
pub enum TableError {
    #[error("{path}: {message}")]
    Parse { path: String, message: String },
    #[error("{path}: field `{field}` has {got} values but `x_pp_mm` has {expected}: give one value per amplitude")]
    Ragged { path: String, field: String, got: usize, expected: usize },
    #[error("{path}: field `{field}`, column {column} (X = {x_pp_mm} mm p-p): value {value} is not physical ({why})")]
    NonPhysical { path: String, field: String, column: usize, x_pp_mm: f64, value: f64, why: &'static str },
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
}

impl MountTable {
    /// The number of estimated parameters per column (5, or 6 with the free decoupler's `c_de`).
    pub fn parameter_count(&self) -> usize {
        if self.mount == MountKind::FreeDecoupler {
            6
        } else {
            5
        }
    }

    fn validate_covariance(&self, path: &str) -> Result<(), TableError> {
        let Some(cov) = &self.ln_covariance else { return Ok(()) };
        let (n, np) = (self.x_pp_mm.len(), self.parameter_count());
        let bad = |message: String| TableError::Invalid { path: path.into(), message };
        if cov.len() != n {
            return Err(bad(format!(
                "`ln_covariance` has {} matrices but `x_pp_mm` has {n} columns: give one per column",
                cov.len()
            )));
        }
        for (column, m) in cov.iter().enumerate() {
            if m.len() != np || m.iter().any(|row| row.len() != np) {
                return Err(bad(format!(
                    "`ln_covariance[{column}]` must be {np} x {np} (ln of k_r, c_r, k_u, m_ie, c_ie{})",
                    if np == 6 { ", c_de" } else { "" }
                )));
            }
            for i in 0..np {
                if !(m[i][i] >= 0.0) || m.iter().flatten().any(|v| !v.is_finite()) {
                    return Err(bad(format!(
                        "`ln_covariance[{column}]`: the variances must be finite and non-negative"
                    )));
                }
            }
        }
        Ok(())
    }

    /// Parses and validates TOML text; `path` names the source in error messages.
    pub fn from_toml_str(text: &str, path: &str) -> Result<Self, TableError> {
        let table: MountTable =
            toml::from_str(text).map_err(|e| TableError::Parse { path: path.to_string(), message: e.to_string() })?;
        table.validate(path)?;
        Ok(table)
    }

    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("a mount table always serialises")
    }

    /// The parameter columns with their field names, in the order of the paper's tables.
    pub fn columns(&self) -> Vec<(&'static str, &[f64])> {
        let mut cols: Vec<(&'static str, &[f64])> = vec![
            ("k_r_n_per_mm", &self.k_r_n_per_mm),
            ("c_r_n_s_per_m", &self.c_r_n_s_per_m),
            ("k_u_n_per_mm", &self.k_u_n_per_mm),
            ("c_ie_n_s_per_m", &self.c_ie_n_s_per_m),
            ("m_ie_kg", &self.m_ie_kg),
        ];
        if let Some(c_de) = &self.c_de_n_s_per_m {
            cols.push(("c_de_n_s_per_m", c_de));
        }
        cols
    }

    pub fn validate(&self, path: &str) -> Result<(), TableError> {
        self.validate_covariance(path)?;
        let n = self.x_pp_mm.len();
        if n == 0 {
            return Err(TableError::Invalid {
                path: path.into(),
                message: "`x_pp_mm` is empty: list the excitation amplitudes (mm p-p) of the table's columns".into(),
            });
        }
        for (column, &x) in self.x_pp_mm.iter().enumerate() {
            if !x.is_finite() || x <= 0.0 {
                return Err(TableError::NonPhysical {
                    path: path.into(),
                    field: "x_pp_mm".into(),
                    column: column + 1,
                    x_pp_mm: x,
                    value: x,
                    why: "amplitudes must be finite and positive",
                });
            }
        }
        let mut sorted = self.x_pp_mm.clone();
        sorted.sort_by(f64::total_cmp);
        if sorted.windows(2).any(|w| w[0] == w[1]) {
            return Err(TableError::Invalid {
                path: path.into(),
                message: "`x_pp_mm` lists an amplitude twice: give each amplitude once".into(),
            });
        }
        match (self.mount, &self.c_de_n_s_per_m) {
            (MountKind::FreeDecoupler, None) => {
                return Err(TableError::Invalid {
                    path: path.into(),
                    message: "a free-decoupler table needs `c_de_n_s_per_m` (decoupler damping, N s/m)".into(),
                })
            }
            (MountKind::InertiaTrack, Some(_)) => return Err(TableError::Invalid {
                path: path.into(),
                message:
                    "`c_de_n_s_per_m` belongs to a free-decoupler table: set `mount = \"free-decoupler\"` or remove it"
                        .into(),
            }),
            _ => {}
        }
        for (field, values) in self.columns() {
            if values.len() != n {
                return Err(TableError::Ragged {
                    path: path.into(),
                    field: field.into(),
                    got: values.len(),
                    expected: n,
                });
            }
            for (column, &value) in values.iter().enumerate() {
                if !value.is_finite() || value <= 0.0 {
                    return Err(TableError::NonPhysical {
                        path: path.into(),
                        field: field.into(),
                        column: column + 1,
                        x_pp_mm: self.x_pp_mm[column],
                        value,
                        why: "stiffness, damping and mass must be finite and positive",
                    });
                }
            }
        }
        Ok(())
    }
}

/// The shipped tables, compiled in so that the binary works from any folder.
pub fn paper_table(kind: MountKind) -> MountTable {
    let (text, path) = match kind {
        MountKind::InertiaTrack => (include_str!("../../data/inertia_track.toml"), "data/inertia_track.toml"),
        MountKind::FreeDecoupler => (include_str!("../../data/free_decoupler.toml"), "data/free_decoupler.toml"),
    };
    MountTable::from_toml_str(text, path).expect("shipped tables are valid")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_tables_parse() {
        let t = paper_table(MountKind::InertiaTrack);
        assert_eq!(t.x_pp_mm.len(), 7);
        assert_eq!(t.k_u_n_per_mm[0], 726.0);
        let f = paper_table(MountKind::FreeDecoupler);
        assert_eq!(f.c_de_n_s_per_m.as_ref().unwrap()[4], 8257.0);
    }

    #[test]
    fn errors_name_the_field_and_column() {
        let text = include_str!("../../data/inertia_track.toml").replace("[528,", "[-528,");
        let err = MountTable::from_toml_str(&text, "t.toml").unwrap_err().to_string();
        assert!(err.contains("k_r_n_per_mm") && err.contains("column 1") && err.contains("t.toml"), "{err}");
        let text = include_str!("../../data/inertia_track.toml").replace("46.3]", "]");
        let err = MountTable::from_toml_str(&text, "t.toml").unwrap_err().to_string();
        assert!(err.contains("m_ie_kg") && err.contains("6 values"), "{err}");
        let text = include_str!("../../data/inertia_track.toml").replace("mount =", "colour = 1\nmount =");
        let err = MountTable::from_toml_str(&text, "t.toml").unwrap_err().to_string();
        assert!(err.contains("colour"), "{err}");
    }
}
