//! Response quantities of the one-term HBM: displacement, velocity and acceleration of any
//! coordinate or response. With `q = q0 + s sin wt + c cos wt` the displacement amplitude is
//! `X_pp = 2 sqrt(s^2 + c^2)` (peak-to-peak), the velocity's `w X_pp / 2` and the
//! acceleration's `w^2 X_pp / 2`, both zero-to-peak (0-p) as every name and label here says.
//! Their maxima lie above the displacement's (a linear single-dof system: velocity at `w_n`,
//! acceleration at `w_n / sqrt(1 - 2 zeta^2)`), so they are located on the arc by
//! [`local_maxima_weighted`].

use crate::analysis::mode_labels;
use crate::model::system::{System, VariableKind};
use crate::solve::continuation::{local_maxima_weighted, ContinuationSettings, Sweep};
use crate::solve::hbm::HbmProblem;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// Standard gravity, m/s^2 (ISO 80000-3), for accelerations in g.
pub const STANDARD_GRAVITY_M_S2: f64 = 9.80665;

/// What a response reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Motion {
    /// mm p-p (rotations mrad p-p), as everywhere else.
    #[default]
    Displacement,
    /// `w X_pp / 2`: mm/s 0-p (rotations mrad/s 0-p).
    Velocity,
    /// `w^2 X_pp / 2`: m/s^2 or g 0-p (rotations rad/s^2 0-p, whatever the unit).
    Acceleration,
}

/// The unit of accelerations of translations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum AccelUnit {
    /// m/s^2 0-p.
    #[default]
    #[serde(rename = "m_s2")]
    MetresPerSecondSquared,
    /// Standard gravities (9.80665 m/s^2) 0-p.
    #[serde(rename = "g")]
    G,
}

impl AccelUnit {
    pub fn name(self) -> &'static str {
        match self {
            AccelUnit::MetresPerSecondSquared => "m_s2",
            AccelUnit::G => "g",
        }
    }
}

/// A response quantity in its unit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Quantity {
    pub motion: Motion,
    pub accel_unit: AccelUnit,
}

impl Quantity {
    /// The power of `w` on the displacement amplitude.
    pub fn power(self) -> i32 {
        match self.motion {
            Motion::Displacement => 0,
            Motion::Velocity => 1,
            Motion::Acceleration => 2,
        }
    }

    /// The value in [`Quantity::unit`] of a response whose displacement amplitude is
    /// `amplitude_pp` (m p-p, or rad p-p for a rotation) at `w` rad/s.
    pub fn value(self, amplitude_pp: f64, w: f64, rotation: bool) -> f64 {
        let zero_peak = 0.5 * amplitude_pp * w.powi(self.power());
        match (self.motion, rotation, self.accel_unit) {
            (Motion::Displacement, _, _) => amplitude_pp * 1e3,
            (Motion::Velocity, _, _) => zero_peak * 1e3,
            (Motion::Acceleration, false, AccelUnit::G) => zero_peak / STANDARD_GRAVITY_M_S2,
            (Motion::Acceleration, _, _) => zero_peak,
        }
    }

    /// The unit with its amplitude convention, for labels: `mm/s 0-p`, `m/s² 0-p`, `g 0-p` ...
    pub fn unit(self, rotation: bool) -> &'static str {
        self.names(rotation).0
    }

    /// The key suffix of the quantity and unit: `pp_mm`, `velocity_mm_s_0p`, `accel_m_s2_0p`,
    /// `accel_g_0p`, `accel_rad_s2_0p` ...
    pub fn key(self, rotation: bool) -> &'static str {
        self.names(rotation).1
    }

    /// (label unit, key suffix).
    fn names(self, rotation: bool) -> (&'static str, &'static str) {
        match (self.motion, rotation, self.accel_unit) {
            (Motion::Displacement, false, _) => ("mm p-p", "pp_mm"),
            (Motion::Displacement, true, _) => ("mrad p-p", "pp_mrad"),
            (Motion::Velocity, false, _) => ("mm/s 0-p", "velocity_mm_s_0p"),
            (Motion::Velocity, true, _) => ("mrad/s 0-p", "velocity_mrad_s_0p"),
            (Motion::Acceleration, false, AccelUnit::MetresPerSecondSquared) => ("m/s² 0-p", "accel_m_s2_0p"),
            (Motion::Acceleration, false, AccelUnit::G) => ("g 0-p", "accel_g_0p"),
            (Motion::Acceleration, true, _) => ("rad/s² 0-p", "accel_rad_s2_0p"),
        }
    }

    /// The word for labels: `displacement`, `velocity`, `acceleration`.
    pub fn word(self) -> &'static str {
        match self.motion {
            Motion::Displacement => "displacement",
            Motion::Velocity => "velocity",
            Motion::Acceleration => "acceleration",
        }
    }
}

/// The key suffix of a velocity or acceleration label unit (`g 0-p` -> `accel_g_0p`), for
/// CSV columns.
pub fn key_of_unit(unit: &str) -> Option<&'static str> {
    let units = [AccelUnit::MetresPerSecondSquared, AccelUnit::G];
    [Motion::Velocity, Motion::Acceleration]
        .into_iter()
        .flat_map(|motion| units.into_iter().map(move |accel_unit| Quantity { motion, accel_unit }))
        .flat_map(|q| [q.names(false), q.names(true)])
        .find(|(u, _)| *u == unit)
        .map(|(_, key)| key)
}

