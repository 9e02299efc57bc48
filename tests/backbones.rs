//! Backbones two ways (the locus of the sweep's maxima against the curve `dG/dw = 0` traced
//! directly), the classical backbones of Eqs. (34)-(35) recovered from their own points, and the
//! convergence study of Section 3.7.

mod common;

use common::{settings, system};
use mountfrf::analysis::{backbone_direct, fit_classical_backbones, largest_converging_force, linear_modes_hz};
use mountfrf::model::system::{ForceOn, SystemKind};
use mountfrf::model::table::MountKind;
use mountfrf::solve::continuation::{local_maxima, sweep, NoObserver};
use mountfrf::solve::hbm::HbmProblem;

#[test]
fn direct_backbone_equals_the_locus_of_maxima() {
    // System A: the response Xe is the mount amplitude X, so the peaks of X(w) at force G lie
    // exactly where dG/dw = 0.
    let sys = system(SystemKind::A, MountKind::InertiaTrack, 3, ForceOn::Engine);
    let modes = linear_modes_hz(&sys, 0.3e-3);
    let direct = backbone_direct(&sys, 0.3e-3, 2.5e-3, 12, 0.5, 50.0, &modes);
    let second: Vec<_> = direct.iter().filter(|p| p.mode == Some(2)).collect();
    assert!(second.len() >= 8, "{direct:?}");
    let mut checked = 0;
    for p in second {
        let problem = HbmProblem::new(&sys, p.force_n);
        let s = sweep(&problem, &settings(), &mut NoObserver).unwrap();
        let maxima = local_maxima(&problem, &s, &sys.amplitude, &settings());
        let Some(m) =
            maxima.iter().min_by(|a, b| (a.freq_hz - p.freq_hz).abs().total_cmp(&(b.freq_hz - p.freq_hz).abs()))
        else {
            continue;
        };
        // Only peaks on the connected branch are seen by the sweep.
        if (m.freq_hz - p.freq_hz).abs() > 0.5 {
            continue;
        }
        assert!((m.freq_hz / p.freq_hz - 1.0).abs() < 1e-6, "{} vs {} Hz", m.freq_hz, p.freq_hz);
        assert!((m.x_pp_m * 1e3 / p.x_pp_mm - 1.0).abs() < 1e-6, "{} vs {} mm", m.x_pp_m * 1e3, p.x_pp_mm);
        checked += 1;
    }
    assert!(checked >= 5, "only {checked} backbone points compared");
    // Softening: along the backbone the peak frequency falls as the amplitude grows.
    let pts: Vec<_> = direct.iter().filter(|p| p.mode == Some(2)).collect();
    assert!(pts.windows(2).all(|w| w[1].x_pp_mm <= w[0].x_pp_mm || w[1].freq_hz < w[0].freq_hz));
}

#[test]
fn classical_backbones_are_recovered_from_their_own_points() {
    let (beta, wn_hz) = (0.8, 24.0);
    let w2 = |f: f64| 1.0 - (f / wn_hz).powi(2);
    let duffing: Vec<(f64, f64)> =
        (0..10).map(|i| 15.0 + i as f64).map(|f| (f, (4.0 / (3.0 * beta) * w2(f)).sqrt())).collect();
    let asym: Vec<(f64, f64)> =
        (0..10).map(|i| 15.0 + i as f64).map(|f| (f, 3.0 * std::f64::consts::PI / (8.0 * beta) * w2(f))).collect();
    let d = fit_classical_backbones(&duffing).into_iter().find(|b| b.model == "duffing").unwrap();
    assert!((d.beta / beta - 1.0).abs() < 1e-9 && (d.wn_hz / wn_hz - 1.0).abs() < 1e-9 && d.r > 0.999999, "{d:?}");
    let a = fit_classical_backbones(&asym).into_iter().find(|b| b.model == "asymmetric").unwrap();
    assert!((a.beta / beta - 1.0).abs() < 1e-9 && (a.wn_hz / wn_hz - 1.0).abs() < 1e-9, "{a:?}");
    for (f, x) in &asym {
        assert!((a.amplitude(*f) - x).abs() < 1e-9);
    }
}

#[test]
fn convergence_depends_on_the_polynomial_order() {
    // Section 3.7: small forces always converge; large ones fail for some orders. Orders 1 and
    // 3 of Table 2 vanish at X = 4.13 and 4.02 mm p-p; order 2 stays positive for every X.
    let cap = 2000.0;
    for (order, fails) in [(1, true), (2, false), (3, true)] {
        let sys = system(SystemKind::A, MountKind::InertiaTrack, order, ForceOn::Engine);
        let row = largest_converging_force(&sys, order, &settings(), cap);
        eprintln!(
            "order {order}: largest converging force {:.2} N, X_max {:.3} mm, {:?}",
            row.largest_force_n, row.x_max_pp_mm, row.failure
        );
        assert!(row.largest_force_n > 100.0, "small forces converge: {row:?}");
        if fails {
            assert!(row.largest_force_n < cap);
            let why = row.failure.clone().unwrap();
            assert!(why.contains("k_u(X) <= 0"), "{why}");
            // Just below the limit the sweep completes; just above it does not.
            let below = sweep(&HbmProblem::new(&sys, row.largest_force_n), &settings(), &mut NoObserver).unwrap();
            assert!(below.stop.is_completed());
            let above =
                sweep(&HbmProblem::new(&sys, row.largest_force_n * 1.001), &settings(), &mut NoObserver).unwrap();
            assert!(!above.stop.is_completed());
        } else {
            assert_eq!(row.largest_force_n, cap, "{row:?}");
            assert!(row.failure.is_none());
        }
    }
}
