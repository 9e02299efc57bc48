//! A transverse four-cylinder powertrain in six degrees of freedom
//! (`data/models/powertrain_3d.toml`): an engine-side hydraulic mount (the inertia-track table
//! along its vertical axis `engine.w`), a rubber transmission mount and a torque rod, driven by
//! the second-order firing torque about the crankshaft and an off-centre vertical force.
//!
//! It prints the decoupling table (undamped modes, kinetic energy % per coordinate), solves the
//! force for `X_max = 1 mm p-p` on the hydraulic axis, prints the maxima, each axis's transmitted
//! force at `X_max`, the jumps of a stepped sine and the second solver's agreement; then writes
//! `powertrain_3d/` (the decoupling table as SVG, PNG and CSV, and the scenario
//! `data/models/scenarios/powertrain_3d.toml`'s figure files) and `powertrain_3d.rrd` (the 3-D view
//! with the operating deflection shape on the frequency timeline) in the current directory.
//!
//! Run it with `cargo run --release --example powertrain_3d` (from any directory).

use anyhow::Context;
use mountfrf::analysis::decoupling::decoupling_table;
use mountfrf::analysis::report::{analyse, Forcing};
use mountfrf::app::model_file::load_model;
use mountfrf::app::scenario::Scenario;
use mountfrf::app::{compute_figure, Workspace};
use mountfrf::figure::space::SpaceFigure;
use mountfrf::figure::NoRunObserver;
use mountfrf::solve::continuation::ContinuationSettings;
use std::path::Path;

fn main() -> anyhow::Result<()> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let model = load_model(&root.join("data/models/powertrain_3d.toml"), Some("engine.w"))?;
    let system = &model.system;
    println!("{}", system.name);
    let table = decoupling_table(system).context("the mass matrix is positive definite")?;
    println!("decoupling table ({}):", table.modes_at);
    println!("  mode      Hz  {}", table.coordinates.join("  "));
    for (k, (m, row)) in table.modes.iter().zip(&table.energy).enumerate() {
        let cells: Vec<String> =
            row.iter().map(|e| format!("{:>12.1}", if (100.0 * e).abs() < 0.05 { 0.0 } else { 100.0 * e })).collect();
        println!("  {:>4} {:>7.3} {}", k + 1, m.freq_hz, cells.join(""));
    }

    let settings = ContinuationSettings::default();
    let case = analyse(system, Forcing::XMaxPpMm(1.0), &settings, None, serde_json::Value::Null)?;
    let r = &case.report;
    println!(
        "X_max = 1 mm p-p on engine.w: force scale {:.4} on the file's forces (F = {:.3} N on the first force), at {:.3} Hz",
        r.force_n / model.first_force_n,
        r.force_n,
        r.x_max_freq_hz
    );
    for m in &r.maxima {
        let mode = m.mode.map_or("-".to_string(), |k| k.to_string());
        println!("  maximum of X engine.w at {:.3} Hz: {:.4} mm p-p (mode {mode})", m.freq_hz, m.x_pp_mm);
    }
    let at_peak = r.branches[0]
        .points
        .iter()
        .min_by(|a, b| {
            let d = |p: &serde_json::Map<String, serde_json::Value>| {
                (p["freq_hz"].as_f64().unwrap_or(0.0) - r.x_max_freq_hz).abs()
            };
            d(a).total_cmp(&d(b))
        })
        .context("the branch has points")?;
    for (axis, f) in at_peak["transmitted_force_n"].as_object().context("transmitted forces")? {
        println!("  {axis:>15}: {:8.2} N (0-p) transmitted near X_max", f.as_f64().unwrap_or(f64::NAN));
    }
    if r.jumps.is_empty() {
        println!("  stepped sine: no jumps at this force");
    }
    for j in &r.jumps {
        println!(
            "  stepped sine {:?}: jump at {:.3} Hz from {:.4} to {:.4} mm p-p",
            j.sweep, j.freq_hz, j.from_x_pp_mm, j.to_x_pp_mm
        );
    }
    if let Some(a) = &r.agreement {
        println!(
            "  second solver: |G - F|/F <= {:.1e}, X_max differs by {:.1e} (within tolerance: {})",
            a.max_level_residual, a.x_max_relative_difference, a.within_tolerance
        );
    }

    let out = Path::new("powertrain_3d");
    std::fs::create_dir_all(out)?;
    mountfrf::sinks::files::decoupling::write_files(&format!("{}: decoupling table", system.name), &table, out)?;
    let scenario_path = root.join("data/models/scenarios/powertrain_3d.toml");
    let text = std::fs::read_to_string(&scenario_path)?;
    let scenario = Scenario::from_toml_str(&text, &scenario_path)?;
    let figure = compute_figure(&scenario, &mut Workspace::default(), &mut NoRunObserver)?;
    for w in &figure.warnings {
        println!("  warning: {w}");
    }
    let written = mountfrf::sinks::files::export::write_figure_files(&figure, out)?;
    println!("wrote the decoupling table and {} figure files in {}", written.len(), out.display());

    let geometry = model.geometry.as_ref().context("a 6-DOF model has its geometry")?;
    let space = SpaceFigure::new(&system.name, geometry, system, &case.sweep, Some(table));
    let rec = rerun::RecordingStreamBuilder::new("mountfrf").save("powertrain_3d.rrd")?;
    mountfrf::sinks::space_recording::record_space(&rec, &space, &[])?;
    rec.flush_blocking()?;
    println!("saved powertrain_3d.rrd (the 3-D view, displacements magnified {}x)", space.magnification);
    Ok(())
}
