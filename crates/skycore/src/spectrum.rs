//! Spectra and colour: tabulated data, the spectral sampling of a render, and the projection
//! of spectral radiance to linear sRGB in cd/m^2.
//!
//! ## Data (`crates/skycore/data/spectral_tables.csv`, 360..830 nm at 5 nm)
//!
//! | column | source |
//! |---|---|
//! | CIE 1931 2° colour matching functions (`ybar` = photopic V(λ)) | CIE 015 |
//! | CIE illuminant D65, relative | CIE 015 |
//! | extraterrestrial solar spectral irradiance at 1 AU, W m^-2 nm^-1 | ASTM G173-03 |
//! | ASTM G173 direct + circumsolar, AM1.5 (validation only) | ASTM G173-03 |
//! | ozone absorption coefficient, (atm-cm)^-1 | Bird and Riordan 1986 (SPCTRAL2) |
//!
//! ## From spectral radiance to a pixel
//!
//! A render samples the visible range at `K` wavelengths ([`Sampling`]). A spectral radiance
//! `L(λ)` (W m^-2 sr^-1 nm^-1) becomes CIE XYZ by `X = 683 Σ_k xbar(λ_k) L(λ_k) Δλ_k`
//! (trapezoid rule on equally spaced nodes over 380..780 nm), then linear sRGB by the sRGB
//! matrix (IEC 61966-2-1). Photometric luminance is `Y` (683 lm/W at 555 nm): a pixel's
//! `0.2126 R + 0.7152 G + 0.0722 B` is its luminance in cd/m^2.
//!
//! **White balance.** The sampled projection is corrected by one factor per channel so that
//! a D65 spectrum maps exactly to `R = G = B = Y_D65`, with `Y_D65` its luminance from the
//! full 5 nm table. sRGB's white is D65, so the achromatic skies (CIE, overcast, uniform,
//! which define luminance only and are given D65's spectrum) render grey at every `K`, and
//! their luminance is exact whatever the sampling; the sampling error then lives only in the
//! colours of spectral skies and materials (`docs/colour.md` measures it).
//!
//! **Seed mode** ([`Sampling::seed`]): three wavelengths 675, 520 and 460 nm used directly as
//! R, G and B (the seed paper's and Klassen's choice), each scaled so that D65 is white.

use std::sync::OnceLock;

use crate::{Error, Result};

/// Luminous efficacy of radiation at 555 nm (lm/W).
pub const LUMINOUS_EFFICACY: f64 = 683.0;
/// Visible range sampled by [`Sampling::uniform`] (nm).
pub const VISIBLE: (f64, f64) = (380.0, 780.0);
/// Largest `K` of a uniform sampling (5 nm steps, the data's own resolution).
pub const MAX_SAMPLES: usize = 81;
/// Default `K` (25 nm steps; `docs/colour.md` measures the choice against `K = 81`).
pub const DEFAULT_SAMPLES: usize = 17;
/// The seed's wavelengths for R, G, B (nm).
pub const SEED_WAVELENGTHS: [f64; 3] = [675.0, 520.0, 460.0];

/// XYZ to linear sRGB (IEC 61966-2-1).
const XYZ_TO_SRGB: [[f64; 3]; 3] = [
    [3.2406, -1.5372, -0.4986],
    [-0.9689, 1.8758, 0.0415],
    [0.0557, -0.2040, 1.0570],
];

/// The tabulated spectra, 5 nm steps from [`Tables::START`].
#[derive(Debug)]
pub struct Tables {
    pub xbar: Vec<f64>,
    pub ybar: Vec<f64>,
    pub zbar: Vec<f64>,
    pub d65: Vec<f64>,
    /// W m^-2 nm^-1 at 1 AU.
    pub extraterrestrial: Vec<f64>,
    /// W m^-2 nm^-1, ASTM G173 direct + circumsolar (AM1.5, validation).
    pub direct_am15: Vec<f64>,
    /// (atm-cm)^-1.
    pub ozone: Vec<f64>,
}

impl Tables {
    pub const START: f64 = 360.0;
    pub const STEP: f64 = 5.0;

