//! One analysed case as data a script reads: the force and `X_max`, the maxima, every branch
//! (the continuation's connected branch and the level set's isolated ones), turning points, how
//! the sweep ended, and how well the two methods agree. Serialised as the `--json` output.

use crate::analysis::mode_labels::ModeLabeller;
use crate::analysis::stepped::{stepped_sine, Jump, Stepped};
use crate::analysis::watch::{Phase, Steps, Unwatched, Watch};
use crate::analysis::{
    force_for_x_max_or_interrupted, isolated_branches, labelling_amplitude_pp_m, level_grid_for, linear_modes_hz,
    peaks_labelled, sweep_x_max_checked, validate_isolated_branches, Agreement, AnalysisError, InverseEnd,
    IsolatedBranch, Peak,
};
use crate::model::system::{System, VariableKind};
use crate::solve::continuation::{local_maxima, sweep, ContinuationSettings, Sweep, SweepStats};
use crate::solve::hbm::HbmProblem;
use crate::solve::levelset::{BranchKind, LevelGrid, TWO_PI};
use crate::solve::stability::{branch_stability_until, BranchStability, StabilityChange};
use rayon::prelude::*;
use serde::Serialize;
use serde_json::{Map, Value};

/// How the force of a case is set.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
#[serde(rename_all = "snake_case")]
pub enum Forcing {
    /// Force amplitude, N 0-p.
    ForceN(f64),
    /// Target largest mount amplitude on the connected branch, mm p-p.
    XMaxPpMm(f64),
}

#[derive(Clone, Debug, Serialize)]
pub struct MaximumEntry {
    pub freq_hz: f64,
    pub x_pp_mm: f64,
    pub mode: Option<usize>,
    /// Placed exactly on the arc (`false`: the refinement failed, a computed point stands in).
    pub refined: bool,
}

impl MaximumEntry {
    /// Every maximum of the mount amplitude, each with the mode it grows from.
    pub fn all_of(system: &System, maxima: &[crate::solve::continuation::Maximum]) -> Vec<MaximumEntry> {
        Self::labelled(&ModeLabeller::new(system), system, maxima)
    }

