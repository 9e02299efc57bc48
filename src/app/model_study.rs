//! Design studies of a model file (`mountfrf study --model FILE.toml --vary body.engine.mass_kg=...`):
//! every case is the file with its varied numbers set by path (`model::field_path`), built by
//! the model-file parser with the file's own tables, and solved as `sweep --model` solves it
//! (`analysis::study::solve`; a model with several mounts is checked with every mount frozen).
//! Cases run in parallel on rayon's current pool and come back in case order.

use crate::analysis::report::Forcing;
use crate::analysis::study::vary::{check_value, parse_values};
use crate::analysis::study::{
    failed_case, grid_of, run_cases, solve, Check, Field, StudyCase, StudyResult, Vary, MAX_CASES,
};
use crate::app::model_file::{model_from_text, read_model_text};
use crate::model::field_path::set_number;
use crate::model::system::System;
use crate::solve::continuation::ContinuationSettings;
use std::path::{Path, PathBuf};

impl From<Forcing> for ModelForcing {
    /// A force or `X_max` target of a study of systems A/B, on a model file.
    fn from(f: Forcing) -> Self {
        match f {
            Forcing::ForceN(force) => ModelForcing::ForceN(force),
            Forcing::XMaxPpMm(x) => ModelForcing::XMaxPpMm(x),
        }
    }
}

/// How the base case sets the force on the file's model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ModelForcing {
    /// A factor on the file's forces (`--force-scale`).
    Scale(f64),
    /// The first force's amplitude, N 0-p, the others scaled with it (`--force`).
    ForceN(f64),
    /// The force scale is solved for so that the target mount's largest X is this, mm p-p.
    XMaxPpMm(f64),
}

/// A study of a model file: the file, what varies, how every case is forced and solved.
#[derive(Clone, Debug)]
pub struct ModelStudy {
    pub path: PathBuf,
    doc: toml::Value,
    pub target: Option<String>,
    pub forcing: ModelForcing,
    pub vary: Vec<Vary>,
    pub settings: ContinuationSettings,
    /// The check of a one-mount model (several mounts: [`Check::FrozenMounts`]).
    pub check: Check,
}

impl ModelStudy {
    /// Reads the model file and checks every `FIELD=VALUES` entry against it: the path exists
    /// and is a number, `force_scale`/`force_n`/`x_max_pp_mm` match the forcing, no field twice,
    /// and every value builds a model (tried on the base). Errors name the entry and the file.
    pub fn new(
        path: &Path,
        target: Option<&str>,
        forcing: ModelForcing,
        specs: &[String],
        settings: ContinuationSettings,
        check: Check,
    ) -> Result<ModelStudy, String> {
        let file = path.display().to_string();
        let text = read_model_text(path).map_err(|e| e.to_string())?;
        model_from_text(&text, path, target).map_err(|e| e.to_string())?;
        let doc: toml::Value = toml::from_str(&text).map_err(|e| format!("{file}: {e}"))?;
        let mut vary: Vec<Vary> = Vec::new();
        for spec in specs {
            let v = parse_entry(spec, forcing, &doc, &file)?;
            if vary.iter().any(|w| w.field == v.field) {
                return Err(format!("`{spec}`: {} is varied twice", v.name));
            }
            vary.push(v);
        }
        if vary.is_empty() {
            return Err("a study needs at least one varied field".into());
        }
        if vary.iter().try_fold(1usize, |n, v| n.checked_mul(v.values.len())).is_none_or(|n| n > MAX_CASES) {
            return Err(format!("the grid has more than {MAX_CASES} cases: vary fewer fields or fewer values"));
        }
        let study = ModelStudy {
            path: path.to_path_buf(),
            doc,
            target: target.map(String::from),
            forcing,
            vary,
            settings,
            check,
        };
        let base: Vec<f64> = grid_of(&study.vary).first().cloned().unwrap_or_default();
        for (i, v) in study.vary.iter().enumerate() {
            for &x in &v.values {
                let mut values = base.clone();
                values[i] = x;
                study.case_model(&values).map_err(|e| format!("`{}`: {e}", v.spec))?;
            }
        }
        Ok(study)
    }