    /// The tables (parsed once from the embedded CSV).
    pub fn get() -> &'static Tables {
        static T: OnceLock<Tables> = OnceLock::new();
        T.get_or_init(|| {
            Self::parse(include_str!("../data/spectral_tables.csv"))
                .expect("the embedded spectral table parses")
        })
    }

    fn parse(csv: &str) -> std::result::Result<Tables, String> {
        let mut cols: Vec<Vec<f64>> = vec![Vec::new(); 9];
        for (i, line) in csv.lines().enumerate().skip(1) {
            let v: Vec<f64> = line
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<std::result::Result<_, _>>()
                .map_err(|e| format!("line {}: {e}", i + 1))?;
            if v.len() != 9 || (v[0] - (Self::START + Self::STEP * (i - 1) as f64)).abs() > 1e-9 {
                return Err(format!("line {}: unexpected row", i + 1));
            }
            for (c, x) in cols.iter_mut().zip(v) {
                c.push(x);
            }
        }
        let mut it = cols.into_iter().skip(1);
        let mut next = || it.next().unwrap_or_default();
        Ok(Tables {
            xbar: next(),
            ybar: next(),
            zbar: next(),
            d65: next(),
            extraterrestrial: next(),
            direct_am15: {
                let _global = next();
                next()
            },
            ozone: next(),
        })
    }

    /// Linear interpolation of a column at `lambda` (nm), held constant outside the table.
    pub fn at(col: &[f64], lambda: f64) -> f64 {
        let x = ((lambda - Self::START) / Self::STEP).clamp(0.0, (col.len() - 1) as f64);
        let i = (x.floor() as usize).min(col.len() - 2);
        let f = x - i as f64;
        col[i] * (1.0 - f) + col[i + 1] * f
    }

    /// Luminance-style integral `683 ∫ ybar S dλ` of a spectrum given as a function, on the
    /// full 5 nm table over 360..830 nm.
    pub fn photometric(&self, s: impl Fn(f64) -> f64) -> f64 {
        self.ybar
            .iter()
            .enumerate()
            .map(|(i, y)| y * s(Self::START + Self::STEP * i as f64))
            .sum::<f64>()
            * Self::STEP
            * LUMINOUS_EFFICACY
    }

    /// CIE XYZ (`683 ∫ cmf S dλ`) of a spectrum on the full 5 nm table.
    pub fn xyz(&self, s: impl Fn(f64) -> f64) -> [f64; 3] {
        let mut out = [0.0; 3];
        for i in 0..self.ybar.len() {
            let v = s(Self::START + Self::STEP * i as f64);
            out[0] += self.xbar[i] * v;
            out[1] += self.ybar[i] * v;
            out[2] += self.zbar[i] * v;
        }
        out.map(|x| x * Self::STEP * LUMINOUS_EFFICACY)
    }
}

/// CIE 1931 chromaticity `(x, y)` of XYZ.
pub fn chromaticity(xyz: [f64; 3]) -> (f64, f64) {
    let s = xyz[0] + xyz[1] + xyz[2];
    (xyz[0] / s, xyz[1] / s)
}

/// Correlated colour temperature (K) from chromaticity, McCamy 1992 (good to a few kelvin
/// over 2,000..12,500 K).
pub fn cct_mccamy(x: f64, y: f64) -> f64 {
    let n = (x - 0.3320) / (0.1858 - y);
    449.0 * n.powi(3) + 3525.0 * n * n + 6823.3 * n + 5520.33
}

/// XYZ of linear sRGB (the inverse of the sRGB matrix).
pub fn srgb_to_xyz(rgb: [f64; 3]) -> [f64; 3] {
    const M: [[f64; 3]; 3] = [
        [0.4124, 0.3576, 0.1805],
        [0.2126, 0.7152, 0.0722],
        [0.0193, 0.1192, 0.9505],
    ];
    M.map(|r| r[0] * rgb[0] + r[1] * rgb[1] + r[2] * rgb[2])
}

/// How a render samples wavelength.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SamplingMode {
    /// The seed's three wavelengths as R, G, B.
    Seed,
    /// `K` equally spaced nodes over 380..780 nm, trapezoid rule (3..=81).
    Uniform(usize),
}

impl SamplingMode {
    /// Parses `seed` or a sample count `K` (3..=81).
    pub fn parse(s: &str) -> Result<Self> {
        let t = s.trim().to_ascii_lowercase();
        if t == "seed" || t == "rgb" {
            return Ok(Self::Seed);
        }
        match t.parse::<usize>() {
            Ok(k) if (3..=MAX_SAMPLES).contains(&k) => Ok(Self::Uniform(k)),
            _ => Err(Error::Setting(format!(
                "spectral samples '{s}' is invalid: give 'seed' (675/520/460 nm as R, G, B) or a count from 3 to {MAX_SAMPLES}"
            ))),
        }
    }
}

impl std::fmt::Display for SamplingMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Seed => write!(f, "seed"),
            Self::Uniform(k) => write!(f, "{k}"),
        }
    }
}

impl Default for SamplingMode {
    fn default() -> Self {
        Self::Uniform(DEFAULT_SAMPLES)
    }
}

