//! Maxima of the responses and the modes they belong to: the peaks of a sweep, the linear
//! modes of the system frozen at an amplitude, and the resonances a response shows.

use crate::analysis::mode_labels::ModeLabeller;
use crate::model::system::System;
use crate::solve::continuation::{local_maxima, ContinuationSettings, Maximum, Sweep};
use crate::solve::hbm::HbmProblem;
use crate::solve::linear::linspace;
use serde::Serialize;

/// A local maximum of a response, for reports.
#[derive(Clone, Debug, Serialize)]
pub struct Peak {
    pub response: String,
    pub freq_hz: f64,
    /// Response amplitude, mm p-p; a rotation's in mrad p-p under this name (deprecated there:
    /// read `x_pp_mrad`).
    pub x_pp_mm: f64,
    /// Rotations only: the response amplitude, mrad p-p.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub x_pp_mrad: Option<f64>,
    /// Mount amplitude there, mm p-p.
    pub mount_x_pp_mm: f64,
    /// Mode number (1, 2, 3 ...) it grows from ([`crate::analysis::mode_labels`]), where known.
    pub mode: Option<usize>,
}

/// Maxima of every response of a sweep, each with the mode it grows from
/// ([`mode_labels`](crate::analysis::mode_labels)), every peak's modes worked out once.
pub fn peaks_of(problem: &HbmProblem, s: &Sweep, settings: &ContinuationSettings) -> Vec<Peak> {
    peaks_labelled(problem, s, settings, &ModeLabeller::new(problem.system))
}

/// [`peaks_of`] with the modes from `labeller` (a labeller of `problem`'s system, which keeps
/// the peaks it has seen for other responses' maxima).
pub fn peaks_labelled(
    problem: &HbmProblem,
    s: &Sweep,
    settings: &ContinuationSettings,
    labeller: &ModeLabeller,
) -> Vec<Peak> {
    use rayon::prelude::*;
    // Every response's maxima located at once on the cores (each independent of the labels),
    // then labelled in order: the labels follow roots one peak after another, and the maxima of
    // a chain's 2N responses take a third as long again. A labeller told to stop: the responses
    // left are neither located nor labelled.
    let cancelled = labeller.cancelled();
    let located: Vec<Option<Vec<Maximum>>> = problem
        .system
        .responses
        .par_iter()
        .map(|r| (!cancelled()).then(|| local_maxima(problem, s, &r.selector, settings)))
        .collect();
    let mut out = Vec::new();
    for (r, maxima) in problem.system.responses.iter().zip(located) {
        let Some(maxima) = maxima.filter(|_| !labeller.stopped()) else { break };
        let modes = labeller.labels(&maxima, &r.selector);
        let rotation = problem.system.picks_rotations_only(&r.selector);
        for (m, mode) in maxima.iter().zip(modes) {
            let mut peak = peak_from(&r.name, m, mode);
            peak.x_pp_mrad = rotation.then_some(peak.x_pp_mm);
            out.push(peak);
        }
    }
    out
}

fn peak_from(response: &str, m: &Maximum, mode: Option<usize>) -> Peak {
    Peak {
        response: response.to_string(),
        freq_hz: m.freq_hz,
        x_pp_mm: m.amplitude_pp_m * 1e3,
        mount_x_pp_mm: m.x_pp_m * 1e3,
        mode,
        x_pp_mrad: None,
    }
}

/// The linear mode nearest in frequency (log scale): for points that have no state of their own
/// (a backbone's), not for maxima of a sweep, which [`crate::analysis::mode_labels`] follows
/// to their mode.

pub fn nearest_mode(freq_hz: f64, modes_hz: &[f64]) -> Option<usize> {
    modes_hz
        .iter()
        .enumerate()
        .min_by(|a, b| (a.1.ln() - freq_hz.ln()).abs().total_cmp(&(b.1.ln() - freq_hz.ln()).abs()))
        .map(|(i, _)| i + 1)
}

/// Damped natural frequencies of the system frozen at `x_pp_m`, for labelling modes.
pub fn linear_modes_hz(system: &System, x_pp_m: f64) -> Vec<f64> {
    crate::solve::linear::modes(system, x_pp_m).iter().map(|m| m.freq_hz).collect()
}

/// The resonances a response shows: the peaks of its linear FRF over `[from_hz, to_hz]`
/// (`points` frequencies) with every mount frozen at `x_pp_m`. Unlike [`linear_modes_hz`] it
/// leaves out modes the force does not excite or the response does not see (two identical
/// mounts in parallel: their fluid columns swinging against each other), so that "mode 2" of
/// a response means its second peak.
pub fn response_modes_hz(
    system: &System,
    selector: &[f64],
    x_pp_m: f64,
    band_hz: (f64, f64),
    points: usize,
) -> Vec<f64> {
    let freqs = linspace(band_hz.0, band_hz.1, points.max(3));
    let frf = crate::solve::linear::linear_frf(system, selector, &freqs, x_pp_m);
    frf.windows(3)
        .filter(|w| w[1].magnitude_m_per_n > w[0].magnitude_m_per_n && w[1].magnitude_m_per_n >= w[2].magnitude_m_per_n)
        .map(|w| w[1].freq_hz)
        .collect()
}
