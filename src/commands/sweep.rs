//! `mountfrf sweep`: one nonlinear frequency response, on the terminal and as JSON.

use super::{bad_input, incomplete, Failure};
use super::{build_mount, load_table, MountArg};
use clap::ValueEnum;
use mountfrf::analysis::report::{analyse, CaseReport, Forcing};
use mountfrf::analysis::AnalysisError;
use mountfrf::model::system::{quarter_vehicle, Bodies, ForceOn, System, SystemKind};
use mountfrf::solve::continuation::ContinuationSettings;
use std::path::PathBuf;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SystemArg {
    A,
    B,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ForceOnArg {
    Engine,
    Chassis,
}

/// The model and forcing flags `sweep` and `study` share.
#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("level").required(true).args(["x_max", "force"])))]
pub struct SystemFlags {
    /// Quarter-vehicle model of Fig. 1: a (engine on a rigid base) or b (engine-mount-chassis).
    #[arg(long, value_enum)]
    pub system: SystemArg,
    #[arg(long, value_enum, default_value = "inertia-track")]
    pub mount: MountArg,
    /// Polynomial order of k_u(X) (the free decoupler fits all its parameters with this order).
    #[arg(long, default_value_t = 3)]
    pub order: usize,
    /// Where the force F cos wt acts (system A: always the engine).
    #[arg(long, value_enum, default_value = "engine")]
    pub force_on: ForceOnArg,
    /// Target largest mount amplitude on the connected branch, mm p-p (the force is solved for).
    #[arg(long)]
    pub x_max: Option<f64>,
    /// Force amplitude, N (0-p).
    #[arg(long)]
    pub force: Option<f64>,
    /// Start of the sweep, Hz (a start above --to sweeps downward).
    #[arg(long, default_value_t = 0.5)]
    pub from: f64,
    /// End of the sweep, Hz.
    #[arg(long, default_value_t = 50.0)]
    pub to: f64,
    /// A mount table of your own (TOML, as written by `mountfrf estimate`).
    #[arg(long)]
    pub table: Option<PathBuf>,
}

#[derive(clap::Args)]
pub struct SweepArgs {
    #[command(flatten)]
    pub flags: SystemFlags,
    /// Write the full result as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
}

pub fn run(sweep_args: &SweepArgs) -> Result<u8, Failure> {
    let args = &sweep_args.flags;
    let kind = args.mount.into();
    let (table, name) = load_table(kind, args.table.as_deref())?;
    let mount = build_mount(&table, args.order, &name)?;
    let (system_kind, force_on) = placement(args)?;
    check_band(args)?;
    let forcing = forcing(args)?;
    let system = quarter_vehicle(system_kind, &mount, &Bodies::default(), force_on);
    check_target(&system, args)?;
    let settings = ContinuationSettings { freq_from_hz: args.from, freq_to_hz: args.to, ..Default::default() };
    let inputs = serde_json::json!({
        "system": format!("{:?}", args.system).to_lowercase(),
        "mount": kind.label(),
        "order": args.order,
        "force_on": force_on.label(),
        "x_max_pp_mm": args.x_max,
        "force_n": args.force,
        "from_hz": args.from,
        "to_hz": args.to,
        "table": name,
    });
    let started = std::time::Instant::now();
    let case = analyse(&system, forcing, &settings, None, inputs).map_err(|e| match e {
        AnalysisError::Unreachable { .. } => incomplete(e),
        AnalysisError::Unverified { .. } => Failure { code: 5, error: e.into() },
        AnalysisError::Invalid(_) => bad_input(e),
        e => e.into(),
    })?;
    let r = &case.report;
    print_summary(r, started.elapsed());
    print_maxima(r);
    print_branches(r);
    if let Some(path) = &sweep_args.json {
        let text = serde_json::to_string_pretty(&r)?;
        std::fs::write(path, text).map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
        outln!("  wrote {}", path.display());
    }
    if !r.stop.is_completed() {
        // Say how far a sweep over this band can go.
        let row = mountfrf::analysis::largest_converging_force(&system, args.order, &settings, r.force_n);
        outln!(
            "  the largest force whose sweep completes the band is {:.3} N (X_max = {:.4} mm p-p){}",
            row.largest_force_n,
            row.x_max_pp_mm,
            if args.x_max.is_some() { "" } else { "; or ask for a target with --x-max" }
        );
    }
    let checked = r.agreement.as_ref().is_some_and(|a| a.within_tolerance);
    Ok(match (r.stop.is_completed(), checked) {
        (false, _) => 3,
        (true, false) => {
            eprintln!("the result failed its check against the level set (see above)");
            5
        }
        (true, true) => 0,
    })
}

/// The system and where the force acts; system A has no chassis to push on.
pub fn placement(args: &SystemFlags) -> Result<(SystemKind, ForceOn), Failure> {
    let system_kind = match args.system {
        SystemArg::A => SystemKind::A,
        SystemArg::B => SystemKind::B,
    };
    let force_on = match args.force_on {
        ForceOnArg::Engine => ForceOn::Engine,
        ForceOnArg::Chassis => ForceOn::Chassis,
    };
    if matches!(system_kind, SystemKind::A) && matches!(force_on, ForceOn::Chassis) {
        return Err(bad_input(anyhow::anyhow!("--force-on chassis: system A has no chassis; use --system b")));
    }
    Ok((system_kind, force_on))
}

pub fn check_band(args: &SystemFlags) -> Result<(), Failure> {
    for (flag, v) in [("--from", args.from), ("--to", args.to)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(bad_input(anyhow::anyhow!("{flag} {v}: frequencies must be positive, in Hz")));
        }
    }
    if args.from == args.to {
        return Err(bad_input(anyhow::anyhow!("--from and --to are both {} Hz: give a band", args.from)));
    }
    Ok(())
}

