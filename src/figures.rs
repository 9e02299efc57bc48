//! Computes a scenario into a [`Figure`]: linear FRFs, nonlinear responses for each `X_max`
//! (branches split at turning points, isolated branches from the level set, maxima), ad hoc
//! comparisons, stiffness spectra, fits, backbones and the convergence study, with the
//! figure's numbers as markdown and JSON. Solutions shared between panels are computed once.
//! Watchers get every continuation step and every finished series through [`RunObserver`].

use crate::analysis::{
    fit_classical_backbones, force_for_x_max, isolated_branches, largest_converging_force, linear_modes_hz,
    nearest_mode, sweep_x_max, AnalysisError, IsolatedBranch,
};
use crate::continuation::{local_maxima, sweep, ContinuationSettings, StepRecord, Sweep, TWO_PI};
use crate::figure::{
    monotone_pieces, Axis, Figure, LevelSetLevel, LevelSetPicture, LineStyle, Panel, Series, SeriesRole,
};
use crate::hbm::HbmProblem;
use crate::levelset::{GridSettings, LevelGrid};
use crate::linear::{linear_frf, linspace, receptance};
use crate::mount::{QuasiLinearMount, Transfer};
use crate::scenario::{ModelSpec, PanelKind, PanelSpec, Quantity, Scenario};
use crate::system::{quarter_vehicle, system_a, system_b, Bodies, ForceOn, System, SystemKind};
use crate::table::{paper_table, MountKind, MountTable};
use nalgebra::Complex;
use serde_json::{json, Value};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::sync::Arc;

/// What a run reports while it works.
pub trait RunObserver {
    fn figure_started(&mut self, _scenario: &Scenario) {}
    /// A continuation step; `context` says which curve (`fig8 (a) X_max = 1.5 mm p-p`).
    fn step(&mut self, _context: &str, _record: &StepRecord) {}
    /// A curve is finished (possibly before its panel is).
    fn series_done(&mut self, _figure_id: &str, _spec: &PanelSpec, _panel: &Panel, _series: &Series) {}
    /// A note for the log (forces found, stops, isolated branches).
    fn note(&mut self, _figure_id: &str, _text: &str) {}
    fn figure_done(&mut self, _figure: &Figure) {}
    /// Asked between curves: stop the run (Ctrl-C)?
    fn cancelled(&self) -> bool {
        false
    }
}

pub struct NoRunObserver;
impl RunObserver for NoRunObserver {}

#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    #[error("{path}: {field}: {message}")]
    Model { path: String, field: String, message: String },
    #[error("{path}: panel {panel}: {error}")]
    Analysis { path: String, panel: String, error: AnalysisError },
    #[error("{path}: interrupted")]
    Cancelled { path: String },
}

impl FigureError {
    /// Whether the error is in what the user gave (file, field, value) rather than in a solve.
    pub fn is_input_error(&self) -> bool {
        matches!(self, FigureError::Model { .. })
    }
}

/// A resolved model: the system and its mount, shared by the panels that use it.
pub struct Model {
    pub key: String,
    pub system: System,
    pub mount: QuasiLinearMount,
    pub table: MountTable,
    pub spec: ModelSpec,
}

/// One solved nonlinear case.
pub struct Solution {
    pub force: f64,
    pub sweep: Sweep,
    pub x_max_pp_m: f64,
    pub x_max_freq_hz: f64,
}

/// Caches models, level grids and solutions across the panels and figures of a run.
#[derive(Default)]
pub struct Workspace {
    models: HashMap<String, Arc<Model>>,
    grids: HashMap<String, Arc<LevelGrid>>,
    solutions: HashMap<String, Arc<Result<Solution, AnalysisError>>>,
    isolated: HashMap<String, Arc<Vec<IsolatedBranch>>>,
    /// Cases being solved in the background, each delivered on its own channel.
    pending: HashMap<String, std::sync::mpsc::Receiver<Solved>>,
}

/// A solved case and, where asked for, its isolated branches.
type Solved = (Result<Solution, AnalysisError>, Option<(String, Vec<IsolatedBranch>)>);

fn solution_key(model: &Model, settings: &ContinuationSettings, level: f64, target_is_force: bool) -> String {
    format!("{}|{}|{}|{level}|{target_is_force}", model.key, settings.freq_from_hz, settings.freq_to_hz)
}

/// Isolated branches at `force`: found by the level set, traced by continuation.
fn isolated_of(
    system: &System,
    settings: &ContinuationSettings,
    grid: &LevelGrid,
    force: f64,
    x_max_pp_m: f64,
) -> Vec<IsolatedBranch> {
    let branches = grid.branches(system, force);
    let mut iso = isolated_branches(system, force, &branches, x_max_pp_m);
    crate::analysis::trace_isolated_branches(system, force, settings, &mut iso);
    iso
}

fn isolated_key(model: &Model, settings: &ContinuationSettings, force: f64) -> String {
    format!("{}|{}|{}|{force}", model.key, settings.freq_from_hz, settings.freq_to_hz)
}

/// Solves one case: the force for a target `X_max` (or the given force) and its sweep.
fn solve_case(
    system: &System,
    settings: &ContinuationSettings,
    level: f64,
    target_is_force: bool,
) -> Result<Solution, AnalysisError> {
    let (force, sw) = if target_is_force {
        (level, sweep(&HbmProblem::new(system, level), settings, &mut crate::continuation::NoObserver)?)
    } else {
        let r = force_for_x_max(system, level * 1e-3, settings)?;
        (r.force, r.sweep)
    };
    let (x_max_freq_hz, x_max_pp_m) = sweep_x_max(&HbmProblem::new(system, force), &sw, settings);
    Ok(Solution { force, sweep: sw, x_max_pp_m, x_max_freq_hz })
}

/// The accepted steps of a finished sweep, for watchers of the continuation.
fn emit_steps(observer: &mut dyn RunObserver, context: &str, sweep: &Sweep) {
    for (i, p) in sweep.points.iter().enumerate() {
        observer.step(
            context,
            &StepRecord {
                step_index: i,
                freq_hz: p.freq_hz(),
                x_pp_mm: p.x_pp_m * 1e3,
                step_length: p.step,
                newton_iters: p.newton_iters,
                accepted: true,
            },
        );
    }
}

fn settings_for(scenario: &Scenario) -> ContinuationSettings {
    ContinuationSettings { freq_from_hz: scenario.band.from_hz, freq_to_hz: scenario.band.to_hz, ..Default::default() }
}

fn force_letter(system: &System) -> &'static str {
    if system.forcing[0] == 1.0 && system.dim() == 3 {
        "Fc"
    } else {
        "Fe"
    }
}

fn response_label(name: &str) -> &'static str {
    match name {
        "xe" => "Xe",
        "xc" => "Xc",
        _ => "X",
    }
}

