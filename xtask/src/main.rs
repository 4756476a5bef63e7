//! `cargo xtask`: the project's commands (see `README.md`), the same code as the installed
//! `ltvid` binary (`ltvid_cli`).

fn main() {
    std::process::exit(ltvid_cli::run_with_args("cargo xtask", std::env::args_os()));
}
