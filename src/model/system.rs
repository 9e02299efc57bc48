//! A vibrating system as data for the one HBM engine: polynomial matrix coefficients `A_k(X)`
//! of `sum_k (d/dt)^k (A_k(X) q) = f`, the amplitude `X` as a linear combination of the
//! variables, the forcing, and the responses a user reads. Systems A and B (Fig. 1) with any
//! mount are built here; a third body or another isolator is another builder, not new solver code.

use crate::model::mount::{Constraint, Transfer};
use crate::model::poly::Poly;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum VariableKind {
    Displacement,
    /// A pitch angle (rad): reported in mrad p-p.
    Rotation,
    Force,
}

#[derive(Clone, Debug, Serialize)]
pub struct Variable {
    pub name: String,
    pub kind: VariableKind,
}

/// A displacement the user reads, as `selector . q` (for example `x_e - x_c`).
#[derive(Clone, Debug, Serialize)]
pub struct Response {
    /// Short name: `xe`, `xc`, `x`.
    pub name: String,
    pub label: String,
    pub selector: Vec<f64>,
}

/// Where the external force `F cos wt` acts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Hash)]
#[serde(rename_all = "kebab-case")]
pub enum ForceOn {
    Engine,
    Chassis,
}

impl ForceOn {
    pub fn label(self) -> &'static str {
        match self {
            ForceOn::Engine => "engine",
            ForceOn::Chassis => "chassis",
        }
    }
}

/// Which quarter-vehicle model of Fig. 1.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Hash)]
#[serde(rename_all = "kebab-case")]
pub enum SystemKind {
    A,
    B,
}

/// Engine and chassis parameters (SI).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct Bodies {
    pub m_e_kg: f64,
    pub m_c_kg: f64,
    pub k_c_n_per_m: f64,
    pub c_c_n_s_per_m: f64,
}

impl Default for Bodies {
    /// The paper's values (Sections 3.5 and 3.6).
    fn default() -> Self {
        Bodies { m_e_kg: 120.0, m_c_kg: 270.0, k_c_n_per_m: 20e3, c_c_n_s_per_m: 1400.0 }
    }
}

/// One mount's relative displacement `b_i . q`; its peak-to-peak amplitude `X_i` sets the
/// coefficients of the rows that belong to it.
#[derive(Clone, Debug, Serialize)]
pub struct MountAmplitude {
    pub name: String,
    pub selector: Vec<f64>,
    /// Amplitudes (m p-p) covered by this mount's data, where known.
    pub data_range_pp_m: Option<(f64, f64)>,
}

/// A mount axis with a constant Kelvin-Voigt law, condensed into the coordinates' stiffness and
/// damping (`k b b^T`, `c b b^T`) rather than given a force variable: it sets no amplitude, but
/// a user reads its amplitude and the force it passes like a mount's.
#[derive(Clone, Debug, Serialize)]
pub struct LinearAxis {
    /// `MOUNT.AXIS`, for example `engine.u`.
    pub name: String,
    /// Its relative displacement `b . q` over every variable.
    pub selector: Vec<f64>,
    pub k_n_per_m: f64,
    pub c_n_s_per_m: f64,
}

/// `sum_k (d/dt)^k A_k(X) q = F (forcing cos wt + forcing_sin sin wt)`; row `i` of every `A_k`
/// depends on `X_{row_mount[i]} = 2 |mounts[row_mount[i]].selector . q|` (peak-to-peak).
#[derive(Clone, Debug, Serialize)]
pub struct System {
    pub name: String,
    pub variables: Vec<Variable>,
    /// `A_0 .. A_K`, each `n x n` row-major, entries polynomials in `X` (m p-p).
    pub coeffs: Vec<Vec<Poly>>,
    /// The target mount's relative displacement (`mounts[target].selector`): the `X` that
    /// continuation follows, the level set parameterises and `--x-max` aims at.
    pub amplitude: Vec<f64>,
    /// Every mount's relative displacement (systems A and B: one).
    pub mounts: Vec<MountAmplitude>,
    /// Which mount's amplitude each row's coefficients depend on (rows without `X` say 0).
    pub row_mount: Vec<usize>,
    /// Row weights of the force's `cos wt` part.
    pub forcing: Vec<f64>,
    /// Row weights of the force's `sin wt` part (a phase); zero for systems A and B.
    pub forcing_sin: Vec<f64>,
    pub responses: Vec<Response>,
    /// Quantities that must stay positive over the reached amplitudes.
    pub constraints: Vec<Constraint>,
    /// Amplitudes (m p-p) covered by the mount data the fits came from, where known.
    pub data_range_pp_m: Option<(f64, f64)>,
    /// Mount axes of constant Kelvin-Voigt law, already in `coeffs` (3-D model files).
    pub linear_axes: Vec<LinearAxis>,
}

