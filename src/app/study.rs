//! `study` from one request: a quarter-vehicle system or a model file varied over named fields,
//! every case solved like `sweep` on a pool of workers; and a scenario's `[study]`. The result
//! comes with its JSON document (the cases and the inputs), its figure and, where a recording
//! is asked for, the figure with its backbones.

use super::inputs::{check_band_hz, check_output, forcing_of, load_table, model_inputs, quarter_inputs, table_input};
use super::inputs::{AppError, ErrorKind, QuarterInputs, QuarterRequest, SystemRequest};
use super::model_study::{ModelForcing, ModelStudy};
use super::scenario::Scenario;
use crate::analysis::report::Forcing;
use crate::analysis::study::{Check, Study, StudyBase, StudyResult, Vary};
use crate::figure::study::StudyFigure;
use crate::model::mount::QuasiLinearMount;
use crate::model::system::{Bodies, ForceOn, SystemKind};
use crate::model::table::MountKind;
use crate::solve::continuation::ContinuationSettings;
use std::path::{Path, PathBuf};

/// Everything one study is asked for. The flags' names appear in the errors, as the user gave them.
#[derive(Clone, Debug)]
pub struct StudyRequest {
    pub system: SystemRequest,
    /// `--x-max`, mm p-p, or `--force`, N 0-p (or the model's `force_scale`).
    pub x_max_pp_mm: Option<f64>,
    pub force_n: Option<f64>,
    pub band_hz: (f64, f64),
    /// The `--vary FIELD=VALUES` texts, in order (several make a grid).
    pub vary: Vec<String>,
    pub check: Check,
    /// Worker threads (None: all cores).
    pub threads: Option<usize>,
    /// The files that will be written, checked before any case is solved: `--json`, and the
    /// folder of `--figures` (made now) with `study.svg` and `study.png`.
    pub json: Option<PathBuf>,
    pub figures: Option<PathBuf>,
    /// A recording is asked for: the figure gets its backbones.
    pub recording: bool,
}

/// What the caller sees while the cases are solved (from the workers: hence `Sync`).
pub trait StudyWatch: Sync {
    /// The study has `cases` cases and starts.
    fn started(&self, cases: usize);
    /// `done` cases are solved.
    fn done(&self, done: usize);
    /// Whether to stop starting cases (Ctrl-C).
    fn cancelled(&self) -> bool;
    /// The study ended with `solved` cases solved.
    fn finished(&self, solved: usize);
}

/// One study, done.
pub struct StudyOutcome {
    pub result: StudyResult,
    /// The heading of the table of cases (the table's or the model file's name).
    pub heading: String,
    pub vary: Vec<Vary>,
    /// The cases and the inputs, as the JSON file holds them.
    pub document: serde_json::Value,
    pub figure: StudyFigure,
    /// The figure with the backbones of its cases, where a recording was asked for.
    pub recording_figure: Option<StudyFigure>,
}

/// One study as `request` asks, watched by `watch`.
pub fn study(request: &StudyRequest, watch: &dyn StudyWatch) -> Result<StudyOutcome, AppError> {
    match &request.system {
        SystemRequest::Quarter(q) => quarter_study(request, q, watch),
        SystemRequest::Model { path, target_mount, force_scale } => {
            model_study(request, (path, target_mount.as_deref(), *force_scale), watch)
        }
    }
}

/// The settings of every case.
fn settings_of(band_hz: (f64, f64)) -> ContinuationSettings {
    ContinuationSettings { freq_from_hz: band_hz.0, freq_to_hz: band_hz.1, ..Default::default() }
}

/// The study of a quarter-vehicle system, checked; errors name the flag and value.
fn build_quarter(request: &StudyRequest, q: &QuarterRequest) -> Result<Study, AppError> {
    let QuarterInputs { table, table_name, forcing, .. } =
        quarter_inputs(q, request.band_hz, request.x_max_pp_mm, request.force_n)?;
    let vary = request
        .vary
        .iter()
        .map(|v| Vary::parse(v).map_err(|e| AppError::bad_input(format!("--vary {e}"))))
        .collect::<Result<Vec<_>, _>>()?;
    let base = StudyBase {
        system: q.kind,
        table,
        table_name,
        order: q.order,
        force_on: q.force_on,
        bodies: Bodies::default(),
        forcing,
        settings: settings_of(request.band_hz),
        check: request.check,
    };
    Study::new(base, vary).map_err(|e| AppError::bad_input(format!("--vary {e}")))
}

