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
