//! Sky luminance distributions in world space (METHOD.md section 8).
//!
//! | model | string | source |
//! |---|---|---|
//! | CIE general sky, types 1..15 | `cie:1` .. `cie:15` | CIE S 011/E:2003 = ISO 15469:2004, Table 1 |
//! | traditional overcast | `overcast` | Moon and Spencer 1942, CIE 1955 |
//! | uniform | `uniform` | constant luminance |
//! | physical clear sky, spectral | `physical` | Rayleigh + Mie + ozone, single and multiple scattering ([`physical`]) |
//! | measured | `hdr:PATH.exr` | an HDR image ([`hdr`]) |
//! | Perez all-weather | `perez` with irradiances | Perez, Seals and Michalsky 1993 ([`perez`]) |
//!
//! Frame: world +Y up, sun given by [`Sun`] (altitude above the horizon, azimuth clockwise
//! from north, radians). All models are zero below the horizon: light from below comes from the
//! model's own surfaces (its bounces, [`crate::bounce`]); a view ray that leaves the model
//! below the horizon sees the ground of [`crate::pipeline::light::Backdrop`]. Absolute scale: the zenith luminance `Lz` in
//! cd/m^2 is an explicit input; [`default_zenith_luminance`] documents the default used when a
//! user gives none; the physical sky has an absolute scale of its own (the solar spectrum).
//!
//! ## Colour
//!
//! The CIE, overcast and uniform skies define luminance only and take the spectrum of D65
//! (sRGB's white): they are achromatic, grey in every sampling. The physical sky is spectral;
//! an HDR sky is linear sRGB ([`crate::spectrum`] turns either into the other).

mod cie;
pub mod hdr;
mod overcast;
pub mod perez;
pub mod physical;
mod uniform;

pub use cie::{CIE_TYPES, CieParams, CieSky};
pub use hdr::HdrSky;
pub use overcast::OvercastSky;
pub use perez::{PerezInput, PerezSky};
pub use physical::{Atmosphere, PhysicalSky, SunPath};
pub use uniform::UniformSky;

use std::sync::Arc;

use crate::spectrum::Sampling;

use glam::DVec3;
use std::f64::consts::{FRAC_PI_2, PI};

use crate::error::check_range;
use crate::frame::{EAST, NORTH, UP};
use crate::{Error, Result};

/// Albedo of the ground unless a user gives one: 0.2, the common default of daylight tools
/// (Radiance's `gensky -g`). The physical sky's atmosphere stands on it
/// ([`Atmosphere::albedo`]), and the picture shows it beyond the model
/// ([`crate::pipeline::light::Backdrop`]).
pub const DEFAULT_GROUND_ALBEDO: f64 = 0.2;

/// Position of the sun.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sun {
    /// Radians above the horizon, `[-pi/2, pi/2]` (negative: below it).
    pub altitude: f64,
    /// Radians clockwise from north (east = pi/2), any finite value.
    pub azimuth: f64,
}

impl Sun {
    /// A sun from radians; rejects NaN and altitudes outside `[-pi/2, pi/2]`.
    pub fn new(altitude: f64, azimuth: f64) -> Result<Self> {
        check_range("sun altitude (rad)", altitude, -FRAC_PI_2, FRAC_PI_2)?;
        check_range("sun azimuth (rad)", azimuth, -1e6, 1e6)?;
        Ok(Self { altitude, azimuth })
    }

    /// A sun from degrees (the interface unit).
    pub fn from_degrees(altitude_deg: f64, azimuth_deg: f64) -> Result<Self> {
        check_range("sun altitude (deg)", altitude_deg, -90.0, 90.0)?;
        check_range("sun azimuth (deg)", azimuth_deg, -1e6, 1e6)?;
        Self::new(altitude_deg.to_radians(), azimuth_deg.to_radians())
    }

    /// Unit world vector towards the sun.
    pub fn direction(&self) -> DVec3 {
        let (sh, ch) = self.altitude.sin_cos();
        let (sa, ca) = self.azimuth.sin_cos();
        UP * sh + (NORTH * ca + EAST * sa) * ch
    }