impl Workspace {
    pub fn model(&mut self, scenario: &Scenario, spec: &ModelSpec, field: &str) -> Result<Arc<Model>, FigureError> {
        let path = scenario.source.display().to_string();
        let err = |message: String| FigureError::Model { path: path.clone(), field: field.to_string(), message };
        let kind = spec.mount.ok_or_else(|| err("no mount given".into()))?;
        let order = spec.order.unwrap_or(match kind {
            MountKind::InertiaTrack => 3,
            MountKind::FreeDecoupler => 2,
        });
        let system_kind = spec.system.unwrap_or(SystemKind::A);
        let force_on = spec.force_on.unwrap_or(ForceOn::Engine);
        let table_path = spec.table.as_ref().map(|p| scenario.resolve(p));
        let defaults = Bodies::default();
        let bodies = Bodies {
            m_e_kg: spec.m_e_kg.unwrap_or(defaults.m_e_kg),
            m_c_kg: spec.m_c_kg.unwrap_or(defaults.m_c_kg),
            k_c_n_per_m: spec.k_c_n_per_m.unwrap_or(defaults.k_c_n_per_m),
            c_c_n_s_per_m: spec.c_c_n_s_per_m.unwrap_or(defaults.c_c_n_s_per_m),
        };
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
        let m = Arc::new(Model { key: key.clone(), system, mount, table, spec: resolved });
        self.models.insert(key, m.clone());
        Ok(m)
    }

    fn grid(&mut self, model: &Model, settings: &ContinuationSettings) -> Arc<LevelGrid> {
        let key = format!("{}|{}|{}", model.key, settings.freq_from_hz, settings.freq_to_hz);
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
        let grid = with_isolated.then(|| self.grid(model, settings));
        let mut jobs = Vec::new();
        for (l, k) in missing {
            let (tx, rx) = std::sync::mpsc::channel();
            self.pending.insert(k, rx);
            jobs.push((l, tx));
        }
        let (model, settings) = (model.clone(), settings.clone());
        std::thread::spawn(move || {
            jobs.into_par_iter().for_each(|(l, tx)| {
                let r = solve_case(&model.system, &settings, l, target_is_force);
                let iso = match (&r, &grid) {
                    (Ok(sol), Some(grid)) => Some((
                        isolated_key(&model, &settings, sol.force),
                        isolated_of(&model.system, &settings, grid, sol.force, sol.x_max_pp_m),
                    )),
                    _ => None,
                };
                let _ = tx.send((r, iso));
            });
        });
    }

    /// Waits for a case solving in the background and files its results.
    fn collect(&mut self, key: &str) {
        if let Some(rx) = self.pending.remove(key) {
            let (r, iso) =
                rx.recv().unwrap_or_else(|_| (Err(AnalysisError::Invalid("a solver thread failed".into())), None));
            if let Some((k, v)) = iso {
                self.isolated.insert(k, Arc::new(v));
            }
            self.solutions.insert(key.to_string(), Arc::new(r));
        }
    }

    /// The nonlinear solution for a target `X_max` (`target_is_force = false`) or a force; its
    /// steps go to the observer.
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
        self.collect(&key);
        let r = self.solutions[&key].clone();
        if let Ok(sol) = r.as_ref() {
            emit_steps(observer, context, &sol.sweep);
        }
        r
    }

    /// Isolated branches (level set) at a solution's force.
    pub fn isolated(
        &mut self,
        model: &Model,
        settings: &ContinuationSettings,
        sol: &Solution,
    ) -> Arc<Vec<IsolatedBranch>> {
        let key = isolated_key(model, settings, sol.force);
        if let Some(v) = self.isolated.get(&key) {
            return v.clone();
        }
        let grid = self.grid(model, settings);
        let iso = isolated_of(&model.system, settings, &grid, sol.force, sol.x_max_pp_m);
        let v = Arc::new(iso);
        self.isolated.insert(key, v.clone());
        v
    }
}

fn level_label(spec: &PanelSpec, level: f64, system: &System) -> String {
    if spec.x_max_pp_mm.is_empty() {
        format!("F = {level} N")
    } else if system.dim() == 2 && spec.response.as_deref() == Some("xe") && spec.quantity == Some(Quantity::Amplitude)
    {
        format!("X_emax = {level} mm p-p")
    } else {
        format!("X_max = {level} mm p-p")
    }
}

fn finite_range(values: impl Iterator<Item = f64>, log: bool) -> [f64; 2] {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite() && (!log || *v > 0.0)) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return [0.0, 1.0];
    }
    if log {
        [10f64.powf(lo.log10().floor()), 10f64.powf(hi.log10().ceil())]
    } else {
        let pad = 0.05 * (hi - lo).max(hi.abs() * 1e-3).max(1e-12);
        [if lo >= 0.0 && lo - pad < 0.0 { 0.0 } else { lo - pad }, hi + pad]
    }
}

fn unwrap_phase(values: &mut [f64]) {
    for i in 1..values.len() {
        while values[i] - values[i - 1] > 180.0 {
            values[i] -= 360.0;
        }
        while values[i] - values[i - 1] < -180.0 {
            values[i] += 360.0;
        }
    }
}

/// `y` of a response from a complex amplitude per unit force: magnitude (m/N) or phase (deg).
fn response_value(quantity: Quantity, z_per_force: Complex<f64>, force: f64) -> f64 {
    match quantity {
        Quantity::Phase => z_per_force.arg().to_degrees(),
        Quantity::Amplitude => 2.0 * z_per_force.norm() * force * 1e3,
        _ => z_per_force.norm(),
    }
}

struct PanelBuilder {
    panel: Panel,
}

impl PanelBuilder {
    fn push(&mut self, series: Series, figure_id: &str, spec: &PanelSpec, observer: &mut dyn RunObserver) {
        observer.series_done(figure_id, spec, &self.panel, &series);
        self.panel.series.push(series);
    }

    fn finish(mut self) -> Panel {
        let log = self.panel.y.log;
        self.panel.y.range =
            finite_range(self.panel.series.iter().flat_map(|s| s.pieces.iter().flatten().map(|p| p[1])), log);
        if !self.panel.x_is_frequency && self.panel.x.range[1] <= self.panel.x.range[0] {
            self.panel.x.range =
                finite_range(self.panel.series.iter().flat_map(|s| s.pieces.iter().flatten().map(|p| p[0])), false);
        }
        self.panel
    }
}

/// `Fig. 8(b) Xc/Fe` for a panel lettered like the paper's; `Table 2: ...` for a named one.
pub fn panel_title(scenario: &Scenario, spec: &PanelSpec) -> String {
    if spec.id.chars().count() <= 2 {
        format!("{}({}) {}", scenario.title, spec.id, spec.title)
    } else if scenario.title == spec.id {
        format!("{}: {}", spec.id, spec.title)
    } else {
        format!("{}, {}: {}", scenario.title, spec.id, spec.title)
    }
}

