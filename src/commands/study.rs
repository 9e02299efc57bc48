//! `mountfrf study`: one model varied over named fields (`--vary m_e_kg=100:160:7`, several for
//! a grid; or a model file's numbers by path, `--model FILE.toml --vary body.engine.mass_kg=...`),
//! every case solved like `sweep`, a table on the terminal, progress on stderr and everything as
//! JSON. The arguments become one [`StudyRequest`] for [`mountfrf::app::study::study`].

use super::system_flags::SystemFlags;
use super::{app_failure, bad_input, Failure};
use mountfrf::analysis::study::{Check, StudyCase, StudyResult, Vary};
use mountfrf::app::study::{StudyOutcome, StudyRequest, StudyWatch};
use mountfrf::figure::study::StudyFigure;
use mountfrf::sinks::terminal::StudyProgress;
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

pub fn run(args: &StudyArgs) -> Result<u8, Failure> {
    let request = request(args)?;
    super::interrupt::install_interrupt_handler();
    let outcome = mountfrf::app::study::study(&request, &Progress::new(args.quiet)).map_err(app_failure)?;
    let result = &outcome.result;
    print_table(&outcome.heading, &outcome.vary, result);
    if let Some(path) = &args.json {
        write_json(path, &outcome.document)?;
        outln!("  wrote {}", path.display());
    }
    write_figure_and_recording(args, &outcome)?;
    if result.interrupted > 0 {
        eprintln!(
            "interrupted: {} of {} cases not solved (the others are written)",
            result.interrupted,
            result.cases.len()
        );
        return Ok(130);
    }
    Ok(exit_code(result))
}

/// The request the arguments make.
fn request(args: &StudyArgs) -> Result<StudyRequest, Failure> {
    let f = &args.flags;
    let system = f.request("--mount, --order and --table")?;
    Ok(StudyRequest {
        system,
        x_max_pp_mm: f.x_max,
        force_n: f.force,
        band_hz: (f.from, f.to),
        vary: args.vary.clone(),
        check: match args.check {
            CheckArg::LevelSet => Check::LevelSet,
            CheckArg::Residual => Check::Residual,
        },
        threads: args.threads,
        json: args.json.clone(),
        figures: args.figures.clone(),
        recording: args.save.is_some() || args.connect.is_some() || args.spawn,
    })
}

/// The study's bar on stderr, made once the number of cases is known; Ctrl-C stops it.
pub(super) struct Progress {
    quiet: bool,
    bar: std::sync::OnceLock<StudyProgress>,
}

impl Progress {
    pub(super) fn new(quiet: bool) -> Self {
        Progress { quiet, bar: std::sync::OnceLock::new() }
    }
}

impl StudyWatch for Progress {
    fn started(&self, cases: usize) {
        let _ = self.bar.set(StudyProgress::new(cases, self.quiet));
    }

    fn done(&self, done: usize) {
        if let Some(bar) = self.bar.get() {
            bar.done(done);
        }
    }

    fn cancelled(&self) -> bool {
        super::interrupt::interrupted()
    }

    fn finished(&self, solved: usize) {
        if let Some(bar) = self.bar.get() {
            bar.finish(solved);
        }
    }
}

/// The document as pretty JSON at `path` (through a temporary file).
fn write_json(path: &Path, document: &serde_json::Value) -> Result<(), Failure> {
    mountfrf::sinks::files::atomic::write_atomic(path, serde_json::to_string_pretty(document)?)
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
    Ok(())
}

/// `--figures` and the recording of a study's figure (with its backbones).
fn write_figure_and_recording(args: &StudyArgs, outcome: &StudyOutcome) -> Result<(), Failure> {
    if let Some(dir) = &args.figures {
        std::fs::create_dir_all(dir)
            .map_err(|e| bad_input(anyhow::anyhow!("--figures {}: cannot create the folder: {e}", dir.display())))?;
        for p in mountfrf::sinks::files::study_plot::write_files(&outcome.figure, dir)? {
            outln!("  wrote {}", p.display());
        }
    }
    let Some(fig) = &outcome.recording_figure else { return Ok(()) };
    let flags = (args.save.as_deref(), args.connect.as_deref(), args.spawn);
    let opened =
        super::output::open_recording(&super::output::destination_beside(args.figures.as_deref(), flags, "study"))?;
    let written = mountfrf::sinks::study_recording::record_study(&opened.stream, fig, &outcome.result);
    super::output::complete_recording(&opened, written)?;
    outln!("  recording {}", opened.destination);
    Ok(())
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

/// A scenario's `[study]` (solved by `app::study::scenario_study`), written into `out_dir` as
/// `<id>.json`, `<id>.svg` / `<id>.png` and the recording `<id>_study.rrd` (apart from the
/// run's). Returns the number of files written and the study's exit code (as `mountfrf study`).
pub fn write_scenario_study(
    scenario: &mountfrf::app::scenario::Scenario,
    outcome: &StudyOutcome,
    out_dir: &std::path::Path,
    quiet: bool,
) -> Result<(usize, u8), Failure> {
    std::fs::create_dir_all(out_dir)
        .map_err(|e| bad_input(anyhow::anyhow!("cannot create {}: {e}", out_dir.display())))?;
    write_json(&out_dir.join(format!("{}.json", scenario.id)), &outcome.document)?;
    let fig: &StudyFigure = &outcome.figure;
    let mut files = mountfrf::sinks::files::study_plot::write_files(fig, out_dir)?.len() + 1;
    let rrd = out_dir.join(format!("{}_study.rrd", scenario.id));
    let opened = super::output::save_recording(&rrd)?;
    let written = mountfrf::sinks::study_recording::record_study(&opened.stream, fig, &outcome.result);
    super::output::complete_recording(&opened, written)?;
    files += 1;
    let result = &outcome.result;
    if !quiet {
        print_table(&outcome.heading, &outcome.vary, result);
    }
    Ok((files, if result.interrupted > 0 { 130 } else { exit_code(result) }))
}
