//! `estimate` from one request: the measured spectra read and checked, the quasi-linear
//! parameters estimated per amplitude and fitted by polynomials in `X`, the parameter table as
//! TOML (the format of Tables 1 and 3), the JSON summary and the fit figure
//! ([`super::estimate_figure`]). Writing them is the caller's. The estimate itself is the
//! call's result; the parts after it are each a result of their own, so that the caller reports
//! the estimate first and then each part in order, stopping at the first that failed.

use super::estimate_figure::{fit_figure, FitFigure};
use super::inputs::{chain, AppError, ErrorKind};
use crate::estimate::{estimate as estimate_spectra, Estimate, Spectra};
use crate::model::table::MountKind;
use std::path::{Path, PathBuf};

/// Everything one estimate is asked for.
#[derive(Clone, Debug)]
pub struct EstimateRequest {
    /// The measured spectra (CSV).
    pub spectra: PathBuf,
    pub mount: MountKind,
    /// The polynomials' order [default: 3 for the inertia track, 2 for the free decoupler].
    pub order: Option<usize>,
    /// The parameter table [default: next to the spectra, `<name>.params.toml`].
    pub out: Option<PathBuf>,
    /// The JSON summary, where asked for (the table's header names it).
    pub json: Option<PathBuf>,
    /// The fit figure's folder [default: next to the table, `<name>_fit/`].
    pub figures: Option<PathBuf>,
}

impl EstimateRequest {
    pub fn order(&self) -> usize {
        self.order.unwrap_or(match self.mount {
            MountKind::InertiaTrack => 3,
            MountKind::FreeDecoupler => 2,
        })
    }

    /// Where the parameter table goes.
    pub fn table_path(&self) -> PathBuf {
        self.out.clone().unwrap_or_else(|| default_table_path(&self.spectra))
    }

    /// Where the fit figure goes.
    pub fn figures_dir(&self) -> PathBuf {
        self.figures.clone().unwrap_or_else(|| default_figures_dir(&self.table_path()))
    }
}

/// `dir/name.params.toml` (or `dir/name.toml`) -> `dir/name_fit/`.
pub fn default_figures_dir(table: &Path) -> PathBuf {
    let stem = table.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "estimate".into());
    let stem = stem.strip_suffix(".params").unwrap_or(&stem).to_string();
    table.with_file_name(format!("{stem}_fit"))
}

/// `dir/name.csv` -> `dir/name.params.toml`.
pub fn default_table_path(spectra: &Path) -> PathBuf {
    let stem = spectra.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "spectra".into());
    spectra.with_file_name(format!("{stem}.params.toml"))
}

/// One estimate, done.
pub struct EstimateOutcome {
    pub estimate: Estimate,
    /// The parameter table as TOML, with a header saying where it comes from; or why the
    /// estimated table is not a valid one.
    pub table_toml: Result<String, AppError>,
    /// The JSON summary as text, where asked for.
    pub json: Option<Result<String, AppError>>,
    /// The fit figure and the model's misfits.
    pub fit: Result<FitFigure, AppError>,
}

/// One estimate as `request` asks: the spectra read, the parameters estimated and every part
/// made (see [`EstimateOutcome`]).
pub fn estimate(request: &EstimateRequest) -> Result<EstimateOutcome, AppError> {
    let path = request.spectra.display().to_string();
    let text = std::fs::read_to_string(&request.spectra)
        .map_err(|e| AppError::bad_input(format!("reading spectra {path}: {}", chain(&e))))?;
    let bad = |e: &dyn std::error::Error| AppError::from_error(ErrorKind::BadInput, e);
    let spectra = Spectra::from_csv_str(&text, &path).map_err(|e| bad(&e))?;
    let est = estimate_spectra(&spectra, request.mount, request.order()).map_err(|e| bad(&e))?;
    let table_toml = table_toml(&est, request, &path);
    let json = request.json.as_ref().map(|_| summary_json(&est));
    let fit = fit_figure(&spectra, &est).map_err(|e| bad(&e));
    Ok(EstimateOutcome { estimate: est, table_toml, json, fit })
}

/// The estimated table, validated, as TOML under a header naming the spectra and the summary.
fn table_toml(est: &Estimate, request: &EstimateRequest, spectra: &str) -> Result<String, AppError> {
    let table = est.to_table();
    table
        .validate(&request.table_path().display().to_string())
        .map_err(|e| AppError::from_error(ErrorKind::Failed, &e))?;
    Ok(format!(
        "# Quasi-linear {} mount parameters estimated by `mountfrf estimate` from {spectra}.\n\
         # One column per amplitude; units in the key names (N/mm, N s/m, kg; mm p-p).\n\
         # Per-amplitude confidence, residuals and the order-{} polynomial fits are in the report{}.\n{}",
        est.mount.label(),
        est.order,
        request.json.as_ref().map(|j| format!(" and {}", j.display())).unwrap_or_default(),
        table.to_toml_string()
    ))
}

/// The estimate as pretty JSON, with unit keys beside the bare ones.
fn summary_json(est: &Estimate) -> Result<String, AppError> {
    let failed =
        |e: serde_json::Error| AppError::new(ErrorKind::Failed, format!("serialising the estimate: {}", chain(&e)));
    let value = with_unit_keys(serde_json::to_value(est).map_err(failed)?);
    Ok(serde_json::to_string_pretty(&value).map_err(failed)? + "\n")
}

/// Beside each parameter of `amplitudes[]` (and its `std_error`, `ci95`) the same value under a
/// key with its unit (`k_r_n_per_mm`, `c_r_n_s_per_m`, `m_ie_kg` ...), from the JSON's `units`;
/// the bare keys stay for scripts that read them (deprecated in the README).
fn with_unit_keys(mut v: serde_json::Value) -> serde_json::Value {
    let suffix = |unit: &str| unit.to_lowercase().replace('/', "_per_").replace(' ', "_");
    let units: Vec<(String, String)> = v["units"]
        .as_object()
        .map(|u| u.iter().filter_map(|(k, u)| Some((k.clone(), format!("{k}_{}", suffix(u.as_str()?))))).collect())
        .unwrap_or_default();
    let add = |m: &mut serde_json::Map<String, serde_json::Value>| {
        for (key, with_unit) in &units {
            if let Some(x) = m.get(key).cloned() {
                m.insert(with_unit.clone(), x);
            }
        }
    };
    for a in v["amplitudes"].as_array_mut().into_iter().flatten() {
        if let Some(m) = a.as_object_mut() {
            add(m);
            for part in ["std_error", "ci95"] {
                if let Some(p) = m.get_mut(part).and_then(|p| p.as_object_mut()) {
                    add(p);
                }
            }
        }
    }
    v
}
