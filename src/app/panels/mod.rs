//! One module per panel kind. Every builder takes one [`PanelContext`] (the scenario, the
//! panel, its resolved model fields, the band's continuation settings, the workspace and the
//! run's observer) and returns one [`PanelOutput`] (the panel, its markdown, its JSON summary,
//! its warnings and its level-set picture); `compute_figure` assembles them into a figure.

pub mod adhoc;
pub mod backbone;
pub mod convergence;
pub mod fit_table;
pub mod ku_fit;
pub mod linear;
pub mod nonlinear;
pub mod stepped;
pub mod stiffness;

use super::scenario::{ModelSpec, PanelKind, PanelSpec, Quantity, Scenario};
use super::workspace::{Model, Solution, Workspace};
use super::FigureError;
use crate::analysis::{Agreement, AnalysisError};
use crate::figure::{Axis, CurveCheck, LevelSetPicture, Panel, RunObserver, Series};
use crate::model::system::System;
use crate::solve::continuation::ContinuationSettings;
use crate::solve::hbm::HbmProblem;
use nalgebra::Complex;
use serde_json::{Map, Value};
use std::sync::Arc;

/// What a panel builder works with.
pub struct PanelContext<'a> {
    pub scenario: &'a Scenario,
    pub spec: &'a PanelSpec,
    /// The panel's model fields over the scenario's.
    pub model_spec: ModelSpec,
    /// The panel's title as the paper writes it (`Fig. 8(b) Xc/Fe`).
    pub title: String,
    /// The field errors name (`panel b`).
    pub field: String,
    pub settings: ContinuationSettings,
    pub workspace: &'a mut Workspace,
    pub observer: &'a mut dyn RunObserver,
}

/// What a panel builder gives back.
#[derive(Default)]
pub struct PanelOutput {
    /// `None` for panels that are only a table (`fit-table`).
    pub panel: Option<Panel>,
    pub markdown: String,
    /// Keys added to the panel's JSON summary (beside `id` and `title`).
    pub summary: Map<String, Value>,
    /// Left-out curves, stops and extrapolations, for the figure's notes.
    pub warnings: Vec<String>,
    pub level_set: Option<LevelSetPicture>,
    /// The panel's nonlinear curves checked against the level set.
    pub checks: Vec<CurveCheck>,
}

impl PanelContext<'_> {
    pub fn path(&self) -> String {
        self.scenario.source.display().to_string()
    }

    /// The panel's model (cached in the workspace).
    pub fn model(&mut self) -> Result<Arc<Model>, FigureError> {
        self.workspace.model(self.scenario, &self.model_spec, &self.field)
    }

    /// The target mount's model and table, for the panels that read its fits; an input error
    /// naming the scenario and the panel where the target mount is Kelvin–Voigt.
    pub fn target_table<'m>(
        &self,
        model: &'m Model,
    ) -> Result<&'m (crate::model::mount::QuasiLinearMount, crate::model::table::MountTable), FigureError> {
        model.target.as_ref().ok_or_else(|| FigureError::Model {
            path: self.path(),
            field: self.field.clone(),
            message: model.no_target_table().unwrap_or_default(),
        })
    }

    /// A solver's error as the panel's (an interrupted solve is the run's Ctrl-C).
    pub fn analysis_error(&self, error: AnalysisError) -> FigureError {
        match error {
            AnalysisError::Interrupted { .. } => FigureError::Cancelled { path: self.path() },
            error => FigureError::Analysis { path: self.path(), panel: self.spec.id.clone(), error },
        }
    }

    /// Files a solved curve's check against the level set (a warning when it fails, or when
    /// its maximum could not be placed exactly) and returns its JSON for the panel's summary.
    pub fn check(&mut self, out: &mut PanelOutput, curve: String, sol: &Solution) -> Value {
        if !sol.x_max_refined {
            let w = format!("{curve}: the maximum X_max = {:.4} mm p-p could not be placed exactly (refined: false); the largest computed point stands in", sol.x_max_pp_m * 1e3);
            self.warn(out, w);
        }
        self.check_agreement(out, curve, &sol.agreement)
    }

    /// Files a curve's agreement with the level set; a warning when it is outside the tolerance.
    pub fn check_agreement(&mut self, out: &mut PanelOutput, curve: String, a: &Agreement) -> Value {
        if !a.within_tolerance {
            self.warn(out, format!("{curve}: continuation and level set disagree: {}", a.describe()));
        }
        out.checks.push(CurveCheck {
            curve,
            max_level_residual: a.max_level_residual,
            max_relative_x_difference: a.max_relative_x_difference,
            x_max_continuation_pp_mm: a.x_max_continuation_pp_mm,
            x_max_level_set_pp_mm: a.x_max_level_set_pp_mm,
            within_tolerance: a.within_tolerance,
            refined_grid: a.refined_grid,
        });
        serde_json::to_value(a).expect("plain numbers")
    }

    /// A warning in the figure's notes that the observer also sees now.
    pub fn warn(&mut self, out: &mut PanelOutput, text: String) {
        self.observer.note(&self.scenario.id, &text);
        out.warnings.push(text);
    }
}

