//! The lighting of an image as a user sets it — sky, sun, scales, atmosphere, spectral
//! sampling — turned into a [`Lighting`]. `skycli`'s flags and the viewer's sliders both fill a
//! [`LightSpec`], so the same settings give the same image.
//!
//! Defaults:
//! * zenith luminance: [`crate::sky::default_zenith_luminance`] (CIE family); the physical
//!   sky's own absolute scale (the solar spectrum); an HDR image's calibration;
//! * sun: [`SunLight::for_sky`] — the CIE clear-sky formula for CIE types 7..15, the
//!   attenuated solar spectrum for the physical sky, none for the overcast family and for an
//!   HDR sky (a photographed sun is clipped; give `sun_illuminance` to add one, white); the
//!   Perez sky's direct normal illuminance from its efficacy model (white);
//! * a given sun illuminance keeps the physical sun's colour and sets its level.

use std::sync::{Arc, Mutex, OnceLock};

use glam::DVec3;

use crate::sky::{
    Atmosphere, DEFAULT_GROUND_ALBEDO, HdrSky, PerezSky, PhysicalSky, Sky, SkyModel, SkySpec, Sun,
};
use crate::spectrum::{Sampling, SamplingMode};
use crate::sun::SunLight;
use crate::{Error, Result};

/// Everything that decides the lighting of one image.
#[derive(Clone, Debug, PartialEq)]
pub struct LightSpec {
    pub sky: SkySpec,
    pub sun: Sun,
    /// Direct sun on (where the sky has one and the sun is up).
    pub direct_sun: bool,
    /// cd/m^2 (`None`: the default of the model).
    pub zenith_luminance: Option<f64>,
    /// Direct normal illuminance, lux (`None`: the default of the model).
    pub sun_illuminance: Option<f64>,
    /// Parameters of the physical sky (ignored by the others), and its `albedo`: the ground's,
    /// under the atmosphere and beyond the model in the picture ([`Backdrop`]) for every sky.
    pub atmosphere: Atmosphere,
    pub sampling: SamplingMode,
    pub degree: usize,
}

impl LightSpec {
    /// A spec with the defaults for `sky` under `sun`.
    pub fn new(sky: SkySpec, sun: Sun, degree: usize) -> Self {
        Self {
            sky,
            sun,
            direct_sun: true,
            zenith_luminance: None,
            sun_illuminance: None,
            atmosphere: Atmosphere::default(),
            sampling: SamplingMode::default(),
            degree,
        }
    }

    /// The lighting (module docs).
    pub fn lighting(&self) -> Result<Lighting> {
        let ground = check_ground_albedo(self.atmosphere.albedo)?;
        let sampling = sampling(self.sampling)?;
        let sun = self.sun;
        let sky = match &self.sky {
            SkySpec::Model(SkyModel::Physical) => {
                let mut s = PhysicalSky::new(self.atmosphere, sun, sampling.clone())?;
                if let Some(lz) = self.zenith_luminance {
                    crate::sky::check_zenith_luminance(lz)?;
                    s.scale_to_zenith(lz);
                }
                Sky::Physical(s)
            }
            SkySpec::Model(m) => match self.zenith_luminance {
                Some(lz) => Sky::new(*m, sun, lz)?,
                None => Sky::with_default_scale(*m, sun)?,
            },
            SkySpec::Hdr(spec) => {
                if self.zenith_luminance.is_some() {
                    return Err(Error::Sky(
                        "an HDR sky takes its scale from the image (hdr:PATH,scale=S), not a zenith luminance".into(),
                    ));
                }
                Sky::Hdr(hdr(spec)?)
            }
            SkySpec::Perez(input) => {
                if self.zenith_luminance.is_some() {
                    return Err(Error::Sky(
                        "the Perez sky takes its scale from the diffuse irradiance, not a zenith luminance".into(),
                    ));
                }
                Sky::Perez(PerezSky::new(*input, sun)?)
            }
        };
        let sun_light = if !self.direct_sun {
            None
        } else {
            match (&self.sky, self.sun_illuminance) {
                (SkySpec::Model(SkyModel::Physical), e) => {
                    let s = SunLight::physical(self.atmosphere, sun)?;
                    match (s, e) {
                        (Some(s), Some(e)) => SunLight::with_illuminance(sun, e)?
                            .map(|w| SunLight { path: s.path, ..w }),
                        (s, None) => s,
                        (None, Some(e)) => SunLight::with_illuminance(sun, e)?,
                    }
                }
                (_, Some(e)) => SunLight::with_illuminance(sun, e)?,
                (SkySpec::Model(m), None) => SunLight::for_sky(*m, sun),
                (SkySpec::Hdr(_), None) => None,
                (SkySpec::Perez(_), None) => match &sky {
                    Sky::Perez(p) if p.direct_illuminance > 0.0 => {
                        SunLight::with_illuminance(sun, p.direct_illuminance)?
                    }
                    _ => None,
                },
            }
        };
        Ok(Lighting {
            sky,
            sun: sun_light,
            degree: self.degree,
            sampling,
            ground,
        })
    }
}

