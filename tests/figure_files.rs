//! Report figures and data files: SVGs parse and hold one group per series with the right number
//! of marks, PNGs have the announced size and are not blank, CSV values read back bit for bit,
//! and a bad output directory gives an error that names it. Built on small synthetic figures and
//! on realistic ones from the library (linear FRFs of systems A and B with the inertia-track mount).

use mountfrf::figure::{
    monotone_pieces, Axis, Figure, LevelSetLevel, LevelSetPicture, LineStyle, Panel, Series, SeriesRole,
};
use mountfrf::model::mount::QuasiLinearMount;
use mountfrf::model::system::{quarter_vehicle, Bodies, ForceOn, System, SystemKind};
use mountfrf::model::table::{paper_table, MountKind};
use mountfrf::sinks::files::export::{csv_documents, write_figure_files, ExportError};
use mountfrf::sinks::files::plot::{image_size, render_png, render_rgba, render_svg, svg_to_rgba};
use mountfrf::solve::linear::{linear_frf, linspace};
use std::collections::BTreeMap;
use std::path::PathBuf;

const AMPLITUDES_MM: [f64; 5] = [0.5, 1.0, 1.5, 2.0, 2.5];

fn out_dir(name: &str) -> PathBuf {
    let base = std::env::var_os("MOUNTFRF_FIGURE_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join(format!("mountfrf_figure_files_{}", std::process::id())));
    let dir = base.join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn freq_axis() -> Axis {
    Axis { label: "Frequency".into(), unit: "Hz".into(), range: [0.5, 50.0], log: false }
}

fn mag_axis(label: &str) -> Axis {
    Axis { label: format!("|{label}|"), unit: "m/N".into(), range: [1e-8, 1e-4], log: true }
}

fn phase_axis() -> Axis {
    Axis { label: "Phase".into(), unit: "deg".into(), range: [-360.0, 0.0], log: false }
}

fn figure(id: &str, title: &str, caption: &str, panels: Vec<Panel>) -> Figure {
    Figure {
        id: id.into(),
        title: title.into(),
        caption: caption.into(),
        panels,
        level_sets: vec![],
        markdown: format!("# {title}\n\n| a | b |\n|---|---|\n| 1 | 2 |\n"),
        summary: serde_json::json!({ "peaks_hz": [1.5, 12.25] }),
        warnings: vec![],
        checks: vec![],
    }
}

fn system(kind: SystemKind, order: usize, force_on: ForceOn) -> System {
    let mount = QuasiLinearMount::from_table(&paper_table(MountKind::InertiaTrack), order, "paper").unwrap();
    quarter_vehicle(kind, &mount, &Bodies::default(), force_on)
}

/// Local maxima of a sampled curve (interior points above both neighbours).
fn maxima(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    points.windows(3).filter(|w| w[1][1] > w[0][1] && w[1][1] > w[2][1]).map(|w| w[1]).collect()
}

/// Like the paper's Fig. 7 (system B, inertia track, linear FRFs Xc/Fc, Xc/Fe, Xe/Fc, Xe/Fe,
/// k_u frozen at 0.5 ... 2.5 mm p-p), with the local maxima marked.
fn realistic_fig7() -> Figure {
    let freqs = linspace(0.5, 50.0, 600);
    let mut panels = Vec::new();
    for (id, resp, force, name) in [
        ("a", "xc", ForceOn::Chassis, "Xc/Fc"),
        ("b", "xc", ForceOn::Engine, "Xc/Fe"),
        ("c", "xe", ForceOn::Chassis, "Xe/Fc"),
        ("d", "xe", ForceOn::Engine, "Xe/Fe"),
    ] {
        let sys = system(SystemKind::B, 3, force);
        let selector = sys.response(resp).unwrap().selector.clone();
        let mut series = Vec::new();
        for (i, &x_mm) in AMPLITUDES_MM.iter().enumerate() {
            let pts: Vec<[f64; 2]> = linear_frf(&sys, &selector, &freqs, x_mm * 1e-3)
                .iter()
                .map(|p| [p.freq_hz, p.magnitude_m_per_n])
                .collect();
            let peaks = maxima(&pts);
            series.push(Series {
                name: format!("k_u_{x_mm}"),
                label: format!("k_u at X = {x_mm} mm p-p"),
                role: SeriesRole::Linear,
                style: LineStyle::nth(i),
                colour: i,
                pieces: vec![pts],
            });
            series.push(Series {
                name: format!("maxima_k_u_{x_mm}"),
                label: format!("maxima, X = {x_mm} mm p-p"),
                role: SeriesRole::Maxima,
                style: LineStyle::Solid,
                colour: i,
                pieces: vec![peaks],
            });
        }
        panels.push(Panel {
            id: id.into(),
            title: format!("Fig. 7({id}) {name}"),
            x: freq_axis(),
            y: mag_axis(name),
            series,
            x_is_frequency: true,
        });
    }
    figure(
        "fig7",
        "Fig. 7",
        "Linear frequency response functions for system B with inertia track mount: (a) Xc/Fc, (b) Xc/Fe, (c) Xe/Fc and (d) Xe/Fe. Key: ...",
        panels,
    )
}

/// Like the paper's Fig. 5(a, b) (system A, linear FRF magnitude and phase) with a made-up level
/// set holding an isolated branch.
fn realistic_fig5() -> Figure {
    let freqs = linspace(0.5, 50.0, 500);
    let sys = system(SystemKind::A, 3, ForceOn::Engine);
    let selector = sys.response("xe").map(|r| r.selector.clone()).unwrap_or_else(|| sys.responses[0].selector.clone());
    let mut mag = Vec::new();
    let mut phase = Vec::new();
    for (i, &x_mm) in AMPLITUDES_MM.iter().enumerate() {
        let frf = linear_frf(&sys, &selector, &freqs, x_mm * 1e-3);
        let label = format!("k_u at X = {x_mm} mm p-p");
        mag.push(Series {
            name: format!("k_u_{x_mm}"),
            label: label.clone(),
            role: SeriesRole::Linear,
            style: LineStyle::nth(i),
            colour: i,
            pieces: vec![frf.iter().map(|p| [p.freq_hz, p.magnitude_m_per_n]).collect()],
        });
        phase.push(Series {
            name: format!("k_u_{x_mm}"),
            label,
            role: SeriesRole::Linear,
            style: LineStyle::nth(i),
            colour: i,
            pieces: vec![frf.iter().map(|p| [p.freq_hz, p.phase_deg]).collect()],
        });
    }
    let lo = phase.iter().flat_map(|s| s.pieces[0].iter().map(|p| p[1])).fold(0.0f64, f64::min);
    let mut fig = figure(
        "fig5ab",
        "Fig. 5",
        "Linear frequency response functions and normalized nonlinear frequency responses for system A with inertia track mount. (a) Magnitude spectra",
        vec![
            Panel { id: "a".into(), title: "Fig. 5(a) Xe/Fe".into(), x: freq_axis(), y: mag_axis("Xe/Fe"), series: mag, x_is_frequency: true },
            Panel {
                id: "b".into(),
                title: "Fig. 5(b) Xe/Fe".into(),
                x: freq_axis(),
                y: Axis { range: [(lo / 45.0).floor() * 45.0, 0.0], ..phase_axis() },
                series: phase,
                x_is_frequency: true,
            },
        ],
    );
    let ring: Vec<[f64; 2]> = (0..=60)
        .map(|k| k as f64 / 60.0 * std::f64::consts::TAU)
        .map(|t| [30.0 + 4.0 * t.cos(), 1.2 + 0.3 * t.sin()])
        .collect();
    fig.level_sets.push(LevelSetPicture {
        title: "System A, (w, X) level sets".into(),
        levels: vec![
            LevelSetLevel {
                label: "F = 20 N".into(),
                force_n: 20.0,
                colour: 0,
                branches: vec![(false, (0..50).map(|k| [0.5 + k as f64, 0.5 + 0.02 * k as f64]).collect())],
            },
            LevelSetLevel {
                label: "F = 60 N".into(),
                force_n: 60.0,
                colour: 1,
                branches: vec![
                    (false, (0..50).map(|k| [0.5 + k as f64, 1.0 + 0.02 * k as f64]).collect()),
                    (true, ring),
                ],
            },
        ],
        freq_range_hz: [0.0, 50.0],
        x_range_pp_mm: [0.0, 2.5],
    });
    fig.warnings.push("level set and continuation differ by 0.3 % at 31.2 Hz (tolerance 0.1 %)".into());
    fig
}

/// Small synthetic figure: a folding nonlinear curve (split at its turning points), an isolated
/// branch, maxima, data points, values that test printing (0.1 + 0.2, 1e-300, -0.0).
fn synthetic() -> Figure {
    let fold: Vec<[f64; 2]> = [0.0, 1.0, 2.0, 3.0, 2.5, 2.0, 3.5, 5.0]
        .iter()
        .enumerate()
        .map(|(i, &x)| [x, 0.1 + 0.2 * i as f64 + 1e-12 * (i as f64).sqrt()])
        .collect();
    let pieces = monotone_pieces(&fold);
    assert_eq!(pieces.len(), 3);
    let panel = Panel {
        id: "a".into(),
        title: "Fig. 99(a) X".into(),
        x: Axis { label: "Frequency".into(), unit: "Hz".into(), range: [0.0, 5.0], log: false },
        y: Axis { label: "X".into(), unit: "mm p-p".into(), range: [0.0, 2.0], log: false },
        series: vec![
            Series {
                name: "x_max_1.5".into(),
                label: "X_max = 1.5 mm p-p".into(),
                role: SeriesRole::Nonlinear,
                style: LineStyle::Solid,
                colour: 0,
                pieces,
            },
            Series {
                name: "isolated_1.5".into(),
                label: "X_max = 1.5 mm p-p".into(),
                role: SeriesRole::Isolated,
                style: LineStyle::Dashed,
                colour: 0,
                pieces: vec![vec![[1.0, 1.5], [2.0, 1.8], [3.0, 1.5]]],
            },
            Series {
                name: "maxima_x_max_1.5".into(),
                label: "at X_max".into(),
                role: SeriesRole::Maxima,
                style: LineStyle::Solid,
                colour: 0,
                pieces: vec![vec![[3.0, 0.7], [5.0, 1.5]]],
            },
            Series {
                name: "table, \"1\"".into(),
                label: "Table 1, estimated".into(),
                role: SeriesRole::Data,
                style: LineStyle::Solid,
                colour: 2,
                pieces: vec![vec![[0.5, 1e-300], [1.5, -0.0], [4.5, 0.30000000000000004]]],
            },
        ],
        x_is_frequency: true,
    };
    figure("fig99", "Fig. 99", "Synthetic test figure. Key: —, X_max = 1.5 mm p-p", vec![panel])
}

/// Groups `<g class="series ...">` of an SVG by id: (polylines, circles, rects) in each.
fn svg_series(svg: &str) -> BTreeMap<String, (usize, usize, usize)> {
    let doc = roxmltree::Document::parse(svg).expect("SVG parses as XML");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    let mut out = BTreeMap::new();
    for g in doc.descendants().filter(|n| n.has_tag_name("g")) {
        if !g.attribute("class").unwrap_or("").split(' ').any(|c| c == "series") {
            continue;
        }
        let count = |tag: &str| g.descendants().filter(|n| n.has_tag_name(tag)).count();
        let id = g.attribute("id").expect("series group has an id").to_string();
        assert!(
            out.insert(id.clone(), (count("polyline"), count("circle"), count("rect"))).is_none(),
            "duplicate id {id}"
        );
    }
    out
}

fn in_range(panel: &Panel, p: [f64; 2]) -> bool {
    let ok =
        |v: f64, a: &Axis| v >= a.range[0].min(a.range[1]) && v <= a.range[0].max(a.range[1]) && (!a.log || v > 0.0);
    ok(p[0], &panel.x) && ok(p[1], &panel.y)
}

fn check_svg(fig: &Figure) {
    let svg = render_svg(fig).unwrap();
    let groups = svg_series(&svg);
    let expected: usize = fig.panels.iter().map(|p| p.series.len()).sum();
    assert_eq!(groups.len(), expected, "one group per series in {}", fig.id);
    for panel in &fig.panels {
        for s in &panel.series {
            let id = format!(
                "series-{}-{}",
                panel.id,
                s.name.replace(|c: char| !(c.is_ascii_alphanumeric() || "-_.".contains(c)), "_")
            );
            let (lines, circles, _) = groups.get(&id).copied().unwrap_or_else(|| panic!("no group {id} in {}", fig.id));
            let visible = s.pieces.iter().flatten().filter(|&&p| in_range(panel, p)).count();
            if s.role.is_markers() {
                assert_eq!(circles, visible, "{id}: one circle per visible point");
                assert_eq!(lines, 0, "{id}: markers only");
            } else {
                assert_eq!(circles, 0, "{id}: no circles on a line");
                if visible >= 2 {
                    assert!(
                        lines >= s.pieces.len().min(visible - 1),
                        "{id}: {lines} polylines for {} pieces",
                        s.pieces.len()
                    );
                }
            }
        }
    }
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let legends = doc.descendants().filter(|n| n.attribute("class") == Some("legend")).count();
    assert!(legends >= 1, "a legend in {}", fig.id);
    let texts: String =
        doc.descendants().filter(|n| n.has_tag_name("text")).filter_map(|n| n.text()).collect::<Vec<_>>().join("|");
    for panel in &fig.panels {
        assert!(texts.contains(&panel.x.title()), "x axis title {} in {}", panel.x.title(), fig.id);
        assert!(texts.contains(&panel.y.title()), "y axis title {} in {}", panel.y.title(), fig.id);
        for s in &panel.series {
            if s.role == SeriesRole::Isolated {
                assert!(texts.contains("isolated"), "isolated branches said so in the legend of {}", fig.id);
            } else if s.role == SeriesRole::Jump {
                // Arrows on their stepped record; the caption says what they are.
            } else if s.role == SeriesRole::Unstable {
                assert!(texts.contains("unstable"), "unstable segments said so in the legend of {}", fig.id);
            } else if !s.role.is_markers() {
                assert!(texts.contains(&s.label), "legend key {} in {}", s.label, fig.id);
            }
        }
    }
}

fn check_png(fig: &Figure, path: &std::path::Path) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), image_size(fig), "{}", path.display());
    let px = &buf[..info.buffer_size()];
    // Written from the SVG drawn once, with the fast (lossless) encoder: the file holds exactly
    // the pixels of the figure rasterised on its own.
    let (rgba, size) = render_rgba(fig).unwrap();
    assert_eq!((info.width, info.height), size, "{}", path.display());
    assert!(px == &rgba[..], "{}: the decoded pixels differ from the rasterised figure", path.display());
    // The rasteriser draws the lines of a layer merged into a few paths: the pixels of the SVG
    // file, each line its own element.
    let file = svg_to_rgba(&render_svg(fig).unwrap(), size).unwrap();
    assert!(file == rgba, "{}: the merged lines change pixels of the SVG as written", path.display());
    let channels = px.len() / (info.width as usize * info.height as usize);
    let pixels: Vec<&[u8]> = px.chunks(channels).collect();
    let non_white = pixels.iter().filter(|p| p[..3].iter().any(|&c| c < 250)).count();
    let coloured = pixels.iter().filter(|p| p[..3].iter().max().unwrap() - p[..3].iter().min().unwrap() > 60).count();
    assert!(non_white > pixels.len() / 200, "{}: only {non_white} non-white pixels", path.display());
    assert!(coloured > 200, "{}: only {coloured} coloured pixels (no curves?)", path.display());
}

