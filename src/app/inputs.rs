//! What a command's request gives, checked before anything is computed: the band, the force
//! level, a mount table, and the files it will write (none of them an input, each writable).
//! Errors say which flag or file and what to do, and what kind of failure they are
//! ([`AppError`]), so that the binary can map them to its exit codes.

use crate::analysis::report::Forcing;
use crate::model::mount::QuasiLinearMount;
use crate::model::system::{quarter_vehicle, Bodies, ForceOn, System, SystemKind};
use crate::model::table::{paper_table, MountKind, MountTable};
use std::path::{Path, PathBuf};

/// A quarter-vehicle model of Fig. 1 on the paper's mount table or the user's (`table`).
#[derive(Clone, Debug)]
pub struct QuarterRequest {
    pub kind: SystemKind,
    pub mount: MountKind,
    pub order: usize,
    pub table: Option<PathBuf>,
    pub force_on: ForceOn,
}

/// The system a request is of (`sweep`, `study`).
#[derive(Clone, Debug)]
pub enum SystemRequest {
    Quarter(QuarterRequest),
    /// A model file, following mount `target_mount` (default: the first), its forces scaled by
    /// one factor (`force_scale`, or found for `--x-max`).
    Model {
        path: PathBuf,
        target_mount: Option<String>,
        force_scale: Option<f64>,
    },
}

/// A quarter-vehicle request, checked: its table, the system on the table's fit and the forcing.
pub struct QuarterInputs {
    pub table: MountTable,
    pub table_name: String,
    pub system: System,
    pub forcing: Forcing,
}

/// The table, the mount's fit, the placement of the force, the band, the force level and a
/// `--x-max` target checked in that order (the order of the errors is the user's).
pub fn quarter_inputs(
    q: &QuarterRequest,
    band_hz: (f64, f64),
    x_max_pp_mm: Option<f64>,
    force_n: Option<f64>,
) -> Result<QuarterInputs, AppError> {
    let (table, table_name) = load_table(q.mount, q.table.as_deref())?;
    let mount = QuasiLinearMount::from_table(&table, q.order, &table_name)
        .map_err(|e| AppError::from_error(ErrorKind::BadInput, &e))?;
    if matches!(q.kind, SystemKind::A) && matches!(q.force_on, ForceOn::Chassis) {
        return Err(AppError::bad_input("--force-on chassis: system A has no chassis; use --system b"));
    }
    check_band_hz(band_hz.0, band_hz.1)?;
    let forcing = forcing_of(x_max_pp_mm, force_n)?;
    let system = quarter_vehicle(q.kind, &mount, &Bodies::default(), q.force_on);
    check_x_max(&system, x_max_pp_mm, &format!("order-{}", q.order), "--order")?;
    Ok(QuarterInputs { table, table_name, system, forcing })
}

/// A `--x-max` target where the fit is non-physical is the input's fault, as in a scenario; one
/// that no force reaches for other reasons is found out only by solving. `fit` and `change`
/// name the fit and what to change in the message.
pub fn check_x_max(system: &System, x_max_pp_mm: Option<f64>, fit: &str, change: &str) -> Result<(), AppError> {
    let Some(x) = x_max_pp_mm else { return Ok(()) };
    if let Some((name, _)) = system.violated_constraint(x * 1e-3) {
        let limit = system.amplitude_limit(x * 1e-3).map_or(0.0, |l| l.0 * 1e3);
        return Err(AppError::bad_input(format!(
            "--x-max {x}: X_max = {x} mm p-p lies where {name} <= 0 (the {fit} fit is positive only below {limit:.3} mm p-p): lower the target or change {change}"
        )));
    }
    Ok(())
}

/// What kind of failure an [`AppError`] is (the binary's exit codes follow it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorKind {
    /// The input is wrong (a file, a field, a flag's value): exit 2.
    BadInput,
    /// Finished without the result asked for (a target no force reaches): exit 3.
    Incomplete,
    /// A result failed its check against the second solver: exit 5.
    Unverified,
    /// Anything else (a file that cannot be written): exit 1.
    Failed,
}

/// An error of a request, in words, with its kind.
#[derive(Clone, Debug)]
pub struct AppError {
    pub kind: ErrorKind,
    pub message: String,
}

impl AppError {
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        AppError { kind, message: message.into() }
    }

    pub fn bad_input(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::BadInput, message)
    }

    /// `error` and its causes, `outer: inner: ...`, as the binary prints every error.
    pub fn from_error(kind: ErrorKind, error: &dyn std::error::Error) -> Self {
        Self::new(kind, chain(error))
    }
}

impl std::fmt::Display for AppError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

/// An error and its sources, joined by `: ` (as the binary prints every error, `{:#}`).
pub fn chain(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(s) = source {
        text.push_str(": ");
        text.push_str(&s.to_string());
        source = s.source();
    }
    text
}