fn quarter_study(request: &StudyRequest, q: &QuarterRequest, watch: &dyn StudyWatch) -> Result<StudyOutcome, AppError> {
    let study = build_quarter(request, q)?;
    check_output_paths(request, &table_input(q.table.as_deref()))?;
    let result = run_on_pool(request, study.len(), watch, &|progress, cancelled| study.run_until(progress, cancelled))?;
    let mut document = serde_json::to_value(&result).map_err(|e| AppError::new(ErrorKind::Failed, e.to_string()))?;
    document["inputs"] = inputs_of(request, q, &study);
    let figure = StudyFigure::new("study", &format!("Study: {}", study.base.table_name), &result);
    let figure = StudyFigure { title: title_of(&study), ..figure };
    let recording_figure = request.recording.then(|| {
        let mut fig = figure.clone();
        fig.add_backbones(&study, 40);
        fig
    });
    Ok(StudyOutcome {
        heading: study.base.table_name.clone(),
        vary: study.vary,
        result,
        document,
        figure,
        recording_figure,
    })
}

/// The study of a model file, checked; errors name the flag, the field and the file.
fn build_model(
    request: &StudyRequest,
    path: &Path,
    target: Option<&str>,
    force_scale: Option<f64>,
) -> Result<ModelStudy, AppError> {
    check_band_hz(request.band_hz.0, request.band_hz.1)?;
    let forcing = match force_scale {
        Some(s) if s.is_finite() && s > 0.0 => ModelForcing::Scale(s),
        Some(s) => return Err(AppError::bad_input(format!("--force-scale {s}: give a positive factor"))),
        None => ModelForcing::from(forcing_of(request.x_max_pp_mm, request.force_n)?),
    };
    let settings = settings_of(request.band_hz);
    ModelStudy::new(path, target, forcing, &request.vary, settings, request.check).map_err(|e| {
        // Errors of an entry start with the entry; the others are the file's own.
        AppError::bad_input(format!("{}{e}", if e.starts_with('`') { "--vary " } else { "" }))
    })
}

fn model_study(
    request: &StudyRequest,
    (path, target, force_scale): (&Path, Option<&str>, Option<f64>),
    watch: &dyn StudyWatch,
) -> Result<StudyOutcome, AppError> {
    let study = build_model(request, path, target, force_scale)?;
    check_output_paths(request, &model_inputs(path))?;
    let result = run_on_pool(request, study.len(), watch, &|progress, cancelled| study.run_until(progress, cancelled))?;
    let mut document = serde_json::to_value(&result).map_err(|e| AppError::new(ErrorKind::Failed, e.to_string()))?;
    document["inputs"] = serde_json::json!({
        "model": path.display().to_string(),
        "target_mount": target,
        "x_max_pp_mm": request.x_max_pp_mm,
        "force_n": request.force_n,
        "force_scale": force_scale,
        "from_hz": request.band_hz.0,
        "to_hz": request.band_hz.1,
        "vary": request.vary,
        "check": study.check,
    });
    let figure = StudyFigure::new("study", &model_title_of(path, &study), &result);
    let recording_figure = request.recording.then(|| {
        let grid = crate::analysis::study::grid_of(&study.vary);
        // Backbones come from the level function: one mount only.
        let system_of = |index: usize| study.case_model(&grid[index]).ok().map(|m| m.0).filter(|s| !s.is_multi_mount());
        let mut fig = figure.clone();
        fig.add_backbones_of(request.band_hz, 40, &system_of);
        fig
    });
    let heading = path.display().to_string();
    Ok(StudyOutcome { heading, vary: study.vary.clone(), result, document, figure, recording_figure })
}

/// The solver's cases run on a pool of `threads` workers, watched.
type Runner<'a> = dyn Fn(&(dyn Fn(usize) + Sync), &(dyn Fn() -> bool + Sync)) -> StudyResult + Sync + 'a;

