//! A study as plain data for every sink: the family of mount-amplitude curves, each with its
//! position along the parameter (for the colour), and every case's maxima against the varied
//! value, one series per mode (and per combination of the other varied fields of a grid).

use crate::analysis::study::{Study, StudyResult};
use crate::analysis::{backbone_direct, linear_modes_hz};
use crate::model::system::System;
use serde::Serialize;

/// One case's curve.
#[derive(Clone, Debug, Serialize)]
pub struct StudyCurve {
    pub index: usize,
    /// The value of the colour parameter (the first varied field).
    pub value: f64,
    /// Position along the colour bar, 0 to 1 (log-spaced values on a log scale).
    pub t: f64,
    /// `X` (mm p-p) against frequency (Hz), in pieces that run one way in frequency.
    pub pieces: Vec<Vec<[f64; 2]>>,
    /// Maxima of `X`: `[freq_hz, x_pp_mm]`.
    pub maxima: Vec<[f64; 2]>,
    /// `m_e_kg = 120, k_c_n_per_m = 20000`
    pub label: String,
    /// The other varied fields of a grid (as [`MaximaSeries::others`]), empty for one field:
    /// curves of one colour told apart by their dash pattern.
    pub others: String,
    /// The case's backbones (`dG/dw = 0`), one `[freq_hz, x_pp_mm]` strip per mode, where
    /// [`StudyFigure::add_backbones`] computed them.
    pub backbones: Vec<Vec<[f64; 2]>>,
}

/// Maxima of one mode against the parameter: `[value, freq_hz, x_pp_mm]`.
#[derive(Clone, Debug, Serialize)]
pub struct MaximaSeries {
    pub mode: Option<usize>,
    /// The other varied fields of a grid (`k_c_n_per_m = 20000`), empty for one field.
    pub others: String,
    /// `others` as a reader reads it (`inertia = 11 kg m²`).
    pub others_label: String,
    pub points: Vec<[f64; 3]>,
}

#[derive(Clone, Debug, Serialize)]
pub struct StudyFigure {
    pub id: String,
    pub title: String,
    /// The colour and abscissa parameter: the first varied field.
    pub parameter: String,
    /// The parameter as an axis title: [`field_label`] (`engine mass (kg)`).
    pub parameter_label: String,
    pub value_range: [f64; 2],
    /// The values are log-spaced (colour bar and abscissa on a log scale).
    pub log: bool,
    pub freq_range_hz: [f64; 2],
    pub x_range_pp_mm: [f64; 2],
    pub curves: Vec<StudyCurve>,
    pub maxima: Vec<MaximaSeries>,
}

impl StudyFigure {
    /// The figure of a solved study; `title` names the model.
    pub fn new(id: &str, title: &str, r: &StudyResult) -> StudyFigure {
        let first = &r.vary[0];
        let (lo, hi) = first.values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, &v| (a.0.min(v), a.1.max(v)));
        let log = lo > 0.0 && first.values.len() > 2 && is_log_spaced(&first.values);
        let t_of = |v: f64| {
            if hi <= lo {
                0.5
            } else if log {
                (v / lo).ln() / (hi / lo).ln()
            } else {
                (v - lo) / (hi - lo)
            }
        };
        let mut curves = Vec::new();
        let mut maxima: Vec<MaximaSeries> = Vec::new();
        let (mut f_lo, mut f_hi, mut x_hi) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
        for c in r.cases.iter().filter(|c| c.error.is_none()) {
            let value = c.values.get(&first.name).and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
            for p in &c.curve {
                (f_lo, f_hi, x_hi) = (f_lo.min(p[0]), f_hi.max(p[0]), x_hi.max(p[1]));
            }
            let label: Vec<String> = c.values.iter().map(|(k, v)| format!("{k} = {v}")).collect();
            let others: Vec<String> =
                c.values.iter().filter(|(k, _)| **k != first.name).map(|(k, v)| format!("{k} = {v}")).collect();
            let others = others.join(", ");
            let others_label: Vec<String> = c
                .values
                .iter()
                .filter(|(k, _)| **k != first.name)
                .map(|(k, v)| field_value_label(k, v.as_f64().unwrap_or(f64::NAN)))
                .collect();
            let others_label = others_label.join(", ");
            curves.push(StudyCurve {
                index: c.index,
                value,
                t: t_of(value),
                pieces: super::monotone_pieces(&c.curve),
                maxima: c.maxima.iter().map(|m| [m.freq_hz, m.x_pp_mm]).collect(),
                label: label.join(", "),
                others: others.clone(),
                backbones: Vec::new(),
            });
            for m in &c.maxima {
                let point = [value, m.freq_hz, m.x_pp_mm];
                match maxima.iter_mut().find(|s| s.mode == m.mode && s.others == others) {
                    Some(s) => s.points.push(point),
                    None => maxima.push(MaximaSeries {
                        mode: m.mode,
                        others: others.clone(),
                        others_label: others_label.clone(),
                        points: vec![point],
                    }),
                }
            }
        }
        maxima.sort_by(|a, b| a.mode.cmp(&b.mode).then(a.others.cmp(&b.others)));
        StudyFigure {
            id: id.to_string(),
            title: title.to_string(),
            parameter: first.name.clone(),
            parameter_label: field_label(&first.name),
            value_range: [lo, hi],
            log,
            freq_range_hz: if f_lo < f_hi { [f_lo, f_hi] } else { [0.0, 1.0] },
            x_range_pp_mm: [0.0, if x_hi > 0.0 { x_hi * 1.05 } else { 1.0 }],
            curves,
            maxima,
        }
    }
}

