//! The files a command will write, checked before it computes anything
//! (`app::inputs::check_output`): none of them may be one of its inputs, and each must be
//! writable, so that a long solve does not end in an error a glance at the paths could have
//! given.

use super::{app_failure, Failure};
use std::path::{Path, PathBuf};

pub use mountfrf::app::inputs::{model_inputs, table_input};

/// `path` (given by `flag`) against the `inputs`: the same file is bad input (exit 2, it would
/// be overwritten); a file that cannot be written is a failure to write (exit 1).
pub fn check_output(flag: &str, path: &Path, inputs: &[(PathBuf, String)]) -> Result<(), Failure> {
    mountfrf::app::inputs::check_output(flag, path, inputs).map_err(app_failure)
}
