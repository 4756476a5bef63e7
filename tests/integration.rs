//! The end-to-end tests of the pipeline and the codebase's rules, in one binary: one link
//! instead of one per file, and the files' tests run in parallel with each other. Each file
//! is a module (`cargo test --release --test integration <file>::` runs one file's tests).

mod common;

mod baseline;
mod cell_prediction;
mod controller_checks;
mod delay;
mod fit;
mod fuzz;
mod inputs;
mod limits;
mod lpv_coverage;
mod lpv_model;
mod measured_cell;
mod memory_record;
mod messages;
mod noise_check;
mod outputs;
mod ownership;
mod period;
mod pipeline;
mod pybamm_cell;
mod readme;
mod scheduling_error;
mod second_scheduling;
mod several_records;
mod slow_part;
mod structure_search;
mod structures;
mod tidy;
mod tones;
mod validation_matrix;
mod warnings;
mod whole_output;