/// The wavelengths of a render and their projection to linear sRGB (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Sampling {
    pub mode: SamplingMode,
    /// nm.
    pub lambdas: Vec<f64>,
    /// Linear sRGB (cd/m^2) per unit spectral radiance (W m^-2 sr^-1 nm^-1) at each sample,
    /// quadrature weight and white balance included.
    pub to_rgb: Vec<[f64; 3]>,
    /// Luminance per unit spectral radiance at each sample (`0.2126 R + 0.7152 G + 0.0722 B`).
    pub to_y: Vec<f64>,
    /// D65 at the samples, scaled to luminance 1 (`to_rgb · white = (1, 1, 1)`): the spectrum
    /// of the achromatic skies and of a sun without a spectrum.
    pub white: Vec<f64>,
    /// Spectra `b_j` at the samples with `to_rgb · b_j = e_j`: linear sRGB to spectrum, for
    /// RGB skies (HDR images) lighting spectral materials (smooth D65-weighted bands).
    pub basis: Vec<[f64; 3]>,
}

impl Sampling {
    pub fn new(mode: SamplingMode) -> Result<Self> {
        match mode {
            SamplingMode::Seed => Ok(Self::seed()),
            SamplingMode::Uniform(k) => Self::uniform(k),
        }
    }

    /// `K` equally spaced nodes over 380..780 nm (3..=81).
    pub fn uniform(k: usize) -> Result<Self> {
        if !(3..=MAX_SAMPLES).contains(&k) {
            return Err(Error::Setting(format!(
                "spectral samples {k} is invalid: from 3 to {MAX_SAMPLES}"
            )));
        }
        let t = Tables::get();
        let (a, b) = VISIBLE;
        let step = (b - a) / (k - 1) as f64;
        let lambdas: Vec<f64> = (0..k).map(|i| a + step * i as f64).collect();
        let raw: Vec<[f64; 3]> = lambdas
            .iter()
            .enumerate()
            .map(|(i, &l)| {
                let w = if i == 0 || i == k - 1 { 0.5 } else { 1.0 } * step;
                let xyz = [
                    Tables::at(&t.xbar, l),
                    Tables::at(&t.ybar, l),
                    Tables::at(&t.zbar, l),
                ]
                .map(|c| c * w * LUMINOUS_EFFICACY);
                XYZ_TO_SRGB.map(|r| r[0] * xyz[0] + r[1] * xyz[1] + r[2] * xyz[2])
            })
            .collect();
        Ok(Self::balanced(SamplingMode::Uniform(k), lambdas, raw))
    }

    /// The seed's three wavelengths as R, G, B.
    pub fn seed() -> Self {
        let lambdas = SEED_WAVELENGTHS.to_vec();
        let raw = (0..3)
            .map(|c| {
                let mut r = [0.0; 3];
                r[c] = 1.0;
                r
            })
            .collect();
        Self::balanced(SamplingMode::Seed, lambdas, raw)
    }

