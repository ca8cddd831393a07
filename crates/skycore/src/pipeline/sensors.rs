//! Illuminance at sensor points (lux): sky light `E = ∫ L cos V dω` by the method (bands,
//! basis and the shared frame's three Lambert weight vectors with albedo 1,
//! `E = pi Σ_c n_c w_c·g`) or by the brute-force hemisphere
//! quadrature, plus the direct sun with one shadow ray.

use std::f64::consts::PI;

use glam::{DVec3, Vec3, Vec3A};
use rayon::prelude::*;

use super::brute::{BruteParams, point_terms};
use super::gbuffer::Surface;
use super::light::default_sampling;
use super::precompute::{VisibilityParams, point_visibility};
use super::relight::{SunColour, sun_terms};
use crate::basis::{BandLayout, basis_vector, dot};
use crate::brdf::Brdf;
use crate::frame::{LocalFrame, shared};
use crate::material::Resolved;
use crate::scene::Tracer;
use crate::sky::Sky;
use crate::sun::SunLight;
use crate::weights::lambert_luminance;
use crate::{Error, Result};

/// A sensor: position and unit normal, scene frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sensor {
    pub pos: Vec3,
    pub normal: Vec3,
}

/// Illuminance at one sensor (lux).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reading {
    pub sky: f64,
    pub sun: f64,
}

impl Reading {
    pub fn total(&self) -> f64 {
        self.sky + self.sun
    }
}

/// How sky light is integrated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Method {
    /// Band visibility and basis at degree N with this many bands.
    Basis {
        degree: usize,
        bands: usize,
        visibility: VisibilityParams,
    },
    Reference(BruteParams),
}

/// Reads every sensor (in parallel, output in input order).
pub fn read(
    tracer: &Tracer,
    offset: f32,
    sensors: &[Sensor],
    sky: &Sky,
    sun: Option<&SunLight>,
    method: Method,
) -> Result<Vec<Reading>> {
    let white = Brdf::lambert(1.0)?;
    let sampling = sky.sampling().cloned().unwrap_or_else(default_sampling);
    let luminance = |c: [f64; 3]| 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
    for (i, s) in sensors.iter().enumerate() {
        if !s.pos.is_finite() || !s.normal.is_finite() || s.normal.length() < 1e-6 {
            return Err(Error::Input(format!(
                "sensor {} (row {}): position {} / normal {} must be finite with a non-zero normal",
                i,
                i + 2,
                s.pos,
                s.normal
            )));
        }
    }
    let sensors: Vec<Sensor> = sensors
        .iter()
        .map(|s| Sensor {
            pos: s.pos,
            normal: s.normal.normalize(),
        })
        .collect();
    // Lambert weights in the shared frame: three vectors for every sensor (METHOD.md
    // section 9), the normal applied per sensor.
    let weights: Option<[Vec<f64>; 3]> = match method {
        Method::Basis { degree, bands, .. } => {
            BandLayout::uniform(bands)?;
            Some(lambert_luminance(sky, degree)?)
        }
        Method::Reference(p) => {
            p.check()?;
            None
        }
    };
    sensors
        .par_iter()
        .map(|s| {
            let n = s.normal.as_dvec3();
            let frame = LocalFrame::new(n)?;
            let sky_e = match method {
                Method::Basis {
                    degree,
                    bands,
                    visibility,
                } => {
                    let layout = BandLayout::uniform(bands)?;
                    let (vis, _) =
                        point_visibility(tracer, s.pos, s.normal, offset, &layout, visibility)?;
                    let g = basis_vector(&vis, degree)?;
                    let w = weights.as_ref().expect("basis weights");
                    let ns = shared(n);
                    PI * (0..3).map(|c| ns[c] * dot(&w[c], &g)).sum::<f64>().max(0.0)
                }
                Method::Reference(p) => {
                    let origin = Vec3A::from(s.pos + s.normal * offset);
                    let grey = Resolved::Grey(white.clone());
                    let (j, _) = point_terms(
                        tracer,
                        origin,
                        &frame,
                        DVec3::Z,
                        sky,
                        &sampling,
                        &[&grey],
                        p,
                    );
                    PI * luminance(j[0])
                }
            };
            let sun_e = sun.map_or(0.0, |sun| {
                let colour = SunColour::new(*sun, &sampling);
                let grey = Resolved::Grey(white.clone());
                let surf = Surface {
                    pos: s.pos,
                    normal: s.normal,
                    material: 0,
                    base: [1.0; 3],
                };
                PI * luminance(
                    sun_terms(
                        tracer,
                        offset,
                        &surf,
                        &frame,
                        n,
                        std::iter::once(&grey),
                        &colour,
                    )[0],
                )
            });
            Ok(Reading {
                sky: sky_e,
                sun: sun_e,
            })
        })
        .collect()
}
