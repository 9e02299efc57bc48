//! `fit` from one request: the polynomial fits of the mount parameters for each order, on the
//! paper's two tables or a table of the user's, with the paper's own numbers (Tables 2 and 4)
//! to print beside them. Each fit is a result of its own, so that the caller prints them in
//! order and stops at the first that failed.

use super::inputs::{load_table, AppError, ErrorKind};
use crate::model::mount::QuasiLinearMount;
use crate::model::table::{MountKind, MountTable};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Everything `fit` is asked for.
#[derive(Clone, Debug)]
pub struct FitRequest {
    /// A mount table of the user's (TOML) instead of the paper's two.
    pub table: Option<PathBuf>,
    /// The highest order to fit (lowered to what the table's amplitudes allow).
    pub max_order: usize,
}

/// The numbers the paper prints: Table 2 (k_u(X) of the inertia-track mount per order, its
/// coefficients and r) and Table 4 (r of every free-decoupler parameter per order), by `n1`,
/// `n2`, ...
#[derive(serde::Deserialize)]
pub struct PaperFits {
    pub table2: BTreeMap<String, Table2Entry>,
    pub table4: BTreeMap<String, BTreeMap<String, f64>>,
}

#[derive(serde::Deserialize)]
pub struct Table2Entry {
    pub coeffs: Vec<f64>,
    pub r: f64,
}

/// The fits of one table.
pub struct TableFits {
    pub kind: MountKind,
    /// The table's file, or the shipped table's name.
    pub name: String,
    /// The mount fitted with each order from 1 up to the highest asked for that the table
    /// allows.
    pub orders: Vec<(usize, Result<QuasiLinearMount, AppError>)>,
    /// The mount the table ends with: order 1 for the inertia track (its averages of the
    /// parameters other than k_u), order 2 for the free decoupler (its second-order fits).
    pub summary: Result<QuasiLinearMount, AppError>,
}

/// `fit`, done.
pub struct FitOutcome {
    pub tables: Vec<TableFits>,
    pub paper: PaperFits,
    /// The tables are the paper's own: its coefficients and r go beside them.
    pub paper_tables: bool,
}

/// The fits `request` asks for: the paper's two tables, or the user's table (of either kind).
pub fn fit(request: &FitRequest) -> Result<FitOutcome, AppError> {
    let paper: PaperFits =
        toml::from_str(include_str!("../../data/paper_reference.toml")).expect("shipped reference parses");
    let kinds: Vec<MountKind> = match &request.table {
        None => vec![MountKind::InertiaTrack, MountKind::FreeDecoupler],
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| AppError::bad_input(format!("cannot read {}: {e}", p.display())))?;
            let t = MountTable::from_toml_str(&text, &p.display().to_string())
                .map_err(|e| AppError::from_error(ErrorKind::BadInput, &e))?;
            vec![t.mount]
        }
    };
    let mut tables = Vec::new();
    for kind in kinds {
        let (table, name) = load_table(kind, request.table.as_deref())?;
        let max_order = request.max_order.min(table.x_pp_mm.len() - 1);
        let mount = |order: usize| {
            QuasiLinearMount::from_table(&table, order, &name)
                .map_err(|e| AppError::from_error(ErrorKind::BadInput, &e))
        };
        let orders = (1..=max_order).map(|order| (order, mount(order))).collect();
        let summary = mount(if kind == MountKind::InertiaTrack { 1 } else { 2 });
        tables.push(TableFits { kind, name: name.clone(), orders, summary });
    }
    Ok(FitOutcome { tables, paper, paper_tables: request.table.is_none() })
}
