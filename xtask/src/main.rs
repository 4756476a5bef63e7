//! `cargo xtask`: the project's commands (see `README.md`).

mod multisine;
mod reproduce;
mod run;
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
    /// Run the paper's examples (pendulum, robot-joint stand-in, pendulum without
    /// detrending) and print this project's numbers next to the paper's.
    Reproduce {
        /// Output directory (default: each config's `[output] dir`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Shortened records (for CI): same experiments, fewer periods.
        #[arg(long)]
        quick: bool,
    },
    /// Run one experiment file: simulate or load, detrend, estimate, analyse, write outputs.
    Run {
        /// The experiment file (see docs/experiment.md).
        file: PathBuf,
        /// Output directory (default: the file's `[output] dir`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Exit with code 3 when the run gives any warning (the outputs are still written).
        #[arg(long)]
        strict: bool,
    },
    /// Simulate the `[simulate]` section of an experiment file; write data.csv and truth.csv.
    Simulate {
        /// The experiment file.
        file: PathBuf,
        /// Output directory (default: the file's `[output] dir`).
        #[arg(long)]
        out: Option<PathBuf>,
    },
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
    /// Print the crest factors of random, Schroeder and optimised phases for the paper's
    /// multisines.
    CrestFactors,
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Reproduce { out, quick } => reproduce::reproduce(out.as_deref(), quick),
        Command::Run { file, out, strict } => run::run(&file, out.as_deref(), strict),
        Command::Simulate { file, out } => simulate::run(&file, out.as_deref()),
        Command::Multisine { spec, out, periods } => multisine::run(&spec, &out, periods),
        Command::CrestFactors => multisine::crest_factors(),
    };
    if let Err(error) = result {
        eprintln!("error: {}", message(&error));
        std::process::exit(1);
    }
}

/// The error and its causes as one line, each cause once: the library errors already say
/// their source in their own sentence, so a cause whose text is in the line is skipped.
fn message(error: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in error.chain() {
        let text = cause.to_string();
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}
