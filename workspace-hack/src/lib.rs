//! No code: this crate's dependencies carry the features that aurl's GPU builds would
//! otherwise add, so that the CPU and GPU builds share their compiled dependencies (see
//! `Cargo.toml`).
