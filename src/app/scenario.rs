//! Scenario files (TOML): which mount, system, forcing and band, and which panels to compute —
//! every figure of the paper is one such file in `data/scenarios/`. Parsing is strict (unknown
//! keys are errors) and every error names the file and the field, with what to do.

use crate::model::system::{Bodies, ForceOn, SystemKind};
use crate::model::table::MountKind;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The model a panel uses; every field may be overridden per panel.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ModelSpec {
    /// A model file (path relative to the scenario file) instead of `system`, `mount` and the
    /// bodies; every panel kind takes it (with it, `order` sets every table mount's order).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<PathBuf>,
    /// With `file`: the mount whose X the panel's `x_max_pp_mm` sets (default: the first).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_mount: Option<String>,
    pub system: Option<SystemKind>,
    pub mount: Option<MountKind>,
    /// Polynomial order of `k_u(X)` (free decoupler: of every parameter).
    pub order: Option<usize>,
    pub force_on: Option<ForceOn>,
    /// A parameter table (path relative to the scenario file); default: the paper's.
    pub table: Option<PathBuf>,
    pub m_e_kg: Option<f64>,
    pub m_c_kg: Option<f64>,
    pub k_c_n_per_m: Option<f64>,
    pub c_c_n_s_per_m: Option<f64>,
}

/// The amplitude and force lists of a panel must be positive.
fn positive_all(sc: &Scenario, at: &dyn Fn(&str) -> String, p: &PanelSpec) -> Result<(), ScenarioError> {
    for (field, v) in [("frozen_x_pp_mm", &p.frozen_x_pp_mm), ("x_max_pp_mm", &p.x_max_pp_mm), ("force_n", &p.force_n)]
    {
        for &x in v.iter() {
            if !(x.is_finite() && x > 0.0) {
                return Err(sc.invalid(at(field), format!("{x}: values must be finite and positive")));
            }
        }
    }
    Ok(())
}

impl ModelSpec {
    /// The bodies of systems A and B: the fields given, the paper's values for the others.
    pub fn bodies(&self) -> Bodies {
        let d = Bodies::default();
        Bodies {
            m_e_kg: self.m_e_kg.unwrap_or(d.m_e_kg),
            m_c_kg: self.m_c_kg.unwrap_or(d.m_c_kg),
            k_c_n_per_m: self.k_c_n_per_m.unwrap_or(d.k_c_n_per_m),
            c_c_n_s_per_m: self.c_c_n_s_per_m.unwrap_or(d.c_c_n_s_per_m),
        }
    }

