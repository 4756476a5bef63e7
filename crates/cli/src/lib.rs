//! # ltvid-cli
//!
//! The ltvid command line: `run` an experiment file, `reproduce` the paper's examples,
//! `simulate`, design a `multisine`, print `crest-factors`, `predict` along another
//! record, `init` an experiment file from a template, print the experiment `keys`
//! (docs/experiment.md, built in). The installed binary is `ltvid` (`cargo install --path crates/cli`
//! from a clone); `cargo xtask ...` in the repository calls the same [`run_with_args`], so
//! the two take the same flags and give the same exit codes.
//!
//! # Example
//! ```
//! // The version, as `ltvid --version` prints it.
//! assert_eq!(ltvid_cli::run_with_args("ltvid", ["ltvid", "--version"]), 0);
//! // A usage error exits 2, as clap's.
//! assert_eq!(ltvid_cli::run_with_args("ltvid", ["ltvid", "frobnicate"]), 2);
//! ```

mod init;
mod multisine;
mod predict;
mod reproduce;
mod run;
mod simulate;
mod table;

pub use run::STRICT_EXIT;

use std::path::PathBuf;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "ltvid",
    version,
    about = "ltvid: identify nonlinear systems as LTV models along a slow setpoint",
    after_help = "Start with `ltvid init --kind csv my_experiment.toml` (a commented experiment file), `ltvid keys` for every key.\nExit codes: 0 success, 1 an error (its message on stderr), 2 a usage error, 3 `--strict` with warnings (the outputs are written)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the shipped examples (pendulum, joint stand-in, noisy pendulum, battery cell,
    /// pendulum without detrending) and print this project's numbers next to the paper's
    /// (run inside a clone: it reads the clone's configs/).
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
        /// The experiment file (`ltvid keys` lists its keys).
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
        /// The spec (keys of `[simulate.multisine]`: `ltvid keys multisine`).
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
    /// Apply a run's LPV model (its lpv.json) along another experiment's slow trajectory;
    /// write prediction.csv and prediction.json (and the whole output of a model with a
    /// static map: predicted_full_output.csv).
    Predict {
        /// The lpv.json of an earlier run.
        model: PathBuf,
        /// The experiment file(s) whose record gives the trajectory (one or more: each
        /// is predicted, a failure reported without stopping the others).
        #[arg(required = true, num_args = 1..)]
        files: Vec<PathBuf>,
        /// Output directory (default: beside each file's `[output] dir`,
        /// `<dir>-predicted`; with several files, `<out>/<name>` each).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Predict where the scheduling variable leaves the identified range (marked in
        /// prediction.json) instead of refusing.
        #[arg(long)]
        allow_extrapolation: bool,
        /// Exit with code 3 when the prediction gives any warning (the outputs are still
        /// written).
        #[arg(long)]
        strict: bool,
    },
    /// Write a commented experiment file to start from (never over an existing file); its
    /// outputs go to out/<name>/ beside it.
    Init {
        /// The file to write.
        #[arg(default_value = "experiment.toml")]
        file: PathBuf,
        /// Which shipped experiment to start from: csv (measured data), cell (a measured
        /// battery's drive cycle), pendulum or battery (simulations).
        #[arg(long, default_value = "csv", value_parser = ["csv", "cell", "pendulum", "battery"])]
        kind: String,
    },
    /// Print the experiment file's keys, outputs and warnings (docs/experiment.md, built
    /// in): the sections' titles, or those whose title names SECTION (`model`, `data`,
    /// `warnings`, `outputs`).
    Keys {
        /// A section (`model`, `[estimator]`, `warnings`, ...).
        section: Option<String>,
    },
}

/// Parse `args` (the first is the program's name) as the command line of `program` (`"ltvid"`
/// or `"cargo xtask"`: the name in help and errors), run the command and return the exit
/// code: 0 on success, 1 on an error (its message on stderr), 2 on a usage error (clap's),
/// 3 for `run --strict` or `predict --strict` with warnings.
pub fn run_with_args<I, T>(program: &'static str, args: I) -> i32
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let matches = match Cli::command()
        .name(program)
        .bin_name(program)
        .try_get_matches_from(args)
    {
        Ok(matches) => matches,
        Err(error) => {
            // --help and --version print to stdout and succeed; usage errors exit 2.
            let _ = error.print();
            return error.exit_code();
        }
    };
    let cli = match Cli::from_arg_matches(&matches) {
        Ok(cli) => cli,
        Err(error) => {
            let _ = error.print();
            return error.exit_code();
        }
    };
    let done = |r: anyhow::Result<()>| r.map(|()| 0);
    let result = match cli.command {
        Command::Reproduce { out, quick } => done(reproduce::reproduce(out.as_deref(), quick)),
        Command::Run { file, out, strict } => run::run(&file, out.as_deref(), strict),
        Command::Simulate { file, out } => done(simulate::run(&file, out.as_deref())),
        Command::Multisine { spec, out, periods } => done(multisine::run(&spec, &out, periods)),
        Command::CrestFactors => done(multisine::crest_factors()),
        Command::Predict {
            model,
            files,
            out,
            allow_extrapolation,
            strict,
        } => predict::run(
            &model,
            &files,
            out.as_deref(),
            (allow_extrapolation, strict),
        ),
        Command::Init { file, kind } => done(init::init(&kind, &file)),
        Command::Keys { section } => done(init::keys(section.as_deref())),
    };
    match result {
        Ok(code) => code,
        Err(error) => {
            eprintln!("error: {}", message(&error));
            1
        }
    }
}

/// The error and its causes as one line, each cause once: the library errors already say
/// their source in their own sentence, so a cause whose text is in the line is skipped.
pub(crate) fn message(error: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in error.chain() {
        let text = cause.to_string();
        // A cause already said: the TOML parser's own report repeats, under a snippet of
        // the file, what the pipeline's message says with its line and column.
        let said = |part: &str| !part.trim().is_empty() && line.contains(part.trim());
        if line.contains(&text) || text.lines().any(said) || text.starts_with("TOML parse error") {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}
