//! A record against the model's stepped prediction, in dB (`20 log10(model / measured)`): per
//! measured column and sweep the RMS, median and largest residual, both peaks, the steps between
//! the model's jump and the record's; the record's own jumps beside the model's.
//!
//! A record's jump is a step whose change `20 log10(x_{i+1} / x_i)` on the jump column (the
//! target mount's X where measured, else the first column) is at least [`JUMP_MIN_DB`] and at
//! least [`JUMP_RATIO`] times every change of the two steps on each side: a fold's vertical
//! tangent shows as one step far larger than its neighbours, a steep resonance as several
//! large steps in a row.

use super::predict::{predicted_values, states_of, Prediction, RigJump};
use super::{Direction, RigRecord};
use crate::model::system::System;
use serde::Serialize;

pub const JUMP_MIN_DB: f64 = 3.0;
pub const JUMP_RATIO: f64 = 5.0;
/// Steps whose residual is at least this large, between the model's jump and the record's, are
/// named.
pub const MISMATCH_DB: f64 = 10.0;

/// How a record's jumps are read, for the JSON.
pub fn jump_rule() -> String {
    format!("a step whose change on the jump column is at least {JUMP_MIN_DB} dB and at least {JUMP_RATIO} times every change of the two steps on each side")
}

/// `values[sweep][row][column]`.
pub type Cells = Vec<Vec<Vec<Option<f64>>>>;

/// `20 log10(model / measured)` of every cell both have.
pub fn residuals_db(record: &RigRecord, model: &Cells) -> Cells {
    record
        .sweeps
        .iter()
        .zip(model)
        .map(|(s, m)| {
            s.values
                .iter()
                .zip(m)
                .map(|(row, mrow)| {
                    row.iter().zip(mrow).map(|(v, mv)| Some(20.0 * (mv.as_ref()? / v.as_ref()?).log10())).collect()
                })
                .collect()
        })
        .collect()
}

/// The jumps of a record's sweeps (see the module's notes), each with the row it lands on.
pub fn record_jumps(record: &RigRecord, column: usize) -> Vec<(usize, usize, RigJump)> {
    let mut out = Vec::new();
    for (si, s) in record.sweeps.iter().enumerate() {
        let x: Vec<Option<f64>> = s.values.iter().map(|r| r[column]).collect();
        let change: Vec<Option<f64>> = (1..x.len()).map(|i| Some(20.0 * (x[i]? / x[i - 1]?).log10())).collect();
        for (i, d) in change.iter().enumerate() {
            let Some(d) = *d else { continue };
            let neighbours = (i.saturating_sub(2)..(i + 3).min(change.len())).filter(|&n| n != i);
            let largest = neighbours.filter_map(|n| change[n]).map(f64::abs).fold(0.0, f64::max);
            if d.abs() >= JUMP_MIN_DB && d.abs() >= JUMP_RATIO * largest {
                let (a, b) = (s.freq_hz[i], s.freq_hz[i + 1]);
                out.push((
                    si,
                    i + 1,
                    RigJump {
                        sweep: s.direction,
                        freq_hz: 0.5 * (a + b),
                        from_x_pp_mm: x[i].unwrap_or(f64::NAN),
                        to_x_pp_mm: x[i + 1].unwrap_or(f64::NAN),
                        between_hz: Some([a, b]),
                    },
                ));
            }
        }
    }
    out
}

#[derive(Clone, Debug, Serialize)]
pub struct Peak {
    pub freq_hz: f64,
    pub amplitude: f64,
}

/// A step where the model and the rig are on different sides of a jump.
#[derive(Clone, Debug, Serialize)]
pub struct MismatchedStep {
    pub freq_hz: f64,
    pub measured: f64,
    pub model: f64,
    pub residual_db: f64,
}

/// One measured column in one sweep.
#[derive(Clone, Debug, Serialize)]
pub struct ResponseComparison {
    pub name: String,
    pub unit: &'static str,
    pub direction: Direction,
    pub points: usize,
    pub rms_db: f64,
    pub median_abs_db: f64,
    /// The residual of largest magnitude, with its sign, and where.
    pub max_db: f64,
    pub max_db_freq_hz: f64,
    pub measured_peak: Option<Peak>,
    pub model_peak: Option<Peak>,
    /// Steps between the model's jump and the record's that differ by [`MISMATCH_DB`] or more.
    pub between_jumps: Vec<MismatchedStep>,
}

/// One sweep's steps: the measured and predicted values and the residual of every column.
#[derive(Clone, Debug, Serialize)]
pub struct SweepSteps {
    pub direction: Direction,
    pub freq_hz: Vec<f64>,
    /// `[column][row]`
    pub measured: Vec<Vec<Option<f64>>>,
    pub model: Vec<Vec<Option<f64>>>,
    pub residual_db: Vec<Vec<Option<f64>>>,
}

