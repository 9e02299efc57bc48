//! Quasi-linear mount models: the inertia-track mount of Eq. (9) and the free-decoupler mount
//! of Eq. (27), with parameters that are polynomials in the peak-to-peak amplitude `X`, and
//! their expansion into `K(s, X) = N(s, X) / D(s, X)` (Eqs. 13 and 28). Ad hoc linear models
//! (Kelvin-Voigt, spectral `K(w)`) are transfers too, so every system takes any of them.
//!
//! Internally SI: parameters in N/m, N s/m, kg, of `X` in metres p-p. Tables (N/mm, mm) are
//! converted once, in [`QuasiLinearMount::from_table`].

use crate::model::poly::{polyfit, FitError, Poly, PolyFit};
use crate::model::table::{MountKind, MountTable};
use nalgebra::Complex;
use serde::Serialize;

/// Names of the parameters in the paper's notation, in table order.
pub const PARAMETER_NAMES: [&str; 6] = ["k_r", "c_r", "k_u", "c_ie", "m_ie", "c_de"];

/// Mount parameters as polynomials in `X` (SI). `c_de` is present for the free decoupler only.
#[derive(Clone, Debug, Serialize)]
pub struct ParameterPolys {
    pub k_r: Poly,
    pub c_r: Poly,
    pub k_u: Poly,
    pub c_ie: Poly,
    pub m_ie: Poly,
    pub c_de: Option<Poly>,
}

impl ParameterPolys {
    pub fn named(&self) -> Vec<(&'static str, &Poly)> {
        let mut v = vec![
            ("k_r", &self.k_r),
            ("c_r", &self.c_r),
            ("k_u", &self.k_u),
            ("c_ie", &self.c_ie),
            ("m_ie", &self.m_ie),
        ];
        if let Some(c_de) = &self.c_de {
            v.push(("c_de", c_de));
        }
        v
    }
}

/// One fitted parameter: the fit in table units (for reports) and the SI polynomial.
#[derive(Clone, Debug, Serialize)]
pub struct ParameterFit {
    pub name: &'static str,
    /// Table unit of the parameter (`N/mm`, `N s/m`, `kg`).
    pub unit: &'static str,
    /// Fit in table units, of `X` in mm p-p; `None` where the average is used.
    pub fit: Option<PolyFit>,
    /// Average over the table's amplitudes, in table units.
    pub average: f64,
}

/// `K(s, X) = N(s, X) / D(s, X)` with `N = sum_k num[k] s^k`, `D = sum_k den[k] s^k`, every
/// coefficient a polynomial in `X` (SI).
#[derive(Clone, Debug, Serialize)]
pub struct Transfer {
    pub num: Vec<Poly>,
    pub den: Vec<Poly>,
}

impl Transfer {
    pub fn eval(&self, s: Complex<f64>, x_pp_m: f64) -> Complex<f64> {
        let horner = |c: &[Poly]| c.iter().rev().fold(Complex::new(0.0, 0.0), |acc, p| acc * s + p.eval(x_pp_m));
        horner(&self.num) / horner(&self.den)
    }

    /// Kelvin-Voigt element `k + c s` (N/m, N s/m), amplitude-independent.
    pub fn kelvin_voigt(k: f64, c: f64) -> Transfer {
        Transfer { num: vec![Poly::constant(k), Poly::constant(c)], den: vec![Poly::constant(1.0)] }
    }

    /// The same transfer with every coefficient frozen at one amplitude (spectral `K(w)`).
    pub fn frozen_at(&self, x_pp_m: f64) -> Transfer {
        let f = |c: &[Poly]| c.iter().map(|p| Poly::constant(p.eval(x_pp_m))).collect();
        Transfer { num: f(&self.num), den: f(&self.den) }
    }

    /// Whether any coefficient depends on `X`.
    pub fn is_amplitude_dependent(&self) -> bool {
        self.num.iter().chain(&self.den).any(|p| p.degree() > 0)
    }
}

