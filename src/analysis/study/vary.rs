//! What a study varies: a named model field and its values, parsed from `FIELD=VALUES`
//! (`m_e_kg=100:160:7`, `k_c_n_per_m=log:1e4:4e4:5`, `force_n=100,200,300`, `k_u.a1=-30:-10:3`,
//! `table.k_u_n_per_mm[2]=40:60:3`), with errors that name the entry and what is wrong.

use serde::Serialize;

/// A model field a study can vary.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Field {
    /// Engine mass, kg.
    EngineMass,
    /// Chassis mass, kg (system B).
    ChassisMass,
    /// Chassis stiffness, N/m (system B).
    ChassisStiffness,
    /// Chassis damping, N s/m (system B).
    ChassisDamping,
    /// Target largest mount amplitude, mm p-p (the force is solved for).
    XMax,
    /// Force amplitude, N 0-p.
    Force,
    /// Coefficient `a<power>` of a mount parameter's polynomial in table units (N/mm, N s/m or
    /// kg per mm^power of `X` in mm p-p), replacing the fitted one.
    Coefficient { parameter: &'static str, power: usize },
    /// One entry of the mount table (a column at one amplitude, 0-based), refitted.
    TableEntry { column: &'static str, index: usize },
    /// A number of a model file by its path (`body.engine.mass_kg`): only in a model study.
    ModelPath(String),
    /// The factor on a model file's forces: only in a model study.
    ForceScale,
}

/// The mount parameters by name, as the fits and `k_u.a1` write them.
pub const PARAMETERS: [&str; 6] = ["k_r", "c_r", "k_u", "c_ie", "m_ie", "c_de"];

/// The mount table's columns, as its TOML writes them.
pub const TABLE_COLUMNS: [&str; 6] =
    ["k_r_n_per_mm", "c_r_n_s_per_m", "k_u_n_per_mm", "c_ie_n_s_per_m", "m_ie_kg", "c_de_n_s_per_m"];

/// The names a study knows besides coefficients and table entries.
pub const BODY_FIELDS: [&str; 6] = ["m_e_kg", "m_c_kg", "k_c_n_per_m", "c_c_n_s_per_m", "x_max_pp_mm", "force_n"];

/// The most values one field may take.
pub const MAX_STEPS: usize = 100_000;

#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[error("`{spec}`: {why}")]
pub struct VaryError {
    /// The entry as given (`m_e_kg=100:160:0`).
    pub spec: String,
    pub why: String,
}

/// One varied field and its values, in order.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Vary {
    /// The field's name as given (`m_e_kg`, `k_u.a1`): the key of `values` in every case.
    pub name: String,
    /// The entry as given (`m_e_kg=100:160:7`), for messages.
    pub spec: String,
    pub field: Field,
    pub values: Vec<f64>,
}

impl Vary {
    /// Parses `FIELD=VALUES`: a list `v1,v2,...`, a linear range `FROM:TO:STEPS` or a
    /// logarithmic one `log:FROM:TO:STEPS` (both ends included).
    pub fn parse(spec: &str) -> Result<Vary, VaryError> {
        let err = |why: String| VaryError { spec: spec.to_string(), why };
        let (name, values) = spec
            .split_once('=')
            .ok_or_else(|| err("give FIELD=VALUES, e.g. m_e_kg=100:160:7 or m_e_kg=100,130,160".into()))?;
        let name = name.trim();
        let field = parse_field(name).map_err(err)?;
        let values = parse_values(values.trim()).map_err(err)?;
        for &v in &values {
            check_value(&field, name, v).map_err(err)?;
        }
        Ok(Vary { name: name.to_string(), spec: spec.to_string(), field, values })
    }
}

