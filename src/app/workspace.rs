//! The workspace of a run: resolved models, level-set grids, solved cases and isolated
//! branches, cached across the panels and figures that share them. Cases are solved in parallel
//! in the background; each streams its continuation steps to the run's observer as they happen
//! and is delivered in the order the panels ask for them, so the output does not depend on the
//! number of threads.

use super::scenario::{ModelSpec, Scenario};
use super::FigureError;
use crate::analysis::{
    force_for_x_max_observed, isolated_branches, sweep_x_max_checked, validate_isolated_branches, Agreement,
    AnalysisError, BranchNote, IsolatedBranch,
};
use crate::figure::RunObserver;
use crate::model::file::FileMount;
use crate::model::mount::QuasiLinearMount;
use crate::model::system::{quarter_vehicle, ForceOn, System, SystemKind};
use crate::model::table::{paper_table, MountKind, MountTable};
use crate::solve::continuation::{sweep, ContinuationSettings, Observer, StepRecord, Sweep};
use crate::solve::hbm::HbmProblem;
use crate::solve::levelset::{BranchKind, GridSettings, LevelBranch, LevelGrid, LevelPoint};
use crate::solve::two_mounts::TwoMountLevel;
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::Arc;

/// A resolved model: the system and its (target) mount, shared by the panels that use it.
pub struct Model {
    pub key: String,
    pub system: System,
    /// The target mount's model and table (systems A and B: their one mount); `None` where
    /// a model file's target mount is Kelvin–Voigt (the panels that read fits say so).
    pub target: Option<(QuasiLinearMount, MountTable)>,
    /// Every mount by name, in `System::mounts` order, with its model and table where it has
    /// one (`None`: a Kelvin–Voigt mount of a model file).
    pub mounts: Vec<FileMount>,
    pub spec: ModelSpec,
}

impl Model {
    /// Why a panel that reads the target mount's fits cannot: its target mount is Kelvin–Voigt
    /// (`None` where it has a table).
    pub fn no_target_table(&self) -> Option<String> {
        if self.target.is_some() {
            return None;
        }
        let name = &self.system.mounts[self.system.target_mount()].name;
        let tables: Vec<&str> = self.mounts.iter().filter(|m| m.model.is_some()).map(|m| m.name.as_str()).collect();
        let what = if tables.is_empty() {
            "the model has no table mount".to_string()
        } else {
            format!("set target_mount to a table mount ({})", tables.join(", "))
        };
        Some(format!(
            "the target mount `{name}` is a Kelvin-Voigt mount (k, c given in the file, no table), and this panel reads a table mount's fits: {what}"
        ))
    }
}

/// One solved nonlinear case.
pub struct Solution {
    pub force: f64,
    pub sweep: Sweep,
    pub x_max_pp_m: f64,
    pub x_max_freq_hz: f64,
    /// `false` when the refinement of the maximum failed and a computed point stands in.
    pub x_max_refined: bool,
    /// The curve checked against the level set at the same force (the second solver).
    pub agreement: Agreement,
    /// The level set's vertices of the branch from the band's start, `(freq_hz, X m p-p)`.
    pub level_set_connected: Vec<LevelPoint>,
}

/// Caches models, level grids and solutions across the panels and figures of a run.
#[derive(Default)]
pub struct Workspace {
    models: HashMap<String, Arc<Model>>,
    grids: HashMap<String, Arc<LevelGrid>>,
    /// Two-mount models: their level set over a band, or why a search on it is not sound.
    two_mount_sets: HashMap<String, Arc<TwoMountSet>>,
    solutions: HashMap<String, Arc<Result<Solution, AnalysisError>>>,
    isolated: HashMap<String, Arc<IsolatedSearch>>,
    /// Cases being solved in the background, each delivering its steps as they happen and then
    /// its result on its own channel.
    pending: HashMap<String, Receiver<Message>>,
    /// Set when the run's observer asks to stop: every sweep in flight ends at its next step.
    cancel: Arc<AtomicBool>,
}

/// What a case solving in the background sends: its continuation steps, then its result.
enum Message {
    Step(StepRecord),
    Done(Box<Solved>),
}