/// Computes every panel of a scenario.
pub fn compute_figure(
    scenario: &Scenario,
    workspace: &mut Workspace,
    observer: &mut dyn RunObserver,
) -> Result<Figure, FigureError> {
    observer.figure_started(scenario);
    let settings = settings_for(scenario);
    let mut fig = Figure {
        id: scenario.id.clone(),
        title: scenario.title.clone(),
        caption: scenario.caption.clone(),
        panels: Vec::new(),
        level_sets: Vec::new(),
        markdown: format!("# {}\n\n{}\n\n", scenario.title, scenario.caption),
        summary: json!({ "id": scenario.id, "title": scenario.title, "panels": [] }),
        warnings: Vec::new(),
    };
    let path = scenario.source.display().to_string();
    for (index, spec) in scenario.panels.iter().enumerate() {
        if observer.cancelled() {
            return Err(FigureError::Cancelled { path: path.clone() });
        }
        let field = format!("panel {}", spec.id);
        let model_spec = spec.model.over(&scenario.model);
        check_levels(scenario, workspace, spec, index, &model_spec, &mut fig)?;
        let title = panel_title(scenario, spec);
        let mut md = String::new();
        let mut summary = json!({ "id": spec.id, "title": title });
        let analysis_err = |error| FigureError::Analysis { path: path.clone(), panel: spec.id.clone(), error };
        let panel = match spec.kind {
            PanelKind::FitTable => {
                fit_table_markdown(scenario, &model_spec, workspace, spec, &mut md, &mut summary, &field)?;
                None
            }
            PanelKind::Convergence => Some(convergence_panel(
                scenario,
                workspace,
                &model_spec,
                spec,
                &title,
                &settings,
                &mut md,
                &mut summary,
                &field,
                observer,
            )?),
            PanelKind::Backbone => {
                Some(backbone_panel(scenario, workspace, spec, &title, &settings, &mut md, &mut summary, observer)?)
            }
            _ => {
                let model = workspace.model(scenario, &model_spec, &field)?;
                Some(match spec.kind {
                    PanelKind::Stiffness => stiffness_panel(scenario, &model, spec, &title, observer),
                    PanelKind::KuFit => ku_fit_panel(scenario, &model, spec, &title, &mut md, observer),
                    PanelKind::LinearFrf => linear_panel(scenario, &model, spec, &title, observer),
                    PanelKind::Nonlinear => nonlinear_panel(
                        scenario,
                        workspace,
                        &model,
                        spec,
                        &title,
                        &settings,
                        &mut md,
                        &mut summary,
                        &mut fig,
                        observer,
                    )
                    .map_err(analysis_err)?,
                    PanelKind::AdHoc => adhoc_panel(
                        scenario,
                        workspace,
                        &model,
                        spec,
                        &title,
                        &settings,
                        &mut md,
                        &mut summary,
                        observer,
                    )
                    .map_err(analysis_err)?,
                    _ => unreachable!(),
                })
            }
        };
        if !md.is_empty() {
            let _ = write!(fig.markdown, "## {title}\n\n{md}\n");
        }
        fig.summary["panels"].as_array_mut().unwrap().push(summary);
        if let Some(p) = panel {
            fig.panels.push(p);
        }
    }
    if !fig.warnings.is_empty() {
        fig.markdown.push_str("## Warnings\n\n");
        for w in &fig.warnings {
            let _ = writeln!(fig.markdown, "- {w}");
        }
    }
    fig.markdown.push_str(
        "\nFrequencies in Hz; amplitudes peak-to-peak (mm p-p); forces zero-to-peak (N). Normalized responses are \
         response amplitude (0-p) over force, m/N.\n",
    );
    observer.figure_done(&fig);
    Ok(fig)
}

/// Targets beyond the amplitudes where the fitted parameters stay positive are input errors;
/// targets beyond the data's amplitudes (extrapolated fits) are warnings.
fn check_levels(
    scenario: &Scenario,
    ws: &mut Workspace,
    spec: &PanelSpec,
    index: usize,
    model_spec: &ModelSpec,
    fig: &mut Figure,
) -> Result<(), FigureError> {
    if spec.x_max_pp_mm.is_empty() || !matches!(spec.kind, PanelKind::Nonlinear | PanelKind::AdHoc) {
        return Ok(());
    }
    let model = ws.model(scenario, model_spec, &format!("panel {}", spec.id))?;
    for &x in &spec.x_max_pp_mm {
        if let Some((name, _)) = model.system.violated_constraint(x * 1e-3) {
            let limit = model.system.amplitude_limit(x * 1e-3).map_or(0.0, |l| l.0 * 1e3);
            return Err(FigureError::Model {
                path: scenario.source.display().to_string(),
                field: format!("panel[{index}] ({}).x_max_pp_mm", spec.id),
                message: format!(
                    "X_max = {x} mm p-p lies where {name} <= 0 (the order-{} fit is positive only below {limit:.3} mm p-p): lower the target or change the order",
                    model.mount.order
                ),
            });
        }
        if let Some((lo, hi)) = model.system.data_range_pp_m {
            if x * 1e-3 > hi * (1.0 + 1e-9) || x * 1e-3 < lo * (1.0 - 1e-9) {
                fig.warnings.push(format!(
                    "panel {}: X_max = {x} mm p-p is outside the data's amplitudes ({} to {} mm p-p): the fit is extrapolated",
                    spec.id,
                    lo * 1e3,
                    hi * 1e3
                ));
            }
        }
    }
    Ok(())
}

fn freq_axis(scenario: &Scenario) -> Axis {
    Axis {
        label: "Frequency".into(),
        unit: "Hz".into(),
        range: [scenario.band.from_hz, scenario.band.to_hz],
        log: false,
    }
}

fn y_axis(quantity: Quantity, label: String) -> Axis {
    match quantity {
        Quantity::Phase => {
            Axis { label: format!("Phase of {label}"), unit: "deg".into(), range: [0.0, 0.0], log: false }
        }
        Quantity::Amplitude => Axis { label, unit: "mm p-p".into(), range: [0.0, 0.0], log: false },
        Quantity::LossAngle => Axis { label: "Loss angle".into(), unit: "deg".into(), range: [0.0, 0.0], log: false },
        Quantity::Magnitude => Axis { label: format!("|{label}|"), unit: "m/N".into(), range: [0.0, 0.0], log: true },
    }
}

fn stiffness_panel(
    scenario: &Scenario,
    model: &Model,
    spec: &PanelSpec,
    title: &str,
    obs: &mut dyn RunObserver,
) -> Panel {
    let quantity = spec.quantity.unwrap_or(Quantity::Magnitude);
    let mut b = PanelBuilder {
        panel: Panel {
            id: spec.id.clone(),
            title: title.to_string(),
            x: freq_axis(scenario),
            y: match quantity {
                Quantity::LossAngle | Quantity::Phase => y_axis(Quantity::LossAngle, String::new()),
                _ => Axis { label: "|K|".into(), unit: "N/mm".into(), range: [0.0, 0.0], log: false },
            },
            series: Vec::new(),
            x_is_frequency: true,
        },
    };
    let freqs = linspace(scenario.band.from_hz, scenario.band.to_hz, scenario.band.points);
    let t = &model.table;
    for (k, &x) in t.x_pp_mm.iter().enumerate() {
        // Eq. (9) with the table's column at X (averages for the inertia track's other
        // parameters, as in Fig. 3b), or Eq. (27) with the column (Fig. 11b).
        let column = column_mount(t, k, &model.mount);
        let pts: Vec<[f64; 2]> = freqs
            .iter()
            .map(|&f| {
                let kk = column.eval(Complex::new(0.0, TWO_PI * f), x * 1e-3);
                [
                    f,
                    if matches!(quantity, Quantity::LossAngle | Quantity::Phase) {
                        kk.arg().to_degrees()
                    } else {
                        kk.norm() * 1e-3
                    },
                ]
            })
            .collect();
        let s = Series::new(format!("x_{x}"), format!("X = {x} mm p-p"), SeriesRole::Fit, k, vec![pts]);
        b.push(s, &scenario.id, spec, obs);
    }
    b.finish()
}

