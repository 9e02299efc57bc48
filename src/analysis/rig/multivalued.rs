//! Where the model has several steady responses at a step's frequency (between two folds of the
//! connected branch), which one its prediction is on: a record with no `direction` column has
//! one response per frequency, and the model's rig, stepping in the rows' order, stays on the
//! branch it is on until a fold. Counted on the connected branch (isolated branches are not
//! traced here), on the target mount's X.

use super::predict::Prediction;
use super::Direction;
use crate::model::system::System;
use crate::solve::continuation::TWO_PI;
use crate::solve::hbm::HbmProblem;
use serde::Serialize;

/// A run of steps where the connected branch crosses the step frequencies several times.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct MultivaluedStretch {
    pub sweep: Direction,
    pub from_hz: f64,
    pub to_hz: f64,
    pub steps: usize,
    /// How many steady responses the connected branch has at these frequencies.
    pub responses: usize,
    /// The one the prediction is on, counted from the largest X (1: the largest).
    pub rank_from_top: usize,
    /// `the largest`, `the smallest` or `a middle one` (between two folds: the unstable one).
    pub branch: String,
}

impl MultivaluedStretch {
    pub fn describe(&self) -> String {
        format!(
            "{} sweep: from {:.4} to {:.4} Hz ({} steps) the model has {} steady responses at each frequency; its prediction, stepping in the rows' order, is on {} of them",
            self.sweep.label(),
            self.from_hz,
            self.to_hz,
            self.steps,
            self.responses,
            self.branch
        )
    }
}

/// The target mount's X (m p-p) of every crossing of frequency `f` (Hz) by the branch, largest
/// first (a crossing at a branch point counted once).
fn crossings(prediction: &Prediction, f: f64) -> Vec<f64> {
    let p = &prediction.branch.points;
    let mut xs: Vec<f64> = Vec::new();
    for w in p.windows(2) {
        let (f0, f1) = (w[0].freq_hz(), w[1].freq_hz());
        if f0 == f1 || (f0 - f) * (f1 - f) > 0.0 {
            continue;
        }
        let t = (f - f0) / (f1 - f0);
        let x = w[0].x_pp_m + t * (w[1].x_pp_m - w[0].x_pp_m);
        if !xs.iter().any(|y| (y - x).abs() <= 1e-9 * x.abs()) {
            xs.push(x);
        }
    }
    xs.sort_by(|a, b| b.total_cmp(a));
    xs
}

/// Every stretch of every sweep of `prediction` (of `system`) where the response is multivalued.
pub fn multivalued_stretches(system: &System, prediction: &Prediction) -> Vec<MultivaluedStretch> {
    let problem = HbmProblem::new(system, prediction.force_n);
    let mut out: Vec<MultivaluedStretch> = Vec::new();
    for s in &prediction.sweeps {
        let mut open = false;
        for state in &s.states {
            let Some(state) = state else {
                open = false;
                continue;
            };
            let f = state.w / TWO_PI;
            let xs = crossings(prediction, f);
            if xs.len() < 2 {
                open = false;
                continue;
            }
            let x = problem.mount_amplitude_pp(&state.xi);
            let rank = 1 + (0..xs.len()).min_by(|&a, &b| (xs[a] - x).abs().total_cmp(&(xs[b] - x).abs())).unwrap_or(0);
            let branch = match rank {
                1 => "the largest",
                r if r == xs.len() => "the smallest",
                _ => "a middle one",
            };
            match out.last_mut() {
                Some(last) if open && last.responses == xs.len() && last.rank_from_top == rank => {
                    last.to_hz = f;
                    last.steps += 1;
                }
                _ => out.push(MultivaluedStretch {
                    sweep: s.direction,
                    from_hz: f,
                    to_hz: f,
                    steps: 1,
                    responses: xs.len(),
                    rank_from_top: rank,
                    branch: branch.to_string(),
                }),
            }
            open = true;
        }
    }
    out
}