/// `run` on the request's pool of workers, its progress and Ctrl-C through `watch`.
fn run_on_pool(
    request: &StudyRequest,
    cases: usize,
    watch: &dyn StudyWatch,
    run: &Runner,
) -> Result<StudyResult, AppError> {
    if request.threads == Some(0) {
        return Err(AppError::bad_input("--threads 0: give at least one thread"));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(request.threads.unwrap_or(0))
        .build()
        .map_err(|e| AppError::new(ErrorKind::Failed, format!("cannot start the worker threads: {e}")))?;
    Ok(pool.install(|| run_watched(cases, watch, run)))
}

/// `--json` and the files `--figures` will hold, before any case is solved: none an input, each
/// writable (the folder is made now).
fn check_output_paths(request: &StudyRequest, inputs: &[(PathBuf, String)]) -> Result<(), AppError> {
    if let Some(json) = &request.json {
        check_output("--json", json, inputs)?;
    }
    if let Some(dir) = &request.figures {
        std::fs::create_dir_all(dir)
            .map_err(|e| AppError::bad_input(format!("--figures {}: cannot create the folder: {e}", dir.display())))?;
        for name in ["study.svg", "study.png"] {
            check_output("--figures", &dir.join(name), inputs)?;
        }
    }
    Ok(())
}

/// `powertrain_bounce_pitch.toml, X_max = 1 mm p-p at mount `front`: mass 150 to 210 kg (4
/// values) x inertia 7 to 11 kg m² (2 values)`
fn model_title_of(path: &Path, study: &ModelStudy) -> String {
    let name = path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned());
    let target = study.target.clone().or_else(|| {
        super::model_file::load_model(path, None).ok().and_then(|m| m.mounts.first().map(|m| m.name.clone()))
    });
    let at = |lead: &str| target.as_ref().map_or(String::new(), |t| format!("{lead} mount `{t}`"));
    let forcing = match study.forcing {
        ModelForcing::Scale(s) => format!("forces x {s}{}", at(", X at")),
        ModelForcing::ForceN(f) => format!("F = {f} N{}", at(", X at")),
        ModelForcing::XMaxPpMm(x) => format!("X_max = {x} mm p-p{}", at(" at")),
    };
    format!("{name}, {forcing}: {}", varied_text(&study.vary))
}

/// `engine mass 100 to 160 kg (7 values) x ...`: each varied field by its label.
fn varied_text(vary: &[Vary]) -> String {
    let varied: Vec<String> = vary
        .iter()
        .map(|v| {
            let short = |x: f64| if x.abs() >= 1e5 { format!("{x:e}") } else { format!("{x}") };
            let (lo, hi) =
                (short(v.values.first().copied().unwrap_or(0.0)), short(v.values.last().copied().unwrap_or(0.0)));
            let label = crate::figure::study::field_label(&v.name);
            let (stem, unit) = match label.strip_suffix(')').and_then(|l| l.rsplit_once(" (")) {
                Some((stem, unit)) => (stem.to_string(), format!(" {unit}")),
                None => (label, String::new()),
            };
            match v.values.len() {
                1 => format!("{stem} {lo}{unit}"),
                2 => format!("{stem} {lo}, {hi}{unit}"),
                n => format!("{stem} {lo} to {hi}{unit} ({n} values)"),
            }
        })
        .collect();
    varied.join(" x ")
}

/// `System B, inertia track n = 3, F = 200 N: engine mass 100 to 160 kg (7 values)`
fn title_of(study: &Study) -> String {
    let b = &study.base;
    let forcing = match b.forcing {
        Forcing::ForceN(f) => format!("F = {f} N"),
        Forcing::XMaxPpMm(x) => format!("X_max = {x} mm p-p"),
    };
    let (system, mount) = (b.system, b.table.mount.label());
    format!(
        "System {system:?}, {mount} n = {}, {forcing}, force on {}: {}",
        b.order,
        b.force_on.label(),
        varied_text(&study.vary)
    )
}

/// What the study was asked, as `sweep`'s JSON writes `inputs`.
fn inputs_of(request: &StudyRequest, q: &QuarterRequest, study: &Study) -> serde_json::Value {
    serde_json::json!({
        "system": format!("{:?}", q.kind).to_lowercase(),
        "mount": study.base.table.mount.label(),
        "order": q.order,
        "force_on": study.base.force_on.label(),
        "x_max_pp_mm": request.x_max_pp_mm,
        "force_n": request.force_n,
        "from_hz": request.band_hz.0,
        "to_hz": request.band_hz.1,
        "table": study.base.table_name,
        "vary": request.vary,
        "check": study.base.check,
    })
}

/// A scenario's `[study]`: the study of the scenario's model (systems A and B, or a model file),
/// its figure with backbones (one mount), its JSON document (`inputs`: the scenario and study).
pub fn scenario_study(scenario: &Scenario, watch: &dyn StudyWatch) -> Result<StudyOutcome, AppError> {
    let st = scenario.study.as_ref().ok_or_else(|| AppError::bad_input("the scenario has no [study]"))?;
    let path = scenario.source.display().to_string();
    let vary_texts = st
        .vary
        .iter()
        .enumerate()
        .map(|(i, v)| v.as_vary_text().map_err(|e| AppError::bad_input(format!("{path}: study.vary[{i}]: {e}"))))
        .collect::<Result<Vec<_>, _>>()?;
    let settings = settings_of((scenario.band.from_hz, scenario.band.to_hz));
    let check = if st.check.as_deref() == Some("residual") { Check::Residual } else { Check::LevelSet };
    let mut outcome = match &scenario.model.file {
        Some(file) => scenario_model_study(scenario, &scenario.resolve(file), &vary_texts, settings, check, watch)?,
        None => scenario_system_study(scenario, &vary_texts, settings, check, watch)?,
    };
    outcome.document["inputs"] = serde_json::json!({ "scenario": path, "study": st });
    Ok(outcome)
}