/// The mount of one table column: per-amplitude parameters (inertia track: `k_u` from the
/// column, the other parameters averaged as the paper does).
fn column_mount(t: &MountTable, k: usize, fitted: &QuasiLinearMount) -> Transfer {
    let mut m = fitted.clone();
    let avg = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let c = crate::poly::Poly::constant;
    let pick = |v: &[f64], averaged: bool| if averaged { avg(v) } else { v[k] };
    let it = t.mount == MountKind::InertiaTrack;
    m.params.k_r = c(pick(&t.k_r_n_per_mm, it) * 1e3);
    m.params.c_r = c(pick(&t.c_r_n_s_per_m, it));
    m.params.k_u = c(t.k_u_n_per_mm[k] * 1e3);
    m.params.c_ie = c(pick(&t.c_ie_n_s_per_m, it));
    m.params.m_ie = c(pick(&t.m_ie_kg, it));
    m.params.c_de = t.c_de_n_s_per_m.as_ref().map(|v| c(v[k]));
    m.transfer()
}

fn ku_fit_panel(
    scenario: &Scenario,
    model: &Model,
    spec: &PanelSpec,
    title: &str,
    md: &mut String,
    obs: &mut dyn RunObserver,
) -> Panel {
    let t = &model.table;
    let mut b = PanelBuilder {
        panel: Panel {
            id: spec.id.clone(),
            title: title.to_string(),
            x: Axis { label: "X".into(), unit: "mm p-p".into(), range: [0.0, 0.0], log: false },
            y: Axis { label: "k_u".into(), unit: "N/mm".into(), range: [0.0, 0.0], log: false },
            series: Vec::new(),
            x_is_frequency: false,
        },
    };
    let pts: Vec<[f64; 2]> = t.x_pp_mm.iter().zip(&t.k_u_n_per_mm).map(|(&x, &k)| [x, k]).collect();
    b.push(
        Series {
            name: "table".into(),
            label: "estimated parameters (table)".into(),
            role: SeriesRole::Data,
            style: LineStyle::Solid,
            colour: 0,
            pieces: vec![pts],
        },
        &scenario.id,
        spec,
        obs,
    );
    let orders = if spec.orders.is_empty() { vec![1, 2, 3, 4] } else { spec.orders.clone() };
    let lo = t.x_pp_mm.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = t.x_pp_mm.iter().cloned().fold(0.0, f64::max);
    md.push_str("| n | a0 | a1 | a2 | a3 | a4 | r |\n|---|---|---|---|---|---|---|\n");
    for (i, &n) in orders.iter().enumerate() {
        let Ok(fit) = crate::poly::polyfit(&t.x_pp_mm, &t.k_u_n_per_mm, n) else { continue };
        let mut cells: Vec<String> = fit.poly.coeffs.iter().map(|c| format!("{c:.1}")).collect();
        cells.resize(5, String::new());
        let _ = writeln!(md, "| {n} | {} | {:.4} |", cells.join(" | "), fit.r);
        let xs = linspace(lo, hi, 200);
        let pts = xs.iter().map(|&x| [x, fit.poly.eval(x)]).collect();
        let label = ["first", "second", "third", "fourth", "fifth", "sixth"].get(n - 1).unwrap_or(&"higher");
        b.push(
            Series {
                name: format!("order_{n}"),
                label: format!("k_u(X) of {label}-order polynomial"),
                role: SeriesRole::Fit,
                style: LineStyle::nth(i),
                colour: i + 1,
                pieces: vec![pts],
            },
            &scenario.id,
            spec,
            obs,
        );
    }
    b.finish()
}

fn linear_panel(scenario: &Scenario, model: &Model, spec: &PanelSpec, title: &str, obs: &mut dyn RunObserver) -> Panel {
    let quantity = spec.quantity.unwrap_or(Quantity::Magnitude);
    let system = &model.system;
    let response = spec.response.as_deref().unwrap_or("xe");
    let sel = &system.response(response).expect("validated response").selector;
    let label = format!("{}/{}", response_label(response), force_letter(system));
    let mut b = PanelBuilder {
        panel: Panel {
            id: spec.id.clone(),
            title: title.to_string(),
            x: freq_axis(scenario),
            y: y_axis(quantity, label),
            series: Vec::new(),
            x_is_frequency: true,
        },
    };
    let freqs = linspace(scenario.band.from_hz, scenario.band.to_hz, scenario.band.points);
    let it = model.mount.kind == MountKind::InertiaTrack;
    for (i, &x) in spec.frozen_x_pp_mm.iter().enumerate() {
        let frf = linear_frf(system, sel, &freqs, x * 1e-3);
        let pts = frf
            .iter()
            .map(|p| [p.freq_hz, if quantity == Quantity::Phase { p.phase_deg } else { p.magnitude_m_per_n }])
            .collect();
        let s = Series::new(
            format!("x_{x}"),
            if it { format!("k_u at X = {x} mm p-p") } else { format!("X = {x} mm p-p") },
            SeriesRole::Linear,
            i,
            vec![pts],
        );
        b.push(s, &scenario.id, spec, obs);
    }
    b.finish()
}

/// Points `[freq_hz, y]` of a response along a sweep.
fn sweep_curve(system: &System, sol: &Solution, selector: &[f64], quantity: Quantity) -> Vec<[f64; 2]> {
    let problem = HbmProblem::new(system, sol.force);
    let mut pts: Vec<[f64; 2]> = sol
        .sweep
        .points
        .iter()
        .map(|p| {
            let (s, c) = problem.harmonic(&p.xi, selector);
            // q = Re(Z e^{iwt}) with Z = c - i s.
            let z = Complex::new(c, -s) / sol.force;
            [p.freq_hz(), response_value(quantity, z, sol.force)]
        })
        .collect();
    if quantity == Quantity::Phase {
        let mut ph: Vec<f64> = pts.iter().map(|p| p[1]).collect();
        unwrap_phase(&mut ph);
        for (p, v) in pts.iter_mut().zip(ph) {
            p[1] = v;
        }
    }
    pts
}

