//! The architecture holds: every module imports only from its own layer or a lower one, the
//! peer layers (analysis and estimate; app and sinks) do not import each other, no files import
//! each other (round a loop either), `anyhow` stays in the binary's `commands/`, no file runs past
//! 900 lines, no function past about 80 without saying why, no command builds, solves,
//! bootstraps, reads scenarios or makes a JSON document itself (it maps its arguments to one
//! request of the app), and a command names of the solvers and models only their records and
//! the kinds a flag chooses.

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

/// The longest a file of `src/` may be: a bigger topic is a folder with one job a file.
const MAX_FILE_LINES: usize = 900;

#[test]
fn no_file_over_the_line_limit() {
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    let mut long: Vec<String> = files
        .iter()
        .map(|f| (f, std::fs::read_to_string(f).unwrap().lines().count()))
        .filter(|(_, n)| *n > MAX_FILE_LINES)
        .map(|(f, n)| format!("{}: {n} lines", f.display()))
        .collect();
    long.sort();
    assert!(
        long.is_empty(),
        "files over {MAX_FILE_LINES} lines (make a folder of files that each say what they do):\n{}",
        long.join("\n")
    );
}

/// The module path of a file: `src/solve/continuation/mod.rs` -> `solve::continuation`,
/// `src/lib.rs` and `src/main.rs` -> the crate root.
fn module_of(path: &Path) -> Vec<String> {
    let rel = path.strip_prefix(src()).unwrap();
    let mut segments: Vec<String> = rel.iter().map(|c| c.to_str().unwrap().to_string()).collect();
    let last = segments.pop().unwrap();
    let stem = last.trim_end_matches(".rs");
    if !matches!(stem, "mod" | "lib" | "main") {
        segments.push(stem.to_string());
    }
    segments
}

/// The file a module path points into: the longest prefix of `segments` that names a file of
/// `src/` (`analysis::report::analyse` -> `src/analysis/report.rs`), or `root` (the crate's
/// `lib.rs` or `main.rs`) when not even the first does.
fn file_of(segments: &[String], root: &Path) -> PathBuf {
    let (mut dir, mut file) = (src(), root.to_path_buf());
    for s in segments {
        let (flat, folder) = (dir.join(format!("{s}.rs")), dir.join(s).join("mod.rs"));
        if flat.is_file() {
            file = flat;
        } else if folder.is_file() {
            file = folder;
        } else {
            break;
        }
        dir = dir.join(s);
    }
    file
}

/// The code of a file without its comments, and for each line how many inline modules
/// (`mod tests { ... }`) it stands in (a `super::` there first leaves those).
fn code_lines(text: &str) -> Vec<(String, usize)> {
    let mut open: Vec<String> = Vec::new();
    let mut out = Vec::new();
    for line in text.lines() {
        let code = line.split("//").next().unwrap_or("").to_string();
        let t = code.trim();
        if open.last().is_some_and(|close| line == close) {
            open.pop();
        }
        out.push((code.clone(), open.len()));
        let words: Vec<&str> = t.split_whitespace().collect();
        if t.ends_with('{') && (words.first() == Some(&"mod") || words.starts_with(&["pub", "mod"])) {
            open.push(" ".repeat(line.len() - line.trim_start().len()) + "}");
        }
    }
    out
}

/// Every path that code names from `crate::`, `super::` or `mountfrf::`, in `use` lines and in
/// code alike, as its segments with the leading keyword, and the line it starts on (from 1); use
/// trees are expanded, over several lines too (`use crate::a::{b, c::{d, e}}` names `a::b`,
/// `a::c::d` and `a::c::e`).
fn named_paths(code: &str) -> Vec<(usize, Vec<String>)> {
    let chars: Vec<char> = code.chars().collect();
    let is_ident = |c: char| c.is_alphanumeric() || c == '_';
    let mut out = Vec::new();
    let (mut i, mut line) = (0, 1);
    while i < chars.len() {
        let boundary = i == 0 || !is_ident(chars[i - 1]);
        let rest: String = chars[i..chars.len().min(i + 12)].iter().collect();
        let start = ["crate::", "super::", "mountfrf::"].iter().find(|k| rest.starts_with(**k));
        match start {
            Some(k) if boundary => {
                let mut paths = Vec::new();
                let end = use_tree(&chars, i, Vec::new(), &mut paths).max(i + k.len());
                out.extend(paths.into_iter().map(|p| (line, p)));
                line += chars[i..end.min(chars.len())].iter().filter(|c| **c == '\n').count();
                i = end;
            }
            _ => {
                line += usize::from(chars[i] == '\n');
                i += 1;
            }
        }
    }
    out
}

