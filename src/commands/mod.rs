//! One module per subcommand; shared argument groups live here.

pub mod bench;
pub mod estimate;
pub mod fit;
pub mod run;
pub mod sweep;

use clap::ValueEnum;
use mountfrf::model::mount::QuasiLinearMount;
use mountfrf::model::table::{paper_table, MountKind, MountTable};
use std::path::Path;

/// An error with the exit code it maps to.
#[derive(Debug)]
pub struct Failure {
    pub code: u8,
    pub error: anyhow::Error,
}

impl<E: Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Self {
        Failure { code: 1, error: e.into() }
    }
}

pub fn bad_input(error: impl Into<anyhow::Error>) -> Failure {
    Failure { code: 2, error: error.into() }
}

/// Which quasi-linear mount model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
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

/// The shipped table of a mount kind, or a user's table file.
pub fn load_table(kind: MountKind, path: Option<&Path>) -> Result<(MountTable, String), Failure> {
    match path {
        None => Ok((paper_table(kind), format!("data/{}.toml", kind.label().replace('-', "_")))),
        Some(p) => {
            let name = p.display().to_string();
            let text = std::fs::read_to_string(p)
                .map_err(|e| bad_input(anyhow::anyhow!("cannot read the mount table {name}: {e}")))?;
            let table = MountTable::from_toml_str(&text, &name).map_err(bad_input)?;
            if table.mount != kind {
                return Err(bad_input(anyhow::anyhow!(
                    "{name}: the table is for the {} mount but --mount {} was given",
                    table.mount.label(),
                    kind.label()
                )));
            }
            Ok((table, name))
        }
    }
}

pub fn build_mount(table: &MountTable, order: usize, name: &str) -> Result<QuasiLinearMount, Failure> {
    QuasiLinearMount::from_table(table, order, name).map_err(bad_input)
}
