//! The level-set grid's nodes (the rows the amplitude does not enter eliminated once per
//! frequency, then each node's own row) against an accurate reference, beside the whole solve:
//! the response of the same assembled matrix refined once with its residual summed in
//! double-double, on the paper's systems over their grids.

use mountfrf::model::reference;
use mountfrf::model::system::System;
use mountfrf::solve::linear::{grid_level, receptance};
use nalgebra::{Complex, DMatrix, DVector};

type C = Complex<f64>;

/// `a * b` as a double-double (`hi + lo` exactly).
fn two_prod(a: f64, b: f64) -> (f64, f64) {
    let p = a * b;
    (p, a.mul_add(b, -p))
}

/// `a + b` exactly as `hi + lo`.
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// A sum of products kept as double-double.
#[derive(Clone, Copy, Default)]
struct Dd(f64, f64);

impl Dd {
    fn add(self, v: (f64, f64)) -> Dd {
        let (s, e) = two_sum(self.0, v.0);
        let (s, e2) = two_sum(s, e + self.1 + v.1);
        Dd(s, e2)
    }
    fn value(self) -> f64 {
        self.0 + self.1
    }
}

/// The assembled matrix `sum_k (i w)^k A_k(X)`, the same sums the solvers form (each `s^k` real
/// or imaginary: its nonzero part times each value, summed from +0 by increasing `k`).
fn matrix(system: &System, w: f64, x: f64) -> DMatrix<C> {
    let n = system.dim();
    let mut m = DMatrix::<C>::zeros(n, n);
    let s = C::new(0.0, w);
    let mut sk = C::new(1.0, 0.0);
    let mut parts = Vec::new();
    for _ in &system.coeffs {
        parts.push(sk);
        sk *= s;
    }
    for i in 0..n {
        for j in 0..n {
            let (mut re, mut im) = (0.0, 0.0);
            for (k, ak) in system.coeffs.iter().enumerate() {
                let v = ak[i * n + j].eval(x);
                if k % 2 == 0 {
                    re += parts[k].re * v;
                } else {
                    im += parts[k].im * v;
                }
            }
            m[(i, j)] = C::new(re, im);
        }
    }
    m
}

/// `b . z` for the matrix of [`matrix`], to far better than double precision where the matrix
/// is not near singular: LU, then one refinement with the residual in double-double.
fn accurate_receptance(system: &System, w: f64, x: f64) -> Option<(f64, f64)> {
    let n = system.dim();
    let m = matrix(system, w, x);
    let f = DVector::from_iterator(n, (0..n).map(|i| C::new(system.forcing[i], 0.0)));
    let lu = m.clone().lu();
    let z = lu.solve(&f)?;
    let mut r = DVector::<C>::zeros(n);
    for i in 0..n {
        let (mut re, mut im) = (Dd(f[i].re, 0.0), Dd(f[i].im, 0.0));
        for j in 0..n {
            let (a, v) = (m[(i, j)], z[j]);
            let (p, q) = two_prod(a.re, v.re);
            re = re.add((-p, -q));
            let (p, q) = two_prod(a.im, v.im);
            re = re.add((p, q));
            let (p, q) = two_prod(a.re, v.im);
            im = im.add((-p, -q));
            let (p, q) = two_prod(a.im, v.re);
            im = im.add((-p, -q));
        }
        r[i] = C::new(re.value(), im.value());
    }
    let d = lu.solve(&r)?;
    // b . (z + d) with the correction added last.
    let (mut re, mut im) = (Dd::default(), Dd::default());
    for j in 0..n {
        let b = system.amplitude[j];
        re = re.add(two_prod(b, z[j].re)).add(two_prod(b, d[j].re));
        im = im.add(two_prod(b, z[j].im)).add(two_prod(b, d[j].im));
    }
    Some((re.value(), im.value()))
}

#[test]
fn the_grids_nodes_are_as_accurate_as_the_whole_solve() {
    let (mut worst_split, mut worst_whole, mut sum_split, mut sum_whole, mut count) = (0.0f64, 0.0f64, 0.0, 0.0, 0);
    let cases = reference::paper_cases();
    let nodes = cases.len() * 30 * 400;
    for case in cases {
        let system = &case.system;
        for kx in 0..30 {
            let x = 1e-6 * (8e3f64).powf(kx as f64 / 29.0);
            for kf in 0..400 {
                let w = 2.0 * std::f64::consts::PI * (0.5 + 49.5 * kf as f64 / 399.0);
                let Some((re, im)) = accurate_receptance(system, w, x) else { continue };
                let g_ref = 0.5 * x / re.hypot(im);
                let g_split = grid_level(system, w, x);
                let g_whole = 0.5 * x / receptance(system, &system.amplitude, w, x).unwrap().norm();
                let (e_split, e_whole) = ((g_split - g_ref).abs() / g_ref, (g_whole - g_ref).abs() / g_ref);
                worst_split = worst_split.max(e_split);
                worst_whole = worst_whole.max(e_whole);
                sum_split += e_split;
                sum_whole += e_whole;
                count += 1;
            }
        }
    }
    eprintln!(
        "{count} nodes: eliminated worst {worst_split:e} mean {:e}; whole worst {worst_whole:e} mean {:e}",
        sum_split / count as f64,
        sum_whole / count as f64
    );
    assert_eq!(count, nodes, "every node regular");
    // The worst node (near a resonance, where both lose digits to the matrix's condition) and
    // the typical one (an ulp or two) within twice the whole solve's.
    assert!(worst_split <= 2.0 * worst_whole, "worst {worst_split:e} vs {worst_whole:e}");
    assert!(sum_split <= 2.0 * sum_whole, "mean {:e} vs {:e}", sum_split / count as f64, sum_whole / count as f64);
}