    /// Number of cases.
    pub fn len(&self) -> usize {
        self.vary.iter().map(|v| v.values.len()).product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The system and forcing of one case (values in the order of `vary`).
    pub fn case_model(&self, values: &[f64]) -> Result<(System, Forcing), String> {
        let mut doc = self.doc.clone();
        let mut forcing = self.forcing;
        for (v, &x) in self.vary.iter().zip(values) {
            match &v.field {
                Field::ModelPath(p) => set_number(&mut doc, p, x)?,
                Field::ForceScale => forcing = ModelForcing::Scale(x),
                Field::Force => forcing = ModelForcing::ForceN(x),
                Field::XMax => forcing = ModelForcing::XMaxPpMm(x),
                _ => unreachable!("a model study varies paths and the forcing"),
            }
        }
        let text = toml::to_string(&doc).map_err(|e| format!("{}: {e}", self.path.display()))?;
        let model = model_from_text(&text, &self.path, self.target.as_deref()).map_err(|e| e.to_string())?;
        let forcing = match forcing {
            ModelForcing::Scale(s) => Forcing::ForceN(s * model.first_force_n),
            ModelForcing::ForceN(f) => Forcing::ForceN(f),
            ModelForcing::XMaxPpMm(x) => Forcing::XMaxPpMm(x),
        };
        Ok((model.system, forcing))
    }

    /// Solves every case in parallel, calling `progress` with the number done after each, and
    /// stops starting cases once `cancelled` says so (those keep their place with [`NOT_SOLVED`]).
    pub fn run_until(&self, progress: &(dyn Fn(usize) + Sync), cancelled: &(dyn Fn() -> bool + Sync)) -> StudyResult {
        let solve = |index: usize, values: &[f64]| self.solve_case(index, values);
        run_cases(&self.vary, &grid_of(&self.vary), self.check, (progress, cancelled), &solve)
    }

    /// One case, or a case that says why it has no result.
    pub fn solve_case(&self, index: usize, values: &[f64]) -> StudyCase {
        let outcome = self.case_model(values).and_then(|(system, forcing)| {
            let check = if system.is_multi_mount() { Check::FrozenMounts } else { self.check };
            solve(&system, forcing, &self.settings, check, None).map_err(|e| e.to_string())
        });
        match outcome {
            Ok(mut case) => {
                let named = failed_case(&self.vary, self.check, index, values, String::new()).values;
                case.index = index;
                case.values = named;
                case
            }
            Err(error) => failed_case(&self.vary, self.check, index, values, error),
        }
    }
}

/// One `FIELD=VALUES` entry of a model study, checked against the file and the forcing.
fn parse_entry(spec: &str, forcing: ModelForcing, doc: &toml::Value, file: &str) -> Result<Vary, String> {
    let err = |why: String| format!("`{spec}`: {why}");
    let (name, values) =
        spec.split_once('=').ok_or_else(|| err("give FIELD=VALUES, e.g. body.engine.mass_kg=150:210:5".into()))?;
    let name = name.trim();
    let values = parse_values(values.trim()).map_err(err)?;
    let field = match (name, forcing) {
        ("force_scale", ModelForcing::Scale(_)) => Field::ForceScale,
        ("force_n", ModelForcing::ForceN(_)) => Field::Force,
        ("x_max_pp_mm", ModelForcing::XMaxPpMm(_)) => Field::XMax,
        ("force_scale", _) => return Err(err("varies the force scale: give --force-scale instead".into())),
        ("force_n", _) => return Err(err("varies the force: give --force instead".into())),
        ("x_max_pp_mm", _) => return Err(err("varies X_max: set the target with --x-max instead".into())),
        _ => {
            set_number(&mut doc.clone(), name, values[0]).map_err(|e| err(format!("{file}: {e}")))?;
            Field::ModelPath(name.to_string())
        }
    };
    for &v in &values {
        check_value(&field, name, v).map_err(err)?;
    }
    Ok(Vary { name: name.to_string(), spec: spec.to_string(), field, values })
}
