//! mountfrf: nonlinear frequency responses of quarter-vehicle models with amplitude-sensitive
//! hydraulic engine mounts (Lee & Singh), by one-term harmonic balance and arc-length
//! continuation, checked against the fixed-amplitude level set.
//!
//! The layers, lowest first; a module imports only from its own layer or a lower one
//! (`tests/layers.rs` enforces it):
//!
//! | layer | what lives there |
//! |---|---|
//! | [`model`] | polynomials and fits, parameter tables, mount models, systems as data, the reference models |
//! | [`solve`] | the one HBM engine, fixed-amplitude linear responses, the level set, continuation |
//! | [`analysis`], [`estimate`] | inverse problem, maxima, isolated branches, backbones, convergence; supplier spectra to parameters (two peers that do not import each other) |
//! | [`figure`] | figures as plain data, the one palette and line-style table, run observers |
//! | [`app`], [`sinks`] | scenarios, the workspace and one module per panel kind; Rerun recording, terminal, files (peers that do not import each other) |
//!
//! The binary's `commands/` sit on top. The math layers (`model` to `estimate`) are pure: no
//! files, terminals or recordings.

pub mod analysis;
pub mod app;
pub mod estimate;
pub mod figure;
pub mod model;
pub mod sinks;
pub mod solve;
