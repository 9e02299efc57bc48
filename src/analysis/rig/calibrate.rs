//! Calibration of named model fields on a rig record: least squares on the log amplitudes
//! (`20 log10(model / measured)`, dB) of the model's stepped prediction, by the one
//! Levenberg-Marquardt of `solve::least_squares`, with 95 % intervals from `s^2 (J^T J)^-1` at
//! the optimum.
//!
//! The jumps are part of the data, and a discontinuity: a fold that crosses a record frequency
//! moves one step from one response to the other. Two things keep it from stalling the fit:
//! - every evaluation is the full stepped prediction (the model's rig jumps where it jumps), but
//!   the Jacobian is a continuation in the parameters: each step is re-solved at its frequency
//!   from its own state for the perturbed parameters (`predict::follow_parameters`), so it is
//!   the derivative of the branch the step is on, with no spike where a jump crosses a step;
//! - the steps between the model's jump and the record's (on different responses in the two)
//!   are not compared point by point, which would make the cost jump as a fold crosses a step;
//!   each record jump is a residual of its own instead: zero while the model's jump lies within
//!   one record step of the record's bracket (the rig's jump is known to a step only, and a rig
//!   leaves a shrinking basin early), beyond that [`JUMP_DB_PER_STEP`] per step, so the cost is
//!   continuous in the parameters;
//! - residuals are weighted as in Huber's loss (quadratic up to `huber_db`, linear beyond), so
//!   a far-off start pulls with a bounded force.
//!
//! A positive parameter (start > 0, no negative lower bound) is stepped in its logarithm; any
//! other additively in units of its start; bounds `LO:HI` clip every step.

use super::compare::{record_jumps, residuals_db};
use super::predict::RigJump;
use super::predict::{follow_parameters, predict, predicted_values, states_of, Prediction};
use super::RigRecord;
use crate::model::system::System;
use crate::solve::least_squares::{levenberg_marquardt, t95, LeastSquares, LmSettings};
use nalgebra::{DMatrix, DVector};
use serde::Serialize;
use std::cell::{Cell, RefCell};

/// A model built at a set of parameter values: its system and the first force's amplitude (N).
pub type Build<'a> = dyn Fn(&[f64]) -> Result<(System, f64), String> + Sync + 'a;

/// A field set free: its path (as `study --vary` names it), start and bounds.
#[derive(Clone, Debug, PartialEq)]
pub struct FreeParameter {
    pub path: String,
    pub start: f64,
    pub lo: f64,
    pub hi: f64,
}

impl FreeParameter {
    /// Stepped in its logarithm.
    fn log(&self) -> bool {
        self.start > 0.0 && self.lo >= 0.0
    }

    /// `dp / dtheta` at `p`.
    fn scale(&self, p: f64) -> f64 {
        if self.log() {
            p
        } else if self.start != 0.0 {
            self.start.abs()
        } else {
            1.0
        }
    }
}

#[derive(Clone, Debug)]
pub struct CalibrationSettings {
    pub max_iterations: usize,
    /// Residuals beyond this (dB) weigh as in Huber's loss.
    pub huber_db: f64,
    /// Finite-difference step in the step coordinates.
    pub fd_step: f64,
    /// Asked before every trial step: `true` stops the run within one evaluation, keeping the
    /// best point (Ctrl-C).
    pub interrupt: Option<fn() -> bool>,
}

impl Default for CalibrationSettings {
    fn default() -> Self {
        CalibrationSettings { max_iterations: 50, huber_db: 3.0, fd_step: 1e-6, interrupt: None }
    }
}

/// A cell the model has no value for (its stepped sweep ended) counts as this far off, and so
/// does a record jump the model does not make.
const MISSING_DB: f64 = 40.0;
/// A model jump more than one record step outside the record's bracket costs this per step.
pub const JUMP_DB_PER_STEP: f64 = 3.0;

