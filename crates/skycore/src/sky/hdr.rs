//! A measured sky: the luminance distribution of a high-dynamic-range image (OpenEXR).
//!
//! Written `hdr:PATH.exr[,map=equirect|fisheye][,scale=S][,rotate=DEG]`.
//!
//! * **Pixels** are linear Rec. 709 / sRGB RGB; the luminance of a pixel is
//!   `scale (0.2126 R + 0.7152 G + 0.0722 B)` cd/m^2. The default `scale = 1` reads values
//!   already in cd/m^2; a Radiance-style image in W sr^-1 m^-2 takes `scale=179`; a camera
//!   image takes the factor of a luminance-meter reading.
//! * **Equirectangular** (the default for a 2:1 image; 4:1 holds the upper hemisphere only):
//!   column `x` looks at azimuth `360 (x + 0.5) / W` degrees clockwise from north (the left
//!   edge is north, a quarter across is east), row 0 is the zenith, the middle row the horizon.
//! * **Angular fisheye** (the default for a square image): equidistant, looking up, zenith at
//!   the centre, horizon on the inscribed circle; north at the top and east on the **left**
//!   (the sky as seen from below, as all-sky cameras record it).
//! * **rotate=DEG** turns the image clockwise: the image's north then points to azimuth DEG.
//! * Below the horizon the sky is 0, as every sky in this crate (the scene's ground takes
//!   that part); a full-sphere image's lower half is only drawn, where a view ray leaves the
//!   model below the horizon ([`HdrSky::below`]). Sampling is bilinear between pixel centres.

use std::f64::consts::{FRAC_PI_2, PI, TAU};
use std::path::Path;
use std::sync::Arc;

use glam::DVec3;

use crate::frame::{EAST, NORTH};
use crate::{Error, Result};

/// Largest image side accepted (pixels).
pub const MAX_SIDE: usize = 16_384;

/// How an image covers the sky.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mapping {
    /// Full sphere (2:1) or upper hemisphere (4:1).
    Equirect,
    /// Angular (equidistant) fisheye of the upper hemisphere, north up, east left.
    Fisheye,
}

/// A sky from an HDR image.
#[derive(Clone, Debug)]
pub struct HdrSky {
    /// The file, as given.
    pub path: String,
    pub width: usize,
    pub height: usize,
    pub mapping: Mapping,
    pub scale: f64,
    /// Radians clockwise.
    pub rotate: f64,
    rgb: Arc<Vec<[f32; 3]>>,
}

impl PartialEq for HdrSky {
    fn eq(&self, o: &Self) -> bool {
        self.path == o.path
            && self.mapping == o.mapping
            && self.scale == o.scale
            && self.rotate == o.rotate
            && Arc::ptr_eq(&self.rgb, &o.rgb)
    }
}

impl HdrSky {
    /// Parses `PATH[,map=..][,scale=..][,rotate=..]` (after `hdr:`) and reads the image.
    pub fn open(spec: &str) -> Result<Self> {
        let mut parts: Vec<&str> = spec.split(',').collect();
        let mut mapping = None;
        let mut scale = 1.0;
        let mut rotate = 0.0;
        while parts.len() > 1 && parts[parts.len() - 1].contains('=') {
            let opt = parts.pop().unwrap_or_default();
            let (k, v) = opt.split_once('=').unwrap_or((opt, ""));
            let bad = || {
                Error::Sky(format!(
                    "sky 'hdr:{spec}': option '{opt}' is invalid (map=equirect|fisheye, scale=S > 0, rotate=DEG)"
                ))
            };
            match k.trim() {
                "map" => {
                    mapping = Some(match v.trim() {
                        "equirect" | "equirectangular" | "latlong" => Mapping::Equirect,
                        "fisheye" | "angular" => Mapping::Fisheye,
                        _ => return Err(bad()),
                    })
                }
                "scale" => {
                    scale = v.trim().parse::<f64>().map_err(|_| bad())?;
                    if !(scale.is_finite() && scale > 0.0 && scale <= 1e9) {
                        return Err(bad());
                    }
                }
                "rotate" => {
                    let d = v.trim().parse::<f64>().map_err(|_| bad())?;
                    if !(d.is_finite() && d.abs() <= 1e6) {
                        return Err(bad());
                    }
                    rotate = d.to_radians();
                }
                _ => return Err(bad()),
            }
        }
        let path = parts.join(",");
        let (width, height, rgb) = read_rgb(Path::new(&path))?;
        Self::from_pixels(path, width, height, rgb, mapping, scale, rotate)
    }

