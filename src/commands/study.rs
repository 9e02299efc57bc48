//! `mountfrf study`: one model varied over named fields (`--vary m_e_kg=100:160:7`, several for
//! a grid; or a model file's numbers by path, `--model FILE.toml --vary body.engine.mass_kg=...`),
//! every case solved like `sweep`, a table on the terminal, progress on stderr and everything as
//! JSON.

use super::system_flags::{check_band, check_target, forcing, placement, SystemFlags};
use super::{bad_input, build_mount, load_table, output_paths, Failure, MountArg};
use mountfrf::analysis::report::Forcing;
use mountfrf::analysis::study::{Check, Study, StudyBase, StudyCase, StudyResult, Vary};
use mountfrf::app::model_study::{ModelForcing, ModelStudy};
use mountfrf::figure::study::StudyFigure;
use mountfrf::model::system::{quarter_vehicle, Bodies};
use mountfrf::sinks::terminal::StudyProgress;
use mountfrf::solve::continuation::ContinuationSettings;
use std::path::{Path, PathBuf};

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum CheckArg {
    /// The full check of `sweep`: the level set on its grid, vertex by vertex.
    LevelSet,
    /// Only |G - F| / F at the continuation points (no grid): 10 to 20 times cheaper.
    Residual,
}

#[derive(clap::Args)]
pub struct StudyArgs {
    #[command(flatten)]
    pub flags: SystemFlags,
    /// A varied field and its values: FIELD=v1,v2,... | FIELD=FROM:TO:STEPS | FIELD=log:FROM:TO:STEPS.
    /// Fields: m_e_kg, m_c_kg, k_c_n_per_m, c_c_n_s_per_m, x_max_pp_mm (with --x-max), force_n
    /// (with --force), a mount coefficient such as k_u.a1 (table units of X in mm), or a table
    /// entry such as table.k_u_n_per_mm[2]. With --model: a number of the file by path
    /// (body.engine.mass_kg, body[0].inertia_kg_m2, spring[0].k_n_per_m, force[0].amplitude_n),
    /// force_scale (with --force-scale), force_n (with --force) or x_max_pp_mm (with --x-max).
    /// Several --vary make a grid.
    #[arg(long, required = true, value_name = "FIELD=VALUES")]
    pub vary: Vec<String>,
    /// How each case is checked against the level set.
    #[arg(long, value_enum, default_value = "level-set")]
    pub check: CheckArg,
    /// Worker threads [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Write every case as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// No progress on stderr.
    #[arg(long)]
    pub quiet: bool,
    /// Write the study's figure here as study.svg and study.png (the family of curves coloured
    /// along the first varied field, and the maxima against it).
    #[arg(long, value_name = "DIR")]
    pub figures: Option<PathBuf>,
    /// Save a Rerun recording of the study (timeline `study_step`, one case per step).
    #[arg(long, value_name = "FILE.rrd", conflicts_with_all = ["connect", "spawn"])]
    pub save: Option<PathBuf>,
    /// Stream the recording to a running Rerun viewer [default URL: rerun+http://127.0.0.1:9876/proxy]
    /// (also saved to study.rrd).
    #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = super::output::DEFAULT_URL, conflicts_with = "spawn")]
    pub connect: Option<String>,
    /// Start a Rerun viewer and stream the recording to it (also saved to study.rrd).
    #[arg(long)]
    pub spawn: bool,
}

/// The study the flags describe, checked; errors name the flag and value.
pub fn build_study(args: &StudyArgs) -> Result<Study, Failure> {
    let f = &args.flags;
    let kind = f.mount.into();
    let (table, table_name) = load_table(kind, f.table.as_deref())?;
    let mount = build_mount(&table, f.order, &table_name)?;
    let (system, force_on) = placement(f)?;
    check_band(f)?;
    let forcing = forcing(f)?;
    check_target(&quarter_vehicle(system, &mount, &Bodies::default(), force_on), f)?;
    let vary = args
        .vary
        .iter()
        .map(|v| Vary::parse(v).map_err(|e| bad_input(anyhow::anyhow!("--vary {e}"))))
        .collect::<Result<Vec<_>, _>>()?;
    let base = StudyBase {
        system,
        table,
        table_name,
        order: f.order,
        force_on,
        bodies: Bodies::default(),
        forcing,
        settings: ContinuationSettings { freq_from_hz: f.from, freq_to_hz: f.to, ..Default::default() },
        check: match args.check {
            CheckArg::LevelSet => Check::LevelSet,
            CheckArg::Residual => Check::Residual,
        },
    };
    Study::new(base, vary).map_err(|e| bad_input(anyhow::anyhow!("--vary {e}")))
}

