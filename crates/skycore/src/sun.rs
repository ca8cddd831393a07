//! Direct sunlight (METHOD.md section 7): the sun is a point source of direct normal
//! illuminance `E_vn` (lux) in the sun's direction, added to sky light with one shadow ray.
//!
//! ```text
//! E_vn = E_v0 exp(-a_v m T_v)                    Darula, Kittler & Gueymard 2005; CIE 110-1994
//! E_v0 = 133 800 lx                              solar luminous constant (mean Earth–Sun distance)
//! a_v  = 1 / (9.9 + 0.043 m)                     luminous extinction per unit turbidity (Clear)
//! m    = 1 / (sin h + 0.50572 (h + 6.07995)^-1.6364)   relative air mass, h in degrees (Kasten & Young 1989)
//! T_v  = 2.75                                    luminous turbidity (the clear-sky default of sky::DEFAULT_TURBIDITY)
//! ```
//!
//! Which skies have a sun: CIE general sky types 7..15 (partly cloudy to clear, where the sun
//! disc is visible); types 1..6, the traditional overcast and the uniform sky have none. The
//! eccentricity of the Earth's orbit (±3.4% over the year) is not modelled until dates are.

use crate::sky::{Atmosphere, DEFAULT_TURBIDITY, SkyModel, Sun, SunPath};
use crate::spectrum::Sampling;
use crate::{Error, Result};

/// Solar luminous constant `E_v0` (lux).
pub const SOLAR_LUMINOUS_CONSTANT: f64 = 133_800.0;

/// Relative optical air mass at altitude `alt` (radians) (Kasten & Young 1989).
pub fn air_mass(alt: f64) -> f64 {
    let h = alt.to_degrees().max(0.0);
    1.0 / (alt.max(0.0).sin() + 0.50572 * (h + 6.07995).powf(-1.6364))
}

/// Direct normal illuminance (lux) of the sun at altitude `alt` (radians) through an
/// atmosphere of luminous turbidity `turbidity`; zero below the horizon.
pub fn direct_normal_illuminance(alt: f64, turbidity: f64) -> f64 {
    if alt <= 0.0 {
        return 0.0;
    }
    let m = air_mass(alt);
    let a_v = 1.0 / (9.9 + 0.043 * m);
    SOLAR_LUMINOUS_CONSTANT * (-a_v * m * turbidity).exp()
}

/// Whether a sky model has a visible sun disc (module docs).
pub fn has_sun(model: SkyModel) -> bool {
    matches!(model, SkyModel::Cie(k) if k >= 7) || model == SkyModel::Physical
}

/// The direct sun of a sky: its direction, direct normal illuminance and spectrum.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SunLight {
    pub sun: Sun,
    /// Direct normal illuminance, lux.
    pub illuminance: f64,
    /// The path through a physical atmosphere that gives the spectrum (the extraterrestrial
    /// spectrum attenuated, scaled to `illuminance`); `None`: D65's spectrum (white).
    pub path: Option<SunPath>,
}

impl SunLight {
    /// The documented default for `model` and `sun`, or `None` when that sky has no sun disc
    /// or the sun is below the horizon. A physical sky's sun comes from
    /// [`SunLight::physical`] with the default atmosphere.
    pub fn for_sky(model: SkyModel, sun: Sun) -> Option<Self> {
        if model == SkyModel::Physical {
            return Self::physical(Atmosphere::default(), sun).ok().flatten();
        }
        let e = direct_normal_illuminance(sun.altitude, DEFAULT_TURBIDITY);
        (has_sun(model) && e > 0.0).then_some(Self {
            sun,
            illuminance: e,
            path: None,
        })
    }