    /// Zenith angle of the sun, `[0, pi]`.
    pub fn zenith_angle(&self) -> f64 {
        FRAC_PI_2 - self.altitude
    }
}

/// Which distribution, independent of sun and scale.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SkyModel {
    /// CIE general sky, standard type 1..=15 (12 = CIE 1973 clear sky).
    Cie(u8),
    /// Traditional CIE overcast sky, `L = Lz (1 + 2 cos Z) / 3`.
    Overcast,
    /// Uniform luminance `Lz` over the upper hemisphere.
    Uniform,
    /// The physically based spectral clear sky ([`physical`]).
    Physical,
}

impl SkyModel {
    /// Parses `cie:1` .. `cie:15`, `overcast`, `uniform`.
    pub fn parse(s: &str) -> Result<Self> {
        let t = s.trim().to_ascii_lowercase();
        match t.as_str() {
            "overcast" => Ok(Self::Overcast),
            "uniform" => Ok(Self::Uniform),
            "physical" => Ok(Self::Physical),
            _ => match t.strip_prefix("cie:").map(str::parse::<u8>) {
                Some(Ok(k)) if (1..=15).contains(&k) => Ok(Self::Cie(k)),
                _ => Err(Error::UnknownSky(s.to_string())),
            },
        }
    }

    /// Whether the model belongs to the overcast family (for the default zenith luminance).
    fn is_overcast_family(self) -> bool {
        match self {
            Self::Cie(k) => k <= 5,
            Self::Overcast | Self::Uniform => true,
            Self::Physical => false,
        }
    }
}

impl std::fmt::Display for SkyModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Cie(k) => write!(f, "cie:{k}"),
            Self::Overcast => write!(f, "overcast"),
            Self::Uniform => write!(f, "uniform"),
            Self::Physical => write!(f, "physical"),
        }
    }
}

/// Linke turbidity assumed by the clear-sky default zenith luminance.
pub const DEFAULT_TURBIDITY: f64 = 2.75;

/// The zenith luminance (cd/m^2) used when the user gives none.
///
/// * Overcast family (CIE types 1..5, `overcast`, `uniform`): Krochmann and Seidl (1974),
///   `Lz = 123 + 8600 sin h`.
/// * Clear and intermediate family (CIE types 6..15): Karayel, Navvab, Neeman and Selkowitz
///   (1984), `Lz = 1000 ((1.376 T - 1.81) tan h + 0.38)` with Linke turbidity
///   `T = DEFAULT_TURBIDITY`. `tan h` diverges at the zenith: the formula was fitted for
///   `h <= 60..70 deg`, so `h` is held at 75 deg above that (documented, not physical).
/// * Sun below the horizon: a linear fade from the horizon value to 0 at the end of civil
///   twilight (`h = -6 deg`), and 0 below. The physically based sky of a later issue models
///   twilight properly; here it only has to be finite and monotone.
pub fn default_zenith_luminance(model: SkyModel, sun: Sun) -> f64 {
    if model == SkyModel::Physical {
        return PhysicalSky::new(
            Atmosphere::default(),
            sun,
            Arc::new(Sampling::new(Default::default()).expect("the default sampling exists")),
        )
        .map_or(0.0, |s| s.zenith_luminance());
    }
    let h = sun.altitude;
    let at = |h: f64| {
        if model.is_overcast_family() {
            123.0 + 8600.0 * h.sin()
        } else {
            let h = h.min(75f64.to_radians());
            1000.0 * ((1.376 * DEFAULT_TURBIDITY - 1.81) * h.tan() + 0.38)
        }
    };
    if h >= 0.0 {
        at(h)
    } else {
        let civil = -6f64.to_radians();
        if h <= civil {
            0.0
        } else {
            at(0.0) * (1.0 - h / civil)
        }
    }
}

/// Checks a zenith luminance (cd/m^2): finite, 0..=1e9.
pub fn check_zenith_luminance(lz: f64) -> Result<f64> {
    check_range("zenith luminance (cd/m^2)", lz, 0.0, 1e9)
}

