//! An unknown key in a `[[panel]]` is bad input that lists the keys a panel takes, and that
//! list is the panel's keys: each one is known, and every key a panel has is in it.

use mountfrf::app::scenario::{PanelSpec, Scenario, PANEL_KEYS};
use std::path::Path;

const HEAD: &str = "id = \"t\"\ntitle = \"T\"\n[model]\nsystem = \"a\"\nmount = \"inertia-track\"\n[[panel]]\nid = \"a\"\ntitle = \"X\"\nkind = \"linear-frf\"\nresponse = \"x\"\nfrozen_x_pp_mm = [1.0]\n";

fn parse(extra: &str) -> Result<Scenario, String> {
    Scenario::from_toml_str(&format!("{HEAD}{extra}"), Path::new("t.toml")).map_err(|e| e.to_string())
}

#[test]
fn an_unknown_panel_key_lists_the_keys_a_panel_takes() {
    let err = parse("colour = \"red\"\n").unwrap_err();
    assert!(err.contains("unknown field `colour`") && err.contains("a [[panel]] takes: id, title, kind"), "{err}");
    assert!(err.contains("adhoc_at_hz") && err.contains("m_e_kg"), "{err}");
    // Each listed key is one a panel knows (a wrong value is another error, not `unknown field`).
    for key in PANEL_KEYS.iter().filter(|k| !["id", "title", "kind", "response", "frozen_x_pp_mm"].contains(k)) {
        let e = parse(&format!("{key} = {{ x = 1 }}\n")).unwrap_err();
        assert!(!e.contains("unknown field"), "{key}: {e}");
    }
    // And every key of a parsed panel is in the list.
    let s = parse("").unwrap();
    let panel: &PanelSpec = &s.panels[0];
    let v = serde_json::to_value(panel).unwrap();
    for k in v.as_object().unwrap().keys() {
        assert!(PANEL_KEYS.contains(&k.as_str()), "{k} is missing from PANEL_KEYS");
    }
}

#[test]
fn an_unknown_panel_key_is_pointed_at_on_its_own_line_in_the_panel_it_belongs_to() {
    // Two panels, the unknown key (indented) in the second, after known keys: the caret is
    // under the key on its line, and the message names the [[panel]] line it belongs to.
    let second = "\n[[panel]]\nid = \"b\"\ntitle = \"Y\"\nkind = \"linear-frf\"\nresponse = \"x\"\n  colour = \"red\"\nfrozen_x_pp_mm = [1.0]\n";
    let text = format!("{HEAD}{second}");
    let lines: Vec<&str> = text.lines().collect();
    let (key_line, panel_line) = (lines.iter().position(|l| l.contains("colour")).unwrap() + 1, 13);
    assert_eq!(lines[panel_line - 1], "[[panel]]");
    let err = Scenario::from_toml_str(&text, Path::new("t.toml")).map_err(|e| e.to_string()).unwrap_err();
    assert!(err.contains(&format!("at line {key_line}, column 3")), "{err}");
    assert!(err.contains(&format!("{key_line} |   colour = \"red\"")), "{err}");
    let caret = err.lines().find(|l| l.contains('^')).expect("a caret line");
    assert_eq!(caret.find('^'), err.lines().find(|l| l.contains("colour = ")).unwrap().find("colour"), "{err}");
    assert_eq!(caret.matches('^').count(), "colour".len(), "{err}");
    assert!(err.contains(&format!("in the [[panel]] at line {panel_line}")), "{err}");
    assert!(err.contains("a [[panel]] takes: id, title, kind"), "{err}");
}

/// The fields serde accepts in a struct, from its `unknown field` error (`expected one of ...`).
fn accepted<T: serde::de::DeserializeOwned + std::fmt::Debug>(what: &str) -> Vec<String> {
    let e = toml::from_str::<T>("not_a_key_of_any_struct = 1\n").unwrap_err().to_string();
    let list = e.split("expected").nth(1).unwrap_or_else(|| panic!("{what}: no list in `{e}`"));
    list.split('`').skip(1).step_by(2).map(str::to_string).collect()
}

#[test]
fn every_key_the_scenario_parser_accepts_is_documented_in_the_readme() {
    use mountfrf::app::scenario::{Band, ModelSpec, StudySpec, StudyVary};
    let readme = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    let section = readme
        .split("### Every scenario key")
        .nth(1)
        .expect("README: a section `### Every scenario key`")
        .split("\n## ")
        .next()
        .unwrap();
    let mut keys: Vec<(String, String)> = Vec::new();
    for (table, list) in [
        ("[model]", accepted::<ModelSpec>("ModelSpec")),
        ("[band]", accepted::<Band>("Band")),
        ("[study]", accepted::<StudySpec>("StudySpec")),
        ("[[study.vary]]", accepted::<StudyVary>("StudyVary")),
        ("top level", accepted::<Scenario>("Scenario")),
    ] {
        assert!(list.len() >= 3, "{table}: {list:?}");
        keys.extend(list.into_iter().map(|k| (table.to_string(), k)));
    }
    keys.extend(PANEL_KEYS.iter().map(|k| ("[[panel]]".to_string(), k.to_string())));
    // A backbone takes the model's keys (checked above) and its own.
    keys.extend(["label", "response", "mode"].iter().map(|k| ("[[panel.backbones]]".to_string(), k.to_string())));
    assert!(keys.iter().any(|(t, k)| t == "[band]" && k == "points"), "{keys:?}");
    let missing: Vec<String> =
        keys.iter().filter(|(_, k)| !section.contains(&format!("`{k}`"))).map(|(t, k)| format!("{t} {k}")).collect();
    assert!(missing.is_empty(), "README's `Every scenario key` does not document: {}", missing.join(", "));
}
