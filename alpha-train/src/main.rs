//! The `alpha` command: maps, scenarios, simulation and pictures for the ALPHA MAPF planner.
//!
//! The commands live in [`cli`], one file each; this file parses the command line, runs the
//! command and prints its output and its error.

use std::io::Write as _;
use std::process::ExitCode;

use clap::Parser as _;

mod cli;

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    let mut out = String::new();
    let result = cli::run(args, &mut out);
    // The output is written once, at the end; a closed pipe (`alpha … | head`) is not an error.
    match std::io::stdout().lock().write_all(out.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            eprintln!("error: cannot write the output: {e}");
            return ExitCode::FAILURE;
        }
        _ => {}
    }
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