impl System {
    pub fn dim(&self) -> usize {
        self.variables.len()
    }

    pub fn order(&self) -> usize {
        self.coeffs.len() - 1
    }

    /// Whether `selector` picks rotations only (its amplitude is an angle, in rad).
    pub fn picks_rotations_only(&self, selector: &[f64]) -> bool {
        let picks = |kind: VariableKind| self.variables.iter().zip(selector).any(|(v, &b)| b != 0.0 && v.kind == kind);
        picks(VariableKind::Rotation) && !picks(VariableKind::Displacement)
    }

    pub fn response(&self, name: &str) -> Option<&Response> {
        self.responses.iter().find(|r| r.name == name)
    }

    /// The first constraint of the target mount violated at its amplitude `x_pp_m`, with its
    /// value (systems A and B: every constraint).
    pub fn violated_constraint(&self, x_pp_m: f64) -> Option<(&str, f64)> {
        let target = self.target_mount();
        self.constraints.iter().filter(|c| c.mount == target).find_map(|c| {
            let v = c.poly.eval(x_pp_m);
            (v <= 0.0 || !v.is_finite()).then_some((c.name.as_str(), v))
        })
    }

    /// The first constraint violated with mount `i` at amplitude `x_pp_m[i]`, with its value.
    pub fn violated_constraint_at(&self, x_pp_m: &[f64]) -> Option<(&str, f64)> {
        self.constraints.iter().find_map(|c| {
            let v = c.poly.eval(x_pp_m[c.mount]);
            (v <= 0.0 || !v.is_finite()).then_some((c.name.as_str(), v))
        })
    }

    /// Whether more than one amplitude sets the coefficients.
    pub fn is_multi_mount(&self) -> bool {
        self.mounts.len() > 1
    }

    /// Index of the mount whose selector is `amplitude` (the target).
    pub fn target_mount(&self) -> usize {
        self.mounts.iter().position(|m| m.selector == self.amplitude).unwrap_or(0)
    }

    /// The row of mount `i`: its internal force variable's, `D_i f_i = N_i b_i . q` (the
    /// `i`th variable of kind `Force`, as every builder lays them out).
    pub fn mount_row(&self, i: usize) -> Option<usize> {
        self.variables.iter().enumerate().filter(|(_, v)| v.kind == VariableKind::Force).nth(i).map(|(r, _)| r)
    }

    /// The same system with mount `i`'s transfer replaced by `transfer` (a Kelvin–Voigt element
    /// for the ad hoc shortcut, say): its row becomes `D f_i = N b_i . q` and its positivity
    /// constraints go (the new element brings none). `None` if the system has no such mount.
    pub fn with_mount_transfer(&self, i: usize, transfer: &Transfer) -> Option<System> {
        let f = self.mount_row(i)?;
        let n = self.dim();
        let b = &self.mounts.get(i)?.selector;
        let mut out = self.clone();
        let orders = out.coeffs.len().max(transfer.num.len()).max(transfer.den.len());
        out.coeffs.resize(orders, vec![Poly::zero(); n * n]);
        for (k, ak) in out.coeffs.iter_mut().enumerate() {
            for (j, &bj) in b.iter().enumerate() {
                ak[f * n + j] = match transfer.num.get(k) {
                    Some(p) if bj != 0.0 => p.scale(-bj),
                    _ => Poly::zero(),
                };
            }
            ak[f * n + f] = transfer.den.get(k).cloned().unwrap_or_else(Poly::zero);
        }
        out.constraints.retain(|c| c.mount != i);
        Some(out)
    }

