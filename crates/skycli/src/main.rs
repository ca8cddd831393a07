//! `skycli`: command-line access to skylight.
//!
//! Today it evaluates the method at one calculation point (`skycli point`), next to the
//! brute-force reference, so the speed/accuracy trade of the degree N can be read off directly.
//! The scene commands (`precompute`, `render`, `reference`, `compare`, `sensors`) arrive with
//! the scene pipeline.

mod args;
mod point;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = args::Cli::parse();
    let result = match cli.command {
        args::Command::Point(a) => point::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("skycli: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