/// A quantity that must stay positive for the model to be physical (for example `k_u(X) > 0`).
#[derive(Clone, Debug, Serialize)]
pub struct Constraint {
    pub name: String,
    pub poly: Poly,
    /// The mount (index into `System::mounts`) whose amplitude the polynomial takes.
    pub mount: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum MountError {
    #[error("{source_name}: fitting `{parameter}` with order {order}: {error}")]
    Fit { source_name: String, parameter: &'static str, order: usize, error: FitError },
    #[error("{source_name}: polynomial order {order} needs at least {} amplitudes, the table has {points}: lower `order` to at most {}", order + 1, points.saturating_sub(1))]
    OrderTooHigh { source_name: String, order: usize, points: usize },
    #[error("polynomial order must be at least 1 (got 0): a constant k_u is the linear model")]
    OrderZero,
}

/// A quasi-linear hydraulic mount with amplitude-dependent parameters.
#[derive(Clone, Debug, Serialize)]
pub struct QuasiLinearMount {
    pub kind: MountKind,
    pub order: usize,
    pub params: ParameterPolys,
    pub fits: Vec<ParameterFit>,
    /// Amplitude range of the data the fits came from, m p-p.
    pub data_range_pp_m: (f64, f64),
}

fn unit_and_si_factor(name: &str) -> (&'static str, f64) {
    match name {
        "k_r" | "k_u" => ("N/mm", 1e3),
        "m_ie" => ("kg", 1.0),
        _ => ("N s/m", 1.0),
    }
}

impl QuasiLinearMount {
    /// Builds the model the paper uses from a table: for the inertia track, `k_u(X)` fitted with
    /// order `order` and the averages of the other parameters; for the free decoupler, every
    /// parameter fitted with order `order`.
    pub fn from_table(table: &MountTable, order: usize, source_name: &str) -> Result<Self, MountError> {
        if order == 0 {
            return Err(MountError::OrderZero);
        }
        let points = table.x_pp_mm.len();
        if points < order + 1 {
            return Err(MountError::OrderTooHigh { source_name: source_name.into(), order, points });
        }
        let columns = [
            ("k_r", &table.k_r_n_per_mm),
            ("c_r", &table.c_r_n_s_per_m),
            ("k_u", &table.k_u_n_per_mm),
            ("c_ie", &table.c_ie_n_s_per_m),
            ("m_ie", &table.m_ie_kg),
        ];
        let mut fits = Vec::new();
        let mut polys = Vec::new();
        let fit_all = table.mount == MountKind::FreeDecoupler;
        let mut fit_one = |name: &'static str, values: &[f64], fitted: bool| -> Result<Poly, MountError> {
            let (unit, si) = unit_and_si_factor(name);
            let average = values.iter().sum::<f64>() / values.len() as f64;
            let (fit, poly_table_units) = if fitted {
                let f = polyfit(&table.x_pp_mm, values, order).map_err(|error| MountError::Fit {
                    source_name: source_name.into(),
                    parameter: name,
                    order,
                    error,
                })?;
                let p = f.poly.clone();
                (Some(f), p)
            } else {
                (None, Poly::constant(average))
            };
            fits.push(ParameterFit { name, unit, fit, average });
            // value: table unit -> SI; argument: mm -> m.
            Ok(poly_table_units.rescaled(si, 1e-3))
        };
        for (name, values) in columns {
            polys.push(fit_one(name, values, fit_all || name == "k_u")?);
        }
        let c_de = match &table.c_de_n_s_per_m {
            Some(values) => Some(fit_one("c_de", values, true)?),
            None => None,
        };
        let mut it = polys.into_iter();
        let params = ParameterPolys {
            k_r: it.next().unwrap(),
            c_r: it.next().unwrap(),
            k_u: it.next().unwrap(),
            c_ie: it.next().unwrap(),
            m_ie: it.next().unwrap(),
            c_de,
        };
        let lo = table.x_pp_mm.iter().cloned().fold(f64::INFINITY, f64::min) * 1e-3;
        let hi = table.x_pp_mm.iter().cloned().fold(f64::NEG_INFINITY, f64::max) * 1e-3;
        Ok(QuasiLinearMount { kind: table.mount, order, params, fits, data_range_pp_m: (lo, hi) })
    }

    /// `N(s, X)` and `D(s, X)` in powers of `s`: Eq. (13) for the inertia track
    /// (`lambda = m_ie c_r`, `mu`, `gamma`, `kappa = k_u k_r` over `m_ie s^2 + c_ie s + k_u`)
    /// and Eq. (28) for the free decoupler (`lambda21 ... kappa22`).
    pub fn transfer(&self) -> Transfer {
        let p = &self.params;
        let (k_r, c_r, k_u, c_ie, m_ie) = (&p.k_r, &p.c_r, &p.k_u, &p.c_ie, &p.m_ie);
        match &p.c_de {
            None => {
                let lambda = m_ie.mul(c_r);
                let mu = m_ie.mul(k_r).add(&c_r.mul(c_ie)).add(&m_ie.mul(k_u));
                let gamma = k_r.mul(c_ie).add(&k_u.mul(c_r)).add(&k_u.mul(c_ie));
                let kappa = k_u.mul(k_r);
                Transfer { num: vec![kappa, gamma, mu, lambda], den: vec![k_u.clone(), c_ie.clone(), m_ie.clone()] }
            }
            Some(c_de) => {
                let lambda21 = m_ie.mul(c_de).mul(c_r);
                let mu21 =
                    c_r.mul(c_ie).mul(c_de).add(&m_ie.mul(&k_r.mul(c_de).add(&k_u.mul(c_r)).add(&k_u.mul(c_de))));
                let mu22 = m_ie.mul(c_de);
                let gamma21 = k_u
                    .mul(c_r)
                    .mul(&c_ie.add(c_de))
                    .add(&c_ie.mul(c_de).mul(&k_r.add(k_u)))
                    .add(&k_r.mul(k_u).mul(m_ie));
                let gamma22 = c_ie.mul(c_de).add(&k_u.mul(m_ie));
                let kappa21 = k_r.mul(k_u).mul(&c_ie.add(c_de));
                let kappa22 = k_u.mul(&c_ie.add(c_de));
                Transfer { num: vec![kappa21, gamma21, mu21, lambda21], den: vec![kappa22, gamma22, mu22] }
            }
        }
    }

    /// `K(s, X)` straight from Eq. (9) or Eq. (27), not through `N/D` (the tests compare both).
    pub fn stiffness(&self, s: Complex<f64>, x_pp_m: f64) -> Complex<f64> {
        let p = &self.params;
        let (k_r, c_r, k_u, c_ie, m_ie) =
            (p.k_r.eval(x_pp_m), p.c_r.eval(x_pp_m), p.k_u.eval(x_pp_m), p.c_ie.eval(x_pp_m), p.m_ie.eval(x_pp_m));
        let track = m_ie * s * s + c_ie * s;
        match &p.c_de {
            None => k_r + c_r * s + k_u * track / (track + k_u),
            Some(c_de) => {
                let c_de = c_de.eval(x_pp_m);
                k_r + c_r * s
                    + k_u * c_de * track / (m_ie * c_de * s * s + (c_ie * c_de + k_u * m_ie) * s + k_u * (c_ie + c_de))
            }
        }
    }

    /// Every parameter must stay positive; these are the checks a sweep applies at each point.
    pub fn constraints(&self) -> Vec<Constraint> {
        self.params
            .named()
            .into_iter()
            .filter(|(_, p)| p.degree() > 0 || p.eval(0.0) <= 0.0)
            .map(|(name, p)| Constraint { name: format!("{name}(X)"), poly: p.clone(), mount: 0 })
            .collect()
    }

    /// Parameter values at one amplitude in table units (N/mm, N s/m, kg), paper order.
    pub fn parameters_at(&self, x_pp_m: f64) -> Vec<(&'static str, f64, &'static str)> {
        self.params
            .named()
            .into_iter()
            .map(|(name, p)| {
                let (unit, si) = unit_and_si_factor(name);
                (name, p.eval(x_pp_m) / si, unit)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::table::paper_table;

    #[test]
    fn expansion_equals_the_model() {
        for kind in [MountKind::InertiaTrack, MountKind::FreeDecoupler] {
            for order in 1..=3 {
                let m = QuasiLinearMount::from_table(&paper_table(kind), order, "t").unwrap();
                let t = m.transfer();
                for &x_mm in &[0.3, 1.0, 1.7, 3.0] {
                    for &f in &[0.5, 7.0, 19.0, 50.0] {
                        let s = Complex::new(0.0, 2.0 * std::f64::consts::PI * f);
                        let a = t.eval(s, x_mm * 1e-3);
                        let b = m.stiffness(s, x_mm * 1e-3);
                        assert!((a - b).norm() < 1e-10 * b.norm(), "{kind:?} n={order} X={x_mm} f={f}: {a} vs {b}");
                    }
                }
            }
        }
    }

    #[test]
    fn static_stiffness_is_k_r() {
        // At s = 0 the fluid path carries no force: K(0, X) = k_r.
        let m = QuasiLinearMount::from_table(&paper_table(MountKind::InertiaTrack), 3, "t").unwrap();
        let k0 = m.transfer().eval(Complex::new(0.0, 0.0), 1e-3);
        assert!((k0.re - m.params.k_r.eval(1e-3)).abs() < 1e-6 && k0.im.abs() < 1e-9);
    }

    #[test]
    fn order_too_high_names_the_limit() {
        let err = QuasiLinearMount::from_table(&paper_table(MountKind::FreeDecoupler), 5, "fd.toml").unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("fd.toml") && msg.contains("at most 4"), "{msg}");
    }
}
