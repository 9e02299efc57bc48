//! The estimate: the fit at every amplitude with its uncertainties and warnings, then each
//! parameter as a polynomial in `X`.

use super::*;

/// The fit at one amplitude, in table units (N/mm, N s/m, kg).
#[derive(Clone, Debug, Serialize)]
pub struct AmplitudeEstimate {
    pub x_pp_mm: f64,
    /// Number of (complex) points fitted.
    pub points: usize,
    #[serde(flatten)]
    pub values: ParamSet<f64>,
    /// Standard errors from `s^2 (J^T J)^-1` at the optimum (`None` if `J` is singular).
    pub std_error: ParamSet<Option<f64>>,
    /// 95 % intervals `[low, high]`, symmetric in `ln p` (so both ends are positive).
    pub ci95: ParamSet<Option<[f64; 2]>>,
    /// `s^2 (J^T J)^-1`: the covariance of the logarithms of the parameters, in
    /// [`ESTIMATED_PARAMETERS`] order (`None` if `J` is singular).
    pub ln_covariance: Option<Vec<Vec<f64>>>,
    /// `sqrt(mean |K_model - K_measured|^2 / |K_measured|^2)`.
    pub rms_relative_residual: f64,
    pub max_relative_residual: f64,
    /// Lag-1 correlation of the complex residuals over frequency: near 0 for noise, near 1 where
    /// the model misses the spectrum's shape.
    pub residual_correlation: f64,
    /// Levenberg-Marquardt iterations over all starts, the number of starts, and whether the
    /// best start converged.
    pub iterations: usize,
    pub starts: usize,
    pub converged: bool,
}

/// A parameter's polynomial in `X` (mm p-p), in the parameter's table unit.
#[derive(Clone, Debug, Serialize)]
pub struct PolynomialFitSummary {
    pub unit: &'static str,
    /// `a_0, a_1, ...`, lowest power first (as in Table 2).
    pub coefficients: Vec<f64>,
    /// Correlation coefficient as in Tables 2 and 4.
    pub r: f64,
    pub rms_residual: f64,
}

