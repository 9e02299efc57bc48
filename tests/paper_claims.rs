//! The claims of Lee & Singh that the results must show (SPEC section 4). Where a number
//! contradicts a claim the test fails; thresholds are stated with the claim.

mod common;

use common::{settings, system};
use mountfrf::analysis::force_for_x_max;
use mountfrf::model::system::{ForceOn, System, SystemKind};
use mountfrf::model::table::MountKind;
use mountfrf::solve::continuation::{local_maxima, Sweep};
use mountfrf::solve::hbm::HbmProblem;
use mountfrf::solve::linear::{linear_frf, linspace, receptance};

const IT: MountKind = MountKind::InertiaTrack;
const FD: MountKind = MountKind::FreeDecoupler;

struct Solved {
    force: f64,
    sweep: Sweep,
}

fn solve(sys: &System, x_max_mm: f64) -> Solved {
    let r = force_for_x_max(sys, x_max_mm * 1e-3, &settings()).unwrap_or_else(|e| panic!("{}: {e}", sys.name));
    Solved { force: r.force, sweep: r.sweep }
}

/// Local maxima `(freq_hz, amplitude_pp_m)` of a response along the sweep.
fn maxima(sys: &System, s: &Solved, response: &str) -> Vec<(f64, f64)> {
    let p = HbmProblem::new(sys, s.force);
    let sel = &sys.response(response).unwrap().selector;
    local_maxima(&p, &s.sweep, sel, &settings()).iter().map(|m| (m.freq_hz, m.amplitude_pp_m)).collect()
}

/// Normalized nonlinear response |R_0p| / F (m/N) at the given frequencies: the first crossing
/// of each frequency along the branch, linearly interpolated.
fn normalized(sys: &System, s: &Solved, response: &str, freqs: &[f64]) -> Vec<f64> {
    let p = HbmProblem::new(sys, s.force);
    let sel = &sys.response(response).unwrap().selector;
    let pts: Vec<(f64, f64)> =
        s.sweep.points.iter().map(|q| (q.freq_hz(), 0.5 * p.amplitude_pp(&q.xi, sel) / s.force)).collect();
    freqs
        .iter()
        .map(|&f| {
            pts.windows(2)
                .find(|w| (w[0].0 - f) * (w[1].0 - f) <= 0.0 && w[0].0 != w[1].0)
                .map(|w| w[0].1 + (w[1].1 - w[0].1) * (f - w[0].0) / (w[1].0 - w[0].0))
                .unwrap()
        })
        .collect()
}

fn linear_peaks(sys: &System, response: &str, x_mm: f64) -> Vec<(f64, f64)> {
    let freqs = linspace(0.5, 50.0, 4951);
    let frf = linear_frf(sys, &sys.response(response).unwrap().selector, &freqs, x_mm * 1e-3);
    (1..frf.len() - 1)
        .filter(|&i| {
            frf[i].magnitude_m_per_n > frf[i - 1].magnitude_m_per_n
                && frf[i].magnitude_m_per_n >= frf[i + 1].magnitude_m_per_n
        })
        .map(|i| (frf[i].freq_hz, frf[i].magnitude_m_per_n))
        .collect()
}

#[test]
fn inertia_track_softens_system_a() {
    let sys = system(SystemKind::A, IT, 3, ForceOn::Engine);
    let mut last = (f64::INFINITY, f64::INFINITY);
    for x in [0.5, 1.0, 1.5, 2.0, 2.5] {
        let s = solve(&sys, x);
        let m = maxima(&sys, &s, "xe");
        assert_eq!(m.len(), 2, "two peaks, got {m:?}");
        eprintln!("A n=3 X_max {x}: F = {:.2} N, peaks at {:.3} Hz and {:.3} Hz", s.force, m[0].0, m[1].0);
        assert!(m[0].0 < last.0 && m[1].0 < last.1, "peak frequencies fall as X_max grows: {m:?} after {last:?}");
        last = (m[0].0, m[1].0);
    }
}

#[test]
fn inertia_track_softens_system_b_at_its_third_mode() {
    let sys = system(SystemKind::B, IT, 3, ForceOn::Chassis);
    let mut last = f64::INFINITY;
    for x in [0.5, 1.0, 1.5, 2.0, 2.5] {
        let s = solve(&sys, x);
        let m = maxima(&sys, &s, "x");
        let third = m.iter().filter(|p| p.0 > 15.0).map(|p| p.0).fold(f64::NAN, f64::max);
        eprintln!("B chassis n=3 X_max {x}: third-mode peak of X at {third:.3} Hz");
        assert!(third < last, "third-mode peak falls: {third} after {last}");
        last = third;
    }
}

