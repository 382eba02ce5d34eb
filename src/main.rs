//! The `celltwin` binary: parse the command line, run it, map failures to exit codes.

mod cli;

use clap::Parser;

fn main() {
    // A file-size limit (`ulimit -f`) would kill the process with SIGXFSZ in the middle of a
    // write; ignored, the write fails with EFBIG and the command reports it like a full disk.
    #[cfg(unix)]
    // SAFETY: setting a signal's disposition to SIG_IGN at start-up, before any thread exists.
    unsafe {
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
    }
    let code = match cli::run(cli::Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            cli::EXIT_ERROR
        }
    };
    std::process::exit(code);
}
