//! `mountfrf calibrate`: named fields of a model file fitted to a rig's record (least squares on
//! the log amplitudes of the stepped prediction), with 95 % intervals, their correlation, the
//! comparison at the fit and the model file written back with the fitted values.

use super::compare::{open_rig_recording, print_comparison, write_json, write_outputs, OpenRecording, RigArgs};
use super::{bad_input, output_paths, Failure};
use mountfrf::analysis::rig::calibrate::{calibrate, CalibrationResult, CalibrationSettings, FreeParameter};
use mountfrf::analysis::rig::compare::compare;
use mountfrf::analysis::rig::predict::predict;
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
    let loaded = args.rig.load()?;
    let free = checked_flags(args, &loaded)?;
    super::interrupt::install_interrupt_handler();
    let settings = CalibrationSettings {
        max_iterations: args.max_iterations,
        huber_db: args.huber_db,
        interrupt: Some(super::interrupt::interrupted),
        ..Default::default()
    };
    let fields = &loaded.fields;
    let build = |values: &[f64]| fields.build(&free, values);
    let opened = open_rig_recording(&args.rig)?;
    let mut stream = Streamed::new(opened.as_ref(), &loaded.record, &free);
    let started = std::time::Instant::now();
    eprintln!(
        "calibrating {} parameters on {} values of {}",
        free.len(),
        loaded.record.measured_values(),
        loaded.record.path
    );
    let result = calibrate(&loaded.record, &free, &build, &settings, &mut |it| {
        eprintln!(
            "  iteration {:>3}: residual {:.4} dB RMS, step {:.3e}, {:.1} s",
            it.iteration,
            it.residual_rms_db,
            it.step,
            started.elapsed().as_secs_f64()
        );
        stream.iteration(it);
        !super::interrupt::interrupted()
    })
    .map_err(bad_input)?;
    let elapsed = started.elapsed().as_secs_f64();
    let interrupted = super::interrupt::interrupted();
    if interrupted {
        eprintln!(
            "interrupted after {} iterations: the best point is kept (JSON, --out-model, recording)",
            result.iterations
        );
    }
    let values: Vec<f64> = result.parameters.iter().map(|p| p.value).collect();
    let (system, force) = fields.build(&free, &values).map_err(|e| anyhow::anyhow!(e))?;
    let prediction = match result.prediction.clone() {
        Some(p) => p,
        None => predict(&system, force, &loaded.record)?,
    };
    let comparison = compare(&system, &loaded.record, &prediction);
    print_summary(&loaded, &result, elapsed);
    print_parameters(&result);
    print_comparison(&comparison);
    stream.warn();
    let json = summary_json(args, &loaded, &result, &comparison, (elapsed, interrupted));
    write_json(args.rig.json.as_deref(), &json)?;
    write_model(args, &loaded, &free, &result)?;
    write_outputs(&args.rig, &loaded, &comparison, Some(&result), opened)?;
    Ok(if interrupted {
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

/// How the run went, on the terminal.
fn print_summary(loaded: &super::compare::Loaded, result: &CalibrationResult, elapsed: f64) {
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

/// The JSON of `--json`.
fn summary_json(
    args: &CalibrateArgs,
    loaded: &super::compare::Loaded,
    result: &CalibrationResult,
    comparison: &mountfrf::analysis::rig::compare::Comparison,
    (seconds, interrupted): (f64, bool),
) -> serde_json::Value {
    serde_json::json!({
        "model": args.rig.model.display().to_string(),
        "measured": loaded.record.path,
        "parameters": result.parameters,
        "correlation": result.correlation,
        "residual_rms_db": result.residual_rms_db,
        "iterations": result.iterations,
        "converged": result.converged,
        "interrupted": interrupted,
        "seconds": seconds,
        "calibration": result,
        "comparison": comparison,
    })
}

/// Every iteration to the open recording as it comes; the first error is kept for a warning
/// (the fit goes on without the viewer).
struct Streamed<'a> {
    rec: Option<&'a rerun::RecordingStream>,
    record: &'a mountfrf::analysis::rig::RigRecord,
    starts: Vec<(String, f64)>,
    error: Option<String>,
}

impl<'a> Streamed<'a> {
    fn new(
        opened: Option<&'a OpenRecording>,
        record: &'a mountfrf::analysis::rig::RigRecord,
        free: &[FreeParameter],
    ) -> Streamed<'a> {
        let rec = opened.map(|o| &o.0);
        let mut s =
            Streamed { rec, record, starts: free.iter().map(|f| (f.path.clone(), f.start)).collect(), error: None };
        if let Some(rec) = rec {
            s.keep(mountfrf::sinks::rig_recording::record_fit_points(rec, record));
        }
        s
    }

    fn keep(&mut self, r: Result<(), rerun::RecordingStreamError>) {
        if let Err(e) = r {
            self.error.get_or_insert(e.to_string());
        }
    }

    fn iteration(&mut self, it: &mountfrf::analysis::rig::calibrate::IterationRecord) {
        if let Some(rec) = self.rec.filter(|_| self.error.is_none()) {
            let r = mountfrf::sinks::rig_recording::record_iteration(rec, self.record, &self.starts, it);
            self.keep(r);
        }
    }

    fn warn(&self) {
        if let Some(e) = &self.error {
            eprintln!("warning: the recording stopped taking the iterations: {e}");
        }
    }
}

/// `--free` (each path once), `--huber-db`, `--max-iterations` and `--out-model`, checked.
fn checked_flags(args: &CalibrateArgs, loaded: &super::compare::Loaded) -> Result<Vec<FreeParameter>, Failure> {
    let mut free: Vec<FreeParameter> = Vec::new();
    for spec in &args.free {
        let f = loaded.fields.free(spec).map_err(|e| bad_input(anyhow::anyhow!(e)))?;
        if free.iter().any(|g| g.path == f.path) {
            return Err(bad_input(anyhow::anyhow!("--free {spec}: {} is free twice", f.path)));
        }
        free.push(f);
    }
    if !(args.huber_db > 0.0) || args.max_iterations == 0 {
        return Err(bad_input(anyhow::anyhow!("--huber-db must be positive and --max-iterations at least 1")));
    }
    if let Some(out) = &args.out_model {
        let mut inputs = output_paths::model_inputs(&args.rig.model);
        inputs.push((args.rig.measured.clone(), "the record of --measured".into()));
        output_paths::check_output("--out-model", out, &inputs)?;
    }
    Ok(free)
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

/// `--out-model`: the model file with the fitted values, a comment line saying so on top.
fn write_model(
    args: &CalibrateArgs,
    loaded: &super::compare::Loaded,
    free: &[FreeParameter],
    result: &mountfrf::analysis::rig::calibrate::CalibrationResult,
) -> Result<(), Failure> {
    let values: Vec<f64> = result.parameters.iter().map(|p| p.value).collect();
    let fields = &loaded.fields;
    if let Some(out) = &args.out_model {
        let text = fields.with_values(free, &values).map_err(|e| anyhow::anyhow!(e))?;
        let header = format!(
            "# Calibrated by `mountfrf calibrate` on {} ({} iterations, residual {:.4} dB RMS): {}\n",
            loaded.record.path,
            result.iterations,
            result.residual_rms_db,
            result.parameters.iter().map(|p| format!("{} = {:.6}", p.path, p.value)).collect::<Vec<_>>().join(", ")
        );
        mountfrf::sinks::files::atomic::write_atomic(out, header + &text)
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", out.display()))?;
        outln!("  wrote {}", out.display());
    }
    Ok(())
}
