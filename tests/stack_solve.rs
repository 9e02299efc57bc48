//! The one-shot receptance, level function and unit response evaluate the coefficients on the
//! stack and solve with elimination sized to the system: the same numbers, bit for bit, as a
//! [`Frozen`] system's (coefficients in vectors), and the solution of the assembled complex
//! system by nalgebra's LU, on every size up to the stack's and beyond it.

use mountfrf::model::reference;
use mountfrf::model::system::System;
use mountfrf::solve::linear::{level_function, receptance, unit_response, Frozen};
use nalgebra::{Complex, DMatrix, DVector};
use std::path::Path;

fn chain(n: usize) -> System {
    let text = mountfrf::analysis::chain::chain_model_text(n);
    mountfrf::app::model_file::model_from_text(&text, Path::new("chain.toml"), None).unwrap().system
}

fn systems() -> Vec<(String, System)> {
    let mut out: Vec<(String, System)> =
        reference::paper_cases().into_iter().map(|c| (c.name.to_string(), c.system)).collect();
    out.extend((1..=10).map(|n| (format!("chain of {n}"), chain(n))));
    out
}

/// `sum_k (i w)^k A_k(X) Z = forcing` solved by LU, independently of the elimination.
fn by_lu(system: &System, w: f64, x: f64) -> Option<DVector<Complex<f64>>> {
    let n = system.dim();
    let s = Complex::new(0.0, w);
    let mut m = DMatrix::<Complex<f64>>::zeros(n, n);
    let mut sk = Complex::new(1.0, 0.0);
    for ak in &system.coeffs {
        for ij in 0..n * n {
            m[(ij / n, ij % n)] += sk * ak[ij].eval(x);
        }
        sk *= s;
    }
    let sin = |i: usize| system.forcing_sin.get(i).copied().unwrap_or(0.0);
    let b = DVector::from_iterator(n, (0..n).map(|i| Complex::new(system.forcing[i], -sin(i))));
    m.lu().solve(&b)
}

#[test]
fn one_shot_solves_are_the_frozen_systems_bit_for_bit_and_agree_with_lu() {
    let mut compared = 0;
    for (name, system) in systems() {
        let n = system.dim();
        for kx in 0..7 {
            let x = 1e-5 * 3f64.powi(kx);
            let frozen = Frozen::new(&system, x);
            for kf in 0..40 {
                let w = 2.0 * std::f64::consts::PI * (0.5 + 0.77 * kf as f64 * (1.0 + kf as f64 * 0.01));
                let (g, g_frozen) = (level_function(&system, w, x), frozen.level(w, x));
                assert_eq!(g.to_bits(), g_frozen.to_bits(), "{name} (n {n}) at {w} rad/s, {x} m: G {g} vs {g_frozen}");
                let sel = &system.amplitude;
                let (h, h_frozen) = (receptance(&system, sel, w, x), frozen.receptance(sel, w));
                assert_eq!(
                    h.map(|c| (c.re.to_bits(), c.im.to_bits())),
                    h_frozen.map(|c| (c.re.to_bits(), c.im.to_bits()))
                );
                let (z, z_frozen) = (unit_response(&system, w, x), frozen.unit_response(w));
                assert_eq!(z, z_frozen, "{name} at {w} rad/s, {x} m");
                let (z, lu) = (z.expect("a damped system is regular"), by_lu(&system, w, x).unwrap());
                let scale = lu.iter().map(|c| c.norm()).fold(0.0, f64::max);
                let err = (&z - &lu).iter().map(|c| c.norm()).fold(0.0, f64::max);
                assert!(err <= 1e-9 * scale, "{name} (n {n}) at {w} rad/s, {x} m: {err:e} of {scale:e}");
                compared += 1;
            }
        }
    }
    assert!(compared >= 11 * 7 * 40, "{compared} solves compared");
}

/// The elimination as it was before its matrix was summed by real and imaginary parts apart and
/// its dead column dropped (issue 19): complex products of every nonzero coefficient, every
/// column of a pivot's row eliminated.
fn reference_elimination(system: &System, w: f64, x: f64) -> Option<Vec<Complex<f64>>> {
    let n = system.dim();
    let s = Complex::new(0.0, w);
    let mut m = vec![vec![Complex::new(0.0, 0.0); n + 1]; n];
    let mut sk = Complex::new(1.0, 0.0);
    for ak in &system.coeffs {
        for i in 0..n {
            for j in 0..n {
                let v = ak[i * n + j].eval(x);
                if v != 0.0 {
                    m[i][j] += sk * v;
                }
            }
        }
        sk *= s;
    }
    for (i, row) in m.iter_mut().enumerate() {
        let sin = system.forcing_sin.get(i).copied().unwrap_or(0.0);
        row[n] = Complex::new(system.forcing[i], if sin == 0.0 { 0.0 } else { -sin });
    }
    for c in 0..n {
        let p = (c..n).max_by(|&x, &y| m[x][c].norm_sqr().total_cmp(&m[y][c].norm_sqr())).unwrap();
        if m[p][c].norm_sqr() == 0.0 {
            return None;
        }
        m.swap(c, p);
        let inv = m[c][c].inv();
        for r in c + 1..n {
            let f = m[r][c] * inv;
            if f != Complex::new(0.0, 0.0) {
                for k in c..=n {
                    let v = m[c][k];
                    m[r][k] -= f * v;
                }
            }
        }
    }
    let mut z = vec![Complex::new(0.0, 0.0); n];
    for r in (0..n).rev() {
        let mut acc = m[r][n];
        for k in r + 1..n {
            acc -= m[r][k] * z[k];
        }
        z[r] = acc / m[r][r];
    }
    z.iter().all(|v| v.re.is_finite() && v.im.is_finite()).then_some(z)
}