fn parse_field(name: &str) -> Result<Field, String> {
    let known = || {
        format!(
            "known fields: {}, a mount coefficient <parameter>.a<power> ({}), or a table entry table.<column>[i] ({})",
            BODY_FIELDS.join(", "),
            PARAMETERS.join(", "),
            TABLE_COLUMNS.join(", ")
        )
    };
    Ok(match name {
        "m_e_kg" => Field::EngineMass,
        "m_c_kg" => Field::ChassisMass,
        "k_c_n_per_m" => Field::ChassisStiffness,
        "c_c_n_s_per_m" => Field::ChassisDamping,
        "x_max_pp_mm" => Field::XMax,
        "force_n" => Field::Force,
        _ if name.starts_with("table.") => {
            let rest = &name["table.".len()..];
            let (column, index) = rest.strip_suffix(']').and_then(|r| r.split_once('[')).ok_or_else(|| {
                format!("a table entry is table.<column>[i], e.g. table.k_u_n_per_mm[2]; {}", known())
            })?;
            let column = TABLE_COLUMNS
                .iter()
                .find(|c| **c == column)
                .ok_or_else(|| format!("unknown table column `{column}`; {}", known()))?;
            let index = index.parse().map_err(|_| format!("`{index}` is no column index (0, 1, 2 ...)"))?;
            Field::TableEntry { column, index }
        }
        _ => match name.split_once(".a") {
            Some((p, power)) => {
                let parameter = PARAMETERS
                    .iter()
                    .find(|q| **q == p)
                    .ok_or_else(|| format!("unknown mount parameter `{p}`; {}", known()))?;
                let power = power.parse().map_err(|_| format!("`a{power}` is no coefficient (a0, a1, a2 ...)"))?;
                Field::Coefficient { parameter, power }
            }
            None => return Err(format!("unknown field `{name}`; {}", known())),
        },
    })
}

fn number(text: &str, what: &str) -> Result<f64, String> {
    let v: f64 = text.trim().parse().map_err(|_| format!("{what} `{text}` is not a number"))?;
    if !v.is_finite() {
        return Err(format!("{what} `{text}` is not finite"));
    }
    Ok(v)
}

/// The values of `v1,v2,...`, `FROM:TO:STEPS` or `log:FROM:TO:STEPS`.
pub fn parse_values(text: &str) -> Result<Vec<f64>, String> {
    if text.is_empty() {
        return Err("no values: give a list v1,v2,... or FROM:TO:STEPS or log:FROM:TO:STEPS".into());
    }
    let (log, range) = match text.strip_prefix("log:") {
        Some(r) => (true, r),
        None => (false, text),
    };
    if !log && !range.contains(':') {
        let values: Vec<f64> = text.split(',').map(|v| number(v, "value")).collect::<Result<_, _>>()?;
        if values.len() > MAX_STEPS {
            return Err(format!("{} values: at most {MAX_STEPS} per field", values.len()));
        }
        return Ok(values);
    }
    let parts: Vec<&str> = range.split(':').collect();
    let [from, to, steps] = parts[..] else {
        return Err(format!("a range is FROM:TO:STEPS or log:FROM:TO:STEPS, got {} parts", parts.len()));
    };
    let (from, to) = (number(from, "FROM")?, number(to, "TO")?);
    let steps: usize = steps.trim().parse().map_err(|_| format!("STEPS `{steps}` is not a whole number"))?;
    match steps {
        n if n > MAX_STEPS => return Err(format!("{n} steps: at most {MAX_STEPS} per field")),
        0 => return Err("zero steps: a range needs STEPS >= 1 (1 only when FROM = TO)".into()),
        1 if from != to => return Err(format!("one step cannot span {from} to {to}: give STEPS >= 2")),
        _ => {}
    }
    if log && (from <= 0.0 || to <= 0.0) {
        return Err(format!("a logarithmic range needs FROM and TO > 0, got {from} and {to}"));
    }
    let at = |k: usize| {
        let t = if steps == 1 { 0.0 } else { k as f64 / (steps - 1) as f64 };
        match (k, log) {
            (0, _) => from,
            (k, _) if k == steps - 1 => to,
            (_, true) => (from.ln() + t * (to.ln() - from.ln())).exp(),
            (_, false) => from + t * (to - from),
        }
    };
    Ok((0..steps).map(at).collect())
}

