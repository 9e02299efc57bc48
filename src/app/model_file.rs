//! Model files from disk: the model layer parses and builds (pure, with a table resolver); here
//! a model file's tables are read relative to the file's own folder, as its users write them.

use crate::model::file::{FileMount, Model, ModelFile, ModelFileError};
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
    file.set_table_orders(order);
    build_beside(&file, path, target, &[])
}

/// The files the model file at `path` reads: itself and its mount tables (relative to its
/// folder); only itself where it cannot be read or parsed (loading it says why).
pub fn model_inputs(path: &Path) -> Vec<std::path::PathBuf> {
    let mut files = vec![path.to_path_buf()];
    let name = path.display().to_string();
    if let Ok(file) = read_model_text(path).and_then(|text| ModelFile::from_toml_str(&text, &name)) {
        let folder = path.parent().unwrap_or(Path::new("."));
        files.extend(file.table_paths().into_iter().map(|t| folder.join(t)));
    }
    files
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

/// The parametric bootstrap of a model file's mounts: every table whose table mounts have
/// `ln_covariance` is drawn (in file order). Mounts on the same table (one supplier estimate
/// of one mount type) share each sample: the estimate is uncertain, not each mount apart. The
/// other mounts stay at their nominal fits, which `notes` say. [`SampledMounts::system`]
/// builds the file with a sample's tables.
pub struct SampledMounts {
    /// `(indices of the mounts on it, nominal table)` of each table drawn.
    pub drawn: Vec<(Vec<usize>, MountTable)>,
    pub notes: Vec<String>,
    file: ModelFile,
    path: std::path::PathBuf,
    target: Option<String>,
    mounts: usize,
}

impl SampledMounts {
    /// The mounts of the model file at `path` (built with `mounts`, mount `target` followed,
    /// every table mount at `order` where given) that a bootstrap draws; an error naming the
    /// file if none has a table with `ln_covariance`.
    pub fn of(
        path: &Path,
        mounts: &[FileMount],
        target: Option<&str>,
        order: Option<usize>,
    ) -> Result<SampledMounts, ModelFileError> {
        let name = path.display().to_string();
        let mut drawn = Vec::new();
        let mut notes = Vec::new();
        for (i, m) in mounts.iter().enumerate() {
            match &m.model {
                Some((_, table)) if table.ln_covariance.is_some() => {
                    let same = |(_, t): &&mut (Vec<usize>, MountTable)| t.to_toml_string() == table.to_toml_string();
                    match drawn.iter_mut().find(same) {
                        Some((mounts, _)) => mounts.push(i),
                        None => drawn.push((vec![i], table.clone())),
                    }
                }
                Some(_) => notes.push(format!(
                    "uncertainty: mount `{}`'s table has no `ln_covariance`: it is kept at its nominal fit in every sample",
                    m.name
                )),
                None => notes.push(format!("uncertainty: mount `{}` is Kelvin-Voigt: it is not sampled", m.name)),
            }
        }
        if drawn.is_empty() {
            return Err(ModelFileError::Invalid {
                path: name,
                field: "mount".into(),
                message: "no mount has a table with `ln_covariance` (the estimate's covariance per amplitude): write the tables with `mountfrf estimate --out`".into(),
            });
        }
        let mut file = ModelFile::from_toml_str(&read_model_text(path)?, &name)?;
        if let Some(order) = order {
            file.set_table_orders(order);
        }
        let (path, target, mounts) = (path.to_path_buf(), target.map(str::to_string), mounts.len());
        Ok(SampledMounts { drawn, notes, file, path, target, mounts })
    }

    /// The nominal tables drawn, in order.
    pub fn nominal(&self) -> Vec<MountTable> {
        self.drawn.iter().map(|(_, t)| t.clone()).collect()
    }

    /// The system with the drawn tables replaced by `sampled` (in the order of `drawn`, each on
    /// every mount of its group), or why it is
    /// non-physical: a positivity constraint failing within a table mount's own data (a
    /// Kelvin-Voigt mount: within the largest of any table's).
    pub fn system(&self, sampled: &[MountTable]) -> Result<crate::model::system::System, String> {
        let mut tables = vec![None; self.mounts];
        for ((group, _), t) in self.drawn.iter().zip(sampled) {
            for &i in group {
                tables[i] = Some(t.clone());
            }
        }
        let built = build_beside(&self.file, &self.path, self.target.as_deref(), &tables).map_err(|e| e.to_string())?;
        let table_hi = |t: &MountTable| t.x_pp_mm.iter().cloned().fold(0.0, f64::max) * 1e-3;
        let all_hi = built.mounts.iter().filter_map(|m| m.model.as_ref()).map(|(_, t)| table_hi(t)).fold(0.0, f64::max);
        let his: Vec<f64> =
            built.mounts.iter().map(|m| m.model.as_ref().map_or(all_hi, |(_, t)| table_hi(t))).collect();
        match built.system.violated_constraint_at(&his) {
            Some((p, _)) => Err(format!("{p} <= 0 within the data's amplitudes")),
            None => Ok(built.system),
        }
    }
}
