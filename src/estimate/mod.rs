//! Supplier data in: the quasi-linear mount estimated from measured transfer-stiffness spectra
//! `K(w, X)` (SPEC section 5; the paper's Fig. 3a -> Table 1 and Fig. 11a -> Table 3).
//!
//! Three steps, each a pure function of text or values:
//! 1. [`Spectra::from_csv_str`] reads measured spectra (amplitude in mm p-p, frequency in Hz, and
//!    either `|K|` in N/mm with the loss angle in degrees, or `Re K` and `Im K` in N/mm). It is
//!    tolerant of layout (header spellings, comments, separators, row order, gaps in the grid)
//!    and strict about content: every error names the line and the column.
//! 2. [`estimate`] fits Eq. (9) or Eq. (27) at each amplitude by Levenberg-Marquardt in
//!    log-parameters (so every parameter stays positive) on relative residuals
//!    `(K_model - K_measured) / |K_measured|`, with start values read off the data and a few
//!    multi-starts; standard errors and 95 % intervals come from the Jacobian at the optimum.
//! 3. Each parameter is then fitted as a polynomial in `X` (Tables 2 and 4, with `r`), with
//!    warnings where a polynomial turns non-positive inside the data's amplitude range, below it
//!    (down to `X = 0`: a sweep at a small force runs at small amplitudes) or up to 20 % above.
//!
//! [`synthetic_spectra`] goes the other way (table -> spectra, with seeded noise) for tests and
//! for the shipped `data/synthetic_spectra_inertia_track.csv` ([`paper_synthetic_spectra_csv`]).
//!
//! Internally SI (N/m, N s/m, kg, rad/s); spectra and reports in table units (N/mm, N s/m, kg,
//! mm p-p).

use crate::model::poly::{polyfit, FitError};
use crate::model::table::{MountKind, MountTable};
use nalgebra::{Complex, DMatrix, DVector};
use serde::Serialize;
use std::f64::consts::PI;

mod fit;
mod levenberg_marquardt;
mod spectra;
mod synthetic;

pub use fit::*;
use levenberg_marquardt::*;
pub use spectra::*;
pub use synthetic::*;

// ---------------------------------------------------------------------------------------------
// Parameters
// ---------------------------------------------------------------------------------------------

/// Parameter names in the paper's notation, in the order of the estimate's vectors.
pub const ESTIMATED_PARAMETERS: [&str; 6] = ["k_r", "c_r", "k_u", "m_ie", "c_ie", "c_de"];

/// Number of parameters of the mount's model: 5 for Eq. (9), 6 for Eq. (27).
pub fn parameter_count(kind: MountKind) -> usize {
    match kind {
        MountKind::InertiaTrack => 5,
        MountKind::FreeDecoupler => 6,
    }
}

/// Table unit of a parameter and the factor from it to SI.
pub fn table_unit(name: &str) -> (&'static str, f64) {
    match name {
        "k_r" | "k_u" => ("N/mm", 1e3),
        "m_ie" => ("kg", 1.0),
        _ => ("N s/m", 1.0),
    }
}

/// One value per parameter, under the paper's names (`c_de` for the free decoupler only).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ParamSet<T> {
    pub k_r: T,
    pub c_r: T,
    pub k_u: T,
    pub m_ie: T,
    pub c_ie: T,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub c_de: Option<T>,
}

impl<T: Clone> ParamSet<T> {
    /// From values in [`ESTIMATED_PARAMETERS`] order (5 or 6 of them).
    pub fn from_vec(values: Vec<T>) -> Self {
        assert!(values.len() == 5 || values.len() == 6, "5 or 6 parameters");
        let mut it = values.into_iter();
        ParamSet {
            k_r: it.next().unwrap(),
            c_r: it.next().unwrap(),
            k_u: it.next().unwrap(),
            m_ie: it.next().unwrap(),
            c_ie: it.next().unwrap(),
            c_de: it.next(),
        }
    }

    /// `(name, value)` in [`ESTIMATED_PARAMETERS`] order.
    pub fn named(&self) -> Vec<(&'static str, &T)> {
        let mut v = vec![
            ("k_r", &self.k_r),
            ("c_r", &self.c_r),
            ("k_u", &self.k_u),
            ("m_ie", &self.m_ie),
            ("c_ie", &self.c_ie),
        ];
        if let Some(c_de) = &self.c_de {
            v.push(("c_de", c_de));
        }
        v
    }