/// CSV rows read back: (file, panel, series, piece) -> points, with RFC 4180 quoting.
fn parse_csv(text: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut rows = Vec::new();
    for line in text.lines() {
        let mut fields = Vec::new();
        let mut cur = String::new();
        let mut quoted = false;
        let mut chars = line.chars().peekable();
        while let Some(c) = chars.next() {
            match (c, quoted) {
                ('"', true) if chars.peek() == Some(&'"') => {
                    cur.push('"');
                    chars.next();
                }
                ('"', _) => quoted = !quoted,
                (',', false) => fields.push(std::mem::take(&mut cur)),
                _ => cur.push(c),
            }
        }
        fields.push(cur);
        rows.push(fields);
    }
    let header = rows.remove(0);
    (header, rows)
}

fn check_csv_round_trip(fig: &Figure) {
    let docs = csv_documents(fig);
    let mut got: BTreeMap<(String, String, usize), Vec<[f64; 2]>> = BTreeMap::new();
    let mut labels: BTreeMap<(String, String), String> = BTreeMap::new();
    for (name, text) in &docs {
        if name.ends_with("_levelset.csv") {
            continue;
        }
        let (header, rows) = parse_csv(text);
        assert_eq!(&header[..5], &["panel", "series", "label", "role", "piece"]);
        assert_eq!(header.len(), 7);
        for h in &header[5..] {
            assert!(h.contains('_'), "column {h} carries a unit");
        }
        for r in rows {
            let key = (r[0].clone(), r[1].clone(), r[4].parse::<usize>().unwrap());
            got.entry(key).or_default().push([r[5].parse().unwrap(), r[6].parse().unwrap()]);
            labels.insert((r[0].clone(), r[1].clone()), r[2].clone());
        }
    }
    for panel in &fig.panels {
        for s in &panel.series {
            assert_eq!(labels.get(&(panel.id.clone(), s.name.clone())), Some(&s.label));
            for (k, piece) in s.pieces.iter().enumerate() {
                let back = got.get(&(panel.id.clone(), s.name.clone(), k)).cloned().unwrap_or_default();
                assert_eq!(back.len(), piece.len(), "{}/{}/{k}", panel.id, s.name);
                for (a, b) in back.iter().zip(piece) {
                    assert_eq!(a[0].to_bits(), b[0].to_bits(), "{}/{}: {} vs {}", panel.id, s.name, a[0], b[0]);
                    assert_eq!(a[1].to_bits(), b[1].to_bits(), "{}/{}: {} vs {}", panel.id, s.name, a[1], b[1]);
                }
            }
        }
    }
}

