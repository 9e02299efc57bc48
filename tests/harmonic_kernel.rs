//! The corrector's harmonic kernel (the scaled system over the harmonic unknowns, straight
//! from the coefficients) against the whole path it stands in for: the same bits as
//! `linearise`'s Jacobian scaled and restricted, and a Jacobian that finite differences of the
//! residual confirm, on systems A and B, the 6-DOF powertrain, a chain and a two-mount model.

use mountfrf::model::reference::paper_system;
use mountfrf::model::system::{ForceOn, System, SystemKind, VariableKind};
use mountfrf::model::table::MountKind;
use mountfrf::solve::hbm::{HarmonicKernel, HbmProblem};
use nalgebra::DVector;
use std::path::Path;

fn model(relative: &str) -> System {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(relative);
    mountfrf::app::model_file::load_model(&path, None).unwrap().system
}

fn chain(n: usize) -> System {
    let text = mountfrf::analysis::chain::chain_model_text(n);
    mountfrf::app::model_file::model_from_text(&text, Path::new("chain.toml"), None).unwrap().system
}

/// Every system the kernel serves in the paper and the shipped models (n < 12), with a force.
fn systems() -> Vec<(System, f64)> {
    let mut v = Vec::new();
    for kind in [MountKind::InertiaTrack, MountKind::FreeDecoupler] {
        v.push((paper_system(SystemKind::A, kind, 3, ForceOn::Engine), 150.0));
        for f in [ForceOn::Engine, ForceOn::Chassis] {
            v.push((paper_system(SystemKind::B, kind, 3, f), 280.0));
        }
    }
    v.push((paper_system(SystemKind::B, MountKind::InertiaTrack, 2, ForceOn::Engine), 200.0));
    v.push((model("data/models/powertrain_3d.toml"), 1.0));
    v.push((model("data/models/engine_two_mounts.toml"), 1.0));
    v.push((chain(4), 1.0));
    v.push((chain(11), 1.0));
    v
}

/// A state with zero means and harmonics of each variable's size, varied from entry to entry.
fn state(system: &System, seed: usize, scale: f64) -> DVector<f64> {
    DVector::from_fn(3 * system.dim(), |r, _| {
        if r % 3 == 0 {
            return 0.0;
        }
        let size = if system.variables[r / 3].kind == VariableKind::Force { 300.0 } else { 6e-4 };
        scale * size * (0.3 + (((r + seed) * 7919) % 13) as f64 / 13.0) * if r % 2 == 0 { 1.0 } else { -1.0 }
    })
}

/// The whole path: `linearise`, then row `r` and unknown `c` of the harmonic unknowns scaled
/// as the corrector scales them (`d * sx[c] * rows[r]`), into `J^T` column by column.
fn whole_path(
    p: &HbmProblem,
    xi: &DVector<f64>,
    w: f64,
    (sx, sw, rows): (&[f64], f64, &[f64]),
) -> (Vec<f64>, Vec<f64>) {
    let lin = p.linearise(xi, w);
    let m = p.dim();
    let harmonic: Vec<usize> = (0..m).filter(|r| r % 3 != 0).collect();
    let k = harmonic.len();
    let mut jt = vec![0.0; k * (k + 1)];
    let mut res = vec![0.0; k];
    for (pos, &r) in harmonic.iter().enumerate() {
        for (q, &c) in harmonic.iter().enumerate() {
            jt[pos * (k + 1) + q] = lin.d_xi[(r, c)] * sx[c] * rows[r];
        }
        jt[pos * (k + 1) + k] = lin.d_w[r] * sw * rows[r];
        res[pos] = lin.residual[r] * rows[r];
    }
    (jt, res)
}

fn kernel_system(
    kernel: &mut HarmonicKernel,
    xi: &DVector<f64>,
    w: f64,
    scales: (&[f64], f64, &[f64]),
) -> (Vec<f64>, Vec<f64>) {
    let k = 2 * (xi.len() / 3);
    let (mut jt, mut res) = (vec![f64::NAN; k * (k + 1)], vec![f64::NAN; k]);
    assert!(kernel.scaled_system_into((xi.as_slice(), w), scales, (&mut jt, &mut res)));
    (jt, res)
}

