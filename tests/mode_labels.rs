//! Maxima are labelled by the mode they grow from (`analysis::mode_labels`), not by the nearest
//! linear frequency: a resonance that hardens past the next linear frequency keeps its mode,
//! the label holds across nearby forces, and two maxima of one response never share a mode.

mod common;

use mountfrf::analysis::{force_for_x_max, linear_modes_hz, mode_labels, nearest_mode, AnalysisError};
use mountfrf::app::model_file::load_model;
use mountfrf::model::system::System;
use mountfrf::solve::continuation::{local_maxima, sweep, ContinuationSettings, NoObserver};
use mountfrf::solve::hbm::HbmProblem;

/// Every response's maxima `(freq_hz, mode)` at `force`.
fn labelled(system: &System, force: f64, settings: &ContinuationSettings) -> Vec<(String, Vec<(f64, Option<usize>)>)> {
    let problem = HbmProblem::new(system, force);
    let s = sweep(&problem, settings, &mut NoObserver).unwrap();
    assert!(s.stop.is_completed(), "{}", s.stop.describe());
    let mut out = Vec::new();
    for r in &system.responses {
        let maxima = local_maxima(&problem, &s, &r.selector, settings);
        let modes = mode_labels(system, &maxima, &r.selector);
        out.push((r.name.clone(), maxima.iter().map(|m| m.freq_hz).zip(modes).collect()));
    }
    out
}

fn distinct(name: &str, peaks: &[(f64, Option<usize>)]) {
    let mut modes: Vec<usize> = peaks.iter().filter_map(|p| p.1).collect();
    modes.sort();
    let n = modes.len();
    modes.dedup();
    assert_eq!(modes.len(), n, "{name}: two maxima share a mode: {peaks:?}");
}

/// Two masses in series on two hardening mounts: the first resonance hardens from 5.7 Hz to
/// above 9 Hz, nearer (in log) the second linear frequency, 13.8 Hz. It stays mode 1 at every
/// force, and the second resonance mode 2.
#[test]
fn a_hardened_first_resonance_stays_mode_one_at_every_force() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/models/two_mass_chain_hardening.toml");
    let model = load_model(&path, None).unwrap();
    let system = &model.system;
    let settings = ContinuationSettings { freq_from_hz: 1.0, freq_to_hz: 100.0, ..Default::default() };
    let linear = linear_modes_hz(system, mountfrf::analysis::labelling_amplitude_pp_m(system));
    assert_eq!(linear.len(), 2, "{linear:?}");
    let mut past_the_middle = 0;
    for scale in [0.6, 0.8, 1.0, 1.1] {
        for (name, peaks) in labelled(system, scale * model.first_force_n, &settings) {
            distinct(&name, &peaks);
            assert_eq!(peaks.len(), 2, "{name} at scale {scale}: {peaks:?}");
            let ((f1, m1), (f2, m2)) = (peaks[0], peaks[1]);
            assert!(f1 < f2);
            assert_eq!((m1, m2), (Some(1), Some(2)), "{name} at scale {scale}: {peaks:?}");
            if nearest_mode(f1, &linear) == Some(2) {
                past_the_middle += 1;
            }
        }
    }
    assert!(past_the_middle > 0, "no case where the nearest linear frequency would have said mode 2");
}

