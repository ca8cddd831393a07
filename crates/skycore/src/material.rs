//! How a material becomes weight-table terms and per-pixel colour coefficients.
//!
//! The pixel value of channel `c` is `Σ_t coef[c][t] J_tc` with `J_tc = w_tc · B` (plus the
//! sun), where the terms `t` are reflectances whose weights do not depend on the pixel and
//! `w_tc` are the term's weights for colour channel `c` (the sky's channel `c` for a grey
//! term, the spectral product projected to channel `c` for a spectral one). This keeps
//! textures exact: the glTF BRDF of Appendix B is affine in the base colour `b` of each
//! channel, `rho(b) = (1 - b) rho(0) + b rho(1)`, so two terms serve every texel colour.
//!
//! ## Spectral presets
//!
//! | preset | model | data |
//! |---|---|---|
//! | `aluminium[:SLOPE]` | Cook–Torrance, exact conductor Fresnel of `n + ik` at every sampled wavelength (tabulated to 1e-6 where a relight evaluates it at every pixel or grid point: [`crate::brdf::FresnelTable`]), Beckmann slope (default 0.15) | Rakić 1998 ([`crate::brdf::ALUMINIUM_NK`]) |
//! | `glass[:ROUGHNESS]` | glTF metal lobe with `F0(λ) = ((n - 1) / (n + 1))^2` (Schlick), roughness default 0.02; front-surface reflection only (light through the pane is not modelled) | BK7 Sellmeier coefficients, Schott datasheet |
//! | `brick`, `concrete`, `tile` | glTF dielectric (F0 0.04 lobe) with a spectral base colour, roughness 0.9 / 0.85 / 0.7 | [`REFLECTANCES`] |
//!
//! Terms are resolved per [`Sampling`] ([`Term::resolve`]).

use std::f64::consts::PI;
use std::sync::Arc;

use glam::DVec3;

use crate::brdf::{Brdf, CookTorrance, FresnelBank, FresnelTable, GltfPbr};
use crate::scene::Material;
use crate::spectrum::Sampling;
use crate::{Error, Result};

/// Wavelength (nm) at which a spectral term stands for all of them where one BRDF must
/// decide (quadrature grid, view grid, lobe sampling).
pub const REFERENCE_WAVELENGTH: f64 = 550.0;

/// Spectral reflectance tables, `(nm, reflectance)` at 50 nm, linearly interpolated and
/// held constant outside. Representative curves of the material classes, transcribed from
/// the shapes of the JPL ASTER / ECOSTRESS spectral library's man-made spectra (Baldridge et
/// al. 2009; Meerdink et al. 2019: red brick, grey construction concrete, red clay roofing
/// tile) to ±0.03; the library files themselves were not available to this build, so these
/// are not a substitute for a measurement of a specific product.
pub const REFLECTANCES: [(&str, [(f64, f64); 8]); 3] = [
    (
        "brick",
        [
            (400.0, 0.07),
            (450.0, 0.08),
            (500.0, 0.10),
            (550.0, 0.15),
            (600.0, 0.25),
            (650.0, 0.30),
            (700.0, 0.33),
            (750.0, 0.35),
        ],
    ),
    (
        "concrete",
        [
            (400.0, 0.20),
            (450.0, 0.23),
            (500.0, 0.25),
            (550.0, 0.27),
            (600.0, 0.28),
            (650.0, 0.29),
            (700.0, 0.30),
            (750.0, 0.31),
        ],
    ),
    (
        "tile",
        [
            (400.0, 0.06),
            (450.0, 0.07),
            (500.0, 0.09),
            (550.0, 0.14),
            (600.0, 0.28),
            (650.0, 0.37),
            (700.0, 0.42),
            (750.0, 0.45),
        ],
    ),
];

/// Roughness of the diffuse spectral presets, in [`REFLECTANCES`] order.
const DIFFUSE_ROUGHNESS: [f64; 3] = [0.9, 0.85, 0.7];

