//! `sweep`'s results on the terminal: the summary, the maxima, branches, jumps, the
//! uncertainty and, for a model file, the forces at `X_max` and the decoupling table.

use mountfrf::analysis::report::CaseReport;

/// A `--system` case on the terminal: the summary, the results and the notes as warnings.
pub fn print_case(r: &CaseReport, elapsed: std::time::Duration) {
    print_summary(r, elapsed);
    print_results(r);
    for note in &r.notes {
        eprintln!("warning: {note}");
    }
}

/// The grid's summary on the terminal and its notes as warnings (`--step-hz`).
pub fn print_stepped_grid(r: &CaseReport) {
    let Some(g) = &r.stepped_grid else { return };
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
}

/// A model file's case on the terminal: the summary, the forces at `X_max`, the decoupling
/// table, the maxima, branches, jumps, the uncertainty and the notes.
pub fn print_model_case(r: &CaseReport, elapsed: std::time::Duration, target: &str) {
    print_summary(r, elapsed);
    outln!(
        "  force scale {:.6} on the file's forces; X is mount `{target}`; every mount near X_max: {}",
        r.force_scale.unwrap_or(f64::NAN),
        mounts_at_x_max(r)
    );
    outln!("  force each mount passes near X_max (N 0-p): {}", at_x_max(r, "transmitted_force_n", "N"));
    print_decoupling(r);
    print_results(r);
    for note in &r.notes {
        outln!("  note: {note}");
    }
}

/// The maxima (of X, of each response and of a chosen quantity), the branches, the jumps and
/// the uncertainty of a case.
fn print_results(r: &CaseReport) {
    print_maxima(r);
    super::response_flags::print_quantity_maxima(r);
    print_branches(r);
    print_jumps(r);
    print_uncertainty(r);
}

/// The undamped modes and their kinetic-energy distribution (the decoupling table).
fn print_decoupling(r: &CaseReport) {
    let Some(at) = &r.modes_at else { return };
    outln!("  undamped modes ({at}); kinetic energy % per coordinate:");
    for (k, m) in r.modes.iter().enumerate() {
        let big: Vec<String> = m
            .energy
            .iter()
            .filter(|(_, e)| e.as_f64().is_some_and(|e| e.abs() >= 0.05))
            .map(|(c, e)| format!("{c} {:.1}", e.as_f64().unwrap_or(f64::NAN) * 100.0))
            .collect();
        outln!("    {:2}: {:8.3} Hz  {}", k + 1, m.freq_hz, big.join(", "));
    }
}

/// Every mount's X (mm p-p) at the connected branch's point nearest `X_max`.
fn mounts_at_x_max(r: &CaseReport) -> String {
    at_x_max(r, "mounts_pp_mm", "mm")
}

/// The entries of a point's map `key` at the connected branch's point nearest `X_max`.
fn at_x_max(r: &CaseReport, key: &str, unit: &str) -> String {
    let Some(branch) = r.branches.first() else { return "-".into() };
    let nearest = branch.points.iter().min_by(|a, b| {
        let d = |p: &serde_json::Map<String, serde_json::Value>| {
            (p["freq_hz"].as_f64().unwrap_or(f64::NAN) - r.x_max_freq_hz).abs()
        };
        d(a).total_cmp(&d(b))
    });
    match nearest.and_then(|p| p.get(key)).and_then(|m| m.as_object()) {
        Some(m) => m
            .iter()
            .map(|(k, v)| format!("{k} {:.4} {unit}", v.as_f64().unwrap_or(f64::NAN)))
            .collect::<Vec<_>>()
            .join(", "),
        None => "-".into(),
    }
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
    // What the mode numbers below count: every mode of the system, excited or not (two
    // identical mounts in parallel bring a mode no force on the body excites).
    let modes: Vec<String> =
        r.linear_modes_hz.iter().enumerate().map(|(k, f)| format!("{}: {f:.3} Hz", k + 1)).collect();
    outln!("  modes of the system frozen at the data's smallest amplitude: {}", modes.join(", "));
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
            "    {:>3} {:8.3} Hz  {:9.4} {} p-p  (X = {:.4} mm)  mode {}",
            p.response,
            p.freq_hz,
            p.x_pp_mm,
            if mountfrf::model::space::is_rotation(&p.response) { "mrad" } else { "mm" },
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
    let frozen = r.agreement.as_ref().and_then(|a| a.frozen_mounts.as_ref());
    if let Some(f) = frozen {
        outln!(
            "  every mount frozen at its X_i reproduces every X_i: largest relative mismatch {:.1e} (mount `{}` at {:.3} Hz) over {} points",
            f.max_relative_mismatch, f.worst_mount, f.worst_freq_hz, f.points_compared
        );
    }
    let outside = |a: &mountfrf::analysis::Agreement| {
        if a.within_tolerance {
            String::new()
        } else {
            format!(" — OUTSIDE the tolerance {:.0e}", a.tolerance)
        }
    };
    match r.agreement.as_ref().filter(|a| a.vertices_compared > 0 || frozen.is_none()) {
        Some(a) => outln!(
            "  continuation vs level set: |G - F|/F <= {:.1e}, |dX|/X <= {:.1e} over {} vertices, X_max differs by {:.1e}{}",
            a.max_level_residual,
            a.max_relative_x_difference,
            a.vertices_compared,
            a.x_max_relative_difference,
            outside(a)
        ),
        None if frozen.is_none() => {
            outln!("  continuation vs level set: the level set has no branch from the band's start to compare")
        }
        None => {
            if let Some(a) = &r.agreement {
                outln!("  frozen-mount check{}", if a.within_tolerance { ": within the tolerance" } else { " — OUTSIDE the tolerance" });
            }
        }
    }
}