fn check_files(fig: &Figure, name: &str) -> Vec<PathBuf> {
    let dir = out_dir(name);
    let files = write_figure_files(fig, &dir).unwrap();
    for f in &files {
        assert!(f.exists(), "{} written", f.display());
    }
    let md = std::fs::read_to_string(dir.join(format!("{}.md", fig.id))).unwrap();
    assert_eq!(md, fig.markdown);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join(format!("{}.json", fig.id))).unwrap()).unwrap();
    // serde_json writes floats exactly but parses them to within an ulp without its
    // float_roundtrip feature: compare with the summary sent through the same parser.
    let summary: serde_json::Value = serde_json::from_str(&serde_json::to_string(&fig.summary).unwrap()).unwrap();
    assert_eq!(json["summary"], summary);
    assert_eq!(json["panels"].as_array().unwrap().len(), fig.panels.len());
    for (jp, p) in json["panels"].as_array().unwrap().iter().zip(&fig.panels) {
        assert_eq!(jp["series"].as_array().unwrap().len(), p.series.len());
        for (js, s) in jp["series"].as_array().unwrap().iter().zip(&p.series) {
            assert_eq!(js["label"], s.label.as_str());
            assert_eq!(js["points"], s.point_count());
        }
    }
    check_png(fig, &dir.join(format!("{}.png", fig.id)));
    check_svg(fig);
    check_csv_round_trip(fig);
    files
}

