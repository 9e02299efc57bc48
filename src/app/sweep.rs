//! `sweep` from one request: a quarter-vehicle system of Fig. 1 or a model file, its force
//! (given, scaled, or found for a target `X_max`), the sweep with every check, the notes on the
//! data's range, a response quantity, the stepped sine on a rig's grid and the bootstrap of the
//! tables. Every input and every output path is checked before anything is computed; the
//! result is plain data for the terminal and the files.

use super::inputs::{check_band_hz, check_output, check_x_max, forcing_of, model_inputs, quarter_inputs, table_input};
use super::inputs::{AppError, ErrorKind, QuarterInputs, QuarterRequest, SystemRequest};
use crate::analysis::decoupling::{decoupling_table, DecouplingTable};
use crate::analysis::report::{analyse_watched, Case, CaseReport, Forcing};
use crate::analysis::response_quantity::{add_to_case, Quantity};
use crate::analysis::rig::grid::{grid_frequencies, stepped_on_grid};
use crate::analysis::uncertainty::{Bootstrap, UncertaintyReport};
use crate::analysis::watch::Watch;
use crate::analysis::{AnalysisError, ConvergenceRow};
use crate::model::file::Model;
use crate::model::mount::QuasiLinearMount;
use crate::model::system::{quarter_vehicle, Bodies, ForceOn, System, SystemKind};
use crate::model::table::MountTable;
use crate::solve::continuation::ContinuationSettings;
use std::path::{Path, PathBuf};

/// Everything one sweep is asked for. The flags' names appear in the errors, as the user gave them.
#[derive(Clone, Debug)]
pub struct SweepRequest {
    pub system: SystemRequest,
    /// `--x-max`, mm p-p (the force is solved for), or `--force`, N 0-p.
    pub x_max_pp_mm: Option<f64>,
    pub force_n: Option<f64>,
    /// `--from`, `--to`, Hz (a start above the end sweeps downward).
    pub band_hz: (f64, f64),
    /// The response quantity added to every point, and its maxima.
    pub quantity: Quantity,
    /// `--uncertainty N --seed S`: the parametric bootstrap of the tables.
    pub uncertainty: Option<(usize, u64)>,
    /// `--step-hz`: the stepped sine on the rig's grid.
    pub step_hz: Option<f64>,
    /// The files that will be written, checked before computing.
    pub json: Option<PathBuf>,
    pub csv: Option<PathBuf>,
    pub stepped_csv: Option<PathBuf>,
    /// A recording is asked for (`--save`, `--connect` or `--spawn`), and the file of `--save`.
    pub recording: bool,
    pub save: Option<PathBuf>,
    /// Notes the arguments give (a flag that changes nothing), added to the report's.
    pub notes: Vec<String>,
}

/// What the caller sees while a sweep runs: the solve's progress (and its Ctrl-C), the end of
/// the solve, and status lines.
pub trait SweepWatch: Watch {
    /// The case is solved (the progress ends; notes, the grid and bootstraps follow).
    fn solved(&mut self);
    /// A line on the status stream (the bootstrap's start).
    fn status(&mut self, line: &str);
}

/// A model file's part of the result.
pub struct ModelSweep {
    pub path: PathBuf,
    pub model: Model,
    /// The mount whose largest X is `X_max`.
    pub target: String,
    /// The undamped modes and their energy distribution (None where the mass matrix is not
    /// positive definite).
    pub decoupling: Option<DecouplingTable>,
}

/// One sweep, done.
pub struct SweepResult {
    pub case: Case,
    /// The system as it was solved.
    pub system: System,
    pub model: Option<ModelSweep>,
    pub elapsed: std::time::Duration,
    /// A `--system` sweep that did not complete the band (and was not interrupted): the
    /// largest force whose sweep does.
    pub largest_converging: Option<ConvergenceRow>,
}

impl SweepResult {
    pub fn report(&self) -> &CaseReport {
        &self.case.report
    }
}

/// One sweep as `request` asks, watched by `watch`.
pub fn sweep(request: &SweepRequest, watch: &mut dyn SweepWatch) -> Result<SweepResult, AppError> {
    match &request.system {
        SystemRequest::Quarter(q) => quarter_sweep(request, q, watch),
        SystemRequest::Model { path, target_mount, force_scale } => {
            model_sweep(request, (path, target_mount.as_deref(), *force_scale), watch)
        }
    }
}

