//! The files a command will write, checked before it computes anything: none of them may be one
//! of its inputs (the model file, a table), and each must be writable, so that a long solve does
//! not end in an error a glance at the paths could have given.

use super::{bad_input, Failure};
use std::path::{Path, PathBuf};

/// `path` (given by `flag`) against the `inputs` (each with what it is, `the model file`): the
/// same file is bad input (exit 2, it would be overwritten); a file that cannot be written is a
/// failure to write (exit 1, as when writing fails later).
pub fn check_output(flag: &str, path: &Path, inputs: &[(PathBuf, String)]) -> Result<(), Failure> {
    if let Ok(canonical) = path.canonicalize() {
        for (input, what) in inputs {
            if input.canonicalize().is_ok_and(|i| i == canonical) {
                return Err(bad_input(anyhow::anyhow!(
                    "{flag} {}: this is {what}, which writing would overwrite: choose another path",
                    path.display()
                )));
            }
        }
    }
    writable(path).map_err(|e| anyhow::anyhow!("cannot write {}: {e} (checked before computing)", path.display()))?;
    Ok(())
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
    let files = mountfrf::app::model_file::model_inputs(path);
    let what =
        |i: usize| if i == 0 { "the model file".to_string() } else { "a mount table of the model file".to_string() };
    files.into_iter().enumerate().map(|(i, f)| (f, what(i))).collect()
}

/// The table `--table FILE` reads, if given.
pub fn table_input(table: Option<&Path>) -> Vec<(PathBuf, String)> {
    table.map(|t| (t.to_path_buf(), "the mount table of --table".to_string())).into_iter().collect()
}