    /// [`MaximumEntry::all_of`] with the peaks' modes from `labeller` (of `system`), which
    /// keeps them for the other responses' maxima.
    pub fn labelled(
        labeller: &ModeLabeller,
        system: &System,
        maxima: &[crate::solve::continuation::Maximum],
    ) -> Vec<MaximumEntry> {
        let modes = labeller.labels(maxima, &system.amplitude);
        maxima
            .iter()
            .zip(modes)
            .map(|(m, mode)| MaximumEntry { freq_hz: m.freq_hz, x_pp_mm: m.x_pp_m * 1e3, mode, refined: m.refined })
            .collect()
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct TurningEntry {
    pub freq_hz: f64,
    pub x_pp_mm: f64,
    pub refined: bool,
}

#[derive(Clone, Debug, Serialize)]
pub struct BranchEntry {
    pub connected: bool,
    /// `continuation` or `level_set`.
    pub method: &'static str,
    pub kind: BranchKind,
    /// Largest mount amplitude on the branch and where.
    pub max_x_pp_mm: f64,
    pub max_freq_hz: f64,
    /// Isolated only: exceeds the connected branch's `X_max` (a steady state the sweep misses).
    pub exceeds_x_max: bool,
    /// Isolated only: its maximum lies beyond the data's amplitudes (extrapolated fit).
    pub beyond_data_range: bool,
    pub reaches_amplitude_limit: bool,
    /// The maximum is placed exactly (on the arc, or by the level set's refinement).
    pub refined: bool,
    /// How the continuation trace of the branch ended (`null` for the connected branch, whose
    /// end is `stop`): `the isolated branch closed on itself`, a stop, or why no trace started.
    pub trace: Option<String>,
    /// Turning points of a traced branch (the connected branch's are `turning_points`).
    pub turning_points: Vec<TurningEntry>,
    pub points: Vec<Map<String, Value>>,
}

#[derive(Clone, Debug, Serialize)]
pub struct CaseReport {
    pub system: String,
    pub inputs: Value,
    pub force_n: f64,
    pub x_max_pp_mm: f64,
    pub x_max_freq_hz: f64,
    /// `X_max` placed exactly (`false`: its refinement failed, the largest computed point stands in).
    pub x_max_refined: bool,
    pub maxima: Vec<MaximumEntry>,
    pub response_maxima: Vec<Peak>,
    pub linear_modes_hz: Vec<f64>,
    pub branches: Vec<BranchEntry>,
    pub turning_points: Vec<TurningEntry>,
    pub stop: crate::solve::continuation::StopReason,
    pub stop_description: String,
    pub agreement: Option<Agreement>,
    /// Level-set loops that continuation showed not to be isolated, and traces that failed.
    pub isolated_notes: Vec<String>,
    pub stats: SweepStats,
    /// Sweeps the inverse problem ran.
    pub sweeps_run: usize,
    /// Model files: the factor on the file's forces (`force_n` over the first force's amplitude).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub force_scale: Option<f64>,
    /// What was not done, for example the isolated-branch search of a several-mount model.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
    /// Where the slow-flow stability of the connected branch changes (folds, or flagged
    /// Hopf-like and other changes away from a fold).
    pub stability_changes: Vec<StabilityChange>,
    /// Points of the connected branch with a growing eigenvalue pair outside the slow band
    /// (`|Im lambda| >= w / 2`), where the describing function has no amplitude to follow: reported,
    /// not counted as unstable. Counted where the count of such pairs is known
    /// (`fast_growing_points_basis`).
    pub fast_growing_points: usize,
    /// Where `fast_growing_points` was counted: "every point", or on a large system, whose
    /// eigenvalues are computed only where the slow-flow counts can change, the points whose
    /// eigenvalues were computed or whose count of fast pairs the computed points on either side
    /// certify, "K of M points".
    pub fast_growing_points_basis: String,
    /// The jumps of an upward and a downward stepped-sine sweep at this force.
    pub jumps: Vec<Jump>,
    /// The responses those sweeps record.
    pub stepped: Stepped,
    /// Folds whose jump lands on no stable part of the connected branch.
    pub stepped_notes: Vec<String>,
    /// Model files: the undamped modes with every mount at its static stiffness, and each
    /// mode's kinetic-energy fraction per coordinate (the decoupling table).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub modes: Vec<crate::analysis::decoupling::ModeEntry>,
    /// Where `modes` froze the mounts.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub modes_at: Option<String>,
    /// `--uncertainty`: the parametric bootstrap of the mount data at this force.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub uncertainty: Option<crate::analysis::uncertainty::UncertaintyReport>,
    /// `sweep`: the stretches of the connected branch where a mount works outside its table's
    /// amplitudes (`analysis::data_range`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mounts_beyond_data_range: Option<Vec<crate::analysis::data_range::BeyondDataRange>>,
    /// Stopped by the user (Ctrl-C): what was computed, the notes say what was left out
    /// (absent when the case ran to its end).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub interrupted: bool,
    /// `sweep --response velocity|acceleration`: the quantity, its units and amplitude
    /// convention (`analysis::response_quantity::describe`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub response_quantity: Option<Value>,
    /// The local maxima of that quantity of every response (at other frequencies than the
    /// displacement's), each value under its unit's key (`accel_m_s2_0p` ...).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub quantity_maxima: Vec<Map<String, Value>>,
    /// `sweep --step-hz`: the stepped-sine curves on the rig's grid (`analysis::rig::grid`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stepped_grid: Option<crate::analysis::rig::grid::SteppedGrid>,
}

/// What an interrupt during the mode labels leaves out (in the interrupted note's list).
pub const LABELS_LEFT_OUT: &str =
    "mode labels of the maxima from where it stopped, and the maxima of the responses after it";

/// The note of a several-mount model, whose level set is not defined.
pub const NO_ISOLATED_SEARCH: &str = "isolated branches were not searched: the level set G(w, X) = F needs one mount amplitude, this model has several (every point is checked with all mounts frozen at their X_i instead)";

/// Everything computed for one case, kept for sinks that need more than the report.
pub struct Case {
    pub report: CaseReport,
    pub sweep: Sweep,
    /// The slow-flow stability of every point of `sweep`.
    pub stability: BranchStability,
    pub isolated: Vec<IsolatedBranch>,
}

fn point_map(freq_hz: f64, x_pp_m: f64, responses: &[(String, f64)]) -> Map<String, Value> {
    let mut m = Map::new();
    m.insert("freq_hz".into(), Value::from(freq_hz));
    m.insert("x_pp_mm".into(), Value::from(x_pp_m * 1e3));
    for (name, v) in responses {
        if name != "x" {
            m.insert(format!("{name}_pp_mm"), Value::from(v * 1e3));
        }
    }
    m
}

/// `mounts_pp_mm` (every mount's, or mount axis's, X by name), `transmitted_force_n` (the 0-p
/// amplitude of the force `K(iw, X) d` each passes), `coordinates_pp` (mm p-p for
/// translations, mrad p-p for rotations) and `coordinates_phase_deg` (each coordinate's phase
/// behind the force `cos wt`, degrees, in (-180, 180]) of one point at `w` (rad/s).
fn add_mounts_and_coordinates(problem: &HbmProblem, xi: &nalgebra::DVector<f64>, w: f64, m: &mut Map<String, Value>) {
    let system = problem.system;
    let mut mounts = Map::new();
    let mut forces = Map::new();
    for (i, (mount, x)) in system.mounts.iter().zip(problem.mount_amplitudes_pp(xi)).enumerate() {
        mounts.insert(mount.name.clone(), Value::from(x * 1e3));
        if let Some(f) = system.mount_row(i) {
            forces.insert(mount.name.clone(), Value::from(xi[3 * f + 1].hypot(xi[3 * f + 2])));
        }
    }
    for axis in &system.linear_axes {
        let x = problem.amplitude_pp(xi, &axis.selector);
        mounts.insert(axis.name.clone(), Value::from(x * 1e3));
        forces.insert(axis.name.clone(), Value::from(0.5 * x * axis.k_n_per_m.hypot(w * axis.c_n_s_per_m)));
    }
    let mut coordinates = Map::new();
    let mut phases = Map::new();
    // The same amplitudes in maps of one unit each (`coordinates_pp` mixes mm and mrad).
    let (mut translations, mut rotations) = (Map::new(), Map::new());
    for (j, v) in system.variables.iter().enumerate() {
        if v.kind != VariableKind::Force {
            let (s, c) = (xi[3 * j + 1], xi[3 * j + 2]);
            let pp = Value::from(2.0 * s.hypot(c) * 1e3);
            coordinates.insert(v.name.clone(), pp.clone());
            if v.kind == VariableKind::Rotation { &mut rotations } else { &mut translations }
                .insert(v.name.clone(), pp);
            // q = s sin wt + c cos wt = Re((c - i s) e^{iwt}): the phase behind the force cos wt
            phases.insert(v.name.clone(), Value::from((-s).atan2(c).to_degrees()));
        }
    }
    m.insert("coordinates_phase_deg".into(), Value::Object(phases));
    if !translations.is_empty() {
        m.insert("coordinates_pp_mm".into(), Value::Object(translations));
    }
    if !rotations.is_empty() {
        m.insert("coordinates_pp_mrad".into(), Value::Object(rotations));
    }
    m.insert("mounts_pp_mm".into(), Value::Object(mounts));
    if !forces.is_empty() {
        m.insert("transmitted_force_n".into(), Value::Object(forces));
    }
    m.insert("coordinates_pp".into(), Value::Object(coordinates));
}

/// Analyses one case: the force (given, or found for `X_max`), the connected branch by
/// continuation, all other branches from the level set, maxima, agreement.
pub fn analyse(
    system: &System,
    forcing: Forcing,
    settings: &ContinuationSettings,
    grid: Option<&LevelGrid>,
    inputs: Value,
) -> Result<Case, AnalysisError> {
    analyse_watched(system, forcing, settings, grid, inputs, &Unwatched)
}

/// [`analyse`] with each phase and continuation step told to `watch`. Once `watch` is
/// cancelled the sweep stops where it is and the phases not started are left out: the case is
/// what was computed, with `interrupted` set and a note naming what was not run (with `X_max`
/// as the target, the sweep is the inverse problem's trial at its last force).
pub fn analyse_watched(
    system: &System,
    forcing: Forcing,
    settings: &ContinuationSettings,
    grid: Option<&LevelGrid>,
    inputs: Value,
    watch: &dyn Watch,
) -> Result<Case, AnalysisError> {
    watch.phase(Phase::Continuation);
    let connected = connected_sweep(system, forcing, settings, watch)?;
    let (force, sweep_result, runs) = (connected.force, connected.sweep, connected.runs);
    let problem = HbmProblem::new(system, force);
    let xm = sweep_x_max_checked(&problem, &sweep_result, settings);
    let (x_max_freq_hz, x_max) = (xm.freq_hz, xm.x_pp_m);
    let modes = linear_modes_hz(system, labelling_amplitude_pp_m(system));
    let max = (x_max, x_max_freq_hz, xm.refined);
    let (checks, others) = branch_checks(&problem, &sweep_result, settings, grid, max, watch);
    let ((mut branches, agreement, isolated, mut notes, isolated_notes), mut left_out) = checks;
    let ((maxima, response_maxima, (stability, stepped)), left_later) = others;
    left_out.extend(left_later);
    if stability.points.len() == sweep_result.points.len() {
        for (i, p) in branches[0].points.iter_mut().enumerate() {
            p.insert("stable".into(), Value::from(stability.stable(i)));
        }
    }
    let interrupted = connected.interrupted || !left_out.is_empty() || watch.cancelled();
    if interrupted {
        notes.push(interrupted_note(&connected.trial, &left_out));
    }
    let report = CaseReport {
        system: system.name.clone(),
        inputs,
        force_n: force,
        x_max_pp_mm: x_max * 1e3,
        x_max_freq_hz,
        x_max_refined: xm.refined,
        maxima,
        response_maxima,
        linear_modes_hz: modes,
        branches,
        turning_points: sweep_result
            .turning_points
            .iter()
            .map(|t| TurningEntry { freq_hz: t.freq_hz, x_pp_mm: t.x_pp_mm, refined: t.refined })
            .collect(),
        stop: sweep_result.stop.clone(),
        stop_description: sweep_result.stop.describe(),
        agreement,
        isolated_notes,
        stats: sweep_result.stats.clone(),
        sweeps_run: runs,
        force_scale: None,
        notes,
        stability_changes: stability.changes.clone(),
        fast_growing_points: stability.points.iter().filter(|p| p.fast_unstable_pairs.is_some_and(|k| k > 0)).count(),
        fast_growing_points_basis: fast_growing_basis(&stability),
        jumps: stepped.jumps,
        stepped: stepped.stepped,
        stepped_notes: stepped.notes,
        modes: Vec::new(),
        modes_at: None,
        uncertainty: None,
        mounts_beyond_data_range: None,
        interrupted,
        response_quantity: None,
        quantity_maxima: Vec::new(),
        stepped_grid: None,
    };
    Ok(Case { report, sweep: sweep_result, stability, isolated })
}

/// The checks of a single-mount case's level set, or of a several-mount case's frozen mounts.
type SideChecks = (Vec<BranchEntry>, Option<Agreement>, Vec<IsolatedBranch>, Vec<String>, Vec<String>);

/// The maxima with their labels, the stability and the stepped sine.
type OtherChecks = (Vec<MaximumEntry>, Vec<Peak>, (BranchStability, crate::analysis::stepped::SteppedSine));

/// The checks on the connected branch, which do not depend on each other, on both cores: the
/// level set's (or the frozen mounts') on one side; the maxima, the stability and the stepped
/// sine on the other. Each side is computed as it would be alone, so the results do not depend
/// on the threads; each side's left-out phases come with it, in the order they would run.
fn branch_checks(
    problem: &HbmProblem,
    sweep_result: &Sweep,
    settings: &ContinuationSettings,
    grid: Option<&LevelGrid>,
    max: (f64, f64, bool),
    watch: &dyn Watch,
) -> ((SideChecks, Vec<&'static str>), (OtherChecks, Vec<&'static str>)) {
    let system = problem.system;
    rayon::join(
        || {
            let mut phases = Phases { watch, left_out: Vec::new() };
            let side = if system.is_multi_mount() {
                several_mounts_side(problem, sweep_result, settings, max, &mut phases)
            } else {
                let side = level_set_side(problem, sweep_result, settings, grid, max, &mut phases);
                (side.0, side.1, side.2, Vec::new(), side.3)
            };
            (side, phases.left_out)
        },
        || {
            // The labels follow roots one peak after another; the stability's points run on
            // whatever core the labels leave (on a chain of 32 masses each is seconds).
            let ((maxima, response_maxima, labels_cut), (stability_stepped, mut left_out)) = rayon::join(
                || labelled_maxima(problem, sweep_result, settings, watch),
                || {
                    let mut phases = Phases { watch, left_out: Vec::new() };
                    (stability_and_stepped(problem, sweep_result, settings, &mut phases), phases.left_out)
                },
            );
            if labels_cut {
                left_out.insert(0, LABELS_LEFT_OUT);
            }
            ((maxima, response_maxima, stability_stepped), left_out)
        },
    )
}

/// The maxima of the amplitude and of every response with their mode labels, and whether the
/// watch stopped the labels (the maxima from there on unlabelled, the responses after it not
/// located).
fn labelled_maxima(
    problem: &HbmProblem,
    sweep_result: &Sweep,
    settings: &ContinuationSettings,
    watch: &dyn Watch,
) -> (Vec<MaximumEntry>, Vec<Peak>, bool) {
    let system = problem.system;
    let cancelled = || watch.cancelled();
    let labeller = ModeLabeller::until(system, &cancelled);
    let maxima =
        MaximumEntry::labelled(&labeller, system, &local_maxima(problem, sweep_result, &system.amplitude, settings));
    let peaks = peaks_labelled(problem, sweep_result, settings, &labeller);
    (maxima, peaks, labeller.stopped())
}

/// The slow-flow stability of every point and the stepped sine on it, each unless the run is
/// stopped before it starts.
fn stability_and_stepped(
    problem: &HbmProblem,
    sweep_result: &Sweep,
    settings: &ContinuationSettings,
    phases: &mut Phases,
) -> (BranchStability, crate::analysis::stepped::SteppedSine) {
    let none = || BranchStability { points: Vec::new(), changes: Vec::new() };
    let stability = if phases.run(Phase::Stability) {
        let watch = phases.watch;
        branch_stability_until(problem, sweep_result, &|| watch.cancelled()).unwrap_or_else(|| {
            phases.left_out.push(Phase::Stability.describe());
            none()
        })
    } else {
        none()
    };
    let stepped = if phases.run(Phase::Stepped) {
        stepped_sine(problem, sweep_result, &stability, settings)
    } else {
        Default::default()
    };
    (stability, stepped)
}

/// The checks of a several-mount model's connected branch: every point with all mounts frozen
/// at their `X_i`, and the two-mount search for isolated branches (unless interrupted).
#[allow(clippy::type_complexity)]
fn several_mounts_side(
    problem: &HbmProblem,
    sweep_result: &Sweep,
    settings: &ContinuationSettings,
    max: (f64, f64, bool),
    phases: &mut Phases,
) -> (Vec<BranchEntry>, Option<Agreement>, Vec<IsolatedBranch>, Vec<String>, Vec<String>) {
    let check = crate::analysis::frozen_mount_check(problem, sweep_result);
    let agreement = Some(Agreement::frozen_only(&check, max.0 * 1e3));
    let searched = if phases.run(Phase::IsolatedBranches) {
        two_mount_side(problem, sweep_result, settings, max, phases.watch)
    } else {
        None
    };
    let side = searched.unwrap_or_else(|| {
        if !phases.left_out.contains(&Phase::IsolatedBranches.describe()) {
            phases.left_out.push("isolated-branch search (cut short)");
        }
        (vec![connected_entry(problem, sweep_result, max)], Vec::new(), Vec::new(), Vec::new())
    });
    (side.0, agreement, side.1, side.2, side.3)
}

/// The phases after the sweep: each runs (and is told to the watch) unless the watch is
/// cancelled, when it is left out and named in the case's note.
struct Phases<'a> {
    watch: &'a dyn Watch,
    left_out: Vec<&'static str>,
}

impl Phases<'_> {
    fn run(&mut self, phase: Phase) -> bool {
        if self.watch.cancelled() {
            self.left_out.push(phase.describe());
            return false;
        }
        self.watch.phase(phase);
        true
    }
}

