//! The `mountfrf` binary is linked as a position-dependent executable (`-no-pie`). As a PIE,
//! the loader applies 33,847 relative relocations at every start, writing into the 0.5 MB of
//! `.data.rel.ro` (vtables, static tables of the dependencies): 130 copy-on-write page faults,
//! a fifth of `mountfrf --version`'s time (279 page faults and 2.15 ms per start as a PIE, 147
//! and 1.74 ms without). The addresses are fixed at link time instead; the cost is that the
//! executable's own image is not placed at a random address (shared libraries still are). The
//! library, the tests and the examples are linked as before.
fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    // gcc and clang on Linux take the flag; other platforms' linkers keep their defaults.
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("linux") {
        println!("cargo:rustc-link-arg-bins=-no-pie");
    }
}