#[test]
fn the_stack_elimination_gives_the_complex_eliminations_numbers_bit_for_bit() {
    let bits = |z: &[Complex<f64>]| z.iter().map(|c| (c.re.to_bits(), c.im.to_bits())).collect::<Vec<_>>();
    let mut compared = 0;
    for (name, system) in systems().into_iter().filter(|(_, s)| s.dim() <= 8) {
        for kx in 0..7 {
            let x = 1e-5 * 3f64.powi(kx);
            // The band, a static solve (w = 0) and frequencies whose powers overflow.
            let ws = (0..40).map(|kf| 2.0 * std::f64::consts::PI * (0.5 + 0.77 * kf as f64 * (1.0 + kf as f64 * 0.01)));
            for w in ws.chain([0.0, 1e-3, 1e80, 1e103, 1e160, 1e300]) {
                let old = reference_elimination(&system, w, x);
                let new = unit_response(&system, w, x);
                assert_eq!(
                    old.as_deref().map(bits),
                    new.as_ref().map(|z| bits(z.as_slice())),
                    "{name} at {w} rad/s, {x} m"
                );
                compared += 1;
            }
        }
    }
    assert!(compared >= 8 * 7 * 46, "{compared} solves compared");
}

/// A response's bits (signed zeros and NaN payloads told apart).
fn bits(z: &Option<DVector<Complex<f64>>>) -> Option<Vec<(u64, u64)>> {
    z.as_ref().map(|z| z.iter().map(|c| (c.re.to_bits(), c.im.to_bits())).collect())
}

/// The level function and the unit response of a [`LevelAt`] (coefficients kept for the last
/// two amplitudes, constants copied) are the one-shot ones, bit for bit.
#[test]
fn the_level_function_with_kept_amplitudes_is_the_one_shot_one_bit_for_bit() {
    use mountfrf::solve::linear::LevelAt;
    let mut compared = 0;
    for (name, system) in systems() {
        let at = LevelAt::new(&system);
        // Amplitudes met again, in a different order, the way the searches come back to them.
        let xs = [1e-4, 1e-4, 3e-4, 1e-4, 2e-3, 3e-4, 3e-4, 1e-4, 7e-3, 2e-3];
        for (k, &x) in xs.iter().enumerate() {
            for kf in 0..12 {
                let w = 2.0 * std::f64::consts::PI * (0.5 + 4.1 * kf as f64 + 0.37 * k as f64);
                let (g, kept) = (level_function(&system, w, x), at.level(w, x));
                assert_eq!(g.to_bits(), kept.to_bits(), "{name} at {w} rad/s, {x} m: {g} vs {kept}");
                let (z, z_kept) = (unit_response(&system, w, x), at.unit_response(w, x));
                assert_eq!(bits(&z), bits(&z_kept), "{name} at {w} rad/s, {x} m: unit response");
                compared += 1;
            }
        }
    }
    assert!(compared >= 11 * 10 * 12, "{compared} levels compared");
}

#[test]
fn kept_amplitudes_copy_constant_coefficients_as_horner_evaluates_them() {
    use mountfrf::solve::linear::LevelAt;
    // A signed-zero constant (Horner gives +0 at a positive amplitude, -0 + -0 at a negative
    // one), a zero amplitude, a subnormal, a huge one and no amplitude at all.
    let systems = [reference::duffing_like(2.0, -0.0, 4e4, 3e5), reference::duffing_like(2.0, 30.0, 4e4, 3e5)];
    let xs = [1e-3, -1e-3, 0.0, -0.0, 1e-310, 1e300, f64::INFINITY, f64::NAN, 2e-3];
    let mut compared = 0;
    for system in &systems {
        let at = LevelAt::new(system);
        for &x in &xs {
            for w in [3.0, 141.0, 400.0] {
                let (g, kept) = (level_function(system, w, x), at.level(w, x));
                assert!(
                    g.to_bits() == kept.to_bits() || g.is_nan() && kept.is_nan(),
                    "{w} rad/s, {x} m: {g} vs {kept}"
                );
                let (z, z_kept) = (unit_response(system, w, x), at.unit_response(w, x));
                assert_eq!(bits(&z), bits(&z_kept), "{w} rad/s, {x} m: unit response");
                compared += 1;
            }
        }
    }
    assert_eq!(compared, 2 * 9 * 3);
}
