//! The model's stepped-sine response at a record's own frequencies and directions. The
//! connected branch is traced once by continuation over the record's band, with its stability;
//! a sweep of the rig then walks along it in the rig's direction, step by step, while the branch
//! is stable and moves the rig's way, and at a fold jumps (as `analysis::stepped` does) to the
//! stable part of the branch that crosses the fold's frequency nearest the fold's amplitude.
//! Each step is solved by Newton at its own frequency from the branch's points around it (not
//! interpolated), so the prediction is on the branch the rig is on, and jumps where the model's
//! rig would jump.
//!
//! [`follow_parameters`] re-solves every step of a prediction for a nearby system from the same
//! states at the same frequencies: a continuation in the parameters that keeps each step on its
//! branch, which is what a calibration's Jacobian differentiates.

use super::{column_value, Direction, RigRecord, RigSweep};
use crate::analysis::stepped::{fold_between, nodes_of, stable_crossings, Node};
use crate::model::system::System;
use crate::solve::continuation::{sweep, ContinuationSettings, NoObserver, Sweep, Tracer, TWO_PI};
use crate::solve::hbm::HbmProblem;
use crate::solve::stability::branch_stability;
use nalgebra::DVector;
use serde::Serialize;

/// A jump of a stepped sweep (the model's at a fold, or one read off a record).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct RigJump {
    pub sweep: Direction,
    pub freq_hz: f64,
    pub from_x_pp_mm: f64,
    pub to_x_pp_mm: f64,
    /// A record's jump: the two steps it lies between (Hz).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub between_hz: Option<[f64; 2]>,
}

impl RigJump {
    /// `at F Hz from A to B mm p-p`, for the terminal and a record's comment lines.
    pub fn describe(&self) -> String {
        format!("at {:.4} Hz from {:.4} to {:.4} mm p-p", self.freq_hz, self.from_x_pp_mm, self.to_x_pp_mm)
    }
}

/// The model's state at one step of the rig.
#[derive(Clone, Debug)]
pub struct StepState {
    /// rad/s
    pub w: f64,
    pub xi: DVector<f64>,
    /// Newton converged at the step's frequency on the segment the rig is on (else the branch's
    /// interpolated state stands in).
    pub refined: bool,
    /// How many jumps the sweep made before this step.
    pub jumps_before: usize,
}

/// One sweep of the record as the model's rig runs it.
#[derive(Clone, Debug)]
pub struct SweepPrediction {
    pub direction: Direction,
    /// Per row; `None` past a jump that lands on no stable part of the branch, or past its end.
    pub states: Vec<Option<StepState>>,
    pub jumps: Vec<RigJump>,
    pub note: Option<String>,
}

/// The model's stepped response to a record.
#[derive(Clone, Debug)]
pub struct Prediction {
    pub force_n: f64,
    pub sweeps: Vec<SweepPrediction>,
    /// The connected branch over the record's band.
    pub branch: Sweep,
}

impl Prediction {
    pub fn jumps(&self) -> Vec<RigJump> {
        self.sweeps.iter().flat_map(|s| s.jumps.iter().cloned()).collect()
    }

    pub fn notes(&self) -> Vec<String> {
        self.sweeps.iter().filter_map(|s| s.note.clone()).collect()
    }
}

/// A prediction failed before any step: why.
#[derive(Debug, Clone, thiserror::Error)]
#[error("the model's sweep over {from_hz:.4} .. {to_hz:.4} Hz failed: {why}")]
pub struct PredictionError {
    pub from_hz: f64,
    pub to_hz: f64,
    pub why: String,
}

/// The band the branch is traced over: the record's, 2 % wider on each side.
fn band(record: &RigRecord) -> (f64, f64) {
    let all = record.sweeps.iter().flat_map(|s| s.freq_hz.iter().copied());
    let (lo, hi) = all.fold((f64::INFINITY, 0.0f64), |(lo, hi), f| (lo.min(f), hi.max(f)));
    (lo / 1.02, hi * 1.02)
}

