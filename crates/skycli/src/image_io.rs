//! Image files: writing is [`skycore::io::image`] (shared with the viewer, atomic); EXR reading
//! for `compare` lives here.

use anyhow::{Result, anyhow, bail};
use std::path::Path;

pub use skycore::io::image::{Format, format_of, write, write_false_color};

/// Writes an 8-bit RGB image as PNG (atomically, as every image write).
pub fn write_png(path: &Path, img: &image::RgbImage) -> Result<()> {
    let px: Vec<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    Ok(skycore::io::image::write_png(
        path,
        img.width() as usize,
        img.height() as usize,
        &px,
    )?)
}

/// An EXR read back: luminance per pixel and the surface mask (alpha > 0.5; all pixels when
/// the file has no alpha).
pub struct Luminance {
    pub width: usize,
    pub height: usize,
    pub y: Vec<f32>,
    pub surface: Vec<bool>,
}

impl Luminance {
    /// The image box filtered `k` x `k` (each side must divide by `k`): mean luminance, and a
    /// surface wherever at least half the sub-pixels are.
    pub fn box_filtered(&self, k: usize) -> Result<Self> {
        let (y, surface) = skycore::image::box_filter(
            self.width,
            self.height,
            k,
            |s| self.y[s] as f64,
            &self.surface,
        )?;
        Ok(Self {
            width: self.width / k,
            height: self.height / k,
            y: y.into_iter().map(|v| v as f32).collect(),
            surface,
        })
    }
}

/// Width, height and RGBA pixels of an EXR being read.
type Rgba = (usize, usize, Vec<(f32, f32, f32, f32)>);

/// Reads the first RGBA layer of an EXR file.
pub fn read_exr(path: &Path) -> Result<Luminance> {
    if !path.is_file() {
        bail!("image '{}': no such file", path.display());
    }
    let img = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |res, _| {
            (
                res.width(),
                res.height(),
                vec![(0f32, 0f32, 0f32, 1f32); res.width() * res.height()],
            )
        },
        |px: &mut Rgba, pos, (r, g, b, a): (f32, f32, f32, f32)| {
            let w = px.0;
            px.2[pos.y() * w + pos.x()] = (r, g, b, a);
        },
    )
    .map_err(|e| anyhow!("image '{}': cannot read it as EXR: {e}", path.display()))?;
    let (width, height, px) = img.layer_data.channel_data.pixels;
    Ok(Luminance {
        width,
        height,
        y: px
            .iter()
            .map(|&(r, g, b, _)| 0.2126 * r + 0.7152 * g + 0.0722 * b)
            .collect(),
        surface: px.iter().map(|p| p.3 > 0.5).collect(),
    })
}