    /// `self` with the unset fields taken from `base`.
    pub fn over(&self, base: &ModelSpec) -> ModelSpec {
        ModelSpec {
            file: self.file.clone().or_else(|| base.file.clone()),
            target_mount: self.target_mount.clone().or_else(|| base.target_mount.clone()),
            system: self.system.or(base.system),
            mount: self.mount.or(base.mount),
            order: self.order.or(base.order),
            force_on: self.force_on.or(base.force_on),
            table: self.table.clone().or_else(|| base.table.clone()),
            m_e_kg: self.m_e_kg.or(base.m_e_kg),
            m_c_kg: self.m_c_kg.or(base.m_c_kg),
            k_c_n_per_m: self.k_c_n_per_m.or(base.k_c_n_per_m),
            c_c_n_s_per_m: self.c_c_n_s_per_m.or(base.c_c_n_s_per_m),
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Band {
    #[serde(default = "default_from")]
    pub from_hz: f64,
    #[serde(default = "default_to")]
    pub to_hz: f64,
    /// Frequencies of linear curves over the band.
    #[serde(default = "default_points")]
    pub points: usize,
    /// Frequency axes of the scenario's panels on a log scale (a band over more than a decade);
    /// default false, the paper's look. Written only when true.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub log_axis: bool,
}

fn default_from() -> f64 {
    0.5
}
fn default_to() -> f64 {
    50.0
}
fn default_points() -> usize {
    1000
}

impl Default for Band {
    fn default() -> Self {
        Band { from_hz: default_from(), to_hz: default_to(), points: default_points(), log_axis: false }
    }
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum PanelKind {
    /// Fig. 3(b), 11(b): `|K(w, X)|` or loss angle per table amplitude.
    Stiffness,
    /// Fig. 4: `k_u(X)` fits of several orders over the table points.
    KuFit,
    /// Figs. 5(a,b), 7, 12(a), 13: linear FRFs, parameters frozen at each amplitude.
    LinearFrf,
    /// Figs. 5(c,d), 8, 9, 10, 12(b), 14, 15: nonlinear responses for each X_max (or force).
    Nonlinear,
    /// Fig. 6: nonlinear against K(w) and Kelvin-Voigt at one X_max.
    AdHoc,
    /// What a shaker rig records: stepped-sine sweeps up and down with their jumps, over the
    /// faint continuation branch, for each X_max (or force).
    Stepped,
    /// Fig. 16: backbones against Duffing and asymmetric backbones.
    Backbone,
    /// Section 3.7: largest force at which a sweep converges, per polynomial order.
    Convergence,
    /// Tables 2 and 4 as markdown (no plot).
    FitTable,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum Quantity {
    /// |response / F|, m/N (linear FRF) or normalized nonlinear response.
    Magnitude,
    /// Phase of the response behind the force, degrees.
    Phase,
    /// Response amplitude, mm p-p.
    Amplitude,
    /// Loss angle of K, degrees (stiffness panels).
    LossAngle,
    /// Nonlinear panels: the response's velocity amplitude `w X_pp / 2`, mm/s 0-p (rotations mrad/s 0-p).
    Velocity,
    /// Nonlinear panels: the response's acceleration amplitude `w^2 X_pp / 2`, m/s^2 0-p or
    /// g 0-p as `accel_unit` says (rotations rad/s^2 0-p).
    Acceleration,
}

impl Quantity {
    /// The response quantity of a velocity or acceleration panel (`None` for the others).
    pub fn motion(
        self,
        accel_unit: Option<crate::analysis::response_quantity::AccelUnit>,
    ) -> Option<crate::analysis::response_quantity::Quantity> {
        use crate::analysis::response_quantity::{Motion, Quantity as Q};
        let motion = match self {
            Quantity::Velocity => Motion::Velocity,
            Quantity::Acceleration => Motion::Acceleration,
            _ => return None,
        };
        Some(Q { motion, accel_unit: accel_unit.unwrap_or_default() })
    }
}

/// One backbone of a backbone panel.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BackboneSpec {
    pub label: String,
    #[serde(flatten)]
    pub model: ModelSpec,
    /// Response whose maxima form the backbone: `xe`, `xc` or `x`.
    pub response: String,
    /// Mode whose maxima are followed (1, 2, 3).
    pub mode: usize,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PanelSpec {
    /// Letter as in the paper: `a`, `b` ...
    pub id: String,
    /// Short title after the figure number: `Xc/Fe`.
    pub title: String,
    pub kind: PanelKind,
    #[serde(default, flatten)]
    pub model: ModelSpec,
    /// `xe`, `xc` or `x` (mount relative displacement).
    pub response: Option<String>,
    pub quantity: Option<Quantity>,
    /// Amplitudes at which linear curves are frozen, mm p-p.
    #[serde(default)]
    pub frozen_x_pp_mm: Vec<f64>,
    /// Targets of the nonlinear curves: largest mount amplitude on the connected branch.
    #[serde(default)]
    pub x_max_pp_mm: Vec<f64>,
    /// Or force levels, N 0-p.
    #[serde(default)]
    pub force_n: Vec<f64>,
    /// Mark local maxima with circles.
    #[serde(default)]
    pub maxima: bool,
    /// Show isolated branches from the level set (default true).
    #[serde(default = "yes")]
    pub isolated: bool,
    /// Fit orders (ku-fit, fit-table, convergence).
    #[serde(default)]
    pub orders: Vec<usize>,
    /// Backbone panels.
    #[serde(default)]
    pub backbones: Vec<BackboneSpec>,
    /// Fit Duffing and asymmetric backbones (backbone panels).
    #[serde(default)]
    pub classical: bool,
    /// Convergence panels: largest force tried, N.
    pub force_cap_n: Option<f64>,
    /// Nonlinear panels of the mount amplitude: a band from this many parametric-bootstrap
    /// samples of the table's per-amplitude parameters (the table must carry `ln_covariance`,
    /// as `mountfrf estimate` writes it).
    pub uncertainty: Option<usize>,
    /// The bootstrap's seed (default 1).
    pub seed: Option<u64>,
    /// Ad-hoc panels: read the Kelvin–Voigt k, c at the nonlinear peak nearest this frequency
    /// (Hz) instead of the global peak (on a vehicle the global peak is often the body mode).
    pub adhoc_at_hz: Option<f64>,
    /// `quantity = "acceleration"` panels: `m_s2` (m/s^2 0-p, the default) or `g` (0-p).
    pub accel_unit: Option<crate::analysis::response_quantity::AccelUnit>,
}

fn yes() -> bool {
    true
}

/// Every key a `[[panel]]` takes: its own and the model's it may override (serde lists none for
/// a struct with a flattened part).
pub const PANEL_KEYS: &[&str] = &[
    "id",
    "title",
    "kind",
    "response",
    "quantity",
    "frozen_x_pp_mm",
    "x_max_pp_mm",
    "force_n",
    "maxima",
    "isolated",
    "orders",
    "backbones",
    "classical",
    "force_cap_n",
    "uncertainty",
    "seed",
    "adhoc_at_hz",
    "accel_unit",
    "file",
    "target_mount",
    "system",
    "mount",
    "order",
    "force_on",
    "table",
    "m_e_kg",
    "m_c_kg",
    "k_c_n_per_m",
    "c_c_n_s_per_m",
];

/// The parse error, with the keys a panel takes when it names an unknown key in a `[[panel]]`
/// (the caret on that key's line, naming the `[[panel]]` line it belongs to).
fn with_panel_keys(text: &str, e: &toml::de::Error) -> String {
    let Some(span) = e.span() else { return e.to_string() };
    let in_panel = text.get(span.clone()).is_some_and(|t| t.trim_start().starts_with("[[panel]]"));
    if !(in_panel && e.message().starts_with("unknown field") && !e.message().contains("expected")) {
        return e.to_string();
    }
    let keys = format!("a [[panel]] takes: {}", PANEL_KEYS.join(", "));
    let line_of = |at: usize| text[..at].matches('\n').count() + 1;
    let panel_line = line_of(span.start + text[span.clone()].len() - text[span.clone()].trim_start().len());
    let name = e.message().split('`').nth(1).unwrap_or_default();
    let mut at = span.start;
    let key_line = text[span.clone()].split_inclusive('\n').find_map(|line| {
        let start = at;
        at += line.len();
        let key = line.trim_start();
        let bare = key.strip_prefix(name).or_else(|| key.strip_prefix(&format!("\"{name}\"")));
        bare.filter(|rest| rest.trim_start().starts_with('='))
            .map(|_| (start + line.len() - key.len(), line.trim_end()))
    });
    let Some((key_at, line)) = key_line.filter(|_| !name.is_empty()) else { return format!("{e}{keys}") };
    let (n, indent) = (line_of(key_at), line.len() - line.trim_start().len());
    let width = n.to_string().len();
    format!(
        "TOML parse error at line {n}, column {}\n{:width$} |\n{n} | {line}\n{:width$} | {}{}\nunknown field `{name}` in the [[panel]] at line {panel_line}\n{keys}",
        indent + 1,
        "",
        "",
        " ".repeat(indent),
        "^".repeat(name.len().max(1)),
    )
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// `fig5`, `table2` ...
    pub id: String,
    /// `Fig. 5`
    pub title: String,
    #[serde(default)]
    pub caption: String,
    #[serde(default)]
    pub model: ModelSpec,
    #[serde(default)]
    pub band: Band,
    #[serde(rename = "panel", default)]
    pub panels: Vec<PanelSpec>,
    /// A design study of the model instead of panels: the fields it varies and the forcing.
    #[serde(default)]
    pub study: Option<StudySpec>,
    /// Show the (w, X) level-set picture of the nonlinear panels (default true).
    #[serde(default = "yes")]
    pub level_set: bool,
    /// Where the file was read from (set by the loader).
    #[serde(skip)]
    pub source: PathBuf,
}

#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{path}: cannot read the scenario: {error}")]
    Read { path: String, error: std::io::Error },
    #[error("{path}: {message}")]
    Parse { path: String, message: String },
    #[error("{path}: {field}: {message}")]
    Invalid { path: String, field: String, message: String },
}

/// `[study]`: one model varied over named fields (`[[study.vary]]`, several make a grid), every
/// case solved at one forcing, as `mountfrf study` does.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StudySpec {
    #[serde(default)]
    pub vary: Vec<StudyVary>,
    /// The force of every case, N 0-p; or
    pub force_n: Option<f64>,
    /// the `X_max` target of every case, mm p-p.
    pub x_max_pp_mm: Option<f64>,
    /// `level-set` (default: the full check of `sweep`) or `residual` (|G - F|/F only).
    pub check: Option<String>,
}

/// A varied field: `values = [...]`, or `from`, `to`, `steps` (and `log = true`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StudyVary {
    /// `m_e_kg`, `m_c_kg`, `k_c_n_per_m`, `c_c_n_s_per_m`, `x_max_pp_mm`, `force_n`, `k_u.a1`,
    /// `table.k_u_n_per_mm[2]` ... (as `mountfrf study --vary`).
    pub field: String,
    pub values: Option<Vec<f64>>,
    pub from: Option<f64>,
    pub to: Option<f64>,
    pub steps: Option<usize>,
    #[serde(default)]
    pub log: bool,
}

impl StudySpec {
    /// The forcing of every case (validated: exactly one of `force_n` and `x_max_pp_mm`).
    pub fn forcing(&self) -> crate::analysis::report::Forcing {
        use crate::analysis::report::Forcing;
        match (self.force_n, self.x_max_pp_mm) {
            (Some(f), _) => Forcing::ForceN(f),
            (None, Some(x)) => Forcing::XMaxPpMm(x),
            (None, None) => unreachable!("a validated study has force_n or x_max_pp_mm"),
        }
    }
}

impl StudyVary {
    /// The `FIELD=VALUES` text of `--vary` this entry stands for.
    pub fn as_vary_text(&self) -> Result<String, String> {
        match (&self.values, self.from, self.to, self.steps) {
            (Some(v), None, None, None) if !v.is_empty() => {
                Ok(format!("{}={}", self.field, v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(",")))
            }
            (None, Some(a), Some(b), Some(n)) => {
                Ok(format!("{}={}{a}:{b}:{n}", self.field, if self.log { "log:" } else { "" }))
            }
            _ => Err("give `values = [...]`, or `from`, `to` and `steps`".into()),
        }
    }
}

impl Scenario {
    fn validate_study(&self, st: &StudySpec) -> Result<(), ScenarioError> {
        if st.vary.is_empty() {
            return Err(self.invalid("study.vary", "a study needs at least one [[study.vary]]"));
        }
        for (i, v) in st.vary.iter().enumerate() {
            v.as_vary_text().map_err(|why| self.invalid(format!("study.vary[{i}] ({})", v.field), why))?;
        }
        if st.force_n.is_some() == st.x_max_pp_mm.is_some() {
            return Err(self.invalid("study", "give either force_n or x_max_pp_mm (the forcing of every case)"));
        }
        if !matches!(st.check.as_deref(), None | Some("level-set") | Some("residual")) {
            return Err(self.invalid("study.check", "`level-set` or `residual`"));
        }
        Ok(())
    }
}

impl Scenario {
    pub fn from_file(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path)
            .map_err(|error| ScenarioError::Read { path: path.display().to_string(), error })?;
        Scenario::from_toml_str(&text, path)
    }

    pub fn from_toml_str(text: &str, path: &Path) -> Result<Scenario, ScenarioError> {
        let name = path.display().to_string();
        let mut s: Scenario = toml::from_str(text)
            .map_err(|e| ScenarioError::Parse { path: name.clone(), message: with_panel_keys(text, &e) })?;
        s.source = path.to_path_buf();
        s.validate()?;
        Ok(s)
    }

    fn invalid(&self, field: impl Into<String>, message: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid { path: self.source.display().to_string(), field: field.into(), message: message.into() }
    }

    pub fn validate(&self) -> Result<(), ScenarioError> {
        if self.id.is_empty() || !self.id.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
            return Err(
                self.invalid("id", format!("`{}`: use letters, digits, `_` or `-` (it names output files)", self.id))
            );
        }
        self.validate_band()?;
        if self.panels.is_empty() && self.study.is_none() {
            return Err(self.invalid("panel", "no [[panel]] and no [study]: a scenario computes at least one panel"));
        }
        if let Some(st) = &self.study {
            if !self.panels.is_empty() {
                return Err(self.invalid(
                    "study",
                    format!(
                        "a scenario is a [study] or [[panel]]s, and this one has both ({} panel(s) would be dropped): put the study in a scenario of its own",
                        self.panels.len()
                    ),
                ));
            }
            self.validate_study(st)?;
        }
        self.validate_model("model", &self.model)?;
        self.refuse_beside_file("model", &self.model, &self.model)?;
        let mut seen = std::collections::HashSet::new();
        for (i, p) in self.panels.iter().enumerate() {
            if !seen.insert(p.id.clone()) {
                return Err(self.invalid(format!("panel[{i}] ({}).id", p.id), "two panels share this id"));
            }
            self.validate_panel(i, p)?;
        }
        Ok(())
    }

