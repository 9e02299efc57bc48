//! `mountfrf fit`: the polynomial fits of Tables 2 and 4, printed beside the paper's numbers.
//! The arguments become one [`FitRequest`] for [`mountfrf::app::fit::fit`]; this module prints
//! what it gives.

use super::{app_failure, Failure};
use mountfrf::app::fit::{FitRequest, PaperFits, TableFits};
use mountfrf::model::mount::QuasiLinearMount;
use mountfrf::model::table::MountKind;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct FitArgs {
    /// A mount table of your own (TOML, like data/inertia_track.toml) instead of the paper's.
    #[arg(long)]
    table: Option<PathBuf>,
    /// Highest polynomial order to fit.
    #[arg(long, default_value_t = 4)]
    max_order: usize,
}

pub fn run(args: &FitArgs) -> Result<u8, Failure> {
    let request = FitRequest { table: args.table.clone(), max_order: args.max_order };
    let outcome = mountfrf::app::fit::fit(&request).map_err(app_failure)?;
    for t in &outcome.tables {
        // The paper's coefficients, and its r per parameter in Table 4, go beside the paper's own tables.
        let beside = outcome.paper_tables;
        match t.kind {
            MountKind::InertiaTrack => print_inertia_track(t, &outcome.paper, beside)?,
            MountKind::FreeDecoupler => print_free_decoupler(t, &outcome.paper, beside)?,
        }
    }
    Ok(0)
}

/// A fit the app made, or its error (the rows before it are printed).
fn mount(m: &Result<QuasiLinearMount, mountfrf::app::inputs::AppError>) -> Result<&QuasiLinearMount, Failure> {
    m.as_ref().map_err(|e| app_failure(e.clone()))
}

/// Table 2: k_u(X) fitted with each order, its r beside the paper's, and the averages used for
/// the other parameters.
fn print_inertia_track(t: &TableFits, reference: &PaperFits, beside: bool) -> Result<(), Failure> {
    let name = &t.name;
    outln!("k_u(X) of the inertia-track mount ({name}), N/mm of X in mm p-p  [Table 2]");
    outln!("{:>3}  {:>9} {:>9} {:>9} {:>9} {:>9}  {:>7}  {:>7}", "n", "a0", "a1", "a2", "a3", "a4", "r", "paper r");
    for (order, m) in &t.orders {
        let m = mount(m)?;
        let fit = m.fits.iter().find(|f| f.name == "k_u").and_then(|f| f.fit.clone()).unwrap();
        let mut cells: Vec<String> = fit.poly.coeffs.iter().map(|c| format!("{c:9.1}")).collect();
        cells.resize(5, format!("{:>9}", ""));
        let row = reference.table2.get(&format!("n{order}"));
        outln!(
            "{order:>3}  {}  {:7.4}  {}",
            cells.join(" "),
            fit.r,
            row.map_or("      -".into(), |p| format!("{:7.4}", p.r))
        );
        if let (Some(p), true) = (row, beside) {
            let paper_cells: Vec<String> = p.coeffs.iter().map(|c| format!("{c:9.1}")).collect();
            outln!("{:>3}  {}", "pap", paper_cells.join(" "));
        }
    }
    let m = mount(&t.summary)?;
    let avg: Vec<String> = m
        .fits
        .iter()
        .filter(|f| f.fit.is_none())
        .map(|f| format!("{} = {:.1} {}", f.name, f.average, f.unit))
        .collect();
    outln!("averages used for the other parameters: {}\n", avg.join(", "));
    Ok(())
}

/// Table 4: r of every free-decoupler parameter fit per order, then the second-order fits.
fn print_free_decoupler(t: &TableFits, reference: &PaperFits, beside: bool) -> Result<(), Failure> {
    outln!("free-decoupler parameter fits ({}): r per parameter  [Table 4]", t.name);
    outln!("{:>3}  {:>15} {:>15} {:>15} {:>15} {:>15} {:>15}", "n", "k_r", "c_r", "k_u", "m_ie", "c_ie", "c_de");
    for (order, m) in &t.orders {
        let m = mount(m)?;
        let row = reference.table4.get(&format!("n{order}"));
        let cells: Vec<String> = ["k_r", "c_r", "k_u", "m_ie", "c_ie", "c_de"]
            .iter()
            .map(|p| {
                let r = m.fits.iter().find(|f| f.name == *p).and_then(|f| f.fit.as_ref()).map_or(f64::NAN, |f| f.r);
                match row.and_then(|t| t.get(*p)) {
                    Some(pr) if beside => format!("{r:.4} ({pr:.4})"),
                    _ => format!("{r:15.4}"),
                }
            })
            .collect();
        outln!("{order:>3}  {}", cells.join(" "));
    }
    outln!("(paper's r in brackets)");
    let m = mount(&t.summary)?;
    outln!("second-order fits, lowest power first, table units of X in mm p-p:");
    for f in &m.fits {
        let c: Vec<String> = f.fit.as_ref().unwrap().poly.coeffs.iter().map(|c| format!("{c:.4}")).collect();
        outln!("  {:>5} [{}]: {}", f.name, f.unit, c.join(", "));
    }
    outln!();
    Ok(())
}
