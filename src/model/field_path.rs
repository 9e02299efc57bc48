//! Numbers of a model file by path (`body.engine.mass_kg`, `spring[0].k_n_per_m`,
//! `force[0].amplitude_n`): an array of tables is entered by index (`[0]`) or by the `name` of
//! an entry (`.engine`). Pure: works on the parsed TOML.

/// One step of a path: a key of a table, or an index into an array (also walked by the
/// format-keeping editor of `app::rig_record`).
#[derive(Clone, Debug, PartialEq)]
pub enum Step {
    Key(String),
    Index(usize),
}

pub fn steps(path: &str) -> Result<Vec<Step>, String> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (key, mut rest) = part.split_once('[').map_or((part, ""), |(k, r)| (k, r));
        if key.is_empty() && out.is_empty() || part.is_empty() {
            return Err(format!("`{path}` is no field path (e.g. body.engine.mass_kg or spring[0].k_n_per_m)"));
        }
        if !key.is_empty() {
            out.push(Step::Key(key.to_string()));
        }
        while !rest.is_empty() {
            let (index, after) = rest.split_once(']').ok_or_else(|| format!("`{path}`: a `[` without `]`"))?;
            let i = index.parse().map_err(|_| format!("`{path}`: `[{index}]` is no index (0, 1, 2 ...)"))?;
            out.push(Step::Index(i));
            rest = after.strip_prefix('[').unwrap_or(after);
            if !after.is_empty() && !after.starts_with('[') {
                return Err(format!("`{path}`: `{after}` after `]`"));
            }
        }
    }
    Ok(out)
}

/// The keys of a table, or the names of an array's entries, for messages.
fn known(v: &toml::Value) -> String {
    match v {
        toml::Value::Table(t) => format!("keys: {}", t.keys().cloned().collect::<Vec<_>>().join(", ")),
        toml::Value::Array(a) => {
            let names: Vec<String> = a
                .iter()
                .enumerate()
                .map(|(i, e)| e.get("name").and_then(|n| n.as_str()).map_or(format!("[{i}]"), |n| n.to_string()))
                .collect();
            format!("{} entries: {}", a.len(), names.join(", "))
        }
        _ => "not a table".to_string(),
    }
}

/// The position of a step in `v`, or why there is none.
fn find(v: &toml::Value, step: &Step, walked: &str) -> Result<Option<usize>, String> {
    let missing = |what: String| Err(format!("{walked} has no {what} ({})", known(v)));
    match (v, step) {
        (toml::Value::Table(t), Step::Key(k)) => {
            if t.contains_key(k) {
                Ok(None)
            } else {
                missing(format!("`{k}`"))
            }
        }
        (toml::Value::Array(a), Step::Key(k)) => {
            match a.iter().position(|e| e.get("name").and_then(|n| n.as_str()) == Some(k)) {
                Some(i) => Ok(Some(i)),
                None => missing(format!("entry named `{k}`")),
            }
        }
        (toml::Value::Array(a), Step::Index(i)) if *i < a.len() => Ok(Some(*i)),
        (_, Step::Index(i)) => missing(format!("entry [{i}]")),
        (_, Step::Key(k)) => missing(format!("`{k}`")),
    }
}

/// Sets the number at `path` to `value`. The path must exist and end at a floating-point number
/// (an integer such as a mount's `order` is a setting, not varied continuously).
pub fn set_number(doc: &mut toml::Value, path: &str, value: f64) -> Result<(), String> {
    let steps = steps(path)?;
    let mut cur = doc;
    let mut walked = "the model file".to_string();
    for (n, step) in steps.iter().enumerate() {
        let at = find(cur, step, &walked)?;
        cur = match (at, step) {
            (None, Step::Key(k)) => cur.get_mut(k.as_str()).expect("found"),
            (Some(i), _) => cur.get_mut(i).expect("found"),
            (None, Step::Index(_)) => unreachable!("an index is found in an array"),
        };
        walked = match step {
            Step::Key(k) if n == 0 => k.clone(),
            Step::Key(k) => format!("{walked}.{k}"),
            Step::Index(i) => format!("{walked}[{i}]"),
        };
    }
    match cur {
        toml::Value::Float(x) => {
            *x = value;
            Ok(())
        }
        toml::Value::Integer(_) => {
            Err(format!("{path} is an integer setting, not a continuous number: it cannot be varied"))
        }
        other => Err(format!("{path} is not a number (it is a {})", other.type_str())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = r#"
[[body]]
name = "engine"
mass_kg = 180.0
[[spring]]
k_n_per_m = 20e3
[[mount]]
name = "front"
order = 3
"#;

    #[test]
    fn paths_by_name_and_index() {
        let mut doc: toml::Value = toml::from_str(TEXT).unwrap();
        set_number(&mut doc, "body.engine.mass_kg", 150.0).unwrap();
        set_number(&mut doc, "spring[0].k_n_per_m", 1e4).unwrap();
        set_number(&mut doc, "body[0].mass_kg", 151.0).unwrap();
        assert_eq!(doc["body"][0]["mass_kg"].as_float(), Some(151.0));
        assert_eq!(doc["spring"][0]["k_n_per_m"].as_float(), Some(1e4));
    }

    #[test]
    fn bad_paths_say_what_exists() {
        let mut doc: toml::Value = toml::from_str(TEXT).unwrap();
        let e = set_number(&mut doc, "body.engin.mass_kg", 1.0).unwrap_err();
        assert!(e.contains("engin") && e.contains("engine"), "{e}");
        let e = set_number(&mut doc, "spring[3].k_n_per_m", 1.0).unwrap_err();
        assert!(e.contains("[3]"), "{e}");
        let e = set_number(&mut doc, "mount.front.order", 2.0).unwrap_err();
        assert!(e.contains("integer"), "{e}");
        let e = set_number(&mut doc, "mount.front.name", 2.0).unwrap_err();
        assert!(e.contains("not a number"), "{e}");
        assert!(set_number(&mut doc, "body..mass_kg", 1.0).is_err());
    }
}