#[test]
fn synthetic_figure_files() {
    let fig = synthetic();
    let files = check_files(&fig, "synthetic");
    let names: Vec<String> = files.iter().map(|f| f.file_name().unwrap().to_string_lossy().into_owned()).collect();
    for n in ["fig99.csv", "fig99.json", "fig99.md", "fig99.svg", "fig99.png"] {
        assert!(names.contains(&n.to_string()), "{n} in {names:?}");
    }
    // The header names the units.
    let csv = std::fs::read_to_string(files.iter().find(|f| f.ends_with("fig99.csv")).unwrap()).unwrap();
    assert_eq!(csv.lines().next().unwrap(), "panel,series,label,role,piece,freq_hz,x_pp_mm");
    // The isolated branch says so in the legend.
    let svg = render_svg(&fig).unwrap();
    assert!(
        svg.contains("isolated branch (in its level&apos;s colour)")
            || svg.contains("isolated branch (in its level's colour)")
    );
    let groups = svg_series(&svg);
    assert!(groups["series-a-isolated_1.5"].2 > 0, "isolated branch marked with squares");
}

#[test]
fn realistic_fig7_files() {
    let fig = realistic_fig7();
    let peaks: usize = fig
        .panels
        .iter()
        .flat_map(|p| &p.series)
        .filter(|s| s.role == SeriesRole::Maxima)
        .map(|s| s.point_count())
        .sum();
    assert!(peaks >= 20, "maxima found on the FRFs: {peaks}");
    check_files(&fig, "fig7");
    // All four panels share one unit pair: one CSV.
    assert_eq!(csv_documents(&fig).len(), 1);
}

