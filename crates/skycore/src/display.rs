//! Showing a linear image (cd/m^2): tone mapping to 8-bit sRGB and false-colour luminance.
//!
//! `skycli` writes PNGs with these functions and `skyviewer`'s display shader implements the
//! same formulas (`crates/skyviewer/src/shaders/display.wgsl`; a test holds them within one
//! 8-bit step of each other), so a still exported from either looks the same.
//!
//! Tone mapping: `x = L / (1.2 * 2^EV100)` (the luminance that saturates a camera at ISO 100,
//! as the photographic exposure equation gives), a Reinhard shoulder with white at `x = 4`,
//! `x (1 + x/16) / (1 + x)`, then the sRGB transfer function. The automatic exposure puts the
//! mean surface luminance at 18% grey.
//!
//! False colour: luminance on a log scale from `min` to `max` cd/m^2 through [`PALETTE`]
//! (dark blue, blue, cyan, green, yellow, orange, red, white), linear between stops.

use crate::image::Image;
use crate::{Error, Result};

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

/// The sRGB transfer function of a linear value in 0..1.
pub fn srgb_encode(x: f32) -> f32 {
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// 8-bit sRGB of a linear value (cd/m^2) at exposure `ev100`.
pub fn tone_map(l: f32, ev100: f64) -> u8 {
    let x = (l as f64 / (1.2 * 2f64.powf(ev100))).max(0.0) as f32;
    let y = x * (1.0 + x / 16.0) / (1.0 + x);
    (srgb_encode(y.min(1.0)) * 255.0).round() as u8
}

/// Stops of the false-colour scale, from `min` to `max` (8-bit sRGB).
pub const PALETTE: [[u8; 3]; 8] = [
    [0, 0, 128],
    [0, 0, 255],
    [0, 255, 255],
    [0, 255, 0],
    [255, 255, 0],
    [255, 128, 0],
    [255, 0, 0],
    [255, 255, 255],
];

/// A log-scale false-colour mapping of luminance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FalseColor {
    /// Luminance at the first stop (cd/m^2).
    pub min: f64,
    /// Luminance at the last stop (cd/m^2).
    pub max: f64,
}

impl FalseColor {
    /// A scale from `min` to `max` cd/m^2; both positive and finite, `max > min`.
    pub fn new(min: f64, max: f64) -> Result<Self> {
        if !(min.is_finite() && max.is_finite() && min > 0.0 && max > min) {
            return Err(Error::Setting(format!(
                "false-colour range {min}..{max} cd/m^2 is invalid: need 0 < min < max"
            )));
        }
        Ok(Self { min, max })
    }

    /// Parses `MIN:MAX` (cd/m^2).
    pub fn parse(s: &str) -> Result<Self> {
        let bad = || {
            Error::Setting(format!(
                "false-colour range '{s}' is invalid: expected MIN:MAX in cd/m^2, e.g. 100:100000"
            ))
        };
        let (a, b) = s.split_once(':').ok_or_else(bad)?;
        let (a, b) = (
            a.trim().parse::<f64>().map_err(|_| bad())?,
            b.trim().parse::<f64>().map_err(|_| bad())?,
        );
        Self::new(a, b)
    }

    /// Whole decades around the 1st and 99th percentiles of the surface luminance (all
    /// pixels where no surface shows): the same image always gets the same scale.
    pub fn auto(img: &Image) -> Self {
        let mut l: Vec<f32> = (0..img.rgb.len())
            .filter(|&i| img.surface[i])
            .map(|i| img.luminance(i))
            .filter(|x| x.is_finite() && *x > 0.0)
            .collect();
        if l.is_empty() {
            l = (0..img.rgb.len())
                .map(|i| img.luminance(i))
                .filter(|x| x.is_finite() && *x > 0.0)
                .collect();
        }
        if l.is_empty() {
            return Self {
                min: 1.0,
                max: 10.0,
            };
        }
        l.sort_unstable_by(f32::total_cmp);
        let at = |q: f64| l[((l.len() - 1) as f64 * q).round() as usize] as f64;
        let lo = at(0.01).log10().floor();
        let hi = at(0.99).log10().ceil().max(lo + 1.0);
        Self {
            min: 10f64.powf(lo),
            max: 10f64.powf(hi),
        }
    }

