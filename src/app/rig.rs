//! `compare` and `calibrate` from one request each: a model file and its forcing against a
//! rig's record, the stepped-sine prediction compared in dB; or named fields of the file fitted
//! to the record, with the comparison at the fit and the file written back with the fitted
//! values. Every input and output path is checked before anything is computed.

use super::inputs::{check_output, model_inputs, AppError, ErrorKind};
use super::rig_record::{read_record, ModelFields, RigForcing};
use crate::analysis::rig::calibrate::IterationRecord;
use crate::analysis::rig::calibrate::{calibrate, CalibrationResult, CalibrationSettings, FreeParameter};
use crate::analysis::rig::compare::{compare, Comparison};
use crate::analysis::rig::predict::predict;
use crate::analysis::rig::RigRecord;
use crate::model::file::Model;
use std::path::PathBuf;

/// A model file, its forcing, the record and the files written: what `compare` and
/// `calibrate` share.
#[derive(Clone, Debug)]
pub struct RigRequest {
    pub model: PathBuf,
    pub target_mount: Option<String>,
    /// `--force-scale` (on the file's forces) or `--force` (N 0-p of the first force).
    pub force_scale: Option<f64>,
    pub force_n: Option<f64>,
    /// `--measured`: the rig's record (CSV).
    pub measured: PathBuf,
    pub json: Option<PathBuf>,
    pub save: Option<PathBuf>,
}

/// What a rig request loads.
pub struct Loaded {
    pub fields: ModelFields,
    pub model: Model,
    pub force_n: f64,
    pub record: RigRecord,
}

impl Loaded {
    /// `SYSTEM against RECORD`: the title of the figure and the recording.
    pub fn title(&self) -> String {
        format!("{} against {}", self.model.system.name, self.record.path)
    }
}

/// The model file, its forcing and the record, all checked, and the output paths checked
/// before anything is computed.
pub fn load(request: &RigRequest) -> Result<Loaded, AppError> {
    let forcing = match (request.force_scale, request.force_n) {
        (Some(s), _) if s.is_finite() && s > 0.0 => RigForcing::Scale(s),
        (Some(s), _) => return Err(AppError::bad_input(format!("--force-scale {s}: give a positive factor"))),
        (_, Some(f)) if f.is_finite() && f > 0.0 => RigForcing::ForceN(f),
        (_, f) => return Err(AppError::bad_input(format!("--force {f:?}: give a positive force in N"))),
    };
    let bad = |e: &dyn std::error::Error| AppError::from_error(ErrorKind::BadInput, e);
    let fields = ModelFields::read(&request.model, request.target_mount.as_deref(), forcing).map_err(|e| bad(&e))?;
    let model = fields.model().map_err(|e| bad(&e))?;
    let record = read_record(&request.measured, &model.system).map_err(|e| bad(&e))?;
    let inputs = inputs_of(request);
    if let Some(json) = &request.json {
        check_output("--json", json, &inputs)?;
    }
    if let Some(save) = &request.save {
        check_output("--save", save, &inputs)?;
    }
    let force_n = forcing.force_n(&model);
    Ok(Loaded { fields, model, force_n, record })
}

/// The files a rig request reads, each with what it is.
fn inputs_of(request: &RigRequest) -> Vec<(PathBuf, String)> {
    let mut inputs = model_inputs(&request.model);
    inputs.push((request.measured.clone(), "the record of --measured".into()));
    inputs
}

/// `compare`, done.
pub struct CompareOutcome {
    pub loaded: Loaded,
    pub comparison: Comparison,
    pub elapsed: std::time::Duration,
    /// The model, the record and the comparison, as the JSON file holds them.
    pub document: serde_json::Value,
}

/// The model's stepped-sine response against the record.
pub fn compare_rig(request: &RigRequest) -> Result<CompareOutcome, AppError> {
    let loaded = load(request)?;
    let started = std::time::Instant::now();
    let system = &loaded.model.system;
    let prediction =
        predict(system, loaded.force_n, &loaded.record).map_err(|e| AppError::from_error(ErrorKind::Failed, &e))?;
    let comparison = compare(system, &loaded.record, &prediction);
    let elapsed = started.elapsed();
    let document = serde_json::json!({
        "model": request.model.display().to_string(),
        "measured": loaded.record.path,
        "comparison": comparison,
    });
    Ok(CompareOutcome { loaded, comparison, elapsed, document })
}

/// Everything a calibration is asked for.
#[derive(Clone, Debug)]
pub struct CalibrateRequest {
    pub rig: RigRequest,
    /// `--free PATH[=LO:HI]`, once per parameter.
    pub free: Vec<String>,
    /// Write the model file with the fitted values here.
    pub out_model: Option<PathBuf>,
    pub max_iterations: usize,
    pub huber_db: f64,
    /// Asked before every trial step: `true` stops the fit, keeping the best point (Ctrl-C).
    pub interrupt: Option<fn() -> bool>,
}

