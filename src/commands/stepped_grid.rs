//! `sweep --step-hz DF [--stepped-csv F]` (with `--system` or `--model`): the stepped-sine
//! curves on the rig's grid (`analysis::rig::grid`), on the terminal, in the JSON
//! (`stepped_grid`) and as a rig record (`sinks::files::stepped_csv`).

use super::{bad_input, incomplete, output_paths, Failure};
use mountfrf::analysis::report::CaseReport;
use mountfrf::analysis::rig::grid::{grid_frequencies, stepped_on_grid};
use mountfrf::model::system::System;
use std::path::{Path, PathBuf};

fn band((from, to): (f64, f64)) -> (f64, f64) {
    (from.min(to), from.max(to))
}

/// Before the sweep: the step makes a grid on the band, and the CSV is no input and writable.
pub fn check(
    step_hz: Option<f64>,
    csv: Option<&Path>,
    from_to: (f64, f64),
    inputs: &[(PathBuf, String)],
) -> Result<(), Failure> {
    let Some(df) = step_hz else { return Ok(()) };
    let (lo, hi) = band(from_to);
    let steps = grid_frequencies(lo, hi, df).map_err(|e| bad_input(anyhow::anyhow!("--step-hz {e}")))?;
    if steps.len() < 2 {
        return Err(bad_input(anyhow::anyhow!(
            "--step-hz {df}: wider than the band {lo} .. {hi} Hz (fewer than two steps): give a finer step"
        )));
    }
    if let Some(csv) = csv {
        output_paths::check_output("--stepped-csv", csv, inputs)?;
    }
    Ok(())
}

/// After the sweep: the curves on the grid at the case's force, into `report.stepped_grid`.
pub fn compute(
    step_hz: Option<f64>,
    system: &System,
    report: &mut CaseReport,
    from_to: (f64, f64),
) -> Result<(), Failure> {
    let Some(df) = step_hz else { return Ok(()) };
    let grid = stepped_on_grid(system, report.force_n, band(from_to), df)
        .map_err(|e| incomplete(anyhow::anyhow!("--step-hz {df}: {e}")))?;
    report.stepped_grid = Some(grid);
    Ok(())
}

/// The grid's summary on the terminal, its notes as warnings, and `--stepped-csv`.
pub fn finish(r: &CaseReport, csv: Option<&Path>) -> Result<(), Failure> {
    let Some(g) = &r.stepped_grid else { return Ok(()) };
    let solved = 2 * g.steps_per_sweep - g.unsolved_steps;
    outln!(
        "  stepped sine on the grid: {} steps of {} Hz each way over {} .. {} Hz, {solved} solved at their frequency ({:.0} steps/s)",
        g.steps_per_sweep,
        g.step_hz,
        g.from_hz,
        g.to_hz,
        solved as f64 / g.seconds.max(1e-9)
    );
    for j in &g.jumps {
        outln!("    {:>4}: jump {}", j.sweep.label(), j.describe());
    }
    for n in &g.notes {
        eprintln!("warning: --step-hz: {n}");
    }
    if let Some(path) = csv {
        let what = format!("{}; inputs {}", r.system, r.inputs);
        let text = mountfrf::sinks::files::stepped_csv::stepped_csv(g, &what);
        mountfrf::sinks::files::atomic::write_atomic(path, text)
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
        outln!("  wrote {}", path.display());
    }
    Ok(())
}
