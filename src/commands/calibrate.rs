//! `mountfrf calibrate`: named fields of a model file fitted to a rig's record (least squares on
//! the log amplitudes of the stepped prediction), with 95 % intervals, their correlation, the
//! comparison at the fit and the model file written back with the fitted values.

use super::compare::{open_rig_recording, print_comparison, write_json, write_outputs, OpenRecording, RigArgs};
use super::{app_failure, Failure};
use mountfrf::analysis::rig::calibrate::{CalibrationResult, FreeParameter, IterationRecord};
use mountfrf::app::inputs::{AppError, ErrorKind};
use mountfrf::app::rig::{CalibrateRequest, CalibrationWatch, Loaded};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct CalibrateArgs {
    #[command(flatten)]
    pub rig: RigArgs,
    /// A number of the model file to fit, by path as `study --model --vary` takes it
    /// (`body.engine.mass_kg`, `mount.lower.k_n_per_m[2]`), optionally with bounds `PATH=LO:HI`
    /// (either may be left out: `PATH=0:`). Give it once per parameter.
    #[arg(long, required = true, value_name = "PATH[=LO:HI]")]
    pub free: Vec<String>,
    /// Write the model file with the fitted values here (comments and layout kept).
    #[arg(long, value_name = "F.toml")]
    pub out_model: Option<PathBuf>,
    /// Iteration limit: no convergence within it is exit code 3 (the best point is kept).
    #[arg(long, default_value_t = 50)]
    pub max_iterations: usize,
    /// Residuals beyond this many dB weigh as in Huber's loss (the steps between two jumps).
    #[arg(long, default_value_t = 3.0)]
    pub huber_db: f64,
}

pub fn run(args: &CalibrateArgs) -> Result<u8, Failure> {
    let request = CalibrateRequest {
        rig: args.rig.request(),
        free: args.free.clone(),
        out_model: args.out_model.clone(),
        max_iterations: args.max_iterations,
        huber_db: args.huber_db,
        interrupt: Some(super::interrupt::interrupted),
    };
    let mut watch = Watch { args, stream: None, started: std::time::Instant::now() };
    let outcome = mountfrf::app::rig::calibrate_rig(&request, &mut watch).map_err(app_failure)?;
    let (loaded, result) = (&outcome.loaded, &outcome.result);
    if outcome.interrupted {
        eprintln!(
            "interrupted after {} iterations: the best point is kept (JSON, --out-model, recording)",
            result.iterations
        );
    }
    print_summary(loaded, result, outcome.elapsed.as_secs_f64());
    print_parameters(result);
    print_comparison(&outcome.comparison);
    let opened = watch.stream.map(|s| {
        s.warn();
        s.opened
    });
    write_json(args.rig.json.as_deref(), &outcome.document)?;
    if let (Some(out), Some(text)) = (&args.out_model, &outcome.model_text) {
        mountfrf::sinks::files::atomic::write_atomic(out, text.clone())
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", out.display()))?;
        outln!("  wrote {}", out.display());
    }
    write_outputs(&args.rig, loaded, &outcome.comparison, Some(result), opened.flatten())?;
    Ok(if outcome.interrupted {
        130
    } else if result.converged || result.stopped {
        0
    } else {
        eprintln!(
            "no convergence within {} iterations: the best point is kept (JSON, --out-model)",
            args.max_iterations
        );
        3
    })
}

/// The calibration on the terminal and, where asked for, in the recording as it runs.
struct Watch<'a> {
    args: &'a CalibrateArgs,
    stream: Option<Streamed>,
    started: std::time::Instant,
}

