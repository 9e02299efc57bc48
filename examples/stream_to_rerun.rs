//! The sweep of `sweep_system_b` (system B, inertia-track mount of order 3, force on the engine,
//! `X_max = 1.5 mm p-p`) streamed to Rerun while it is computed, set up as Rerun's own examples
//! are: `Args` flattens `rerun::clap::RerunArgs`, so `--spawn`, `--connect [URL]` and
//! `--save FILE.rrd` choose where the data goes. With none of them it saves
//! `mountfrf_sweep.rrd` in the current directory (RerunArgs alone would spawn a viewer).
//!
//! An [`Observer`] logs every accepted continuation step's mount amplitude as it is accepted, on
//! the `frequency_hz` timeline (1 s stands for 1 Hz): one point series per sweep of the inverse
//! problem, so the secant iteration on the force can be watched converging. The finished
//! responses of the last sweep are then written in bulk with `send_columns`, split at the
//! turning points into pieces that run one way in frequency.
//!
//! Run it with `cargo run --release --example stream_to_rerun [-- --spawn]`, and open the file
//! with `rerun mountfrf_sweep.rrd`.

use clap::Parser;
use mountfrf::analysis::force_for_x_max_observed;
use mountfrf::figure::monotone_pieces;
use mountfrf::model::reference::system_b;
use mountfrf::model::system::ForceOn;
use mountfrf::solve::continuation::{ContinuationSettings, Observer, StepRecord};
use mountfrf::solve::hbm::HbmProblem;
use rerun::{RecordingStream, RecordingStreamError, TimeColumn};
use std::ffi::OsString;

/// The app's timeline: frequency as a duration, 1 s for 1 Hz.
const FREQUENCY_TIMELINE: &str = "frequency_hz";
const DEFAULT_RRD: &str = "mountfrf_sweep.rrd";

/// System B swept to a target X_max, streamed to Rerun.
#[derive(Debug, clap::Parser)]
#[command(after_help = "Without --spawn, --connect, --stdout or --save it saves mountfrf_sweep.rrd here.")]
struct Args {
    #[command(flatten)]
    rerun: rerun::clap::RerunArgs,

    /// Target largest mount amplitude on the connected branch, mm p-p (the force is solved for).
    #[arg(long, default_value_t = 1.5)]
    x_max: f64,
}

fn main() -> anyhow::Result<()> {
    let (argv, default_save) = save_unless_told(std::env::args_os().collect());
    let args = Args::parse_from(argv);
    let (rec, _serve_guard) = args.rerun.init("mountfrf_sweep")?;
    run(&rec, &args)?;
    rec.flush_blocking()?;
    if let Some(path) = default_save {
        println!("saved {} (open it with `rerun {}`)", path.to_string_lossy(), path.to_string_lossy());
    }
    Ok(())
}

/// Appends `--save mountfrf_sweep.rrd` when no Rerun output flag is given, so that a run
/// without arguments (as in CI) writes a file instead of spawning a viewer.
fn save_unless_told(mut argv: Vec<OsString>) -> (Vec<OsString>, Option<OsString>) {
    const OUTPUT_FLAGS: [&str; 6] = ["--spawn", "--save", "--connect", "--stdout", "-o", "--serve"];
    let told = argv.iter().skip(1).any(|a| {
        let a = a.to_string_lossy();
        OUTPUT_FLAGS.iter().any(|flag| a == *flag || a.starts_with(&format!("{flag}=")))
    });
    if told {
        return (argv, None);
    }
    argv.extend([OsString::from("--save"), OsString::from(DEFAULT_RRD)]);
    (argv, Some(OsString::from(DEFAULT_RRD)))
}

/// Logs each accepted step's mount amplitude as it comes; a step index that starts again marks
/// the next sweep of the inverse problem, which gets its own series.
struct LiveSteps<'a> {
    rec: &'a RecordingStream,
    sweep: usize,
    last_step: usize,
    /// The first logging error, reported after the sweep (an observer cannot return one).
    error: Option<RecordingStreamError>,
}

impl LiveSteps<'_> {
    fn log_step(&mut self, step: &StepRecord) -> Result<(), RecordingStreamError> {
        if step.step_index <= self.last_step {
            self.sweep += 1;
        }
        self.last_step = step.step_index;
        let entity = format!("inverse_problem/sweep_{}", self.sweep);
        if step.step_index == 1 {
            let style =
                rerun::SeriesPoints::new().with_names([format!("X, sweep {}", self.sweep)]).with_marker_sizes([2.0]);
            self.rec.log_static(entity.as_str(), &style)?;
        }
        self.rec.set_duration_secs(FREQUENCY_TIMELINE, step.freq_hz);
        self.rec.log(entity, &rerun::Scalars::single(step.x_pp_mm))
    }
}

impl Observer for LiveSteps<'_> {
    fn on_step(&mut self, step: &StepRecord) {
        if !step.accepted {
            return;
        }
        if let Err(e) = self.log_step(step) {
            self.error.get_or_insert(e);
        }
    }
}

fn run(rec: &RecordingStream, args: &Args) -> anyhow::Result<()> {
    let system = system_b(3, ForceOn::Engine);
    let settings = ContinuationSettings::default();
    rec.log_static(
        "about",
        &rerun::TextDocument::from_markdown(format!(
            "# {}\n\nMount amplitude X (mm p-p) and responses (mm p-p) against frequency: select the \
             `frequency_hz` timeline, where 1 s stands for 1 Hz. `inverse_problem/` holds one sweep per \
             step of the search for the force giving X_max = {} mm p-p; `response/` the last sweep.",
            system.name, args.x_max
        )),
    )?;

    let mut live = LiveSteps { rec, sweep: 0, last_step: usize::MAX, error: None };
    let solved = force_for_x_max_observed(&system, args.x_max * 1e-3, &settings, &mut live)?;
    if let Some(e) = live.error {
        return Err(e.into());
    }
    let sweep = &solved.sweep;
    println!("{}", system.name);
    println!(
        "F = {:.4} N (0-p) gives X_max = {:.4} mm p-p at {:.3} Hz; {} sweeps streamed live, the last with {} points",
        solved.force,
        solved.x_max_pp_m * 1e3,
        solved.x_max_freq_hz,
        live.sweep,
        sweep.stats.points
    );

    // The finished branch, one response at a time, in pieces that run one way in frequency.
    let problem = HbmProblem::new(&system, solved.force);
    for response in &system.responses {
        let curve: Vec<[f64; 2]> =
            sweep.points.iter().map(|p| [p.freq_hz(), problem.amplitude_pp(&p.xi, &response.selector) * 1e3]).collect();
        let pieces = monotone_pieces(&curve);
        for (i, piece) in pieces.iter().enumerate() {
            let entity = format!("response/{}/piece_{i}", response.name);
            rec.log_static(entity.as_str(), &rerun::SeriesLines::new().with_names([response.label.clone()]))?;
            let times = [TimeColumn::new_duration_secs(FREQUENCY_TIMELINE, piece.iter().map(|p| p[0]))];
            let values = rerun::Scalars::new(piece.iter().map(|p| p[1])).columns_of_unit_batches()?;
            rec.send_columns(entity, times, values)?;
        }
        println!("  {:>3}: {} points in {} pieces", response.name, curve.len(), pieces.len());
    }
    Ok(())
}