/// Default roughness of the glass preset (float glass: a near mirror).
pub const GLASS_ROUGHNESS: f64 = 0.02;

/// Refractive index of BK7 glass at `lambda` nm (Sellmeier, Schott datasheet).
pub fn glass_index(lambda: f64) -> f64 {
    let l2 = (lambda / 1000.0).powi(2);
    let b = [1.039_612_12, 0.231_792_344, 1.010_469_45];
    let c = [0.006_000_698_67, 0.020_017_914_4, 103.560_653];
    (1.0 + (0..3).map(|i| b[i] * l2 / (l2 - c[i])).sum::<f64>()).sqrt()
}

/// How a spectral reflectance curve is given.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Curve {
    /// Index into [`REFLECTANCES`].
    Table(usize),
    /// Glass's normal-incidence Fresnel reflectance.
    GlassF0,
}

impl Curve {
    pub fn at(&self, lambda: f64) -> f64 {
        match *self {
            Curve::Table(i) => {
                let t = &REFLECTANCES[i].1;
                if lambda <= t[0].0 {
                    return t[0].1;
                }
                for w in t.windows(2) {
                    if lambda <= w[1].0 {
                        let f = (lambda - w[0].0) / (w[1].0 - w[0].0);
                        return w[0].1 + f * (w[1].1 - w[0].1);
                    }
                }
                t[t.len() - 1].1
            }
            Curve::GlassF0 => {
                let n = glass_index(lambda);
                ((n - 1.0) / (n + 1.0)).powi(2)
            }
        }
    }
}

/// A reflectance whose weights a weight-table entry holds.
#[derive(Clone, Debug, PartialEq)]
pub enum Term {
    /// The same BRDF at every wavelength.
    Grey(Brdf),
    /// A BRDF that varies with wavelength.
    Spectral(Spectral),
}

/// Wavelength-dependent reflectances.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Spectral {
    /// Cook–Torrance aluminium of Beckmann slope `slope`.
    Aluminium { slope: f64 },
    /// glTF metallic-roughness with a spectral base colour.
    Gltf {
        base: Curve,
        metallic: f64,
        roughness: f64,
    },
}

impl Term {
    /// The BRDF that stands for the term where one must decide (at [`REFERENCE_WAVELENGTH`]).
    pub fn reference(&self) -> Result<Brdf> {
        self.at(REFERENCE_WAVELENGTH)
    }

    /// The term's BRDF at `lambda` nm.
    pub fn at(&self, lambda: f64) -> Result<Brdf> {
        Ok(match self {
            Term::Grey(b) => b.clone(),
            Term::Spectral(Spectral::Aluminium { slope }) => {
                Brdf::CookTorrance(CookTorrance::aluminium(lambda, *slope)?)
            }
            Term::Spectral(Spectral::Gltf {
                base,
                metallic,
                roughness,
            }) => Brdf::Gltf(GltfPbr::new(base.at(lambda), *metallic, *roughness)?),
        })
    }

    /// The term ready to evaluate under `sampling`.
    pub fn resolve(&self, sampling: &Sampling) -> Result<Resolved> {
        let reference = self.reference()?;
        Ok(match self {
            Term::Grey(b) => Resolved::Grey(b.clone()),
            Term::Spectral(Spectral::Aluminium { .. }) => {
                let brdfs: Vec<Brdf> = sampling
                    .lambdas
                    .iter()
                    .map(|&l| self.at(l))
                    .collect::<Result<_>>()?;
                // A table a sample when every one is a conductor, else none.
                let fresnel = brdfs
                    .iter()
                    .map(|b| match b {
                        Brdf::CookTorrance(c) => Some(FresnelTable::of(c.eta)),
                        _ => None,
                    })
                    .collect::<Option<Vec<_>>>()
                    .unwrap_or_default();
                let conductor = BareConductor::of(&brdfs);
                Resolved::PerSample {
                    brdfs,
                    fresnel,
                    conductor,
                    reference,
                }
            }
            Term::Spectral(Spectral::Gltf {
                base,
                metallic,
                roughness,
            }) => Resolved::Affine {
                zero: Brdf::Gltf(GltfPbr::new(0.0, *metallic, *roughness)?),
                one: Brdf::Gltf(GltfPbr::new(1.0, *metallic, *roughness)?),
                t: sampling.lambdas.iter().map(|&l| base.at(l)).collect(),
                reference,
            },
        })
    }
}