/// The continuation observer of a background case: forwards each step and stops the sweep when
/// the run is cancelled.
struct Forward {
    tx: Sender<Message>,
    cancel: Arc<AtomicBool>,
}

impl Observer for Forward {
    fn on_step(&mut self, record: &StepRecord) {
        let _ = self.tx.send(Message::Step(record.clone()));
    }
    fn interrupted(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }
}

/// A solved case and, where asked for, its isolated branches.
type Solved = (Result<Solution, AnalysisError>, Option<(String, IsolatedSearch)>);

fn solution_key(model: &Model, settings: &ContinuationSettings, level: f64, target_is_force: bool) -> String {
    format!("{}|{}|{}|{level}|{target_is_force}", model.key, settings.freq_from_hz, settings.freq_to_hz)
}

/// Isolated branches at `force`: found by the level set, traced by continuation.
fn isolated_key(model: &Model, settings: &ContinuationSettings, force: f64) -> String {
    format!("{}|{}|{}|{force}", model.key, settings.freq_from_hz, settings.freq_to_hz)
}

/// Solves one case: the force for a target `X_max` (or the given force) and its sweep.
fn solve_case(
    system: &System,
    settings: &ContinuationSettings,
    level: f64,
    target_is_force: bool,
    observer: &mut dyn Observer,
) -> Result<Solution, AnalysisError> {
    let (force, sw) = if target_is_force {
        let swept = sweep(&HbmProblem::new(system, level), settings, observer);
        (level, swept.map_err(|e| AnalysisError::of_sweep(system, level, e))?)
    } else {
        let r = force_for_x_max_observed(system, level * 1e-3, settings, observer)?;
        (r.force, r.sweep)
    };
    let xm = sweep_x_max_checked(&HbmProblem::new(system, force), &sw, settings);
    Ok(Solution {
        force,
        sweep: sw,
        x_max_pp_m: xm.x_pp_m,
        x_max_freq_hz: xm.freq_hz,
        x_max_refined: xm.refined,
        agreement: Agreement::no_level_branch(),
        level_set_connected: Vec::new(),
    })
}

/// The key of what a model has over a band, whatever the force (its level-set grids).
fn band_key(model: &Model, settings: &ContinuationSettings) -> String {
    format!("{}|{}|{}", model.key, settings.freq_from_hz, settings.freq_to_hz)
}

/// The level set a model's cases are checked on: one mount's grid, or with several mounts the
/// two-mount level set where there are two and isolated branches are asked for.
enum LevelSets {
    OneMount(Arc<LevelGrid>),
    Mounts(Option<Arc<TwoMountSet>>),
}

/// Checks a solved case against the level set at its force (its connected branch), and finds
/// the isolated branches there when asked.
fn check_case(
    system: &System,
    settings: &ContinuationSettings,
    sets: &LevelSets,
    sol: &mut Solution,
    with_isolated: bool,
) -> Option<IsolatedSearch> {
    let problem = HbmProblem::new(system, sol.force);
    let grid = match sets {
        LevelSets::OneMount(grid) => grid,
        LevelSets::Mounts(two_mounts) => {
            // No level set G(w, X) = F of one amplitude: every mount frozen at its X_i checks
            // the sweep; a two-mount model's own level set finds the isolated branches.
            let check = crate::analysis::frozen_mount_check(&problem, &sol.sweep);
            sol.agreement = Agreement::frozen_only(&check, sol.x_max_pp_m * 1e3);
            return with_isolated.then(|| {
                let (search, connected) = isolated_of_mounts(system, settings, two_mounts.as_deref(), sol);
                sol.level_set_connected = connected;
                search
            });
        }
    };
    let (agreement, branches) =
        crate::analysis::check_against_level_set(&problem, &sol.sweep, grid, settings, sol.x_max_pp_m);
    if let Some(agreement) = agreement {
        sol.agreement = agreement;
    }
    if let Some(connected) = branches.iter().find(|b| b.kind == BranchKind::Connected) {
        sol.level_set_connected = connected.points.clone();
    }
    with_isolated.then(|| isolated_from(system, settings, &branches, sol))
}