/// What an interrupted case holds and what it left out.
fn interrupted_note(trial: &Option<f64>, left_out: &[&str]) -> String {
    let mut note = "interrupted (Ctrl-C): the result holds what was computed".to_string();
    if let Some(f) = trial {
        note.push_str(&format!(
            "; the force for the target X_max was not found: the points are the sweep at the trial force F = {f:.6} N"
        ));
    }
    if !left_out.is_empty() {
        note.push_str(&format!("; not run: {}", left_out.join(", ")));
    }
    note
}

/// The isolated branches of a model with several mounts: searched on the two-mount level set
/// where there are two mounts (and the search is sound), each traced by continuation; otherwise
/// a note says they were not searched, and why (`None`: `watch` stopped the search).
fn two_mount_side(
    problem: &HbmProblem,
    sweep_result: &Sweep,
    settings: &ContinuationSettings,
    max: (f64, f64, bool),
    watch: &dyn Watch,
) -> Option<(Vec<BranchEntry>, Vec<IsolatedBranch>, Vec<String>, Vec<String>)> {
    let (system, force, x_max) = (problem.system, problem.force, max.0);
    let mut branches = vec![connected_entry(problem, sweep_result, max)];
    if system.mounts.len() != 2 {
        return Some((branches, Vec::new(), vec![NO_ISOLATED_SEARCH.to_string()], Vec::new()));
    }
    let level_set = super::isolated::two_mount_level_set_until(system, settings, &|| watch.cancelled());
    if watch.cancelled() {
        return None;
    }
    Some(match level_set {
        Ok((level, grid)) => {
            let search =
                super::isolated::search_two_mounts(system, (force, settings), (&level, &grid), sweep_result, x_max);
            for b in &search.isolated {
                branches.push(isolated_entry(system, force, b));
            }
            let note = format!(
                "isolated branches searched on the two-mount level set: a {} x {} grid of (frequency, X of the target mount), the other mount's X solved at each node (unique at every node), each loop traced by continuation",
                search.grid[0], search.grid[1]
            );
            let isolated_notes = search
                .notes
                .iter()
                .map(|n| format!("level-set loop at {:.3} Hz, X = {:.4} mm p-p: {}", n.freq_hz, n.x_pp_mm, n.text))
                .collect();
            (branches, search.isolated, vec![note], isolated_notes)
        }
        Err(why) => (branches, Vec::new(), vec![format!("isolated branches were not searched: {why}")], Vec::new()),
    })
}

