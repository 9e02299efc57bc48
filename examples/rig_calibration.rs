//! A rig record in, a calibrated model out: the shipped record `data/rig/record.csv` (a stepped
//! sine up and down on an engine on a hardening rubber mount, made by a time integration of the
//! equivalent Duffing equation by `examples/rig_record.rs`, not by mountfrf's harmonic balance)
//! against the catalogue model `data/rig/engine_mount.toml`, whose mass, damping and hardening
//! coefficient are 30 % off.
//!
//! It compares the model's stepped prediction with the record (dB residuals, jumps of both),
//! calibrates the three parameters by least squares on the log amplitudes, and compares again:
//! the recovered values with their 95 % intervals beside the rig's true values, which the
//! record's header gives.
//!
//! Run it with `cargo run --release --example rig_calibration` (from any directory).

use mountfrf::analysis::rig::calibrate::{calibrate, CalibrationSettings};
use mountfrf::analysis::rig::compare::{compare, Comparison};
use mountfrf::analysis::rig::predict::predict;
use mountfrf::app::rig_record::{read_record, ModelFields, RigForcing};
use std::path::Path;

/// The rig's parameters, as the record's header states them.
const TRUTH: [(&str, f64); 3] =
    [("body.engine.mass_kg", 120.0), ("mount.lower.c_n_s_per_m", 300.0), ("mount.lower.k_n_per_m[2]", 20000.0)];

fn summary(label: &str, c: &Comparison) {
    println!("{label}: {:.3} dB RMS over every value", c.rms_db);
    for r in &c.responses {
        println!(
            "  {:>12} {:>4}: rms {:7.3} dB, median |dB| {:6.3}, {} steps between the jumps differ by 10 dB or more",
            r.name,
            r.direction.label(),
            r.rms_db,
            r.median_abs_db,
            r.between_jumps.len()
        );
    }
    for (who, jumps) in [("record", &c.measured_jumps), ("model", &c.model_jumps)] {
        for j in jumps {
            println!("  {who:>6} jump at {:.4} Hz ({:?})", j.freq_hz, j.sweep);
        }
    }
}

fn main() -> anyhow::Result<()> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let model_path = root.join("data/rig/engine_mount.toml");
    let fields = ModelFields::read(&model_path, None, RigForcing::Scale(1.0))?;
    let model = fields.model()?;
    let record = read_record(&root.join("data/rig/record.csv"), &model.system)?;
    let force = RigForcing::Scale(1.0).force_n(&model);
    println!("{} against {} ({} values)", model.system.name, record.path, record.measured_values());
    let before = compare(&model.system, &record, &predict(&model.system, force, &record)?);
    summary("catalogue model", &before);

    let free =
        TRUTH.iter().map(|(path, _)| fields.free(path).map_err(anyhow::Error::msg)).collect::<Result<Vec<_>, _>>()?;
    let build = |values: &[f64]| fields.build(&free, values);
    let started = std::time::Instant::now();
    let result = calibrate(&record, &free, &build, &CalibrationSettings::default(), &mut |it| {
        println!("  iteration {:>2}: {:.4} dB RMS, step {:.2e}", it.iteration, it.residual_rms_db, it.step);
        true
    })?;
    println!(
        "calibrated in {} iterations ({}), {:.2} s: {:.4} dB RMS",
        result.iterations,
        if result.converged { "converged" } else { "not converged" },
        started.elapsed().as_secs_f64(),
        result.residual_rms_db
    );
    println!("  {:<26} {:>10} {:>12} {:>26} {:>10}", "parameter", "start", "fitted", "95 % interval", "truth");
    for (p, (_, truth)) in result.parameters.iter().zip(TRUTH) {
        println!(
            "  {:<26} {:>10.3} {:>12.4} {:>12.4} .. {:<12.4} {:>10.3}  ({:+.2} %)",
            p.path,
            p.start,
            p.value,
            p.ci95[0],
            p.ci95[1],
            truth,
            100.0 * (p.value / truth - 1.0)
        );
    }
    let values: Vec<f64> = result.parameters.iter().map(|p| p.value).collect();
    let (system, force) = fields.build(&free, &values).map_err(anyhow::Error::msg)?;
    let after = compare(&system, &record, &predict(&system, force, &record)?);
    summary("calibrated model", &after);
    anyhow::ensure!(after.rms_db < before.rms_db, "the calibration did not improve the fit");
    for (p, (_, truth)) in result.parameters.iter().zip(TRUTH) {
        anyhow::ensure!(
            (p.value / truth - 1.0).abs() < 0.05,
            "{} = {} is more than 5 % from the truth {truth}",
            p.path,
            p.value
        );
    }
    Ok(())
}
