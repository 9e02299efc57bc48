//! A nonlinear frequency response of system B (engine, inertia-track mount of order 3, chassis;
//! force on the engine), the way `mountfrf sweep --system b --x-max 1.5` computes it, through
//! the library: the force `F` whose sweep reaches `X_max = 1.5 mm p-p` across the mount (the
//! inverse problem), the local maxima of every response with the mode each belongs to, and the
//! turning points where the branch folds back.
//!
//! Run it with `cargo run --release --example sweep_system_b`.

use mountfrf::analysis::{force_for_x_max, linear_modes_hz, peaks_of};
use mountfrf::model::reference::system_b;
use mountfrf::model::system::ForceOn;
use mountfrf::solve::continuation::ContinuationSettings;
use mountfrf::solve::hbm::HbmProblem;

const X_MAX_PP_M: f64 = 1.5e-3;

fn main() -> anyhow::Result<()> {
    let system = system_b(3, ForceOn::Engine);
    let settings = ContinuationSettings::default();
    println!("{}", system.name);
    println!(
        "band {} .. {} Hz, target X_max = {} mm p-p",
        settings.freq_from_hz,
        settings.freq_to_hz,
        X_MAX_PP_M * 1e3
    );

    // The inverse problem: the force whose connected branch peaks at X_max.
    let solved = force_for_x_max(&system, X_MAX_PP_M, &settings)?;
    let sweep = &solved.sweep;
    println!(
        "F = {:.4} N (0-p) gives X_max = {:.4} mm p-p at {:.3} Hz ({} sweeps; the last: {} points, {})",
        solved.force,
        solved.x_max_pp_m * 1e3,
        solved.x_max_freq_hz,
        solved.sweeps_run,
        sweep.stats.points,
        sweep.stop.describe()
    );

    // The linear modes at a small amplitude; each maximum is labelled by the mode it grows from
    // (as `mountfrf sweep`: `analysis::mode_labels`).
    let modes_hz = linear_modes_hz(&system, system.data_range_pp_m.map_or(1e-3, |r| r.0));
    let modes: Vec<String> = modes_hz.iter().map(|f| format!("{f:.3}")).collect();
    println!("linear modes (Hz): {}", modes.join(", "));

    let problem = HbmProblem::new(&system, solved.force);
    println!("\nlocal maxima:");
    println!("  {:<8} {:>10} {:>14} {:>12} {:>5}", "response", "freq (Hz)", "amp (mm p-p)", "X (mm p-p)", "mode");
    for p in peaks_of(&problem, sweep, &settings) {
        let mode = p.mode.map_or("-".to_string(), |m| m.to_string());
        println!("  {:<8} {:>10.3} {:>14.4} {:>12.4} {:>5}", p.response, p.freq_hz, p.x_pp_mm, p.mount_x_pp_mm, mode);
    }

    println!("\nturning points:");
    if sweep.turning_points.is_empty() {
        println!("  none: the branch does not fold at this force");
    }
    for t in &sweep.turning_points {
        println!("  {:8.4} Hz  X = {:.4} mm p-p  (after point {})", t.freq_hz, t.x_pp_mm, t.after_index);
    }
    Ok(())
}
