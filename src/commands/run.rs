//! `mountfrf run FILE...` and `mountfrf paper`: scenarios computed into figures, streamed to a
//! Rerun viewer or saved as a `.rrd`, and written as SVG, PNG, CSV, JSON and markdown.

use super::interrupt::{install_interrupt_handler, interrupted};
use super::output::{open_recording, OutputArgs};
use super::{bad_input, Failure};
use mountfrf::app::scenario::Scenario;
use mountfrf::app::{compute_figure, Workspace};
use mountfrf::figure::{FigureStart, RunObserver};
use mountfrf::sinks::recording::RecordingSink;
use mountfrf::sinks::terminal::TerminalProgress;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct RunArgs {
    /// Scenario files (TOML), e.g. data/scenarios/fig8.toml.
    #[arg(required = true)]
    pub scenarios: Vec<PathBuf>,
    #[command(flatten)]
    pub output: OutputArgs,
}

#[derive(clap::Args)]
pub struct PaperArgs {
    #[command(flatten)]
    pub output: OutputArgs,
}

/// The scenarios of the paper's figures and tables, in the paper's order, compiled in.
pub fn paper_scenarios() -> Vec<(&'static str, &'static str)> {
    mountfrf::app::paper::SCENARIOS.to_vec()
}

/// Fans events out to the terminal and the recording.
struct Sinks<'a> {
    terminal: &'a mut TerminalProgress,
    recording: &'a mut RecordingSink,
}

impl RunObserver for Sinks<'_> {
    fn figure_started(&mut self, s: &FigureStart) {
        self.terminal.figure_started(s);
        self.recording.figure_started(s);
    }
    fn step(&mut self, c: &str, r: &mountfrf::solve::continuation::StepRecord) {
        self.terminal.step(c, r);
        self.recording.step(c, r);
    }
    fn series_done(&mut self, id: &str, p: &mountfrf::figure::Panel, s: &mountfrf::figure::Series) {
        self.terminal.series_done(id, p, s);
        self.recording.series_done(id, p, s);
    }
    fn note(&mut self, id: &str, t: &str) {
        self.terminal.note(id, t);
        self.recording.note(id, t);
    }
    fn figure_done(&mut self, f: &mountfrf::figure::Figure) {
        self.terminal.figure_done(f);
        self.recording.figure_done(f);
    }
    fn cancelled(&self) -> bool {
        interrupted()
    }
}

/// Runs scenarios into one recording; a failing scenario is reported and the others go on.
pub fn run_scenarios(scenarios: Vec<Scenario>, out: &OutputArgs, recording_name: &str) -> Result<u8, Failure> {
    if !out.no_files {
        std::fs::create_dir_all(&out.out).map_err(|e| {
            bad_input(anyhow::anyhow!(
                "cannot create the output folder {}: {e} (choose another --out)",
                out.out.display()
            ))
        })?;
    }
    // A run of studies only has their recordings (`<id>_study.rrd`), not a near-empty one of its
    // own, unless a viewer or a --save file is asked for.
    let only_studies = scenarios.iter().all(|s| s.study.is_some()) && out.connect.is_none() && !out.spawn;
    let (rec, destination, saved) = if only_studies && out.save.is_none() {
        let studies: Vec<String> =
            scenarios.iter().map(|s| out.out.join(format!("{}_study.rrd", s.id)).display().to_string()).collect();
        (rerun::RecordingStream::disabled(), format!("saved to {}", studies.join(", ")), None)
    } else {
        let (rec, destination, saved) = open_recording(out, recording_name)?;
        (rec, destination, Some(saved))
    };
    install_interrupt_handler();
    let mut recording = RecordingSink::new(rec);
    recording.active_tab = out.open_tab.clone();
    // Without a viewer the recording is written in bulk, off the compute path.
    recording.live = out.connect.is_some() || out.spawn;
    // The layout goes first, so that a live viewer is readable from the first curve.
    let planned: Vec<FigureStart> =
        scenarios.iter().filter(|s| s.study.is_none()).map(mountfrf::app::figure_start).collect();
    recording.plan(&planned);
    let mut terminal = TerminalProgress::new(out.quiet);
    let (mut outcome, writers) = compute_all(&scenarios, out, &mut terminal, &mut recording);
    // The final layout, with the axis ranges of the computed panels (planned at the start); the
    // recording completed (footer and all) while the last figures' files are still written.
    recording.send_blueprint();
    recording.finish();
    join_writers(writers, &mut outcome);
    if !out.quiet {
        eprint!("{}", terminal.summary());
    }
    match &saved {
        // Nothing was computed: an earlier complete recording stays, and no empty one is left.
        Some(saved) if outcome.computed == 0 && !interrupted() => {
            let _ = saved.discard();
            outln!("no recording: nothing was computed");
        }
        Some(saved) => {
            super::output::finish(saved)?;
            outln!("recording {destination}");
        }
        None => outln!("recording {destination}"),
    }
    if !out.no_files {
        outln!("{} files in {}", outcome.written, out.out.display());
    }
    if out.report_memory {
        if let Some(p) = crate::commands::bench::peak_memory_mib() {
            outln!("peak memory: {p:.1} MiB");
        }
    }
    Ok(exit_code(&outcome, recording.errors(), &destination, terminal.disagreements()))
}