/// The single-mount checks: the level set at the case's force, its agreement with the connected
/// branch, and its isolated branches (traced by continuation), each phase run only if
/// `phases` lets it (not once the case is interrupted); the connected branch's entry first.
fn level_set_side(
    problem: &HbmProblem,
    sweep_result: &Sweep,
    settings: &ContinuationSettings,
    grid: Option<&LevelGrid>,
    max: (f64, f64, bool),
    phases: &mut Phases,
) -> (Vec<BranchEntry>, Option<Agreement>, Vec<IsolatedBranch>, Vec<String>) {
    // The connected branch's entry needs nothing of the level set: a job for whichever core is
    // free first (the other side's stability often ends before these checks do).
    let (checks, connected) = rayon::join(
        || level_set_checks(problem, sweep_result, settings, grid, max.0, phases),
        || connected_entry(problem, sweep_result, max),
    );
    let (mut branches, agreement, isolated, notes) = checks;
    branches.insert(0, connected);
    (branches, agreement, isolated, notes)
}

/// [`level_set_side`]'s checks, with the isolated branches' entries.
fn level_set_checks(
    problem: &HbmProblem,
    sweep_result: &Sweep,
    settings: &ContinuationSettings,
    grid: Option<&LevelGrid>,
    x_max: f64,
    phases: &mut Phases,
) -> (Vec<BranchEntry>, Option<Agreement>, Vec<IsolatedBranch>, Vec<String>) {
    let (system, force) = (problem.system, problem.force);
    let mut branches = Vec::new();
    if !phases.run(Phase::LevelSet) {
        phases.run(Phase::IsolatedBranches);
        return (branches, None, Vec::new(), Vec::new());
    }
    let owned_grid;
    let grid = match grid {
        Some(g) => g,
        None => {
            owned_grid = level_grid_for(system, settings);
            &owned_grid
        }
    };
    let watch = phases.watch;
    let checked =
        super::check_against_level_set_until(problem, sweep_result, grid, settings, x_max, &|| watch.cancelled());
    let Some((agreement, level)) = checked else {
        phases.left_out.push(Phase::LevelSet.describe());
        phases.run(Phase::IsolatedBranches);
        return (branches, None, Vec::new(), Vec::new());
    };
    if !phases.run(Phase::IsolatedBranches) {
        return (branches, agreement, Vec::new(), Vec::new());
    }
    let mut isolated = isolated_branches(system, force, &level, x_max);
    let notes = validate_isolated_branches(system, force, settings, sweep_result, &mut isolated);
    let isolated_notes = notes
        .iter()
        .map(|n| format!("level-set loop at {:.3} Hz, X = {:.4} mm p-p: {}", n.freq_hz, n.x_pp_mm, n.text))
        .collect();
    for b in &isolated {
        branches.push(isolated_entry(system, force, b));
    }
    (branches, agreement, isolated, isolated_notes)
}

