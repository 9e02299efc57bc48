//! Long chains take the banded path of the corrector (unknowns in banded order, the QR
//! skipping exact zeros, the bordered step from the QR): its branch, checked by properties
//! that owe nothing to it.

use mountfrf::solve::continuation::{sweep, ContinuationSettings, NoObserver};
use mountfrf::solve::hbm::HbmProblem;
use mountfrf::solve::linear::unit_response;
use std::path::Path;

fn chain(n: usize) -> mountfrf::model::system::System {
    let text = mountfrf::analysis::chain::chain_model_text(n);
    mountfrf::app::model_file::model_from_text(&text, Path::new("chain.toml"), None).unwrap().system
}

fn settings(to_hz: f64) -> ContinuationSettings {
    ContinuationSettings { freq_from_hz: 1.0, freq_to_hz: to_hz, ..Default::default() }
}

#[test]
fn a_32_mass_chain_satisfies_the_harmonic_balance_at_every_point_through_its_folds() {
    let system = chain(32);
    let problem = HbmProblem::new(&system, 1.0);
    let s = sweep(&problem, &settings(20.0), &mut NoObserver).unwrap();
    assert!(s.stop.is_completed(), "{:?}", s.stop);
    assert!(!s.turning_points.is_empty(), "1 N folds the hardening chain");
    for p in &s.points {
        let r = problem.residual(&p.xi, p.w);
        assert!(r.amax() < 1e-9, "{:.4} Hz: residual {:e}", p.freq_hz(), r.amax());
    }
}

#[test]
fn a_32_mass_chain_at_a_tiny_force_is_the_linear_solution() {
    let system = chain(32);
    let force = 1e-6;
    let problem = HbmProblem::new(&system, force);
    let s = sweep(&problem, &settings(100.0), &mut NoObserver).unwrap();
    assert!(s.stop.is_completed(), "{:?}", s.stop);
    let largest = s.points.iter().map(|p| p.xi.amax()).fold(0.0, f64::max);
    for p in &s.points {
        let z: Vec<_> = unit_response(&system, p.w, 0.0).unwrap().iter().map(|v| v * force).collect();
        let exact = problem.state_from_complex(&z);
        let err = (&p.xi - &exact).amax();
        assert!(err < 1e-7 * largest, "{:.4} Hz: {err:e} of {largest:e}", p.freq_hz());
    }
}

#[test]
fn the_maxima_of_a_32_mass_chain_are_located_between_their_points_and_above_them() {
    let system = chain(32);
    let problem = HbmProblem::new(&system, 1.0);
    let settings = settings(20.0);
    let s = sweep(&problem, &settings, &mut NoObserver).unwrap();
    let last = system.responses.last().unwrap();
    let maxima = mountfrf::solve::continuation::local_maxima(&problem, &s, &last.selector, &settings);
    assert!(maxima.len() >= 3, "{} maxima", maxima.len());
    for m in &maxima {
        assert!(m.refined, "{:.4} Hz", m.freq_hz);
        let (a, b) = (&s.points[m.index], &s.points[m.index + 1]);
        let (fa, fb) = (a.freq_hz(), b.freq_hz());
        assert!(m.freq_hz >= fa.min(fb) - 1e-9 && m.freq_hz <= fa.max(fb) + 1e-9, "{} not in {fa} .. {fb}", m.freq_hz);
        let amp = |p: &mountfrf::solve::continuation::BranchPoint| problem.amplitude_pp(&p.xi, &last.selector);
        assert!(m.amplitude_pp_m >= amp(a).max(amp(b)) * (1.0 - 1e-12), "{:.4} Hz: below its points", m.freq_hz);
    }
}