    /// Position of luminance `l` on the scale, 0..1 (clamped).
    pub fn position(&self, l: f32) -> f32 {
        let (a, b) = (self.min.log10() as f32, self.max.log10() as f32);
        let x = l.max(1e-30).log10();
        ((x - a) / (b - a)).clamp(0.0, 1.0)
    }

    /// 8-bit sRGB colour of luminance `l`.
    pub fn color(&self, l: f32) -> [u8; 3] {
        color_at(self.position(l))
    }

    /// Luminances of the labelled ticks: every decade, or 1-2-5 steps when the scale spans a
    /// single decade.
    pub fn ticks(&self) -> Vec<f64> {
        let (a, b) = (self.min.log10(), self.max.log10());
        let mut out = Vec::new();
        let mut e = a.floor() as i32;
        while (e as f64) <= b + 1e-9 {
            let mults: &[f64] = if b - a <= 1.0 + 1e-9 {
                &[1.0, 2.0, 5.0]
            } else {
                &[1.0]
            };
            for m in mults {
                let v = m * 10f64.powi(e);
                if v >= self.min * (1.0 - 1e-9) && v <= self.max * (1.0 + 1e-9) {
                    out.push(v);
                }
            }
            e += 1;
        }
        out
    }
}

/// Colour at position `t` (0..1) of [`PALETTE`].
pub fn color_at(t: f32) -> [u8; 3] {
    let s = t.clamp(0.0, 1.0) * (PALETTE.len() - 1) as f32;
    let i = (s.floor() as usize).min(PALETTE.len() - 2);
    let f = s - i as f32;
    let (p, q) = (PALETTE[i], PALETTE[i + 1]);
    std::array::from_fn(|c| (p[c] as f32 + (q[c] as f32 - p[c] as f32) * f).round() as u8)
}

/// Viridis at nine stops (matplotlib's, sampled at 0, 1/8, ..., 1): perceptually uniform and
/// readable in grey and by colour-blind readers. The scale of metric maps (`skycli annual
/// --maps`, the viewer's metric dots).
pub const VIRIDIS: [[u8; 3]; 9] = [
    [68, 1, 84],
    [71, 44, 122],
    [59, 81, 139],
    [44, 113, 142],
    [33, 144, 141],
    [39, 173, 129],
    [92, 200, 99],
    [170, 220, 50],
    [253, 231, 37],
];

/// [`VIRIDIS`] at `t` in `[0, 1]` (clamped; NaN reads as 0), linearly between the stops.
pub fn viridis(t: f64) -> [u8; 3] {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    } * 8.0;
    let i = (t.floor() as usize).min(7);
    let f = t - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    std::array::from_fn(|k| (a[k] as f64 + (b[k] as f64 - a[k] as f64) * f).round() as u8)
}

/// Height in pixels of the legend bar [`false_color_rgb8`] adds below the image.
pub const LEGEND_HEIGHT: usize = 24;

/// The false-colour picture of `img` as 8-bit RGB rows, with a legend bar of
/// [`LEGEND_HEIGHT`] rows below it: the palette from left (`min`) to right (`max`) and a black
/// tick at each of [`FalseColor::ticks`]. Returns (width, height, pixels).
pub fn false_color_rgb8(img: &Image, scale: &FalseColor) -> (usize, usize, Vec<[u8; 3]>) {
    let (w, h) = (img.width, img.height);
    let mut px: Vec<[u8; 3]> = (0..w * h).map(|i| scale.color(img.luminance(i))).collect();
    let ticks: Vec<usize> = scale
        .ticks()
        .iter()
        .map(|&v| {
            let t = scale.position(v as f32);
            ((t * (w.max(2) - 1) as f32).round() as usize).min(w - 1)
        })
        .collect();
    for y in 0..LEGEND_HEIGHT {
        for x in 0..w {
            let t = x as f32 / (w.max(2) - 1) as f32;
            let tick = y < LEGEND_HEIGHT / 3 && ticks.contains(&x);
            px.push(if y == 0 || tick {
                [0, 0, 0]
            } else {
                color_at(t)
            });
        }
    }
    (w, h + LEGEND_HEIGHT, px)
}