/// The connected branch of a case: its force, its sweep, how many sweeps that took, whether
/// the watch stopped it, and (stopped in the inverse problem) the trial force it stopped at.
struct Connected {
    force: f64,
    sweep: Sweep,
    runs: usize,
    interrupted: bool,
    trial: Option<f64>,
}

/// The force of a case and the sweep of its connected branch, every step told to `watch`.
fn connected_sweep(
    system: &System,
    forcing: Forcing,
    settings: &ContinuationSettings,
    watch: &dyn Watch,
) -> Result<Connected, AnalysisError> {
    let stopped = |s: &Sweep| matches!(s.stop, crate::solve::continuation::StopReason::Interrupted { .. });
    Ok(match forcing {
        Forcing::ForceN(f) => {
            let problem = HbmProblem::new(system, f);
            let s = sweep(&problem, settings, &mut Steps(watch)).map_err(|e| AnalysisError::of_sweep(system, f, e))?;
            Connected { force: f, interrupted: stopped(&s), sweep: s, runs: 1, trial: None }
        }
        Forcing::XMaxPpMm(x) => match force_for_x_max_or_interrupted(system, x * 1e-3, settings, &mut Steps(watch))? {
            InverseEnd::Found(r) => {
                Connected { force: r.force, sweep: r.sweep, runs: r.sweeps_run, interrupted: false, trial: None }
            }
            InverseEnd::Interrupted { force, sweep, sweeps_run } => {
                Connected { force, sweep, runs: sweeps_run, interrupted: true, trial: Some(force) }
            }
        },
    })
}