/// The isolated branches at a solution's force: found by the level set, each checked by
/// continuation; what was dropped or could not be traced is in `notes`.
#[derive(Default)]
pub struct IsolatedSearch {
    pub branches: Vec<IsolatedBranch>,
    pub notes: Vec<BranchNote>,
    /// Why there was no search (a model with several mounts where it would not be sound).
    pub not_searched: Option<String>,
}

/// A two-mount model's level set over a band, or why a search on it would not be sound.
pub type TwoMountSet = Result<(TwoMountLevel, LevelGrid), String>;

/// The isolated-branch search of a model with several mounts: on its two-mount level set where
/// it has two (and that is sound), else none, with the reason; with that level set's connected
/// branch (for the level-set picture).
fn isolated_of_mounts(
    system: &System,
    settings: &ContinuationSettings,
    set: Option<&TwoMountSet>,
    sol: &Solution,
) -> (IsolatedSearch, Vec<crate::solve::levelset::LevelPoint>) {
    match set {
        Some(Ok((level, grid))) => {
            let branches = grid.branches_with(&|w, x| level.level(w, x), sol.force);
            let connected =
                branches.iter().find(|b| b.kind == BranchKind::Connected).map(|c| c.points.clone()).unwrap_or_default();
            let search = crate::analysis::isolated::search_two_mounts(
                system,
                (sol.force, settings),
                (level, grid),
                &sol.sweep,
                sol.x_max_pp_m,
            );
            (IsolatedSearch { branches: search.isolated, notes: search.notes, not_searched: None }, connected)
        }
        Some(Err(why)) => (IsolatedSearch { not_searched: Some(why.clone()), ..Default::default() }, Vec::new()),
        None => (
            IsolatedSearch {
                not_searched: Some(crate::analysis::report::NO_ISOLATED_SEARCH.to_string()),
                ..Default::default()
            },
            Vec::new(),
        ),
    }
}

fn isolated_from(
    system: &System,
    settings: &ContinuationSettings,
    branches: &[LevelBranch],
    sol: &Solution,
) -> IsolatedSearch {
    let mut iso = isolated_branches(system, sol.force, branches, sol.x_max_pp_m);
    let notes = validate_isolated_branches(system, sol.force, settings, &sol.sweep, &mut iso);
    IsolatedSearch { branches: iso, notes, not_searched: None }
}

/// The quarter vehicle a resolved model spec describes, on `mount` (a refitted sample's, say).
pub fn system_of(spec: &ModelSpec, mount: &QuasiLinearMount) -> System {
    let bodies = spec.bodies();
    quarter_vehicle(spec.system.unwrap_or(SystemKind::A), mount, &bodies, spec.force_on.unwrap_or(ForceOn::Engine))
}

/// Cases still solving when the workspace goes (a run interrupted, or ended before a case it
/// started ahead was asked for) stop at their next step instead of holding the cores.
impl Drop for Workspace {
    fn drop(&mut self) {
        self.cancel.store(true, Ordering::Relaxed);
    }
}