/// One iteration, as the progress line and the recording show it.
#[derive(Clone, Debug, Serialize)]
pub struct IterationRecord {
    pub iteration: usize,
    /// RMS of the plain dB residuals at the iteration's point.
    pub residual_rms_db: f64,
    /// The largest move of a step coordinate (log-parameters: a relative change).
    pub step: f64,
    pub values: Vec<f64>,
    /// The model's value of every measured cell at the iteration's point (`[sweep][row][column]`),
    /// for a viewer that watches the fit.
    #[serde(skip)]
    pub model: Option<super::compare::Cells>,
}

#[derive(Clone, Debug, Serialize)]
pub struct ParameterResult {
    pub path: String,
    pub start: f64,
    pub value: f64,
    pub std_error: f64,
    pub ci95: [f64; 2],
    pub bounds: [f64; 2],
}

#[derive(Clone, Debug, Serialize)]
pub struct CalibrationResult {
    pub parameters: Vec<ParameterResult>,
    /// `correlation[i][j]` of the estimates, in `parameters` order.
    pub correlation: Vec<Vec<f64>>,
    /// RMS of the dB residuals of every measured cell at the fit (the steps between the model's
    /// jump and the record's included).
    pub residual_rms_db: f64,
    pub start_residual_rms_db: f64,
    pub points: usize,
    /// The cells compared point by point at the fit (the others lie between two jumps).
    pub compared_points: usize,
    /// Each record jump's residual at the fit (dB; 0 within a step of the record's bracket).
    pub jump_residuals: Vec<f64>,
    pub iterations: usize,
    pub converged: bool,
    pub stopped: bool,
    /// Model evaluations: full stepped predictions, and parameter continuations for the Jacobian.
    pub predictions: usize,
    pub continuations: usize,
    pub huber_db: f64,
    pub discontinuity: String,
    pub warnings: Vec<String>,
    pub history: Vec<IterationRecord>,
    /// The stepped prediction at the fit.
    #[serde(skip)]
    pub prediction: Option<Prediction>,
}

#[derive(Debug, Clone, thiserror::Error)]
pub enum CalibrationError {
    #[error("the model cannot be evaluated at the start values: {0}")]
    Start(String),
    #[error("a calibration needs at least one free parameter and more measured values than free parameters ({values} values, {free} free)")]
    TooFew { values: usize, free: usize },
}

/// One evaluation: the plain dB residual of every measured cell (record order, a missing model
/// value as [`MISSING_DB`]), whether each is compared (not between the model's jump and the
/// record's), and the residual of each record jump.
#[derive(Clone)]
struct Evaluation {
    /// The model's values (`[sweep][row][column]`).
    values: super::compare::Cells,
    cells: Vec<f64>,
    compared: Vec<bool>,
    jumps: Vec<f64>,
}

/// The record's jumps: `(sweep, row it lands on, jump)`.
type RecordJumps = Vec<(usize, usize, RigJump)>;

fn evaluation(
    record: &RigRecord,
    model: &super::compare::Cells,
    prediction: &Prediction,
    jumps: &RecordJumps,
) -> Evaluation {
    let res = residuals_db(record, model);
    let (mut cells, mut compared) = (Vec::new(), Vec::new());
    for (si, (s, rs)) in record.sweeps.iter().zip(&res).enumerate() {
        let ps = &prediction.sweeps[si];
        for (row, (values, rrow)) in s.values.iter().zip(rs).enumerate() {
            let record_before = jumps.iter().filter(|(js, jr, _)| *js == si && *jr <= row).count();
            let between = ps.states[row].as_ref().is_some_and(|st| st.jumps_before.abs_diff(record_before) == 1);
            for (v, r) in values.iter().zip(rrow) {
                if v.is_some() {
                    cells.push(r.unwrap_or(MISSING_DB));
                    compared.push(!between);
                }
            }
        }
    }
    let jumps = jump_residuals(jumps, prediction);
    Evaluation { values: Vec::new(), cells, compared, jumps }
}

