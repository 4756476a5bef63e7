//! `cargo xtask`: the project's commands (see `README.md`).

mod config;
mod multisine;
mod output;
mod simulate;

use std::path::PathBuf;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "cargo xtask",
    about = "ltvid: identify nonlinear systems as LTV models along a slow setpoint"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Design a multisine from a TOML spec; write multisine.csv and lines.csv.
    Multisine {
        /// The spec (keys of `[simulate.multisine]`, see docs/experiment.md).
        spec: PathBuf,
        /// Output directory.
        #[arg(long, default_value = "out/multisine")]
        out: PathBuf,
        /// Number of periods to write (default 1).
        #[arg(long, default_value_t = 1)]
        periods: usize,
    },
    /// Simulate the `[simulate]` section of an experiment file; write data.csv and truth.csv.
    Simulate {
        /// The experiment file.
        file: PathBuf,
        /// Output directory (default: the file's `[output] dir`).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Run what exists of the paper's reproduction (for now: design the paper's multisines).
    Reproduce {
        /// Output directory.
        #[arg(long, default_value = "out")]
        out: PathBuf,
    },
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Multisine { spec, out, periods } => multisine::run(&spec, &out, periods),
        Command::Simulate { file, out } => simulate::run(&file, out.as_deref()),
        Command::Reproduce { out } => multisine::reproduce(&out),
    };
    if let Err(error) = result {
        eprintln!("error: {error:#}");
        std::process::exit(1);
    }
}