/// A sky: model, sun and absolute scale, ready to evaluate.
#[derive(Clone, Debug, PartialEq)]
pub enum Sky {
    Cie(CieSky),
    Overcast(OvercastSky),
    Uniform(UniformSky),
    Physical(PhysicalSky),
    Hdr(HdrSky),
    Perez(PerezSky),
}

/// A sky as a user writes it: a model or an HDR image.
#[derive(Clone, Debug, PartialEq)]
pub enum SkySpec {
    Model(SkyModel),
    /// `hdr:` and what follows (path and options, [`hdr`]).
    Hdr(String),
    /// The Perez all-weather sky of one hour's irradiances ([`perez`]).
    Perez(PerezInput),
}

impl SkySpec {
    /// Parses a model or `hdr:...`; `perez` needs its irradiances, so it is refused here
    /// with a message that names them (callers build [`SkySpec::Perez`]).
    pub fn parse(s: &str) -> Result<Self> {
        if s.trim().eq_ignore_ascii_case("perez") {
            return Err(Error::Sky(
                "sky 'perez' is driven by irradiance: give --direct-normal W_M2 --diffuse-horizontal W_M2, or --epw FILE --date MM-DD --hour H".into(),
            ));
        }
        match s.trim().strip_prefix("hdr:") {
            Some(rest) if !rest.is_empty() => Ok(Self::Hdr(rest.to_string())),
            Some(_) => Err(Error::UnknownSky(s.to_string())),
            None => SkyModel::parse(s).map(Self::Model),
        }
    }
}

impl Sky {
    /// Builds a sky with zenith luminance `zenith_luminance` (cd/m^2, finite, >= 0).
    pub fn new(model: SkyModel, sun: Sun, zenith_luminance: f64) -> Result<Self> {
        check_zenith_luminance(zenith_luminance)?;
        Ok(match model {
            SkyModel::Cie(k) => {
                Sky::Cie(CieSky::new(CieParams::standard(k)?, sun, zenith_luminance))
            }
            SkyModel::Overcast => Sky::Overcast(OvercastSky::new(zenith_luminance)),
            SkyModel::Uniform => Sky::Uniform(UniformSky::new(zenith_luminance)),
            SkyModel::Physical => {
                let mut s = PhysicalSky::new(
                    Atmosphere::default(),
                    sun,
                    Arc::new(Sampling::new(Default::default())?),
                )?;
                s.scale_to_zenith(zenith_luminance);
                Sky::Physical(s)
            }
        })
    }

    /// Builds a sky with [`default_zenith_luminance`].
    pub fn with_default_scale(model: SkyModel, sun: Sun) -> Result<Self> {
        if model == SkyModel::Physical {
            return Self::physical(
                Atmosphere::default(),
                sun,
                Sampling::new(Default::default())?,
            );
        }
        Self::new(model, sun, default_zenith_luminance(model, sun))
    }

    /// The physical sky of `atmosphere` at its absolute scale.
    pub fn physical(atmosphere: Atmosphere, sun: Sun, sampling: Sampling) -> Result<Self> {
        PhysicalSky::new(atmosphere, sun, Arc::new(sampling)).map(Sky::Physical)
    }

    /// Luminance (cd/m^2) seen looking along the unit world direction `dir`; 0 below the horizon.
    #[inline]
    pub fn luminance(&self, dir: DVec3) -> f64 {
        match self {
            Sky::Cie(s) => s.luminance(dir),
            Sky::Overcast(s) => s.luminance(dir),
            Sky::Uniform(s) => s.luminance(dir),
            Sky::Physical(s) => s.luminance(dir),
            Sky::Hdr(s) => s.luminance(dir),
            Sky::Perez(s) => s.luminance(dir),
        }
    }

    /// Whether the sky's spectrum is the same (D65) in every direction.
    pub fn is_achromatic(&self) -> bool {
        !matches!(self, Sky::Physical(_) | Sky::Hdr(_))
    }