/// The settings of a sweep over the request's band.
fn settings_of(request: &SweepRequest) -> ContinuationSettings {
    let (from, to) = request.band_hz;
    ContinuationSettings { freq_from_hz: from, freq_to_hz: to, ..Default::default() }
}

/// Long: one flat sequence, in the order the checks, the solve and the additions run (the
/// order of the errors and notes is the user's).
fn quarter_sweep(
    request: &SweepRequest,
    q: &QuarterRequest,
    watch: &mut dyn SweepWatch,
) -> Result<SweepResult, AppError> {
    let (order, force_on, system_kind) = (q.order, q.force_on, q.kind);
    let QuarterInputs { table, table_name: name, system, forcing } =
        quarter_inputs(q, request.band_hz, request.x_max_pp_mm, request.force_n)?;
    let letter = format!("{system_kind:?}");
    if request.recording {
        return Err(AppError::bad_input(format!(
            "--save/--connect/--spawn: a sweep's recording is the 3-D view of a 6-DOF model file (--model); for system {letter} use `mountfrf run` with a scenario (data/scenarios/fig8.toml, say) or `mountfrf paper` for its recording"
        )));
    }
    let inputs_read = table_input(q.table.as_deref());
    check_outputs(request, &inputs_read)?;
    check_step(request, &inputs_read)?;
    let settings = settings_of(request);
    let (from, to) = request.band_hz;
    let inputs = serde_json::json!({
        "system": letter.to_lowercase(),
        "mount": q.mount.label(),
        "order": order,
        "force_on": force_on.label(),
        "x_max_pp_mm": request.x_max_pp_mm,
        "force_n": request.force_n,
        "from_hz": from,
        "to_hz": to,
        "table": name,
    });
    let started = std::time::Instant::now();
    let mut case = solve(&system, forcing, &settings, inputs, watch)?;
    add_notes_and_curves(&mut case, &system, request, &settings)?;
    if let Some(wanted) = wanted_bootstrap(request, &case) {
        let build = |t: &MountTable| quarter_of_table(t, order, &name, (system_kind, force_on));
        let force = case.report.force_n;
        case.report.uncertainty = Some(bootstrap_quarter((&table, &name), &build, force, &settings, wanted, watch)?);
    }
    let r = &case.report;
    let largest_converging = (!r.interrupted && !r.stop.is_completed())
        .then(|| crate::analysis::largest_converging_force(&system, order, &settings, r.force_n));
    Ok(SweepResult { case, system, model: None, elapsed: started.elapsed(), largest_converging })
}

/// The system of a bootstrap sample's table, or why it is non-physical.
fn quarter_of_table(
    t: &MountTable,
    order: usize,
    name: &str,
    (system_kind, force_on): (SystemKind, ForceOn),
) -> Result<System, String> {
    let mount = QuasiLinearMount::from_table(t, order, name).map_err(|e| e.to_string())?;
    let system = quarter_vehicle(system_kind, &mount, &Bodies::default(), force_on);
    let hi = t.x_pp_mm.iter().cloned().fold(0.0, f64::max) * 1e-3;
    match system.violated_constraint(hi) {
        Some((p, _)) => Err(format!("{p} <= 0 within the data's amplitudes (up to {:.3} mm p-p)", hi * 1e3)),
        None => Ok(system),
    }
}