    /// Scales each channel so that D65 maps to `(Y_D65, Y_D65, Y_D65)`.
    fn balanced(mode: SamplingMode, lambdas: Vec<f64>, mut to_rgb: Vec<[f64; 3]>) -> Self {
        let t = Tables::get();
        let y_ref = t.photometric(|l| Tables::at(&t.d65, l));
        let d: Vec<f64> = lambdas.iter().map(|&l| Tables::at(&t.d65, l)).collect();
        let mut sum = [0.0; 3];
        for (r, dk) in to_rgb.iter().zip(&d) {
            for c in 0..3 {
                sum[c] += r[c] * dk;
            }
        }
        for r in &mut to_rgb {
            for c in 0..3 {
                r[c] *= y_ref / sum[c];
            }
        }
        let to_y = to_rgb
            .iter()
            .map(|r| 0.2126 * r[0] + 0.7152 * r[1] + 0.0722 * r[2])
            .collect();
        let white: Vec<f64> = d.iter().map(|x| x / y_ref).collect();
        // Smooth bands times D65, mixed so each maps to one primary.
        let centres = [610.0, 545.0, 460.0];
        let bands: Vec<[f64; 3]> = lambdas
            .iter()
            .zip(&white)
            .map(|(&l, w)| centres.map(|c: f64| w * (-((l - c) / 45.0).powi(2)).exp()))
            .collect();
        let mut m = [[0.0; 3]; 3]; // m[c][j] = to_rgb_c · band_j
        for (r, b) in to_rgb.iter().zip(&bands) {
            for c in 0..3 {
                for j in 0..3 {
                    m[c][j] += r[c] * b[j];
                }
            }
        }
        let inv = invert3(m);
        let basis = bands
            .iter()
            .map(|b| {
                let mut o = [0.0; 3];
                for (j, oj) in o.iter_mut().enumerate() {
                    *oj = (0..3).map(|i| b[i] * inv[i][j]).sum();
                }
                o
            })
            .collect();
        Self {
            mode,
            lambdas,
            to_rgb,
            to_y,
            white,
            basis,
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.lambdas.len()
    }

    pub fn is_empty(&self) -> bool {
        self.lambdas.is_empty()
    }

    /// Linear sRGB (cd/m^2) of spectral radiance samples.
    pub fn rgb(&self, samples: &[f64]) -> [f64; 3] {
        let mut o = [0.0; 3];
        for (r, s) in self.to_rgb.iter().zip(samples) {
            for c in 0..3 {
                o[c] += r[c] * s;
            }
        }
        o
    }

    /// Luminance (cd/m^2) of spectral radiance samples.
    pub fn luminance(&self, samples: &[f64]) -> f64 {
        self.to_y.iter().zip(samples).map(|(a, b)| a * b).sum()
    }

    /// Spectral samples of a linear sRGB colour (through [`Sampling::basis`]).
    pub fn from_rgb(&self, rgb: [f64; 3], out: &mut [f64]) {
        for (o, b) in out.iter_mut().zip(&self.basis) {
            *o = b[0] * rgb[0] + b[1] * rgb[1] + b[2] * rgb[2];
        }
    }
}

/// Inverse of a 3x3 matrix (the band mix is well conditioned by construction).
fn invert3(m: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            let (a, b) = ((j + 1) % 3, (j + 2) % 3);
            let (c, d) = ((i + 1) % 3, (i + 2) % 3);
            (m[a][c] * m[b][d] - m[a][d] * m[b][c]) / det
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_parse_and_match_published_integrals() {
        let t = Tables::get();
        assert_eq!(t.ybar.len(), 95);
        // V(555) = 1 (peak of the photopic curve).
        assert!((Tables::at(&t.ybar, 555.0) - 1.0).abs() < 2e-3);
        // ∫ ybar dλ = 106.86 nm (CIE 1931, 5 nm table).
        let s: f64 = t.ybar.iter().sum::<f64>() * 5.0;
        assert!((s - 106.86).abs() < 0.1, "{s}");
        // D65 chromaticity (0.3127, 0.3290).
        let (x, y) = chromaticity(t.xyz(|l| Tables::at(&t.d65, l)));
        assert!(
            (x - 0.3127).abs() < 2e-4 && (y - 0.3290).abs() < 2e-4,
            "{x} {y}"
        );
        assert!((cct_mccamy(x, y) - 6504.0).abs() < 15.0);
    }

    #[test]
    fn every_sampling_maps_d65_to_white_and_inverts_its_basis() {
        let mut modes: Vec<SamplingMode> = (3..=MAX_SAMPLES).map(SamplingMode::Uniform).collect();
        modes.push(SamplingMode::Seed);
        for mode in modes {
            let s = Sampling::new(mode).unwrap();
            let w = s.rgb(&s.white);
            for c in w {
                assert!((c - 1.0).abs() < 1e-12, "{mode} {w:?}");
            }
            assert!((s.luminance(&s.white) - 1.0).abs() < 1e-12);
            for j in 0..3 {
                let b: Vec<f64> = s.basis.iter().map(|b| b[j]).collect();
                let rgb = s.rgb(&b);
                for (c, v) in rgb.iter().enumerate() {
                    let want = if c == j { 1.0 } else { 0.0 };
                    assert!((v - want).abs() < 1e-5, "{mode} {j} {rgb:?}");
                }
            }
        }
    }

    #[test]
    fn fine_sampling_reproduces_the_table_colour_of_a_spectrum() {
        // A blue-sky-like spectrum: Rayleigh lambda^-4 times the extraterrestrial sun.
        let t = Tables::get();
        let f = |l: f64| Tables::at(&t.extraterrestrial, l) * (550.0 / l).powi(4);
        let s = Sampling::uniform(81).unwrap();
        let samples: Vec<f64> = s.lambdas.iter().map(|&l| f(l)).collect();
        let y_table = t.photometric(f);
        let y = s.luminance(&samples);
        assert!((y / y_table - 1.0).abs() < 0.01, "{y} {y_table}");
        for bad in ["2", "82", "x", "-1"] {
            assert!(SamplingMode::parse(bad).is_err(), "{bad}");
        }
        assert_eq!(SamplingMode::parse("seed").unwrap(), SamplingMode::Seed);
    }
}
