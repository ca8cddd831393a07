//! Image files: EXR (linear RGBA, cd/m^2; alpha 1 on surfaces, 0 where the sky shows) and PNG
//! (tone mapped sRGB), both written atomically; EXR reading for `compare`.
//!
//! PNG tone mapping: `x = L / (1.2 * 2^EV100)` (the luminance that saturates a camera at
//! ISO 100, as the photographic exposure equation gives), a Reinhard shoulder with white at
//! `x = 4`, `x (1 + x/16) / (1 + x)`, then the sRGB transfer function. The automatic exposure
//! puts the mean surface luminance at 18% grey.

use anyhow::{Context, Result, anyhow, bail};
use skycore::io::skyb::temp_sibling;
use skycore::pipeline::relight::Image;
use std::fs;
use std::path::Path;

/// Output format by extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Exr,
    Png,
}

/// The format of an output path, or an error naming it.
pub fn format_of(path: &Path) -> Result<Format> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("exr") => Ok(Format::Exr),
        Some("png") => Ok(Format::Png),
        _ => bail!(
            "output '{}': unknown image type, use a .exr or .png name",
            path.display()
        ),
    }
}

/// EV100 that puts the mean surface luminance at 18% grey (sky pixels when there is no
/// surface).
pub fn auto_exposure(img: &Image) -> f64 {
    let (mut sum, mut n) = (0.0f64, 0usize);
    for i in 0..img.rgb.len() {
        if img.surface[i] {
            sum += img.luminance(i) as f64;
            n += 1;
        }
    }
    if n == 0 {
        sum = (0..img.rgb.len()).map(|i| img.luminance(i) as f64).sum();
        n = img.rgb.len().max(1);
    }
    let mean = (sum / n as f64).max(1e-6);
    (mean / (0.18 * 1.2)).log2()
}

fn srgb_encode(x: f32) -> f32 {
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// 8-bit sRGB of a linear value at exposure `ev100`.
pub fn tone_map(l: f32, ev100: f64) -> u8 {
    let x = (l as f64 / (1.2 * 2f64.powf(ev100))).max(0.0) as f32;
    let y = x * (1.0 + x / 16.0) / (1.0 + x);
    (srgb_encode(y.min(1.0)) * 255.0).round() as u8
}

/// Runs `write` on a temporary sibling of `path`, then renames it over `path`; on failure the
/// temporary file is removed and `path` is untouched.
fn via_temp(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let tmp = temp_sibling(path);
    let result = write(&tmp).and_then(|()| fs::rename(&tmp, path).map_err(|e| anyhow!("{e}")));
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Writes an 8-bit RGB image as PNG through a temporary file.
pub fn write_png(path: &Path, img: &image::RgbImage) -> Result<()> {
    via_temp(path, |tmp| {
        img.save_with_format(tmp, image::ImageFormat::Png)
            .map_err(|e| anyhow!("{e}"))
    })
}

/// Writes `img` as EXR or PNG (by extension) through a temporary file.
pub fn write(path: &Path, img: &Image, exposure: Option<f64>) -> Result<()> {
    let result = match format_of(path)? {
        Format::Exr => via_temp(path, |tmp| {
            exr::prelude::write_rgba_file(tmp, img.width, img.height, |x, y| {
                let i = y * img.width + x;
                let [r, g, b] = img.rgb[i];
                (r, g, b, if img.surface[i] { 1.0f32 } else { 0.0 })
            })
            .map_err(|e| anyhow!("{e}"))
        }),
        Format::Png => {
            let ev = exposure.unwrap_or_else(|| auto_exposure(img));
            let buf = image::RgbImage::from_fn(img.width as u32, img.height as u32, |x, y| {
                let [r, g, b] = img.rgb[y as usize * img.width + x as usize];
                image::Rgb([tone_map(r, ev), tone_map(g, ev), tone_map(b, ev)])
            });
            write_png(path, &buf)
        }
    };
    result.with_context(|| format!("cannot write '{}'", path.display()))
}

/// An EXR read back: luminance per pixel and the surface mask (alpha > 0.5; all pixels when
/// the file has no alpha).
pub struct Luminance {
    pub width: usize,
    pub height: usize,
    pub y: Vec<f32>,
    pub surface: Vec<bool>,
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
