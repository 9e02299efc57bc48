//! Uncertainty from the supplier's data: a parametric bootstrap of the per-amplitude mount
//! parameters. Each sample draws every column's parameters from the estimate's covariance (in
//! `ln p`, so that they stay positive), refits the polynomials in `X`, and sweeps the system at
//! the nominal force; the report gives percentiles of each mode's peak and a band of the mount
//! amplitude on a common frequency grid. Samples whose refitted polynomials are non-physical in
//! the band, or whose sweep fails, are counted and reported, never dropped silently. Samples run
//! in parallel, each from its own seed, and are collected in order: the same `seed` gives the
//! same report on one thread or many.

use super::{linear_modes_hz, mode_labels, AnalysisError};
use crate::model::random::SplitMix64;
use crate::model::system::System;
use crate::model::table::MountTable;
use crate::solve::continuation::{local_maxima, sweep, ContinuationSettings, NoObserver, Sweep};
use crate::solve::hbm::HbmProblem;
use crate::solve::linear::linspace;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// The 5th, 50th and 95th percentiles of a quantity over the samples.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Percentiles {
    pub p05: f64,
    pub p50: f64,
    pub p95: f64,
}

/// How a mode's peak (largest mount amplitude near that mode) spreads over the samples.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct PeakSpread {
    pub mode: usize,
    pub freq_hz: Percentiles,
    pub x_pp_mm: Percentiles,
    /// Samples that have a peak at this mode.
    pub samples: usize,
}

/// Percentiles of the mount amplitude (mm p-p) on a common grid (the envelope of each sample's
/// branch: where it folds, its largest response at that frequency).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Band {
    pub freq_hz: Vec<f64>,
    pub p05: Vec<f64>,
    pub p50: Vec<f64>,
    pub p95: Vec<f64>,
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct UncertaintyReport {
    /// Samples asked for, and how many gave a complete sweep.
    pub samples: usize,
    pub completed: usize,
    pub seed: u64,
    pub force_n: f64,
    /// Samples whose refitted parameters are not positive over the band's amplitudes.
    pub non_physical: usize,
    /// Samples whose sweep did not complete the band (or had no start).
    pub failed: usize,
    pub peaks: Vec<PeakSpread>,
    pub band: Band,
    pub notes: Vec<String>,
}

/// Bootstrap settings: how many samples, the seed, and the band grid's size.
#[derive(Clone, Copy, Debug)]
pub struct Bootstrap {
    pub samples: usize,
    pub seed: u64,
    pub grid_points: usize,
}

/// One sample of the table: each column's parameters drawn from `N(ln p, Sigma)`.
pub fn sample_table(table: &MountTable, rng: &mut SplitMix64) -> Result<MountTable, AnalysisError> {
    let cov = table.ln_covariance.as_ref().ok_or_else(|| {
        AnalysisError::Invalid("the table has no `ln_covariance`: write it with `mountfrf estimate`".into())
    })?;
    let np = table.parameter_count();
    let mut out = table.clone();
    for (column, sigma) in cov.iter().enumerate() {
        let l = cholesky_lower(sigma, np);
        let z = DVector::from_fn(np, |_, _| normal(rng));
        let dz = l * z;
        let scale = |k: usize| dz[k].exp();
        out.k_r_n_per_mm[column] *= scale(0);
        out.c_r_n_s_per_m[column] *= scale(1);
        out.k_u_n_per_mm[column] *= scale(2);
        out.m_ie_kg[column] *= scale(3);
        out.c_ie_n_s_per_m[column] *= scale(4);
        if let Some(c_de) = out.c_de_n_s_per_m.as_mut() {
            c_de[column] *= scale(5);
        }
    }
    Ok(out)
}

fn normal(rng: &mut SplitMix64) -> f64 {
    rng.normal_pair().0
}

/// `L` with `L L^T = Sigma`; a matrix that is only semi-definite (a parameter the data fix
/// exactly) gets a tiny diagonal so that the factor exists.
fn cholesky_lower(sigma: &[Vec<f64>], np: usize) -> DMatrix<f64> {
    let m = DMatrix::from_fn(np, np, |i, j| sigma[i][j]);
    let trace = (0..np).map(|i| m[(i, i)]).sum::<f64>().max(1e-300);
    for jitter in [0.0, 1e-12, 1e-9, 1e-6] {
        if let Some(c) = (&m + DMatrix::identity(np, np) * (jitter * trace)).cholesky() {
            return c.l();
        }
    }
    DMatrix::from_fn(np, np, |i, j| if i == j { m[(i, i)].max(0.0).sqrt() } else { 0.0 })
}

/// The percentiles of `v` (linear interpolation between order statistics).
pub fn percentiles(v: &mut [f64]) -> Percentiles {
    v.sort_by(f64::total_cmp);
    let at = |q: f64| {
        if v.is_empty() {
            return f64::NAN;
        }
        let x = q * (v.len() - 1) as f64;
        let (i, t) = (x.floor() as usize, x - x.floor());
        if i + 1 < v.len() {
            v[i] * (1.0 - t) + v[i + 1] * t
        } else {
            v[i]
        }
    };
    Percentiles { p05: at(0.05), p50: at(0.5), p95: at(0.95) }
}

/// The mount amplitude (mm p-p) of a branch at `f`: the largest over its segments spanning `f`.
fn envelope_at(s: &Sweep, f: f64) -> Option<f64> {
    s.points
        .windows(2)
        .filter_map(|w| {
            let (fa, fb) = (w[0].freq_hz(), w[1].freq_hz());
            if (f - fa) * (f - fb) > 0.0 || fa == fb {
                return None;
            }
            let t = (f - fa) / (fb - fa);
            Some((w[0].x_pp_m + t * (w[1].x_pp_m - w[0].x_pp_m)) * 1e3)
        })
        .reduce(f64::max)
}