impl CalibrationWatch for Watch<'_> {
    fn started(&mut self, loaded: &Loaded, free: &[FreeParameter]) -> Result<(), AppError> {
        super::interrupt::install_interrupt_handler();
        let opened =
            open_rig_recording(&self.args.rig).map_err(|f| AppError::new(kind_of(f.code), format!("{:#}", f.error)))?;
        self.stream = Some(Streamed::new(opened, &loaded.record, free));
        self.started = std::time::Instant::now();
        eprintln!(
            "calibrating {} parameters on {} values of {}",
            free.len(),
            loaded.record.measured_values(),
            loaded.record.path
        );
        Ok(())
    }

    fn iteration(&mut self, it: &IterationRecord) -> bool {
        eprintln!(
            "  iteration {:>3}: residual {:.4} dB RMS, step {:.3e}, {:.1} s",
            it.iteration,
            it.residual_rms_db,
            it.step,
            self.started.elapsed().as_secs_f64()
        );
        if let Some(s) = &mut self.stream {
            s.iteration(it);
        }
        !super::interrupt::interrupted()
    }
}

/// The kind of an exit code (a failure of the command's own, handed through the app).
fn kind_of(code: u8) -> ErrorKind {
    match code {
        2 => ErrorKind::BadInput,
        3 => ErrorKind::Incomplete,
        5 => ErrorKind::Unverified,
        _ => ErrorKind::Failed,
    }
}

/// How the run went, on the terminal.
fn print_summary(loaded: &Loaded, result: &CalibrationResult, elapsed: f64) {
    outln!("{} calibrated on {}", loaded.model.system.name, loaded.record.path);
    outln!(
        "  {} iterations ({}), {} predictions and {} parameter continuations, {:.2} s; residual {:.4} dB RMS (start {:.3})",
        result.iterations,
        if result.converged { "converged" } else { "not converged" },
        result.predictions,
        result.continuations,
        elapsed,
        result.residual_rms_db,
        result.start_residual_rms_db
    );
}

/// Every iteration to the open recording as it comes; the first error is kept for a warning
/// (the fit goes on without the viewer).
struct Streamed {
    opened: Option<OpenRecording>,
    record: mountfrf::analysis::rig::RigRecord,
    starts: Vec<(String, f64)>,
    error: Option<String>,
}

impl Streamed {
    fn new(opened: Option<OpenRecording>, record: &mountfrf::analysis::rig::RigRecord, free: &[FreeParameter]) -> Self {
        let starts = free.iter().map(|f| (f.path.clone(), f.start)).collect();
        let mut s = Streamed { opened, record: record.clone(), starts, error: None };
        if let Some(opened) = &s.opened {
            let r = mountfrf::sinks::rig_recording::record_fit_points(&opened.stream, &s.record);
            s.keep(r);
        }
        s
    }

    fn keep(&mut self, r: Result<(), rerun::RecordingStreamError>) {
        if let Err(e) = r {
            self.error.get_or_insert(e.to_string());
        }
    }

    fn iteration(&mut self, it: &mountfrf::analysis::rig::calibrate::IterationRecord) {
        if let Some(opened) = self.opened.as_ref().filter(|_| self.error.is_none()) {
            let r = mountfrf::sinks::rig_recording::record_iteration(&opened.stream, &self.record, &self.starts, it);
            self.keep(r);
        }
    }

    fn warn(&self) {
        if let Some(e) = &self.error {
            eprintln!("warning: the recording stopped taking the iterations: {e}");
        }
    }
}

/// The fitted parameters with their intervals, their correlation and the warnings.
fn print_parameters(result: &mountfrf::analysis::rig::calibrate::CalibrationResult) {
    outln!("  {:<32} {:>14} {:>14} {:>30}", "parameter", "start", "value", "95 % interval");
    for p in &result.parameters {
        outln!("  {:<32} {:>14.6} {:>14.6} {:>14.6} .. {:<14.6}", p.path, p.start, p.value, p.ci95[0], p.ci95[1]);
    }
    if result.parameters.len() > 1 {
        outln!("  correlation:");
        for (p, row) in result.parameters.iter().zip(&result.correlation) {
            let cells: Vec<String> = row.iter().map(|r| format!("{r:>8.4}")).collect();
            outln!("    {:<32} {}", p.path, cells.join(" "));
        }
    }
    for w in &result.warnings {
        eprintln!("warning: {w}");
    }
}