#[test]
fn linear_and_nonlinear_agree_at_the_first_resonance_not_the_second() {
    // Fig. 5: the linear FRF with k_u frozen at X equals the normalized nonlinear response for
    // X_max = X near the first peak (where the response amplitude is X_max), not at the second.
    let sys = system(SystemKind::A, IT, 3, ForceOn::Engine);
    for x in [1.0, 1.5, 2.0, 2.5] {
        let s = solve(&sys, x);
        let nl = maxima(&sys, &s, "xe");
        let lin = linear_peaks(&sys, "xe", x);
        let nl1 = nl[0].1 * 0.5 / s.force;
        let (df1, dm1) = ((nl[0].0 / lin[0].0 - 1.0).abs(), (nl1 / lin[0].1 - 1.0).abs());
        let df2 = (nl[1].0 / lin[1].0 - 1.0).abs();
        eprintln!(
            "X {x}: first peak df {df1:.4} dm {dm1:.4}; second peak df {df2:.4} ({:.2} vs {:.2} Hz)",
            nl[1].0, lin[1].0
        );
        assert!(df1 < 0.01 && dm1 < 0.02, "first resonance nearly identical: df {df1}, dm {dm1}");
        assert!(df2 > 0.03, "second resonance differs: df {df2}");
        assert!(df2 > 5.0 * df1);
    }
}