/// What a run's figures came to.
struct Outcome {
    /// Scenarios that failed and report files that could not be written.
    failures: Vec<String>,
    /// Some failure was the input's fault (a model the scenario describes cannot be built).
    input_error: bool,
    /// Report files written.
    written: usize,
    /// Figures and studies computed (in whole or, interrupted, in part).
    computed: usize,
}

/// The threads writing the figures' report files: each gives the number of files or an error.
type Writers = Vec<std::thread::JoinHandle<Result<usize, String>>>;

/// Computes the figures in order until the end or Ctrl-C, each one's report files rendered in
/// the background while the next computes (joined by [`join_writers`]).
fn compute_all(
    scenarios: &[Scenario],
    out: &OutputArgs,
    terminal: &mut TerminalProgress,
    recording: &mut RecordingSink,
) -> (Outcome, Writers) {
    let mut outcome = Outcome { failures: Vec::new(), input_error: false, written: 0, computed: 0 };
    let mut workspace = Workspace::default();
    let mut writers: Writers = Vec::new();
    for (i, scenario) in scenarios.iter().enumerate() {
        // This scenario's cases, then the next one's, start in the background (in the panels'
        // order, as the panels would ask for them): the next figure's sweeps use the cores
        // while this figure's serial parts run.
        for s in scenarios[i..].iter().take(2).filter(|s| s.study.is_none()) {
            mountfrf::app::panels::prefetch_scenario(s, &mut workspace);
        }
        if scenario.study.is_some() {
            // A study has its own figure and recording (timeline `study_step`).
            match super::study::run_scenario_study(scenario, &out.out, out.quiet) {
                Ok((files, 0)) => {
                    outcome.written += files;
                    outcome.computed += 1;
                }
                Ok((files, code)) => {
                    outcome.written += files;
                    outcome.computed += 1;
                    outcome
                        .failures
                        .push(format!("{}: the study ended with exit code {code} (see its table)", scenario.id));
                }
                Err(e) => {
                    outcome.input_error |= e.code == 2;
                    outcome.failures.push(format!("{:#}", e.error));
                }
            }
            continue;
        }
        let mut sinks = Sinks { terminal: &mut *terminal, recording: &mut *recording };
        match compute_figure(scenario, &mut workspace, &mut sinks) {
            Ok(figure) => {
                outcome.computed += 1;
                if !out.no_files {
                    let dir = out.out.clone();
                    writers.push(std::thread::spawn(move || {
                        mountfrf::sinks::files::export::write_figure_files(&figure, &dir)
                            .map(|f| f.len())
                            .map_err(|e| format!("{}: {e}", figure.id))
                    }));
                }
            }
            Err(mountfrf::app::FigureError::Cancelled { .. }) => break,
            // Reported once, with the others, at the end (`exit_code`).
            Err(e) => {
                outcome.input_error |= e.is_input_error();
                outcome.failures.push(e.to_string());
            }
        }
        if interrupted() {
            break;
        }
        // What is computed so far is on disk (or in the viewer) whatever happens next.
        recording.flush();
    }
    (outcome, writers)
}

/// Waits for the report files, counting them and their failures (in the figures' order).
fn join_writers(writers: Writers, outcome: &mut Outcome) {
    for w in writers {
        match w.join() {
            Ok(Ok(n)) => outcome.written += n,
            Ok(Err(e)) => outcome.failures.push(e),
            Err(_) => outcome.failures.push("a report writer failed".into()),
        }
    }
}

/// Reports what went wrong and gives the exit code: 130 interrupted, 2 bad input, 1 a figure
/// failed, 4 the viewer went away, 0 done.
fn exit_code(outcome: &Outcome, sink_errors: &[String], destination: &str, disagreements: usize) -> u8 {
    for e in sink_errors.iter().take(3) {
        eprintln!("recording error: {e}");
    }
    for f in &outcome.failures {
        eprintln!("failed: {f}");
    }
    if interrupted() {
        eprintln!("interrupted: the recording {destination} holds what was computed before");
        130
    } else if outcome.input_error {
        2
    } else if !outcome.failures.is_empty() {
        1
    } else if !sink_errors.is_empty() {
        eprintln!("the viewer went away or the stream failed; the recording is complete in {destination}");
        4
    } else if disagreements > 0 {
        eprintln!(
            "{disagreements} nonlinear curve(s) disagree with the level set beyond the tolerance: see the figures' warnings"
        );
        5
    } else {
        0
    }
}

pub fn run(args: &RunArgs) -> Result<u8, Failure> {
    let mut scenarios = Vec::new();
    for p in &args.scenarios {
        let scenario = Scenario::from_file(p).map_err(bad_input)?;
        if let Some(first) = scenarios.iter().find(|s: &&Scenario| s.id == scenario.id) {
            return Err(bad_input(anyhow::anyhow!(
                "{}: id: `{}` is also the id of {}: the two would write the same files; give each scenario its own id",
                p.display(),
                scenario.id,
                first.source.display()
            )));
        }
        scenarios.push(scenario);
    }
    let name = if scenarios.len() == 1 { scenarios[0].id.clone() } else { "run".to_string() };
    run_scenarios(scenarios, &args.output, &name)
}

pub fn paper(args: &PaperArgs) -> Result<u8, Failure> {
    let mut scenarios = Vec::new();
    for (path, text) in paper_scenarios() {
        scenarios.push(
            Scenario::from_toml_str(text, Path::new(path)).map_err(|e| anyhow::anyhow!("shipped scenario: {e}"))?,
        );
    }
    run_scenarios(scenarios, &args.output, "paper")
}
