//! `mountfrf estimate`: measured spectra `K(w, X)` in, a parameter table (the format of
//! Tables 1 and 3) and a JSON summary out, with a readable report on stdout. The work is
//! [`mountfrf::estimate`]; this module reads and writes files and formats the report.

use anyhow::Context;
use mountfrf::estimate::{estimate, Estimate, Spectra};
use mountfrf::table::MountKind;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Which quasi-linear model to fit.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum MountArg {
    /// Eq. (9): k_r, c_r, k_u, m_ie, c_ie.
    InertiaTrack,
    /// Eq. (27): k_r, c_r, k_u, m_ie, c_ie, c_de.
    FreeDecoupler,
}

impl From<MountArg> for MountKind {
    fn from(m: MountArg) -> Self {
        match m {
            MountArg::InertiaTrack => MountKind::InertiaTrack,
            MountArg::FreeDecoupler => MountKind::FreeDecoupler,
        }
    }
}

/// Estimate the quasi-linear mount parameters from measured transfer-stiffness spectra.
#[derive(clap::Args, Clone, Debug)]
pub struct EstimateArgs {
    /// Measured spectra (CSV): amplitude (mm p-p), frequency (Hz), and |K| (N/mm) with the loss
    /// angle (deg), or Re K and Im K (N/mm). `#` starts a comment; `,` `;` or tab separate.
    pub spectra: PathBuf,
    /// Mount model to fit.
    #[arg(long, value_enum)]
    pub mount: MountArg,
    /// Order of the polynomials in X [default: 3 for the inertia track, 2 for the free decoupler].
    #[arg(long)]
    pub order: Option<usize>,
    /// Parameter table to write [default: next to the input, `<name>.params.toml`].
    #[arg(long, value_name = "FILE.toml")]
    pub out: Option<PathBuf>,
    /// JSON summary to write (per-amplitude parameters with confidence, polynomial fits, warnings).
    #[arg(long, value_name = "FILE.json")]
    pub json: Option<PathBuf>,
}

impl EstimateArgs {
    pub fn order(&self) -> usize {
        self.order.unwrap_or(match self.mount {
            MountArg::InertiaTrack => 3,
            MountArg::FreeDecoupler => 2,
        })
    }

    pub fn out_path(&self) -> PathBuf {
        self.out.clone().unwrap_or_else(|| default_out_path(&self.spectra))
    }
}

/// `dir/name.csv` -> `dir/name.params.toml`.
pub fn default_out_path(spectra: &Path) -> PathBuf {
    let stem = spectra.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "spectra".into());
    spectra.with_file_name(format!("{stem}.params.toml"))
}

pub fn run(args: &EstimateArgs) -> Result<u8, crate::Failure> {
    let path = args.spectra.display().to_string();
    let text = std::fs::read_to_string(&args.spectra)
        .with_context(|| format!("reading spectra {path}"))
        .map_err(crate::bad_input)?;
    let spectra = Spectra::from_csv_str(&text, &path).map_err(crate::bad_input)?;
    let est = estimate(&spectra, args.mount.into(), args.order()).map_err(crate::bad_input)?;
    print!("{}", format_report(&est));

    let out = args.out_path();
    let table = est.to_table();
    table.validate(&out.display().to_string())?;
    let toml = format!(
        "# Quasi-linear {} mount parameters estimated by `mountfrf estimate` from {path}.\n\
         # One column per amplitude; units in the key names (N/mm, N s/m, kg; mm p-p).\n\
         # Per-amplitude confidence, residuals and the order-{} polynomial fits are in the report{}.\n{}",
        est.mount.label(),
        est.order,
        args.json.as_ref().map(|j| format!(" and {}", j.display())).unwrap_or_default(),
        table.to_toml_string()
    );
    std::fs::write(&out, toml).with_context(|| format!("writing parameter table {}", out.display()))?;
    println!("parameter table: {}", out.display());
    if let Some(json) = &args.json {
        let text = serde_json::to_string_pretty(&est).context("serialising the estimate")?;
        std::fs::write(json, text + "\n").with_context(|| format!("writing JSON summary {}", json.display()))?;
        println!("JSON summary:    {}", json.display());
    }
    Ok(0)
}

/// The report printed by [`run`]: per-amplitude parameters with 95 % half-widths and residuals,
/// the polynomial fits with r, and the warnings.
pub fn format_report(est: &Estimate) -> String {
    let mut s = String::new();
    let _ =
        writeln!(s, "{} mount estimated from {} ({} amplitudes)", est.mount.label(), est.source, est.amplitudes.len());
    let _ = writeln!(s, "per amplitude: value +- 95 % half-width, in table units");
    let _ = write!(s, "{:>8} {:>4}", "X mm pp", "pts");
    for (name, unit) in est.units.named() {
        let _ = write!(s, " {:>20}", format!("{name} ({unit})"));
    }
    let _ = writeln!(s, " {:>9} {:>9}", "rms res", "max res");
    for a in &est.amplitudes {
        let _ = write!(s, "{:>8} {:>4}", a.x_pp_mm, a.points);
        let ci = a.ci95.to_vec();
        for (i, v) in a.values.to_vec().into_iter().enumerate() {
            let half = ci[i].map(|[lo, hi]| 0.5 * (hi - lo));
            let cell = match half {
                Some(h) => format!("{} +- {}", sig(v), sig(h)),
                None => format!("{} +- ?", sig(v)),
            };
            let _ = write!(s, " {cell:>20}");
        }
        let _ = writeln!(
            s,
            " {:>8.3}% {:>8.3}%{}",
            100.0 * a.rms_relative_residual,
            100.0 * a.max_relative_residual,
            if a.converged { "" } else { "  (not converged)" }
        );
    }
    let _ = writeln!(s, "\npolynomial fits of order {} in X (mm p-p), a_0 first:", est.order);
    for (name, fit) in est.polynomial_fits.named() {
        let coeffs: Vec<String> = fit.coefficients.iter().map(|&c| sig(c)).collect();
        let _ = writeln!(s, "  {:<5} ({:<5}) r = {:.4}  [{}]", name, fit.unit, fit.r, coeffs.join(", "));
    }
    if est.warnings.is_empty() {
        let _ = writeln!(s, "\nno warnings");
    } else {
        let _ = writeln!(s, "\nwarnings:");
        for w in &est.warnings {
            let _ = writeln!(s, "  - {w}");
        }
    }
    s
}

/// Four significant digits, without an exponent for everyday magnitudes.
fn sig(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let mag = v.abs().log10().floor() as i32;
    if (-3..6).contains(&mag) {
        let decimals = (3 - mag).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.3e}")
    }
}
