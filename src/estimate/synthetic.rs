//! Synthetic spectra: a parameter table turned into spectra with seeded noise, for tests and the
//! shipped `data/synthetic_spectra_inertia_track.csv`.

use super::*;

pub use crate::model::random::SplitMix64;

/// Noise on generated spectra: `K_noisy = K (1 + relative (n1 + i n2))` with `n1, n2`
/// independent standard normals, one [`SplitMix64::normal_pair`] per point in output order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseModel {
    pub relative: f64,
    pub seed: u64,
}

impl NoiseModel {
    pub fn none() -> Self {
        NoiseModel { relative: 0.0, seed: 0 }
    }
}

/// Spectra of the model a table describes, each column with its own parameters (Eq. 9, or
/// Eq. 27 for a free-decoupler table), at `freqs_hz` for every amplitude of the table, rows
/// ordered by table column then by the given frequencies.
pub fn synthetic_spectra(table: &MountTable, freqs_hz: &[f64], noise: NoiseModel, source: &str) -> Spectra {
    let mut rng = SplitMix64::new(noise.seed);
    let mut points = Vec::with_capacity(table.x_pp_mm.len() * freqs_hz.len());
    for (column, &x_pp_mm) in table.x_pp_mm.iter().enumerate() {
        let p = table_column_si(table, column);
        for &freq_hz in freqs_hz {
            let (k_si, _) = model_stiffness(&p, s_of(freq_hz));
            let (n1, n2) = rng.normal_pair();
            let k = k_si * 1e-3 * Complex::new(1.0 + noise.relative * n1, noise.relative * n2);
            points.push(SpectrumPoint { x_pp_mm, freq_hz, re_k_n_per_mm: k.re, im_k_n_per_mm: k.im, line: 0 });
        }
    }
    Spectra { source: source.to_string(), amplitude_column: (1, "x_pp_mm".into()), points }
}

/// Frequencies of the shipped synthetic spectra: 0.5 Hz, then 1 to 50 Hz in 1 Hz steps.
pub fn paper_synthetic_frequencies_hz() -> Vec<f64> {
    std::iter::once(0.5).chain((1..=50).map(f64::from)).collect()
}

/// Seed and noise of `data/synthetic_spectra_inertia_track.csv`.
pub const PAPER_SYNTHETIC_NOISE: NoiseModel = NoiseModel { relative: 0.01, seed: 20_240_611 };

/// The exact text of `data/synthetic_spectra_inertia_track.csv`: Table 1, every amplitude,
/// [`paper_synthetic_frequencies_hz`], [`PAPER_SYNTHETIC_NOISE`], `|K|` and loss angle.
pub fn paper_synthetic_spectra_csv() -> String {
    let table = crate::model::table::paper_table(MountKind::InertiaTrack);
    let freqs = paper_synthetic_frequencies_hz();
    let noise = PAPER_SYNTHETIC_NOISE;
    let spectra = synthetic_spectra(&table, &freqs, noise, "synthetic");
    let comments = vec![
        "Synthetic transfer-stiffness spectra K(w, X) of the inertia-track mount (NOT measurements),".to_string(),
        "made by mountfrf::estimate::paper_synthetic_spectra_csv to exercise `mountfrf estimate`.".into(),
        "Source: Table 1 of Lee & Singh (data/inertia_track.toml), Eq. (9) with each column's own".into(),
        "  k_r, c_r, k_u, c_ie, m_ie (not the averages, not the polynomial fits), X = 0.3 ... 3.0 mm p-p.".into(),
        "Frequencies: 0.5 Hz, then 1 Hz to 50 Hz in 1 Hz steps (51 per amplitude).".into(),
        format!("Noise: K_noisy = K (1 + {} (n1 + i n2)) with n1 = sqrt(-2 ln u1) cos(2 pi u2),", noise.relative),
        "  n2 = sqrt(-2 ln u1) sin(2 pi u2) (Box-Muller); u1, u2 two successive splitmix64 draws, each".into(),
        format!("  ((bits >> 11) + 1) / 2^53; seed {}; one pair per row, in row order.", noise.seed),
        "Columns: X (mm p-p), frequency (Hz), |K| (N/mm, 4 decimals), loss angle atan2(Im K, Re K)".into(),
        "  (deg, 4 decimals). Regenerate: MOUNTFRF_REGENERATE=1 cargo test --release --test estimate".into(),
    ];
    spectra_to_csv(&spectra.points, CsvForm::MagnitudeLossAngle, Some(4), &comments)
}