pub fn run(args: &StudyArgs) -> Result<u8, Failure> {
    if let Some(path) = &args.flags.model {
        return run_model(args, path);
    }
    let study = build_study(args)?;
    check_output_paths(args, &output_paths::table_input(args.flags.table.as_deref()))?;
    let pool = worker_pool(args)?;
    let progress = StudyProgress::new(study.len(), args.quiet);
    super::interrupt::install_interrupt_handler();
    let result = pool.install(|| study.run_until(&|done| progress.done(done), &super::interrupt::interrupted));
    progress.finish(result.cases.len() - result.interrupted);
    print_table(&study.base.table_name, &study.vary, &result);
    if let Some(path) = &args.json {
        let mut doc = serde_json::to_value(&result)?;
        doc["inputs"] = inputs(args, &study);
        let text = serde_json::to_string_pretty(&doc)?;
        mountfrf::sinks::files::atomic::write_atomic(path, text)
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
        outln!("  wrote {}", path.display());
    }
    write_outputs(args, &study, &result)?;
    if result.interrupted > 0 {
        eprintln!("interrupted: {} of {} cases not solved (the others are written)", result.interrupted, study.len());
        return Ok(130);
    }
    Ok(exit_code(&result))
}

/// `--json` and the files `--figures` will hold, before any case is solved: none an input, each
/// writable (the folder is made now).
fn check_output_paths(args: &StudyArgs, inputs: &[(PathBuf, String)]) -> Result<(), Failure> {
    if let Some(json) = &args.json {
        output_paths::check_output("--json", json, inputs)?;
    }
    if let Some(dir) = &args.figures {
        std::fs::create_dir_all(dir)
            .map_err(|e| bad_input(anyhow::anyhow!("--figures {}: cannot create the folder: {e}", dir.display())))?;
        for name in ["study.svg", "study.png"] {
            output_paths::check_output("--figures", &dir.join(name), inputs)?;
        }
    }
    Ok(())
}

/// The pool of `--threads` workers.
fn worker_pool(args: &StudyArgs) -> Result<rayon::ThreadPool, Failure> {
    if args.threads == Some(0) {
        return Err(bad_input(anyhow::anyhow!("--threads 0: give at least one thread")));
    }
    Ok(rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.unwrap_or(0))
        .build()
        .map_err(|e| anyhow::anyhow!("cannot start the worker threads: {e}"))?)
}

/// The study of a model file, checked; errors name the flag, the field and the file.
pub fn build_model_study(args: &StudyArgs, path: &Path) -> Result<ModelStudy, Failure> {
    let f = &args.flags;
    if f.order != 3 || f.mount != MountArg::InertiaTrack || f.table.is_some() {
        return Err(bad_input(anyhow::anyhow!(
            "--mount, --order and --table belong to --system: a model file names each mount's table and order"
        )));
    }
    check_band(f)?;
    let forcing = match f.force_scale {
        Some(s) if s.is_finite() && s > 0.0 => ModelForcing::Scale(s),
        Some(s) => return Err(bad_input(anyhow::anyhow!("--force-scale {s}: give a positive factor"))),
        None => ModelForcing::from(forcing(f)?),
    };
    let check = match args.check {
        CheckArg::LevelSet => Check::LevelSet,
        CheckArg::Residual => Check::Residual,
    };
    let settings = ContinuationSettings { freq_from_hz: f.from, freq_to_hz: f.to, ..Default::default() };
    ModelStudy::new(path, f.target_mount.as_deref(), forcing, &args.vary, settings, check).map_err(|e| {
        // Errors of an entry start with the entry; the others are the file's own.
        bad_input(anyhow::anyhow!("{}{e}", if e.starts_with('`') { "--vary " } else { "" }))
    })
}

