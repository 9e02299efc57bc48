//! The architecture holds: every module imports only from its own layer or a lower one, the
//! peer layers (analysis and estimate; app and sinks) do not import each other, `anyhow` stays
//! in the binary's `commands/`, and no function runs past about 80 lines without saying why.

use std::path::{Path, PathBuf};

/// The library's layers, lowest first; layers of one rank are peers that must not import each
/// other.
const LAYERS: [(&str, u8); 7] =
    [("model", 0), ("solve", 1), ("analysis", 2), ("estimate", 2), ("figure", 3), ("app", 4), ("sinks", 4)];

fn rank(layer: &str) -> Option<u8> {
    LAYERS.iter().find(|(l, _)| *l == layer).map(|(_, r)| *r)
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// The layer a file belongs to (`src/solve/continuation/mod.rs` -> `solve`).
fn layer_of(path: &Path) -> Option<String> {
    let rel = path.strip_prefix(src()).ok()?;
    let first = rel.components().next()?.as_os_str().to_str()?.to_string();
    rel.components().nth(1).map(|_| first)
}

/// Every layer a piece of code names with `crate::<layer>`, in `use` lines and in paths alike.
fn crate_imports(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let code = line.split("//").next().unwrap_or("");
        let mut rest = code;
        while let Some(i) = rest.find("crate::") {
            let after = &rest[i + "crate::".len()..];
            let name: String = after.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
            if !name.is_empty() {
                out.push((n + 1, name));
            }
            rest = after;
        }
    }
    out
}

/// The rule for an import of layer `to` from a file of layer `from`.
fn allowed(from: &str, to: &str) -> bool {
    match (rank(from), rank(to)) {
        (Some(a), Some(b)) => from == to || b < a,
        _ => false,
    }
}

#[test]
fn the_rule_itself_rejects_upward_and_peer_imports() {
    assert!(allowed("app", "figure") && allowed("sinks", "solve") && allowed("solve", "model"));
    assert!(!allowed("model", "solve"), "upward");
    assert!(!allowed("app", "sinks") && !allowed("sinks", "app"), "peers");
    assert!(!allowed("analysis", "estimate") && !allowed("estimate", "analysis"), "peers");
    assert!(!allowed("figure", "app"), "upward");
    let found =
        crate_imports("use crate::sinks::terminal; // crate::model is fine in a comment\nlet p = crate::app::x;");
    assert_eq!(found, vec![(1, "sinks".to_string()), (2, "app".to_string())]);
}

#[test]
fn every_import_respects_the_layers() {
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    let mut broken = Vec::new();
    let mut checked = 0;
    for f in &files {
        let Some(layer) = layer_of(f) else { continue };
        if layer == "commands" {
            continue; // the binary, on top of everything
        }
        assert!(rank(&layer).is_some(), "{} is in no known layer: add `{layer}` to LAYERS", f.display());
        let text = std::fs::read_to_string(f).unwrap();
        for (line, to) in crate_imports(&text) {
            checked += 1;
            if !allowed(&layer, &to) {
                broken.push(format!("{}:{line}: `{layer}` imports `crate::{to}`", f.display()));
            }
        }
    }
    assert!(checked > 100, "only {checked} imports found: is the scan reading the sources?");
    assert!(broken.is_empty(), "imports that break the layers:\n{}", broken.join("\n"));
}

#[test]
fn anyhow_only_in_commands() {
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    let offenders: Vec<String> = files
        .iter()
        .filter(|f| layer_of(f).as_deref() != Some("commands"))
        .filter(|f| std::fs::read_to_string(f).unwrap().contains("anyhow"))
        .map(|f| f.display().to_string())
        .collect();
    assert!(offenders.is_empty(), "anyhow outside commands/: {offenders:?}");
}

/// Functions of more than `limit` lines (from `fn` to its closing brace) whose doc comment or
/// first lines do not say why (`Long:`).
fn long_functions(text: &str, limit: usize) -> Vec<(usize, usize)> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        let t = line.trim_start();
        let is_fn = ["fn ", "pub fn ", "pub(crate) fn ", "pub(super) fn "].iter().any(|p| t.starts_with(p));
        if !is_fn || t.ends_with(';') {
            continue;
        }
        let indent = line.len() - t.len();
        let close = " ".repeat(indent) + "}";
        let Some(len) = lines[i..].iter().position(|l| *l == close) else { continue };
        if len + 1 <= limit {
            continue;
        }
        let doc = lines[..i]
            .iter()
            .rev()
            .take_while(|l| l.trim_start().starts_with("///") || l.trim_start().starts_with("#["));
        let reasoned = doc.chain(lines[i..i + 6].iter()).any(|l| l.contains("Long:"));
        if !reasoned {
            out.push((i + 1, len + 1));
        }
    }
    out
}

#[test]
fn no_long_function_without_a_reason_and_no_argument_lists_allowed() {
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    files.push(src().join("main.rs"));
    let mut long = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        assert!(!text.contains("too_many_arguments"), "{}: a `too_many_arguments` allow", f.display());
        for (line, len) in long_functions(&text, 85) {
            long.push(format!("{}:{line}: {len} lines", f.display()));
        }
    }
    assert!(long.is_empty(), "functions over ~80 lines with no `Long:` reason in their comment:\n{}", long.join("\n"));
}

#[test]
fn the_length_scan_finds_a_long_function() {
    let body = "    let x = 1;\n".repeat(90);
    let text = format!(
        "fn short() {{\n}}\n\nfn long() {{\n{body}}}\n\n/// Long: a solver step.\nfn reasoned() {{\n{body}}}\n"
    );
    assert_eq!(long_functions(&text, 85), vec![(4, 92)]);
}
