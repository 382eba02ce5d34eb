//! The `celltwin` binary: parse the command line, run it, map failures to exit codes.

mod cli;

use clap::Parser;

fn main() {
    if std::env::var_os("EGL_PLATFORM").is_none() {
        // SAFETY: nothing else runs yet; no other thread can be reading the environment. Mesa's
        // EGL would otherwise probe for a Wayland display that a headless renderer never uses.
        unsafe { std::env::set_var("EGL_PLATFORM", "surfaceless") };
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
