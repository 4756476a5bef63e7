//! The estimator's integration tests, in one binary: one link instead of one per file, and
//! the files' tests run in parallel with each other. Each file is a module (`cargo test
//! --release --test integration <file>::` runs one file's tests).

mod common;

mod accuracy;
mod battery;
mod controller;
mod errors;
mod errors_in_variables;
mod iwls;
mod kernel_oracle;
mod noise;
mod nonlinear_noise;
mod structures;
mod tones;