    pub fn to_vec(&self) -> Vec<T> {
        self.named().into_iter().map(|(_, v)| v.clone()).collect()
    }
}

/// Parameters of one table column in SI, [`ESTIMATED_PARAMETERS`] order.
fn table_column_si(table: &MountTable, column: usize) -> Vec<f64> {
    let mut p = vec![
        table.k_r_n_per_mm[column] * 1e3,
        table.c_r_n_s_per_m[column],
        table.k_u_n_per_mm[column] * 1e3,
        table.m_ie_kg[column],
        table.c_ie_n_s_per_m[column],
    ];
    if let Some(c_de) = &table.c_de_n_s_per_m {
        p.push(c_de[column]);
    }
    p
}

/// `K(s)` of Eq. (9) (5 parameters) or Eq. (27) (6 parameters) in SI, with its gradient in the
/// parameters ([`ESTIMATED_PARAMETERS`] order).
pub fn model_stiffness(p: &[f64], s: Complex<f64>) -> (Complex<f64>, Vec<Complex<f64>>) {
    let (k_r, c_r, k_u, m, c) = (p[0], p[1], p[2], p[3], p[4]);
    let t = s * s * m + s * c;
    let mut g = vec![Complex::new(0.0, 0.0); p.len()];
    g[0] = Complex::new(1.0, 0.0);
    g[1] = s;
    let fluid = if p.len() == 5 {
        let d = t + k_u;
        let d2 = d * d;
        g[2] = t * t / d2;
        let df_dt = k_u * k_u / d2;
        g[3] = df_dt * s * s;
        g[4] = df_dt * s;
        t * k_u / d
    } else {
        let c_de = p[5];
        let n = t * (k_u * c_de);
        let d = s * s * (m * c_de) + s * (c * c_de + k_u * m) + k_u * (c + c_de);
        let d2 = d * d;
        let quotient = |n_p: Complex<f64>, d_p: Complex<f64>| (n_p * d - n * d_p) / d2;
        g[2] = quotient(t * c_de, s * m + c + c_de);
        g[3] = quotient(s * s * (k_u * c_de), s * s * c_de + s * k_u);
        g[4] = quotient(s * (k_u * c_de), s * c_de + k_u);
        g[5] = quotient(t * k_u, t + k_u);
        n / d
    };
    (k_r + c_r * s + fluid, g)
}