/// A term resolved for one sampling.
#[derive(Clone, Debug, PartialEq)]
pub enum Resolved {
    Grey(Brdf),
    /// One BRDF per sample, and when they are conductors each one's Fresnel table (for the
    /// evaluations at very many angles: [`Brdf::eval_samples_with`]; empty otherwise).
    PerSample {
        reference: Brdf,
        brdfs: Vec<Brdf>,
        fresnel: Vec<Arc<FresnelTable>>,
        /// `Some` when the samples are a bare conductor's (their values one lobe geometry
        /// times each one's Fresnel factor: the weights keep two values a grid point).
        conductor: Option<BareConductor>,
    },
    /// `rho_k = (1 - t_k) zero + t_k one` (glTF with a spectral base colour).
    Affine {
        reference: Brdf,
        zero: Brdf,
        one: Brdf,
        t: Vec<f64>,
    },
}

/// A per-sample term whose every BRDF is Cook–Torrance of one slope with no diffuse part (bare
/// aluminium): sample `k`'s value is `fresnel_k(v·h) D G / (4 (n·l)(n·v))`, the geometry shared
/// ([`crate::brdf::CookTorrance::lobe_geometry`]), the reflectances interpolated from one
/// [`FresnelBank`] as each sample's [`FresnelTable`] would.
#[derive(Clone, Debug, PartialEq)]
pub struct BareConductor {
    pub slope: f64,
    pub bank: Arc<FresnelBank>,
}

impl BareConductor {
    fn of(brdfs: &[Brdf]) -> Option<Self> {
        let slope = match brdfs.first()? {
            Brdf::CookTorrance(c) => c.m,
            _ => return None,
        };
        let etas = brdfs
            .iter()
            .map(|b| match b {
                Brdf::CookTorrance(c) if c.m == slope && c.kd == 0.0 => Some(c.eta),
                _ => None,
            })
            .collect::<Option<Vec<_>>>()?;
        Some(Self {
            slope,
            bank: FresnelBank::of(&etas),
        })
    }
}

impl Resolved {
    /// The BRDF that decides quadrature, view grid and lobe sampling.
    pub fn reference(&self) -> &Brdf {
        match self {
            Resolved::Grey(b) => b,
            Resolved::PerSample { reference, .. } | Resolved::Affine { reference, .. } => reference,
        }
    }

    pub fn is_grey(&self) -> bool {
        matches!(self, Resolved::Grey(_))
    }

    /// [`Resolved::channels`] of one sample of the reference BRDF's lobe (local direction
    /// `l`, estimator weight `weight`, [`Brdf::sample_lobe`]): the sample stands for the
    /// reference lobe, so every other BRDF scales it by its lobe's ratio to the reference's.
    #[inline]
    pub fn lobe_channels(
        &self,
        rgb: [f64; 3],
        samples: &[f64],
        sampling: &Sampling,
        l: DVec3,
        v: DVec3,
        weight: f64,
    ) -> [f64; 3] {
        let lobe_ref = self.reference().lobe(l, v);
        self.channels(rgb, samples, sampling, |b| {
            if lobe_ref > 0.0 {
                weight * b.lobe(l, v) / lobe_ref
            } else {
                0.0
            }
        })
    }

