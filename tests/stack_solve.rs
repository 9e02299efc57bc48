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