/// A tick value as a short label: `0.5`, `20`, `1e4`.
pub fn tick_label(v: f64) -> String {
    if (0.01..10_000.0).contains(&v) {
        let s = format!("{v:.2}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        let e = v.log10().floor();
        let m = v / 10f64.powf(e);
        if (m - 1.0).abs() < 1e-6 {
            format!("1e{e:.0}")
        } else {
            format!("{m:.0}e{e:.0}")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(l: &[f32]) -> Image {
        Image {
            width: l.len(),
            height: 1,
            rgb: l.iter().map(|&x| [x; 3]).collect(),
            surface: vec![true; l.len()],
        }
    }

    #[test]
    fn false_colour_runs_through_the_stops_on_a_log_scale() {
        let s = FalseColor::new(10.0, 1e5).unwrap();
        assert_eq!(s.color(10.0), PALETTE[0]);
        assert_eq!(s.color(1.0), PALETTE[0]);
        assert_eq!(s.color(1e5), PALETTE[7]);
        assert_eq!(s.color(1e9), PALETTE[7]);
        // Geometric middle of 10 .. 1e5: position 0.5.
        assert!((s.position(1e3) - 0.5).abs() < 1e-6);
        assert_eq!(s.ticks(), vec![10.0, 100.0, 1e3, 1e4, 1e5]);
        assert_eq!(
            FalseColor::new(100.0, 1000.0).unwrap().ticks(),
            vec![100.0, 200.0, 500.0, 1000.0]
        );
        for bad in ["", "1", "a:b", "0:10", "10:10", "-1:5", "nan:3", "1:inf"] {
            assert!(FalseColor::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn automatic_scale_spans_whole_decades_around_the_image() {
        let s = FalseColor::auto(&image(&[150.0, 900.0, 2500.0, 30_000.0]));
        assert_eq!((s.min, s.max), (100.0, 100_000.0));
        // A flat image still gets a decade.
        let s = FalseColor::auto(&image(&[100.0, 100.0]));
        assert!(s.max / s.min >= 10.0 - 1e-9);
        let s = FalseColor::auto(&image(&[0.0, f32::NAN]));
        assert!(s.max > s.min);
    }

    #[test]
    fn legend_is_drawn_below_the_image() {
        let img = image(&[10.0, 100.0, 1000.0, 1e4, 1e5, 10.0, 10.0, 10.0]);
        let s = FalseColor::new(10.0, 1e5).unwrap();
        let (w, h, px) = false_color_rgb8(&img, &s);
        assert_eq!(
            (w, h, px.len()),
            (8, 1 + LEGEND_HEIGHT, 8 * (1 + LEGEND_HEIGHT))
        );
        assert_eq!(px[4], PALETTE[7]);
        // The last legend row runs from the first stop to the last.
        let last = &px[(h - 1) * w..];
        assert_eq!(last[0], PALETTE[0]);
        assert_eq!(last[w - 1], PALETTE[7]);
        assert_eq!(tick_label(1e4), "1e4");
        assert_eq!(tick_label(0.5), "0.5");
        assert_eq!(tick_label(200.0), "200");
    }

    #[test]
    fn tone_map_is_monotone_and_saturates() {
        let ev = 10.0;
        let mut last = 0u8;
        for k in 0..200 {
            let v = tone_map(k as f32 * 100.0, ev);
            assert!(v >= last);
            last = v;
        }
        assert_eq!(tone_map(1e9, ev), 255);
        assert_eq!(tone_map(-5.0, ev), 0);
    }
}