    /// [`Resolved::channels`] of the whole BRDF at local directions `l`, `v`: a glTF term with
    /// a spectral base colour evaluates the lobe geometry of its two ends once
    /// ([`Brdf::eval_two`], to the bit), a conductor's samples share theirs with each one's
    /// Fresnel factor from its table ([`FresnelTable`], within 1e-6 of the equations; a bare
    /// conductor's from one row pair of its [`FresnelBank`]).
    #[inline]
    pub fn eval_channels(
        &self,
        rgb: [f64; 3],
        samples: &[f64],
        sampling: &Sampling,
        l: DVec3,
        v: DVec3,
    ) -> [f64; 3] {
        match self {
            Resolved::Affine { zero, one, t, .. } => {
                let [r0, r1] = Brdf::eval_two(zero, one, l, v);
                affine_channels(r0, r1, t, samples, sampling)
            }
            // A bare conductor: one lobe geometry, every sample's reflectance from one row
            // pair of its bank.
            Resolved::PerSample {
                conductor: Some(c), ..
            } => match CookTorrance::lobe_geometry(c.slope, l, v, true) {
                Some((g, vh)) => {
                    let (values, steps, u) = c.bank.rows(FresnelBank::position(vh));
                    let rho = values.iter().zip(steps).map(|(&f, &d)| g * (f + u * d));
                    sample_channels(rho, samples, sampling)
                }
                None => [0.0; 3],
            },
            // The samples' BRDFs at once (a conductor's share the lobe's geometry), summed as
            // `channels` sums them.
            Resolved::PerSample { brdfs, fresnel, .. } if brdfs.len() <= MAX_SHARED => {
                let mut rho = [0.0; MAX_SHARED];
                let rho = &mut rho[..brdfs.len()];
                Brdf::eval_samples_with(brdfs, fresnel, l, v, rho);
                sample_channels(rho.iter().copied(), samples, sampling)
            }
            _ => self.channels(rgb, samples, sampling, |b| b.eval(l, v)),
        }
    }

    /// Light reflected per colour channel: `Σ_k to_rgb_k rho_k L_k` for light of linear sRGB
    /// `rgb` and spectral samples `samples` (the same light), where `rho(brdf)` evaluates the
    /// wanted part of a BRDF (whole, smooth, lobe ...). A grey term uses `rgb` only.
    #[inline]
    pub fn channels(
        &self,
        rgb: [f64; 3],
        samples: &[f64],
        sampling: &Sampling,
        rho: impl Fn(&Brdf) -> f64,
    ) -> [f64; 3] {
        match self {
            Resolved::Grey(b) => {
                let r = rho(b);
                rgb.map(|c| r * c)
            }
            Resolved::PerSample { brdfs, .. } => {
                sample_channels(brdfs.iter().map(rho), samples, sampling)
            }
            Resolved::Affine { zero, one, t, .. } => {
                affine_channels(rho(zero), rho(one), t, samples, sampling)
            }
        }
    }
}

/// `Σ_k to_rgb_k rho_k L_k`: a per-sample term's channels from its values `rho` (one per
/// sample) under light of spectral samples `samples`.
#[inline]
pub(crate) fn sample_channels(
    rho: impl Iterator<Item = f64>,
    samples: &[f64],
    sampling: &Sampling,
) -> [f64; 3] {
    let mut o = [0.0; 3];
    for ((r, l), p) in rho.zip(samples).zip(&sampling.to_rgb) {
        let v = r * l;
        for c in 0..3 {
            o[c] += p[c] * v;
        }
    }
    o
}

/// Most samples whose BRDFs [`Resolved::eval_channels`] evaluates together (more take one
/// evaluation each).
const MAX_SHARED: usize = 128;

