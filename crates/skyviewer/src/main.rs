//! `skyviewer`: the interactive viewer (egui + wgpu, GPU relighting by compute shader).
//!
//! Not built yet: it depends on the scene pipeline and the vector-quantised basis files. Until
//! then this binary says so and exits with status 2, so scripts never mistake it for a viewer.

use std::process::ExitCode;

fn main() -> ExitCode {
    eprintln!(
        "skyviewer: the interactive viewer is not built yet (it needs the scene pipeline and basis files).\n\
         Use `skycli point --help` to evaluate the method at a point today."
    );
    ExitCode::from(2)
}