pub fn forcing(args: &SystemFlags) -> Result<Forcing, Failure> {
    Ok(match (args.x_max, args.force) {
        (Some(x), None) if x.is_finite() && x > 0.0 => Forcing::XMaxPpMm(x),
        (None, Some(f)) if f.is_finite() && f > 0.0 => Forcing::ForceN(f),
        (Some(x), None) => return Err(bad_input(anyhow::anyhow!("--x-max {x}: give a positive amplitude in mm p-p"))),
        (None, Some(f)) => return Err(bad_input(anyhow::anyhow!("--force {f}: give a positive force in N (0-p)"))),
        _ => unreachable!("clap enforces exactly one of --x-max and --force"),
    })
}

/// A target where the fit is non-physical is the input's fault, as in a scenario; one that no
/// force reaches for other reasons is found out only by solving (exit code 3).
pub fn check_target(system: &System, args: &SystemFlags) -> Result<(), Failure> {
    let Some(x) = args.x_max else { return Ok(()) };
    if let Some((name, _)) = system.violated_constraint(x * 1e-3) {
        let limit = system.amplitude_limit(x * 1e-3).map_or(0.0, |l| l.0 * 1e3);
        return Err(bad_input(anyhow::anyhow!(
            "--x-max {x}: X_max = {x} mm p-p lies where {name} <= 0 (the order-{} fit is positive only below {limit:.3} mm p-p): lower the target or change --order",
            args.order
        )));
    }
    Ok(())
}

/// The force, X_max and how the sweep went.
fn print_summary(r: &CaseReport, elapsed: std::time::Duration) {
    outln!("{}", r.system);
    outln!("  F = {:.4} N (0-p)   X_max = {:.4} mm p-p at {:.3} Hz", r.force_n, r.x_max_pp_mm, r.x_max_freq_hz);
    outln!(
        "  sweep: {} points, {} rejected steps, {} ({} sweeps, {:.1} ms)",
        r.stats.points,
        r.stats.rejected_steps,
        r.stop_description,
        r.sweeps_run,
        elapsed.as_secs_f64() * 1e3
    );
}

/// Local maxima of the mount amplitude and of every response, then the turning points.
fn print_maxima(r: &CaseReport) {
    outln!("  local maxima of X (mount amplitude):");
    for m in &r.maxima {
        outln!(
            "    {:8.3} Hz  {:8.4} mm p-p  mode {}",
            m.freq_hz,
            m.x_pp_mm,
            m.mode.map_or("-".into(), |m| m.to_string())
        );
    }
    outln!("  local maxima of each response:");
    for p in &r.response_maxima {
        outln!(
            "    {:>3} {:8.3} Hz  {:9.4} mm p-p  (X = {:.4} mm)  mode {}",
            p.response,
            p.freq_hz,
            p.x_pp_mm,
            p.mount_x_pp_mm,
            p.mode.map_or("-".into(), |m| m.to_string())
        );
    }
    for t in &r.turning_points {
        outln!("  turning point at {:.4} Hz, X = {:.4} mm p-p", t.freq_hz, t.x_pp_mm);
    }
}

/// Isolated branches from the level set, and how closely both methods agree.
fn print_branches(r: &CaseReport) {
    for b in r.branches.iter().filter(|b| !b.connected) {
        outln!(
            "  isolated branch ({:?}, {} points): max X = {:.4} mm p-p at {:.3} Hz{}{}{}",
            b.kind,
            b.points.len(),
            b.max_x_pp_mm,
            b.max_freq_hz,
            if b.exceeds_x_max { " — exceeds X_max: a steady state the sweep misses" } else { "" },
            if b.beyond_data_range { " (beyond the data's amplitudes)" } else { "" },
            if b.reaches_amplitude_limit { " (runs into the non-physical amplitude limit)" } else { "" },
        );
        outln!(
            "    points by {}{}",
            b.method.replace('_', " "),
            b.trace.as_ref().map(|t| format!("; continuation from it: {t}")).unwrap_or_default()
        );
    }
    for n in &r.isolated_notes {
        outln!("  note: {n}");
    }
    if !r.x_max_refined {
        outln!("  note: X_max could not be placed exactly; the largest computed point stands in (refined: false)");
    }
    match &r.agreement {
        Some(a) => outln!(
            "  continuation vs level set: |G - F|/F <= {:.1e}, |dX|/X <= {:.1e} over {} vertices, X_max differs by {:.1e}{}",
            a.max_level_residual,
            a.max_relative_x_difference,
            a.vertices_compared,
            a.x_max_relative_difference,
            if a.within_tolerance { String::new() } else { format!(" — OUTSIDE the tolerance {:.0e}", a.tolerance) }
        ),
        None => outln!("  continuation vs level set: the level set has no branch from the band's start to compare"),
    }
}