/// Builds one panel of the kind its spec names.
pub fn build(cx: &mut PanelContext) -> Result<PanelOutput, FigureError> {
    match cx.spec.kind {
        PanelKind::FitTable => fit_table::build(cx),
        PanelKind::Convergence => convergence::build(cx),
        PanelKind::Backbone => backbone::build(cx),
        PanelKind::Stiffness => stiffness::build(cx),
        PanelKind::KuFit => ku_fit::build(cx),
        PanelKind::LinearFrf => linear::build(cx),
        PanelKind::Nonlinear => nonlinear::build(cx),
        PanelKind::AdHoc => adhoc::build(cx),
        PanelKind::Stepped => stepped::build(cx),
    }
}

/// Starts solving, in the background, the nonlinear cases a scenario's panels will ask for, with
/// the same levels and options as each panel's own request and in the panels' order (so each
/// case is first asked for as the panels would ask for it, and gives the same result): a run
/// that starts the next scenario's cases while it computes this one keeps both cores busy
/// through the panels' serial parts. A panel whose model or levels are refused is left to
/// report that when it is built; nothing after it is started.
pub fn prefetch_scenario(scenario: &Scenario, workspace: &mut Workspace) {
    let settings = settings_for(scenario);
    for spec in &scenario.panels {
        let model_spec = spec.model.over(&scenario.model);
        let Ok(model) = workspace.model(scenario, &model_spec, &format!("panel {}", spec.id)) else { return };
        let sound = |x: &f64| model.system.violated_constraint(x * 1e-3).is_none();
        if matches!(spec.kind, PanelKind::Nonlinear | PanelKind::AdHoc | PanelKind::Stepped)
            && !spec.x_max_pp_mm.iter().all(sound)
        {
            return;
        }
        let (levels, is_force) = panel_levels(spec);
        match spec.kind {
            PanelKind::Nonlinear => {
                let with_isolated = searches_isolated(spec, scenario, &model.system);
                workspace.prefetch(&model, &settings, &levels, is_force, with_isolated);
            }
            PanelKind::Stepped => workspace.prefetch(&model, &settings, &levels, is_force, false),
            PanelKind::AdHoc => {
                let first = spec.x_max_pp_mm.first().map_or(&[][..], std::slice::from_ref);
                workspace.prefetch(&model, &settings, first, false, false)
            }
            PanelKind::Backbone => {
                let (levels, is_force) = backbone_levels(spec);
                for (k, bb) in spec.backbones.iter().enumerate() {
                    let field = format!("panel {} backbones[{k}]", spec.id);
                    let Ok(m) = workspace.model(scenario, &bb.model.over(&model_spec), &field) else { return };
                    if m.system.response(&bb.response).is_none() {
                        return;
                    }
                    workspace.prefetch(&m, &settings, &levels, is_force, false);
                }
            }
            _ => {}
        }
    }
}

/// The levels a nonlinear or stepped panel sweeps and whether they are forces: its `X_max`
/// targets where it has them, else its forces.
pub(super) fn panel_levels(spec: &PanelSpec) -> (Vec<f64>, bool) {
    if spec.x_max_pp_mm.is_empty() {
        (spec.force_n.clone(), true)
    } else {
        (spec.x_max_pp_mm.clone(), false)
    }
}

/// The levels a backbone panel traces and whether they are forces: its forces where it has
/// them, else its `X_max` targets.
pub(super) fn backbone_levels(spec: &PanelSpec) -> (Vec<f64>, bool) {
    if spec.force_n.is_empty() {
        (spec.x_max_pp_mm.clone(), false)
    } else {
        (spec.force_n.clone(), true)
    }
}

/// Whether a nonlinear panel's cases search isolated branches: asked for (by the panel or the
/// scenario's level set) and possible (one mount's level set, or two mounts' own; more: no
/// search, and the panel's note says so).
pub(super) fn searches_isolated(spec: &PanelSpec, scenario: &Scenario, system: &System) -> bool {
    (spec.isolated || scenario.level_set) && system.mounts.len() <= 2
}

pub fn settings_for(scenario: &Scenario) -> ContinuationSettings {
    ContinuationSettings { freq_from_hz: scenario.band.from_hz, freq_to_hz: scenario.band.to_hz, ..Default::default() }
}

/// `Fe` or `Fc` for systems A and B; `F` (the file's forces) for a model file.
pub(super) fn force_letter(system: &System) -> &'static str {
    match system.variables.first().map(|v| v.name.as_str()) {
        Some("x_c") if system.forcing[0] == 1.0 => "Fc",
        Some("x_c" | "x_e") => "Fe",
        _ => "F",
    }
}