fn s_of(freq_hz: f64) -> Complex<f64> {
    Complex::new(0.0, 2.0 * PI * freq_hz)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::mount::QuasiLinearMount;
    use crate::model::table::paper_table;

    #[test]
    fn gradient_matches_finite_differences() {
        for kind in [MountKind::InertiaTrack, MountKind::FreeDecoupler] {
            let table = paper_table(kind);
            let p = table_column_si(&table, 1);
            for f in [0.5, 8.0, 20.0, 47.0] {
                let s = s_of(f);
                let (k, g) = model_stiffness(&p, s);
                for i in 0..p.len() {
                    let h = 1e-6 * p[i];
                    let mut pp = p.clone();
                    pp[i] += h;
                    let mut pm = p.clone();
                    pm[i] -= h;
                    let fd = (model_stiffness(&pp, s).0 - model_stiffness(&pm, s).0) / (2.0 * h);
                    // Relative to |K| times the parameter: the sensitivity that matters.
                    let err = (fd - g[i]).norm() * p[i] / k.norm();
                    assert!(err < 1e-7, "{kind:?} f={f} {}: {} vs {}", ESTIMATED_PARAMETERS[i], fd, g[i]);
                }
            }
        }
    }

    #[test]
    fn model_equals_the_mount_module() {
        // A two-column table with equal parameters gives exact constant polynomials.
        for kind in [MountKind::InertiaTrack, MountKind::FreeDecoupler] {
            let paper = paper_table(kind);
            let c = 2;
            let two = |v: &Vec<f64>| vec![v[c], v[c]];
            let table = MountTable {
                mount: kind,
                source: None,
                x_pp_mm: vec![1.0, 2.0],
                k_r_n_per_mm: two(&paper.k_r_n_per_mm),
                c_r_n_s_per_m: two(&paper.c_r_n_s_per_m),
                k_u_n_per_mm: two(&paper.k_u_n_per_mm),
                c_ie_n_s_per_m: two(&paper.c_ie_n_s_per_m),
                m_ie_kg: two(&paper.m_ie_kg),
                c_de_n_s_per_m: paper.c_de_n_s_per_m.as_ref().map(two),
                ln_covariance: None,
            };
            let mount = QuasiLinearMount::from_table(&table, 1, "t").unwrap();
            let p = table_column_si(&paper, c);
            for f in [0.5, 5.0, 19.0, 50.0] {
                let a = model_stiffness(&p, s_of(f)).0;
                let b = mount.stiffness(s_of(f), 1.5e-3);
                assert!((a - b).norm() < 1e-9 * b.norm(), "{kind:?} {f} Hz: {a} vs {b}");
            }
        }
    }

    #[test]
    fn splitmix_is_the_reference_sequence_and_normals_are_standard() {
        // First outputs of splitmix64 seeded with 0 (Vigna's reference implementation).
        let mut rng = SplitMix64::new(0);
        assert_eq!(rng.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(rng.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        let mut rng = SplitMix64::new(7);
        let n = 20_000;
        let (mut sum, mut sum2) = (0.0, 0.0);
        for _ in 0..n / 2 {
            let (a, b) = rng.normal_pair();
            sum += a + b;
            sum2 += a * a + b * b;
        }
        let mean = sum / n as f64;
        let var = sum2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.03 && (var - 1.0).abs() < 0.04, "mean {mean}, var {var}");
    }

    #[test]
    fn header_variants_are_recognised() {
        let cases = [
            ("x_pp_mm", Role::Amplitude),
            ("X (mm p-p)", Role::Amplitude),
            ("amplitude_mm", Role::Amplitude),
            ("Amplitude [mm]", Role::Amplitude),
            ("freq_hz", Role::Frequency),
            ("frequency (Hz)", Role::Frequency),
            ("f", Role::Frequency),
            ("abs_k_n_per_mm", Role::AbsK),
            ("|K| (N/mm)", Role::AbsK),
            ("loss_angle_deg", Role::LossAngle),
            ("phase (deg)", Role::LossAngle),
            ("Loss Angle (°)", Role::LossAngle),
            ("re_k_n_per_mm", Role::ReK),
            ("Re K", Role::ReK),
            ("im_k_n_per_mm", Role::ImK),
            ("Im K (N/mm)", Role::ImK),
        ];
        for (cell, role) in cases {
            match match_header(cell) {
                HeaderMatch::Role(r) => assert_eq!(r, role, "{cell}"),
                _ => panic!("`{cell}` not recognised"),
            }
        }
        assert!(matches!(match_header("|K| (N/m)"), HeaderMatch::WrongUnit { .. }));
        assert!(matches!(match_header("phase (rad)"), HeaderMatch::WrongUnit { .. }));
        assert!(matches!(match_header("temperature"), HeaderMatch::Unknown));
    }

    #[test]
    fn one_amplitude_is_exact_from_noise_free_data_and_from_a_poor_start() {
        let table = paper_table(MountKind::InertiaTrack);
        let p_true = table_column_si(&table, 3);
        let data: Vec<Measured> = paper_synthetic_frequencies_hz()
            .iter()
            .map(|&f| {
                let k = model_stiffness(&p_true, s_of(f)).0;
                Measured { s: s_of(f), k, weight: 1.0 / k.norm() }
            })
            .collect();
        // A single LM run from a start a factor 3 off in every fluid parameter.
        let start: Vec<f64> = p_true.iter().enumerate().map(|(i, v)| if i >= 2 { v * 3.0 } else { v * 0.7 }).collect();
        let run = levenberg_marquardt(&data, &start);
        assert!(run.converged, "{} iterations", run.iterations);
        for (a, b) in run.p.iter().zip(&p_true) {
            assert!((a / b - 1.0).abs() < 1e-8, "{a} vs {b}");
        }
    }

    #[test]
    fn t_quantile_is_close_to_tables() {
        // Student t, two-sided 95 %: dof 10 -> 2.228, 30 -> 2.042, 100 -> 1.984.
        assert!((t95(10) - 2.228).abs() < 2e-3, "{}", t95(10));
        assert!((t95(30) - 2.042).abs() < 1e-3);
        assert!((t95(100) - 1.984).abs() < 1e-3);
    }
}
