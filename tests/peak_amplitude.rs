//! The level-set check takes the highest point of the level set from a cheaper search than the
//! one that places a peak ([`refine_mount_peak_amplitude`]: the same golden section stopped at
//! `1e-5` of its bracket, then a parabola). Its amplitudes must be those of the full search to
//! `1e-13` relative at every interior vertex maximum of every branch of every paper system and
//! of a strongly hardening single mass, at forces from small to beyond the amplitude limit;
//! only their places may differ (to about `1e-8`, what two searches of one peak differ by).

use mountfrf::model::reference;
use mountfrf::model::system::System;
use mountfrf::solve::levelset::{branch_mount_maxima, branch_mount_maxima_amplitudes, GridSettings, LevelGrid, TWO_PI};
use mountfrf::solve::linear::level_function;

#[test]
fn the_check_s_peak_amplitudes_are_the_full_search_s() {
    let mut systems: Vec<(String, System)> =
        reference::paper_cases().into_iter().map(|c| (c.name.to_string(), c.system)).collect();
    systems.push(("hardening single mass".into(), reference::duffing_like(10.0, 60.0, 1e5, 2e5)));
    let (mut compared, mut worst, mut places) = (0, 0.0f64, 0.0f64);
    for (name, system) in &systems {
        let grid = LevelGrid::new(system, &GridSettings::default());
        // The force for 1 mm p-p at the band's start, as a scale.
        let scale = level_function(system, TWO_PI * 0.5, 1e-3);
        for k in 0..14 {
            let force = scale * 10f64.powf(-3.0 + 0.45 * k as f64);
            for branch in grid.branches(system, force) {
                let full = branch_mount_maxima(system, force, &branch);
                let cheap = branch_mount_maxima_amplitudes(system, force, &branch);
                assert_eq!(full.len(), cheap.len(), "{name} at {force} N: maxima");
                for (a, b) in full.iter().zip(&cheap) {
                    let d = (a.x_pp_m - b.x_pp_m).abs() / a.x_pp_m;
                    assert!(d <= 1e-13, "{name} at {force} N: peak {a:?} of the full search, {b:?} of the check's");
                    worst = worst.max(d);
                    places = places.max((a.freq_hz - b.freq_hz).abs() / a.freq_hz);
                    compared += 1;
                }
            }
        }
    }
    assert!(compared > 150, "{compared} peaks compared");
    eprintln!("{compared} peaks: amplitudes within {worst:.1e}, places within {places:.1e} (relative)");
}