#[test]
fn realistic_fig5_files_with_level_set() {
    let fig = realistic_fig5();
    let files = check_files(&fig, "fig5ab");
    let names: Vec<String> = files.iter().map(|f| f.file_name().unwrap().to_string_lossy().into_owned()).collect();
    // Magnitude and phase differ in units: a CSV per panel; the level set has its own files.
    for n in ["fig5ab_a.csv", "fig5ab_b.csv", "fig5ab_levelset.csv", "fig5ab_levelset.svg", "fig5ab_levelset.png"] {
        assert!(names.contains(&n.to_string()), "{n} in {names:?}");
    }
    let ls = mountfrf::sinks::files::plot::level_set_figure(&fig).unwrap();
    check_png(&ls, &files.iter().find(|f| f.ends_with("fig5ab_levelset.png")).unwrap().clone());
    let groups = svg_series(&render_svg(&ls).unwrap());
    assert!(groups.keys().any(|k| k.ends_with("_isolated")), "{groups:?}");
    let header = std::fs::read_to_string(files.iter().find(|f| f.ends_with("fig5ab_b.csv")).unwrap()).unwrap();
    assert!(header.starts_with("panel,series,label,role,piece,freq_hz,phase_deg\n"));
    let lcsv = std::fs::read_to_string(files.iter().find(|f| f.ends_with("fig5ab_levelset.csv")).unwrap()).unwrap();
    let (h, rows) = parse_csv(&lcsv);
    assert_eq!(h, ["picture", "level", "label", "force_n", "branch", "isolated", "freq_hz", "x_pp_mm"]);
    assert_eq!(rows.iter().filter(|r| r[5] == "true").count(), 61);
}

