//! `mountfrf estimate`: measured spectra `K(w, X)` in, a parameter table (the format of
//! Tables 1 and 3) and a JSON summary out, with a readable report on stdout, and the fit figure
//! (measured spectra beside the estimated model, like the paper's Figs. 3 and 11) as SVG, PNG,
//! CSV, JSON and markdown, optionally recorded to a Rerun `.rrd`. The arguments become one
//! [`EstimateRequest`] for [`mountfrf::app::estimate::estimate`]; this module writes what it
//! gives and formats the report.

use super::app_failure;
use anyhow::Context;
use mountfrf::app::estimate::EstimateRequest;
use mountfrf::app::estimate_figure::FitFigure;
use mountfrf::estimate::Estimate;
use std::fmt::Write as _;
use std::path::PathBuf;

use super::MountArg;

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
    /// Folder for the fit figure (measured spectra and model: SVG, PNG, CSV, JSON, markdown)
    /// [default: next to the parameter table, `<name>_fit/`].
    #[arg(long, value_name = "DIR")]
    pub figures: Option<PathBuf>,
    /// Also record the fit figure to this Rerun recording (`rerun FILE.rrd` shows it).
    #[arg(long, value_name = "FILE.rrd")]
    pub save: Option<PathBuf>,
}

pub fn run(args: &EstimateArgs) -> Result<u8, super::Failure> {
    let request = EstimateRequest {
        spectra: args.spectra.clone(),
        mount: args.mount.into(),
        order: args.order,
        out: args.out.clone(),
        json: args.json.clone(),
        figures: args.figures.clone(),
    };
    let outcome = mountfrf::app::estimate::estimate(&request).map_err(app_failure)?;
    out!("{}", format_report(&outcome.estimate));
    let out = request.table_path();
    let toml = outcome.table_toml.map_err(app_failure)?;
    mountfrf::sinks::files::atomic::write_atomic(&out, toml)
        .with_context(|| format!("writing parameter table {}", out.display()))?;
    outln!("parameter table: {}", out.display());
    if let (Some(json), Some(text)) = (&args.json, outcome.json) {
        mountfrf::sinks::files::atomic::write_atomic(json, text.map_err(app_failure)?)
            .with_context(|| format!("writing JSON summary {}", json.display()))?;
        outln!("JSON summary:    {}", json.display());
    }

    let fit = outcome.fit.map_err(app_failure)?;
    out!("{}", format_misfits(&fit));
    let dir = request.figures_dir();
    if dir.exists() && !dir.is_dir() {
        return Err(anyhow::anyhow!(
            "the fit figure's folder {} exists and is not a folder (choose another --figures)",
            dir.display()
        )
        .into());
    }
    std::fs::create_dir_all(&dir).with_context(|| {
        format!("cannot create the fit figure's folder {} (choose another --figures)", dir.display())
    })?;
    let files = mountfrf::sinks::files::export::write_figure_files(&fit.figure, &dir)
        .with_context(|| format!("writing the fit figure to {}", dir.display()))?;
    outln!("fit figure:      {} ({} files: {})", dir.display(), files.len(), file_names(&files));
    if let Some(rrd) = &args.save {
        super::output::save_figure(&fit.figure, rrd)?;
        outln!("recording:       {}", rrd.display());
    }
    Ok(0)
}

fn file_names(files: &[PathBuf]) -> String {
    files.iter().filter_map(|f| f.file_name()).map(|n| n.to_string_lossy().into_owned()).collect::<Vec<_>>().join(", ")
}

/// Records the fit figure to a `.rrd`: one tab with a view per panel, opened on that tab.
pub fn format_misfits(fit: &FitFigure) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "\nmodel vs measured (relative to |K|): per-amplitude fit rms, quasi-linear model rms and max");
    let _ = writeln!(
        s,
        "{:>8} {:>9} {:>10} {:>10} {:>13}",
        "X mm pp", "fit rms", "model rms", "model max", "max dloss deg"
    );
    for m in &fit.misfits {
        let fit_rms = m.fit_rms_relative.map(|v| format!("{:.3}%", 100.0 * v)).unwrap_or_else(|| "?".into());
        let _ = writeln!(
            s,
            "{:>8} {:>9} {:>9.3}% {:>9.3}% {:>13.2}",
            m.x_pp_mm,
            fit_rms,
            100.0 * m.model_rms_relative,
            100.0 * m.model_max_relative,
            m.model_max_loss_angle_deg
        );
    }
    s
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
