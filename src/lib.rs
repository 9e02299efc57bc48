//! mountfrf: nonlinear frequency responses of quarter-vehicle models with amplitude-sensitive
//! hydraulic engine mounts (Lee & Singh), by one-term harmonic balance and arc-length
//! continuation, checked against the fixed-amplitude level set.
//!
//! The math modules are pure: no files, terminals or recordings.

pub mod analysis;
pub mod continuation;
pub mod estimate;
pub mod estimate_figure;
pub mod export;
pub mod figure;
pub mod figures;
pub mod hbm;
pub mod levelset;
pub mod linear;
pub mod mount;
pub mod paper;
pub mod plot;
pub mod poly;
pub mod report;
pub mod scenario;
pub mod sinks;
pub mod system;
pub mod table;
