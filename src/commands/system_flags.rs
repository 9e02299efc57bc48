//! The system flags `sweep` and `study` share (`--system a|b` or `--model`, mount, order,
//! force location, `--x-max | --force`, band, table), and their one mapping to the app's
//! [`SystemRequest`]; `app::inputs` checks them.

use super::{bad_input, Failure, MountArg};
use clap::ValueEnum;
use mountfrf::app::inputs::{QuarterRequest, SystemRequest};
use mountfrf::model::system::{ForceOn, SystemKind};
use std::path::PathBuf;

/// `--system`: the quarter-vehicle models of Fig. 1.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SystemArg {
    A,
    B,
}

/// `--force-on`: the body the force acts on.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ForceOnArg {
    Engine,
    Chassis,
}

/// The model and forcing flags of `study`; `sweep` takes the same under its own help texts and
/// makes one of these ([`SystemFlags::request`] maps both).
#[derive(clap::Args)]
// Negative numbers are values (and get the flag's own message), not unknown flags.
#[command(allow_negative_numbers = true)]
#[command(group(clap::ArgGroup::new("level").required(true).args(["x_max", "force", "force_scale"])))]
#[command(group(clap::ArgGroup::new("which").required(true).args(["system", "model"])))]
pub struct SystemFlags {
    /// Quarter-vehicle model of Fig. 1: a (engine on a rigid base) or b (engine-mount-chassis).
    #[arg(long, value_enum)]
    pub system: Option<SystemArg>,
    /// A model file (TOML: bodies, springs, mounts, forces; see data/models/): --vary then
    /// names its numbers by path (body.engine.mass_kg, spring[0].k_n_per_m, force[0].amplitude_n).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// With --model: the mount whose largest X is --x-max [default: the first].
    #[arg(long, requires = "model")]
    pub target_mount: Option<String>,
    /// With --model: a factor on the file's forces (instead of --x-max or --force).
    #[arg(long, requires = "model")]
    pub force_scale: Option<f64>,
    #[arg(long, value_enum, default_value = "inertia-track")]
    pub mount: MountArg,
    /// Polynomial order of k_u(X) (the free decoupler fits all its parameters with this order).
    #[arg(long, default_value_t = 3)]
    pub order: usize,
    /// Where the force F cos wt acts (system A: always the engine).
    #[arg(long, value_enum, default_value = "engine")]
    pub force_on: ForceOnArg,
    /// Target largest mount amplitude on the connected branch, mm p-p (the force is solved for).
    #[arg(long)]
    pub x_max: Option<f64>,
    /// Force amplitude, N (0-p).
    #[arg(long)]
    pub force: Option<f64>,
    /// Start of the sweep, Hz (a start above --to sweeps downward).
    #[arg(long, default_value_t = 0.5)]
    pub from: f64,
    /// End of the sweep, Hz.
    #[arg(long, default_value_t = 50.0)]
    pub to: f64,
    /// A mount table of your own (TOML, as written by `mountfrf estimate`).
    #[arg(long)]
    pub table: Option<PathBuf>,
}

impl From<SystemArg> for SystemKind {
    fn from(s: SystemArg) -> Self {
        match s {
            SystemArg::A => SystemKind::A,
            SystemArg::B => SystemKind::B,
        }
    }
}

impl From<ForceOnArg> for ForceOn {
    fn from(f: ForceOnArg) -> Self {
        match f {
            ForceOnArg::Engine => ForceOn::Engine,
            ForceOnArg::Chassis => ForceOn::Chassis,
        }
    }
}

impl SystemFlags {
    /// The system the flags name: a model file, or a quarter vehicle of Fig. 1 (system A when
    /// `--system` is not given). A model file names each mount's table and order, so the flags of
    /// `--system` are refused beside it; `quarter_flags` names them in the message as the command
    /// takes them (`--mount and --order`).
    pub fn request(&self, quarter_flags: &str) -> Result<SystemRequest, Failure> {
        let Some(path) = &self.model else {
            return Ok(SystemRequest::Quarter(QuarterRequest {
                kind: self.system.map_or(SystemKind::A, SystemKind::from),
                mount: self.mount.into(),
                order: self.order,
                table: self.table.clone(),
                force_on: self.force_on.into(),
            }));
        };
        if self.order != 3 || self.mount != MountArg::InertiaTrack || self.table.is_some() {
            return Err(bad_input(anyhow::anyhow!(
                "{quarter_flags} belong to --system: a model file names each mount's table and order"
            )));
        }
        Ok(SystemRequest::Model {
            path: path.clone(),
            target_mount: self.target_mount.clone(),
            force_scale: self.force_scale,
        })
    }
}