/// `Σ_k to_rgb_k ((1 - t_k) r0 + t_k r1) L_k`: an affine term's channels from its two ends.
#[inline]
fn affine_channels(r0: f64, r1: f64, t: &[f64], samples: &[f64], sampling: &Sampling) -> [f64; 3] {
    let mut o = [0.0; 3];
    for ((tk, l), p) in t.iter().zip(samples).zip(&sampling.to_rgb) {
        let v = ((1.0 - tk) * r0 + tk * r1) * l;
        for c in 0..3 {
            o[c] += p[c] * v;
        }
    }
    o
}

/// Default Beckmann slope of the aluminium preset (a lightly brushed panel).
pub const ALUMINIUM_SLOPE: f64 = 0.15;

/// The shading of one material.
#[derive(Clone, Debug, PartialEq)]
pub enum Shading {
    /// glTF metallic-roughness with the pixel's base colour (factor x texture).
    Gltf { metallic: f64, roughness: f64 },
    /// Lambertian with a fixed grey albedo (a preset: the texture is not used).
    Lambert { albedo: f64 },
    /// glTF metallic-roughness with a fixed grey base colour (a preset).
    GltfGrey {
        base: f64,
        metallic: f64,
        roughness: f64,
    },
    /// glTF metallic-roughness with a fixed linear RGB base colour (the texture is not used).
    GltfColor {
        base: [f64; 3],
        metallic: f64,
        roughness: f64,
    },
    /// Aluminium: Cook–Torrance with aluminium's complex index (Rakić 1998) at every sampled
    /// wavelength, Beckmann slope `slope`.
    Aluminium { slope: f64 },
    /// Float glass (front-surface reflection), glTF roughness `roughness`.
    Glass { roughness: f64 },
    /// A diffuse spectral preset: index into [`REFLECTANCES`].
    Measured { index: usize },
}

impl Shading {
    /// The shading a scene material asks for.
    pub fn from_material(m: &Material) -> Self {
        Shading::Gltf {
            metallic: m.metallic as f64,
            roughness: m.roughness as f64,
        }
    }

    /// Parses a preset: `lambert:A`, `gltf:B,M,R` (grey base, metallic, roughness),
    /// `gltf:R,G,B,M,R` (linear RGB base colour, metallic, roughness), `aluminium[:SLOPE]`,
    /// `glass[:ROUGHNESS]`, `brick`, `concrete` or `tile`.
    pub fn parse_preset(s: &str) -> Result<Self> {
        let bad = |why: &str| {
            Error::Material(format!(
                "material preset '{s}' is invalid: {why} (presets: lambert:ALBEDO, gltf:BASE,METALLIC,ROUGHNESS, gltf:R,G,B,METALLIC,ROUGHNESS, aluminium[:SLOPE], glass[:ROUGHNESS], brick, concrete, tile)"
            ))
        };
        let (kind, rest) = s.split_once(':').unwrap_or((s, ""));
        let nums = |n: usize| -> Result<Vec<f64>> {
            let v: Vec<f64> = rest
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<std::result::Result<_, _>>()
                .map_err(|_| bad("expected numbers after ':'"))?;
            if v.len() != n {
                return Err(bad(&format!("expected {n} numbers after ':'")));
            }
            Ok(v)
        };
        let count = rest.split(',').count();
        let shading = match kind {
            "lambert" => Shading::Lambert {
                albedo: nums(1)?[0],
            },
            "gltf" if count == 5 => {
                let v = nums(5)?;
                if v[..3].iter().any(|c| !(0.0..=1.0).contains(c)) {
                    return Err(bad("base colour channels must be between 0 and 1"));
                }
                Shading::GltfColor {
                    base: [v[0], v[1], v[2]],
                    metallic: v[3],
                    roughness: v[4],
                }
            }
            "gltf" => {
                let v = nums(3)?;
                Shading::GltfGrey {
                    base: v[0],
                    metallic: v[1],
                    roughness: v[2],
                }
            }
            "aluminium" | "aluminum" => Shading::Aluminium {
                slope: if rest.is_empty() {
                    ALUMINIUM_SLOPE
                } else {
                    nums(1)?[0]
                },
            },
            "glass" => Shading::Glass {
                roughness: if rest.is_empty() {
                    GLASS_ROUGHNESS
                } else {
                    nums(1)?[0]
                },
            },
            name if rest.is_empty() && REFLECTANCES.iter().any(|r| r.0 == name) => {
                Shading::Measured {
                    index: REFLECTANCES
                        .iter()
                        .position(|r| r.0 == name)
                        .unwrap_or_default(),
                }
            }
            _ => return Err(bad("unknown preset")),
        };
        shading.terms()?;
        Ok(shading)
    }