/// Parses the use tree (or path) at `i` under `prefix` into `out`; returns where it ends.
fn use_tree(chars: &[char], mut i: usize, mut prefix: Vec<String>, out: &mut Vec<Vec<String>>) -> usize {
    let is_ident = |c: char| c.is_alphanumeric() || c == '_';
    let skip_space = |mut i: usize| {
        while i < chars.len() && chars[i].is_whitespace() {
            i += 1;
        }
        i
    };
    loop {
        i = skip_space(i);
        if i < chars.len() && chars[i] == '{' {
            i += 1;
            loop {
                i = skip_space(i);
                if i >= chars.len() || chars[i] == '}' {
                    return i + 1;
                }
                i = use_tree(chars, i, prefix.clone(), out);
                i = skip_space(i);
                // A renaming (`x as y`) ends the item.
                while i < chars.len() && !matches!(chars[i], ',' | '}') {
                    i += 1;
                }
                if i < chars.len() && chars[i] == ',' {
                    i += 1;
                }
            }
        }
        let start = i;
        while i < chars.len() && is_ident(chars[i]) {
            i += 1;
        }
        let name: String = chars[start..i].iter().collect();
        if !name.is_empty() && name != "self" {
            prefix.push(name);
        }
        if chars.get(i) == Some(&':') && chars.get(i + 1) == Some(&':') {
            i += 2;
            continue;
        }
        out.push(prefix);
        return i;
    }
}

/// The import graph of the files of `src/`: `(from, line, to)` for every path a file names in
/// another (paths from `crate::`, `super::` and `mountfrf::`, resolved to the file of the longest
/// module prefix). A folder's `mod.rs` handing on its children's items (`pub use child::X`) is
/// its face, not an import, and is not counted.
fn import_edges(files: &[PathBuf]) -> Vec<(PathBuf, usize, PathBuf)> {
    let mut edges = Vec::new();
    for f in files {
        let binary = f == &src().join("main.rs") || layer_of(f).as_deref() == Some("commands");
        let crate_root = src().join(if binary { "main.rs" } else { "lib.rs" });
        let module = module_of(f);
        let lines = code_lines(&std::fs::read_to_string(f).unwrap());
        let code: Vec<&str> = lines.iter().map(|(c, _)| c.as_str()).collect();
        for (n, path) in named_paths(&code.join("\n")) {
            let inline_depth = lines[n - 1].1;
            let (to, rest): (Vec<String>, &[String]) = match path[0].as_str() {
                "crate" | "mountfrf" => (Vec::new(), &path[1..]),
                _ => {
                    let ups = path.iter().take_while(|s| *s == "super").count();
                    if ups <= inline_depth {
                        continue; // `super::` of a `mod tests` inside the file: the file itself
                    }
                    let keep = module.len().saturating_sub(ups - inline_depth);
                    (module[..keep].to_vec(), &path[ups..])
                }
            };
            let root = if path[0] == "mountfrf" { src().join("lib.rs") } else { crate_root.clone() };
            let target = file_of(&[to, rest.to_vec()].concat(), &root);
            if &target != f {
                edges.push((f.clone(), n, target));
            }
        }
    }
    edges
}