    /// The sun through `atmosphere`: the extraterrestrial spectrum (ASTM G173, 1 AU)
    /// attenuated along its path; `None` below the horizon.
    pub fn physical(atmosphere: Atmosphere, sun: Sun) -> Result<Option<Self>> {
        Ok(SunPath::new(atmosphere, sun)?.and_then(|path| {
            let e = path.illuminance();
            (e > 0.0).then_some(Self {
                sun,
                illuminance: e,
                path: Some(path),
            })
        }))
    }

    /// Spectral direct normal irradiance at `sampling`'s wavelengths (W m^-2 nm^-1; for a
    /// white sun, D65 scaled to the illuminance).
    pub fn samples(&self, sampling: &Sampling) -> Vec<f64> {
        match &self.path {
            Some(p) => {
                let e = p.illuminance();
                let k = if e > 0.0 { self.illuminance / e } else { 0.0 };
                sampling
                    .lambdas
                    .iter()
                    .map(|&l| k * p.irradiance(l))
                    .collect()
            }
            None => sampling
                .white
                .iter()
                .map(|w| w * self.illuminance)
                .collect(),
        }
    }

    /// Linear sRGB (lux per channel) of the samples; exactly `illuminance` in each channel
    /// for a white sun.
    pub fn rgb(&self, sampling: &Sampling, samples: &[f64]) -> [f64; 3] {
        match &self.path {
            Some(_) => sampling.rgb(samples),
            None => [self.illuminance; 3],
        }
    }

    /// A sun of direct normal illuminance `lux` (0..=200,000, finite), or `None` when the sun
    /// is below the horizon.
    pub fn with_illuminance(sun: Sun, lux: f64) -> Result<Option<Self>> {
        if !(lux.is_finite() && (0.0..=MAX_ILLUMINANCE).contains(&lux)) {
            return Err(Error::Setting(format!(
                "sun illuminance {lux} lux is invalid: it must be between 0 and {MAX_ILLUMINANCE}"
            )));
        }
        Ok((sun.altitude > 0.0).then_some(Self {
            sun,
            illuminance: lux,
            path: None,
        }))
    }
}

/// Largest direct normal illuminance accepted (lux; the solar constant is 133.8 klx).
pub const MAX_ILLUMINANCE: f64 = 200_000.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn air_mass_is_one_at_the_zenith_and_about_38_at_the_horizon() {
        assert!((air_mass(std::f64::consts::FRAC_PI_2) - 1.0).abs() < 1e-3);
        // Kasten & Young's published value at h = 0: 37.92.
        assert!((air_mass(0.0) - 37.92).abs() < 0.05, "{}", air_mass(0.0));
        // Plane-parallel limit 1/sin h at 30 deg.
        assert!((air_mass(30f64.to_radians()) - 2.0).abs() < 0.01);
    }

    #[test]
    fn clear_sky_beam_is_near_100_klx_at_high_sun() {
        let e = direct_normal_illuminance(60f64.to_radians(), DEFAULT_TURBIDITY);
        assert!((90_000.0..105_000.0).contains(&e), "{e}");
        assert_eq!(direct_normal_illuminance(-0.1, 2.75), 0.0);
        assert!(SunLight::for_sky(SkyModel::Overcast, Sun::new(1.0, 0.0).unwrap()).is_none());
        assert!(SunLight::for_sky(SkyModel::Cie(12), Sun::new(1.0, 0.0).unwrap()).is_some());
    }

    #[test]
    fn a_given_illuminance_is_checked_and_dropped_below_the_horizon() {
        let up = Sun::new(0.5, 0.0).unwrap();
        let down = Sun::new(-0.1, 0.0).unwrap();
        let s = SunLight::with_illuminance(up, 72_000.0).unwrap().unwrap();
        assert_eq!(s.illuminance, 72_000.0);
        assert!(
            SunLight::with_illuminance(down, 72_000.0)
                .unwrap()
                .is_none()
        );
        for bad in [-1.0, 200_001.0, f64::NAN, f64::INFINITY] {
            assert!(SunLight::with_illuminance(up, bad).is_err(), "{bad}");
        }
    }
}
