//! `skyviewer`: the interactive viewer. A basis is precomputed once per view in the
//! background ([`job`]); every slider move recomputes only the weight table and the direct
//! sun on the CPU ([`worker`]) and relights every pixel in a compute shader ([`gpu`]), or on
//! the CPU when no adapter can ([`skycore::pipeline::relight::Relighter::combine`]). [`app`]
//! is the egui user interface; [`settings`] maps its controls to the library's lighting and
//! to the equivalent `skycli render` command.

pub mod app;
pub mod bench;
pub mod gpu;
pub mod job;
pub mod settings;
pub mod worker;

use std::path::Path;

use anyhow::Result;
use skycore::image::Image;
use skycore::io::image::{Format, format_of};
use skycore::view::View;

use crate::settings::Settings;

/// Writes `img` as `skycli render` with [`Settings::render_args`] would: EXR linear, PNG tone
/// mapped at the settings' exposure, or the false-colour PNG with its legend.
pub fn export(path: &Path, img: &Image, settings: &Settings) -> Result<()> {
    match (format_of(path)?, settings.false_color(img)) {
        (Format::Png, Some(scale)) => skycore::io::image::write_false_color(path, img, &scale)?,
        _ => skycore::io::image::write(path, img, settings.ev100(img))?,
    }
    Ok(())
}

/// Relights `view` under `settings` on the CPU and writes it to `path` (PNG or EXR by
/// extension); returns the `skycli render` command that writes the same file. EXR is linear:
/// the display settings do not apply to it.
pub fn export_view(view: &View, settings: &Settings, path: &Path) -> Result<String> {
    let mut s = settings.clone();
    if format_of(path)? == Format::Exr {
        s.view = settings::Presentation::Picture(settings::Exposure::Auto);
    }
    // The bounces the view can give (a coarse stage prepares none).
    s.bounces = s.bounces.min(view.bounces_prepared());
    let shadings = s.shadings(&view.scene);
    let relighter = view.relighter(&shadings)?;
    let (img, _) = view.relight(&relighter, &s.lighting()?, &shadings, s.bounces)?;
    export(path, &img, &s)?;
    let mut cmd = vec![
        "skycli".to_string(),
        "render".into(),
        view.path.display().to_string(),
    ];
    cmd.extend(s.render_args(&view.scene));
    cmd.push("-o".into());
    cmd.push(path.display().to_string());
    Ok(cmd.join(" "))
}