impl StudyFigure {
    /// Computes every curve's backbones (`analysis::backbone_direct`, `count` amplitudes from 5 %
    /// of the case's largest `X` to it), in parallel: for the recording, which logs them per case.
    pub fn add_backbones(&mut self, study: &Study, count: usize) {
        let grid = study.grid();
        let band = (study.base.settings.freq_from_hz, study.base.settings.freq_to_hz);
        self.add_backbones_of(band, count, &|index| study.case_model(&grid[index]).ok().map(|(system, _)| system));
    }

    /// [`StudyFigure::add_backbones`] for the system of each case `index` as `system_of` gives it
    /// (`None`: no backbones for that case), over the band `(from_hz, to_hz)`.
    pub fn add_backbones_of(
        &mut self,
        band: (f64, f64),
        count: usize,
        system_of: &(dyn Fn(usize) -> Option<System> + Sync),
    ) {
        use rayon::prelude::*;
        let (f_lo, f_hi) = (band.0.min(band.1), band.0.max(band.1));
        self.curves.par_iter_mut().for_each(|c| {
            let Some(system) = system_of(c.index) else { return };
            let x_hi = c.pieces.iter().flatten().map(|p| p[1]).fold(0.0, f64::max) * 1e-3;
            if x_hi <= 0.0 {
                return;
            }
            let modes = linear_modes_hz(&system, system.data_range_pp_m.map_or(1e-3, |r| r.0));
            let points = backbone_direct(&system, 0.05 * x_hi, x_hi, count, f_lo, f_hi, &modes);
            let mut by_mode: Vec<(Option<usize>, Vec<[f64; 2]>)> = Vec::new();
            for p in points {
                match by_mode.iter_mut().find(|(m, _)| *m == p.mode) {
                    Some((_, v)) => v.push([p.freq_hz, p.x_pp_mm]),
                    None => by_mode.push((p.mode, vec![[p.freq_hz, p.x_pp_mm]])),
                }
            }
            c.backbones = by_mode.into_iter().map(|(_, v)| v).filter(|v| v.len() > 1).collect();
        });
    }
}

/// Equal ratios between neighbours (a `log:` range) rather than equal steps.
fn is_log_spaced(values: &[f64]) -> bool {
    let steps: Vec<f64> = values.windows(2).map(|w| w[1] - w[0]).collect();
    let ratios: Vec<f64> = values.windows(2).map(|w| w[1] / w[0]).collect();
    let spread = |v: &[f64]| {
        let (a, b) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, &x| (a.0.min(x), a.1.max(x)));
        (b - a).abs() / a.abs().max(1e-300)
    };
    spread(&ratios) < 1e-9 && spread(&steps) > 1e-6
}

/// A varied field as an axis title: the study's own fields by name (`m_e_kg` -> `engine mass
/// (kg)`), a model file's path by its last key with the unit its suffix names
/// (`body.engine.inertia_kg_m2` -> `inertia (kg m²)`); any other field as given (`k_u.a1`).
pub fn field_label(name: &str) -> String {
    let known = match name {
        "m_e_kg" => "engine mass (kg)",
        "m_c_kg" => "chassis mass (kg)",
        "k_c_n_per_m" => "chassis stiffness (N/m)",
        "c_c_n_s_per_m" => "chassis damping (N s/m)",
        "x_max_pp_mm" => "X_max (mm p-p)",
        "force_n" => "force (N)",
        _ => "",
    };
    if !known.is_empty() {
        return known.to_string();
    }
    match name_and_unit(name) {
        Some((stem, unit)) => format!("{stem} ({unit})"),
        None => name.to_string(),
    }
}

/// `name = value unit` for a legend (`inertia = 11 kg m²`, `engine mass = 120 kg`).
pub fn field_value_label(name: &str, value: f64) -> String {
    let label = field_label(name);
    match label.strip_suffix(')').and_then(|l| l.rsplit_once(" (")) {
        Some((stem, "mm p-p")) => format!("{stem} = {value} mm p-p"),
        Some((stem, unit)) => format!("{stem} = {value} {unit}"),
        None => format!("{label} = {value}"),
    }
}

/// The last key of a model-file path and the unit of its suffix (`mass_kg` -> `mass`, `kg`).
fn name_and_unit(path: &str) -> Option<(String, &'static str)> {
    const UNITS: [(&str, &str); 5] =
        [("_n_s_per_m", "N s/m"), ("_n_per_m", "N/m"), ("_kg_m2", "kg m²"), ("_kg", "kg"), ("_m", "m")];
    let last = path.rsplit('.').next().unwrap_or(path);
    let last = last.split('[').next().unwrap_or(last);
    UNITS.iter().find_map(|(suffix, unit)| {
        let stem = last.strip_suffix(suffix).filter(|s| !s.is_empty())?;
        Some((stem.replace('_', " "), *unit))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_read_with_their_units() {
        assert_eq!(field_label("m_e_kg"), "engine mass (kg)");
        assert_eq!(field_label("k_c_n_per_m"), "chassis stiffness (N/m)");
        assert_eq!(field_label("body.engine.mass_kg"), "mass (kg)");
        assert_eq!(field_label("body.engine.inertia_kg_m2"), "inertia (kg m²)");
        assert_eq!(field_label("spring[0].k_n_per_m"), "k (N/m)");
        assert_eq!(field_label("damper[1].c_n_s_per_m"), "c (N s/m)");
        assert_eq!(field_label("mount.front.offset_m"), "offset (m)");
        assert_eq!(field_label("k_u.a1"), "k_u.a1");
        assert_eq!(field_value_label("body.engine.inertia_kg_m2", 11.0), "inertia = 11 kg m²");
        assert_eq!(field_value_label("k_u.a1", -3.0), "k_u.a1 = -3");
    }
}
