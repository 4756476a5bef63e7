//! `ltvid`: the installed command line (`cargo install --path crates/cli`); the same code as
//! `cargo xtask` (see `ltvid_cli`).

fn main() {
    std::process::exit(ltvid_cli::run_with_args("ltvid", std::env::args_os()));
}