/// What the caller sees while a calibration runs.
pub trait CalibrationWatch {
    /// Everything is loaded and checked; the fit starts.
    fn started(&mut self, loaded: &Loaded, free: &[FreeParameter]) -> Result<(), AppError>;
    /// An iteration is done; `false` stops the fit.
    fn iteration(&mut self, it: &IterationRecord) -> bool;
}

/// `calibrate`, done.
pub struct CalibrateOutcome {
    pub loaded: Loaded,
    pub free: Vec<FreeParameter>,
    pub result: CalibrationResult,
    pub comparison: Comparison,
    pub elapsed: std::time::Duration,
    pub interrupted: bool,
    /// The summary, the calibration and the comparison, as the JSON file holds them.
    pub document: serde_json::Value,
    /// The model file with the fitted values and a comment line saying so on top, where
    /// `--out-model` asks for it.
    pub model_text: Option<String>,
}

/// The calibration of the request's free fields on the record, and the comparison at the fit.
pub fn calibrate_rig(
    request: &CalibrateRequest,
    watch: &mut dyn CalibrationWatch,
) -> Result<CalibrateOutcome, AppError> {
    let loaded = load(&request.rig)?;
    let free = checked_free(request, &loaded)?;
    let settings = CalibrationSettings {
        max_iterations: request.max_iterations,
        huber_db: request.huber_db,
        interrupt: request.interrupt,
        ..Default::default()
    };
    let fields = &loaded.fields;
    let build = |values: &[f64]| fields.build(&free, values);
    watch.started(&loaded, &free)?;
    let started = std::time::Instant::now();
    let result = calibrate(&loaded.record, &free, &build, &settings, &mut |it| watch.iteration(it))
        .map_err(|e| AppError::from_error(ErrorKind::BadInput, &e))?;
    let elapsed = started.elapsed();
    let interrupted = request.interrupt.is_some_and(|stop| stop());
    let values: Vec<f64> = result.parameters.iter().map(|p| p.value).collect();
    let (system, force) = fields.build(&free, &values).map_err(|e| AppError::new(ErrorKind::Failed, e))?;
    let prediction = match result.prediction.clone() {
        Some(p) => p,
        None => predict(&system, force, &loaded.record).map_err(|e| AppError::from_error(ErrorKind::Failed, &e))?,
    };
    let comparison = compare(&system, &loaded.record, &prediction);
    let document = serde_json::json!({
        "model": request.rig.model.display().to_string(),
        "measured": loaded.record.path,
        "parameters": result.parameters,
        "correlation": result.correlation,
        "residual_rms_db": result.residual_rms_db,
        "iterations": result.iterations,
        "converged": result.converged,
        "interrupted": interrupted,
        "seconds": elapsed.as_secs_f64(),
        "calibration": result,
        "comparison": comparison,
    });
    let model_text = match &request.out_model {
        Some(_) => Some(fitted_model_text(&loaded, &free, &result)?),
        None => None,
    };
    Ok(CalibrateOutcome { loaded, free, result, comparison, elapsed, interrupted, document, model_text })
}

/// `--free` (each path once), `--huber-db`, `--max-iterations` and `--out-model`, checked.
fn checked_free(request: &CalibrateRequest, loaded: &Loaded) -> Result<Vec<FreeParameter>, AppError> {
    let mut free: Vec<FreeParameter> = Vec::new();
    for spec in &request.free {
        let f = loaded.fields.free(spec).map_err(AppError::bad_input)?;
        if free.iter().any(|g| g.path == f.path) {
            return Err(AppError::bad_input(format!("--free {spec}: {} is free twice", f.path)));
        }
        free.push(f);
    }
    if !(request.huber_db > 0.0) || request.max_iterations == 0 {
        return Err(AppError::bad_input("--huber-db must be positive and --max-iterations at least 1"));
    }
    if let Some(out) = &request.out_model {
        check_output("--out-model", out, &inputs_of(&request.rig))?;
    }
    Ok(free)
}

/// The model file with the fitted values, a comment line saying so on top.
fn fitted_model_text(loaded: &Loaded, free: &[FreeParameter], result: &CalibrationResult) -> Result<String, AppError> {
    let values: Vec<f64> = result.parameters.iter().map(|p| p.value).collect();
    let text = loaded.fields.with_values(free, &values).map_err(|e| AppError::new(ErrorKind::Failed, e))?;
    let header = format!(
        "# Calibrated by `mountfrf calibrate` on {} ({} iterations, residual {:.4} dB RMS): {}\n",
        loaded.record.path,
        result.iterations,
        result.residual_rms_db,
        result.parameters.iter().map(|p| format!("{} = {:.6}", p.path, p.value)).collect::<Vec<_>>().join(", ")
    );
    Ok(header + &text)
}
