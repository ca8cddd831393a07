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

/// Checks sensors and returns them with unit normals; errors name the 0-based sensor and its
/// CSV row.
pub fn checked(sensors: &[Sensor]) -> Result<Vec<Sensor>> {
    for (i, s) in sensors.iter().enumerate() {
        if !s.pos.is_finite() || !s.normal.is_finite() || s.normal.length() < 1e-6 {
            return Err(Error::Sensor(format!(
                "sensor {} (row {}): position {} / normal {} must be finite with a non-zero normal",
                i,
                i + 2,
                s.pos,
                s.normal
            )));
        }
    }
    Ok(sensors
        .iter()
        .map(|s| Sensor {
            pos: s.pos,
            normal: s.normal.normalize(),
        })
        .collect())
}

/// The basis vectors of sensors: their band visibility at degree `degree`, computed once for
/// any number of skies.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorBasis {
    pub degree: usize,
    pub sensors: Vec<Sensor>,
    /// `N (N + 1)` coefficients per sensor, in sensor order.
    pub vectors: Vec<Vec<f64>>,
}

impl SensorBasis {
    /// Traces every sensor's band lines (in parallel).
    pub fn new(
        tracer: &Tracer,
        offset: f32,
        sensors: &[Sensor],
        degree: usize,
        bands: usize,
        visibility: VisibilityParams,
    ) -> Result<Self> {
        let sensors = checked(sensors)?;
        let layout = BandLayout::uniform(bands)?;
        let vectors = sensors
            .par_iter()
            .map(|s| {
                let (vis, _) =
                    point_visibility(tracer, s.pos, s.normal, offset, &layout, visibility)?;
                basis_vector(&vis, degree)
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            degree,
            sensors,
            vectors,
        })
    }

    /// Every sensor's `[n_0 g, n_1 g, n_2 g]` (shared-frame normal components times its basis
    /// vector), concatenated: `3 N (N + 1)` values a sensor.
    pub fn folded(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(3 * self.vectors.iter().map(Vec::len).sum::<usize>());
        for (s, g) in self.sensors.iter().zip(&self.vectors) {
            let ns = shared(s.normal.as_dvec3());
            for c in 0..3 {
                out.extend(g.iter().map(|x| ns[c] * x));
            }
        }
        out
    }

    /// Sky illuminance (lux) at every sensor under the three Lambert weight vectors `w` of a
    /// sky ([`lambert_luminance`] at this basis's degree): `E = pi Σ_c n_c w_c·g`.
    pub fn sky_illuminance(&self, w: &[Vec<f64>; 3], out: &mut [f64]) {
        for ((o, s), g) in out.iter_mut().zip(&self.sensors).zip(&self.vectors) {
            let ns = shared(s.normal.as_dvec3());
            *o = PI * (0..3).map(|c| ns[c] * dot(&w[c], g)).sum::<f64>().max(0.0);
        }
    }
}

