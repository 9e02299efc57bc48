//! Design studies: one model varied over named fields (a grid for several), every case solved
//! like `sweep` — the force given or found for `X_max`, the connected branch by continuation,
//! its maxima with their modes, turning points, and the agreement with the level set. Cases run
//! in parallel (rayon) and come back in case order, so the result does not depend on the number
//! of threads.

pub mod vary;

pub use vary::{Field, Vary, VaryError};

use crate::analysis::report::{Forcing, MaximumEntry, TurningEntry};
use crate::analysis::{
    check_against_level_set, force_for_x_max, level_grid_for, x_max_of, Agreement, AnalysisError, AGREEMENT_TOLERANCE,
};
use crate::model::mount::QuasiLinearMount;
use crate::model::system::{quarter_vehicle, Bodies, ForceOn, System, SystemKind};
use crate::model::table::MountTable;
use crate::solve::continuation::{local_maxima, sweep, ContinuationSettings, NoObserver};
use crate::solve::hbm::HbmProblem;
use crate::solve::levelset::LevelGrid;
use crate::solve::linear::level_function;
use rayon::prelude::*;
use serde::Serialize;
use serde_json::{Map, Value};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The most cases a study may have.
pub const MAX_CASES: usize = 1_000_000;

/// How each case is checked against the level set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Check {
    /// The full check of `sweep`: the level set's connected branch on its own grid, compared
    /// vertex by vertex (`analysis::compare_methods`).
    LevelSet,
    /// Only `|G(w, X) - F| / F` at every continuation point: the level-set equation itself,
    /// without the grid (about a tenth of the cost of a case).
    Residual,
    /// Several mounts have no level set: every mount frozen at its amplitude, as `sweep --model`
    /// checks them (`analysis::frozen_mount_check`).
    FrozenMounts,
}

/// The model every case starts from.
#[derive(Clone, Debug)]
pub struct StudyBase {
    pub system: SystemKind,
    pub table: MountTable,
    /// Names the table in errors (`data/inertia_track.toml`).
    pub table_name: String,
    pub order: usize,
    pub force_on: ForceOn,
    pub bodies: Bodies,
    pub forcing: Forcing,
    pub settings: ContinuationSettings,
    pub check: Check,
}

#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum StudyError {
    #[error(transparent)]
    Vary(#[from] VaryError),
    #[error("{0}")]
    Invalid(String),
}

/// A study: the base model and what varies. Cases are the grid of all `vary` values, the first
/// entry outermost.
#[derive(Clone, Debug)]
pub struct Study {
    pub base: StudyBase,
    pub vary: Vec<Vary>,
}

/// One solved case, as `--json` writes it.
#[derive(Clone, Debug, Serialize)]
pub struct StudyCase {
    /// Position in the grid, from 0.
    pub index: usize,
    /// The varied fields by name.
    pub values: Map<String, Value>,
    pub force_n: f64,
    pub x_max_pp_mm: f64,
    pub x_max_freq_hz: f64,
    pub maxima: Vec<MaximumEntry>,
    pub turning_points: Vec<TurningEntry>,
    /// `level_set` or `residual` (see [`Check`]); `null` fields were not computed.
    pub check: Check,
    pub agreement: Option<Agreement>,
    /// How the sweep ended (`completed the band` ...).
    pub stop: String,
    pub completed: bool,
    /// Why the case has no result (no force reaches the target ...); the other fields are empty.
    pub error: Option<String>,
    pub sweeps_run: usize,
    /// The mount amplitude along the connected branch, `[freq_hz, x_pp_mm]`, for figures.
    #[serde(skip)]
    pub curve: Vec<[f64; 2]>,
    /// Indices of `curve` just before each turning point.
    #[serde(skip)]
    pub turning_after: Vec<usize>,
}

/// Every case in case order, with what varied.
#[derive(Clone, Debug, Serialize)]
pub struct StudyResult {
    pub vary: Vec<Vary>,
    pub cases: Vec<StudyCase>,
    /// Cases not solved because the study was interrupted (each says so in `error`).
    pub interrupted: usize,
}