/// Where the slow-flow stability changes away from a fold, and the stepped-sine jumps.
fn print_jumps(r: &CaseReport) {
    let unstable =
        r.branches.first().map_or(0, |b| b.points.iter().filter(|p| p.get("stable") == Some(&false.into())).count());
    if r.interrupted && r.branches.first().is_some_and(|b| b.points.iter().all(|p| !p.contains_key("stable"))) {
        return; // interrupted before the stability and stepped-sine phases (the notes say so)
    }
    outln!("  stability: {unstable} of {} points of the connected branch unstable", r.stats.points);
    if r.fast_growing_points > 0 || r.fast_growing_points_basis != mountfrf::analysis::report::FAST_COUNTED_EVERYWHERE {
        outln!(
            "    ({} points have a growing pair with |Im| >= w/2, outside the slow-flow criterion: not counted; counted at {})",
            r.fast_growing_points,
            r.fast_growing_points_basis
        );
    }
    // A growing oscillating pair (Hopf-like) is told once, by the stepped-sine note on the
    // modulated stretch; a real eigenvalue away from a fold here.
    for c in r.stability_changes.iter().filter(|c| c.kind == mountfrf::solve::stability::ChangeKind::RealNotAtFold) {
        outln!(
            "  stability changes away from a fold (a real eigenvalue crosses zero, a branch point) near {:.3} Hz, X = {:.4} mm p-p",
            c.freq_hz,
            c.x_pp_mm
        );
    }
    if r.jumps.is_empty() && r.stepped_notes.is_empty() {
        outln!("  stepped sine: no jumps (up and down sweeps record the same response)");
    }
    for j in &r.jumps {
        outln!(
            "  stepped sine {:>4}: jump at {:.4} Hz from {:.4} to {:.4} mm p-p",
            format!("{:?}", j.sweep).to_lowercase(),
            j.freq_hz,
            j.from_x_pp_mm,
            j.to_x_pp_mm
        );
    }
    for n in &r.stepped_notes {
        outln!("  stepped sine: {n}");
    }
}

/// The bootstrap's peaks and what was left out.
fn print_uncertainty(r: &CaseReport) {
    let Some(u) = &r.uncertainty else { return };
    outln!(
        "  uncertainty ({} samples, seed {}): {} complete, {} non-physical refits, {} sweeps that did not complete",
        u.samples,
        u.seed,
        u.completed,
        u.non_physical,
        u.failed
    );
    for p in &u.peaks {
        outln!(
            "    mode {}: {:.3} [{:.3} .. {:.3}] Hz, X = {:.4} [{:.4} .. {:.4}] mm p-p  (median [5 % .. 95 %], {} samples)",
            p.mode, p.freq_hz.p50, p.freq_hz.p05, p.freq_hz.p95, p.x_pp_mm.p50, p.x_pp_mm.p05, p.x_pp_mm.p95, p.samples
        );
    }
    for n in &u.notes {
        outln!("    note: {n}");
    }
}
