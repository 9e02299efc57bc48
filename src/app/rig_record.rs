//! A rig record and a model file from disk, for `compare` and `calibrate`: the record read and
//! checked against the model's responses, the free fields of a calibration read off the file
//! (`PATH` or `PATH=LO:HI`, paths as `study --model --vary` takes them), the model rebuilt at a
//! calibration's values, and the file written back with the fitted values in place (comments
//! and layout kept: `toml_edit`).

use crate::analysis::rig::calibrate::FreeParameter;
use crate::analysis::rig::record::{parse_record, RecordError};
use crate::analysis::rig::RigRecord;
use crate::app::model_file::{model_from_text, read_model_text};
use crate::model::field_path::{set_number, steps, Step};
use crate::model::file::{Model, ModelFileError};
use crate::model::system::System;
use std::path::{Path, PathBuf};

/// Reads the record at `path` and checks it against `system`.
pub fn read_record(path: &Path, system: &System) -> Result<RigRecord, RecordError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| RecordError {
        path: shown.clone(),
        line: 0,
        column: None,
        message: format!("cannot read the record: {e}"),
    })?;
    parse_record(&text, &shown, system)
}

/// How a model file's forces are set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RigForcing {
    /// The file's forces times this.
    Scale(f64),
    /// The first force's amplitude, N 0-p (the others scaled with it).
    ForceN(f64),
}

impl RigForcing {
    pub fn force_n(self, model: &Model) -> f64 {
        match self {
            RigForcing::Scale(s) => s * model.first_force_n,
            RigForcing::ForceN(f) => f,
        }
    }
}

/// A model file whose numbers a calibration sets by path.
#[derive(Clone, Debug)]
pub struct ModelFields {
    pub path: PathBuf,
    text: String,
    doc: toml::Value,
    target: Option<String>,
    pub forcing: RigForcing,
}

impl ModelFields {
    pub fn read(path: &Path, target: Option<&str>, forcing: RigForcing) -> Result<ModelFields, ModelFileError> {
        let text = read_model_text(path)?;
        let doc: toml::Value = toml::from_str(&text)
            .map_err(|e| ModelFileError::Parse { path: path.display().to_string(), message: e.to_string() })?;
        Ok(ModelFields { path: path.to_path_buf(), text, doc, target: target.map(str::to_string), forcing })
    }

    /// The model as the file has it.
    pub fn model(&self) -> Result<Model, ModelFileError> {
        model_from_text(&self.text, &self.path, self.target.as_deref())
    }

    /// `PATH` or `PATH=LO:HI` of `--free`: the path must be a floating-point number of the file
    /// (its value is the start), the bounds numbers with `LO < start < HI` (default: no bound).
    pub fn free(&self, spec: &str) -> Result<FreeParameter, String> {
        let err = |why: String| format!("--free {spec}: {why}");
        let (path, bounds) = spec.split_once('=').map_or((spec, None), |(p, b)| (p, Some(b)));
        let path = path.trim();
        let start = get_number(&self.text, path).map_err(|e| err(format!("{}: {e}", self.path.display())))?;
        set_number(&mut self.doc.clone(), path, start).map_err(|e| err(format!("{}: {e}", self.path.display())))?;
        let (lo, hi) = match bounds {
            None => (f64::NEG_INFINITY, f64::INFINITY),
            Some(b) => {
                let (lo, hi) = b.split_once(':').ok_or_else(|| err("give the bounds as LO:HI".into()))?;
                let number = |s: &str, def: f64| -> Result<f64, String> {
                    let s = s.trim();
                    if s.is_empty() {
                        return Ok(def);
                    }
                    s.parse::<f64>().ok().filter(|v| !v.is_nan()).ok_or_else(|| err(format!("`{s}` is not a number")))
                };
                (number(lo, f64::NEG_INFINITY)?, number(hi, f64::INFINITY)?)
            }
        };
        if !(lo < hi && lo <= start && start <= hi) {
            return Err(err(format!("the start {start} (the file's value) must lie within the bounds {lo} .. {hi}")));
        }
        Ok(FreeParameter { path: path.to_string(), start, lo, hi })
    }

    /// The system and first force (N) with the free paths set to `values`.
    pub fn build(&self, free: &[FreeParameter], values: &[f64]) -> Result<(System, f64), String> {
        let mut doc = self.doc.clone();
        for (f, &v) in free.iter().zip(values) {
            set_number(&mut doc, &f.path, v)?;
        }
        let text = toml::to_string(&doc).map_err(|e| format!("{}: {e}", self.path.display()))?;
        let model = model_from_text(&text, &self.path, self.target.as_deref()).map_err(|e| e.to_string())?;
        let force = self.forcing.force_n(&model);
        Ok((model.system, force))
    }

