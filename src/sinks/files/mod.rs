//! Report files of a figure: SVG and PNG drawn with plotters and resvg (`plot`), CSV, JSON and
//! markdown (`export`), each
//! written whole or not at all (`atomic`).

pub mod atomic;
pub mod decoupling;
pub mod export;
pub mod plot;
pub mod rig_plot;
pub mod stepped_csv;
pub mod study_plot;
pub mod sweep_csv;
