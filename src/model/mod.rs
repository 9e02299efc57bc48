//! The model layer: what a system is, before anything is solved. Polynomials and their
//! least-squares fits, the supplier's parameter tables, the quasi-linear mount models (Eqs. 9
//! and 27), model files (bodies, springs, several mounts) and systems as data (`A_k(X)`
//! matrices) for the one HBM engine; `reference` holds the paper's systems A and B, shared by
//! unit tests, integration tests, examples and `bench`.

pub mod build;
pub mod field_path;
pub mod file;
pub mod geometry;
pub mod mount;
pub mod poly;
pub mod random;
pub mod reference;
pub mod space;
pub mod system;
pub mod table;