/// `study --model FILE.toml`: every case the file with its varied numbers, solved as
/// `sweep --model` solves it.
fn run_model(args: &StudyArgs, path: &Path) -> Result<u8, Failure> {
    let study = build_model_study(args, path)?;
    check_output_paths(args, &output_paths::model_inputs(path))?;
    let pool = worker_pool(args)?;
    let progress = StudyProgress::new(study.len(), args.quiet);
    super::interrupt::install_interrupt_handler();
    let result = pool.install(|| study.run_until(&|done| progress.done(done), &super::interrupt::interrupted));
    progress.finish(result.cases.len() - result.interrupted);
    print_table(&path.display().to_string(), &study.vary, &result);
    if let Some(json) = &args.json {
        let mut doc = serde_json::to_value(&result)?;
        let f = &args.flags;
        doc["inputs"] = serde_json::json!({
            "model": path.display().to_string(),
            "target_mount": f.target_mount,
            "x_max_pp_mm": f.x_max,
            "force_n": f.force,
            "force_scale": f.force_scale,
            "from_hz": f.from,
            "to_hz": f.to,
            "vary": args.vary,
            "check": study.check,
        });
        mountfrf::sinks::files::atomic::write_atomic(json, serde_json::to_string_pretty(&doc)?)
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", json.display()))?;
        outln!("  wrote {}", json.display());
    }
    let title = model_title_of(path, &study);
    let fig = StudyFigure::new("study", &title, &result);
    let grid = mountfrf::analysis::study::grid_of(&study.vary);
    // Backbones come from the level function: one mount only.
    let system_of = |index: usize| study.case_model(&grid[index]).ok().map(|m| m.0).filter(|s| !s.is_multi_mount());
    let band = (study.settings.freq_from_hz, study.settings.freq_to_hz);
    write_figure_and_recording(
        args,
        fig,
        &|fig: &mut StudyFigure| fig.add_backbones_of(band, 40, &system_of),
        &result,
    )?;
    if result.interrupted > 0 {
        eprintln!("interrupted: {} of {} cases not solved (the others are written)", result.interrupted, study.len());
        return Ok(130);
    }
    Ok(exit_code(&result))
}

/// The figure files and the recording, where asked for.
fn write_outputs(args: &StudyArgs, study: &Study, result: &StudyResult) -> Result<(), Failure> {
    let fig = StudyFigure::new("study", &format!("Study: {}", study.base.table_name), result);
    let fig = StudyFigure { title: title_of(study), ..fig };
    write_figure_and_recording(args, fig, &|fig: &mut StudyFigure| fig.add_backbones(study, 40), result)
}

/// `--figures` and the recording of a study's figure; `backbones` adds them for the recording.
fn write_figure_and_recording(
    args: &StudyArgs,
    fig: StudyFigure,
    backbones: &dyn Fn(&mut StudyFigure),
    result: &StudyResult,
) -> Result<(), Failure> {
    if let Some(dir) = &args.figures {
        std::fs::create_dir_all(dir)
            .map_err(|e| bad_input(anyhow::anyhow!("--figures {}: cannot create the folder: {e}", dir.display())))?;
        for p in mountfrf::sinks::files::study_plot::write_files(&fig, dir)? {
            outln!("  wrote {}", p.display());
        }
    }
    if args.save.is_none() && args.connect.is_none() && !args.spawn {
        return Ok(());
    }
    let out = super::output::OutputArgs::recording_only(
        args.figures.clone().unwrap_or_else(|| PathBuf::from(".")),
        args.save.clone(),
        args.connect.clone(),
        args.spawn,
        args.quiet,
    );
    let (rec, destination, saved) = super::output::open_recording(&out, "study")?;
    let mut fig = fig;
    backbones(&mut fig);
    let written = mountfrf::sinks::study_recording::record_study(&rec, &fig, result);
    super::output::complete_recording(&rec, &saved, written)?;
    outln!("  recording {destination}");
    Ok(())
}