/// The `error` of a case the study was interrupted before.
pub const NOT_SOLVED: &str = "not solved: the study was interrupted";

impl Study {
    /// Checks that the varied fields fit the base model: no field twice, chassis fields only on
    /// system B, `X_max` or force only when the base sets the force that way, coefficients and
    /// table entries that exist, at most [`MAX_CASES`] cases; every value is tried on the base
    /// model to find bad values before anything is solved.
    pub fn new(base: StudyBase, vary: Vec<Vary>) -> Result<Study, StudyError> {
        if vary.is_empty() {
            return Err(StudyError::Invalid("a study needs at least one varied field".into()));
        }
        for (i, v) in vary.iter().enumerate() {
            if vary[..i].iter().any(|w| w.field == v.field) {
                return Err(VaryError { spec: v.spec.clone(), why: format!("{} is varied twice", v.name) }.into());
            }
            check_applies(&base, v)?;
        }
        let study = Study { base, vary };
        if study.vary.iter().try_fold(1usize, |n, v| n.checked_mul(v.values.len())).is_none_or(|n| n > MAX_CASES) {
            return Err(StudyError::Invalid(format!(
                "the grid has more than {MAX_CASES} cases: vary fewer fields or fewer values"
            )));
        }
        // Every value of every field on the base model; a combination that fails only together
        // (two table entries) is reported by its case.
        let base_values: Vec<f64> = study.grid().first().cloned().unwrap_or_default();
        for (i, v) in study.vary.iter().enumerate() {
            for &x in &v.values {
                let mut values = base_values.clone();
                values[i] = x;
                study.case_model(&values)?;
            }
        }
        Ok(study)
    }

