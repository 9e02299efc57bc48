//! Backbones: traced directly from the level set (`dG/dw = 0`), and the classical Duffing and
//! asymmetric-oscillator backbones (Eqs. 34-35) fitted to points.

use crate::analysis::peaks::nearest_mode;
use crate::model::system::System;
use crate::solve::continuation::TWO_PI;
use crate::solve::linear::{level_function, linspace};
use serde::Serialize;

/// One point of a backbone.
#[derive(Clone, Debug, Serialize)]
pub struct BackbonePoint {
    pub freq_hz: f64,
    pub x_pp_mm: f64,
    pub force_n: f64,
    pub mode: Option<usize>,
}

/// The backbone of the mount amplitude traced directly: the points where `dG/dw = 0` with
/// `G` at a minimum in `w` (a peak of the response at force `G`), for amplitudes on a grid.
pub fn backbone_direct(
    system: &System,
    x_from_pp_m: f64,
    x_to_pp_m: f64,
    count: usize,
    from_hz: f64,
    to_hz: f64,
    modes_hz: &[f64],
) -> Vec<BackbonePoint> {
    let freqs = linspace(from_hz, to_hz, 800);
    let mut out = Vec::new();
    for k in 0..count {
        let x = x_from_pp_m + (x_to_pp_m - x_from_pp_m) * k as f64 / (count.max(2) - 1) as f64;
        if system.violated_constraint(x).is_some() {
            continue;
        }
        let gw = |f: f64| crate::solve::levelset::level_gradient(system, TWO_PI * f, x).0;
        let mut prev = gw(freqs[0]);
        for i in 1..freqs.len() {
            let cur = gw(freqs[i]);
            if prev < 0.0 && cur >= 0.0 {
                let f = crate::solve::levelset::bisect_root(&gw, freqs[i - 1], freqs[i]);
                out.push(BackbonePoint {
                    freq_hz: f,
                    x_pp_mm: x * 1e3,
                    force_n: level_function(system, TWO_PI * f, x),
                    mode: nearest_mode(f, modes_hz),
                });
            }
            prev = cur;
        }
    }
    out
}

/// A classical backbone fitted to points: Duffing, Eq. (34), `X^2 = 4/(3 beta) (1 - w^2/wn^2)`,
/// or the asymmetric oscillator, Eq. (35), `X = 3 pi/(8 beta) (1 - w^2/wn^2)`.
#[derive(Clone, Debug, Serialize)]
pub struct ClassicalBackbone {
    pub model: &'static str,
    pub beta: f64,
    pub wn_hz: f64,
    /// r of the linear fit in `w^2`.
    pub r: f64,
}

impl ClassicalBackbone {
    /// Amplitude (same unit as the fitted points) at `freq_hz`; `NaN` where it does not exist.
    pub fn amplitude(&self, freq_hz: f64) -> f64 {
        let q = 1.0 - (freq_hz / self.wn_hz).powi(2);
        match self.model {
            "duffing" => (4.0 / (3.0 * self.beta) * q).sqrt(),
            _ => 3.0 * std::f64::consts::PI / (8.0 * self.beta) * q,
        }
    }
}

/// Fits both classical backbones to `(freq_hz, amplitude)` points (amplitude 0-p, any unit).
pub fn fit_classical_backbones(points: &[(f64, f64)]) -> Vec<ClassicalBackbone> {
    let mut out = Vec::new();
    if points.len() < 2 {
        return out;
    }
    for (model, square) in [("duffing", true), ("asymmetric", false)] {
        let xs: Vec<f64> = points.iter().map(|p| (TWO_PI * p.0).powi(2)).collect();
        let ys: Vec<f64> = points.iter().map(|p| if square { p.1 * p.1 } else { p.1 }).collect();
        let Ok(fit) = crate::model::poly::polyfit(&xs, &ys, 1) else { continue };
        let (a, b) = (fit.poly.coeffs[0], fit.poly.coeffs.get(1).copied().unwrap_or(0.0));
        if a <= 0.0 || b >= 0.0 {
            continue; // not a softening backbone
        }
        let wn = (-a / b).sqrt();
        let beta = if square { 4.0 / (3.0 * a) } else { 3.0 * std::f64::consts::PI / (8.0 * a) };
        out.push(ClassicalBackbone { model, beta, wn_hz: wn / TWO_PI, r: fit.r });
    }
    out
}