/// Every paper case at its smallest and largest X_max, a little above that force too, and the
/// shipped model files: no response has two maxima of one mode, and the labels do not change
/// when the force is 1 % lower.
#[test]
fn maxima_of_one_response_never_share_a_mode_and_labels_hold_under_small_force_changes() {
    let settings = common::settings();
    let mut cases: Vec<(String, System, f64)> = Vec::new();
    for (name, sys, targets) in common::paper_cases() {
        for x in [targets[0], targets[targets.len() - 1]] {
            match force_for_x_max(&sys, x * 1e-3, &settings) {
                Ok(r) => cases.push((format!("{name} X_max {x}"), sys.clone(), r.force)),
                Err(AnalysisError::Unreachable { .. }) => continue,
                Err(e) => panic!("{name} X_max {x}: {e}"),
            }
        }
    }
    let models = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/models");
    for file in ["quarter_car_tyre.toml", "engine_two_mounts.toml", "powertrain_bounce_pitch.toml"] {
        let m = load_model(&models.join(file), None).unwrap();
        let r = force_for_x_max(&m.system, 1e-3, &settings).unwrap_or_else(|e| panic!("{file}: {e}"));
        cases.push((file.to_string(), m.system, r.force));
    }
    let mut labelled_peaks = 0;
    for (name, sys, force) in &cases {
        let here = labelled(sys, *force, &settings);
        let near = labelled(sys, force * 0.99, &settings);
        for ((resp, a), (_, b)) in here.iter().zip(&near) {
            distinct(&format!("{name} {resp}"), a);
            labelled_peaks += a.iter().filter(|p| p.1.is_some()).count();
            if a.len() == b.len() {
                let (ma, mb): (Vec<_>, Vec<_>) = (a.iter().map(|p| p.1).collect(), b.iter().map(|p| p.1).collect());
                assert_eq!(ma, mb, "{name} {resp}: {a:?} at F, {b:?} at 0.99 F");
            }
        }
    }
    assert!(labelled_peaks > 50, "{labelled_peaks} labelled maxima");
}

/// A sweep to label: name, system, force (N) and settings.
type Case = (String, System, f64, ContinuationSettings);

/// Every paper case at the forces of its smallest and largest `X_max`, and chains of `chains`
/// masses at 1 N over 1-100 Hz.
fn paper_cases_and_chains(settings: &ContinuationSettings, chains: &[usize]) -> Vec<Case> {
    let mut cases: Vec<Case> = Vec::new();
    for (name, sys, targets) in common::paper_cases() {
        for x in [targets[0], targets[targets.len() - 1]] {
            match force_for_x_max(&sys, x * 1e-3, settings) {
                Ok(r) => cases.push((format!("{name} X_max {x}"), sys.clone(), r.force, settings.clone())),
                Err(AnalysisError::Unreachable { .. }) => continue,
                Err(e) => panic!("{name} X_max {x}: {e}"),
            }
        }
    }
    let band = ContinuationSettings { freq_from_hz: 1.0, freq_to_hz: 100.0, ..settings.clone() };
    for &n in chains {
        let text = mountfrf::analysis::chain::chain_model_text(n);
        let m = mountfrf::app::model_file::model_from_text(&text, std::path::Path::new("chain.toml"), None).unwrap();
        cases.push((format!("chain of {n}"), m.system, m.first_force_n, band.clone()));
    }
    cases
}

/// One labeller for every response of a sweep (each peak's roots, responses and path solved
/// once and shared) gives every response the labels a labeller of that response alone gives,
/// in any order of the responses: on the paper cases at their smallest and largest `X_max` and
/// on chains of 4 and 8 masses (2N responses peaking together at each resonance).
#[test]
fn a_shared_labeller_gives_each_response_the_labels_it_gets_alone() {
    use mountfrf::analysis::mode_labels::ModeLabeller;
    let settings = common::settings();
    let cases = paper_cases_and_chains(&settings, &[4, 8]);
    let (mut labelled_peaks, mut responses) = (0, 0);
    for (name, sys, force, settings) in &cases {
        let problem = HbmProblem::new(sys, *force);
        let s = sweep(&problem, settings, &mut NoObserver).unwrap();
        let maxima: Vec<_> = sys.responses.iter().map(|r| local_maxima(&problem, &s, &r.selector, settings)).collect();
        let alone: Vec<Vec<Option<usize>>> =
            sys.responses.iter().zip(&maxima).map(|(r, m)| mode_labels(sys, m, &r.selector)).collect();
        for order in [false, true] {
            let shared = ModeLabeller::new(sys);
            let mut idx: Vec<usize> = (0..sys.responses.len()).collect();
            if order {
                idx.reverse();
            }
            for i in idx {
                let got = shared.labels(&maxima[i], &sys.responses[i].selector);
                assert_eq!(got, alone[i], "{name} {} (reversed: {order})", sys.responses[i].name);
            }
        }
        labelled_peaks += alone.iter().flatten().filter(|l| l.is_some()).count();
        responses += sys.responses.len();
    }
    assert!(labelled_peaks > 100, "{labelled_peaks} labelled maxima over {responses} responses");
}

