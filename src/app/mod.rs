//! The app layer: scenario files, the workspace that solves and caches their cases, one module
//! per panel kind, and [`compute_figure`], which turns a scenario into a [`Figure`] (plain data
//! for every sink) while a [`RunObserver`] watches; the run of many scenarios (`run`); also the
//! paper's compiled-in scenarios and the `estimate` fit figure, and the reading of model files
//! from disk.

pub mod estimate;
pub mod estimate_figure;
pub mod fit;
pub mod inputs;
pub mod model_file;
pub mod model_study;
pub mod panels;
pub mod paper;
pub mod rig;
pub mod rig_record;
pub mod run;
pub mod scenario;
pub mod study;
pub mod sweep;
pub mod workspace;

pub use workspace::{Model, Solution, Workspace};

use crate::analysis::AnalysisError;
use crate::figure::{Figure, FigureStart, LevelSetPicture, RunObserver};
use panels::PanelContext;
use scenario::{ModelSpec, PanelKind, PanelSpec, Scenario};
use serde_json::json;
use std::fmt::Write as _;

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

/// `Fig. 8(b) Xc/Fe` for a panel lettered like the paper's (`Quarter car (b) wheel` where the
/// figure's title is not numbered); `Table 2: ...` for a named one.
pub fn panel_title(scenario: &Scenario, spec: &PanelSpec) -> String {
    if spec.id.chars().count() <= 2 {
        let numbered = scenario.title.ends_with(|c: char| c.is_ascii_digit());
        format!("{}{}({}) {}", scenario.title, if numbered { "" } else { " " }, spec.id, spec.title)
    } else if scenario.title == spec.id {
        format!("{}: {}", spec.id, spec.title)
    } else {
        format!("{}, {}: {}", scenario.title, spec.id, spec.title)
    }
}

/// What a scenario's figure will be, before it is computed (for a layout sent at the start).
pub fn figure_start(scenario: &Scenario) -> FigureStart {
    FigureStart {
        id: scenario.id.clone(),
        title: scenario.title.clone(),
        caption: scenario.caption.clone(),
        panel_count: scenario.panels.len(),
        panels: scenario
            .panels
            .iter()
            .filter(|p| p.kind != PanelKind::FitTable)
            .map(|p| (p.id.clone(), panel_title(scenario, p)))
            .collect(),
        source: scenario.source.display().to_string(),
    }
}

