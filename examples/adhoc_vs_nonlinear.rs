//! The ad hoc linear shortcuts against the nonlinear response, for a parameter table of your
//! own (here the shipped `data/inertia_track.toml`, Table 1 of the paper), as Fig. 6(b) does:
//! system A (engine on a rigid base) on the inertia-track mount fitted at order 3, driven so that
//! `X_max = 2.5 mm p-p`. The nonlinear peaks of `Xe/Fe` are compared with the linear FRF peaks of
//! the spectral model `K(w)` (every mount parameter frozen at `X_max`) and of a Kelvin–Voigt
//! element `k + c s`, with `k` and `c` read off `K(i w*, X_max)` at the nonlinear global peak
//! `w*` — how far each shortcut puts the resonance, and how high.
//!
//! Run it with `cargo run --release --example adhoc_vs_nonlinear` (from any directory: the table
//! is found through the crate's manifest directory).

use anyhow::Context;
use mountfrf::analysis::force_for_x_max;
use mountfrf::model::mount::{QuasiLinearMount, Transfer};
use mountfrf::model::system::{quarter_vehicle, system_a, Bodies, ForceOn, System, SystemKind};
use mountfrf::model::table::MountTable;
use mountfrf::solve::continuation::{local_maxima, ContinuationSettings, TWO_PI};
use mountfrf::solve::hbm::HbmProblem;
use mountfrf::solve::linear::{linear_frf, linspace};
use nalgebra::Complex;

const X_MAX_PP_M: f64 = 2.5e-3;
/// Frequencies of the linear FRFs: fine enough to place their peaks to about 0.01 Hz.
const FRF_POINTS: usize = 5000;

fn main() -> anyhow::Result<()> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/data/inertia_track.toml");
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {path}"))?;
    let table = MountTable::from_toml_str(&text, path)?;
    let mount = QuasiLinearMount::from_table(&table, 3, "data/inertia_track.toml")?;
    let bodies = Bodies::default();
    let system = quarter_vehicle(SystemKind::A, &mount, &bodies, ForceOn::Engine);
    let response = system.response("xe").context("system A has the response xe")?;
    let selector = response.selector.clone();
    println!("{} ({})", system.name, table.source.as_deref().unwrap_or(path));

    // Nonlinear: the force for X_max, then the refined maxima of Xe along the sweep.
    let settings = ContinuationSettings::default();
    let solved = force_for_x_max(&system, X_MAX_PP_M, &settings)?;
    let problem = HbmProblem::new(&system, solved.force);
    // Normalized response: amplitude (0-p) over force, m/N.
    let nonlinear: Vec<(f64, f64)> = local_maxima(&problem, &solved.sweep, &selector, &settings)
        .iter()
        .map(|m| (m.freq_hz, 0.5 * m.amplitude_pp_m / solved.force))
        .collect();
    let (f_star, _) = *nonlinear
        .iter()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .context("the nonlinear response has no peak in the band")?;
    println!("X_max = {} mm p-p: F = {:.3} N (0-p)", X_MAX_PP_M * 1e3, solved.force);

    // Spectral K(w): every mount parameter frozen at X_max.
    let freqs = linspace(settings.freq_from_hz, settings.freq_to_hz, FRF_POINTS);
    let k_omega = sampled_peaks(&system, &selector, &freqs);

    // Kelvin–Voigt: k + c s matching K(i w*, X_max) at the nonlinear global peak.
    let k_star = mount.transfer().eval(Complex::new(0.0, TWO_PI * f_star), X_MAX_PP_M);
    let (k, c) = (k_star.re, k_star.im / (TWO_PI * f_star));
    println!("Kelvin–Voigt from K(w*, X_max) at w* = {f_star:.3} Hz: k = {:.1} N/mm, c = {c:.1} N s/m", k * 1e-3);
    let kv_system = system_a(&Transfer::kelvin_voigt(k, c), Vec::new(), bodies.m_e_kg);
    let kelvin_voigt = sampled_peaks(&kv_system, &selector, &freqs);

    println!();
    println!("| model         | peak (Hz) | Xe/Fe (m/N)   | df vs nonlinear (Hz) | df (%) | d magnitude (%) |");
    println!("|---------------|-----------|---------------|----------------------|--------|-----------------|");
    for (i, &(f, mag)) in nonlinear.iter().enumerate() {
        println!("| K(w, X) #{:<4} | {f:9.3} | {mag:13.4e} | {:>20} | {:>6} | {:>15} |", i + 1, "", "", "");
    }
    for (name, peaks) in [("K(w)", &k_omega), ("Kelvin–Voigt", &kelvin_voigt)] {
        if peaks.is_empty() {
            println!("| {name:<13} | no peak in the band | | | | |");
        }
        for &(f, mag) in peaks {
            let nearest = nonlinear.iter().min_by(|a, b| (a.0 - f).abs().total_cmp(&(b.0 - f).abs()));
            let Some(&(f_nl, mag_nl)) = nearest else { continue };
            let df = f - f_nl;
            println!(
                "| {name:<13} | {f:9.3} | {mag:13.4e} | {df:+20.3} | {:+6.2} | {:+15.2} |",
                100.0 * df / f_nl,
                100.0 * (mag / mag_nl - 1.0)
            );
        }
    }
    Ok(())
}

/// Local maxima `(freq_hz, magnitude_m_per_n)` of the linear FRF of `selector . q` at the
/// amplitude X_max (for an amplitude-dependent mount: its parameters frozen there).
fn sampled_peaks(system: &System, selector: &[f64], freqs_hz: &[f64]) -> Vec<(f64, f64)> {
    let frf = linear_frf(system, selector, freqs_hz, X_MAX_PP_M);
    frf.windows(3)
        .filter(|w| w[1].magnitude_m_per_n > w[0].magnitude_m_per_n && w[1].magnitude_m_per_n >= w[2].magnitude_m_per_n)
        .map(|w| (w[1].freq_hz, w[1].magnitude_m_per_n))
        .collect()
}
