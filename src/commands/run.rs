//! `mountfrf run FILE...` and `mountfrf paper`: the arguments become one [`RunRequest`] for
//! [`mountfrf::app::run::run`], which computes the scenarios; here are its sinks (the terminal,
//! the recording, streamed to a Rerun viewer or saved as a `.rrd`, and each figure's SVG, PNG,
//! CSV, JSON and markdown, written in the background), the summary and the exit code.

use super::interrupt::{install_interrupt_handler, interrupted};
use super::output::{open_recording, OutputArgs};
use super::{app_failure, bad_input, Failure};
use mountfrf::app::inputs::{AppError, ErrorKind};
use mountfrf::app::run::{RunOutcome, RunRequest, RunSinks};
use mountfrf::app::scenario::Scenario;
use mountfrf::app::study::{StudyOutcome, StudyWatch};
use mountfrf::figure::{Figure, FigureStart, RunObserver};
use mountfrf::sinks::recording::RecordingSink;
use mountfrf::sinks::terminal::TerminalProgress;
use std::path::PathBuf;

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

pub fn run(args: &RunArgs) -> Result<u8, Failure> {
    let request = RunRequest::from_files(&args.scenarios).map_err(app_failure)?;
    let name = request.recording_name();
    run_scenarios(&request, &args.output, &name)
}

pub fn paper(args: &PaperArgs) -> Result<u8, Failure> {
    run_scenarios(&RunRequest::paper().map_err(app_failure)?, &args.output, "paper")
}

/// The threads writing the figures' report files: each gives the number of files or an error.
type Writers = Vec<std::thread::JoinHandle<Result<usize, String>>>;

/// The run's sinks: the terminal and the recording watch it, the figures' files are written in
/// the background while the next figure computes (joined at the end), and a study's outputs
/// go into `--out`.
struct Sinks<'a> {
    terminal: TerminalProgress,
    recording: RecordingSink,
    writers: Writers,
    out: &'a OutputArgs,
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
    fn figure_done(&mut self, f: &Figure) {
        self.terminal.figure_done(f);
        self.recording.figure_done(f);
    }
    fn cancelled(&self) -> bool {
        interrupted()
    }
}

impl RunSinks for Sinks<'_> {
    fn figure_computed(&mut self, figure: Figure) {
        if self.out.no_files {
            return;
        }
        let dir = self.out.out.clone();
        self.writers.push(std::thread::spawn(move || {
            mountfrf::sinks::files::export::write_figure_files(&figure, &dir)
                .map(|f| f.len())
                .map_err(|e| format!("{}: {e}", figure.id))
        }));
    }

    fn keep(&mut self) {
        self.recording.flush();
    }

    fn study_watch(&self) -> Box<dyn StudyWatch> {
        Box::new(super::study::Progress::new(self.out.quiet))
    }

    fn study_done(&mut self, scenario: &Scenario, outcome: &StudyOutcome) -> Result<(usize, u8), AppError> {
        super::study::write_scenario_study(scenario, outcome, &self.out.out, self.out.quiet).map_err(|f| {
            let kind = if f.code == 2 { ErrorKind::BadInput } else { ErrorKind::Failed };
            AppError::new(kind, format!("{:#}", f.error))
        })
    }
}

/// Runs scenarios into one recording; a failing scenario is reported and the others go on.
fn run_scenarios(request: &RunRequest, out: &OutputArgs, recording_name: &str) -> Result<u8, Failure> {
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
    let only_studies = request.only_studies() && out.connect.is_none() && !out.spawn;
    let (rec, destination, saved) = if only_studies && out.save.is_none() {
        let studies: Vec<String> = request.study_recordings(&out.out).iter().map(|p| p.display().to_string()).collect();
        (rerun::RecordingStream::disabled(), format!("saved to {}", studies.join(", ")), None)
    } else {
        let opened = open_recording(&out.destination(recording_name))?;
        (opened.stream, opened.destination, Some(opened.saved))
    };
    install_interrupt_handler();
    let mut recording = RecordingSink::new(rec);
    recording.active_tab = out.open_tab.clone();
    // Without a viewer the recording is written in bulk, off the compute path.
    recording.live = out.connect.is_some() || out.spawn;
    // The layout goes first, so that a live viewer is readable from the first curve.
    recording.plan(&request.planned());
    let terminal = TerminalProgress::new(out.quiet);
    let mut sinks = Sinks { terminal, recording, writers: Vec::new(), out };
    let mut outcome = mountfrf::app::run::run(request, &mut sinks);
    let Sinks { terminal, mut recording, writers, .. } = sinks;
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

/// Waits for the report files, counting them and their failures (in the figures' order).
fn join_writers(writers: Writers, outcome: &mut RunOutcome) {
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
fn exit_code(outcome: &RunOutcome, sink_errors: &[String], destination: &str, disagreements: usize) -> u8 {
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