/// Whether `selector` picks rotations only (its amplitude is in rad).
pub fn is_rotation(system: &System, selector: &[f64]) -> bool {
    system.picks_rotations_only(selector)
}

/// One maximum of a response quantity, as JSON: `response`, `freq_hz`, the value under its
/// unit's key (`accel_m_s2_0p` ...), the displacement there (`displacement_pp_mm` or
/// `displacement_pp_mrad`), `mount_x_pp_mm`, `mode`, `refined`.
fn maximum_entry(
    q: Quantity,
    response: &str,
    rotation: bool,
    m: &crate::solve::continuation::Maximum,
    mode: Option<usize>,
) -> Map<String, Value> {
    let w = std::f64::consts::TAU * m.freq_hz;
    let mut e = Map::new();
    e.insert("response".into(), Value::from(response));
    e.insert("freq_hz".into(), Value::from(m.freq_hz));
    e.insert(q.key(rotation).into(), Value::from(q.value(m.amplitude_pp_m, w, rotation)));
    let displacement = Quantity { motion: Motion::Displacement, ..q };
    e.insert(format!("displacement_{}", displacement.key(rotation)), Value::from(m.amplitude_pp_m * 1e3));
    e.insert("mount_x_pp_mm".into(), Value::from(m.x_pp_m * 1e3));
    e.insert("mode".into(), mode.map_or(Value::Null, Value::from));
    e.insert("refined".into(), Value::from(m.refined));
    e
}

/// The local maxima of `q` of every response of the system along a sweep, placed on the arc,
/// each with the mode it grows from.
pub fn quantity_maxima(
    problem: &HbmProblem,
    s: &Sweep,
    settings: &ContinuationSettings,
    q: Quantity,
) -> Vec<Map<String, Value>> {
    let system = problem.system;
    let mut out = Vec::new();
    for r in &system.responses {
        let maxima = local_maxima_weighted(problem, s, &r.selector, settings, q.power());
        let modes = mode_labels(system, &maxima, &r.selector);
        let rotation = is_rotation(system, &r.selector);
        out.extend(maxima.iter().zip(modes).map(|(m, mode)| maximum_entry(q, &r.name, rotation, m, mode)));
    }
    out
}

/// The JSON description of a quantity: what it is, its units and its amplitude convention.
pub fn describe(q: Quantity) -> Value {
    serde_json::json!({
        "quantity": q.word(),
        "accel_unit": q.accel_unit.name(),
        "unit": q.unit(false),
        "unit_of_rotations": q.unit(true),
        "key": q.key(false),
        "key_of_rotations": q.key(true),
        "convention": "one-term HBM: velocity amplitude w X_pp / 2, acceleration w^2 X_pp / 2, both 0-p (X_pp the displacement amplitude, peak-to-peak); accelerations of rotations in rad/s^2 whatever accel_unit",
    })
}

/// Adds `q` to every point of a case's branches and its maxima to the report:
/// `coordinates_<key>` maps on the connected branch's points (translations and rotations in
/// maps of their own units: `coordinates_accel_m_s2_0p`, `coordinates_accel_rad_s2_0p`), a
/// `<response>_<key>` beside every `<response>_pp_mm` of every point, `response_quantity` and
/// `quantity_maxima`.
pub fn add_to_case(
    case: &mut crate::analysis::report::Case,
    system: &System,
    settings: &ContinuationSettings,
    q: Quantity,
) {
    if q.motion == Motion::Displacement {
        return;
    }
    let problem = HbmProblem::new(system, case.report.force_n);
    for (i, branch) in case.report.branches.iter_mut().enumerate() {
        for (k, p) in branch.points.iter_mut().enumerate() {
            let Some(w) = p.get("freq_hz").and_then(Value::as_f64).map(|f| std::f64::consts::TAU * f) else { continue };
            let responses: Vec<(String, f64)> =
                p.iter().filter_map(|(key, v)| Some((key.strip_suffix("_pp_mm")?.to_string(), v.as_f64()?))).collect();
            for (name, pp_mm) in responses {
                let rotation = system.response(&name).is_some_and(|r| is_rotation(system, &r.selector));
                p.insert(format!("{name}_{}", q.key(rotation)), Value::from(q.value(pp_mm * 1e-3, w, rotation)));
            }
            if i == 0 {
                if let Some(point) = case.sweep.points.get(k) {
                    add_coordinates(system, &point.xi, w, q, p);
                }
            }
        }
    }
    case.report.response_quantity = Some(describe(q));
    case.report.quantity_maxima = quantity_maxima(&problem, &case.sweep, settings, q);
}

/// `coordinates_<key>`: each coordinate's `q`, translations and rotations in maps of their own.
fn add_coordinates(system: &System, xi: &nalgebra::DVector<f64>, w: f64, q: Quantity, p: &mut Map<String, Value>) {
    let (mut translations, mut rotations) = (Map::new(), Map::new());
    for (j, v) in system.variables.iter().enumerate() {
        let pp = 2.0 * xi[3 * j + 1].hypot(xi[3 * j + 2]);
        match v.kind {
            VariableKind::Displacement => translations.insert(v.name.clone(), Value::from(q.value(pp, w, false))),
            VariableKind::Rotation => rotations.insert(v.name.clone(), Value::from(q.value(pp, w, true))),
            VariableKind::Force => None,
        };
    }
    if !translations.is_empty() {
        p.insert(format!("coordinates_{}", q.key(false)), Value::Object(translations));
    }
    if !rotations.is_empty() {
        p.insert(format!("coordinates_{}", q.key(true)), Value::Object(rotations));
    }
}
