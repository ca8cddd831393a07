//! How a material becomes weight-table terms and per-pixel colour coefficients.
//!
//! The pixel value of channel `c` is `Σ_t coef[c][t] J_t` with `J_t = w_t · B` (plus the sun),
//! where the terms `t` are BRDFs whose weights do not depend on the pixel. This keeps textures
//! exact: the glTF BRDF of Appendix B is affine in the base colour `c` of each channel,
//! `rho(c) = (1 - c) rho(0) + c rho(1)`, so two terms serve every texel colour.

use std::f64::consts::PI;

use crate::brdf::{Brdf, CookTorrance, GltfPbr};
use crate::scene::Material;
use crate::{Error, Result};

/// Wavelengths (nm) that stand for R, G, B for spectral presets (the seed's choice).
pub const RGB_WAVELENGTHS: [f64; 3] = [675.0, 520.0, 460.0];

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
    /// Aluminium: Cook–Torrance with aluminium's complex index (Rakić 1998) at
    /// [`RGB_WAVELENGTHS`], Beckmann slope `slope`.
    Aluminium { slope: f64 },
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
    /// `gltf:R,G,B,M,R` (linear RGB base colour, metallic, roughness) or `aluminium[:SLOPE]`.
    pub fn parse_preset(s: &str) -> Result<Self> {
        let bad = |why: &str| {
            Error::Input(format!(
                "material preset '{s}' is invalid: {why} (presets: lambert:ALBEDO, gltf:BASE,METALLIC,ROUGHNESS, gltf:R,G,B,METALLIC,ROUGHNESS, aluminium[:SLOPE])"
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
        })
    }

    /// The BRDFs whose weights this shading combines.
    pub fn terms(&self) -> Result<Vec<Brdf>> {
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
                Brdf::Gltf(GltfPbr::new(0.0, metallic, roughness)?),
                Brdf::Gltf(GltfPbr::new(1.0, metallic, roughness)?),
            ],
            Shading::Lambert { albedo } => vec![Brdf::lambert(albedo)?],
            Shading::GltfGrey {
                base,
                metallic,
                roughness,
            } => vec![Brdf::Gltf(GltfPbr::new(base, metallic, roughness)?)],
            Shading::Aluminium { slope } => RGB_WAVELENGTHS
                .iter()
                .map(|&l| CookTorrance::aluminium(l, slope).map(Brdf::CookTorrance))
                .collect::<Result<_>>()?,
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
            Shading::Lambert { .. } | Shading::GltfGrey { .. } => {
                for row in &mut c {
                    row[0] = 1.0;
                }
            }
            Shading::Aluminium { .. } => {
                for (ch, row) in c.iter_mut().enumerate() {
                    row[ch] = 1.0;
                }
            }
        }
        c
    }

    /// Step of the view-direction grid of this shading's weight entries (radians), or `None`
    /// when the weights do not depend on the view: half the narrowest lobe width, between 0.5
    /// and 5 degrees. Bilinear interpolation between grid views then moves the reflected
    /// lobe by at most a quarter of its width (`docs/pipeline.md` measures the error).
    pub fn view_step(&self) -> Result<Option<f64>> {
        let widths: Vec<f64> = self
            .terms()?
            .iter()
            .filter_map(|b| b.lobe_width())
            .collect();
        Ok(widths
            .into_iter()
            .reduce(f64::min)
            .map(|w| (0.5 * w).clamp(0.5 * PI / 180.0, 5.0 * PI / 180.0)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn gltf_terms_reproduce_the_brdf_of_any_base_colour() {
        let s = Shading::Gltf {
            metallic: 0.3,
            roughness: 0.4,
        };
        let t = s.terms().unwrap();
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