/// What one sample gave: its peaks `(mode, freq_hz, x_pp_mm)` and its envelope on the grid.
type SampleResult = Result<(Vec<(usize, f64, f64)>, Vec<Option<f64>>), SampleFailure>;

#[derive(Clone, Debug)]
enum SampleFailure {
    NonPhysical(String),
    Failed(String),
}

/// Runs the bootstrap of one table: `build` turns a sampled table into the system (refitting
/// its polynomials) or says why it is non-physical.
pub fn bootstrap(
    table: &MountTable,
    build: &(dyn Fn(&MountTable) -> Result<System, String> + Sync),
    force: f64,
    settings: &ContinuationSettings,
    b: &Bootstrap,
) -> Result<UncertaintyReport, AnalysisError> {
    bootstrap_tables(std::slice::from_ref(table), &|t: &[MountTable]| build(&t[0]), force, settings, b)
}

/// The bootstrap of several mounts' tables at once (a model with several table mounts): each
/// sample draws every table, independently and in the order given, and `build` turns the
/// sampled tables into the system. With one table it is [`bootstrap`], sample for sample.
pub fn bootstrap_tables(
    tables: &[MountTable],
    build: &(dyn Fn(&[MountTable]) -> Result<System, String> + Sync),
    force: f64,
    settings: &ContinuationSettings,
    b: &Bootstrap,
) -> Result<UncertaintyReport, AnalysisError> {
    use rayon::prelude::*;
    if b.samples == 0 {
        return Err(AnalysisError::Invalid("--uncertainty needs at least one sample".into()));
    }
    if tables.is_empty() || tables.iter().any(|t| t.ln_covariance.is_none()) {
        return Err(AnalysisError::Invalid(
            "the table has no `ln_covariance` (the estimate's covariance per amplitude): write it with `mountfrf estimate`".into(),
        ));
    }
    let nominal = build(tables).map_err(AnalysisError::Invalid)?;
    let modes = linear_modes_hz(&nominal, nominal.data_range_pp_m.map_or(1e-3, |r| r.0));
    let grid = linspace(
        settings.freq_from_hz.min(settings.freq_to_hz),
        settings.freq_from_hz.max(settings.freq_to_hz),
        b.grid_points.max(2),
    );
    let results: Vec<SampleResult> = (0..b.samples)
        .into_par_iter()
        .map(|i| {
            let mut rng = SplitMix64::new(b.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (i as u64 + 1));
            let sampled = tables
                .iter()
                .map(|t| sample_table(t, &mut rng))
                .collect::<Result<Vec<_>, _>>()
                .map_err(|e| SampleFailure::Failed(e.to_string()))?;
            let system = build(&sampled).map_err(SampleFailure::NonPhysical)?;
            let problem = HbmProblem::new(&system, force);
            let s = sweep(&problem, settings, &mut NoObserver).map_err(|e| SampleFailure::Failed(e.to_string()))?;
            if !s.stop.is_completed() {
                return Err(SampleFailure::Failed(s.stop.describe()));
            }
            let maxima = local_maxima(&problem, &s, &system.amplitude, settings);
            let peaks = maxima
                .iter()
                .zip(mode_labels(&system, &maxima, &system.amplitude))
                .filter_map(|(m, mode)| mode.map(|mode| (mode, m.freq_hz, m.x_pp_m * 1e3)))
                .collect();
            Ok((peaks, grid.iter().map(|&f| envelope_at(&s, f)).collect()))
        })
        .collect();
    Ok(summarise(results, &grid, &modes, force, b))
}

fn summarise(results: Vec<SampleResult>, grid: &[f64], modes: &[f64], force: f64, b: &Bootstrap) -> UncertaintyReport {
    let (mut non_physical, mut failed, mut notes) = (0, 0, Vec::new());
    let mut ok = Vec::new();
    for (i, r) in results.into_iter().enumerate() {
        match r {
            Ok(v) => ok.push(v),
            Err(SampleFailure::NonPhysical(why)) => {
                non_physical += 1;
                if notes.len() < 10 {
                    notes.push(format!("sample {i}: non-physical refit: {why}"));
                }
            }
            Err(SampleFailure::Failed(why)) => {
                failed += 1;
                if notes.len() < 10 {
                    notes.push(format!("sample {i}: the sweep did not complete: {why}"));
                }
            }
        }
    }
    let peaks = (1..=modes.len())
        .filter_map(|mode| {
            // The largest peak of each sample at this mode.
            let mut f = Vec::new();
            let mut x = Vec::new();
            for (p, _) in &ok {
                if let Some(&(_, fh, xm)) = p.iter().filter(|q| q.0 == mode).max_by(|a, c| a.2.total_cmp(&c.2)) {
                    f.push(fh);
                    x.push(xm);
                }
            }
            (!f.is_empty()).then(|| PeakSpread {
                mode,
                samples: f.len(),
                freq_hz: percentiles(&mut f),
                x_pp_mm: percentiles(&mut x),
            })
        })
        .collect();
    let mut band = Band { freq_hz: grid.to_vec(), p05: Vec::new(), p50: Vec::new(), p95: Vec::new() };
    for k in 0..grid.len() {
        let mut v: Vec<f64> = ok.iter().filter_map(|(_, e)| e[k]).collect();
        let p = percentiles(&mut v);
        band.p05.push(p.p05);
        band.p50.push(p.p50);
        band.p95.push(p.p95);
    }
    UncertaintyReport {
        samples: b.samples,
        completed: ok.len(),
        seed: b.seed,
        force_n: force,
        non_physical,
        failed,
        peaks,
        band,
        notes,
    }
}