#[allow(clippy::too_many_arguments)]
fn nonlinear_panel(
    scenario: &Scenario,
    ws: &mut Workspace,
    model: &Arc<Model>,
    spec: &PanelSpec,
    title: &str,
    settings: &ContinuationSettings,
    md: &mut String,
    summary: &mut Value,
    fig: &mut Figure,
    obs: &mut dyn RunObserver,
) -> Result<Panel, AnalysisError> {
    let quantity = spec.quantity.unwrap_or(Quantity::Magnitude);
    let system = &model.system;
    let response = spec.response.as_deref().unwrap_or("xe");
    let sel = system.response(response).expect("validated response").selector.clone();
    let label = format!("{}/{}", response_label(response), force_letter(system));
    let y = if quantity == Quantity::Amplitude {
        y_axis(quantity, response_label(response).to_string())
    } else {
        y_axis(quantity, label)
    };
    let mut b = PanelBuilder {
        panel: Panel {
            id: spec.id.clone(),
            title: title.to_string(),
            x: freq_axis(scenario),
            y,
            series: Vec::new(),
            x_is_frequency: true,
        },
    };
    let (levels, is_force) =
        if spec.x_max_pp_mm.is_empty() { (spec.force_n.clone(), true) } else { (spec.x_max_pp_mm.clone(), false) };
    let modes = linear_modes_hz(system, system.data_range_pp_m.map_or(1e-3, |r| r.0));
    ws.prefetch(model, settings, &levels, is_force, spec.isolated || scenario.level_set);
    let mut rows = Vec::new();
    let mut picture = LevelSetPicture {
        title: format!("{} (w, X) level set: every branch of G(w, X) = F", title),
        levels: Vec::new(),
        freq_range_hz: [scenario.band.from_hz, scenario.band.to_hz],
        x_range_pp_mm: [0.0, 0.0],
    };
    let _ = writeln!(md, "System: {}; response {}.\n", system.name, response_label(response));
    md.push_str("| level | F (N, 0-p) | X_max (mm p-p) at (Hz) | local maxima of the response: Hz (mm p-p, mode) | sweep | isolated branches |\n|---|---|---|---|---|---|\n");
    for (i, &level) in levels.iter().enumerate() {
        if obs.cancelled() {
            break;
        }
        let lab = level_label(spec, level, system);
        let context = format!("{} {}", title, lab);
        let sol = ws.solve(model, settings, level, is_force, &context, obs);
        let sol = match sol.as_ref() {
            Ok(s) => s,
            Err(AnalysisError::Unreachable { target_pp_mm, why }) => {
                let w = format!("{title}: no force gives X_max = {target_pp_mm} mm p-p ({why}); the curve is left out");
                obs.note(&scenario.id, &w);
                fig.warnings.push(w);
                let _ = writeln!(md, "| {lab} | — | unreachable: {why} | | | |");
                rows.push(json!({ "label": lab, "reachable": false, "why": why }));
                continue;
            }
            Err(e) => return Err(e.clone()),
        };
        let isolated =
            if spec.isolated || scenario.level_set { ws.isolated(model, settings, sol) } else { Arc::new(Vec::new()) };
        let pts = sweep_curve(system, sol, &sel, quantity);
        let s = Series::new(format!("level_{level}"), lab.clone(), SeriesRole::Nonlinear, i, monotone_pieces(&pts));
        b.push(s, &scenario.id, spec, obs);
        if !sol.sweep.stop.is_completed() {
            let w = format!("{title} {lab}: {}", sol.sweep.stop.describe());
            obs.note(&scenario.id, &w);
            fig.warnings.push(w);
        }
        // Isolated branches at this force (level set).
        if spec.isolated {
            // Branches whose maximum lies beyond the data's amplitudes come from extrapolating
            // the fit (typically up to where k_u(X) vanishes): reported in the notes, not drawn.
            for (k, iso) in isolated.iter().enumerate().filter(|(_, b)| !b.beyond_data_range) {
                let ipts: Vec<[f64; 2]> = iso
                    .points
                    .iter()
                    .filter_map(|p| {
                        let z = receptance(system, &sel, TWO_PI * p.freq_hz, p.x_pp_m)?;
                        Some([p.freq_hz, response_value(quantity, z, sol.force)])
                    })
                    .collect();
                let mut flags = Vec::new();
                if iso.exceeds_x_max {
                    flags.push("exceeds X_max");
                }
                let s = Series {
                    name: format!("level_{level}_isolated_{k}"),
                    label: format!(
                        "{lab}, isolated branch{}",
                        if flags.is_empty() { String::new() } else { format!(" ({})", flags.join(", ")) }
                    ),
                    role: SeriesRole::Isolated,
                    style: LineStyle::nth(i),
                    colour: i,
                    pieces: monotone_pieces(&ipts),
                };
                b.push(s, &scenario.id, spec, obs);
            }
        }
        let problem = HbmProblem::new(system, sol.force);
        let maxima = local_maxima(&problem, &sol.sweep, &sel, settings);
        if spec.maxima && quantity != Quantity::Phase {
            let mpts = maxima
                .iter()
                .map(|m| {
                    let v = if quantity == Quantity::Amplitude {
                        m.amplitude_pp_m * 1e3
                    } else {
                        0.5 * m.amplitude_pp_m / sol.force
                    };
                    [m.freq_hz, v]
                })
                .collect();
            let s = Series::new(
                format!("level_{level}_maxima"),
                format!("○, local maxima at {lab}"),
                SeriesRole::Maxima,
                i,
                vec![mpts],
            );
            b.push(s, &scenario.id, spec, obs);
        }
        let peaks: Vec<String> = maxima
            .iter()
            .map(|m| {
                format!(
                    "{:.3} ({:.4}, {})",
                    m.freq_hz,
                    m.amplitude_pp_m * 1e3,
                    nearest_mode(m.freq_hz, &modes).map_or("-".into(), |v| v.to_string())
                )
            })
            .collect();
        let iso_text: Vec<String> = isolated
            .iter()
            .map(|b| {
                format!(
                    "max {:.4} mm at {:.2} Hz{}{}",
                    b.max_x_pp_mm,
                    b.max_freq_hz,
                    if b.exceeds_x_max { ", exceeds X_max" } else { "" },
                    if b.beyond_data_range { ", beyond the data" } else { "" }
                )
            })
            .collect();
        let _ = writeln!(
            md,
            "| {lab} | {:.3} | {:.4} at {:.3} | {} | {} points, {} | {} |",
            sol.force,
            sol.x_max_pp_m * 1e3,
            sol.x_max_freq_hz,
            peaks.join("; "),
            sol.sweep.points.len(),
            sol.sweep.stop.describe(),
            if iso_text.is_empty() { "none".into() } else { iso_text.join("; ") }
        );
        rows.push(json!({
            "label": lab,
            "reachable": true,
            "force_n": sol.force,
            "x_max_pp_mm": sol.x_max_pp_m * 1e3,
            "x_max_freq_hz": sol.x_max_freq_hz,
            "maxima": maxima.iter().map(|m| json!({"freq_hz": m.freq_hz, "x_pp_mm": m.amplitude_pp_m * 1e3, "mount_x_pp_mm": m.x_pp_m * 1e3, "mode": nearest_mode(m.freq_hz, &modes)})).collect::<Vec<_>>(),
            "turning_points": sol.sweep.turning_points.iter().map(|t| json!({"freq_hz": t.freq_hz, "x_pp_mm": t.x_pp_mm})).collect::<Vec<_>>(),
            "points": sol.sweep.points.len(),
            "stop": sol.sweep.stop.describe(),
            "isolated": isolated.iter().map(|b| json!({"max_x_pp_mm": b.max_x_pp_mm, "max_freq_hz": b.max_freq_hz, "exceeds_x_max": b.exceeds_x_max, "beyond_data_range": b.beyond_data_range, "kind": b.kind})).collect::<Vec<_>>(),
        }));
        let mut branches: Vec<(bool, Vec<[f64; 2]>)> =
            vec![(false, sol.sweep.points.iter().map(|p| [p.freq_hz(), p.x_pp_m * 1e3]).collect())];
        for iso in isolated.iter() {
            branches.push((true, iso.points.iter().map(|p| [p.freq_hz, p.x_pp_m * 1e3]).collect()));
        }
        picture.levels.push(LevelSetLevel {
            label: format!("{lab}, F = {:.2} N", sol.force),
            force_n: sol.force,
            colour: i,
            branches,
        });
    }
    summary["levels"] = Value::Array(rows);
    summary["linear_modes_hz"] = json!(modes);
    if scenario.level_set
        && !picture.levels.is_empty()
        && !fig.level_sets.iter().any(|p| p.levels.len() == picture.levels.len() && same_forces(p, &picture))
    {
        picture.x_range_pp_mm = finite_range(
            picture.levels.iter().flat_map(|l| l.branches.iter().flat_map(|b| b.1.iter().map(|p| p[1])).chain([0.0])),
            false,
        );
        fig.level_sets.push(picture);
    }
    Ok(b.finish())
}

