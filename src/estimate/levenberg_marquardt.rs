//! The per-amplitude fit: Levenberg-Marquardt in log-parameters on relative residuals, with
//! start values read off the data and a few multi-starts.

use super::*;
pub(super) use crate::solve::least_squares::t95;
use crate::solve::least_squares::{LeastSquares, LmSettings};

pub(super) struct Measured {
    pub(super) s: Complex<f64>,
    /// SI (N/m).
    pub(super) k: Complex<f64>,
    pub(super) weight: f64,
}

/// Relative residuals (real and imaginary parts interleaved) and, if asked, their Jacobian in
/// `theta = ln p`.
pub(super) fn residuals(data: &[Measured], p: &[f64], jacobian: bool) -> (DVector<f64>, Option<DMatrix<f64>>) {
    let n = data.len();
    let mut r = DVector::zeros(2 * n);
    let mut j = jacobian.then(|| DMatrix::zeros(2 * n, p.len()));
    for (row, m) in data.iter().enumerate() {
        let (k, g) = model_stiffness(p, m.s);
        let e = (k - m.k) * m.weight;
        r[2 * row] = e.re;
        r[2 * row + 1] = e.im;
        if let Some(j) = j.as_mut() {
            for (i, gi) in g.iter().enumerate() {
                let d = gi * (m.weight * p[i]);
                j[(2 * row, i)] = d.re;
                j[(2 * row + 1, i)] = d.im;
            }
        }
    }
    (r, j)
}

pub(super) struct LmRun {
    pub(super) p: Vec<f64>,
    /// Sum of squared relative residuals.
    pub(super) cost: f64,
    pub(super) iterations: usize,
    pub(super) converged: bool,
}

pub(super) const LM_MAX_ITERATIONS: usize = 400;

/// The per-amplitude fit as a least-squares problem in `theta = ln p`: a step multiplies each
/// parameter by `e^delta`.
struct LogParameterFit<'a>(&'a [Measured]);

impl LeastSquares for LogParameterFit<'_> {
    fn residuals(&mut self, p: &[f64]) -> Option<DVector<f64>> {
        Some(residuals(self.0, p, false).0)
    }
    fn jacobian(&mut self, p: &[f64], _: &DVector<f64>) -> Option<DMatrix<f64>> {
        residuals(self.0, p, true).1
    }
    fn step(&self, p: &[f64], delta: &DVector<f64>) -> Vec<f64> {
        p.iter().zip(delta.iter()).map(|(pi, di)| pi * di.exp()).collect()
    }
}

pub(super) fn levenberg_marquardt(data: &[Measured], start: &[f64]) -> LmRun {
    let settings = LmSettings { max_iterations: LM_MAX_ITERATIONS, ..LmSettings::default() };
    let run =
        crate::solve::least_squares::levenberg_marquardt(&mut LogParameterFit(data), start, &settings, &mut |_| true);
    LmRun { p: run.p, cost: run.cost, iterations: run.iterations, converged: run.converged }
}

/// Start values read off the data (SI): `k_r` from the lowest frequency (`K(0) = k_r`), `k_u`
/// from the rise to the highest (`K(inf) = k_r + k_u + c_r s`), `c_r` from `Im K / w` at the
/// highest, `m_ie` from the frequency of the largest fluid loss (`w_n^2 = k_u / m_ie`) and `c_ie`
/// from its height (`k_u^2 / (c_ie w_n)`).
pub(super) fn data_start(data: &[Measured]) -> [f64; 5] {
    let lo = &data[0];
    let hi = &data[data.len() - 1];
    let k_r = if lo.k.re > 0.0 { lo.k.re } else { lo.k.norm() };
    let k_u = if hi.k.re - k_r > 0.05 * k_r { hi.k.re - k_r } else { k_r };
    let w_hi = hi.s.im;
    let c_r = if hi.k.im > 0.0 { (0.3 * hi.k.im / w_hi).max(1e-4 * k_r / w_hi) } else { 1e-3 * k_r / w_hi };
    let fluid_loss = |m: &Measured| m.k.im - c_r * m.s.im;
    let peak = data.iter().max_by(|a, b| fluid_loss(a).total_cmp(&fluid_loss(b))).unwrap();
    let w_n = peak.s.im;
    let m_ie = k_u / (w_n * w_n);
    let height = fluid_loss(peak);
    let c_ie = if height > 0.0 { k_u * k_u / (w_n * height) } else { k_u / w_n };
    [k_r, c_r, k_u, m_ie, c_ie]
}

pub(super) struct AmplitudeFit {
    pub(super) p: Vec<f64>,
    pub(super) cost: f64,
    pub(super) iterations: usize,
    pub(super) converged: bool,
    pub(super) starts: usize,
}

pub(super) fn best_of(data: &[Measured], starts: &[Vec<f64>]) -> AmplitudeFit {
    let mut best: Option<LmRun> = None;
    let mut iterations = 0;
    for start in starts {
        let run = levenberg_marquardt(data, start);
        iterations += run.iterations;
        if best.as_ref().is_none_or(|b| run.cost < b.cost) {
            best = Some(run);
        }
    }
    let best = best.expect("at least one start");
    AmplitudeFit { p: best.p, cost: best.cost, iterations, converged: best.converged, starts: starts.len() }
}

pub(super) fn fit_one_amplitude(kind: MountKind, data: &[Measured]) -> AmplitudeFit {
    let base = data_start(data);
    let mut starts = Vec::new();
    for fk in [0.6, 1.0, 1.6] {
        for fm in [0.4, 1.0, 2.5] {
            for fc in [0.3, 1.0, 3.0] {
                starts.push(vec![base[0], base[1], base[2] * fk, base[3] * fm * fk, base[4] * fc]);
            }
        }
    }
    let it = best_of(data, &starts);
    match kind {
        MountKind::InertiaTrack => it,
        MountKind::FreeDecoupler => {
            // Eq. (27) tends to Eq. (9) as c_de -> infinity: start from the Eq. (9) fit with a
            // range of decoupler dampings, and from the data's own start values.
            let mut fd_starts = Vec::new();
            for f_de in [1.0, 3.0, 10.0, 30.0, 100.0] {
                let mut s = it.p.clone();
                s.push(it.p[4] * f_de);
                fd_starts.push(s);
                let mut s = base.to_vec();
                s.push(base[4] * f_de);
                fd_starts.push(s);
                for fm in [0.4, 2.5] {
                    let mut s = base.to_vec();
                    s[3] *= fm;
                    s.push(base[4] * f_de);
                    fd_starts.push(s);
                }
            }
            let mut fd = best_of(data, &fd_starts);
            fd.iterations += it.iterations;
            fd.starts += it.starts;
            fd
        }
    }
}