/// An axis of a response that is a pitch angle (a model file's `body.pitch`) in rad: `m/N`
/// becomes `rad/N` and `mm p-p` becomes `mrad p-p` (the values are the same numbers).
pub(super) fn angle_units(mut axis: Axis, system: &System, selector: &[f64]) -> Axis {
    if system.picks_rotations_only(selector) {
        axis.unit = match axis.unit.as_str() {
            "m/N" => "rad/N".into(),
            "mm p-p" => "mrad p-p".into(),
            other => other.into(),
        };
    }
    axis
}

/// The paper's labels for its responses; a model file's coordinate or mount by its name.
pub(super) fn response_label(name: &str) -> String {
    match name {
        "xe" => "Xe".into(),
        "xc" => "Xc".into(),
        "x" => "X".into(),
        other => other.to_string(),
    }
}

pub(super) fn level_label(spec: &PanelSpec, level: f64, system: &System) -> String {
    if spec.x_max_pp_mm.is_empty() {
        format!("F = {level} N")
    } else if system.dim() == 2 && spec.response.as_deref() == Some("xe") && spec.quantity == Some(Quantity::Amplitude)
    {
        format!("X_emax = {level} mm p-p")
    } else {
        format!("X_max = {level} mm p-p{}", at_target(system))
    }
}

/// ` at front`: which mount's X an `X_max` is, where a system has several (a model file's).
fn at_target(system: &System) -> String {
    if system.mounts.len() > 1 {
        format!(" at {}", system.mounts[system.target_mount()].name)
    } else {
        String::new()
    }
}

/// The axis label of a response's amplitude: a mount's as `X front` (as the stepped-sine
/// panel names it), the paper's and a coordinate's by [`response_label`].
pub(super) fn amplitude_label(name: &str, system: &System) -> String {
    if system.mounts.len() > 1 && system.mounts.iter().any(|m| m.name == name) {
        format!("X {name}")
    } else {
        response_label(name)
    }
}

pub(super) fn finite_range(values: impl Iterator<Item = f64>, log: bool) -> [f64; 2] {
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

pub(super) fn unwrap_phase(values: &mut [f64]) {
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
pub(super) fn response_value(quantity: Quantity, z_per_force: Complex<f64>, force: f64) -> f64 {
    match quantity {
        Quantity::Phase => z_per_force.arg().to_degrees(),
        Quantity::Amplitude => 2.0 * z_per_force.norm() * force * 1e3,
        _ => z_per_force.norm(),
    }
}

pub(super) struct PanelBuilder {
    pub(super) panel: Panel,
}

impl PanelBuilder {
    /// A panel with no curves yet.
    pub(super) fn new(cx: &PanelContext, x: Axis, y: Axis, x_is_frequency: bool) -> Self {
        PanelBuilder {
            panel: Panel { id: cx.spec.id.clone(), title: cx.title.clone(), x, y, series: Vec::new(), x_is_frequency },
        }
    }

    /// Adds a finished curve and tells the run's observer at once.
    pub(super) fn push(&mut self, series: Series, cx: &mut PanelContext) {
        cx.observer.series_done(&cx.scenario.id, &self.panel, &series);
        self.panel.series.push(series);
    }

    pub(super) fn finish(mut self) -> Panel {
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

pub(super) fn freq_axis(scenario: &Scenario) -> Axis {
    Axis {
        label: "Frequency".into(),
        unit: "Hz".into(),
        range: [scenario.band.from_hz, scenario.band.to_hz],
        log: scenario.band.log_axis,
    }
}

pub(super) fn y_axis(quantity: Quantity, label: String) -> Axis {
    match quantity {
        Quantity::Phase => {
            Axis { label: format!("Phase of {label}"), unit: "deg".into(), range: [0.0, 0.0], log: false }
        }
        Quantity::Amplitude => Axis { label, unit: "mm p-p".into(), range: [0.0, 0.0], log: false },
        Quantity::LossAngle => Axis { label: "Loss angle".into(), unit: "deg".into(), range: [0.0, 0.0], log: false },
        Quantity::Magnitude => Axis { label: format!("|{label}|"), unit: "m/N".into(), range: [0.0, 0.0], log: true },
        // Labelled by the panel (it knows the unit); a linear scale like the amplitude's.
        Quantity::Velocity | Quantity::Acceleration => {
            Axis { label, unit: String::new(), range: [0.0, 0.0], log: false }
        }
    }
}

/// Points `[freq_hz, y]` of a response along a sweep.
pub(super) fn sweep_curve(system: &System, sol: &Solution, selector: &[f64], quantity: Quantity) -> Vec<[f64; 2]> {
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
