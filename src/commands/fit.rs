//! `mountfrf fit`: the polynomial fits of Tables 2 and 4, printed beside the paper's numbers.

use super::Failure;
use super::{build_mount, load_table};
use mountfrf::model::table::{MountKind, MountTable};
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

#[derive(serde::Deserialize)]
struct Reference {
    table2: std::collections::BTreeMap<String, Table2Entry>,
    table4: std::collections::BTreeMap<String, std::collections::BTreeMap<String, f64>>,
}
#[derive(serde::Deserialize)]
struct Table2Entry {
    coeffs: Vec<f64>,
    r: f64,
}

pub fn run(args: &FitArgs) -> Result<u8, Failure> {
    let reference: Reference =
        toml::from_str(include_str!("../../data/paper_reference.toml")).expect("shipped reference parses");
    let kinds: Vec<MountKind> = match &args.table {
        None => vec![MountKind::InertiaTrack, MountKind::FreeDecoupler],
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| super::bad_input(anyhow::anyhow!("cannot read {}: {e}", p.display())))?;
            let t = mountfrf::model::table::MountTable::from_toml_str(&text, &p.display().to_string())
                .map_err(super::bad_input)?;
            vec![t.mount]
        }
    };
    for kind in kinds {
        let (table, name) = load_table(kind, args.table.as_deref())?;
        let max_order = args.max_order.min(table.x_pp_mm.len() - 1);
        // The paper's coefficients, and its r per parameter in Table 4, go beside the paper's own tables.
        let beside = args.table.is_none();
        match kind {
            MountKind::InertiaTrack => print_inertia_track(&table, &name, max_order, &reference, beside)?,
            MountKind::FreeDecoupler => print_free_decoupler(&table, &name, max_order, &reference, beside)?,
        }
    }
    Ok(0)
}

/// Table 2: k_u(X) fitted with each order, its r beside the paper's, and the averages used for
/// the other parameters.
fn print_inertia_track(
    table: &MountTable,
    name: &str,
    max_order: usize,
    reference: &Reference,
    beside: bool,
) -> Result<(), Failure> {
    outln!("k_u(X) of the inertia-track mount ({name}), N/mm of X in mm p-p  [Table 2]");
    outln!("{:>3}  {:>9} {:>9} {:>9} {:>9} {:>9}  {:>7}  {:>7}", "n", "a0", "a1", "a2", "a3", "a4", "r", "paper r");
    for order in 1..=max_order {
        let m = build_mount(table, order, name)?;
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
    let m = build_mount(table, 1, name)?;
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
fn print_free_decoupler(
    table: &MountTable,
    name: &str,
    max_order: usize,
    reference: &Reference,
    beside: bool,
) -> Result<(), Failure> {
    outln!("free-decoupler parameter fits ({name}): r per parameter  [Table 4]");
    outln!("{:>3}  {:>15} {:>15} {:>15} {:>15} {:>15} {:>15}", "n", "k_r", "c_r", "k_u", "m_ie", "c_ie", "c_de");
    for order in 1..=max_order {
        let m = build_mount(table, order, name)?;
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
    let m = build_mount(table, 2, name)?;
    outln!("second-order fits, lowest power first, table units of X in mm p-p:");
    for f in &m.fits {
        let c: Vec<String> = f.fit.as_ref().unwrap().poly.coeffs.iter().map(|c| format!("{c:.4}")).collect();
        outln!("  {:>5} [{}]: {}", f.name, f.unit, c.join(", "));
    }
    outln!();
    Ok(())
}
