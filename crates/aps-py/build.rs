//! No build step: this script exists so that the `[build-dependencies]` in Cargo.toml take part
//! in feature resolution (see the comment there): maturin builds this package on its own, and the
//! host-side features must match the workspace build's for the wheel to reuse its artifacts.

fn main() {
    println!("cargo::rerun-if-changed=build.rs");
}