/// Everything [`estimate`] finds; its JSON is the summary a script reads.
#[derive(Clone, Debug, Serialize)]
pub struct Estimate {
    pub mount: MountKind,
    pub source: String,
    pub order: usize,
    pub units: ParamSet<&'static str>,
    pub amplitudes: Vec<AmplitudeEstimate>,
    pub polynomial_fits: ParamSet<PolynomialFitSummary>,
    pub warnings: Vec<String>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum EstimateError {
    #[error("{source_name}: line {line}, column {column} (`{name}`): X = {x_pp_mm} mm p-p has {points} points, but the {mount} model has {parameters} parameters: give at least {parameters} frequencies at each amplitude")]
    TooFewPoints {
        source_name: String,
        line: usize,
        column: usize,
        name: String,
        x_pp_mm: f64,
        points: usize,
        mount: &'static str,
        parameters: usize,
    },
    #[error("polynomial order must be at least 1 (got 0)")]
    OrderZero,
    #[error("{source_name}: a polynomial of order {order} in X needs at least {} amplitudes, the spectra have {amplitudes}: lower the order to at most {}", order + 1, amplitudes.saturating_sub(1))]
    OrderTooHigh { source_name: String, order: usize, amplitudes: usize },
    #[error("{source_name}: fitting `{parameter}` as a polynomial of order {order} in X: {error}")]
    Polynomial { source_name: String, parameter: &'static str, order: usize, error: FitError },
}

/// Fits the quasi-linear model of `kind` at every amplitude of `spectra`, then each parameter
/// as a polynomial of order `order` in `X`.
pub fn estimate(spectra: &Spectra, kind: MountKind, order: usize) -> Result<Estimate, EstimateError> {
    if order == 0 {
        return Err(EstimateError::OrderZero);
    }
    let np = parameter_count(kind);
    let groups = spectra.by_amplitude();
    check_estimable(spectra, &groups, kind, order)?;
    let names = &ESTIMATED_PARAMETERS[..np];
    let mut warnings = Vec::new();
    let amplitudes: Vec<AmplitudeEstimate> =
        groups.iter().map(|g| estimate_amplitude(kind, g, names, &mut warnings)).collect();
    let fits = polynomial_fits(spectra, &amplitudes, names, order, &mut warnings)?;
    let units = ParamSet::from_vec(names.iter().map(|n| table_unit(n).0).collect());
    Ok(Estimate {
        mount: kind,
        source: spectra.source.clone(),
        order,
        units,
        amplitudes,
        polynomial_fits: ParamSet::from_vec(fits),
        warnings,
    })
}

/// Enough points at every amplitude for the parameters of `kind`, and enough amplitudes for a
/// polynomial of order `order`.
fn check_estimable(
    spectra: &Spectra,
    groups: &[AmplitudeSpectrum],
    kind: MountKind,
    order: usize,
) -> Result<(), EstimateError> {
    let np = parameter_count(kind);
    for g in groups {
        if g.points.len() < np {
            return Err(EstimateError::TooFewPoints {
                source_name: spectra.source.clone(),
                line: g.first_line,
                column: spectra.amplitude_column.0,
                name: spectra.amplitude_column.1.clone(),
                x_pp_mm: g.x_pp_mm,
                points: g.points.len(),
                mount: kind.label(),
                parameters: np,
            });
        }
    }
    if groups.len() < order + 1 {
        return Err(EstimateError::OrderTooHigh {
            source_name: spectra.source.clone(),
            order,
            amplitudes: groups.len(),
        });
    }
    Ok(())
}

/// A parameter value in table units (`i`th of `names`) from SI.
fn to_table_units(names: &[&'static str], i: usize, v: f64) -> f64 {
    v / table_unit(names[i]).1
}

/// The fit at one amplitude with its uncertainties; what looks doubtful goes to `warnings`.
fn estimate_amplitude(
    kind: MountKind,
    g: &AmplitudeSpectrum,
    names: &[&'static str],
    warnings: &mut Vec<String>,
) -> AmplitudeEstimate {
    let np = names.len();
    let data: Vec<Measured> = g
        .points
        .iter()
        .map(|p| {
            let k = p.k_n_per_mm() * 1e3;
            Measured { s: s_of(p.freq_hz), k, weight: 1.0 / k.norm() }
        })
        .collect();
    let fit = fit_one_amplitude(kind, &data);
    let (r, j) = residuals(&data, &fit.p, true);
    let j = j.unwrap();
    let rel: Vec<f64> = (0..data.len()).map(|i| r[2 * i].hypot(r[2 * i + 1])).collect();
    let rms = (rel.iter().map(|e| e * e).sum::<f64>() / rel.len() as f64).sqrt();
    let max = rel.iter().cloned().fold(0.0, f64::max);
    let dof = 2 * data.len() - np;
    let (std_error, ci95) = uncertainties(&fit, &j, dof, g.x_pp_mm, names, warnings);
    let s2 = fit.cost / dof as f64;
    let ln_covariance = (j.transpose() * &j)
        .try_inverse()
        .map(|c| (0..np).map(|r| (0..np).map(|k| s2 * c[(r, k)]).collect()).collect::<Vec<Vec<f64>>>())
        .filter(|c: &Vec<Vec<f64>>| c.iter().flatten().all(|v| v.is_finite()));
    if !fit.converged {
        warnings.push(format!(
            "X = {} mm p-p: Levenberg-Marquardt stopped after {} iterations without converging",
            g.x_pp_mm, fit.iterations
        ));
    }
    let correlation = residual_correlation(&r, data.len());
    if rms > 1e-6 && correlation > 0.5 {
        warnings.push(format!(
            "X = {} mm p-p: the residuals follow a pattern over frequency (lag-1 correlation {:.2}, rms {:.2} %): the {} model does not describe these data; check the mount type",
            g.x_pp_mm,
            correlation,
            100.0 * rms,
            kind.label()
        ));
    } else if rms > 0.15 {
        warnings.push(format!("X = {} mm p-p: the fit misses the data by {:.1} % rms", g.x_pp_mm, 100.0 * rms));
    }
    AmplitudeEstimate {
        x_pp_mm: g.x_pp_mm,
        points: data.len(),
        values: ParamSet::from_vec((0..np).map(|i| to_table_units(names, i, fit.p[i])).collect()),
        std_error: ParamSet::from_vec(std_error),
        ci95: ParamSet::from_vec(ci95),
        ln_covariance,
        rms_relative_residual: rms,
        max_relative_residual: max,
        residual_correlation: correlation,
        iterations: fit.iterations,
        starts: fit.starts,
        converged: fit.converged,
    }
}

/// Standard errors and 95 % intervals, table units, of the parameters (`names`) of a fit at
/// amplitude `x_pp_mm` with Jacobian `j` and `dof` degrees of freedom; the parameters the data
/// barely determine go to `warnings`.
fn uncertainties(
    fit: &AmplitudeFit,
    j: &DMatrix<f64>,
    dof: usize,
    x_pp_mm: f64,
    names: &[&'static str],
    warnings: &mut Vec<String>,
) -> (Vec<Option<f64>>, Vec<Option<[f64; 2]>>) {
    let s2 = fit.cost / dof as f64;
    let cov = (j.transpose() * j).try_inverse();
    let t = t95(dof);
    let mut std_error = Vec::new();
    let mut ci95 = Vec::new();
    for i in 0..names.len() {
        let value = to_table_units(names, i, fit.p[i]);
        let sigma_ln = cov.as_ref().map(|c| (s2 * c[(i, i)]).sqrt()).filter(|s| s.is_finite());
        std_error.push(sigma_ln.map(|s| value * s));
        ci95.push(sigma_ln.map(|s| [value * (-t * s).exp(), value * (t * s).exp()]));
        if let Some(s) = sigma_ln {
            if s > 0.25 {
                warnings.push(format!(
                    "X = {} mm p-p: `{}` is poorly determined by the data (standard error {:.0} % of the value)",
                    x_pp_mm,
                    names[i],
                    100.0 * s
                ));
            }
        } else {
            warnings.push(format!(
                "X = {} mm p-p: `{}` has no standard error (the Jacobian is singular at the optimum)",
                x_pp_mm, names[i]
            ));
        }
    }
    (std_error, ci95)
}

/// The lag-1 correlation of the complex residuals `r` (re, im interleaved) of `n` points over
/// frequency. Noise leaves neighbouring residuals uncorrelated (about +-0.14 for 51 points); a
/// model that misses the spectrum's shape leaves long runs of one sign.
fn residual_correlation(r: &DVector<f64>, n: usize) -> f64 {
    let e: Vec<Complex<f64>> = (0..n).map(|i| Complex::new(r[2 * i], r[2 * i + 1])).collect();
    let power: f64 = e.iter().map(|v| v.norm_sqr()).sum();
    let lag1: f64 = e.windows(2).map(|w| (w[0] * w[1].conj()).re).sum();
    if power > 0.0 {
        lag1 / power
    } else {
        0.0
    }
}

/// Each parameter (`names`) over the amplitudes as a polynomial of order `order` in `X`; a
/// polynomial that turns non-positive where a sweep may use it goes to `warnings`.
fn polynomial_fits(
    spectra: &Spectra,
    amplitudes: &[AmplitudeEstimate],
    names: &[&'static str],
    order: usize,
    warnings: &mut Vec<String>,
) -> Result<Vec<PolynomialFitSummary>, EstimateError> {
    let x: Vec<f64> = amplitudes.iter().map(|a| a.x_pp_mm).collect();
    let (lo, hi) = (x[0], x[x.len() - 1]);
    let hi_ext = 1.2 * hi;
    let mut fits = Vec::new();
    for (i, &name) in names.iter().enumerate() {
        let y: Vec<f64> = amplitudes.iter().map(|a| a.values.to_vec()[i]).collect();
        let fit = polyfit(&x, &y, order).map_err(|error| EstimateError::Polynomial {
            source_name: spectra.source.clone(),
            parameter: name,
            order,
            error,
        })?;
        let unit = table_unit(name).0;
        let p = &fit.poly;
        let range = format!("{lo}-{hi} mm p-p");
        if let Some(at) = p.first_nonpositive(lo, hi) {
            warnings.push(format!(
                "`{name}(X)` of order {order} is non-positive at X = {at:.3} mm p-p, inside the data range {range}: use a lower order"
            ));
        } else if let Some(at) = p.first_nonpositive(lo, 0.0) {
            warnings.push(format!(
                "`{name}(X)` of order {order} is non-positive at X = {at:.3} mm p-p (the largest such X below the data range {range}), which small responses reach: use a lower order or keep amplitudes above it"
            ));
        } else if let Some(at) = p.first_nonpositive(hi, hi_ext) {
            warnings.push(format!(
                "`{name}(X)` of order {order} is non-positive at X = {at:.3} mm p-p, within 20 % beyond the data range {range}: do not extrapolate"
            ));
        }
        fits.push(PolynomialFitSummary {
            unit,
            coefficients: fit.poly.coeffs.clone(),
            r: fit.r,
            rms_residual: fit.rms_residual,
        });
    }
    Ok(fits)
}

impl Estimate {
    /// The per-amplitude estimates as a parameter table (the format of Tables 1 and 3).
    pub fn to_table(&self) -> MountTable {
        let col = |f: &dyn Fn(&ParamSet<f64>) -> f64| self.amplitudes.iter().map(|a| f(&a.values)).collect::<Vec<_>>();
        MountTable {
            mount: self.mount,
            source: Some(format!(
                "estimated by mountfrf from {} (Eq. {} fitted per amplitude)",
                self.source,
                if self.mount == MountKind::InertiaTrack { 9 } else { 27 }
            )),
            x_pp_mm: self.amplitudes.iter().map(|a| a.x_pp_mm).collect(),
            k_r_n_per_mm: col(&|v| v.k_r),
            c_r_n_s_per_m: col(&|v| v.c_r),
            k_u_n_per_mm: col(&|v| v.k_u),
            c_ie_n_s_per_m: col(&|v| v.c_ie),
            m_ie_kg: col(&|v| v.m_ie),
            c_de_n_s_per_m: (self.mount == MountKind::FreeDecoupler)
                .then(|| self.amplitudes.iter().map(|a| a.values.c_de.unwrap()).collect()),
            ln_covariance: self.amplitudes.iter().map(|a| a.ln_covariance.clone()).collect(),
        }
    }
}
