//! Reference problems shared by the integration tests: the paper's systems and cases.
#![allow(dead_code)]

use mountfrf::continuation::ContinuationSettings;
use mountfrf::mount::QuasiLinearMount;
use mountfrf::system::{quarter_vehicle, Bodies, ForceOn, System, SystemKind};
use mountfrf::table::{paper_table, MountKind};

pub fn system(kind: SystemKind, mount: MountKind, order: usize, force_on: ForceOn) -> System {
    let m = QuasiLinearMount::from_table(&paper_table(mount), order, "paper").unwrap();
    quarter_vehicle(kind, &m, &Bodies::default(), force_on)
}

pub fn settings() -> ContinuationSettings {
    ContinuationSettings::default()
}

/// Every system/mount/order/force-location pair the paper's figures use.
pub fn paper_cases() -> Vec<(String, System, Vec<f64>)> {
    let it = MountKind::InertiaTrack;
    let fd = MountKind::FreeDecoupler;
    let x_it = vec![0.5, 1.0, 1.5, 2.0, 2.5];
    let x_fd = vec![1.0, 1.5, 2.0, 2.5];
    vec![
        ("A it n3".into(), system(SystemKind::A, it, 3, ForceOn::Engine), x_it.clone()),
        ("A it n2".into(), system(SystemKind::A, it, 2, ForceOn::Engine), x_it.clone()),
        ("B it n3 chassis".into(), system(SystemKind::B, it, 3, ForceOn::Chassis), x_it.clone()),
        ("B it n3 engine".into(), system(SystemKind::B, it, 3, ForceOn::Engine), x_it.clone()),
        ("B it n2 engine".into(), system(SystemKind::B, it, 2, ForceOn::Engine), x_it.clone()),
        ("A fd n2".into(), system(SystemKind::A, fd, 2, ForceOn::Engine), x_fd.clone()),
        ("B fd n2 chassis".into(), system(SystemKind::B, fd, 2, ForceOn::Chassis), x_fd.clone()),
        ("B fd n2 engine".into(), system(SystemKind::B, fd, 2, ForceOn::Engine), x_fd),
    ]
}