    /// Number of cases.
    pub fn len(&self) -> usize {
        self.vary.iter().map(|v| v.values.len()).product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The values of every case, in case order (the last entry varies fastest).
    pub fn grid(&self) -> Vec<Vec<f64>> {
        grid_of(&self.vary)
    }

    /// The system and forcing of one case.
    pub fn case_model(&self, values: &[f64]) -> Result<(System, Forcing), StudyError> {
        let b = &self.base;
        let (mut bodies, mut forcing, mut table) = (b.bodies, b.forcing, None::<MountTable>);
        let mut coefficients = Vec::new();
        for (v, &value) in self.vary.iter().zip(values) {
            match &v.field {
                Field::EngineMass => bodies.m_e_kg = value,
                Field::ChassisMass => bodies.m_c_kg = value,
                Field::ChassisStiffness => bodies.k_c_n_per_m = value,
                Field::ChassisDamping => bodies.c_c_n_s_per_m = value,
                Field::XMax => forcing = Forcing::XMaxPpMm(value),
                Field::Force => forcing = Forcing::ForceN(value),
                Field::Coefficient { parameter, power } => coefficients.push((v, *parameter, *power, value)),
                Field::ModelPath(_) | Field::ForceScale => {
                    return Err(VaryError { spec: v.spec.clone(), why: "only in a study of a model file".into() }.into())
                }
                Field::TableEntry { column, index } => {
                    let t = table.get_or_insert_with(|| b.table.clone());
                    column_mut(t, column).expect("checked in Study::new")[*index] = value;
                }
            }
        }
        let mut mount = self.mount_for(table.as_ref(), values)?;
        for (v, parameter, power, value) in coefficients {
            set_coefficient(&mut mount, parameter, power, value)
                .map_err(|why| VaryError { spec: v.spec.clone(), why })?;
        }
        Ok((quarter_vehicle(b.system, &mount, &bodies, b.force_on), forcing))
    }

    /// The base mount, or the mount refitted from a changed table.
    fn mount_for(&self, table: Option<&MountTable>, values: &[f64]) -> Result<QuasiLinearMount, StudyError> {
        let b = &self.base;
        let table = table.unwrap_or(&b.table);
        let name = || {
            let named: Vec<String> = self.vary.iter().zip(values).map(|(v, x)| format!("{} = {x}", v.name)).collect();
            format!("{} with {}", b.table_name, named.join(", "))
        };
        table.validate(&b.table_name).map_err(|e| StudyError::Invalid(format!("{}: {e}", name())))?;
        QuasiLinearMount::from_table(table, b.order, &b.table_name)
            .map_err(|e| StudyError::Invalid(format!("{}: {e}", name())))
    }

    /// Solves every case, in parallel on rayon's current pool, calling `progress` with the number
    /// of cases done after each. The result is in case order whatever the pool's size.
    pub fn run(&self, progress: &(dyn Fn(usize) + Sync)) -> StudyResult {
        self.run_until(progress, &|| false)
    }

    /// [`Study::run`] that stops starting cases once `cancelled` says so; the cases not solved
    /// keep their place, with [`NOT_SOLVED`] as their error.
    pub fn run_until(&self, progress: &(dyn Fn(usize) + Sync), cancelled: &(dyn Fn() -> bool + Sync)) -> StudyResult {
        let grid = self.grid();
        // A study of the force or X_max alone keeps the system: one level-set grid serves all.
        let shared = (self.base.check == Check::LevelSet
            && self.vary.iter().all(|v| matches!(v.field, Field::Force | Field::XMax)))
        .then(|| self.case_model(&grid[0]).ok())
        .flatten()
        .map(|(system, _)| level_grid_for(&system, &self.base.settings));
        let solve = |index: usize, values: &[f64]| self.solve_case_on(index, values, shared.as_ref());
        run_cases(&self.vary, &grid, self.base.check, (progress, cancelled), &solve)
    }

    /// One case, or a case that says why it has no result.
    pub fn solve_case(&self, index: usize, values: &[f64]) -> StudyCase {
        self.solve_case_on(index, values, None)
    }

    /// A case without a result, saying why.
    fn failed_case(&self, index: usize, values: &[f64], error: String) -> StudyCase {
        failed_case(&self.vary, self.base.check, index, values, error)
    }

    /// [`Study::solve_case`] with the level-set grid of the case's system, where known.
    fn solve_case_on(&self, index: usize, values: &[f64], grid: Option<&LevelGrid>) -> StudyCase {
        let named: Map<String, Value> =
            self.vary.iter().zip(values).map(|(v, &x)| (v.name.clone(), Value::from(x))).collect();
        let outcome = self.case_model(values).map_err(|e| e.to_string()).and_then(|(system, forcing)| {
            solve(&system, forcing, &self.base.settings, self.base.check, grid).map_err(|e| e.to_string())
        });
        match outcome {
            Ok(mut case) => {
                case.index = index;
                case.values = named;
                case
            }
            Err(error) => self.failed_case(index, values, error),
        }
    }
}

/// The values of every case of a grid of `vary`, in case order (the last entry varies fastest).
pub fn grid_of(vary: &[Vary]) -> Vec<Vec<f64>> {
    let n: usize = vary.iter().map(|v| v.values.len()).product();
    (0..n)
        .map(|mut k| {
            let mut values = vec![0.0; vary.len()];
            for (i, v) in vary.iter().enumerate().rev() {
                values[i] = v.values[k % v.values.len()];
                k /= v.values.len();
            }
            values
        })
        .collect()
}

/// A case of a grid of `vary` without a result, saying why.
pub fn failed_case(vary: &[Vary], check: Check, index: usize, values: &[f64], error: String) -> StudyCase {
    StudyCase {
        index,
        values: vary.iter().zip(values).map(|(v, &x)| (v.name.clone(), Value::from(x))).collect(),
        force_n: f64::NAN,
        x_max_pp_mm: f64::NAN,
        x_max_freq_hz: f64::NAN,
        maxima: Vec::new(),
        turning_points: Vec::new(),
        check,
        agreement: None,
        stop: String::new(),
        completed: false,
        error: Some(error),
        sweeps_run: 0,
        curve: Vec::new(),
        turning_after: Vec::new(),
    }
}

/// A varied field that the base model has no place for.
fn check_applies(base: &StudyBase, v: &Vary) -> Result<(), StudyError> {
    let err = |why: String| StudyError::Vary(VaryError { spec: v.spec.clone(), why });
    match &v.field {
        Field::ChassisMass | Field::ChassisStiffness | Field::ChassisDamping if base.system == SystemKind::A => {
            Err(err("system A has no chassis: use system b".into()))
        }
        Field::XMax if !matches!(base.forcing, Forcing::XMaxPpMm(_)) => {
            Err(err("varies X_max, but the force is given: set the target with --x-max instead of --force".into()))
        }
        Field::Force if !matches!(base.forcing, Forcing::ForceN(_)) => {
            Err(err("varies the force, but X_max is the target: give --force instead of --x-max".into()))
        }
        Field::TableEntry { column, index } => {
            let n = base.table.x_pp_mm.len();
            let mut t = base.table.clone();
            match column_mut(&mut t, column) {
                None => Err(err(format!("the {} table has no column {column}", base.table.mount.label()))),
                Some(_) if *index >= n => Err(err(format!("the table has {n} amplitudes: index 0 to {}", n - 1))),
                Some(_) => Ok(()),
            }
        }
        Field::Coefficient { parameter, power } => {
            let probe = QuasiLinearMount::from_table(&base.table, base.order, &base.table_name)
                .map_err(|e| StudyError::Invalid(e.to_string()))?;
            let mut m = probe.clone();
            set_coefficient(&mut m, parameter, *power, 0.0).map_err(err)
        }
        _ => Ok(()),
    }
}

fn column_mut<'t>(table: &'t mut MountTable, column: &str) -> Option<&'t mut Vec<f64>> {
    Some(match column {
        "k_r_n_per_mm" => &mut table.k_r_n_per_mm,
        "c_r_n_s_per_m" => &mut table.c_r_n_s_per_m,
        "k_u_n_per_mm" => &mut table.k_u_n_per_mm,
        "c_ie_n_s_per_m" => &mut table.c_ie_n_s_per_m,
        "m_ie_kg" => &mut table.m_ie_kg,
        "c_de_n_s_per_m" => table.c_de_n_s_per_m.as_mut()?,
        _ => return None,
    })
}

