//! Model files from disk: the model layer parses and builds (pure, with a table resolver); here
//! a model file's tables are read relative to the file's own folder, as its users write them.

use crate::model::file::{Model, ModelFile, ModelFileError};
use crate::model::table::MountTable;
use std::path::Path;

/// Reads, parses and builds the model file at `path`, following mount `target` (default: the
/// first). Every error names the file and the field.
pub fn load_model(path: &Path, target: Option<&str>) -> Result<Model, ModelFileError> {
    model_from_text(&read_model_text(path)?, path, target)
}

/// [`load_model`] with every table mount's polynomial order set to `order` (a scenario's
/// `[model] order`, the convergence panel's orders); Kelvin–Voigt mounts are left as they are.
pub fn load_model_of_order(path: &Path, target: Option<&str>, order: Option<usize>) -> Result<Model, ModelFileError> {
    let Some(order) = order else { return load_model(path, target) };
    let name = path.display().to_string();
    let mut file = ModelFile::from_toml_str(&read_model_text(path)?, &name)?;
    for m in file.mount.iter_mut().filter(|m| m.table.is_some()) {
        m.order = Some(order);
    }
    build_beside(&file, path, target, &[])
}

/// The text of the model file at `path`.
pub fn read_model_text(path: &Path) -> Result<String, ModelFileError> {
    std::fs::read_to_string(path).map_err(|e| ModelFileError::Parse {
        path: path.display().to_string(),
        message: format!("cannot read the model file: {e}"),
    })
}

/// A model file's text (as read, or changed) built as the file at `path`: its tables are read
/// relative to that file's folder, and errors name it.
pub fn model_from_text(text: &str, path: &Path, target: Option<&str>) -> Result<Model, ModelFileError> {
    model_with_tables(text, path, target, &[])
}

/// [`model_from_text`] with mount `i`'s table replaced by `tables[i]` where given.
pub fn model_with_tables(
    text: &str,
    path: &Path,
    target: Option<&str>,
    tables: &[Option<MountTable>],
) -> Result<Model, ModelFileError> {
    let name = path.display().to_string();
    build_beside(&ModelFile::from_toml_str(text, &name)?, path, target, tables)
}

/// Builds a parsed model file with its tables read relative to `path`'s folder (mount `i`'s
/// replaced by `tables[i]` where given).
fn build_beside(
    file: &ModelFile,
    path: &Path,
    target: Option<&str>,
    tables: &[Option<MountTable>],
) -> Result<Model, ModelFileError> {
    let name = path.display().to_string();
    let folder = path.parent().unwrap_or(Path::new("."));
    let resolve = |table: &str| -> Result<(String, String), String> {
        let p = folder.join(table);
        let shown = p.display().to_string();
        std::fs::read_to_string(&p).map(|t| (t, shown.clone())).map_err(|e| format!("{shown}: {e}"))
    };
    file.build_with_tables(&name, target, &resolve, tables)
}