/// Per record jump: how far the model's jump of the same order in that sweep lies outside the
/// record's bracket, beyond one step, at [`JUMP_DB_PER_STEP`] per step.
fn jump_residuals(jumps: &RecordJumps, prediction: &Prediction) -> Vec<f64> {
    jumps
        .iter()
        .enumerate()
        .map(|(n, (si, _, j))| {
            let order = jumps[..n].iter().filter(|(s, _, _)| s == si).count();
            let [a, b] = j.between_hz.expect("a record jump has its bracket");
            let (lo, hi) = (a.min(b), a.max(b));
            match prediction.sweeps[*si].jumps.get(order) {
                Some(m) => {
                    let steps = (lo - m.freq_hz).max(m.freq_hz - hi).max(0.0) / (hi - lo);
                    (steps - 1.0).max(0.0) * JUMP_DB_PER_STEP
                }
                None => MISSING_DB,
            }
        })
        .collect()
}

/// Huber's weighting as residuals: `r` within `c`, `sign(r) sqrt(2 c |r| - c^2)` beyond (the
/// same sum of squares as the loss), and its derivative.
fn huber(r: f64, c: f64) -> (f64, f64) {
    if r.abs() <= c {
        (r, 1.0)
    } else {
        let v = (2.0 * c * r.abs() - c * c).sqrt();
        (r.signum() * v, c / v)
    }
}

struct Problem<'a> {
    record: &'a RigRecord,
    free: &'a [FreeParameter],
    build: &'a Build<'a>,
    settings: &'a CalibrationSettings,
    record_jumps: RecordJumps,
    /// The last evaluation: its values, prediction and residuals.
    last: Option<(Vec<f64>, Prediction, Evaluation)>,
    /// The last evaluation whose Jacobian was taken (LM's accepted point).
    accepted: Option<(Vec<f64>, Prediction, Evaluation)>,
    accepted_rms: &'a Cell<f64>,
    accepted_values: &'a RefCell<Option<super::compare::Cells>>,
    predictions: usize,
    continuations: usize,
}

impl Problem<'_> {
    fn evaluate(&mut self, p: &[f64]) -> Result<(Prediction, Evaluation), String> {
        let (system, force) = (self.build)(p)?;
        self.predictions += 1;
        let prediction = predict(&system, force, self.record).map_err(|e| e.to_string())?;
        let model = predicted_values(&system, force, self.record, &states_of(&prediction));
        let e = evaluation(self.record, &model, &prediction, &self.record_jumps);
        Ok((prediction, Evaluation { values: model, ..e }))
    }

    /// The residuals LM sees: Huber-weighted, zero for cells not compared, then the jumps'.
    fn robust(&self, e: &Evaluation) -> DVector<f64> {
        let c = self.settings.huber_db;
        let cells = e.cells.iter().zip(&e.compared).map(|(&r, &k)| if k { huber(r, c).0 } else { 0.0 });
        let all: Vec<f64> = cells.chain(e.jumps.iter().map(|&r| huber(r, c).0)).collect();
        DVector::from_vec(all)
    }
}

fn rms(r: &[f64]) -> f64 {
    (r.iter().map(|x| x * x).sum::<f64>() / r.len().max(1) as f64).sqrt()
}