fn same_forces(a: &LevelSetPicture, b: &LevelSetPicture) -> bool {
    a.levels.iter().zip(&b.levels).all(|(x, y)| x.force_n == y.force_n)
}

#[allow(clippy::too_many_arguments)]
fn adhoc_panel(
    scenario: &Scenario,
    ws: &mut Workspace,
    model: &Arc<Model>,
    spec: &PanelSpec,
    title: &str,
    settings: &ContinuationSettings,
    md: &mut String,
    summary: &mut Value,
    obs: &mut dyn RunObserver,
) -> Result<Panel, AnalysisError> {
    let system = &model.system;
    let response = spec.response.as_deref().unwrap_or("xe");
    let sel = system.response(response).expect("validated").selector.clone();
    let label = format!("{}/{}", response_label(response), force_letter(system));
    let mut b = PanelBuilder {
        panel: Panel {
            id: spec.id.clone(),
            title: title.to_string(),
            x: freq_axis(scenario),
            y: y_axis(Quantity::Magnitude, label),
            series: Vec::new(),
            x_is_frequency: true,
        },
    };
    let x = spec.x_max_pp_mm[0];
    let context = format!("{title} X_max = {x} mm p-p");
    let sol = ws.solve(model, settings, x, false, &context, obs);
    let sol = sol.as_ref().as_ref().map_err(|e| e.clone())?;
    let pts = sweep_curve(system, sol, &sel, Quantity::Magnitude);
    b.push(
        Series {
            name: "nonlinear".into(),
            label: "K(w, X)".into(),
            role: SeriesRole::Nonlinear,
            style: LineStyle::Solid,
            colour: 0,
            pieces: monotone_pieces(&pts),
        },
        &scenario.id,
        spec,
        obs,
    );
    // Spectral K(w): every parameter frozen at X_max.
    let freqs = linspace(scenario.band.from_hz, scenario.band.to_hz, scenario.band.points);
    let frf = linear_frf(system, &sel, &freqs, x * 1e-3);
    let kw: Vec<[f64; 2]> = frf.iter().map(|p| [p.freq_hz, p.magnitude_m_per_n]).collect();
    b.push(
        Series {
            name: "k_omega".into(),
            label: "K(w)".into(),
            role: SeriesRole::KOmega,
            style: LineStyle::Dashed,
            colour: 1,
            pieces: vec![kw.clone()],
        },
        &scenario.id,
        spec,
        obs,
    );
    // Kelvin-Voigt: k, c from K(i w*, X_max) at the nonlinear global peak.
    let problem = HbmProblem::new(system, sol.force);
    let nl_max = local_maxima(&problem, &sol.sweep, &sel, settings);
    let global = nl_max.iter().max_by(|a, c| a.amplitude_pp_m.total_cmp(&c.amplitude_pp_m)).cloned();
    let f_star = global.as_ref().map_or(sol.x_max_freq_hz, |m| m.freq_hz);
    let k_star = model.mount.transfer().eval(Complex::new(0.0, TWO_PI * f_star), x * 1e-3);
    let (k, c) = (k_star.re, k_star.im / (TWO_PI * f_star));
    let kv_mount = Transfer::kelvin_voigt(k, c);
    let kv_system = match model.spec.system {
        Some(SystemKind::B) => {
            system_b(&kv_mount, Vec::new(), &bodies_of(&model.spec), model.spec.force_on.unwrap_or(ForceOn::Engine))
        }
        _ => system_a(&kv_mount, Vec::new(), model.spec.m_e_kg.unwrap_or(120.0)),
    };
    let kv = linear_frf(&kv_system, &sel, &freqs, x * 1e-3);
    let kvp: Vec<[f64; 2]> = kv.iter().map(|p| [p.freq_hz, p.magnitude_m_per_n]).collect();
    b.push(
        Series {
            name: "kelvin_voigt".into(),
            label: "Kelvin–Voigt model".into(),
            role: SeriesRole::KelvinVoigt,
            style: LineStyle::DashDot,
            colour: 2,
            pieces: vec![kvp.clone()],
        },
        &scenario.id,
        spec,
        obs,
    );
    // Peaks of each and their distance to the nonlinear ones.
    let peaks_of = |pts: &[[f64; 2]]| -> Vec<(f64, f64)> {
        (1..pts.len() - 1)
            .filter(|&i| pts[i][1] > pts[i - 1][1] && pts[i][1] >= pts[i + 1][1])
            .map(|i| (pts[i][0], pts[i][1]))
            .collect()
    };
    let nl: Vec<(f64, f64)> = nl_max.iter().map(|m| (m.freq_hz, 0.5 * m.amplitude_pp_m / sol.force)).collect();
    let _ = writeln!(md, "X_max = {x} mm p-p: F = {:.3} N. Kelvin–Voigt constants from K(w*, X_max) at the nonlinear peak w* = {f_star:.3} Hz: k = {:.1} N/mm, c = {:.1} N s/m.\n", sol.force, k * 1e-3, c);
    md.push_str("| model | peak (Hz) | magnitude (m/N) | vs nonlinear peak: Δf (Hz) | Δf (%) | Δ magnitude (%) |\n|---|---|---|---|---|---|\n");
    let mut rows = Vec::new();
    for (i, p) in nl.iter().enumerate() {
        let _ = writeln!(md, "| K(w, X) peak {} | {:.3} | {:.4e} | | | |", i + 1, p.0, p.1);
    }
    for (name, pk) in [("K(w)", peaks_of(&kw)), ("Kelvin–Voigt", peaks_of(&kvp))] {
        if pk.is_empty() {
            let _ = writeln!(md, "| {name} | no peak in the band | | | | |");
        }
        for p in &pk {
            let near = nl.iter().min_by(|a, c| (a.0 - p.0).abs().total_cmp(&(c.0 - p.0).abs()));
            if let Some(n) = near {
                let df = p.0 - n.0;
                let _ = writeln!(
                    md,
                    "| {name} | {:.3} | {:.4e} | {:+.3} | {:+.2} | {:+.2} |",
                    p.0,
                    p.1,
                    df,
                    100.0 * df / n.0,
                    100.0 * (p.1 / n.1 - 1.0)
                );
                rows.push(json!({"model": name, "peak_hz": p.0, "magnitude_m_per_n": p.1, "nonlinear_peak_hz": n.0, "df_hz": df, "df_percent": 100.0 * df / n.0, "dmag_percent": 100.0 * (p.1 / n.1 - 1.0)}));
            }
        }
        let missing = nl.len().saturating_sub(pk.len());
        if missing > 0 {
            let _ = writeln!(md, "\n{name} misses {missing} of the {} nonlinear peaks.\n", nl.len());
        }
    }
    summary["force_n"] = json!(sol.force);
    summary["kelvin_voigt"] = json!({"freq_hz": f_star, "k_n_per_mm": k * 1e-3, "c_n_s_per_m": c});
    summary["nonlinear_peaks"] =
        json!(nl.iter().map(|p| json!({"freq_hz": p.0, "magnitude_m_per_n": p.1})).collect::<Vec<_>>());
    summary["ad_hoc_peaks"] = Value::Array(rows);
    Ok(b.finish())
}