    /// The frequency band: finite, positive, low to high, a sensible number of points.
    fn validate_band(&self) -> Result<(), ScenarioError> {
        let b = &self.band;
        for (field, v) in [("band.from_hz", b.from_hz), ("band.to_hz", b.to_hz)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(self.invalid(field, format!("{v}: a frequency in Hz, finite and positive")));
            }
        }
        if b.from_hz >= b.to_hz {
            return Err(self.invalid(
                "band",
                format!("from_hz = {} is not below to_hz = {}: give the band low to high", b.from_hz, b.to_hz),
            ));
        }
        if b.points < 2 || b.points > 200_000 {
            return Err(self.invalid("band.points", format!("{}: give 2 ... 200000 frequencies", b.points)));
        }
        Ok(())
    }

    /// One panel (the `i`th): its model, response, lists and what its kind needs.
    fn validate_panel(&self, i: usize, p: &PanelSpec) -> Result<(), ScenarioError> {
        let at = |f: &str| format!("panel[{i}] ({}).{f}", p.id);
        let m = p.model.over(&self.model);
        self.validate_model(&at("model"), &p.model)?;
        self.refuse_beside_file(&at("model"), &p.model, &m)?;
        if m.file.is_some() {
            // The responses are the model file's coordinates and mounts, checked once it is read.
            if p.response.is_none() && matches!(p.kind, PanelKind::Nonlinear | PanelKind::LinearFrf | PanelKind::AdHoc)
            {
                return Err(self.invalid(at("response"), "which response: a coordinate or a mount of the model file"));
            }
            positive_all(self, &at, p)?;
            self.validate_panel_kind(p, &at)?;
            return self.validate_backbones(p, &m, &at);
        }
        if let Some(r) = &p.response {
            let known = match m.system {
                Some(SystemKind::A) => vec!["xe", "x"],
                _ => vec!["xe", "xc", "x"],
            };
            if !known.contains(&r.as_str()) {
                return Err(self.invalid(at("response"), format!("`{r}`: one of {}", known.join(", "))));
            }
            if p.kind == PanelKind::Stepped && r != "x" {
                return Err(self.invalid(
                    at("response"),
                    format!("`{r}`: a stepped-sine panel records the mount amplitude X the sweep follows: give `x`, or leave `response` out"),
                ));
            }
        }
        let positive = |field: &str, v: &[f64]| -> Result<(), ScenarioError> {
            for &x in v {
                if !(x.is_finite() && x > 0.0) {
                    return Err(self.invalid(at(field), format!("{x}: values must be finite and positive")));
                }
            }
            Ok(())
        };
        positive("frozen_x_pp_mm", &p.frozen_x_pp_mm)?;
        positive("x_max_pp_mm", &p.x_max_pp_mm)?;
        positive("force_n", &p.force_n)?;
        let needs_system =
            !matches!(p.kind, PanelKind::Stiffness | PanelKind::KuFit | PanelKind::FitTable | PanelKind::Backbone);
        if needs_system && m.system.is_none() {
            return Err(
                self.invalid(at("system"), "no system: set `system = \"a\"` or `\"b\"` in [model] or the panel")
            );
        }
        if m.mount.is_none() && p.kind != PanelKind::Backbone {
            return Err(self.invalid(at("mount"), "no mount: set `mount = \"inertia-track\"` or `\"free-decoupler\"`"));
        }
        self.validate_panel_kind(p, &at)?;
        self.validate_backbones(p, &m, &at)
    }

    /// The backbones of a backbone panel: each a system and a mount, or a model file (whose
    /// responses are checked once it is read); modes count from 1.
    fn validate_backbones(
        &self,
        p: &PanelSpec,
        m: &ModelSpec,
        at: &dyn Fn(&str) -> String,
    ) -> Result<(), ScenarioError> {
        for (k, bb) in p.backbones.iter().enumerate() {
            let bm = bb.model.over(m);
            self.validate_model(&at(&format!("backbones[{k}]")), &bb.model)?;
            if bm.file.is_some() && (bb.model.system.is_some() || bb.model.mount.is_some()) {
                return Err(self.invalid(
                    at(&format!("backbones[{k}]")),
                    "this backbone sets `system`/`mount` but a model file applies to it (the file would win): give the file only in the backbones that use it",
                ));
            }
            self.refuse_beside_file(&at(&format!("backbones[{k}]")), &bb.model, &bm)?;
            if bm.file.is_none() && (bm.system.is_none() || bm.mount.is_none()) {
                return Err(self.invalid(at(&format!("backbones[{k}]")), "needs a system and a mount, or a model file"));
            }
            if bb.mode == 0 {
                return Err(self.invalid(at(&format!("backbones[{k}].mode")), "modes count from 1"));
            }
        }
        Ok(())
    }

    /// What a panel of each kind needs beyond the common fields; `at` names a field of it.
    fn validate_panel_kind(&self, p: &PanelSpec, at: &dyn Fn(&str) -> String) -> Result<(), ScenarioError> {
        match p.kind {
            PanelKind::LinearFrf if p.frozen_x_pp_mm.is_empty() => {
                return Err(self.invalid(at("frozen_x_pp_mm"), "a linear-frf panel needs the amplitudes to freeze at"))
            }
            PanelKind::Nonlinear | PanelKind::Stepped if p.x_max_pp_mm.is_empty() == p.force_n.is_empty() => {
                return Err(self.invalid(at("x_max_pp_mm"), "give either x_max_pp_mm or force_n (one list)"))
            }
            _ if p.adhoc_at_hz.is_some() && p.kind != PanelKind::AdHoc => {
                return Err(self.invalid(at("adhoc_at_hz"), "adhoc_at_hz belongs to ad-hoc panels"))
            }
            PanelKind::AdHoc
                if p.adhoc_at_hz.is_some_and(|f| {
                    !(f.is_finite() && f >= self.band.from_hz.min(self.band.to_hz) && f <= self.band.from_hz.max(self.band.to_hz))
                }) =>
            {
                return Err(self.invalid(
                    at("adhoc_at_hz"),
                    &format!("{} Hz: give a frequency inside the band ({} to {} Hz)", p.adhoc_at_hz.unwrap_or(f64::NAN), self.band.from_hz, self.band.to_hz),
                ))
            }
            PanelKind::AdHoc if p.x_max_pp_mm.len() != 1 => {
                return Err(self.invalid(at("x_max_pp_mm"), "an ad-hoc panel compares at one X_max: give one value"))
            }
            PanelKind::Backbone if p.backbones.is_empty() => {
                return Err(self.invalid(at("backbones"), "a backbone panel needs at least one [[panel.backbones]]"))
            }
            PanelKind::Backbone if p.x_max_pp_mm.len() < 3 && p.force_n.len() < 3 => {
                return Err(self.invalid(
                    at("force_n"),
                    "a backbone needs at least 3 force levels (force_n, or X_max targets in x_max_pp_mm)",
                ))
            }
            _ if p.uncertainty.is_some() && !(p.kind == PanelKind::Nonlinear && p.quantity == Some(Quantity::Amplitude)) => {
                return Err(self.invalid(
                    at("uncertainty"),
                    "an uncertainty band is drawn on a nonlinear panel of the mount amplitude (quantity = \"amplitude\")",
                ))
            }
            _ if p.uncertainty == Some(0) => {
                return Err(self.invalid(at("uncertainty"), "give the number of bootstrap samples (at least 1)"))
            }
            _ if matches!(p.quantity, Some(Quantity::Velocity | Quantity::Acceleration)) && p.kind != PanelKind::Nonlinear => {
                return Err(self.invalid(
                    at("quantity"),
                    "velocity and acceleration are drawn on nonlinear panels: set `kind = \"nonlinear\"`, or use `amplitude`",
                ))
            }
            _ if p.accel_unit.is_some() && p.quantity != Some(Quantity::Acceleration) => {
                return Err(self.invalid(at("accel_unit"), "accel_unit belongs to panels of `quantity = \"acceleration\"`"))
            }
            PanelKind::LinearFrf | PanelKind::Nonlinear | PanelKind::AdHoc if p.response.is_none() => {
                return Err(self.invalid(at("response"), "which response: `xe`, `xc` or `x`"))
            }
            _ => {}
        }
        Ok(())
    }

    /// The fields of systems A and B that `own` (one level of the scenario) sets where a model
    /// file applies (`merged`): the file would silently win over them.
    fn refuse_beside_file(&self, field: &str, own: &ModelSpec, merged: &ModelSpec) -> Result<(), ScenarioError> {
        let Some(file) = &merged.file else { return Ok(()) };
        let given = [
            ("system", own.system.is_some()),
            ("mount", own.mount.is_some()),
            ("force_on", own.force_on.is_some()),
            ("table", own.table.is_some()),
            ("m_e_kg", own.m_e_kg.is_some()),
            ("m_c_kg", own.m_c_kg.is_some()),
            ("k_c_n_per_m", own.k_c_n_per_m.is_some()),
            ("c_c_n_s_per_m", own.c_c_n_s_per_m.is_some()),
        ];
        match given.iter().find(|g| g.1) {
            Some((key, _)) => Err(self.invalid(
                format!("{field}.{key}"),
                format!(
                    "`{key}` belongs to systems A and B, but the model file {} applies here and would be used instead: leave `{key}` out (the file gives the bodies, mounts, tables and forces), or drop `file` for system A or B",
                    file.display()
                ),
            )),
            None => Ok(()),
        }
    }

    fn validate_model(&self, field: &str, m: &ModelSpec) -> Result<(), ScenarioError> {
        if let Some(o) = m.order {
            if o == 0 || o > 8 {
                return Err(self.invalid(format!("{field}.order"), format!("{o}: a polynomial order 1 ... 8")));
            }
        }
        for (name, v) in [
            ("m_e_kg", m.m_e_kg),
            ("m_c_kg", m.m_c_kg),
            ("k_c_n_per_m", m.k_c_n_per_m),
            ("c_c_n_s_per_m", m.c_c_n_s_per_m),
        ] {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0) {
                    return Err(self.invalid(format!("{field}.{name}"), format!("{v}: must be finite and positive")));
                }
            }
        }
        Ok(())
    }

    /// A table path as given, resolved against the scenario's folder.
    pub fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.source.parent().unwrap_or(Path::new(".")).join(p)
        }
    }
}
