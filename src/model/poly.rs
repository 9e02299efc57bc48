//! Real polynomials in one variable (the excitation amplitude `X`), their arithmetic, and
//! least-squares fits with the correlation coefficient `r` the paper reports (Tables 2 and 4).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// `p(x) = sum_i coeffs[i] x^i`, lowest power first.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Poly {
    pub coeffs: Vec<f64>,
}

impl Poly {
    pub fn new(coeffs: Vec<f64>) -> Self {
        let mut p = Poly { coeffs };
        p.trim();
        p
    }

    pub fn constant(c: f64) -> Self {
        Poly { coeffs: vec![c] }
    }

    pub fn zero() -> Self {
        Poly { coeffs: vec![0.0] }
    }

    fn trim(&mut self) {
        while self.coeffs.len() > 1 && *self.coeffs.last().unwrap() == 0.0 {
            self.coeffs.pop();
        }
        if self.coeffs.is_empty() {
            self.coeffs.push(0.0);
        }
    }

    pub fn degree(&self) -> usize {
        self.coeffs.len() - 1
    }

    pub fn is_zero(&self) -> bool {
        self.coeffs.iter().all(|&c| c == 0.0)
    }

    /// Horner evaluation.
    pub fn eval(&self, x: f64) -> f64 {
        self.coeffs.iter().rev().fold(0.0, |acc, &c| acc * x + c)
    }

    /// Value and first derivative at `x` in one pass.
    pub fn eval_with_derivative(&self, x: f64) -> (f64, f64) {
        let mut p = 0.0;
        let mut dp = 0.0;
        for &c in self.coeffs.iter().rev() {
            dp = dp * x + p;
            p = p * x + c;
        }
        (p, dp)
    }

    pub fn derivative(&self) -> Poly {
        if self.coeffs.len() <= 1 {
            return Poly::zero();
        }
        Poly::new(self.coeffs.iter().enumerate().skip(1).map(|(i, &c)| c * i as f64).collect())
    }

    pub fn add(&self, other: &Poly) -> Poly {
        let n = self.coeffs.len().max(other.coeffs.len());
        Poly::new((0..n).map(|i| self.coeffs.get(i).unwrap_or(&0.0) + other.coeffs.get(i).unwrap_or(&0.0)).collect())
    }

    pub fn mul(&self, other: &Poly) -> Poly {
        let mut out = vec![0.0; self.coeffs.len() + other.coeffs.len() - 1];
        for (i, &a) in self.coeffs.iter().enumerate() {
            for (j, &b) in other.coeffs.iter().enumerate() {
                out[i + j] += a * b;
            }
        }
        Poly::new(out)
    }

    pub fn scale(&self, factor: f64) -> Poly {
        Poly::new(self.coeffs.iter().map(|c| c * factor).collect())
    }

    /// The polynomial `q(y) = value_scale * p(y / arg_scale)`: the same curve in other units
    /// (for example `p` in N/mm of mm and `q` in N/m of m: `value_scale = 1e3, arg_scale = 1e3`).
    pub fn rescaled(&self, value_scale: f64, arg_scale: f64) -> Poly {
        Poly::new(self.coeffs.iter().enumerate().map(|(i, &c)| value_scale * c / arg_scale.powi(i as i32)).collect())
    }

    /// The point nearest `lo` on the way to `hi` (either direction) where `p(x) <= 0`, if any
    /// (scanned in 2000 steps, then bisected).
    pub fn first_nonpositive(&self, lo: f64, hi: f64) -> Option<f64> {
        if self.eval(lo) <= 0.0 {
            return Some(lo);
        }
        let n = 2000;
        let mut a = lo;
        for i in 1..=n {
            let b = lo + (hi - lo) * i as f64 / n as f64;
            if self.eval(b) <= 0.0 {
                let (mut l, mut r) = (a, b);
                for _ in 0..100 {
                    let m = 0.5 * (l + r);
                    if self.eval(m) <= 0.0 {
                        r = m;
                    } else {
                        l = m;
                    }
                }
                return Some(r);
            }
            a = b;
        }
        None
    }
}