    /// A sky from linear RGB pixels (row 0 first); `mapping` `None` picks by aspect ratio.
    pub fn from_pixels(
        path: String,
        width: usize,
        height: usize,
        rgb: Vec<[f32; 3]>,
        mapping: Option<Mapping>,
        scale: f64,
        rotate: f64,
    ) -> Result<Self> {
        let name = || format!("sky image '{path}'");
        if rgb.len() != width * height || width < 2 || height < 2 {
            return Err(Error::Sky(format!(
                "{}: {width}x{height} is too small (at least 2x2)",
                name()
            )));
        }
        let mapping = match mapping {
            Some(m) => m,
            None if width == height => Mapping::Fisheye,
            None if width == 2 * height || width == 4 * height => Mapping::Equirect,
            None => {
                return Err(Error::Sky(format!(
                    "{}: {width}x{height} is neither 2:1 or 4:1 (equirectangular) nor square (fisheye); give map=equirect or map=fisheye",
                    name()
                )));
            }
        };
        if let Some(i) = rgb.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
            return Err(Error::Sky(format!(
                "{}: pixel ({}, {}) is not finite",
                name(),
                i % width,
                i / width
            )));
        }
        let rgb = rgb.into_iter().map(|p| p.map(|c| c.max(0.0))).collect();
        Ok(Self {
            path,
            width,
            height,
            mapping,
            scale,
            rotate,
            rgb: Arc::new(rgb),
        })
    }

    /// Linear sRGB (cd/m^2 after `scale`) along a unit world direction; 0 below the horizon.
    pub fn rgb(&self, dir: DVec3) -> [f64; 3] {
        if dir.y <= 0.0 {
            return [0.0; 3];
        }
        self.sample(dir)
    }

    /// Whether the image covers the whole sphere (a 2:1 equirectangular map): its lower half
    /// is what the camera saw below the horizon.
    pub fn has_lower_half(&self) -> bool {
        self.mapping == Mapping::Equirect && self.width != 4 * self.height
    }

    /// The image's lower half along a unit world direction below the horizon (cd/m^2 after
    /// `scale`), when it has one ([`HdrSky::has_lower_half`]): the picture's ground beyond
    /// the model ([`crate::pipeline::light::Backdrop`]), never light on the model.
    pub fn below(&self, dir: DVec3) -> Option<[f64; 3]> {
        (self.has_lower_half() && dir.y < 0.0).then(|| self.sample(dir))
    }

    /// The bilinear sample of the image along `dir` (any direction its mapping covers).
    fn sample(&self, dir: DVec3) -> [f64; 3] {
        let az = (dir.dot(EAST).atan2(dir.dot(NORTH)) - self.rotate).rem_euclid(TAU);
        let zen = dir.y.clamp(-1.0, 1.0).acos();
        let (w, h) = (self.width as f64, self.height as f64);
        let (u, v, wrap) = match self.mapping {
            Mapping::Equirect => {
                let span = if self.width == 4 * self.height {
                    FRAC_PI_2
                } else {
                    PI
                };
                (az / TAU * w - 0.5, zen / span * h - 0.5, true)
            }
            Mapping::Fisheye => {
                let r = zen / FRAC_PI_2 * 0.5 * w.min(h);
                (
                    0.5 * w - r * az.sin() - 0.5,
                    0.5 * h - r * az.cos() - 0.5,
                    false,
                )
            }
        };
        let px = |x: i64, y: i64| {
            let x = if wrap {
                x.rem_euclid(self.width as i64)
            } else {
                x.clamp(0, self.width as i64 - 1)
            } as usize;
            let y = y.clamp(0, self.height as i64 - 1) as usize;
            self.rgb[y * self.width + x]
        };
        let (x0, y0) = (u.floor(), v.floor());
        let (fx, fy) = (u - x0, v - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let mut out = [0.0; 3];
        for (dx, dy, f) in [
            (0, 0, (1.0 - fx) * (1.0 - fy)),
            (1, 0, fx * (1.0 - fy)),
            (0, 1, (1.0 - fx) * fy),
            (1, 1, fx * fy),
        ] {
            let p = px(x0 + dx, y0 + dy);
            for c in 0..3 {
                out[c] += f * p[c] as f64;
            }
        }
        out.map(|c| c * self.scale)
    }

    /// Luminance (cd/m^2) along a unit world direction.
    #[inline]
    pub fn luminance(&self, dir: DVec3) -> f64 {
        let [r, g, b] = self.rgb(dir);
        0.2126 * r + 0.7152 * g + 0.0722 * b
    }
}

/// Reads the RGB of an EXR's first RGBA layer, refusing absurd sizes before allocating.
fn read_rgb(path: &Path) -> Result<(usize, usize, Vec<[f32; 3]>)> {
    let name = || format!("sky image '{}'", path.display());
    if !path.is_file() {
        return Err(Error::Sky(format!("{}: no such file", name())));
    }
    type Px = (usize, usize, Vec<[f32; 3]>);
    let img = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |res, _| {
            let (w, h) = (res.width(), res.height());
            let ok = w <= MAX_SIDE && h <= MAX_SIDE;
            (
                w,
                h,
                if ok {
                    vec![[0f32; 3]; w * h]
                } else {
                    Vec::new()
                },
            )
        },
        |px: &mut Px, pos, (r, g, b, _a): (f32, f32, f32, f32)| {
            let i = pos.y() * px.0 + pos.x();
            if let Some(p) = px.2.get_mut(i) {
                *p = [r, g, b];
            }
        },
    )
    .map_err(|e| Error::Sky(format!("{}: cannot read it as EXR: {e}", name())))?;
    let (w, h, rgb) = img.layer_data.channel_data.pixels;
    if w > MAX_SIDE || h > MAX_SIDE {
        return Err(Error::Sky(format!(
            "{}: {w}x{h} is larger than {MAX_SIDE} pixels a side",
            name()
        )));
    }
    Ok((w, h, rgb))
}