/// `powertrain_bounce_pitch.toml, X_max = 1 mm p-p at mount `front`: mass 150 to 210 kg (4
/// values) x inertia 7 to 11 kg m² (2 values)`
fn model_title_of(path: &Path, study: &ModelStudy) -> String {
    let name = path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned());
    let target = study.target.clone().or_else(|| {
        mountfrf::app::model_file::load_model(path, None).ok().and_then(|m| m.mounts.first().map(|m| m.name.clone()))
    });
    let at = |lead: &str| target.as_ref().map_or(String::new(), |t| format!("{lead} mount `{t}`"));
    let forcing = match study.forcing {
        ModelForcing::Scale(s) => format!("forces x {s}{}", at(", X at")),
        ModelForcing::ForceN(f) => format!("F = {f} N{}", at(", X at")),
        ModelForcing::XMaxPpMm(x) => format!("X_max = {x} mm p-p{}", at(" at")),
    };
    format!("{name}, {forcing}: {}", varied_text(&study.vary))
}

/// `engine mass 100 to 160 kg (7 values) x ...`: each varied field by its label.
fn varied_text(vary: &[Vary]) -> String {
    let varied: Vec<String> = vary
        .iter()
        .map(|v| {
            let short = |x: f64| if x.abs() >= 1e5 { format!("{x:e}") } else { format!("{x}") };
            let (lo, hi) =
                (short(v.values.first().copied().unwrap_or(0.0)), short(v.values.last().copied().unwrap_or(0.0)));
            let label = mountfrf::figure::study::field_label(&v.name);
            let (stem, unit) = match label.strip_suffix(')').and_then(|l| l.rsplit_once(" (")) {
                Some((stem, unit)) => (stem.to_string(), format!(" {unit}")),
                None => (label, String::new()),
            };
            match v.values.len() {
                1 => format!("{stem} {lo}{unit}"),
                2 => format!("{stem} {lo}, {hi}{unit}"),
                n => format!("{stem} {lo} to {hi}{unit} ({n} values)"),
            }
        })
        .collect();
    varied.join(" x ")
}

/// `System B, inertia track n = 3, F = 200 N: engine mass 100 to 160 kg (7 values)`
fn title_of(study: &Study) -> String {
    let b = &study.base;
    let forcing = match b.forcing {
        Forcing::ForceN(f) => format!("F = {f} N"),
        Forcing::XMaxPpMm(x) => format!("X_max = {x} mm p-p"),
    };
    let (system, mount) = (b.system, b.table.mount.label());
    format!(
        "System {system:?}, {mount} n = {}, {forcing}, force on {}: {}",
        b.order,
        b.force_on.label(),
        varied_text(&study.vary)
    )
}

/// What the study was asked, as `sweep`'s JSON writes `inputs`.
fn inputs(args: &StudyArgs, study: &Study) -> serde_json::Value {
    let f = &args.flags;
    serde_json::json!({
        "system": f.system.map(|s| format!("{s:?}").to_lowercase()),
        "mount": study.base.table.mount.label(),
        "order": f.order,
        "force_on": study.base.force_on.label(),
        "x_max_pp_mm": f.x_max,
        "force_n": f.force,
        "from_hz": f.from,
        "to_hz": f.to,
        "table": study.base.table_name,
        "vary": args.vary,
        "check": study.base.check,
    })
}

/// 3 when a case has no complete result, 5 when one fails its check, else 0.
fn exit_code(r: &StudyResult) -> u8 {
    let incomplete = r.cases.iter().filter(|c| c.error.is_some() || !c.completed).count();
    let unchecked = r.cases.iter().filter(|c| !c.agreement.as_ref().is_some_and(|a| a.within_tolerance)).count();
    if incomplete > 0 {
        eprintln!("{incomplete} of {} cases have no complete result (see the table)", r.cases.len());
        3
    } else if unchecked > 0 {
        eprintln!("{unchecked} of {} cases failed their check against the level set", r.cases.len());
        5
    } else {
        0
    }
}