impl LeastSquares for Problem<'_> {
    fn residuals(&mut self, p: &[f64]) -> Option<DVector<f64>> {
        let (prediction, e) = self.evaluate(p).ok()?;
        let r = self.robust(&e);
        self.last = Some((p.to_vec(), prediction, e));
        Some(r)
    }

    fn jacobian(&mut self, p: &[f64], _: &DVector<f64>) -> Option<DMatrix<f64>> {
        if self.last.as_ref().is_none_or(|(q, _, _)| q != p) {
            self.residuals(p)?;
        }
        self.accepted = self.last.clone();
        let (_, base, e) = self.last.as_ref().expect("evaluated");
        self.accepted_rms.set(rms(&e.cells));
        self.accepted_values.replace(Some(e.values.clone()));
        let h = self.settings.fd_step;
        let (record, free, build, jumps) = (self.record, self.free, self.build, &self.record_jumps);
        // Per parameter: the cells by continuation in the parameters, the jumps by a full
        // prediction (a fold's frequency is smooth in the parameters).
        let columns: Vec<Option<(Vec<f64>, Vec<f64>)>> = {
            use rayon::prelude::*;
            (0..free.len())
                .into_par_iter()
                .map(|i| {
                    let mut delta = DVector::zeros(free.len());
                    delta[i] = h;
                    let q = step_of(free, p, &delta);
                    let dq = (q[i] - p[i]) / free[i].scale(p[i]);
                    if dq == 0.0 {
                        return Some((vec![0.0; e.cells.len()], vec![0.0; e.jumps.len()]));
                    }
                    let (system, force) = build(&q).ok()?;
                    let states = follow_parameters(&system, force, base);
                    let model = predicted_values(&system, force, record, &states);
                    let moved = evaluation(record, &model, base, jumps).cells;
                    // A step that left its branch (or was never on one) gives no slope.
                    let cells = moved
                        .iter()
                        .zip(&e.cells)
                        .map(|(m, r)| if *m == MISSING_DB || *r == MISSING_DB { 0.0 } else { (m - r) / dq })
                        .collect();
                    let jump_slopes = if jumps.is_empty() {
                        Vec::new()
                    } else {
                        let moved = predict(&system, force, record).ok()?;
                        let moved = jump_residuals(jumps, &moved);
                        moved.iter().zip(&e.jumps).map(|(m, r)| (m - r) / dq).collect()
                    };
                    Some((cells, jump_slopes))
                })
                .collect()
        };
        self.continuations += self.free.len();
        self.predictions += if jumps.is_empty() { 0 } else { self.free.len() };
        let c = self.settings.huber_db;
        let mut j = DMatrix::zeros(e.cells.len() + e.jumps.len(), self.free.len());
        for (i, col) in columns.into_iter().enumerate() {
            let (cells, jump_slopes) = col?;
            for (row, ((d, r), k)) in cells.iter().zip(&e.cells).zip(&e.compared).enumerate() {
                j[(row, i)] = if *k { d * huber(*r, c).1 } else { 0.0 };
            }
            for (n, (d, r)) in jump_slopes.iter().zip(&e.jumps).enumerate() {
                j[(e.cells.len() + n, i)] = d * huber(*r, c).1;
            }
        }
        Some(j)
    }

    fn step(&self, p: &[f64], delta: &DVector<f64>) -> Vec<f64> {
        step_of(self.free, p, delta)
    }

    fn interrupted(&self) -> bool {
        self.settings.interrupt.is_some_and(|f| f())
    }
}

/// `p` moved by `delta` in the step coordinates, clipped to the bounds.
fn step_of(free: &[FreeParameter], p: &[f64], delta: &DVector<f64>) -> Vec<f64> {
    p.iter()
        .zip(delta.iter())
        .zip(free)
        .map(|((&x, &d), f)| {
            let moved = if f.log() { x * d.exp() } else { x + d * f.scale(x) };
            moved.clamp(f.lo, f.hi)
        })
        .collect()
}