impl Workspace {
    pub fn model(&mut self, scenario: &Scenario, spec: &ModelSpec, field: &str) -> Result<Arc<Model>, FigureError> {
        let path = scenario.source.display().to_string();
        let err = |message: String| FigureError::Model { path: path.clone(), field: field.to_string(), message };
        if let Some(file) = &spec.file {
            return self.file_model(&scenario.resolve(file), spec, &err);
        }
        let kind = spec.mount.ok_or_else(|| err("no mount given".into()))?;
        let order = spec.order.unwrap_or(match kind {
            MountKind::InertiaTrack => 3,
            MountKind::FreeDecoupler => 2,
        });
        let system_kind = spec.system.unwrap_or(SystemKind::A);
        let force_on = spec.force_on.unwrap_or(ForceOn::Engine);
        let table_path = spec.table.as_ref().map(|p| scenario.resolve(p));
        let bodies = spec.bodies();
        let key = format!("{system_kind:?}|{kind:?}|{order}|{force_on:?}|{table_path:?}|{bodies:?}");
        if let Some(m) = self.models.get(&key) {
            return Ok(m.clone());
        }
        let (table, name) = match &table_path {
            None => (paper_table(kind), format!("data/{}.toml", kind.label().replace('-', "_"))),
            Some(p) => {
                let name = p.display().to_string();
                let text = std::fs::read_to_string(p).map_err(|e| err(format!("cannot read the table {name}: {e}")))?;
                let t = MountTable::from_toml_str(&text, &name).map_err(|e| err(e.to_string()))?;
                if t.mount != kind {
                    return Err(err(format!("{name} is a {} table but mount = \"{}\"", t.mount.label(), kind.label())));
                }
                (t, name)
            }
        };
        let mount = QuasiLinearMount::from_table(&table, order, &name).map_err(|e| err(e.to_string()))?;
        let system = quarter_vehicle(system_kind, &mount, &bodies, force_on);
        let resolved = ModelSpec {
            file: None,
            target_mount: None,
            system: Some(system_kind),
            mount: Some(kind),
            order: Some(order),
            force_on: Some(force_on),
            table: table_path,
            m_e_kg: Some(bodies.m_e_kg),
            m_c_kg: Some(bodies.m_c_kg),
            k_c_n_per_m: Some(bodies.k_c_n_per_m),
            c_c_n_s_per_m: Some(bodies.c_c_n_s_per_m),
        };
        let mounts = vec![FileMount {
            name: system.mounts[0].name.clone(),
            model: Some((mount.clone(), table.clone())),
            kelvin_voigt_constraints: Vec::new(),
        }];
        let m = Arc::new(Model { key: key.clone(), system, target: Some((mount, table)), mounts, spec: resolved });
        self.models.insert(key, m.clone());
        Ok(m)
    }

    /// A model file's system (its target mount may be Kelvin–Voigt: then `target` is `None`).
    fn file_model(
        &mut self,
        path: &std::path::Path,
        spec: &ModelSpec,
        err: &dyn Fn(String) -> FigureError,
    ) -> Result<Arc<Model>, FigureError> {
        let key = format!("file|{}|{:?}|{:?}", path.display(), spec.target_mount, spec.order);
        if let Some(m) = self.models.get(&key) {
            return Ok(m.clone());
        }
        let built = crate::app::model_file::load_model_of_order(path, spec.target_mount.as_deref(), spec.order)
            .map_err(|e| err(e.to_string()))?;
        let target = built.mounts[built.system.target_mount()].model.clone();
        let resolved = ModelSpec { file: Some(path.to_path_buf()), ..spec.clone() };
        let (system, mounts) = (built.system, built.mounts);
        let m = Arc::new(Model { key: key.clone(), system, target, mounts, spec: resolved });
        self.models.insert(key, m.clone());
        Ok(m)
    }

    fn grid(&mut self, model: &Model, settings: &ContinuationSettings) -> Arc<LevelGrid> {
        let key = band_key(model, settings);
        self.grids
            .entry(key)
            .or_insert_with(|| {
                Arc::new(LevelGrid::new(
                    &model.system,
                    &GridSettings {
                        freq_from_hz: settings.freq_from_hz,
                        freq_to_hz: settings.freq_to_hz,
                        ..Default::default()
                    },
                ))
            })
            .clone()
    }

    /// A two-mount model's level set over the band (force-independent: every level shares it).
    fn two_mount_set(&mut self, model: &Model, settings: &ContinuationSettings) -> Arc<TwoMountSet> {
        let key = band_key(model, settings);
        self.two_mount_sets
            .entry(key)
            .or_insert_with(|| Arc::new(crate::analysis::isolated::two_mount_level_set(&model.system, settings)))
            .clone()
    }

