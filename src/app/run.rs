//! `run` and `paper` from one request: scenarios (files, or the paper's compiled-in ones) computed
//! in order into figures, each figure's cases started in the background while the one before is
//! finished; a scenario's `[study]` solved as `study` solves one; a failing scenario reported
//! and the others computed; a stop asked for (Ctrl-C) ends the run between figures. Where the
//! figures go (terminal, recording, files) is the caller's [`RunSinks`].

use super::inputs::{AppError, ErrorKind};
use super::scenario::Scenario;
use super::study::{scenario_study, StudyOutcome, StudyWatch};
use super::{compute_figure, figure_start, FigureError, Workspace};
use crate::figure::{Figure, FigureStart, RunObserver};
use std::path::{Path, PathBuf};

/// The scenarios of one run, in the order they are computed.
pub struct RunRequest {
    pub scenarios: Vec<Scenario>,
}

impl RunRequest {
    /// Scenario files, each with an id of its own (two of one id would write the same files).
    pub fn from_files(paths: &[PathBuf]) -> Result<Self, AppError> {
        let mut scenarios: Vec<Scenario> = Vec::new();
        for p in paths {
            let scenario = Scenario::from_file(p).map_err(|e| AppError::from_error(ErrorKind::BadInput, &e))?;
            if let Some(first) = scenarios.iter().find(|s| s.id == scenario.id) {
                return Err(AppError::bad_input(format!(
                    "{}: id: `{}` is also the id of {}: the two would write the same files; give each scenario its own id",
                    p.display(),
                    scenario.id,
                    first.source.display()
                )));
            }
            scenarios.push(scenario);
        }
        Ok(RunRequest { scenarios })
    }

    /// The paper's figures and tables, in the paper's order ([`super::paper::SCENARIOS`]).
    pub fn paper() -> Result<Self, AppError> {
        let scenarios = super::paper::SCENARIOS
            .iter()
            .map(|(path, text)| {
                Scenario::from_toml_str(text, Path::new(path))
                    .map_err(|e| AppError::new(ErrorKind::Failed, format!("shipped scenario: {e}")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(RunRequest { scenarios })
    }

    /// The name of the run's recording: the scenario's id for one scenario, else `run`.
    pub fn recording_name(&self) -> String {
        match self.scenarios.as_slice() {
            [one] => one.id.clone(),
            _ => "run".to_string(),
        }
    }

    /// Every scenario is a study: each has a recording of its own (`<id>_study.rrd`), and the
    /// run none of its own unless one is asked for.
    pub fn only_studies(&self) -> bool {
        self.scenarios.iter().all(|s| s.study.is_some())
    }

    /// The recordings of the studies, `<id>_study.rrd` in `dir`.
    pub fn study_recordings(&self, dir: &Path) -> Vec<PathBuf> {
        self.scenarios.iter().map(|s| dir.join(format!("{}_study.rrd", s.id))).collect()
    }

    /// What the figures will be (the studies have their own), for a layout sent first.
    pub fn planned(&self) -> Vec<FigureStart> {
        self.scenarios.iter().filter(|s| s.study.is_none()).map(figure_start).collect()
    }
}

/// Where a run's results go, beside watching it ([`RunObserver`]: its steps, curves, figures and
/// Ctrl-C): the figures' files and a study's outputs.
pub trait RunSinks: RunObserver {
    /// A figure is computed (and was seen by [`RunObserver::figure_done`]): its files.
    fn figure_computed(&mut self, figure: Figure);
    /// What is computed so far is to be kept (on disk, in the viewer) whatever happens next.
    fn keep(&mut self);
    /// The watch of a scenario's study (its progress and Ctrl-C), made for each study.
    fn study_watch(&self) -> Box<dyn StudyWatch>;
    /// A scenario's study is solved: its outputs. Gives the files written and the study's exit
    /// code (as `mountfrf study` would end).
    fn study_done(&mut self, scenario: &Scenario, outcome: &StudyOutcome) -> Result<(usize, u8), AppError>;
}

/// What a run's figures and studies came to.
#[derive(Debug, Default)]
pub struct RunOutcome {
    /// Scenarios that failed (and, added by the caller, report files that could not be written).
    pub failures: Vec<String>,
    /// Some failure was the input's fault (a model the scenario describes cannot be built).
    pub input_error: bool,
    /// Files the studies wrote (the figures' files are the sinks' to count).
    pub written: usize,
    /// Figures and studies computed (in whole or, interrupted, in part).
    pub computed: usize,
}

/// Computes the request's scenarios in order until the end or a stop, into `sinks`.
pub fn run(request: &RunRequest, sinks: &mut dyn RunSinks) -> RunOutcome {
    let scenarios = &request.scenarios;
    let mut outcome = RunOutcome::default();
    let mut workspace = Workspace::default();
    for (i, scenario) in scenarios.iter().enumerate() {
        // This scenario's cases, then the next one's, start in the background (in the panels'
        // order, as the panels would ask for them): the next figure's sweeps use the cores
        // while this figure's serial parts run.
        for s in scenarios[i..].iter().take(2).filter(|s| s.study.is_none()) {
            super::panels::prefetch_scenario(s, &mut workspace);
        }
        if scenario.study.is_some() {
            // A study has its own figure and recording (timeline `study_step`).
            let watch = sinks.study_watch();
            let done = scenario_study(scenario, watch.as_ref()).and_then(|study| sinks.study_done(scenario, &study));
            match done {
                Ok((files, code)) => {
                    outcome.written += files;
                    outcome.computed += 1;
                    if code != 0 {
                        outcome
                            .failures
                            .push(format!("{}: the study ended with exit code {code} (see its table)", scenario.id));
                    }
                }
                Err(e) => {
                    outcome.input_error |= e.kind == ErrorKind::BadInput;
                    outcome.failures.push(e.message);
                }
            }
            continue;
        }
        match compute_figure(scenario, &mut workspace, &mut *sinks) {
            Ok(figure) => {
                outcome.computed += 1;
                sinks.figure_computed(figure);
            }
            Err(FigureError::Cancelled { .. }) => break,
            // Reported once, with the others, at the end.
            Err(e) => {
                outcome.input_error |= e.is_input_error();
                outcome.failures.push(e.to_string());
            }
        }
        if sinks.cancelled() {
            break;
        }
        sinks.keep();
    }
    outcome
}
