//! Image files of relit views: EXR (linear RGBA, cd/m^2; alpha 1 on surfaces, 0 where the
//! sky shows) and PNG (tone mapped or false-colour sRGB, [`crate::display`]).
//!
//! Both are encoded in memory and written with [`super::skyb::write_atomic`] (temporary file,
//! fsync, rename): an interrupted export never leaves a half-written image under the name.
//! `skycli render` and the viewer's export call the same functions, so the same settings give
//! the same bytes.

use std::io::Cursor;
use std::path::Path;

use crate::display::{FalseColor, auto_exposure, false_color_rgb8, tone_map};
use crate::image::Image;
use crate::{Error, Result};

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
        _ => Err(Error::Image(format!(
            "output '{}': unknown image type, use a .exr or .png name",
            path.display()
        ))),
    }
}

fn write_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    super::skyb::write_atomic(path, bytes)
}

/// PNG bytes of 8-bit RGB rows.
pub fn png_bytes(width: usize, height: usize, rgb: &[[u8; 3]]) -> Result<Vec<u8>> {
    let flat: Vec<u8> = rgb.iter().flatten().copied().collect();
    let buf = image::RgbImage::from_raw(width as u32, height as u32, flat)
        .ok_or_else(|| Error::Image(format!("{width}x{height} image with {} pixels", rgb.len())))?;
    let mut out = Cursor::new(Vec::new());
    buf.write_to(&mut out, image::ImageFormat::Png)
        .map_err(|e| Error::Image(format!("cannot encode PNG: {e}")))?;
    Ok(out.into_inner())
}

/// The tone-mapped 8-bit sRGB pixels of `img` at `ev100`.
pub fn tone_mapped(img: &Image, ev100: f64) -> Vec<[u8; 3]> {
    img.rgb
        .iter()
        .map(|&[r, g, b]| [tone_map(r, ev100), tone_map(g, ev100), tone_map(b, ev100)])
        .collect()
}

/// EXR bytes of `img` (RGBA f32).
pub fn exr_bytes(img: &Image) -> Result<Vec<u8>> {
    use exr::prelude::*;
    let channels = SpecificChannels::rgba(|Vec2(x, y)| {
        let i = y * img.width + x;
        let [r, g, b] = img.rgb[i];
        (r, g, b, if img.surface[i] { 1.0f32 } else { 0.0 })
    });
    let mut out = Cursor::new(Vec::new());
    exr::prelude::Image::from_channels((img.width, img.height), channels)
        .write()
        .to_buffered(&mut out)
        .map_err(|e| crate::Error::Image(format!("cannot encode EXR: {e}")))?;
    Ok(out.into_inner())
}

/// Writes `img` as EXR or PNG (by extension); PNG at exposure `ev100` (automatic:
/// [`auto_exposure`]).
pub fn write(path: &Path, img: &Image, ev100: Option<f64>) -> Result<()> {
    let bytes = match format_of(path)? {
        Format::Exr => exr_bytes(img)?,
        Format::Png => {
            let ev = ev100.unwrap_or_else(|| auto_exposure(img));
            png_bytes(img.width, img.height, &tone_mapped(img, ev))?
        }
    };
    write_bytes(path, &bytes)
}

/// Writes the false-colour luminance picture of `img` with its legend bar as PNG.
pub fn write_false_color(path: &Path, img: &Image, scale: &FalseColor) -> Result<()> {
    if format_of(path)? != Format::Png {
        return Err(Error::Image(format!(
            "output '{}': a false-colour picture is written as .png",
            path.display()
        )));
    }
    let (w, h, px) = false_color_rgb8(img, scale);
    write_bytes(path, &png_bytes(w, h, &px)?)
}

/// Writes 8-bit RGB rows as PNG.
pub fn write_png(path: &Path, width: usize, height: usize, rgb: &[[u8; 3]]) -> Result<()> {
    write_bytes(path, &png_bytes(width, height, rgb)?)
}