/// The highest frequency a band may reach, Hz.
pub const MAX_FREQ_HZ: f64 = 1e5;

/// `--from` and `--to`: two different positive frequencies, below [`MAX_FREQ_HZ`].
pub fn check_band_hz(from: f64, to: f64) -> Result<(), AppError> {
    for (flag, v) in [("--from", from), ("--to", to)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(AppError::bad_input(format!("{flag} {v}: frequencies must be positive, in Hz")));
        }
    }
    if from == to {
        return Err(AppError::bad_input(format!("--from and --to are both {from} Hz: give a band")));
    }
    // Rigid bodies on mounts: far above their modes the response only falls, and a band to
    // 1e300 Hz would take continuation forever.
    for (flag, v) in [("--from", from), ("--to", to)] {
        if v > MAX_FREQ_HZ {
            return Err(AppError::bad_input(format!(
                "{flag} {v:e}: above {MAX_FREQ_HZ:.0e} Hz, far beyond any mount's data and the rigid-body models; give a band in the mounts' range (0.5-50 Hz by default)"
            )));
        }
    }
    Ok(())
}

/// `--x-max` or `--force` (exactly one of them is given), checked.
pub fn forcing_of(x_max: Option<f64>, force: Option<f64>) -> Result<Forcing, AppError> {
    Ok(match (x_max, force) {
        (Some(x), None) if x.is_finite() && x > 0.0 => Forcing::XMaxPpMm(x),
        (None, Some(f)) if f.is_finite() && f > 0.0 => Forcing::ForceN(f),
        (Some(x), None) => {
            return Err(AppError::bad_input(format!("--x-max {x}: give a positive amplitude in mm p-p")))
        }
        (None, Some(f)) => return Err(AppError::bad_input(format!("--force {f}: give a positive force in N (0-p)"))),
        _ => return Err(AppError::bad_input("give exactly one of --x-max and --force")),
    })
}

/// The shipped table of a mount kind, or a user's table file (which must be of that kind).
pub fn load_table(kind: MountKind, path: Option<&Path>) -> Result<(MountTable, String), AppError> {
    let Some(p) = path else {
        return Ok((paper_table(kind), format!("data/{}.toml", kind.label().replace('-', "_"))));
    };
    let name = p.display().to_string();
    let text = std::fs::read_to_string(p)
        .map_err(|e| AppError::bad_input(format!("cannot read the mount table {name}: {e}")))?;
    let table = MountTable::from_toml_str(&text, &name).map_err(|e| AppError::from_error(ErrorKind::BadInput, &e))?;
    if table.mount != kind {
        return Err(AppError::bad_input(format!(
            "{name}: the table is for the {} mount but --mount {} was given",
            table.mount.label(),
            kind.label()
        )));
    }
    Ok((table, name))
}

/// `path` (given by `flag`) against the `inputs` (each with what it is, `the model file`): the
/// same file is bad input (it would be overwritten); a file that cannot be written is a
/// failure to write (as when writing fails later).
pub fn check_output(flag: &str, path: &Path, inputs: &[(PathBuf, String)]) -> Result<(), AppError> {
    if let Ok(canonical) = path.canonicalize() {
        for (input, what) in inputs {
            if input.canonicalize().is_ok_and(|i| i == canonical) {
                return Err(AppError::bad_input(format!(
                    "{flag} {}: this is {what}, which writing would overwrite: choose another path",
                    path.display()
                )));
            }
        }
    }
    writable(path).map_err(|e| {
        AppError::new(ErrorKind::Failed, format!("cannot write {}: {e} (checked before computing)", path.display()))
    })
}

/// Whether `path` can be opened for writing, leaving an existing file as it is and no new file
/// behind.
fn writable(path: &Path) -> std::io::Result<()> {
    if path.is_dir() {
        return Err(std::io::Error::other("it is a folder"));
    }
    if path.exists() {
        return std::fs::OpenOptions::new().write(true).open(path).map(drop);
    }
    std::fs::OpenOptions::new().write(true).create_new(true).open(path)?;
    std::fs::remove_file(path)
}

/// The files `--model FILE` reads, each with what it is.
pub fn model_inputs(path: &Path) -> Vec<(PathBuf, String)> {
    let files = super::model_file::model_inputs(path);
    let what =
        |i: usize| if i == 0 { "the model file".to_string() } else { "a mount table of the model file".to_string() };
    files.into_iter().enumerate().map(|(i, f)| (f, what(i))).collect()
}

/// The table `--table FILE` reads, if given.
pub fn table_input(table: Option<&Path>) -> Vec<(PathBuf, String)> {
    table.map(|t| (t.to_path_buf(), "the mount table of --table".to_string())).into_iter().collect()
}
