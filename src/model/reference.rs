//! The paper's reference models, in one place for unit tests, integration tests, examples and
//! `bench` (as diffsol's `test_models/`): systems A and B (Fig. 1) with their paper parameters
//! (`m_e = 120 kg`; `m_c = 270 kg`, `k_c = 20 kN/m`, `c_c = 1400 N s/m`) on the paper's mount
//! tables (Tables 1 and 3), and the cases its figures draw.

use super::mount::QuasiLinearMount;
use super::system::{quarter_vehicle, Bodies, ForceOn, System, SystemKind};
use super::table::{paper_table, MountKind};

/// The paper's mount `kind` fitted at polynomial `order` (Tables 2 and 4).
pub fn paper_mount(kind: MountKind, order: usize) -> QuasiLinearMount {
    QuasiLinearMount::from_table(&paper_table(kind), order, "paper").expect("the paper's tables fit at orders 1-4")
}

/// System A or B on the paper's mount, with the paper's bodies.
pub fn paper_system(system: SystemKind, mount: MountKind, order: usize, force_on: ForceOn) -> System {
    quarter_vehicle(system, &paper_mount(mount, order), &Bodies::default(), force_on)
}

/// System A (engine on a rigid base) on the paper's inertia-track mount.
pub fn system_a(order: usize) -> System {
    paper_system(SystemKind::A, MountKind::InertiaTrack, order, ForceOn::Engine)
}

/// System B (engine, mount, chassis) on the paper's inertia-track mount.
pub fn system_b(order: usize, force_on: ForceOn) -> System {
    paper_system(SystemKind::B, MountKind::InertiaTrack, order, force_on)
}

/// One system of the paper's figures with the `X_max` levels (mm p-p) it is drawn at.
pub struct PaperCase {
    pub name: &'static str,
    pub system: System,
    pub x_max_pp_mm: Vec<f64>,
}

/// Every system/mount/order/force-location pair the paper's figures use.
pub fn paper_cases() -> Vec<PaperCase> {
    use ForceOn::{Chassis, Engine};
    use MountKind::{FreeDecoupler as Fd, InertiaTrack as It};
    use SystemKind::{A, B};
    let x_it = vec![0.5, 1.0, 1.5, 2.0, 2.5];
    let x_fd = vec![1.0, 1.5, 2.0, 2.5];
    let case =
        |name, s, m, n, f, x: &Vec<f64>| PaperCase { name, system: paper_system(s, m, n, f), x_max_pp_mm: x.clone() };
    vec![
        case("A it n3", A, It, 3, Engine, &x_it),
        case("A it n2", A, It, 2, Engine, &x_it),
        case("B it n3 chassis", B, It, 3, Chassis, &x_it),
        case("B it n3 engine", B, It, 3, Engine, &x_it),
        case("B it n2 engine", B, It, 2, Engine, &x_it),
        case("A fd n2", A, Fd, 2, Engine, &x_fd),
        case("B fd n2 chassis", B, Fd, 2, Chassis, &x_fd),
        case("B fd n2 engine", B, Fd, 2, Engine, &x_fd),
    ]
}

/// A single mass on a hardening quasi-linear spring and a dashpot:
/// `m x'' + c x' + k (1 + b X^2) x = F cos wt`, `X` the peak-to-peak amplitude of `x` (m).
/// The one-term HBM response `a^2 [(k (1 + 4 b a^2) - m w^2)^2 + (c w)^2] = F^2` (`a = X / 2`)
/// is known in closed form: backbone, folds and the unstable middle branch (Duffing-like tests).
pub fn duffing_like(m_kg: f64, c_n_s_per_m: f64, k_n_per_m: f64, b_per_m2: f64) -> System {
    use super::poly::Poly;
    use super::system::{MountAmplitude, Response, Variable, VariableKind};
    System {
        name: format!("single mass, k(X) = {k_n_per_m} (1 + {b_per_m2} X^2)"),
        variables: vec![Variable { name: "x".into(), kind: VariableKind::Displacement }],
        coeffs: vec![
            vec![Poly::new(vec![k_n_per_m, 0.0, k_n_per_m * b_per_m2])],
            vec![Poly::constant(c_n_s_per_m)],
            vec![Poly::constant(m_kg)],
        ],
        amplitude: vec![1.0],
        mounts: vec![MountAmplitude { name: "spring".into(), selector: vec![1.0], data_range_pp_m: None }],
        row_mount: vec![0],
        forcing: vec![1.0],
        forcing_sin: vec![0.0],
        responses: vec![Response { name: "x".into(), label: "X".into(), selector: vec![1.0] }],
        constraints: Vec::new(),
        data_range_pp_m: None,
        linear_axes: Vec::new(),
    }
}