#[test]
fn the_kernel_gives_the_whole_paths_scaled_system_to_the_bit() {
    for (system, force) in systems() {
        let p = HbmProblem::new(&system, force);
        let m = p.dim();
        let mut kernel = HarmonicKernel::new(&p);
        let sx: Vec<f64> = (0..m).map(|i| 1.0 + 0.37 * (i as f64).sin()).collect();
        let rows: Vec<f64> = (0..m).map(|i| 2.0 + (1.3 * i as f64).cos()).collect();
        for (seed, scale, hz) in [(0, 1.0, 12.0), (5, 0.2, 3.1), (11, 3.0, 41.0), (2, 1e-3, 0.7)] {
            let xi = state(&system, seed, scale);
            let w = 2.0 * std::f64::consts::PI * hz;
            let scales = (&sx[..], 0.8, &rows[..]);
            let (jt, res) = kernel_system(&mut kernel, &xi, w, scales);
            let (jt_ref, res_ref) = whole_path(&p, &xi, w, scales);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&res), bits(&res_ref), "{}: residual at {hz} Hz", system.name);
            assert_eq!(bits(&jt), bits(&jt_ref), "{}: J^T at {hz} Hz", system.name);
        }
        // At rest (every amplitude zero): no amplitude terms, the linear Jacobian.
        let xi = DVector::zeros(m);
        let (jt, _) = kernel_system(&mut kernel, &xi, 30.0, (&sx, 0.8, &rows));
        assert_eq!(jt, whole_path(&p, &xi, 30.0, (&sx, 0.8, &rows)).0, "{}: at rest", system.name);
    }
}

#[test]
fn the_kernels_jacobian_matches_finite_differences_of_the_residual() {
    for (system, force) in systems() {
        let p = HbmProblem::new(&system, force);
        let m = p.dim();
        let k = 2 * system.dim();
        let mut kernel = HarmonicKernel::new(&p);
        let ones = vec![1.0; m];
        let xi = state(&system, 3, 1.0);
        let w = 2.0 * std::f64::consts::PI * 12.0;
        let (jt, res) = kernel_system(&mut kernel, &xi, w, (&ones, 1.0, &ones));
        let harmonic: Vec<usize> = (0..m).filter(|r| r % 3 != 0).collect();
        let r0 = p.residual(&xi, w);
        for (pos, &r) in harmonic.iter().enumerate() {
            assert!((res[pos] - r0[r]).abs() <= 1e-14 * r0.amax(), "{}: residual row {r}", system.name);
        }
        let mut largest = 0.0f64;
        for q in 0..=k {
            let column = |xi: &DVector<f64>, w: f64| {
                let r = p.residual(xi, w);
                harmonic.iter().map(|&i| r[i]).collect::<Vec<_>>()
            };
            let (plus, minus, h) = if q < k {
                let c = harmonic[q];
                let h = 1e-6 * xi[c].abs().max(1e-9);
                let (mut xp, mut xm) = (xi.clone(), xi.clone());
                xp[c] += h;
                xm[c] -= h;
                (column(&xp, w), column(&xm, w), h)
            } else {
                let h = 1e-6 * w;
                (column(&xi, w + h), column(&xi, w - h), h)
            };
            let fd: Vec<f64> = plus.iter().zip(&minus).map(|(a, b)| (a - b) / (2.0 * h)).collect();
            let norm = fd.iter().map(|v| v * v).sum::<f64>().sqrt();
            let err = (0..k).map(|pos| (jt[pos * (k + 1) + q] - fd[pos]).powi(2)).sum::<f64>().sqrt();
            assert!(err <= 1e-6 * norm.max(1e-3), "{}: unknown {q}: {err:e} of {norm:e}", system.name);
            largest = largest.max(norm);
        }
        assert!(largest > 0.0, "{}: a Jacobian to test", system.name);
    }
}

#[test]
fn a_state_that_is_not_finite_is_left_to_the_whole_path() {
    let system = paper_system(SystemKind::B, MountKind::InertiaTrack, 3, ForceOn::Engine);
    let p = HbmProblem::new(&system, 280.0);
    let mut kernel = HarmonicKernel::new(&p);
    let ones = vec![1.0; p.dim()];
    let mut xi = state(&system, 0, 1.0);
    xi[4] = f64::INFINITY;
    let (mut jt, mut res) = (vec![0.0; 42], vec![0.0; 6]);
    assert!(!kernel.scaled_system_into((xi.as_slice(), 20.0), (&ones, 1.0, &ones), (&mut jt, &mut res)));
    // A mean that is not a number (the kernel reads no mean, but promises finite states only),
    // and a frequency that is not finite.
    let mut xi = state(&system, 0, 1.0);
    xi[3] = f64::NAN;
    assert!(!kernel.scaled_system_into((xi.as_slice(), 20.0), (&ones, 1.0, &ones), (&mut jt, &mut res)));
    let xi = state(&system, 0, 1.0);
    assert!(!kernel.scaled_system_into((xi.as_slice(), f64::INFINITY), (&ones, 1.0, &ones), (&mut jt, &mut res)));
    assert!(kernel.scaled_system_into((xi.as_slice(), 20.0), (&ones, 1.0, &ones), (&mut jt, &mut res)));
    // An amplitude where the fits overflow: the coefficients are not finite.
    let xi = state(&system, 0, 1e300);
    assert!(!kernel.scaled_system_into((xi.as_slice(), 20.0), (&ones, 1.0, &ones), (&mut jt, &mut res)));
}
