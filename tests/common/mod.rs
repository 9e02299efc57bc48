//! The integration tests' view of the shared reference models (`mountfrf::model::reference`).
#![allow(dead_code)]

use mountfrf::model::reference;
use mountfrf::model::system::{ForceOn, System, SystemKind};
use mountfrf::model::table::MountKind;
use mountfrf::solve::continuation::ContinuationSettings;

pub fn system(kind: SystemKind, mount: MountKind, order: usize, force_on: ForceOn) -> System {
    reference::paper_system(kind, mount, order, force_on)
}

pub fn settings() -> ContinuationSettings {
    ContinuationSettings::default()
}

/// Every system/mount/order/force-location pair the paper's figures use.
pub fn paper_cases() -> Vec<(String, System, Vec<f64>)> {
    reference::paper_cases().into_iter().map(|c| (c.name.to_string(), c.system, c.x_max_pp_mm)).collect()
}