    /// The file's text with the free paths set to `values`, its comments and layout kept.
    pub fn with_values(&self, free: &[FreeParameter], values: &[f64]) -> Result<String, String> {
        let mut doc: toml_edit::DocumentMut = self.text.parse().map_err(|e| format!("{}: {e}", self.path.display()))?;
        for (f, &v) in free.iter().zip(values) {
            let value = walk(doc.as_item_mut(), &f.path)?;
            let decor = value.decor().clone();
            *value = toml_edit::Value::from(v);
            *value.decor_mut() = decor;
        }
        Ok(doc.to_string())
    }
}

/// The number at `path` of a model file's text.
pub fn get_number(text: &str, path: &str) -> Result<f64, String> {
    let mut doc: toml_edit::DocumentMut = text.parse().map_err(|e| format!("{e}"))?;
    let v = walk(doc.as_item_mut(), path)?;
    v.as_float().ok_or_else(|| match v.as_integer() {
        Some(_) => format!("{path} is an integer setting, not a continuous number: it cannot be fitted"),
        None => format!("{path} is not a number"),
    })
}

/// Where a path leads in a `toml_edit` document.
enum Cursor<'a> {
    Item(&'a mut toml_edit::Item),
    Table(&'a mut toml_edit::Table),
    Value(&'a mut toml_edit::Value),
}

fn named(name: Option<&toml_edit::Value>, key: &str) -> bool {
    name.and_then(|n| n.as_str()) == Some(key)
}

/// The value at `path` (see `model::field_path`), or where the walk failed.
fn walk<'a>(root: &'a mut toml_edit::Item, path: &str) -> Result<&'a mut toml_edit::Value, String> {
    use toml_edit::{Item, Value};
    let mut cur = Cursor::Item(root);
    for step in steps(path)? {
        let missing = || format!("{path}: no {step:?} in the model file");
        cur = match (cur, &step) {
            (Cursor::Item(Item::Table(t)), _) | (Cursor::Table(t), _) => match &step {
                Step::Key(k) => Cursor::Item(t.get_mut(k).ok_or_else(missing)?),
                Step::Index(_) => return Err(missing()),
            },
            (Cursor::Item(Item::ArrayOfTables(a)), Step::Index(i)) => Cursor::Table(a.get_mut(*i).ok_or_else(missing)?),
            (Cursor::Item(Item::ArrayOfTables(a)), Step::Key(k)) => Cursor::Table(
                a.iter_mut().find(|t| named(t.get("name").and_then(|n| n.as_value()), k)).ok_or_else(missing)?,
            ),
            (Cursor::Item(Item::Value(v)), _) | (Cursor::Value(v), _) => match (v, &step) {
                (Value::InlineTable(t), Step::Key(k)) => Cursor::Value(t.get_mut(k).ok_or_else(missing)?),
                (Value::Array(a), Step::Index(i)) => Cursor::Value(a.get_mut(*i).ok_or_else(missing)?),
                (Value::Array(a), Step::Key(k)) => Cursor::Value(
                    a.iter_mut()
                        .find(|e| e.as_inline_table().is_some_and(|t| named(t.get("name"), k)))
                        .ok_or_else(missing)?,
                ),
                _ => return Err(missing()),
            },
            (Cursor::Item(Item::None), _) => return Err(missing()),
        };
    }
    match cur {
        Cursor::Item(toml_edit::Item::Value(v)) | Cursor::Value(v) => Ok(v),
        _ => Err(format!("{path} is not a number")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "# a model\n[[body]]\nname = \"engine\"\nmass_kg = 120.0   # kept\n\n[[mount]]\nname = \"lower\"\nk_n_per_m = [2.0e5, 0.0, 2.0e4]  # k0 + a2 X^2\nc_n_s_per_m = 300.0\n";

    #[test]
    fn numbers_by_path_are_read_and_written_in_place() {
        assert_eq!(get_number(TEXT, "body.engine.mass_kg"), Ok(120.0));
        assert_eq!(get_number(TEXT, "mount.lower.k_n_per_m[2]"), Ok(2.0e4));
        assert_eq!(get_number(TEXT, "mount[0].c_n_s_per_m"), Ok(300.0));
        assert!(get_number(TEXT, "mount.upper.c_n_s_per_m").is_err());
        let mut doc: toml_edit::DocumentMut = TEXT.parse().unwrap();
        let v = walk(doc.as_item_mut(), "mount.lower.k_n_per_m[2]").unwrap();
        let decor = v.decor().clone();
        *v = toml_edit::Value::from(1.5e4);
        *v.decor_mut() = decor;
        let text = doc.to_string();
        assert!(text.contains("# k0 + a2 X^2") && text.contains("# kept") && text.contains("15000"), "{text}");
    }
}