    /// The preset string [`Shading::parse_preset`] reads back to this shading; `None` for
    /// [`Shading::Gltf`] (the scene's own material, which needs no flag).
    pub fn preset(&self) -> Option<String> {
        Some(match self {
            Shading::Gltf { .. } => return None,
            Shading::Lambert { albedo } => format!("lambert:{albedo}"),
            Shading::GltfGrey {
                base,
                metallic,
                roughness,
            } => format!("gltf:{base},{metallic},{roughness}"),
            Shading::GltfColor {
                base: [r, g, b],
                metallic,
                roughness,
            } => format!("gltf:{r},{g},{b},{metallic},{roughness}"),
            Shading::Aluminium { slope } => format!("aluminium:{slope}"),
            Shading::Glass { roughness } => format!("glass:{roughness}"),
            Shading::Measured { index } => REFLECTANCES[*index.min(&2)].0.to_string(),
        })
    }

    /// The terms whose weights this shading combines.
    pub fn terms(&self) -> Result<Vec<Term>> {
        Ok(match *self {
            Shading::Gltf {
                metallic,
                roughness,
            }
            | Shading::GltfColor {
                metallic,
                roughness,
                ..
            } => vec![
                Term::Grey(Brdf::Gltf(GltfPbr::new(0.0, metallic, roughness)?)),
                Term::Grey(Brdf::Gltf(GltfPbr::new(1.0, metallic, roughness)?)),
            ],
            Shading::Lambert { albedo } => vec![Term::Grey(Brdf::lambert(albedo)?)],
            Shading::GltfGrey {
                base,
                metallic,
                roughness,
            } => vec![Term::Grey(Brdf::Gltf(GltfPbr::new(
                base, metallic, roughness,
            )?))],
            Shading::Aluminium { slope } => {
                CookTorrance::aluminium(REFERENCE_WAVELENGTH, slope)?;
                vec![Term::Spectral(Spectral::Aluminium { slope })]
            }
            Shading::Glass { roughness } => {
                GltfPbr::new(0.04, 1.0, roughness)?;
                vec![Term::Spectral(Spectral::Gltf {
                    base: Curve::GlassF0,
                    metallic: 1.0,
                    roughness,
                })]
            }
            Shading::Measured { index } => {
                if index >= REFLECTANCES.len() {
                    return Err(Error::Material(format!(
                        "measured material {index} does not exist"
                    )));
                }
                vec![Term::Spectral(Spectral::Gltf {
                    base: Curve::Table(index),
                    metallic: 0.0,
                    roughness: DIFFUSE_ROUGHNESS[index],
                })]
            }
        })
    }

    /// `coef[channel][term]` for a pixel of linear base colour `base`.
    pub fn coefs(&self, base: [f32; 3]) -> [[f32; 3]; 3] {
        let mut c = [[0.0; 3]; 3];
        match self {
            Shading::Gltf { .. } => {
                for ch in 0..3 {
                    let b = base[ch].clamp(0.0, 1.0);
                    c[ch] = [1.0 - b, b, 0.0];
                }
            }
            Shading::GltfColor { base, .. } => {
                for ch in 0..3 {
                    let b = base[ch].clamp(0.0, 1.0) as f32;
                    c[ch] = [1.0 - b, b, 0.0];
                }
            }
            Shading::Lambert { .. }
            | Shading::GltfGrey { .. }
            | Shading::Aluminium { .. }
            | Shading::Glass { .. }
            | Shading::Measured { .. } => {
                for row in &mut c {
                    row[0] = 1.0;
                }
            }
        }
        c
    }