/// A record against the model.
#[derive(Clone, Debug, Serialize)]
pub struct Comparison {
    pub force_n: f64,
    /// Over every cell.
    pub rms_db: f64,
    pub responses: Vec<ResponseComparison>,
    pub measured_jumps: Vec<RigJump>,
    pub model_jumps: Vec<RigJump>,
    pub jump_column: String,
    pub jump_rule: String,
    pub notes: Vec<String>,
    pub steps: Vec<SweepSteps>,
    /// Where the model has several steady responses at the steps' frequencies, which one its
    /// prediction is on (also a note each).
    pub multivalued: Vec<super::multivalued::MultivaluedStretch>,
}

fn transpose(rows: &[Vec<Option<f64>>], columns: usize) -> Vec<Vec<Option<f64>>> {
    (0..columns).map(|c| rows.iter().map(|r| r[c]).collect()).collect()
}

fn peak(freq: &[f64], v: &[Option<f64>]) -> Option<Peak> {
    freq.iter()
        .zip(v)
        .filter_map(|(f, v)| v.map(|v| (*f, v)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(freq_hz, amplitude)| Peak { freq_hz, amplitude })
}

/// The record against `prediction` of `system` (at the prediction's force).
pub fn compare(system: &System, record: &RigRecord, prediction: &Prediction) -> Comparison {
    let model = predicted_values(system, prediction.force_n, record, &states_of(prediction));
    let res = residuals_db(record, &model);
    let column = record.jump_column(system);
    let jumps = record_jumps(record, column);
    let mut responses = Vec::new();
    let mut steps = Vec::new();
    for (si, s) in record.sweeps.iter().enumerate() {
        let nc = record.columns.len();
        let (measured, modelled, resid) =
            (transpose(&s.values, nc), transpose(&model[si], nc), transpose(&res[si], nc));
        let record_before = |row: usize| jumps.iter().filter(|(js, jr, _)| *js == si && *jr <= row).count();
        let states = &prediction.sweeps[si].states;
        for (c, col) in record.columns.iter().enumerate() {
            let r: Vec<(usize, f64)> = resid[c].iter().enumerate().filter_map(|(i, r)| r.map(|r| (i, r))).collect();
            let n = r.len().max(1) as f64;
            let mut abs: Vec<f64> = r.iter().map(|(_, r)| r.abs()).collect();
            abs.sort_by(f64::total_cmp);
            let median = if abs.is_empty() { f64::NAN } else { 0.5 * (abs[(abs.len() - 1) / 2] + abs[abs.len() / 2]) };
            let worst = r.iter().max_by(|a, b| a.1.abs().total_cmp(&b.1.abs())).copied();
            let between_jumps = r
                .iter()
                .filter(|(i, d)| {
                    let model_before = states[*i].as_ref().map_or(usize::MAX, |st| st.jumps_before);
                    d.abs() >= MISMATCH_DB && model_before != record_before(*i)
                })
                .map(|&(i, d)| MismatchedStep {
                    freq_hz: s.freq_hz[i],
                    measured: measured[c][i].unwrap_or(f64::NAN),
                    model: modelled[c][i].unwrap_or(f64::NAN),
                    residual_db: d,
                })
                .collect();
            responses.push(ResponseComparison {
                name: col.name.clone(),
                unit: col.unit,
                direction: s.direction,
                points: r.len(),
                rms_db: (r.iter().map(|(_, d)| d * d).sum::<f64>() / n).sqrt(),
                median_abs_db: median,
                max_db: worst.map_or(f64::NAN, |w| w.1),
                max_db_freq_hz: worst.map_or(f64::NAN, |w| s.freq_hz[w.0]),
                measured_peak: peak(&s.freq_hz, &measured[c]),
                model_peak: peak(&s.freq_hz, &modelled[c]),
                between_jumps,
            });
        }
        steps.push(SweepSteps {
            direction: s.direction,
            freq_hz: s.freq_hz.clone(),
            measured,
            model: modelled,
            residual_db: resid,
        });
    }
    let all: Vec<f64> = res.iter().flatten().flatten().flatten().copied().collect();
    let rms_db = (all.iter().map(|d| d * d).sum::<f64>() / all.len().max(1) as f64).sqrt();
    let multivalued = super::multivalued::multivalued_stretches(system, prediction);
    let mut notes = prediction.notes();
    notes.extend(multivalued.iter().map(|m| m.describe()));
    let unrefined = prediction.sweeps.iter().flat_map(|s| &s.states).flatten().filter(|s| !s.refined).count();
    if unrefined > 0 {
        notes.push(format!("{unrefined} steps could not be solved at their frequency on the rig's segment of the branch: the branch's interpolated state stands in"));
    }
    Comparison {
        force_n: prediction.force_n,
        rms_db,
        responses,
        measured_jumps: jumps.into_iter().map(|(_, _, j)| j).collect(),
        model_jumps: prediction.jumps(),
        jump_column: record.columns[column].name.clone(),
        jump_rule: jump_rule(),
        notes,
        steps,
        multivalued,
    }
}
