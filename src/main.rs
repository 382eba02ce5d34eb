//! The `celltwin` binary: parse the command line, run it, map failures to exit codes.

mod cli;

use clap::Parser;

fn main() {
    let code = match cli::run(cli::Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            cli::EXIT_ERROR
        }
    };
    std::process::exit(code);
}