/// Fits the free parameters of `build` to `record` from their starts. Long: the start, the LM run
/// with its observer, and the result at the best point read in one place. `observe` sees every
/// iteration (iteration 0 is the start) and may stop the run (`false`), which keeps the best
/// point.
pub fn calibrate(
    record: &RigRecord,
    free: &[FreeParameter],
    build: &Build,
    settings: &CalibrationSettings,
    observe: &mut dyn FnMut(&IterationRecord) -> bool,
) -> Result<CalibrationResult, CalibrationError> {
    let values = record.measured_values();
    if free.is_empty() || values <= free.len() {
        return Err(CalibrationError::TooFew { values, free: free.len() });
    }
    let start: Vec<f64> = free.iter().map(|f| f.start).collect();
    let accepted_rms = Cell::new(f64::NAN);
    let accepted_values = RefCell::new(None);
    let (system, _) = build(&start).map_err(CalibrationError::Start)?;
    let record_jumps = record_jumps(record, record.jump_column(&system));
    let mut problem = Problem {
        record,
        free,
        build,
        settings,
        record_jumps,
        last: None,
        accepted: None,
        accepted_rms: &accepted_rms,
        accepted_values: &accepted_values,
        predictions: 0,
        continuations: 0,
    };
    let (_, e) = problem.evaluate(&start).map_err(CalibrationError::Start)?;
    let start_rms = rms(&e.cells);
    let mut history = vec![IterationRecord {
        iteration: 0,
        residual_rms_db: start_rms,
        step: 0.0,
        values: start.clone(),
        model: Some(e.values),
    }];
    let mut go_on = observe(&history[0]);
    history[0].model = None;
    let lm = LmSettings {
        max_iterations: settings.max_iterations,
        max_step: 1.0,
        relative_decrease: 1e-9,
        step_tolerance: 1e-7,
        cost_floor: 0.0,
    };
    let mut run = if go_on {
        levenberg_marquardt(&mut problem, &start, &lm, &mut |it| {
            let rec = IterationRecord {
                iteration: it.iteration,
                residual_rms_db: accepted_rms.get(),
                step: it.step,
                values: it.p.to_vec(),
                model: accepted_values.borrow().clone(),
            };
            go_on = observe(&rec);
            // The observer has seen the model's values; the history keeps the numbers only.
            history.push(IterationRecord { model: None, ..rec });
            go_on
        })
    } else {
        let r = problem.residuals(&start);
        let j = r.as_ref().and_then(|r| problem.jacobian(&start, r));
        crate::solve::least_squares::LmRun {
            p: start.clone(),
            cost: r.as_ref().map_or(f64::NAN, |r| r.norm_squared()),
            iterations: 0,
            converged: false,
            stopped: true,
            residuals: r,
            jacobian: j,
        }
    };
    // The plain residuals at the best point (the last evaluation may be a rejected trial).
    if problem.last.as_ref().is_none_or(|(q, _, _)| *q != run.p) {
        match problem.accepted.take().filter(|(q, _, _)| *q == run.p) {
            // LM's Jacobian is the one taken at its accepted point: nothing to re-evaluate
            // (an interrupted run stops at once).
            Some(best) if run.jacobian.is_some() => problem.last = Some(best),
            _ => {
                let r = problem.residuals(&run.p);
                run.jacobian = r.as_ref().and_then(|r| problem.jacobian(&run.p, r)).or(run.jacobian);
            }
        }
    }
    let (plain, compared) = problem
        .last
        .as_ref()
        .map(|(_, _, e)| (e.cells.clone(), e.compared.iter().filter(|k| **k).count()))
        .unwrap_or_default();
    let used = compared + problem.record_jumps.len();
    let (parameters, correlation, warnings) = intervals(free, &run.p, run.jacobian.as_ref(), run.cost, used);
    Ok(CalibrationResult {
        parameters,
        correlation,
        residual_rms_db: rms(&plain),
        start_residual_rms_db: start_rms,
        points: plain.len(),
        compared_points: compared,
        jump_residuals: problem.last.as_ref().map(|(_, _, e)| e.jumps.clone()).unwrap_or_default(),
        iterations: run.iterations,
        converged: run.converged,
        stopped: run.stopped,
        predictions: problem.predictions,
        continuations: problem.continuations,
        huber_db: settings.huber_db,
        discontinuity: format!("each evaluation is the full stepped prediction (the model's rig jumps where it jumps); the Jacobian re-solves every step at its frequency from its own state for the perturbed parameters (a continuation in the parameters: the slope of the branch the step is on, no spike where a jump crosses a step); the steps between the model's jump and the record's are not compared point by point: each record jump is a residual of its own, 0 while the model's jump lies within one record step of the record's bracket, {JUMP_DB_PER_STEP} dB per step beyond (continuous in the parameters); residuals beyond huber_db weigh as in Huber's loss"),
        warnings,
        history,
        prediction: problem.last.map(|(_, p, _)| p),
    })
}

type Intervals = (Vec<ParameterResult>, Vec<Vec<f64>>, Vec<String>);