/// A scenario study of system A or B (`[model] system`, `mount`, `table`, bodies).
fn scenario_system_study(
    scenario: &Scenario,
    vary_texts: &[String],
    settings: ContinuationSettings,
    check: Check,
    watch: &dyn StudyWatch,
) -> Result<StudyOutcome, AppError> {
    let st = scenario.study.as_ref().ok_or_else(|| AppError::bad_input("the scenario has no [study]"))?;
    let path = scenario.source.display().to_string();
    let bad = |field: &str, e: String| AppError::bad_input(format!("{path}: {field}: {e}"));
    let m = &scenario.model;
    let kind = m.mount.unwrap_or(MountKind::InertiaTrack);
    let order = m.order.unwrap_or(if kind == MountKind::InertiaTrack { 3 } else { 2 });
    let table_path = m.table.as_ref().map(|p| scenario.resolve(p));
    let (table, table_name) = load_table(kind, table_path.as_deref())?;
    QuasiLinearMount::from_table(&table, order, &table_name)
        .map_err(|e| AppError::from_error(ErrorKind::BadInput, &e))?;
    let vary = vary_texts
        .iter()
        .enumerate()
        .map(|(i, t)| Vary::parse(t).map_err(|e| bad(&format!("study.vary[{i}]"), e.to_string())))
        .collect::<Result<Vec<_>, _>>()?;
    let base = StudyBase {
        system: m.system.unwrap_or(SystemKind::A),
        table,
        table_name: table_name.clone(),
        order,
        force_on: m.force_on.unwrap_or(ForceOn::Engine),
        bodies: m.bodies(),
        forcing: st.forcing(),
        settings,
        check,
    };
    let study = Study::new(base, vary).map_err(|e| bad("study", e.to_string()))?;
    let result = run_watched(study.len(), watch, &|progress, cancelled| study.run_until(progress, cancelled));
    let mut figure =
        StudyFigure { title: scenario.title.clone(), ..StudyFigure::new(&scenario.id, &scenario.title, &result) };
    figure.add_backbones(&study, 40);
    let document = serde_json::to_value(&result).map_err(|e| AppError::new(ErrorKind::Failed, e.to_string()))?;
    Ok(StudyOutcome { result, heading: table_name, vary: study.vary, document, figure, recording_figure: None })
}

/// A scenario study of a model file (`[model] file`, `target_mount`): fields named by path.
fn scenario_model_study(
    scenario: &Scenario,
    file: &Path,
    vary_texts: &[String],
    settings: ContinuationSettings,
    check: Check,
    watch: &dyn StudyWatch,
) -> Result<StudyOutcome, AppError> {
    let st = scenario.study.as_ref().ok_or_else(|| AppError::bad_input("the scenario has no [study]"))?;
    let path = scenario.source.display().to_string();
    let forcing = ModelForcing::from(st.forcing());
    let target = scenario.model.target_mount.as_deref();
    let study = ModelStudy::new(file, target, forcing, vary_texts, settings, check)
        .map_err(|e| AppError::bad_input(format!("{path}: study: {e}")))?;
    let result = run_watched(study.len(), watch, &|progress, cancelled| study.run_until(progress, cancelled));
    let figure =
        StudyFigure { title: scenario.title.clone(), ..StudyFigure::new(&scenario.id, &scenario.title, &result) };
    let document = serde_json::to_value(&result).map_err(|e| AppError::new(ErrorKind::Failed, e.to_string()))?;
    let heading = file.display().to_string();
    Ok(StudyOutcome { result, heading, vary: study.vary.clone(), document, figure, recording_figure: None })
}

/// `run` on the current threads, its progress and Ctrl-C through `watch`.
fn run_watched(cases: usize, watch: &dyn StudyWatch, run: &Runner) -> StudyResult {
    watch.started(cases);
    let result = run(&|done| watch.done(done), &|| watch.cancelled());
    watch.finished(result.cases.len() - result.interrupted);
    result
}