/// Computes every panel of a scenario.
pub fn compute_figure(
    scenario: &Scenario,
    workspace: &mut Workspace,
    observer: &mut dyn RunObserver,
) -> Result<Figure, FigureError> {
    observer.figure_started(&figure_start(scenario));
    let settings = panels::settings_for(scenario);
    let mut fig = Figure {
        id: scenario.id.clone(),
        title: scenario.title.clone(),
        caption: scenario.caption.clone(),
        panels: Vec::new(),
        level_sets: Vec::new(),
        markdown: format!("# {}\n\n{}\n\n", scenario.title, scenario.caption),
        summary: json!({ "id": scenario.id, "title": scenario.title, "panels": [] }),
        warnings: Vec::new(),
        checks: Vec::new(),
    };
    let path = scenario.source.display().to_string();
    for (index, spec) in scenario.panels.iter().enumerate() {
        if observer.cancelled() {
            return Err(FigureError::Cancelled { path: path.clone() });
        }
        let model_spec = spec.model.over(&scenario.model);
        check_levels(scenario, workspace, spec, index, &model_spec, &mut fig)?;
        check_file_response(scenario, workspace, spec, index, &model_spec)?;
        let title = panel_title(scenario, spec);
        let mut cx = PanelContext {
            scenario,
            spec,
            model_spec,
            title: title.clone(),
            field: format!("panel {}", spec.id),
            settings: settings.clone(),
            workspace: &mut *workspace,
            observer: &mut *observer,
        };
        let out = panels::build(&mut cx)?;
        if !out.markdown.is_empty() {
            let _ = write!(fig.markdown, "## {title}\n\n{}\n", out.markdown);
        }
        let mut summary = json!({ "id": spec.id, "title": title });
        summary.as_object_mut().expect("an object").extend(out.summary);
        fig.summary["panels"].as_array_mut().expect("an array").push(summary);
        fig.warnings.extend(out.warnings);
        fig.checks.extend(out.checks);
        if let Some(pic) = out.level_set {
            // Panels of one figure often draw the same forces: one picture for them.
            let same_forces = |p: &LevelSetPicture| {
                p.levels.len() == pic.levels.len()
                    && p.levels.iter().zip(&pic.levels).all(|(x, y)| x.force_n == y.force_n)
            };
            if !fig.level_sets.iter().any(same_forces) {
                fig.level_sets.push(pic);
            }
        }
        if let Some(p) = out.panel {
            fig.panels.push(p);
        }
    }
    if !fig.checks.is_empty() {
        fig.markdown.push_str(&checks_markdown(&fig.checks));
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

/// Every nonlinear curve against the second solver, one line each: the level set for
/// one-mount models, every mount frozen at its X_i for models with several (no level set:
/// one force, several amplitudes).
fn checks_markdown(checks: &[crate::figure::CurveCheck]) -> String {
    let (frozen, level): (Vec<_>, Vec<_>) = checks.iter().partition(|c| c.max_level_residual.is_nan());
    let tolerance = crate::analysis::AGREEMENT_TOLERANCE;
    let verdict = |ok: bool| if ok { "ok" } else { "**outside**" };
    let mut md = String::new();
    if !level.is_empty() {
        let bad = level.iter().filter(|c| !c.within_tolerance).count();
        let _ = write!(
            md,
            "## Checked against the level set\n\nEvery nonlinear curve against the independent fixed-amplitude level set G(w, X) = F at its force (tolerance {tolerance:.0e}): {} of {} within it.\n\n",
            level.len() - bad,
            level.len()
        );
        md.push_str("| curve | max abs(G - F)/F | max abs(dX)/X at the level-set vertices | X_max continuation (mm p-p) | X_max level set (mm p-p) | |\n|---|---|---|---|---|---|\n");
        for c in &level {
            let finer = c.refined_grid.map_or(String::new(), |[nf, nx]| format!(" (finer grid, {nf} x {nx})"));
            let _ = writeln!(
                md,
                "| {} | {:.1e} | {:.1e} | {:.6} | {:.6} | {}{finer} |",
                c.curve,
                c.max_level_residual,
                c.max_relative_x_difference,
                c.x_max_continuation_pp_mm,
                c.x_max_level_set_pp_mm,
                verdict(c.within_tolerance)
            );
        }
        if level.iter().any(|c| c.refined_grid.is_some()) {
            md.push_str("\n*Finer grid*: on the first level-set grid this curve disagreed (two branches within a cell of each other, joined wrongly); the level set was taken once more on a grid finer in X and frequency, which the row gives.\n");
        }
        md.push('\n');
    }
    if !frozen.is_empty() {
        let bad = frozen.iter().filter(|c| !c.within_tolerance).count();
        let _ = write!(
            md,
            "## Checked with every mount frozen\n\nModels with several mounts have no level set (one force, several amplitudes). At every converged point each mount is frozen at its own X_i and the linear system solved; it must give every X_i back (tolerance {tolerance:.0e}): {} of {} curves within it.\n\n",
            frozen.len() - bad,
            frozen.len()
        );
        md.push_str("| curve | largest relative mismatch of any X_i | X_max (mm p-p) | |\n|---|---|---|---|\n");
        for c in &frozen {
            let _ = writeln!(
                md,
                "| {} | {:.1e} | {:.6} | {} |",
                c.curve,
                c.max_relative_x_difference,
                c.x_max_continuation_pp_mm,
                verdict(c.within_tolerance)
            );
        }
        md.push('\n');
    }
    md
}

/// A panel on a model file names one of its coordinates or mounts.
fn check_file_response(
    scenario: &Scenario,
    ws: &mut Workspace,
    spec: &PanelSpec,
    index: usize,
    model_spec: &ModelSpec,
) -> Result<(), FigureError> {
    let (Some(_), Some(response)) = (&model_spec.file, &spec.response) else { return Ok(()) };
    let model = ws.model(scenario, model_spec, &format!("panel {}", spec.id))?;
    if model.system.response(response).is_none() {
        let names: Vec<&str> = model.system.responses.iter().map(|r| r.name.as_str()).collect();
        return Err(FigureError::Model {
            path: scenario.source.display().to_string(),
            field: format!("panel[{index}] ({}).response", spec.id),
            message: format!("`{response}`: the model's coordinates and mounts are {}", names.join(", ")),
        });
    }
    let target = &model.system.mounts[model.system.target_mount()].name;
    if spec.kind == PanelKind::Stepped && response != target {
        return Err(FigureError::Model {
            path: scenario.source.display().to_string(),
            field: format!("panel[{index}] ({}).response", spec.id),
            message: format!("`{response}`: a stepped-sine panel records the amplitude X of the mount the sweep follows, `{target}` (the target mount): give that, or leave `response` out"),
        });
    }
    Ok(())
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
    if spec.x_max_pp_mm.is_empty() || !matches!(spec.kind, PanelKind::Nonlinear | PanelKind::AdHoc | PanelKind::Stepped)
    {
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
                    "X_max = {x} mm p-p lies where {name} <= 0 (the {} is positive only below {limit:.3} mm p-p): lower the target or change the order",
                    model.target.as_ref().map_or("Kelvin-Voigt polynomial".to_string(), |(m, _)| format!("order-{} fit", m.order))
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