#[test]
fn system_a_global_maximum_is_at_the_first_mode_for_every_force_and_order() {
    for order in 1..=4 {
        let sys = system(SystemKind::A, IT, order, ForceOn::Engine);
        let modes = mountfrf::analysis::linear_modes_hz(&sys, 0.3e-3);
        for x in [0.5, 1.0, 1.5, 2.0, 2.5] {
            let s = solve(&sys, x);
            let m = maxima(&sys, &s, "xe");
            let global = m.iter().cloned().fold((0.0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
            let mode = mountfrf::analysis::nearest_mode(global.0, &modes);
            assert_eq!(mode, Some(1), "order {order}, X_max {x}: global max at {:.3} Hz (modes {modes:?})", global.0);
            assert!((global.1 / (x * 1e-3) - 1.0).abs() < 1e-8);
        }
    }
}

/// Largest relative difference between two normalized responses over 2..40 Hz.
fn reciprocity_gap(mount: MountKind, order: usize, x: f64) -> (f64, f64) {
    let engine = system(SystemKind::B, mount, order, ForceOn::Engine);
    let chassis = system(SystemKind::B, mount, order, ForceOn::Chassis);
    let freqs = linspace(2.0, 40.0, 200);
    // Linear: exactly reciprocal.
    let lin = freqs
        .iter()
        .map(|&f| {
            let w = 2.0 * std::f64::consts::PI * f;
            let a = receptance(&engine, &engine.response("xc").unwrap().selector, w, x * 1e-3).unwrap();
            let b = receptance(&chassis, &chassis.response("xe").unwrap().selector, w, x * 1e-3).unwrap();
            (a - b).norm() / a.norm()
        })
        .fold(0.0, f64::max);
    let se = solve(&engine, x);
    let sc = solve(&chassis, x);
    let a = normalized(&engine, &se, "xc", &freqs);
    let b = normalized(&chassis, &sc, "xe", &freqs);
    let nl = a.iter().zip(&b).map(|(a, b)| (a - b).abs() / a.max(*b)).fold(0.0, f64::max);
    (lin, nl)
}

#[test]
fn no_reciprocity_with_the_inertia_track() {
    // Fig. 8(b) vs 8(c): Xc/Fe differs from Xe/Fc, most visibly at X_max = 1.5 mm.
    let (lin, nl) = reciprocity_gap(IT, 3, 1.5);
    eprintln!("inertia track: linear reciprocity gap {lin:.2e}, nonlinear {nl:.3}");
    assert!(lin < 1e-10, "linear FRFs are reciprocal: {lin}");
    assert!(nl > 0.2, "nonlinear Xc/Fe and Xe/Fc differ by more than 20 %: {nl}");
}

#[test]
fn near_reciprocity_with_the_free_decoupler() {
    let (lin, nl_fd) = reciprocity_gap(FD, 2, 1.5);
    let (_, nl_it) = reciprocity_gap(IT, 3, 1.5);
    eprintln!("free decoupler: linear gap {lin:.2e}, nonlinear {nl_fd:.4} (inertia track {nl_it:.3})");
    assert!(lin < 1e-10);
    assert!(nl_fd < 0.1, "free decoupler nearly reciprocal: {nl_fd}");
    assert!(nl_fd < 0.25 * nl_it);
}

#[test]
fn free_decoupler_system_b_peaks_at_the_first_mode_whatever_the_force() {
    for force_on in [ForceOn::Engine, ForceOn::Chassis] {
        let sys = system(SystemKind::B, FD, 2, force_on);
        let modes = mountfrf::analysis::linear_modes_hz(&sys, 1e-3);
        for x in [1.0, 1.5, 2.0, 2.5] {
            let s = solve(&sys, x);
            let m = maxima(&sys, &s, "x");
            let global = m.iter().cloned().fold((0.0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
            assert_eq!(
                mountfrf::analysis::nearest_mode(global.0, &modes),
                Some(1),
                "{force_on:?} X_max {x}: at {:.3} Hz",
                global.0
            );
        }
    }
}

/// Largest relative gap over 1..45 Hz between the normalized nonlinear response for `X_max = x`
/// and the linear FRF with every parameter frozen at `x`.
fn lti_gap(sys: &System, x: f64) -> f64 {
    let freqs = linspace(1.0, 45.0, 300);
    let s = solve(sys, x);
    let nl = normalized(sys, &s, "xe", &freqs);
    let lin = linear_frf(sys, &sys.response("xe").unwrap().selector, &freqs, x * 1e-3);
    nl.iter().zip(&lin).map(|(a, b)| (a / b.magnitude_m_per_n - 1.0).abs()).fold(0.0, f64::max)
}

#[test]
fn free_decoupler_system_looks_linear_time_invariant() {
    // Section 4.3: with the free decoupler the nonlinear responses resemble an LTI system's;
    // with the inertia track they soften away from the linear FRF.
    for x in [1.5, 2.5] {
        let fd = lti_gap(&system(SystemKind::A, FD, 2, ForceOn::Engine), x);
        let it = lti_gap(&system(SystemKind::A, IT, 3, ForceOn::Engine), x);
        eprintln!("X_max {x}: largest gap to the frozen linear FRF: free decoupler {fd:.3}, inertia track {it:.3}");
        assert!(it > 0.3, "inertia track departs from its linear FRF: {it}");
        assert!(fd < 0.5 * it, "free decoupler stays closer to LTI: {fd} vs {it}");
    }
}

#[test]
fn mode_of_system_b_maximum_depends_on_force_location_and_order() {
    // Fig. 9(b) vs 9(c): X_max = 1.5 mm, force on the engine: third mode with n = 3, first
    // mode with n = 2.
    let at = |order: usize, force_on: ForceOn| {
        let sys = system(SystemKind::B, IT, order, force_on);
        let r = force_for_x_max(&sys, 1.5e-3, &settings()).unwrap();
        let modes = mountfrf::analysis::linear_modes_hz(&sys, 0.3e-3);
        (mountfrf::analysis::nearest_mode(r.x_max_freq_hz, &modes), r.x_max_freq_hz)
    };
    let (n3, f3) = at(3, ForceOn::Engine);
    let (n2, f2) = at(2, ForceOn::Engine);
    eprintln!("X_max = 1.5 mm, engine force: n = 3 at {f3:.3} Hz (mode {n3:?}); n = 2 at {f2:.3} Hz (mode {n2:?})");
    assert_eq!(n3, Some(3));
    assert_eq!(n2, Some(1));
    let (nc, fc) = at(3, ForceOn::Chassis);
    eprintln!("force on the chassis, n = 3: at {fc:.3} Hz (mode {nc:?})");
    assert_ne!(nc, n3, "the force location moves the maximum to another mode");
}

#[test]
fn system_b_linear_and_nonlinear_agree_at_the_first_mode_not_the_third() {
    // Figs. 7 vs 8: nearly identical at the first mode, different at the third.
    let sys = system(SystemKind::B, IT, 3, ForceOn::Chassis);
    for x in [1.0, 1.5] {
        let s = solve(&sys, x);
        let nl = maxima(&sys, &s, "xc");
        let lin = linear_peaks(&sys, "xc", x);
        let first = (nl[0].0 / lin[0].0 - 1.0).abs();
        let nl_third = nl.iter().filter(|p| p.0 > 12.0).map(|p| p.0).next().unwrap();
        let lin_third = lin.iter().filter(|p| p.0 > 12.0).map(|p| p.0).next().unwrap();
        let third = (nl_third / lin_third - 1.0).abs();
        eprintln!("B X_max {x}: first-mode peak df {first:.4}; third-mode peak {nl_third:.2} vs linear {lin_third:.2} Hz (df {third:.3})");
        assert!(first < 0.01, "first mode nearly identical: {first}");
        assert!(third > 0.03 && third > 10.0 * first, "third mode differs: {third}");
    }
}

#[test]
fn free_decoupler_system_b_is_near_reciprocal_and_near_lti() {
    // Section 4.3 on system B with the free decoupler, in absolute terms.
    // Reciprocity: Xc/Fe vs Xe/Fc over 2..40 Hz differ by at most 0.0156, 0.0196, 0.0211, 0.0209
    // at X_max = 1.0, 1.5, 2.0, 2.5 mm (the inertia track: 0.11, 0.47, 0.024, 0.026); bound 0.05.
    for x in [1.0, 1.5, 2.0, 2.5] {
        let (lin, nl) = reciprocity_gap(FD, 2, x);
        eprintln!("free decoupler, X_max {x}: reciprocity gap {nl:.4} (linear {lin:.1e})");
        assert!(nl < 0.05, "X_max {x}: Xc/Fe and Xe/Fc within 5 %: {nl}");
    }
    // Near-LTI: the normalized responses Xe/F and Xc/F for X_max = 1.0 and 2.5 mm lie on one
    // curve, as an LTI system's would. Largest gap over 2..40 Hz: 0.180 (Xe) and 0.156 (Xc) with
    // the force on the engine, 0.155 and 0.082 on the chassis; the inertia track's are 0.59 to
    // 0.82. Bound 0.25, so a 40 % gap fails.
    let freqs = linspace(2.0, 40.0, 200);
    for force_on in [ForceOn::Engine, ForceOn::Chassis] {
        let sys = system(SystemKind::B, FD, 2, force_on);
        let (lo, hi) = (solve(&sys, 1.0), solve(&sys, 2.5));
        for r in ["xe", "xc"] {
            let a = normalized(&sys, &lo, r, &freqs);
            let b = normalized(&sys, &hi, r, &freqs);
            let gap = a.iter().zip(&b).map(|(a, b)| (a - b).abs() / a.max(*b)).fold(0.0, f64::max);
            eprintln!("free decoupler, force on {force_on:?}: {r}/F at X_max 1.0 vs 2.5 mm differ by {gap:.4}");
            assert!(gap < 0.25, "{force_on:?} {r}/F nearly independent of the level: {gap}");
        }
    }
}

#[test]
fn no_softening_with_the_free_decoupler() {
    // Peaks of X at X_max = 1.0 and 2.5 mm, system B, free decoupler n = 2. Measured: first mode
    // 0.992 -> 0.992 Hz (engine) and 1.219 -> 1.219 Hz (chassis); second 7.18 -> 6.93 Hz (-3.5 %)
    // and 7.15 -> 6.93 Hz (-3.1 %); third 17.09 -> 17.20 Hz (+0.7 %) and 17.04 -> 17.25 Hz
    // (+1.2 %). The inertia track's third-mode peak falls from 24.1 to 17.7 Hz (-27 %).
    // Bounds: no peak falls by 5 % or more, the third mode moves by less than 2 %.
    for force_on in [ForceOn::Engine, ForceOn::Chassis] {
        let sys = system(SystemKind::B, FD, 2, force_on);
        let peaks = |x: f64| maxima(&sys, &solve(&sys, x), "x");
        let (lo, hi) = (peaks(1.0), peaks(2.5));
        eprintln!("free decoupler, force on {force_on:?}: peaks of X at 1.0 mm {lo:?}, at 2.5 mm {hi:?}");
        assert_eq!(lo.len(), 3, "three peaks: {lo:?}");
        assert_eq!(hi.len(), 3, "three peaks: {hi:?}");
        for (a, b) in lo.iter().zip(&hi) {
            assert!(b.0 > 0.95 * a.0, "{force_on:?}: a peak falls from {:.3} to {:.3} Hz", a.0, b.0);
        }
        let third = hi[2].0 / lo[2].0 - 1.0;
        assert!(third.abs() < 0.02, "{force_on:?}: the third-mode peak stays put: {third:+.4}");
    }
}