    /// The sampling a spectral sky was built for.
    pub fn sampling(&self) -> Option<&Arc<Sampling>> {
        match self {
            Sky::Physical(s) => Some(&s.sampling),
            _ => None,
        }
    }

    /// Linear sRGB (cd/m^2) seen along a unit world direction under `sampling`.
    #[inline]
    pub fn rgb(&self, dir: DVec3, sampling: &Sampling) -> [f64; 3] {
        match self {
            Sky::Physical(s) => {
                let [r, g, b, _] = s.rgby(dir);
                [r, g, b]
            }
            Sky::Hdr(s) => s.rgb(dir),
            _ => {
                let _ = sampling;
                [self.luminance(dir); 3]
            }
        }
    }

    /// Spectral radiance (W m^-2 sr^-1 nm^-1) at `sampling`'s wavelengths along a unit world
    /// direction, into `out` (`sampling.len()` values).
    pub fn samples(&self, dir: DVec3, sampling: &Sampling, out: &mut [f64]) {
        match self {
            Sky::Physical(s) => s.samples(dir, out),
            Sky::Hdr(s) => sampling.from_rgb(s.rgb(dir), out),
            _ => {
                let y = self.luminance(dir);
                for (o, w) in out.iter_mut().zip(&sampling.white) {
                    *o = y * w;
                }
            }
        }
    }

    /// Zenith luminance (cd/m^2).
    pub fn zenith_luminance(&self) -> f64 {
        match self {
            Sky::Cie(s) => s.zenith_luminance,
            Sky::Overcast(s) => s.zenith_luminance,
            Sky::Uniform(s) => s.zenith_luminance,
            Sky::Physical(s) => s.zenith_luminance(),
            Sky::Hdr(s) => s.luminance(UP),
            Sky::Perez(s) => s.zenith_luminance(),
        }
    }

    /// Horizontal illuminance of the whole unobstructed sky per linear sRGB channel (lux), by
    /// the midpoint rule on `nz` x `2 nz` cells in (zenith angle, azimuth). `nz = 96` agrees
    /// with [`Sky::horizontal_illuminance`] (512 x 1024) to 0.1% for every CIE type at every
    /// sun altitude (tested): what [`crate::pipeline::light::Backdrop`] lights its ground with.
    pub fn horizontal_rgb(&self, sampling: &Sampling, nz: usize) -> [f64; 3] {
        let nz = nz.max(1);
        let naz = 2 * nz;
        let (dz, daz) = (FRAC_PI_2 / nz as f64, 2.0 * PI / naz as f64);
        let mut sum = [0.0; 3];
        for i in 0..nz {
            let z = (i as f64 + 0.5) * dz;
            let (sz, cz) = z.sin_cos();
            let w = cz * sz * dz * daz;
            for j in 0..naz {
                let phi = (j as f64 + 0.5) * daz;
                let dir = UP * cz + (NORTH * phi.cos() + EAST * phi.sin()) * sz;
                let c = self.rgb(dir, sampling);
                for k in 0..3 {
                    sum[k] += c[k] * w;
                }
            }
        }
        sum
    }

    /// Horizontal illuminance (lux) of the whole unobstructed sky, by dense quadrature.
    pub fn horizontal_illuminance(&self) -> f64 {
        // Midpoint rule in (zenith angle, azimuth); smooth except the circumsolar cusp.
        let (nz, naz) = (512, 1024);
        let (dz, daz) = (FRAC_PI_2 / nz as f64, 2.0 * PI / naz as f64);
        let mut sum = 0.0;
        for i in 0..nz {
            let z = (i as f64 + 0.5) * dz;
            let (sz, cz) = z.sin_cos();
            let mut ring = 0.0;
            for j in 0..naz {
                let phi = (j as f64 + 0.5) * daz;
                let dir = UP * cz + (NORTH * phi.cos() + EAST * phi.sin()) * sz;
                ring += self.luminance(dir);
            }
            sum += ring * cz * sz;
        }
        sum * dz * daz
    }
}