    /// Starts solving the cases not solved yet, in parallel and in the background (with their
    /// isolated branches if `with_isolated`); [`Workspace::solve`] takes each as it is needed,
    /// so a panel's curves go out one by one while the later ones are still being computed.
    /// Each case is independent and deterministic: the result does not depend on the threads.
    pub fn prefetch(
        &mut self,
        model: &Arc<Model>,
        settings: &ContinuationSettings,
        levels: &[f64],
        target_is_force: bool,
        with_isolated: bool,
    ) {
        use rayon::prelude::*;
        let missing: Vec<(f64, String)> = levels
            .iter()
            .map(|&l| (l, solution_key(model, settings, l, target_is_force)))
            .filter(|(_, k)| !self.solutions.contains_key(k) && !self.pending.contains_key(k))
            .collect();
        if missing.is_empty() {
            return;
        }
        // The grid of one mount's level set is force-independent, and so is the two-mount one;
        // a model with several mounts has no use for the first.
        let sets = if model.system.is_multi_mount() {
            LevelSets::Mounts(
                (with_isolated && model.system.mounts.len() == 2).then(|| self.two_mount_set(model, settings)),
            )
        } else {
            LevelSets::OneMount(self.grid(model, settings))
        };
        let mut jobs = Vec::new();
        for (l, k) in missing {
            let (tx, rx) = channel();
            self.pending.insert(k, rx);
            jobs.push((l, tx));
        }
        let (model, settings, cancel) = (model.clone(), settings.clone(), self.cancel.clone());
        std::thread::spawn(move || {
            jobs.into_par_iter().for_each(|(l, tx)| {
                let mut forward = Forward { tx: tx.clone(), cancel: cancel.clone() };
                let mut r = solve_case(&model.system, &settings, l, target_is_force, &mut forward);
                let iso = r.as_mut().ok().and_then(|sol| {
                    let iso = check_case(&model.system, &settings, &sets, sol, with_isolated)?;
                    Some((isolated_key(&model, &settings, sol.force), iso))
                });
                let _ = tx.send(Message::Done(Box::new((r, iso))));
            });
        });
    }

    /// Waits for a case solving in the background, passing its steps to `observer` as they
    /// arrive (and the observer's Ctrl-C to the sweeps), and files its results.
    fn collect(&mut self, key: &str, context: &str, observer: &mut dyn RunObserver) {
        if let Some(rx) = self.pending.remove(key) {
            let (r, iso) = loop {
                if observer.cancelled() {
                    self.cancel.store(true, Ordering::Relaxed);
                }
                match rx.recv() {
                    Ok(Message::Step(record)) => observer.step(context, &record),
                    Ok(Message::Done(solved)) => break *solved,
                    Err(_) => break (Err(AnalysisError::Invalid("a solver thread failed".into())), None),
                }
            };
            if let Some((k, v)) = iso {
                self.isolated.insert(k, Arc::new(v));
            }
            self.solutions.insert(key.to_string(), Arc::new(r));
        }
    }

    /// The nonlinear solution for a target `X_max` (`target_is_force = false`) or a force; its
    /// steps go to the observer live, while it is computed (a solution computed before is not
    /// replayed).
    pub fn solve(
        &mut self,
        model: &Arc<Model>,
        settings: &ContinuationSettings,
        level: f64,
        target_is_force: bool,
        context: &str,
        observer: &mut dyn RunObserver,
    ) -> Arc<Result<Solution, AnalysisError>> {
        let key = solution_key(model, settings, level, target_is_force);
        if !self.solutions.contains_key(&key) && !self.pending.contains_key(&key) {
            self.prefetch(model, settings, &[level], target_is_force, false);
        }
        self.collect(&key, context, observer);
        self.solutions[&key].clone()
    }

    /// Isolated branches (level set) at a solution's force.
    pub fn isolated(&mut self, model: &Model, settings: &ContinuationSettings, sol: &Solution) -> Arc<IsolatedSearch> {
        let key = isolated_key(model, settings, sol.force);
        if let Some(v) = self.isolated.get(&key) {
            return v.clone();
        }
        if model.system.is_multi_mount() {
            let set = (model.system.mounts.len() == 2).then(|| self.two_mount_set(model, settings));
            let v = Arc::new(isolated_of_mounts(&model.system, settings, set.as_deref(), sol).0);
            self.isolated.insert(key, v.clone());
            return v;
        }
        let grid = self.grid(model, settings);
        let iso = isolated_from(&model.system, settings, &grid.branches(&model.system, sol.force), sol);
        let v = Arc::new(iso);
        self.isolated.insert(key, v.clone());
        v
    }
}