/// 95 % intervals from `s^2 (J^T J)^-1` in the parameters' own units, their correlation, and a
/// warning for each parameter (or pair) the record cannot determine.
fn intervals(free: &[FreeParameter], p: &[f64], j: Option<&DMatrix<f64>>, cost: f64, n: usize) -> Intervals {
    let np = free.len();
    let mut warnings = Vec::new();
    let nan = || vec![vec![f64::NAN; np]; np];
    let result = |sd: &[f64]| -> Vec<ParameterResult> {
        let t = t95(n.saturating_sub(np));
        free.iter()
            .zip(p)
            .zip(sd)
            .map(|((f, &v), &s)| ParameterResult {
                path: f.path.clone(),
                start: f.start,
                value: v,
                std_error: s,
                ci95: [v - t * s, v + t * s],
                bounds: [f.lo, f.hi],
            })
            .collect()
    };
    let Some(j) = j else {
        warnings.push("no Jacobian at the optimum: no intervals".into());
        return (result(&vec![f64::NAN; np]), nan(), warnings);
    };
    let mut jp = j.clone();
    for (i, f) in free.iter().enumerate() {
        let s = f.scale(p[i]);
        jp.column_mut(i).scale_mut(1.0 / s);
    }
    let a = jp.transpose() * &jp;
    let d: Vec<f64> = (0..np).map(|i| a[(i, i)].sqrt()).collect();
    let undetermined: Vec<usize> = (0..np).filter(|&i| !(d[i] > 0.0 && d[i].is_finite())).collect();
    for &i in &undetermined {
        warnings.push(format!("the record cannot determine `{}`: the residuals do not change with it", free[i].path));
    }
    let mut scaled = a.clone();
    for r in 0..np {
        for c in 0..np {
            let dd = d[r] * d[c];
            scaled[(r, c)] = if dd > 0.0 && dd.is_finite() {
                a[(r, c)] / dd
            } else if r == c {
                1.0
            } else {
                0.0
            };
        }
    }
    let svd = scaled.clone().svd(true, true);
    let smax = svd.singular_values.max();
    for (k, &s) in svd.singular_values.iter().enumerate() {
        if s < 1e-8 * smax {
            let v = svd.v_t.as_ref().expect("asked for").row(k).transpose();
            let names: Vec<String> =
                (0..np).filter(|&i| v[i].abs() > 0.3).map(|i| format!("`{}`", free[i].path)).collect();
            warnings.push(format!(
                "rank-deficient Jacobian: the record cannot tell {} apart (only a combination of them is determined)",
                names.join(", ")
            ));
        }
    }
    let inverse = svd.pseudo_inverse(1e-12 * smax).unwrap_or_else(|_| DMatrix::from_element(np, np, f64::NAN));
    let s2 = cost / (n.saturating_sub(np)).max(1) as f64;
    let cov = |r: usize, c: usize| s2 * inverse[(r, c)] / (d[r] * d[c]);
    let sd: Vec<f64> =
        (0..np).map(|i| if undetermined.contains(&i) { f64::INFINITY } else { cov(i, i).sqrt() }).collect();
    let mut correlation = nan();
    for r in 0..np {
        for c in 0..np {
            correlation[r][c] = if r == c { 1.0 } else { cov(r, c) / (cov(r, r) * cov(c, c)).sqrt() };
        }
    }
    for r in 0..np {
        for c in (r + 1)..np {
            if correlation[r][c].abs() > 0.99 {
                warnings.push(format!(
                    "`{}` and `{}` are correlated (r = {:.4}): the record barely tells them apart",
                    free[r].path, free[c].path, correlation[r][c]
                ));
            }
        }
    }
    (result(&sd), correlation, warnings)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn huber_residuals_carry_the_loss() {
        let c = 3.0;
        for r in [-10.0, -3.0, 0.5, 2.9, 7.0] {
            let (v, dv) = huber(r, c);
            let loss = if f64::abs(r) <= c { 0.5 * r * r } else { c * f64::abs(r) - 0.5 * c * c };
            assert!((0.5 * v * v - loss).abs() < 1e-12, "{r}");
            let h = 1e-6;
            let num = (huber(r + h, c).0 - huber(r - h, c).0) / (2.0 * h);
            assert!((num - dv).abs() < 1e-6, "{r}: {num} vs {dv}");
        }
    }
}
