//! # aps-py — Python bindings for APS
//!
//! The pyo3 binding crate under the pip-installable `aps` Python package (numpy in and out).
//! It is not a default workspace member: plain `cargo build` and `cargo test` need no Python.
//!
//! The bindings arrive with the Python issue; this crate has no public items yet.
#![warn(missing_docs)]