fn bodies_of(spec: &ModelSpec) -> Bodies {
    let d = Bodies::default();
    Bodies {
        m_e_kg: spec.m_e_kg.unwrap_or(d.m_e_kg),
        m_c_kg: spec.m_c_kg.unwrap_or(d.m_c_kg),
        k_c_n_per_m: spec.k_c_n_per_m.unwrap_or(d.k_c_n_per_m),
        c_c_n_s_per_m: spec.c_c_n_s_per_m.unwrap_or(d.c_c_n_s_per_m),
    }
}

#[allow(clippy::too_many_arguments)]
fn backbone_panel(
    scenario: &Scenario,
    ws: &mut Workspace,
    spec: &PanelSpec,
    title: &str,
    settings: &ContinuationSettings,
    md: &mut String,
    summary: &mut Value,
    obs: &mut dyn RunObserver,
) -> Result<Panel, FigureError> {
    let path = scenario.source.display().to_string();
    let mut b = PanelBuilder {
        panel: Panel {
            id: spec.id.clone(),
            title: title.to_string(),
            x: freq_axis(scenario),
            y: Axis { label: "Amplitude".into(), unit: "mm p-p".into(), range: [0.0, 0.0], log: false },
            series: Vec::new(),
            x_is_frequency: true,
        },
    };
    let mut all = Vec::new();
    md.push_str("| backbone | points | frequency range (Hz) | fit | beta (1/mm 0-p, or 1/mm^2) | w_n (Hz) | r |\n|---|---|---|---|---|---|---|\n");
    for (k, bb) in spec.backbones.iter().enumerate() {
        let mspec = bb.model.over(&spec.model.over(&scenario.model));
        let model = ws.model(scenario, &mspec, &format!("panel {} backbones[{k}]", spec.id))?;
        let sel =
            model.system.response(&bb.response).map(|r| r.selector.clone()).ok_or_else(|| FigureError::Model {
                path: path.clone(),
                field: format!("panel {} backbones[{k}].response", spec.id),
                message: format!("`{}` is not a response of {}", bb.response, model.system.name),
            })?;
        let modes = linear_modes_hz(&model.system, model.system.data_range_pp_m.map_or(1e-3, |r| r.0));
        let mut pts: Vec<[f64; 2]> = Vec::new();
        let (levels, is_force) =
            if spec.force_n.is_empty() { (&spec.x_max_pp_mm, false) } else { (&spec.force_n, true) };
        ws.prefetch(&model, settings, levels, is_force, false);
        for &x in levels {
            let context = if is_force {
                format!("{title} {} F = {x} N", bb.label)
            } else {
                format!("{title} {} X_max = {x} mm p-p", bb.label)
            };
            let sol = ws.solve(&model, settings, x, is_force, &context, obs);
            let Ok(sol) = sol.as_ref() else { continue };
            let problem = HbmProblem::new(&model.system, sol.force);
            for m in local_maxima(&problem, &sol.sweep, &sel, settings) {
                if nearest_mode(m.freq_hz, &modes) == Some(bb.mode) {
                    pts.push([m.freq_hz, m.amplitude_pp_m * 1e3]);
                }
            }
        }
        pts.sort_by(|a, c| a[0].total_cmp(&c[0]));
        b.push(
            Series::new(format!("backbone_{k}"), bb.label.clone(), SeriesRole::Backbone, k, monotone_pieces(&pts)),
            &scenario.id,
            spec,
            obs,
        );
        b.push(
            Series::new(
                format!("backbone_{k}_maxima"),
                format!("○, local maxima ({})", bb.label),
                SeriesRole::Maxima,
                k,
                vec![pts.clone()],
            ),
            &scenario.id,
            spec,
            obs,
        );
        let fr = if pts.is_empty() { (f64::NAN, f64::NAN) } else { (pts[0][0], pts[pts.len() - 1][0]) };
        let mut fits = Vec::new();
        if spec.classical {
            // Fit in 0-p amplitude (the classical formulas' X), drawn in mm p-p.
            let half: Vec<(f64, f64)> = pts.iter().map(|p| (p[0], 0.5 * p[1])).collect();
            for (j, cb) in fit_classical_backbones(&half).into_iter().enumerate() {
                let _ = writeln!(
                    md,
                    "| {} | {} | {:.3} – {:.3} | {} | {:.4e} | {:.3} | {:.4} |",
                    bb.label,
                    pts.len(),
                    fr.0,
                    fr.1,
                    cb.model,
                    cb.beta,
                    cb.wn_hz,
                    cb.r
                );
                let lo = (fr.0 * 0.9).max(scenario.band.from_hz);
                let curve: Vec<[f64; 2]> = linspace(lo, cb.wn_hz.min(scenario.band.to_hz), 200)
                    .into_iter()
                    .map(|f| [f, 2.0 * cb.amplitude(f)])
                    .filter(|p| p[1].is_finite())
                    .collect();
                let name = if cb.model == "duffing" {
                    "Duffing's oscillator, Eq. (32)"
                } else {
                    "asymmetric nonlinearity, Eq. (33)"
                };
                b.push(
                    Series {
                        name: format!("backbone_{k}_{}", cb.model),
                        label: format!("{name} fitted to {}", bb.label),
                        role: SeriesRole::Classical,
                        style: LineStyle::nth(2 + j),
                        colour: 4 + 2 * k + j,
                        pieces: vec![curve],
                    },
                    &scenario.id,
                    spec,
                    obs,
                );
                fits.push(json!({"model": cb.model, "beta": cb.beta, "wn_hz": cb.wn_hz, "r": cb.r}));
            }
        }
        // Slope of the backbone (Hz per mm p-p): the paper calls A's a straight line with a negative slope.
        let slope = crate::poly::polyfit(
            &pts.iter().map(|p| p[0]).collect::<Vec<_>>(),
            &pts.iter().map(|p| p[1]).collect::<Vec<_>>(),
            1,
        )
        .ok();
        if let Some(s) = &slope {
            let _ = writeln!(
                md,
                "| {} | straight-line fit: slope {:.4} mm/Hz, r = {:.4} | | | | | |",
                bb.label,
                s.poly.coeffs.get(1).unwrap_or(&0.0),
                s.r
            );
        }
        all.push(json!({"label": bb.label, "points": pts, "classical": fits, "line_slope_mm_per_hz": slope.as_ref().map(|s| s.poly.coeffs.get(1).copied().unwrap_or(0.0)), "line_r": slope.as_ref().map(|s| s.r)}));
    }
    summary["backbones"] = Value::Array(all);
    let mut panel = b.finish();
    // The backbones occupy part of the band: show that part (with some room for the fits).
    let xs = panel
        .series
        .iter()
        .filter(|s| s.role != SeriesRole::Classical)
        .flat_map(|s| s.pieces.iter().flatten().map(|p| p[0]));
    let r = finite_range(xs, false);
    if r[1] > r[0] {
        let pad = 0.15 * (r[1] - r[0]);
        panel.x.range = [(r[0] - pad).max(scenario.band.from_hz), (r[1] + pad).min(scenario.band.to_hz)];
    }
    Ok(panel)
}

