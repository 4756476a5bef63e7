//! The signals crate's integration tests, in one binary: one link instead of one per file,
//! and the files' tests run in parallel with each other. Each file is a module (`cargo test
//! --release --test integration <file>::` runs one file's tests).

mod detrend;
mod multisine;
mod smooth;