/// The connected branch, by continuation, with its largest amplitude `x_max` (m p-p) at
/// `x_max_freq_hz`.
fn connected_entry(
    problem: &HbmProblem,
    sweep_result: &Sweep,
    (x_max, x_max_freq_hz, refined): (f64, f64, bool),
) -> BranchEntry {
    let system = problem.system;
    let responses_at = |xi: &nalgebra::DVector<f64>| -> Vec<(String, f64)> {
        // Mounts and rotations go to `mounts_pp_mm` and `coordinates_pp` (rotations are not in mm).
        let own_key = |name: &str| {
            system.variables.iter().any(|v| v.name == name && v.kind == VariableKind::Rotation)
                || system.mounts.iter().any(|m| m.name == name)
                || system.linear_axes.iter().any(|a| a.name == name)
        };
        system
            .responses
            .iter()
            .filter(|r| !own_key(&r.name))
            .map(|r| (r.name.clone(), problem.amplitude_pp(xi, &r.selector)))
            .collect()
    };
    BranchEntry {
        connected: true,
        method: "continuation",
        kind: BranchKind::Connected,
        max_x_pp_mm: x_max * 1e3,
        max_freq_hz: x_max_freq_hz,
        exceeds_x_max: false,
        beyond_data_range: false,
        reaches_amplitude_limit: !sweep_result.stop.is_completed(),
        refined,
        trace: None,
        turning_points: Vec::new(),
        // The points on either core, in order (a few microseconds each).
        points: sweep_result
            .points
            .par_iter()
            .with_min_len(16)
            .map(|p| {
                let mut m = point_map(p.freq_hz(), p.x_pp_m, &responses_at(&p.xi));
                add_mounts_and_coordinates(problem, &p.xi, p.w, &mut m);
                m
            })
            .collect(),
    }
}