/// Long: one flat sequence, in the order the checks, the solve and the additions run (the
/// order of the errors and notes is the user's).
fn model_sweep(
    request: &SweepRequest,
    (path, target_mount, force_scale): (&Path, Option<&str>, Option<f64>),
    watch: &mut dyn SweepWatch,
) -> Result<SweepResult, AppError> {
    let model =
        super::model_file::load_model(path, target_mount).map_err(|e| AppError::from_error(ErrorKind::BadInput, &e))?;
    check_band_hz(request.band_hz.0, request.band_hz.1)?;
    let forcing = match (force_scale, request.force_n) {
        (Some(s), _) if s.is_finite() && s > 0.0 => Forcing::ForceN(s * model.first_force_n),
        (Some(s), _) => return Err(AppError::bad_input(format!("--force-scale {s}: give a positive factor"))),
        _ => forcing_of(request.x_max_pp_mm, request.force_n)?,
    };
    let system = model.system.clone();
    check_x_max(&system, request.x_max_pp_mm, "target mount's", "the mount's `order`")?;
    check_model_outputs(request, path, &model)?;
    check_step(request, &model_inputs(path))?;
    let settings = settings_of(request);
    let target = system.mounts[system.target_mount()].name.clone();
    let inputs = serde_json::json!({
        "model": path.display().to_string(),
        "target_mount": target,
        "x_max_pp_mm": request.x_max_pp_mm,
        "force_scale": force_scale,
        "force_n": request.force_n,
        "from_hz": request.band_hz.0,
        "to_hz": request.band_hz.1,
    });
    let started = std::time::Instant::now();
    let mut case = solve(&system, forcing, &settings, inputs, watch)?;
    case.report.notes.extend(model.warnings.iter().cloned());
    add_notes_and_curves(&mut case, &system, request, &settings)?;
    case.report.force_scale = Some(case.report.force_n / model.first_force_n);
    let decoupling = decoupling_table(&system);
    if let Some(table) = &decoupling {
        case.report.modes_at = Some(table.modes_at.clone());
        case.report.modes = table.modes.clone();
    }
    if let Some(wanted) = wanted_bootstrap(request, &case) {
        let (report, notes) =
            bootstrap_model((path, &model, target_mount), case.report.force_n, &settings, wanted, watch)?;
        case.report.uncertainty = Some(report);
        case.report.notes.extend(notes);
    }
    if let Some(a) = case.report.agreement.as_mut().filter(|a| a.frozen_mounts.is_none()) {
        // One mount: the level set checked the sweep; the frozen-mount check is reported too.
        let problem = crate::solve::hbm::HbmProblem::new(&system, case.report.force_n);
        a.frozen_mounts = Some(crate::analysis::frozen_mount_check(&problem, &case.sweep));
    }
    let model = ModelSweep { path: path.to_path_buf(), model, target, decoupling };
    Ok(SweepResult { case, system, model: Some(model), elapsed: started.elapsed(), largest_converging: None })
}

/// The case solved with every check, the progress ended.
fn solve(
    system: &System,
    forcing: Forcing,
    settings: &ContinuationSettings,
    inputs: serde_json::Value,
    watch: &mut dyn SweepWatch,
) -> Result<Case, AppError> {
    let case = analyse_watched(system, forcing, settings, None, inputs, &*watch).map_err(analysis_failure);
    watch.solved();
    case
}

/// The kind of failure of an analysis.
fn analysis_failure(e: AnalysisError) -> AppError {
    let kind = match e {
        AnalysisError::Unreachable { .. } => ErrorKind::Incomplete,
        AnalysisError::Unverified { .. } => ErrorKind::Unverified,
        AnalysisError::Invalid(_) => ErrorKind::BadInput,
        _ => ErrorKind::Failed,
    };
    AppError::from_error(kind, &e)
}

/// The notes on the system and the data's range, the arguments' notes, the response quantity
/// and the stepped sine on the rig's grid.
fn add_notes_and_curves(
    case: &mut Case,
    system: &System,
    request: &SweepRequest,
    settings: &ContinuationSettings,
) -> Result<(), AppError> {
    use crate::analysis::data_range;
    let r = &mut case.report;
    r.notes.extend(crate::analysis::plausible::warnings(system, request.band_hz, request.x_max_pp_mm));
    let stretches =
        r.branches.first().map_or_else(Vec::new, |b| data_range::mounts_beyond_data_range(system, &b.points));
    r.notes.extend(data_range::warnings(&stretches));
    r.notes.extend(data_range::x_max_at_band_edge(r.x_max_freq_hz, request.band_hz, r.x_max_pp_mm));
    r.mounts_beyond_data_range = Some(stretches);
    r.notes.extend(request.notes.iter().cloned());
    add_to_case(case, system, settings, request.quantity);
    if let Some(df) = request.step_hz {
        let grid = stepped_on_grid(system, case.report.force_n, sorted(request.band_hz), df)
            .map_err(|e| AppError::new(ErrorKind::Incomplete, format!("--step-hz {df}: {e}")))?;
        case.report.stepped_grid = Some(grid);
    }
    Ok(())
}

fn sorted((from, to): (f64, f64)) -> (f64, f64) {
    (from.min(to), from.max(to))
}

/// The bootstrap's sample count and seed, unless the sweep was interrupted.
fn wanted_bootstrap(request: &SweepRequest, case: &Case) -> Option<(usize, u64)> {
    request.uncertainty.filter(|_| !case.report.interrupted)
}

/// `--json` and `--csv`: no input, and writable.
fn check_outputs(request: &SweepRequest, inputs: &[(PathBuf, String)]) -> Result<(), AppError> {
    if let Some(json) = &request.json {
        check_output("--json", json, inputs)?;
    }
    if let Some(csv) = &request.csv {
        check_output("--csv", csv, inputs)?;
    }
    Ok(())
}