/// The strongly connected components of more than one file: files that import each other,
/// directly or round a loop. Each sorted, and the list too.
fn cycles(edges: &[(PathBuf, usize, PathBuf)]) -> Vec<Vec<PathBuf>> {
    let mut nodes: Vec<&PathBuf> = edges.iter().flat_map(|(a, _, b)| [a, b]).collect();
    nodes.sort();
    nodes.dedup();
    let reach_from = |start: &PathBuf| {
        let mut seen = vec![start.clone()];
        let mut todo = vec![start.clone()];
        while let Some(a) = todo.pop() {
            for (_, _, b) in edges.iter().filter(|(x, _, _)| *x == a) {
                if !seen.contains(b) {
                    seen.push(b.clone());
                    todo.push(b.clone());
                }
            }
        }
        seen
    };
    let reach: Vec<Vec<PathBuf>> = nodes.iter().map(|n| reach_from(n)).collect();
    let mut out: Vec<Vec<PathBuf>> = Vec::new();
    for (i, a) in nodes.iter().enumerate() {
        let mut component: Vec<PathBuf> = nodes
            .iter()
            .enumerate()
            .filter(|(j, b)| reach[i].contains(b) && reach[*j].contains(a))
            .map(|(_, b)| (*b).clone())
            .collect();
        component.sort();
        if component.len() > 1 && !out.contains(&component) {
            out.push(component);
        }
    }
    out.sort();
    out
}

/// Import cycles that wait for their owner: each a list of files relative to `src/`. The test
/// fails once one is gone, so that the list only shrinks.
const KNOWN_CYCLES: &[&[&str]] = &[];

#[test]
fn no_import_cycle_among_the_files() {
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    let edges = import_edges(&files);
    assert!(edges.len() > 200, "only {} imports between files found: is the scan reading the sources?", edges.len());
    let rel = |p: &PathBuf| p.strip_prefix(src()).unwrap().to_str().unwrap().replace('\\', "/");
    let mut report = Vec::new();
    let mut known_seen = Vec::new();
    for c in cycles(&edges) {
        let names: Vec<String> = c.iter().map(rel).collect();
        if let Some(k) = KNOWN_CYCLES.iter().find(|k| k.iter().map(|s| s.to_string()).collect::<Vec<_>>() == names) {
            known_seen.push(*k);
            continue;
        }
        let mut ties: Vec<(String, String, Vec<usize>)> = Vec::new();
        for (a, line, b) in edges.iter().filter(|(a, _, b)| c.contains(a) && c.contains(b)) {
            match ties.iter_mut().find(|(x, y, _)| *x == rel(a) && *y == rel(b)) {
                Some((_, _, lines)) => lines.push(*line),
                None => ties.push((rel(a), rel(b), vec![*line])),
            }
        }
        let ties: Vec<String> = ties
            .iter()
            .map(|(a, b, lines)| {
                let lines: Vec<String> = lines.iter().map(|n| n.to_string()).collect();
                format!("  src/{a} imports src/{b} (lines {})", lines.join(", "))
            })
            .collect();
        report.push(format!("a cycle of {} files: {}\n{}", c.len(), names.join(", "), ties.join("\n")));
    }
    let gone: Vec<String> = KNOWN_CYCLES.iter().filter(|k| !known_seen.contains(k)).map(|k| k.join(", ")).collect();
    assert!(gone.is_empty(), "no longer a cycle, remove it from KNOWN_CYCLES: {}", gone.join("; "));
    assert!(
        report.is_empty(),
        "files that import each other (move what they share to the module both use):\n{}",
        report.join("\n")
    );
}