/// Values the physics excludes, named with the field.
pub fn check_value(field: &Field, name: &str, v: f64) -> Result<(), String> {
    let why = match field {
        Field::EngineMass | Field::ChassisMass => "a mass must be positive",
        Field::ChassisStiffness => "a stiffness must be positive",
        Field::XMax => "X_max must be a positive amplitude (mm p-p)",
        Field::Force => "a force amplitude must be positive",
        Field::ForceScale => "a force scale must be positive",
        Field::ChassisDamping if v < 0.0 => return Err(format!("{name} = {v}: a damping must not be negative")),
        // A coefficient may have any sign; a refitted table says itself what is wrong.
        Field::ChassisDamping | Field::Coefficient { .. } | Field::TableEntry { .. } => return Ok(()),
        // The model file says itself what is wrong.
        Field::ModelPath(_) => return Ok(()),
    };
    if v <= 0.0 {
        return Err(format!("{name} = {v}: {why}"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_lists_and_logs() {
        let v = Vary::parse("m_e_kg=100:160:7").unwrap();
        assert_eq!(v.values, vec![100.0, 110.0, 120.0, 130.0, 140.0, 150.0, 160.0]);
        assert_eq!(v.field, Field::EngineMass);
        let v = Vary::parse("k_c_n_per_m=log:1e4:1e6:3").unwrap();
        assert_eq!(v.values[0], 1e4);
        assert!((v.values[1] - 1e5).abs() < 1e-6);
        assert_eq!(v.values[2], 1e6);
        assert_eq!(Vary::parse("force_n=100, 200").unwrap().values, vec![100.0, 200.0]);
        assert_eq!(Vary::parse("m_e_kg=120:120:1").unwrap().values, vec![120.0]);
        let v = Vary::parse("k_u.a1=-30:-10:3").unwrap();
        assert_eq!(v.field, Field::Coefficient { parameter: "k_u", power: 1 });
        let v = Vary::parse("table.k_u_n_per_mm[2]=40,50").unwrap();
        assert_eq!(v.field, Field::TableEntry { column: "k_u_n_per_mm", index: 2 });
        assert_eq!(Vary::parse("c_c_n_s_per_m=0,100").unwrap().values, vec![0.0, 100.0]);
    }

    #[test]
    fn malformed_entries_say_what_is_wrong() {
        let msg = |s: &str| Vary::parse(s).unwrap_err().to_string();
        for (spec, needle) in [
            ("m_x_kg=1:2:3", "unknown field `m_x_kg`"),
            ("m_e_kg", "FIELD=VALUES"),
            ("m_e_kg=100:160:0", "zero steps"),
            ("m_e_kg=100:160", "FROM:TO:STEPS"),
            ("m_e_kg=100:abc:3", "TO `abc` is not a number"),
            ("m_e_kg=100:160:2.5", "STEPS `2.5`"),
            ("m_e_kg=-100:160:3", "m_e_kg = -100: a mass must be positive"),
            ("m_c_kg=0", "a mass must be positive"),
            ("k_c_n_per_m=log:0:10:3", "logarithmic range needs FROM and TO > 0"),
            ("c_c_n_s_per_m=-1", "must not be negative"),
            ("x_max_pp_mm=0", "X_max must be a positive"),
            ("k_q.a1=1", "unknown mount parameter `k_q`"),
            ("k_u.ax=1", "`ax` is no coefficient"),
            ("table.k_u[1]=3", "unknown table column `k_u`"),
            ("m_e_kg=100:160:1", "one step cannot span"),
            ("m_e_kg=", "no values"),
            ("m_e_kg=1:2:1000000", "at most 100000 per field"),
        ] {
            let m = msg(spec);
            assert!(m.contains(needle) && m.contains(spec), "{spec}: {m}");
        }
    }
}