/// The shared sampling of a mode (built once per mode).
pub fn sampling(mode: SamplingMode) -> Result<Arc<Sampling>> {
    type Cache = Mutex<Vec<(SamplingMode, Arc<Sampling>)>>;
    static CACHE: OnceLock<Cache> = OnceLock::new();
    let cache = CACHE.get_or_init(|| Mutex::new(Vec::new()));
    let mut c = cache.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, s)) = c.iter().find(|(m, _)| *m == mode) {
        return Ok(s.clone());
    }
    let s = Arc::new(Sampling::new(mode)?);
    c.push((mode, s.clone()));
    Ok(s)
}

/// The HDR sky of a spec, read once per spec while the file is unchanged.
fn hdr(spec: &str) -> Result<HdrSky> {
    type Key = (String, Option<std::time::SystemTime>);
    static LAST: OnceLock<Mutex<Option<(Key, HdrSky)>>> = OnceLock::new();
    let path = spec.split(',').next().unwrap_or(spec);
    let modified = std::fs::metadata(path).and_then(|m| m.modified()).ok();
    let key = (spec.to_string(), modified);
    let last = LAST.get_or_init(|| Mutex::new(None));
    if let Some((k, s)) = &*last.lock().unwrap_or_else(|e| e.into_inner())
        && *k == key
    {
        return Ok(s.clone());
    }
    let s = HdrSky::open(spec)?;
    *last.lock().unwrap_or_else(|e| e.into_inner()) = Some((key, s.clone()));
    Ok(s)
}

/// What lights the scene for one image.
#[derive(Clone, Debug)]
pub struct Lighting {
    pub sky: Sky,
    /// `None`: no direct sun (overcast skies, `--no-sun`).
    pub sun: Option<SunLight>,
    /// Degree n used (at most the basis's N).
    pub degree: usize,
    /// Wavelengths of the spectral terms and skies (a physical sky's own).
    pub sampling: Arc<Sampling>,
    /// Albedo of the ground beyond the model ([`Backdrop`]).
    pub ground: f64,
}

impl Lighting {
    /// Lighting with the sky's own sampling, or the default one.
    pub fn new(sky: Sky, sun: Option<SunLight>, degree: usize) -> Self {
        let sampling = sky.sampling().cloned().unwrap_or_else(default_sampling);
        Self {
            sky,
            sun,
            degree,
            sampling,
            ground: DEFAULT_GROUND_ALBEDO,
        }
    }
}

/// Checks a ground albedo (between 0 and 1).
pub fn check_ground_albedo(a: f64) -> Result<f64> {
    crate::error::check_range("ground albedo", a, 0.0, 1.0)
}

/// Quadrature cells in zenith angle for the ground's irradiance ([`Sky::horizontal_rgb`]).
const GROUND_CELLS: usize = 96;

/// What a view ray that leaves the model sees, in linear sRGB (cd/m^2): the sky above the
/// horizon, and below it the lower half of a full-sphere HDR sky (what its camera saw) or else
/// an infinite Lambertian ground of albedo [`Lighting::ground`] under
/// the whole unobstructed sky and the unshadowed sun, of luminance
/// `L = a / pi (E_sky + E_vn sin(altitude))` per channel. The ground lights only the picture
/// beyond the model: the model's surfaces get their light from below from the model's own
/// surfaces ([`crate::bounce`]), so a scene that needs a ground models one (the demo's 2 km
/// paving).
#[derive(Debug)]
pub struct Backdrop<'l> {
    lighting: &'l Lighting,
    /// The ground's luminance, computed on the first ray that needs it (most views of an
    /// interior never look below the horizon, and a sun move should not pay for it).
    ground: OnceLock<[f64; 3]>,
}

impl<'l> Backdrop<'l> {
    /// The backdrop of a lighting.
    pub fn new(lighting: &'l Lighting) -> Self {
        Self {
            lighting,
            ground: OnceLock::new(),
        }
    }

    /// Luminance of the ground per channel (one sky quadrature of about 20k sky evaluations,
    /// the first time).
    pub fn ground(&self) -> [f64; 3] {
        *self.ground.get_or_init(|| {
            let lighting = self.lighting;
            let sampling = &*lighting.sampling;
            let mut e = lighting.sky.horizontal_rgb(sampling, GROUND_CELLS);
            if let Some(sun) = lighting.sun.filter(|s| s.sun.altitude > 0.0) {
                let rgb = sun.rgb(sampling, &sun.samples(sampling));
                let sin = sun.sun.altitude.sin();
                for k in 0..3 {
                    e[k] += rgb[k] * sin;
                }
            }
            let k = lighting.ground / std::f64::consts::PI;
            e.map(|v| (v * k).max(0.0))
        })
    }

    /// Linear sRGB (cd/m^2) seen along the unit world direction `dir` of a ray that escaped:
    /// below the horizon a full-sphere HDR sky's own lower half, else the ground.
    pub fn rgb(&self, dir: DVec3) -> [f32; 3] {
        let sky = &self.lighting.sky;
        let c = if dir.y >= 0.0 {
            sky.rgb(dir, &self.lighting.sampling)
        } else if let Sky::Hdr(h) = sky
            && let Some(c) = h.below(dir)
        {
            c
        } else {
            self.ground()
        };
        c.map(|v| v as f32)
    }
}

/// The default [`Sampling`], shared.
pub fn default_sampling() -> Arc<Sampling> {
    sampling(Default::default()).expect("the default sampling exists")
}
