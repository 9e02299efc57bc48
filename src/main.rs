//! The `mountfrf` binary: parses arguments, turns them into the library's objects, prints and
//! writes what they return. Exit codes: 0 done, 1 failed (also when stdout fails), 2 bad input,
//! 3 finished with incomplete results (`sweep`: the sweep stopped early, or no force reaches the
//! `--x-max` target), 4 the viewer went away (`run`, `paper`), 5 a result failed its check
//! against the level set (`run`, `paper`, `sweep`: continuation and level set disagree beyond the
//! tolerance), 130 interrupted. A reader that
//! closes stdout early (`| head`) is not a failure: the run ends quietly with its usual code.

mod commands;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// glibc's heap tuned for this program's pattern of use, in two ways.
///
/// Freed memory is kept for reuse. glibc returns freed memory at the top of a heap to the system
/// once more than a few hundred kB are free there (and serves blocks from 128 kB up by `mmap`),
/// so a loop that allocates and frees the same matrices (a chain's stability pencils, 128 kB to
/// 300 kB each) takes fresh pages, each faulted in and zeroed, at every pass: 7 % of a chain of
/// 32 masses' time went to page faults. Blocks up to 32 MB now come from the heap, and the heap
/// is trimmed only past 256 MB free; the peak in use does not change.
///
/// A heap grows by 4 MB of address space at a time (pages still faulted in only when first
/// written). A worker thread's heap otherwise grows by the block asked for, one `mprotect` each
/// (219 of them in one system-B sweep, 18 with the pad), each taking the address space's lock
/// for writing, which stalls the other core's page faults meanwhile.
fn tune_allocator() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallopt only sets three of the allocator's tunables, before any thread starts.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
            libc::mallopt(libc::M_TRIM_THRESHOLD, 256 << 20);
            libc::mallopt(libc::M_TOP_PAD, 4 << 20);
        }
    }
}

#[derive(Parser)]
#[command(
    name = "mountfrf",
    version,
    about = "Nonlinear frequency responses of quarter-vehicle models with amplitude-sensitive hydraulic engine mounts (Lee & Singh): one-term HBM, arc-length continuation, level-set check"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the polynomial fits of the mount parameters (Tables 2 and 4) beside the paper's.
    Fit(commands::fit::FitArgs),
    /// One nonlinear frequency sweep: force for a target X_max (or a given force), maxima,
    /// turning points, isolated branches, method agreement.
    Sweep(commands::sweep::SweepArgs),
    /// Estimate the quasi-linear mount parameters from measured spectra K(w, X) (CSV) and write
    /// a parameter table any scenario or `sweep --table` can use.
    Estimate(commands::estimate::EstimateArgs),
    /// Compute scenario files (TOML) into a Rerun recording and report figures.
    Run(commands::run::RunArgs),
    /// The whole paper: every figure and table, saved as one recording (out/paper.rrd) and as
    /// SVG, PNG, CSV, JSON and markdown in out/.
    Paper(commands::run::PaperArgs),
    /// A design study: one model varied over named fields (a grid for several), every case solved
    /// like `sweep` (force, X_max, maxima with modes, turning points, agreement with the level set).
    Study(commands::study::StudyArgs),
    /// A model file's stepped-sine response against a rig's record (CSV), in dB, with both
    /// sets of jumps.
    Compare(commands::compare::CompareArgs),
    /// Fit named fields of a model file to a rig's record: least squares on the log amplitudes
    /// of the stepped prediction, 95 % intervals, the fitted model file.
    Calibrate(commands::calibrate::CalibrateArgs),
    /// Measure the speed figures: one system-B sweep, its level set, the whole paper; peak memory.
    Bench(commands::bench::BenchArgs),
}

fn main() -> ExitCode {
    tune_allocator();
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Fit(args) => commands::fit::run(args),
        Command::Sweep(args) => commands::sweep::run(args),
        Command::Estimate(args) => commands::estimate::run(args),
        Command::Run(args) => commands::run::run(args),
        Command::Paper(args) => commands::run::paper(args),
        Command::Study(args) => commands::study::run(args),
        Command::Compare(args) => commands::compare::run(args),
        Command::Calibrate(args) => commands::calibrate::run(args),
        Command::Bench(args) => commands::bench::run(args),
    };
    if let Some(e) = commands::stdout_error() {
        // The results did not all reach stdout: a failure whatever the command concluded.
        eprintln!("error: cannot write the results to stdout: {e}");
        if let Err(f) = &result {
            eprintln!("error: {:#}", f.error);
        }
        return ExitCode::from(1);
    }
    match result {
        Ok(code) => ExitCode::from(code),
        Err(f) => {
            eprintln!("error: {:#}", f.error);
            ExitCode::from(f.code)
        }
    }
}
