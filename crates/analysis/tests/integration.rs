//! The analysis crate's integration tests, in one binary: one link instead of one per file,
//! and the files' tests run in parallel with each other. Each file is a module (`cargo test
//! --release --test integration <file>::` runs one file's tests).

mod ecm;
mod figures;
mod misfit;
mod nonparametric;
mod pole_std;
mod response;
mod simulation;