#[test]
fn the_cycle_scan_reads_use_trees_and_finds_a_loop() {
    let code =
        "use crate::solve::{\n    continuation::{sweep, Sweep},\n    hbm::HbmProblem as P,\n}; // crate::model\n\
                let x = super::super::isolated::f(mountfrf::analysis::report::analyse);";
    let code: Vec<String> = code_lines(code).into_iter().map(|(c, _)| c).collect();
    let found: Vec<(usize, String)> =
        named_paths(&code.join("\n")).into_iter().map(|(n, p)| (n, p.join("::"))).collect();
    let at = |n: usize, p: &str| (n, p.to_string());
    assert_eq!(
        found,
        [
            at(1, "crate::solve::continuation::sweep"),
            at(1, "crate::solve::continuation::Sweep"),
            at(1, "crate::solve::hbm::HbmProblem"),
            at(5, "super::super::isolated::f"),
            at(5, "mountfrf::analysis::report::analyse"),
        ]
    );
    let inline = code_lines("use super::x;\n#[cfg(test)]\nmod tests {\n    use super::*;\n}\nuse super::y;");
    assert_eq!(inline.iter().map(|(_, d)| *d).collect::<Vec<_>>(), [0, 0, 0, 1, 0, 0]);
    assert_eq!(
        file_of(&["analysis".into(), "report".into(), "analyse".into()], &src().join("lib.rs")),
        src().join("analysis").join("report.rs")
    );
    assert_eq!(module_of(&src().join("solve").join("continuation").join("mod.rs")), ["solve", "continuation"]);
    let (a, b, c) = (PathBuf::from("a.rs"), PathBuf::from("b.rs"), PathBuf::from("c.rs"));
    let edges = [
        (a.clone(), 1, b.clone()),
        (b.clone(), 2, c.clone()),
        (c.clone(), 3, a.clone()),
        (c.clone(), 4, PathBuf::from("d.rs")),
    ];
    assert_eq!(cycles(&edges), [vec![a, b, c]]);
}

/// The calls that build a system, solve it, bootstrap it, make a JSON document, read scenarios
/// or spectra, schedule a run's figures or fit a mount: the app's (`app::sweep`, `app::study`,
/// `app::rig`, `app::run`, `app::estimate`, `app::fit`), not a command's.
const APP_WORK: [&str; 20] = [
    "quarter_vehicle(",
    "analyse_watched(",
    "analyse(",
    "bootstrap(",
    "bootstrap_tables(",
    "json!(",
    "to_value(",
    "Study::new(",
    "ModelStudy::new(",
    "load_model(",
    "calibrate(",
    "predict(",
    "compute_figure(",
    "prefetch_scenario(",
    "Workspace::default(",
    "from_file(",
    "from_toml_str(",
    "from_csv_str(",
    "fit_figure(",
    "from_table(",
];

/// The places of [`APP_WORK`] in a command's code (comments left out).
fn app_work_in(text: &str) -> Vec<(usize, &'static str)> {
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let code = line.split("//").next().unwrap_or("");
        for call in APP_WORK {
            let found = code.match_indices(call).any(|(i, _)| {
                // `app::study::study(` is not `Study::new(`; a call is a name of its own.
                i == 0 || !code[..i].ends_with(|c: char| c.is_alphanumeric() || c == '_')
            });
            if found {
                out.push((n + 1, call));
            }
        }
    }
    out
}

#[test]
fn commands_map_arguments_and_leave_the_work_to_the_app() {
    let mut files = Vec::new();
    rust_files(&src().join("commands"), &mut files);
    let mut offenders = Vec::new();
    for f in &files {
        // `bench` times the library's own calls, one by one: that is its job.
        if f.file_name().is_some_and(|n| n == "bench.rs") {
            continue;
        }
        for (line, call) in app_work_in(&std::fs::read_to_string(f).unwrap()) {
            offenders.push(format!("{}:{line}: {call}", f.display()));
        }
    }
    assert!(
        offenders.is_empty(),
        "commands doing the app's work (build, solve, bootstrap, JSON documents): {offenders:?}"
    );
}

#[test]
fn the_app_work_scan_finds_a_call_and_not_a_longer_name() {
    let text = "let s = quarter_vehicle(a, b);\nlet t = app::study::study(&r); // Study::new(\nlet d = serde_json::json!({});\n";
    assert_eq!(app_work_in(text), vec![(1, "quarter_vehicle("), (3, "json!(")]);
    assert!(app_work_in("let x = my_predict(y);").is_empty());
    let run = "let f = mountfrf::app::compute_figure(s, &mut w, &mut o);\nlet r = RunRequest::from_files(&p);\n";
    assert_eq!(app_work_in(run), vec![(1, "compute_figure(")]);
}