#[test]
fn bad_output_directory_is_named() {
    let base = out_dir("bad");
    std::fs::create_dir_all(&base).unwrap();
    let file = base.join("not_a_dir");
    std::fs::write(&file, "x").unwrap();
    let fig = synthetic();
    let err = write_figure_files(&fig, &file).unwrap_err();
    assert!(matches!(err, ExportError::NotADirectory { .. }), "{err:?}");
    assert!(err.to_string().contains(&file.display().to_string()), "{err}");
    let below = file.join("sub");
    let err = write_figure_files(&fig, &below).unwrap_err();
    assert!(matches!(err, ExportError::CreateDir { .. }), "{err:?}");
    assert!(err.to_string().contains(&below.display().to_string()), "{err}");
    let err = render_png(&fig, &below.join("x.png")).unwrap_err();
    assert!(err.to_string().contains("x.png"), "{err}");
}

/// The shipped scenarios through the real figure builder: the paper's Figs. 5, 9 (maxima,
/// level sets with isolated branches) and 4 (data points and fits).
#[test]
fn paper_scenarios_files() {
    use mountfrf::app::scenario::Scenario;
    use mountfrf::app::{compute_figure, Workspace};
    use mountfrf::figure::NoRunObserver;
    let mut workspace = Workspace::default();
    for id in ["fig4", "fig5", "fig9"] {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/scenarios").join(format!("{id}.toml"));
        let scenario = Scenario::from_file(&path).unwrap();
        let fig = compute_figure(&scenario, &mut workspace, &mut NoRunObserver).unwrap();
        assert!(!fig.panels.is_empty(), "{id} has panels");
        let files = check_files(&fig, &format!("paper_{id}"));
        if mountfrf::sinks::files::plot::level_set_figure(&fig).is_some() {
            let ls = mountfrf::sinks::files::plot::level_set_figure(&fig).unwrap();
            check_png(&ls, files.iter().find(|f| f.ends_with(format!("{id}_levelset.png"))).unwrap());
            check_svg(&ls);
        }
    }
}