/// Sets coefficient `a<power>` of a parameter's polynomial, given in table units of `X` in mm
/// (N/mm, N s/m or kg per mm^power), as the fit tables print it.
fn set_coefficient(mount: &mut QuasiLinearMount, parameter: &str, power: usize, value: f64) -> Result<(), String> {
    let p = &mut mount.params;
    let poly = match parameter {
        "k_r" => &mut p.k_r,
        "c_r" => &mut p.c_r,
        "k_u" => &mut p.k_u,
        "c_ie" => &mut p.c_ie,
        "m_ie" => &mut p.m_ie,
        "c_de" => p.c_de.as_mut().ok_or("the inertia-track mount has no c_de")?,
        _ => return Err(format!("unknown mount parameter `{parameter}`")),
    };
    let n = poly.coeffs.len();
    if power >= n {
        return Err(format!(
            "{parameter} is a polynomial of degree {} here (order {}; the inertia track fits only k_u): coefficients a0 to a{}",
            n - 1,
            mount.order,
            n - 1
        ));
    }
    let si = match parameter {
        "k_r" | "k_u" => 1e3,
        _ => 1.0,
    };
    poly.coeffs[power] = value * si / 1e-3f64.powi(power as i32);
    Ok(())
}

/// Solves the cases of `grid` (values of `vary`, in case order) in parallel on rayon's current
/// pool and keeps that order whatever the pool's size; `progress` hears the number done after
/// each, and once `cancelled` says so no case starts (those keep their place with
/// [`NOT_SOLVED`]). Studies of systems A/B and of model files share it.
pub fn run_cases(
    vary: &[Vary],
    grid: &[Vec<f64>],
    check: Check,
    (progress, cancelled): (&(dyn Fn(usize) + Sync), &(dyn Fn() -> bool + Sync)),
    solve_case: &(dyn Fn(usize, &[f64]) -> StudyCase + Sync),
) -> StudyResult {
    let done = AtomicUsize::new(0);
    let cases = grid
        .par_iter()
        .enumerate()
        .map(|(index, values)| {
            if cancelled() {
                return failed_case(vary, check, index, values, NOT_SOLVED.into());
            }
            let case = solve_case(index, values);
            progress(done.fetch_add(1, Ordering::Relaxed) + 1);
            case
        })
        .collect::<Vec<_>>();
    let interrupted = cases.iter().filter(|c| c.error.as_deref() == Some(NOT_SOLVED)).count();
    StudyResult { vary: vary.to_vec(), cases, interrupted }
}