/// One line per case (the first and last 15 of a long study), the varied values first.
fn print_table(title: &str, vary: &[Vary], r: &StudyResult) {
    let head: Vec<String> = vary.iter().map(|v| format!("{:>12}", v.name)).collect();
    outln!("{title}");
    outln!(
        "{}  {:>10}  {:>9}  maxima of X (Hz: mm p-p, mode)  turning points  check",
        head.join(" "),
        "F (N)",
        "X_max"
    );
    let n = r.cases.len();
    for c in &r.cases {
        if n > 30 && c.index == 15 {
            outln!("  ... {} more cases (all in --json)", n - 30);
        }
        if n > 30 && (15..n - 15).contains(&c.index) {
            continue;
        }
        outln!("{}", case_line(vary, c));
    }
}

/// A case's row: its values in the order of `vary`, as the headings (its JSON `values` is keyed by
/// name, in no order).
fn case_line(vary: &[Vary], c: &StudyCase) -> String {
    let values: Vec<String> = vary
        .iter()
        .map(|v| {
            let value = c.values.get(&v.name).and_then(|x| x.as_f64());
            format!("{:>12}", value.map_or("?".into(), |x| x.to_string()))
        })
        .collect();
    if let Some(e) = &c.error {
        return format!("{}  no result: {e}", values.join(" "));
    }
    let maxima: Vec<String> = c
        .maxima
        .iter()
        .map(|m| format!("{:.3}: {:.4} ({})", m.freq_hz, m.x_pp_mm, m.mode.map_or("-".into(), |k| k.to_string())))
        .collect();
    let check = match &c.agreement {
        Some(a) if a.within_tolerance => {
            format!("ok ({:.0e})", a.max_level_residual.max(a.max_relative_x_difference.max(0.0)))
        }
        Some(_) => "OUTSIDE".to_string(),
        None => "no level-set branch".to_string(),
    };
    format!(
        "{}  {:>10.4}  {:>9.4}  {}  {}  {}{}",
        values.join(" "),
        c.force_n,
        c.x_max_pp_mm,
        maxima.join(", "),
        c.turning_points.len(),
        check,
        if c.completed { String::new() } else { format!("  ({})", c.stop) }
    )
}

/// A scenario's `[study]`: the study of the scenario's model (systems A and B, or a model file),
/// written into `out_dir` as `<id>.json`, `<id>.svg` / `<id>.png` and the recording
/// `<id>_study.rrd` (apart from the run's). Returns the number of files written and the
/// study's exit code (as `mountfrf study`).
pub fn run_scenario_study(
    scenario: &mountfrf::app::scenario::Scenario,
    out_dir: &std::path::Path,
    quiet: bool,
) -> Result<(usize, u8), Failure> {
    let st = scenario.study.as_ref().expect("a study scenario");
    let path = scenario.source.display().to_string();
    let vary_texts = st
        .vary
        .iter()
        .enumerate()
        .map(|(i, v)| v.as_vary_text().map_err(|e| bad_input(anyhow::anyhow!("{path}: study.vary[{i}]: {e}"))))
        .collect::<Result<Vec<_>, _>>()?;
    let settings = ContinuationSettings {
        freq_from_hz: scenario.band.from_hz,
        freq_to_hz: scenario.band.to_hz,
        ..Default::default()
    };
    let check = if st.check.as_deref() == Some("residual") { Check::Residual } else { Check::LevelSet };
    let (result, fig, table_name, vary) = match &scenario.model.file {
        Some(file) => scenario_model_study(scenario, &scenario.resolve(file), &vary_texts, settings, check, quiet)?,
        None => scenario_system_study(scenario, &vary_texts, settings, check, quiet)?,
    };
    std::fs::create_dir_all(out_dir)
        .map_err(|e| bad_input(anyhow::anyhow!("cannot create {}: {e}", out_dir.display())))?;
    let mut doc = serde_json::to_value(&result)?;
    doc["inputs"] = serde_json::json!({ "scenario": path, "study": st });
    let json = out_dir.join(format!("{}.json", scenario.id));
    mountfrf::sinks::files::atomic::write_atomic(&json, serde_json::to_string_pretty(&doc)?)
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", json.display()))?;
    let mut files = mountfrf::sinks::files::study_plot::write_files(&fig, out_dir)?.len() + 1;
    let rrd = out_dir.join(format!("{}_study.rrd", scenario.id));
    let saved = super::output::SavedRecording::new(&rrd);
    let rec = rerun::RecordingStreamBuilder::new("mountfrf")
        .save(&saved.partial)
        .map_err(|e| bad_input(anyhow::anyhow!("cannot write the recording {}: {e}", rrd.display())))?;
    let written = mountfrf::sinks::study_recording::record_study(&rec, &fig, &result);
    super::output::complete_recording(&rec, &saved, written)?;
    files += 1;
    if !quiet {
        print_table(&table_name, &vary, &result);
    }
    Ok((files, if result.interrupted > 0 { 130 } else { exit_code(&result) }))
}