    /// Step of the lattice that groups pixels for this shading's view-dependent (residual)
    /// weight entries (radians, for the normal and the view alike), or `None` when the weights
    /// do not depend on the view: [`view_step_of`] its terms' BRDFs.
    pub fn view_step(&self) -> Result<Option<f64>> {
        let brdfs = self
            .terms()?
            .iter()
            .map(|t| t.reference())
            .collect::<Result<Vec<_>>>()?;
        Ok(view_step_of(&brdfs))
    }
}

/// Step of the lattice that groups pixels for the view-dependent weight entries of `brdfs`
/// (one material's, as the weight table integrates them), or `None` when none depends on the
/// view: half the narrowest lobe width, between 0.5 and 5 degrees. A group's members are
/// within about a step of its mean, so the reflected lobe moves by at most about one lobe
/// width (`docs/pipeline.md` measures the error).
pub fn view_step_of(brdfs: &[Brdf]) -> Option<f64> {
    brdfs
        .iter()
        .filter_map(Brdf::lobe_width)
        .reduce(f64::min)
        .map(|w| (0.5 * w).clamp(0.5 * PI / 180.0, 5.0 * PI / 180.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gltf_terms_reproduce_the_brdf_of_any_base_colour() {
        let s = Shading::Gltf {
            metallic: 0.3,
            roughness: 0.4,
        };
        let t: Vec<Brdf> = s
            .terms()
            .unwrap()
            .iter()
            .map(|t| t.reference().unwrap())
            .collect();
        let (l, v) = (
            DVec3::new(0.3, 0.1, 0.9).normalize(),
            DVec3::new(-0.5, 0.2, 0.8).normalize(),
        );
        let base = [0.8f32, 0.3, 0.05];
        let c = s.coefs(base);
        for ch in 0..3 {
            let direct = Brdf::Gltf(GltfPbr::new(base[ch] as f64, 0.3, 0.4).unwrap()).eval(l, v);
            let mixed: f64 = (0..t.len())
                .map(|k| c[ch][k] as f64 * t[k].eval(l, v))
                .sum();
            assert!(
                (direct - mixed).abs() < 1e-6 * direct.max(1.0),
                "{direct} {mixed}"
            );
        }
    }

    #[test]
    fn presets_parse_and_bad_ones_say_why() {
        assert!(matches!(
            Shading::parse_preset("lambert:0.5").unwrap(),
            Shading::Lambert { .. }
        ));
        assert!(Shading::parse_preset("aluminium").is_ok());
        assert!(Shading::parse_preset("gltf:0.5,1,0.3").is_ok());
        assert!(matches!(
            Shading::parse_preset("gltf:0.8,0.2,0.1,0,0.5").unwrap(),
            Shading::GltfColor { .. }
        ));
        for s in [
            "lambert:0.35",
            "gltf:0.5,1,0.3",
            "gltf:0.8,0.2,0.1,0,0.5",
            "aluminium:0.2",
            "glass:0.05",
            "brick",
            "concrete",
            "tile",
        ] {
            let p = Shading::parse_preset(s).unwrap();
            assert_eq!(
                Shading::parse_preset(&p.preset().unwrap()).unwrap(),
                p,
                "{s}"
            );
        }
        for bad in [
            "wood",
            "lambert:x",
            "lambert:2",
            "gltf:0.5",
            "gltf:1.5,0,0,0,0.5",
            "gltf:0.5,0.5,0.5,0.5",
            "aluminium:-1",
        ] {
            assert!(Shading::parse_preset(bad).is_err(), "{bad}");
        }
    }
}