/// The model's stepped response to every sweep of `record` at force `force_n` (the first
/// force's amplitude, N 0-p).
pub fn predict(system: &System, force_n: f64, record: &RigRecord) -> Result<Prediction, PredictionError> {
    let (from_hz, to_hz) = band(record);
    let settings = ContinuationSettings { freq_from_hz: from_hz, freq_to_hz: to_hz, ..Default::default() };
    let problem = HbmProblem::new(system, force_n);
    let branch = sweep(&problem, &settings, &mut NoObserver).map_err(|e| PredictionError {
        from_hz,
        to_hz,
        why: e.to_string(),
    })?;
    let stability = branch_stability(&problem, &branch);
    let nodes = nodes_of(&branch, &stability);
    let tracer = Tracer::new(&problem, branch.scales.clone(), settings);
    let mut sweeps: Vec<SweepPrediction> =
        record.sweeps.iter().map(|rig| walk(&tracer, &branch, &nodes, rig)).collect();
    if !branch.stop.is_completed() {
        for s in sweeps.iter_mut().filter(|s| s.states.iter().any(Option::is_none)) {
            s.note.get_or_insert_with(|| {
                format!("the branch ends before the record's band does: {}", branch.stop.describe())
            });
        }
    }
    Ok(Prediction { force_n, sweeps, branch })
}

/// One sweep of the rig along the branch (see the module's notes).
fn walk(tracer: &Tracer, branch: &Sweep, all: &[Node], rig: &RigSweep) -> SweepPrediction {
    let up = rig.ascending();
    let branch_up = all.first().map(|n| n.freq_hz) <= all.last().map(|n| n.freq_hz);
    let nodes: Vec<&Node> = if branch_up == up { all.iter().collect() } else { all.iter().rev().collect() };
    let sign = if up { 1.0 } else { -1.0 };
    let walkable = |a: &Node, b: &Node| (b.freq_hz - a.freq_hz) * sign > 0.0 && (b.stable || !a.stable);
    let mut out = SweepPrediction { direction: rig.direction, states: Vec::new(), jumps: Vec::new(), note: None };
    let mut k = 0;
    for &f in &rig.freq_hz {
        if out.note.is_some() {
            out.states.push(None);
            continue;
        }
        let segment = loop {
            let Some(b) = nodes.get(k + 1) else { break None };
            let a = nodes[k];
            if walkable(a, b) {
                if (b.freq_hz - f) * sign >= 0.0 {
                    break Some(k);
                }
                k += 1;
                continue;
            }
            let (fold_f, fold_x) = fold_between(branch, a, b);
            let Some(j) = landing(&nodes, k, fold_f, fold_x, sign) else {
                out.note = Some(format!(
                    "{} sweep: the jump at {fold_f:.4} Hz (X = {:.4} mm p-p) lands on no stable part of the connected branch; the prediction ends there",
                    rig.direction.label(),
                    fold_x * 1e3
                ));
                break None;
            };
            let to = solve_on_segment(tracer, branch, (nodes[j - 1], nodes[j]), fold_f);
            let to_x = tracer.problem.mount_amplitude_pp(&to.0);
            out.jumps.push(RigJump {
                sweep: rig.direction,
                freq_hz: fold_f,
                from_x_pp_mm: fold_x * 1e3,
                to_x_pp_mm: to_x * 1e3,
                between_hz: None,
            });
            k = j - 1;
        };
        let state = segment.map(|k| {
            let (xi, refined) = solve_on_segment(tracer, branch, (nodes[k], nodes[k + 1]), f);
            StepState { w: TWO_PI * f, xi, refined, jumps_before: out.jumps.len() }
        });
        if state.is_none() && out.note.is_none() {
            out.note = Some(format!("{} sweep: the branch ends before {f:.4} Hz", rig.direction.label()));
        }
        out.states.push(state);
    }
    out
}

/// The segment `(j - 1, j)` (in the rig's order) the rig lands on after the fold at `fold_f`
/// reached from node `k`: stable, ahead of `k`, crossing `fold_f` the rig's way, nearest the
/// fold's amplitude if several.
fn landing(nodes: &[&Node], k: usize, fold_f: f64, fold_x: f64, sign: f64) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (j, t) in stable_crossings(nodes, k, fold_f, sign) {
        let (a, b) = (nodes[j - 1], nodes[j]);
        let x = a.x_pp_m + t * (b.x_pp_m - a.x_pp_m);
        if best.is_none_or(|(_, bx)| (x - fold_x).abs() < (bx - fold_x).abs()) {
            best = Some((j, x));
        }
    }
    best.map(|(j, _)| j)
}