/// One case solved as `sweep` solves it (the same force, maxima, modes and agreement); `grid`
/// is the level-set grid of `system` over the band where it is already computed.
pub fn solve(
    system: &System,
    forcing: Forcing,
    settings: &ContinuationSettings,
    check: Check,
    grid: Option<&LevelGrid>,
) -> Result<StudyCase, AnalysisError> {
    let (force, s, sweeps_run) = match forcing {
        Forcing::ForceN(f) => (f, sweep(&HbmProblem::new(system, f), settings, &mut NoObserver)?, 1),
        Forcing::XMaxPpMm(x) => {
            let r = force_for_x_max(system, x * 1e-3, settings)?;
            (r.force, r.sweep, r.sweeps_run)
        }
    };
    let problem = HbmProblem::new(system, force);
    let mount_maxima = local_maxima(&problem, &s, &system.amplitude, settings);
    let xm = x_max_of(&s, &mount_maxima);
    let maxima = MaximumEntry::all_of(system, &mount_maxima);
    let agreement = match check {
        Check::LevelSet => {
            let grid = grid
                .map_or_else(|| std::borrow::Cow::Owned(level_grid_for(system, settings)), std::borrow::Cow::Borrowed);
            check_against_level_set(&problem, &s, &grid, settings, xm.x_pp_m).0
        }
        Check::Residual => Some(residual_agreement(system, force, &s, xm.x_pp_m)),
        Check::FrozenMounts => {
            Some(Agreement::frozen_only(&crate::analysis::frozen_mount_check(&problem, &s), xm.x_pp_m * 1e3))
        }
    };
    Ok(StudyCase {
        index: 0,
        values: Map::new(),
        force_n: force,
        x_max_pp_mm: xm.x_pp_m * 1e3,
        x_max_freq_hz: xm.freq_hz,
        maxima,
        turning_points: s
            .turning_points
            .iter()
            .map(|t| TurningEntry { freq_hz: t.freq_hz, x_pp_mm: t.x_pp_mm, refined: t.refined })
            .collect(),
        check,
        agreement,
        stop: s.stop.describe(),
        completed: s.stop.is_completed(),
        error: None,
        sweeps_run,
        curve: s.points.iter().map(|p| [p.freq_hz(), p.x_pp_m * 1e3]).collect(),
        turning_after: s.turning_points.iter().map(|t| t.after_index).collect(),
    })
}

/// The cheap check: the level-set equation at every continuation point; the vertex comparison
/// is not made (`vertices_compared` 0, its fields `null`).
fn residual_agreement(system: &System, force: f64, s: &crate::solve::continuation::Sweep, x_max: f64) -> Agreement {
    let residual =
        s.points.iter().map(|p| (level_function(system, p.w, p.x_pp_m) - force).abs() / force).fold(0.0, f64::max);
    Agreement {
        max_level_residual: residual,
        x_max_continuation_pp_mm: x_max * 1e3,
        within_tolerance: residual <= AGREEMENT_TOLERANCE,
        ..Agreement::no_level_branch()
    }
}
