//! The system flags `study` shares with the paper's systems (`--system a|b`, mount, order,
//! force location, `--x-max | --force`, band, table); `app::inputs` checks them.

use super::MountArg;
use clap::ValueEnum;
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

/// The model and forcing flags `sweep` and `study` share.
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