#[allow(clippy::too_many_arguments)]
fn convergence_panel(
    scenario: &Scenario,
    ws: &mut Workspace,
    base: &ModelSpec,
    spec: &PanelSpec,
    title: &str,
    settings: &ContinuationSettings,
    md: &mut String,
    summary: &mut Value,
    field: &str,
    obs: &mut dyn RunObserver,
) -> Result<Panel, FigureError> {
    let orders = if spec.orders.is_empty() { vec![1, 2, 3, 4] } else { spec.orders.clone() };
    let cap = spec.force_cap_n.unwrap_or(5000.0);
    let mut b = PanelBuilder {
        panel: Panel {
            id: spec.id.clone(),
            title: title.to_string(),
            x: Axis {
                label: "Polynomial order n of k_u(X)".into(),
                unit: String::new(),
                range: [0.5, orders.len() as f64 + 0.5],
                log: false,
            },
            y: Axis { label: "Largest force that converges".into(), unit: "N".into(), range: [0.0, 0.0], log: false },
            series: Vec::new(),
            x_is_frequency: false,
        },
    };
    md.push_str(&format!(
        "Sweep {} → {} Hz; largest force tried {cap} N.\n\n",
        settings.freq_from_hz, settings.freq_to_hz
    ));
    md.push_str(
        "| order n | largest force that converges (N) | X_max there (mm p-p) | beyond it |\n|---|---|---|---|\n",
    );
    let mut rows = Vec::new();
    let mut pts = Vec::new();
    let models = orders
        .iter()
        .map(|&n| ws.model(scenario, &ModelSpec { order: Some(n), ..base.clone() }, field))
        .collect::<Result<Vec<_>, _>>()?;
    let computed: Vec<_> = {
        use rayon::prelude::*;
        models
            .par_iter()
            .zip(orders.par_iter())
            .map(|(m, &n)| largest_converging_force(&m.system, n, settings, cap))
            .collect()
    };
    for (row, &n) in computed.into_iter().zip(&orders) {
        obs.note(&scenario.id, &format!("order {n}: largest converging force {:.2} N", row.largest_force_n));
        let _ = writeln!(
            md,
            "| {n} | {:.3} | {:.4} | {} |",
            row.largest_force_n,
            row.x_max_pp_mm,
            row.failure.clone().unwrap_or_else(|| format!("no failure up to {cap} N"))
        );
        pts.push([n as f64, row.largest_force_n]);
        rows.push(serde_json::to_value(&row).unwrap());
    }
    // Direction and units (Section 3.7): the same case swept down and in mN / mm.
    let m = ws.model(scenario, &ModelSpec { order: Some(3), ..base.clone() }, field)?;
    let force = 100.0;
    let up = sweep(&HbmProblem::new(&m.system, force), settings, &mut crate::continuation::NoObserver);
    let down_settings = ContinuationSettings {
        freq_from_hz: settings.freq_to_hz,
        freq_to_hz: settings.freq_from_hz,
        ..settings.clone()
    };
    let down = sweep(&HbmProblem::new(&m.system, force), &down_settings, &mut crate::continuation::NoObserver);
    let scaled = m.system.rescaled(1e3, 1e3);
    let units = sweep(&HbmProblem::new(&scaled, force * 1e3), settings, &mut crate::continuation::NoObserver);
    if let (Ok(u), Ok(d), Ok(s)) = (up, down, units) {
        let xm =
            |sys: &System, sw: &Sweep, st: &ContinuationSettings, f: f64| sweep_x_max(&HbmProblem::new(sys, f), sw, st);
        let a = xm(&m.system, &u, settings, force);
        let bd = xm(&m.system, &d, &down_settings, force);
        let c = xm(&scaled, &s, settings, force * 1e3);
        let _ = writeln!(
            md,
            "\nF = {force} N, n = 3: X_max = {:.10} mm p-p at {:.6} Hz sweeping up; {:.10} mm at {:.6} Hz sweeping down (relative difference {:.1e}); {:.10} mm at {:.6} Hz in mN and mm (relative difference {:.1e}).",
            a.1 * 1e3, a.0, bd.1 * 1e3, bd.0, (bd.1 / a.1 - 1.0).abs(), c.1, c.0, (c.1 * 1e-3 / a.1 - 1.0).abs()
        );
        summary["direction_and_units"] = json!({"force_n": force, "up": a, "down": bd, "scaled_mm": c});
    }
    summary["convergence"] = Value::Array(rows);
    // Orders that never failed are drawn apart: their value is the cap, not a limit.
    let (capped, limited): (Vec<[f64; 2]>, Vec<[f64; 2]>) = pts.into_iter().partition(|p| p[1] >= cap);
    for (name, label, colour, points) in [
        ("largest_force", "largest force whose sweep converges".to_string(), 1, limited),
        ("no_failure", format!("no failure up to {cap} N (the largest force tried)"), 2, capped),
    ] {
        if !points.is_empty() {
            b.push(
                Series {
                    name: name.into(),
                    label,
                    role: SeriesRole::Data,
                    style: LineStyle::Solid,
                    colour,
                    pieces: vec![points],
                },
                &scenario.id,
                spec,
                obs,
            );
        }
    }
    Ok(b.finish())
}

fn fit_table_markdown(
    scenario: &Scenario,
    base: &ModelSpec,
    ws: &mut Workspace,
    spec: &PanelSpec,
    md: &mut String,
    summary: &mut Value,
    field: &str,
) -> Result<(), FigureError> {
    let orders = if spec.orders.is_empty() { vec![1, 2] } else { spec.orders.clone() };
    let mut rows = Vec::new();
    let m0 = ws.model(scenario, base, field)?;
    let names: Vec<&str> = m0
        .mount
        .fits
        .iter()
        .filter(|f| f.fit.is_some() || m0.mount.kind == MountKind::FreeDecoupler)
        .map(|f| f.name)
        .collect();
    // The paper's column order (Table 4): k_r, c_r, k_u, m_ie, c_ie, c_de.
    let order = ["k_r", "c_r", "k_u", "m_ie", "c_ie", "c_de"];
    let mut names = names;
    names.sort_by_key(|n| order.iter().position(|o| o == n).unwrap_or(order.len()));
    md.push_str(&format!(
        "| order | {} |\n|---|{}\n",
        names.iter().map(|n| format!("r of {n}")).collect::<Vec<_>>().join(" | "),
        "---|".repeat(names.len())
    ));
    for &n in &orders {
        let m = ws.model(scenario, &ModelSpec { order: Some(n), ..base.clone() }, field)?;
        let rs: Vec<f64> = names
            .iter()
            .map(|name| {
                m.mount.fits.iter().find(|f| f.name == *name).and_then(|f| f.fit.as_ref()).map_or(f64::NAN, |f| f.r)
            })
            .collect();
        let _ = writeln!(md, "| {n} | {} |", rs.iter().map(|r| format!("{r:.4}")).collect::<Vec<_>>().join(" | "));
        let coeffs: Vec<Value> = m
            .mount
            .fits
            .iter()
            .filter_map(|f| {
                f.fit.as_ref().map(|p| json!({"parameter": f.name, "unit": f.unit, "coeffs": p.poly.coeffs, "r": p.r}))
            })
            .collect();
        rows.push(json!({"order": n, "fits": coeffs}));
    }
    md.push_str("\nCoefficients (table units, X in mm p-p, lowest power first):\n\n");
    for r in &rows {
        for f in r["fits"].as_array().unwrap() {
            let _ = writeln!(
                md,
                "- n = {}, {} [{}]: {}",
                r["order"],
                f["parameter"].as_str().unwrap(),
                f["unit"].as_str().unwrap(),
                f["coeffs"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|c| format!("{:.4}", c.as_f64().unwrap()))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
    summary["fits"] = Value::Array(rows);
    Ok(())
}