/// Direct sun illuminance (lux) on a sensor: `E_n max(0, n·s)` where its shadow ray reaches the
/// sky.
pub fn sun_illuminance(tracer: &Tracer, offset: f32, s: &Sensor, sun: &SunLight) -> f64 {
    let dir = sun.sun.direction();
    let cos = s.normal.as_dvec3().dot(dir);
    if cos <= 0.0 || sun.illuminance <= 0.0 {
        return 0.0;
    }
    let origin = Vec3A::from(s.pos + s.normal * offset);
    if tracer.sees_sky(origin, Vec3A::from(dir.as_vec3())) {
        sun.illuminance * cos
    } else {
        0.0
    }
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
    let sensors = checked(sensors)?;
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

/// Which surfaces carry a sensor grid.
#[derive(Clone, Debug, PartialEq)]
pub enum GridSurfaces {
    /// Every horizontal surface.
    All,
    /// The surfaces of one scene material (by index).
    Material(usize),
}

/// A sensor grid on the horizontal surfaces of a scene: a square lattice of `spacing` metres
/// over the scene's plan (cell centres), and on every vertical through a lattice point, each
/// horizontal surface it meets from above (the face within 10° of level, either orientation:
/// real meshes are not consistently wound) gets a sensor `height` above it, facing up, if
/// nothing lies between the surface and that height. Sensors run in lattice order (x, then z,
/// then from the top down). `region` `(x0, z0, x1, z1)` (scene frame, metres) limits the plan;
/// at most `max_sensors`.
pub fn floor_grid(
    scene: &crate::scene::Scene,
    tracer: &Tracer,
    surfaces: &GridSurfaces,
    spacing: f64,
    height: f64,
    region: Option<[f64; 4]>,
    max_sensors: usize,
) -> Result<Vec<Sensor>> {
    let (mut lo, mut hi) = scene.bounds();
    if let Some([x0, z0, x1, z1]) = region {
        if !([x0, z0, x1, z1].iter().all(|v| v.is_finite()) && x0 < x1 && z0 < z1) {
            return Err(Error::Sensor(format!(
                "grid region {x0},{z0},{x1},{z1} is invalid: X0,Z0,X1,Z1 with X0 < X1 and Z0 < Z1"
            )));
        }
        lo = Vec3::new(lo.x.max(x0 as f32), lo.y, lo.z.max(z0 as f32));
        hi = Vec3::new(hi.x.min(x1 as f32), hi.y, hi.z.min(z1 as f32));
        if lo.x >= hi.x || lo.z >= hi.z {
            return Err(Error::Sensor(format!(
                "grid region {x0},{z0},{x1},{z1} lies outside the scene's plan"
            )));
        }
    }
    let size = (hi - lo).as_dvec3();
    if !(spacing.is_finite() && spacing > 0.0) {
        return Err(Error::Setting(format!(
            "grid spacing {spacing} m is invalid: it must be positive"
        )));
    }
    if !(height.is_finite() && height >= 0.0 && height <= size.y.max(1.0) * 10.0) {
        return Err(Error::Setting(format!(
            "grid height {height} m is invalid: it must be between 0 and ten times the scene's height"
        )));
    }
    let (nx, nz) = (
        (size.x / spacing).floor() as usize,
        (size.z / spacing).floor() as usize,
    );
    if nx.saturating_mul(nz) > 100 * max_sensors.max(1) {
        return Err(Error::Budget(format!(
            "grid spacing {spacing} m makes {nx} x {nz} lattice points over the scene's {:.1} x {:.1} m plan: give a larger spacing",
            size.x, size.z
        )));
    }
    let level = 10f32.to_radians().cos();
    let down = Vec3::NEG_Y;
    let columns: Vec<Vec<Sensor>> = (0..nx * nz)
        .into_par_iter()
        .map(|c| {
            let (i, k) = (c % nx, c / nx);
            let x = lo.x as f64 + (size.x - nx as f64 * spacing) / 2.0 + (i as f64 + 0.5) * spacing;
            let z = lo.z as f64 + (size.z - nz as f64 * spacing) / 2.0 + (k as f64 + 0.5) * spacing;
            let mut out = Vec::new();
            let mut y = hi.y + 1.0;
            // The height of the last surface met above (the ceiling of the next floor).
            let mut ceiling = f32::INFINITY;
            for _ in 0..64 {
                let Some(hit) = tracer.closest(Vec3::new(x as f32, y, z as f32), down) else {
                    break;
                };
                let yh = y - hit.t;
                let n = scene.normal(hit.triangle);
                let wanted = match surfaces {
                    GridSurfaces::All => true,
                    GridSurfaces::Material(m) => {
                        scene.triangle_material[hit.triangle] as usize == *m
                    }
                };
                if n.y.abs() >= level && wanted && (ceiling - yh) as f64 > height {
                    out.push(Sensor {
                        pos: Vec3::new(x as f32, yh + height as f32, z as f32),
                        normal: Vec3::Y,
                    });
                }
                ceiling = yh;
                y = yh - scene.ray_offset().max(1e-4);
            }
            out
        })
        .collect();
    let sensors: Vec<Sensor> = columns.into_iter().flatten().collect();
    if sensors.is_empty() {
        return Err(Error::Empty(format!(
            "the grid found no horizontal surface{} at {spacing} m spacing",
            match surfaces {
                GridSurfaces::All => String::new(),
                GridSurfaces::Material(m) => format!(" of material '{}'", scene.materials[*m].name),
            }
        )));
    }
    if sensors.len() > max_sensors {
        return Err(Error::Budget(format!(
            "the grid has {} sensors, more than the {max_sensors} allowed: give a larger spacing",
            sensors.len()
        )));
    }
    Ok(sensors)
}