/// `--json`, `--csv` and `--save` are no input and writable, and a recording is asked of a
/// 6-DOF model only.
fn check_model_outputs(request: &SweepRequest, path: &Path, model: &Model) -> Result<(), AppError> {
    if request.recording && model.geometry.is_none() {
        return Err(AppError::bad_input(format!(
            "--save/--connect/--spawn: the 3-D view needs a 6-DOF model (bodies with a 3x3 inertia_kg_m2); {} is planar: use `mountfrf run` with a scenario on it for its recording",
            path.display()
        )));
    }
    let inputs = model_inputs(path);
    check_outputs(request, &inputs)?;
    // A missing folder for the recording is created when it is opened.
    let folder_exists = |p: &&PathBuf| p.parent().is_none_or(|d| d.as_os_str().is_empty() || d.is_dir());
    if let Some(rrd) = request.save.as_ref().filter(folder_exists) {
        check_output("--save", rrd, &inputs)?;
    }
    Ok(())
}

/// `--step-hz`: a grid of at least two steps on the band; `--stepped-csv`: no input, writable.
fn check_step(request: &SweepRequest, inputs: &[(PathBuf, String)]) -> Result<(), AppError> {
    let Some(df) = request.step_hz else { return Ok(()) };
    let (lo, hi) = sorted(request.band_hz);
    let steps = grid_frequencies(lo, hi, df).map_err(|e| AppError::bad_input(format!("--step-hz {e}")))?;
    if steps.len() < 2 {
        return Err(AppError::bad_input(format!(
            "--step-hz {df}: wider than the band {lo} .. {hi} Hz (fewer than two steps): give a finer step"
        )));
    }
    if let Some(csv) = &request.stepped_csv {
        check_output("--stepped-csv", csv, inputs)?;
    }
    Ok(())
}

/// `--uncertainty N`: the bootstrap of the table at the case's force.
fn bootstrap_quarter(
    (table, name): (&MountTable, &str),
    build: &(dyn Fn(&MountTable) -> Result<System, String> + Sync),
    force: f64,
    settings: &ContinuationSettings,
    (samples, seed): (usize, u64),
    watch: &mut dyn SweepWatch,
) -> Result<UncertaintyReport, AppError> {
    if table.ln_covariance.is_none() {
        return Err(AppError::bad_input(format!(
            "--uncertainty: {name} has no `ln_covariance` (the estimate's covariance per amplitude): write the table with `mountfrf estimate --out`"
        )));
    }
    watch.status(&format!("uncertainty: {samples} bootstrap samples (seed {seed}) ..."));
    crate::analysis::uncertainty::bootstrap(
        table,
        build,
        force,
        settings,
        &Bootstrap { samples, seed, grid_points: 400 },
    )
    .map_err(|e| AppError::bad_input(format!("--uncertainty: {e}")))
}

/// `--model F --uncertainty N`: the bootstrap of every table mount whose table has
/// `ln_covariance` (one draw per table, shared by the mounts on it), the others kept at their
/// nominal fits, which the notes say.
fn bootstrap_model(
    (path, model, target): (&Path, &Model, Option<&str>),
    force: f64,
    settings: &ContinuationSettings,
    (samples, seed): (usize, u64),
    watch: &mut dyn SweepWatch,
) -> Result<(UncertaintyReport, Vec<String>), AppError> {
    use crate::analysis::uncertainty::bootstrap_tables;
    let sampled = super::model_file::SampledMounts::of(path, &model.mounts, target, None)
        .map_err(|e| AppError::bad_input(format!("--uncertainty: {e}")))?;
    let build = |tables: &[MountTable]| sampled.system(tables);
    let names: Vec<String> = sampled
        .drawn
        .iter()
        .map(|(group, _)| group.iter().map(|&i| model.mounts[i].name.as_str()).collect::<Vec<_>>().join(" + "))
        .collect();
    watch.status(&format!(
        "uncertainty: {samples} bootstrap samples (seed {seed}) of mount(s) {} ...",
        names.join(", ")
    ));
    let bootstrap = Bootstrap { samples, seed, grid_points: 400 };
    let report = bootstrap_tables(&sampled.nominal(), &build, force, settings, &bootstrap)
        .map_err(|e| AppError::bad_input(format!("--uncertainty: {e}")))?;
    Ok((report, sampled.notes))
}
