//! `sweep --response displacement|velocity|acceleration` and `--accel-unit m_s2|g`: the
//! response quantity added to the JSON, the CSV and the terminal (`analysis::response_quantity`).

use clap::ValueEnum;
use mountfrf::analysis::report::CaseReport;
use mountfrf::analysis::response_quantity::{AccelUnit, Motion, Quantity};

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum MotionArg {
    Displacement,
    Velocity,
    Acceleration,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum AccelUnitArg {
    /// m/s^2 0-p
    #[value(name = "m_s2")]
    MS2,
    /// standard gravities (9.80665 m/s^2) 0-p
    G,
}

#[derive(clap::Args, Clone, Copy, Debug)]
pub struct ResponseFlags {
    /// Also report every coordinate's and response's velocity (w X_pp / 2, mm/s 0-p) or
    /// acceleration (w^2 X_pp / 2, 0-p in --accel-unit; rotations mrad/s, rad/s^2) and their
    /// maxima: JSON `response_quantity`, `quantity_maxima`, per point `coordinates_accel_m_s2_0p`
    /// ... and `xe_accel_m_s2_0p` ...; the same columns in --csv.
    #[arg(long = "response", value_name = "QUANTITY", value_enum, default_value = "displacement")]
    pub motion: MotionArg,
    /// The unit of accelerations of translations: m_s2 (m/s^2 0-p) or g (0-p).
    #[arg(long, value_enum, default_value = "m_s2")]
    pub accel_unit: AccelUnitArg,
}

impl ResponseFlags {
    pub fn quantity(&self) -> Quantity {
        Quantity {
            motion: match self.motion {
                MotionArg::Displacement => Motion::Displacement,
                MotionArg::Velocity => Motion::Velocity,
                MotionArg::Acceleration => Motion::Acceleration,
            },
            accel_unit: match self.accel_unit {
                AccelUnitArg::MS2 => AccelUnit::MetresPerSecondSquared,
                AccelUnitArg::G => AccelUnit::G,
            },
        }
    }

    /// `--accel-unit` without `--response acceleration` is a note (it changes nothing).
    pub fn notes(&self) -> Vec<String> {
        if self.accel_unit != AccelUnitArg::MS2 && self.motion != MotionArg::Acceleration {
            vec!["--accel-unit applies to --response acceleration only: ignored".into()]
        } else {
            Vec::new()
        }
    }
}

/// The maxima of the response quantity, where one was asked for.
pub fn print_quantity_maxima(r: &CaseReport) {
    let Some(q) = &r.response_quantity else { return };
    outln!(
        "  local maxima of each response's {} ({}; rotations {}):",
        q["quantity"].as_str().unwrap_or("?"),
        q["unit"].as_str().unwrap_or("?"),
        q["unit_of_rotations"].as_str().unwrap_or("?")
    );
    for m in &r.quantity_maxima {
        let (key, value) = m
            .iter()
            .find(|(k, _)| k.starts_with("velocity_") || k.starts_with("accel_"))
            .map_or(("?", f64::NAN), |(k, v)| (k.as_str(), v.as_f64().unwrap_or(f64::NAN)));
        outln!(
            "    {:>3} {:8.3} Hz  {value:11.5} {key}  (X = {:.4} mm)  mode {}",
            m["response"].as_str().unwrap_or("?"),
            m["freq_hz"].as_f64().unwrap_or(f64::NAN),
            m["mount_x_pp_mm"].as_f64().unwrap_or(f64::NAN),
            m["mode"].as_u64().map_or("-".into(), |v| v.to_string())
        );
    }
}