/// A least-squares polynomial fit and its quality.
#[derive(Clone, Debug, Serialize)]
pub struct PolyFit {
    pub poly: Poly,
    /// Correlation coefficient `r = sqrt(1 - SSE/SST)` (for order 1 it is |Pearson r|).
    pub r: f64,
    /// Root-mean-square residual, in the data's unit.
    pub rms_residual: f64,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FitError {
    #[error("a polynomial of order {order} needs at least {} points, got {points}", order + 1)]
    TooFewPoints { order: usize, points: usize },
    #[error("x and y have different lengths ({x} and {y})")]
    LengthMismatch { x: usize, y: usize },
    #[error("the points do not determine a polynomial of order {order} (repeated x values?)")]
    Singular { order: usize },
    #[error("value {value} at index {index} is not finite")]
    NotFinite { index: usize, value: f64 },
}

/// Least-squares fit of `y ~ sum_i a_i x^i`, `i = 0..=order`, solved by QR of the Vandermonde
/// matrix (the normal equations lose digits at order 4).
pub fn polyfit(x: &[f64], y: &[f64], order: usize) -> Result<PolyFit, FitError> {
    if x.len() != y.len() {
        return Err(FitError::LengthMismatch { x: x.len(), y: y.len() });
    }
    for (index, &value) in x.iter().chain(y.iter()).enumerate() {
        if !value.is_finite() {
            return Err(FitError::NotFinite { index: index % x.len().max(1), value });
        }
    }
    if x.len() < order + 1 {
        return Err(FitError::TooFewPoints { order, points: x.len() });
    }
    let m = x.len();
    let v = DMatrix::from_fn(m, order + 1, |i, j| x[i].powi(j as i32));
    let rhs = DVector::from_column_slice(y);
    let qr = v.clone().qr();
    let qty = qr.q().transpose() * &rhs;
    let r_mat = qr.r();
    let coeffs = r_mat.solve_upper_triangular(&qty).ok_or(FitError::Singular { order })?;
    if coeffs.iter().any(|c| !c.is_finite()) {
        return Err(FitError::Singular { order });
    }
    let poly = Poly { coeffs: coeffs.iter().copied().collect() };
    let mean = y.iter().sum::<f64>() / m as f64;
    let sst: f64 = y.iter().map(|v| (v - mean).powi(2)).sum();
    let sse: f64 = x.iter().zip(y).map(|(&xi, &yi)| (yi - poly.eval(xi)).powi(2)).sum();
    let r = if sst > 0.0 { (1.0 - sse / sst).max(0.0).sqrt() } else { 1.0 };
    Ok(PolyFit { poly, r, rms_residual: (sse / m as f64).sqrt() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arithmetic_and_derivative() {
        let p = Poly::new(vec![1.0, -2.0, 3.0]);
        let q = Poly::new(vec![0.5, 4.0]);
        let x = 0.7;
        assert!((p.mul(&q).eval(x) - p.eval(x) * q.eval(x)).abs() < 1e-12);
        assert!((p.add(&q).eval(x) - p.eval(x) - q.eval(x)).abs() < 1e-12);
        let (v, d) = p.eval_with_derivative(x);
        assert!((v - p.eval(x)).abs() < 1e-14);
        assert!((d - p.derivative().eval(x)).abs() < 1e-12);
        assert!((d - (-2.0 + 6.0 * x)).abs() < 1e-12);
    }

    #[test]
    fn rescaling_preserves_the_curve() {
        let p = Poly::new(vec![888.6, -648.4, 256.9, -37.5]);
        let q = p.rescaled(1e3, 1e-3);
        for x_mm in [0.3, 1.0, 2.7] {
            assert!((q.eval(x_mm * 1e-3) - 1e3 * p.eval(x_mm)).abs() < 1e-6);
        }
    }

    #[test]
    fn exact_fit_recovers_coefficients() {
        let p = Poly::new(vec![2.0, -1.0, 0.5]);
        let x: Vec<f64> = (0..6).map(|i| i as f64 * 0.5).collect();
        let y: Vec<f64> = x.iter().map(|&v| p.eval(v)).collect();
        let fit = polyfit(&x, &y, 2).unwrap();
        for (a, b) in fit.poly.coeffs.iter().zip(&p.coeffs) {
            assert!((a - b).abs() < 1e-10);
        }
        assert!((fit.r - 1.0).abs() < 1e-12);
    }

    #[test]
    fn too_few_points_is_an_error() {
        assert_eq!(polyfit(&[1.0, 2.0], &[1.0, 2.0], 2).unwrap_err(), FitError::TooFewPoints { order: 2, points: 2 });
    }

    #[test]
    fn first_nonpositive_finds_the_root() {
        let p = Poly::new(vec![1.0, -1.0]);
        let r = p.first_nonpositive(0.0, 3.0).unwrap();
        assert!((r - 1.0).abs() < 1e-9);
        assert!(Poly::constant(1.0).first_nonpositive(0.0, 3.0).is_none());
    }
}