/// What a scenario study computed: the result, its figure, the table's name and what varied.
type ScenarioStudy = (StudyResult, StudyFigure, String, Vec<Vary>);

/// A scenario study of system A or B (`[model] system`, `mount`, `table`, bodies).
fn scenario_system_study(
    scenario: &mountfrf::app::scenario::Scenario,
    vary_texts: &[String],
    settings: ContinuationSettings,
    check: Check,
    quiet: bool,
) -> Result<ScenarioStudy, Failure> {
    use mountfrf::model::system::{ForceOn, SystemKind};
    use mountfrf::model::table::MountKind;
    let st = scenario.study.as_ref().expect("a study scenario");
    let path = scenario.source.display().to_string();
    let bad = |field: &str, e: String| bad_input(anyhow::anyhow!("{path}: {field}: {e}"));
    let m = &scenario.model;
    let kind = m.mount.unwrap_or(MountKind::InertiaTrack);
    let order = m.order.unwrap_or(if kind == MountKind::InertiaTrack { 3 } else { 2 });
    let table_path = m.table.as_ref().map(|p| scenario.resolve(p));
    let (table, table_name) = load_table(kind, table_path.as_deref())?;
    build_mount(&table, order, &table_name)?;
    let vary = vary_texts
        .iter()
        .enumerate()
        .map(|(i, t)| Vary::parse(t).map_err(|e| bad(&format!("study.vary[{i}]"), e.to_string())))
        .collect::<Result<Vec<_>, _>>()?;
    let base = StudyBase {
        system: m.system.unwrap_or(SystemKind::A),
        table,
        table_name: table_name.clone(),
        order,
        force_on: m.force_on.unwrap_or(ForceOn::Engine),
        bodies: m.bodies(),
        forcing: st.forcing(),
        settings,
        check,
    };
    let study = Study::new(base, vary).map_err(|e| bad("study", e.to_string()))?;
    let progress = StudyProgress::new(study.len(), quiet);
    let result = study.run_until(&|done| progress.done(done), &super::interrupt::interrupted);
    progress.finish(result.cases.len() - result.interrupted);
    let mut fig =
        StudyFigure { title: scenario.title.clone(), ..StudyFigure::new(&scenario.id, &scenario.title, &result) };
    fig.add_backbones(&study, 40);
    Ok((result, fig, table_name, study.vary))
}

/// A scenario study of a model file (`[model] file`, `target_mount`): fields named by path.
fn scenario_model_study(
    scenario: &mountfrf::app::scenario::Scenario,
    file: &std::path::Path,
    vary_texts: &[String],
    settings: ContinuationSettings,
    check: Check,
    quiet: bool,
) -> Result<ScenarioStudy, Failure> {
    let st = scenario.study.as_ref().expect("a study scenario");
    let path = scenario.source.display().to_string();
    let forcing = ModelForcing::from(st.forcing());
    let target = scenario.model.target_mount.as_deref();
    let study = ModelStudy::new(file, target, forcing, vary_texts, settings, check)
        .map_err(|e| bad_input(anyhow::anyhow!("{path}: study: {e}")))?;
    let progress = StudyProgress::new(study.len(), quiet);
    let result = study.run_until(&|done| progress.done(done), &super::interrupt::interrupted);
    progress.finish(result.cases.len() - result.interrupted);
    let fig = StudyFigure { title: scenario.title.clone(), ..StudyFigure::new(&scenario.id, &scenario.title, &result) };
    Ok((result, fig, file.display().to_string(), study.vary.clone()))
}