/// What a command (but `bench`, which times the solvers themselves) may name of the solvers and
/// the models: the records that observers and reports carry, and the kinds a flag chooses.
/// Anything else of `solve/` or `model/` is the app's to call.
const COMMANDS_SEE_OF_SOLVE_AND_MODEL: [&str; 7] = [
    "solve::continuation::StepRecord",
    "solve::stability::ChangeKind",
    "model::system::ForceOn",
    "model::system::SystemKind",
    "model::table::MountKind",
    "model::mount::QuasiLinearMount",
    "model::space::is_rotation",
];

/// The paths into `solve/` and `model/` that `code` names from `mountfrf::`, beyond `allowed`
/// (and what is inside an allowed item).
fn solver_and_model_paths(code: &str, allowed: &[&str]) -> Vec<(usize, String)> {
    let lines: Vec<String> = code_lines(code).into_iter().map(|(c, _)| c).collect();
    named_paths(&lines.join("\n"))
        .into_iter()
        .filter(|(_, p)| p[0] == "mountfrf" && p.get(1).is_some_and(|l| l == "solve" || l == "model"))
        .map(|(n, p)| (n, p[1..].join("::")))
        // An allowed type's variants and items are allowed with it (`ChangeKind::RealNotAtFold`).
        .filter(|(_, p)| !allowed.iter().any(|a| p == a || p.starts_with(&format!("{a}::"))))
        .collect()
}

#[test]
fn commands_see_the_solvers_and_models_only_through_their_records() {
    let mut files = Vec::new();
    rust_files(&src().join("commands"), &mut files);
    let mut offenders = Vec::new();
    let mut scanned = 0;
    for f in files.iter().filter(|f| f.file_name().is_none_or(|n| n != "bench.rs")) {
        let text = std::fs::read_to_string(f).unwrap();
        scanned += usize::from(text.contains("mountfrf::"));
        for (line, path) in solver_and_model_paths(&text, &COMMANDS_SEE_OF_SOLVE_AND_MODEL) {
            offenders.push(format!("{}:{line}: mountfrf::{path}", f.display()));
        }
    }
    assert!(scanned > 5, "only {scanned} command files name the library: is the scan reading the sources?");
    assert!(
        offenders.is_empty(),
        "commands naming the solvers' or the models' insides (the app's to call):\n{}",
        offenders.join("\n")
    );
}

#[test]
fn the_solver_scan_finds_a_solver_call_and_passes_a_record() {
    let text = "use mountfrf::solve::continuation::{sweep, StepRecord};\nlet s = mountfrf::model::system::quarter_vehicle(k); // mountfrf::solve::x\nlet k = mountfrf::solve::continuation::StepRecord::default();\nlet t = mountfrf::solve::continuation::StepRecorder::new();\n";
    let allowed = ["solve::continuation::StepRecord"];
    assert_eq!(
        solver_and_model_paths(text, &allowed),
        vec![
            (1, "solve::continuation::sweep".to_string()),
            (2, "model::system::quarter_vehicle".to_string()),
            (4, "solve::continuation::StepRecorder::new".to_string())
        ]
    );
}

/// What opens, streams or saves a Rerun recording: `sinks/opened.rs`'s, not a command's.
const RECORDING_PLUMBING: [&str; 5] =
    ["RecordingStreamBuilder", "rerun::sink::", "rerun::spawn", "FileSink", "GrpcSink"];

#[test]
fn commands_leave_opening_and_completing_recordings_to_the_sinks() {
    let mut files = Vec::new();
    rust_files(&src().join("commands"), &mut files);
    let mut offenders = Vec::new();
    for f in &files {
        for (code, line) in code_lines(&std::fs::read_to_string(f).unwrap()) {
            for p in RECORDING_PLUMBING.iter().filter(|p| code.contains(*p)) {
                offenders.push(format!("{}:{line}: {p}", f.display()));
            }
        }
    }
    assert!(files.len() > 5, "only {} command files read", files.len());
    assert!(
        offenders.is_empty(),
        "commands opening recordings themselves (sinks::opened does):\n{}",
        offenders.join("\n")
    );
    let opened = std::fs::read_to_string(src().join("sinks/opened.rs")).unwrap();
    assert!(RECORDING_PLUMBING[..3].iter().all(|p| opened.contains(p)), "the scan's words are the ones the sink uses");
}