/// The labeller's shortcuts (the responses near each root from the system without its
/// constant columns, the last place of each path taken from the labelling amplitude's roots)
/// give the labels of the long way ([`ModeLabeller::long_way`]: the whole system, every place
/// solved) on every paper case at its smallest and largest `X_max`, on chains of 8 and 16
/// masses (Kelvin-Voigt mounts: constant columns, 2N responses) and on every shipped model at
/// its file's forces.
#[test]
fn the_labellers_shortcuts_give_the_labels_of_the_long_way() {
    use mountfrf::analysis::mode_labels::ModeLabeller;
    let settings = common::settings();
    let mut cases = paper_cases_and_chains(&settings, &[8, 16]);
    let models = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/models");
    let mut files: Vec<_> = std::fs::read_dir(&models)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 8, "{files:?}");
    for file in files {
        let m = load_model(&file, None).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        // The band of `sweep --model` by default.
        let band = ContinuationSettings { freq_from_hz: 0.5, freq_to_hz: 50.0, ..settings.clone() };
        cases.push((file.display().to_string(), m.system, m.first_force_n, band));
    }
    let (mut labelled_peaks, mut chain_peaks) = (0, 0);
    for (name, sys, force, settings) in &cases {
        let problem = HbmProblem::new(sys, *force);
        let s = sweep(&problem, settings, &mut NoObserver).unwrap();
        let (short, long) = (ModeLabeller::new(sys), ModeLabeller::long_way(sys));
        for r in &sys.responses {
            let maxima = local_maxima(&problem, &s, &r.selector, settings);
            let got = short.labels(&maxima, &r.selector);
            assert_eq!(got, long.labels(&maxima, &r.selector), "{name} {}", r.name);
            let labelled = got.iter().filter(|l| l.is_some()).count();
            labelled_peaks += labelled;
            if name.starts_with("chain") {
                chain_peaks += labelled;
            }
        }
    }
    assert!(labelled_peaks > 500 && chain_peaks > 350, "{labelled_peaks} labelled maxima, {chain_peaks} on chains");
}

/// A labeller told to stop labels no further maximum and says so; `peaks_labelled` with it
/// locates no further response; one told at the third maximum keeps the first two labels.
#[test]
fn a_stopped_labeller_leaves_the_maxima_after_the_stop_unlabelled_and_says_so() {
    use mountfrf::analysis::mode_labels::ModeLabeller;
    use std::sync::atomic::{AtomicUsize, Ordering};
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/models/two_mass_chain_hardening.toml");
    let model = load_model(&path, None).unwrap();
    let system = &model.system;
    let settings = ContinuationSettings::default();
    let problem = HbmProblem::new(system, model.first_force_n);
    let s = sweep(&problem, &settings, &mut NoObserver).unwrap();
    let r = &system.responses[0];
    let maxima = local_maxima(&problem, &s, &r.selector, &settings);
    assert!(maxima.len() >= 2, "{} maxima", maxima.len());
    let full = mode_labels(system, &maxima, &r.selector);
    assert!(full.iter().all(|m| m.is_some()), "{full:?}");

    let always = || true;
    let stopped = ModeLabeller::until(system, &always);
    assert!(stopped.labels(&maxima, &r.selector).iter().all(|m| m.is_none()));
    assert!(stopped.stopped());
    assert!(mountfrf::analysis::peaks_labelled(&problem, &s, &settings, &stopped).is_empty());

    // Asked once per maximum: stop from the second on.
    let asked = AtomicUsize::new(0);
    let after_one = || asked.fetch_add(1, Ordering::SeqCst) >= 1;
    let cut = ModeLabeller::until(system, &after_one);
    let labels = cut.labels(&maxima, &r.selector);
    assert!(cut.stopped() && labels[1..].iter().all(|m| m.is_none()), "{labels:?}");
    assert!(labels[0].is_some(), "the maximum before the stop keeps a label: {labels:?}");

    let never = ModeLabeller::until(system, &|| false);
    assert_eq!(never.labels(&maxima, &r.selector), full);
    assert!(!never.stopped());
}