/// An isolated branch at `force`: the level set's, traced by continuation where that closed.
fn isolated_entry(system: &System, force: f64, b: &IsolatedBranch) -> BranchEntry {
    BranchEntry {
        connected: false,
        method: b.method,
        refined: b.max_refined,
        trace: b.continuation_stop.clone(),
        turning_points: b
            .turning_points
            .iter()
            .map(|t| TurningEntry { freq_hz: t.freq_hz, x_pp_mm: t.x_pp_mm, refined: t.refined })
            .collect(),
        kind: b.kind,
        max_x_pp_mm: b.max_x_pp_mm,
        max_freq_hz: b.max_freq_hz,
        exceeds_x_max: b.exceeds_x_max,
        beyond_data_range: b.beyond_data_range,
        reaches_amplitude_limit: b.reaches_amplitude_limit,
        // The points on either core, in order; each point's system frozen once for all its
        // responses.
        points: b
            .points
            .par_iter()
            .enumerate()
            .with_min_len(8)
            .map(|(k, p)| {
                let frozen = b.frozen_at(system, k);
                let r: Vec<(String, f64)> = system
                    .responses
                    .iter()
                    .map(|r| {
                        let h = frozen.receptance(&r.selector, TWO_PI * p.freq_hz);
                        (r.name.clone(), h.map_or(f64::NAN, |h| 2.0 * force * h.norm()))
                    })
                    .collect();
                let mut m = point_map(p.freq_hz, p.x_pp_m, &r);
                // A rotation's `NAME_pp_mm` holds mrad (deprecated there): `NAME_pp_mrad` beside.
                for (name, v) in &r {
                    if system.response(name).is_some_and(|r| system.picks_rotations_only(&r.selector)) {
                        m.insert(format!("{name}_pp_mrad"), Value::from(v * 1e3));
                    }
                }
                m
            })
            .collect(),
    }
}

/// `fast_growing_points_basis` where every point of the branch has its count of fast pairs.
pub const FAST_COUNTED_EVERYWHERE: &str = "every point";

/// [`CaseReport::fast_growing_points_basis`]: the points where the count of fast growing pairs
/// is known.
fn fast_growing_basis(stability: &BranchStability) -> String {
    let (known, all) =
        (stability.points.iter().filter(|p| p.fast_unstable_pairs.is_some()).count(), stability.points.len());
    if known == all {
        FAST_COUNTED_EVERYWHERE.to_string()
    } else {
        format!(
            "{known} of {all} points (eigenvalues computed, or the count of fast pairs certified by the computed points on either side)"
        )
    }
}