/// The state at `f` on the segment between two nodes: Newton at `f` from the interpolated state,
/// kept where it stays on the segment (it may slide to the other side of a nearby fold). A
/// curved segment (its amplitude bulges beyond both ends' between them) is then followed at
/// fixed frequencies from each end in [`MARCH_STEPS`] steps: where both marches meet, that is
/// the state. Else the interpolated state (`false`).
fn solve_on_segment(tracer: &Tracer, branch: &Sweep, (a, b): (&Node, &Node), f: f64) -> (DVector<f64>, bool) {
    let t = ((f - a.freq_hz) / (b.freq_hz - a.freq_hz)).clamp(0.0, 1.0);
    let (pa, pb) = (&branch.points[a.index], &branch.points[b.index]);
    let guess = &pa.xi + (&pb.xi - &pa.xi) * t;
    let x_guess = a.x_pp_m + t * (b.x_pp_m - a.x_pp_m);
    let reach = (b.x_pp_m - a.x_pp_m).abs().max(1e-3 * x_guess);
    let x = |xi: &DVector<f64>| tracer.problem.mount_amplitude_pp(xi);
    if let Some((xi, _)) = tracer.newton_at_fixed_w(&guess, TWO_PI * f) {
        if (x(&xi) - x_guess).abs() <= reach {
            return (xi, true);
        }
    }
    let from_a = march(tracer, &pa.xi, a.freq_hz, f);
    let from_b = march(tracer, &pb.xi, b.freq_hz, f);
    match (from_a, from_b) {
        (Some(xa), Some(xb)) if (x(&xa) - x(&xb)).abs() <= 1e-9 * x(&xa) => (xa, true),
        _ => (guess, false),
    }
}

/// Steps of a march along a segment at fixed frequencies.
const MARCH_STEPS: usize = 16;

/// The state at `f` reached from `xi` at `from_hz` by Newton at [`MARCH_STEPS`] frequencies
/// in between, each from the last.
fn march(tracer: &Tracer, xi: &DVector<f64>, from_hz: f64, f: f64) -> Option<DVector<f64>> {
    let mut xi = xi.clone();
    for k in 1..=MARCH_STEPS {
        let fk = from_hz + (f - from_hz) * k as f64 / MARCH_STEPS as f64;
        xi = tracer.newton_at_fixed_w(&xi, TWO_PI * fk)?.0;
    }
    Some(xi)
}

/// Every step of `base` re-solved for `system` at `force_n` (a nearby set of parameters) by Newton at the
/// step's frequency from the base state; `None` where Newton fails or leaves the branch (the
/// mount amplitude moves by more than 20 %).
pub fn follow_parameters(system: &System, force_n: f64, base: &Prediction) -> Vec<Vec<Option<StepState>>> {
    let problem = HbmProblem::new(system, force_n);
    let settings = ContinuationSettings::default();
    let tracer = Tracer::new(&problem, base.branch.scales.clone(), settings);
    let base_problem_x = |xi: &DVector<f64>| problem.mount_amplitude_pp(xi);
    base.sweeps
        .iter()
        .map(|s| {
            s.states
                .iter()
                .map(|state| {
                    let state = state.as_ref()?;
                    let (xi, _) = tracer.newton_at_fixed_w(&state.xi, state.w)?;
                    let (x0, x1) = (base_problem_x(&state.xi), base_problem_x(&xi));
                    ((x1 / x0).ln().abs() < 0.2).then(|| StepState { xi, ..state.clone() })
                })
                .collect()
        })
        .collect()
}

/// The model's value of every measured cell: `[sweep][row][column]`, `None` where the record
/// has no value or the model no state.
pub fn predicted_values(
    system: &System,
    force_n: f64,
    record: &RigRecord,
    states: &[Vec<Option<StepState>>],
) -> Vec<Vec<Vec<Option<f64>>>> {
    let problem = HbmProblem::new(system, force_n);
    record
        .sweeps
        .iter()
        .zip(states)
        .map(|(rig, states)| {
            rig.values
                .iter()
                .zip(states)
                .map(|(row, state)| {
                    row.iter()
                        .zip(&record.columns)
                        .map(|(v, c)| {
                            let s = state.as_ref()?;
                            v.map(|_| column_value(&problem, c.quantity, &s.xi, s.w))
                        })
                        .collect()
                })
                .collect()
        })
        .collect()
}

/// The states of a prediction, as [`follow_parameters`] returns them.
pub fn states_of(p: &Prediction) -> Vec<Vec<Option<StepState>>> {
    p.sweeps.iter().map(|s| s.states.clone()).collect()
}
