//! `skycli`: command-line access to skylight.
//!
//! * `point`: the method at one calculation point next to the brute-force reference, so the
//!   speed/accuracy trade of the degree N can be read off directly;
//! * `precompute` -> `render`: a view of a glTF scene to a basis file, then relit stills;
//! * `reference`, `compare`: the brute-force image and the error of one image against another;
//! * `sensors`: illuminance at points;
//! * `make-demo`: the bundled demo scene from its generator.

// The doc comments of `args` are clap's --help text (`[:SLOPE]` means optional), not rustdoc.
#![allow(rustdoc::broken_intra_doc_links)]

mod annual;
mod args;
mod bench;
mod commands;
mod demo;
mod image_io;
mod job;
mod plan;
mod point;
mod timelapse;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    skycore::memory::keep_freed_memory();
    // Flag errors are one line too (clap's own message, without its usage block).
    let cli = match args::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if e.use_stderr() => {
            let text = e.to_string();
            let first = text.lines().next().unwrap_or("invalid arguments");
            eprintln!(
                "skycli: error: {} (see --help)",
                first.trim_start_matches("error: ").trim()
            );
            return ExitCode::FAILURE;
        }
        Err(e) => e.exit(),
    };
    let result = match cli.command {
        args::Command::Point(a) => point::run(a),
        args::Command::Precompute(a) => commands::precompute_cmd(a),
        args::Command::Quantize(a) => commands::quantize_cmd(a),
        args::Command::Render(a) => commands::render_cmd(a),
        args::Command::Timelapse(a) => crate::timelapse::run(a),
        args::Command::Reference(a) => commands::reference_cmd(a),
        args::Command::Compare(a) => commands::compare_cmd(a),
        args::Command::Sensors(a) => commands::sensors_cmd(a),
        args::Command::Annual(a) => annual::run(a),
        args::Command::MakeDemo(a) => demo::run(&a.output),
        args::Command::Sun(a) => commands::sun_cmd(a),
        args::Command::Bench(a) => bench::bench_cmd(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("skycli: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