    /// Smallest amplitude in `(0, hi]` at which a constraint of the target mount fails.
    pub fn amplitude_limit(&self, hi_pp_m: f64) -> Option<(f64, String)> {
        let target = self.target_mount();
        self.constraints
            .iter()
            .filter(|c| c.mount == target)
            .filter_map(|c| c.poly.first_nonpositive(0.0, hi_pp_m).map(|x| (x, c.name.clone())))
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// The same system in other units: forces times `force_scale`, lengths times
    /// `length_scale` (Section 3.7's N -> mN, m -> mm is `1e3, 1e3`). Every equation is a force
    /// balance (the mount row `D f_H = N x` is scaled by the force unit too).
    pub fn rescaled(&self, force_scale: f64, length_scale: f64) -> System {
        let n = self.dim();
        let var_scale: Vec<f64> = self
            .variables
            .iter()
            .map(|v| match v.kind {
                VariableKind::Displacement => length_scale,
                VariableKind::Rotation => 1.0,
                VariableKind::Force => force_scale,
            })
            .collect();
        let coeffs = self
            .coeffs
            .iter()
            .map(|a| {
                (0..n * n)
                    .map(|ij| {
                        let j = ij % n;
                        // A'(X') = Fs A(X'/Ls) / s_j
                        a[ij].rescaled(force_scale / var_scale[j], length_scale)
                    })
                    .collect()
            })
            .collect();
        let constraints = self
            .constraints
            .iter()
            .map(|c| Constraint { name: c.name.clone(), poly: c.poly.rescaled(1.0, length_scale), mount: c.mount })
            .collect();
        // A mount's relative displacement is a length: `b' . q' = length_scale b . q`, which
        // changes the weights of pitch angles (unscaled) and leaves those of translations.
        let length = |b: &[f64]| -> Vec<f64> {
            b.iter()
                .zip(&var_scale)
                .map(|(&bj, &s)| if s == length_scale { bj } else { bj * length_scale / s })
                .collect()
        };
        System {
            name: format!("{} [x{force_scale} N, x{length_scale} m]", self.name),
            variables: self.variables.clone(),
            coeffs,
            amplitude: length(&self.amplitude),
            mounts: self
                .mounts
                .iter()
                .map(|m| MountAmplitude {
                    name: m.name.clone(),
                    selector: length(&m.selector),
                    data_range_pp_m: m.data_range_pp_m.map(|(a, b)| (a * length_scale, b * length_scale)),
                })
                .collect(),
            row_mount: self.row_mount.clone(),
            forcing: self.forcing.clone(),
            forcing_sin: self.forcing_sin.clone(),
            // A mount's X as a response is a length too; coordinates are read as they are.
            responses: self
                .responses
                .iter()
                .map(|r| match self.mounts.iter().any(|m| m.name == r.name && m.selector == r.selector) {
                    true => Response { selector: length(&r.selector), ..r.clone() },
                    false => r.clone(),
                })
                .collect(),
            constraints,
            data_range_pp_m: self.data_range_pp_m.map(|(a, b)| (a * length_scale, b * length_scale)),
            linear_axes: self
                .linear_axes
                .iter()
                .map(|a| LinearAxis {
                    name: a.name.clone(),
                    selector: length(&a.selector),
                    k_n_per_m: a.k_n_per_m * force_scale / length_scale,
                    c_n_s_per_m: a.c_n_s_per_m * force_scale / length_scale,
                })
                .collect(),
        }
    }
}

fn single_mount(selector: Vec<f64>) -> MountAmplitude {
    MountAmplitude { name: "mount".into(), selector, data_range_pp_m: None }
}

pub(crate) fn matrices(n: usize, orders: usize) -> Vec<Vec<Poly>> {
    vec![vec![Poly::zero(); n * n]; orders]
}

/// System A (Fig. 1a): `m_e x_e'' + f_H = f_e`, `D f_H = N x_e`. Variables `[x_e, f_H]`.
pub fn system_a(mount: &Transfer, constraints: Vec<Constraint>, m_e_kg: f64) -> System {
    let n = 2;
    let orders = mount.num.len().max(mount.den.len()).max(3);
    let mut a = matrices(n, orders);
    a[2][0] = Poly::constant(m_e_kg);
    a[0][1] = Poly::constant(1.0);
    for (k, p) in mount.num.iter().enumerate() {
        a[k][n] = p.scale(-1.0);
    }
    for (k, p) in mount.den.iter().enumerate() {
        a[k][n + 1] = p.clone();
    }
    System {
        name: "system A".into(),
        variables: vec![
            Variable { name: "x_e".into(), kind: VariableKind::Displacement },
            Variable { name: "f_H".into(), kind: VariableKind::Force },
        ],
        coeffs: a,
        amplitude: vec![1.0, 0.0],
        mounts: vec![single_mount(vec![1.0, 0.0])],
        row_mount: vec![0; n],
        forcing: vec![1.0, 0.0],
        forcing_sin: vec![0.0; n],
        responses: vec![Response { name: "xe".into(), label: "Xe".into(), selector: vec![1.0, 0.0] }],
        constraints,
        data_range_pp_m: None,
        linear_axes: Vec::new(),
    }
}

/// System B (Fig. 1b): `m_c x_c'' + c_c x_c' + k_c x_c - f_H = f_c`, `m_e x_e'' + f_H = f_e`,
/// `D f_H = N (x_e - x_c)`. Variables `[x_c, x_e, f_H]` (the paper's Eq. 21 order; its first
/// block row prints `m_e, c_e, k_e` where the chassis values are meant).
pub fn system_b(mount: &Transfer, constraints: Vec<Constraint>, bodies: &Bodies, force_on: ForceOn) -> System {
    let n = 3;
    let orders = mount.num.len().max(mount.den.len()).max(3);
    let mut a = matrices(n, orders);
    let at = |i: usize, j: usize| i * n + j;
    a[2][at(0, 0)] = Poly::constant(bodies.m_c_kg);
    a[1][at(0, 0)] = Poly::constant(bodies.c_c_n_s_per_m);
    a[0][at(0, 0)] = Poly::constant(bodies.k_c_n_per_m);
    a[0][at(0, 2)] = Poly::constant(-1.0);
    a[2][at(1, 1)] = Poly::constant(bodies.m_e_kg);
    a[0][at(1, 2)] = Poly::constant(1.0);
    for (k, p) in mount.num.iter().enumerate() {
        a[k][at(2, 0)] = p.clone();
        a[k][at(2, 1)] = p.scale(-1.0);
    }
    for (k, p) in mount.den.iter().enumerate() {
        a[k][at(2, 2)] = p.clone();
    }
    let forcing = match force_on {
        ForceOn::Chassis => vec![1.0, 0.0, 0.0],
        ForceOn::Engine => vec![0.0, 1.0, 0.0],
    };
    System {
        name: format!("system B, force on the {}", force_on.label()),
        variables: vec![
            Variable { name: "x_c".into(), kind: VariableKind::Displacement },
            Variable { name: "x_e".into(), kind: VariableKind::Displacement },
            Variable { name: "f_H".into(), kind: VariableKind::Force },
        ],
        coeffs: a,
        amplitude: vec![-1.0, 1.0, 0.0],
        mounts: vec![single_mount(vec![-1.0, 1.0, 0.0])],
        row_mount: vec![0; n],
        forcing,
        forcing_sin: vec![0.0; n],
        responses: vec![
            Response { name: "xc".into(), label: "Xc".into(), selector: vec![1.0, 0.0, 0.0] },
            Response { name: "xe".into(), label: "Xe".into(), selector: vec![0.0, 1.0, 0.0] },
            Response { name: "x".into(), label: "X".into(), selector: vec![-1.0, 1.0, 0.0] },
        ],
        constraints,
        data_range_pp_m: None,
        linear_axes: Vec::new(),
    }
}

/// System A or B (Fig. 1) with a quasi-linear mount: its transfer, positivity constraints and
/// data range come along.
pub fn quarter_vehicle(
    kind: SystemKind,
    mount: &crate::model::mount::QuasiLinearMount,
    bodies: &Bodies,
    force_on: ForceOn,
) -> System {
    let transfer = mount.transfer();
    let mut system = match kind {
        SystemKind::A => system_a(&transfer, mount.constraints(), bodies.m_e_kg),
        SystemKind::B => system_b(&transfer, mount.constraints(), bodies, force_on),
    };
    system.name = format!("{} with the {} mount (order {})", system.name, mount.kind.label(), mount.order);
    system.data_range_pp_m = Some(mount.data_range_pp_m);
    system.mounts[0].data_range_pp_m = Some(mount.data_range_pp_m);
    system
}
