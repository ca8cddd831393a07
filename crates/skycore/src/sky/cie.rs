//! CIE general sky (CIE S 011/E:2003, ISO 15469:2004).
//!
//! `L(Z, chi) / Lz = phi(Z) f(chi) / (phi(0) f(Zs))` with the gradation
//! `phi(Z) = 1 + a exp(b / cos Z)` (`phi(pi/2) = 1`) and the indicatrix
//! `f(chi) = 1 + c (exp(d chi) - exp(d pi/2)) + e cos^2 chi`, where `Z` is the zenith angle of
//! the sky element, `chi` its angular distance to the sun and `Zs` the sun's zenith angle.

use glam::DVec3;
use std::f64::consts::FRAC_PI_2;

use super::Sun;
use crate::{Error, Result};

/// The five parameters of the CIE general sky.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CieParams {
    pub a: f64,
    pub b: f64,
    pub c: f64,
    pub d: f64,
    pub e: f64,
}

/// ISO 15469:2004 Table 1: `(a, b, c, d, e)` of standard types 1..=15.
pub const CIE_TYPES: [[f64; 5]; 15] = [
    [4.0, -0.70, 0.0, -1.0, 0.00], // 1  overcast, steep gradation, azimuthal uniformity
    [4.0, -0.70, 2.0, -1.5, 0.15], // 2  overcast, steep gradation, slight brightening to sun
    [1.1, -0.80, 0.0, -1.0, 0.00], // 3  overcast, moderate gradation, azimuthal uniformity
    [1.1, -0.80, 2.0, -1.5, 0.15], // 4  overcast, moderate gradation, slight brightening
    [0.0, -1.00, 0.0, -1.0, 0.00], // 5  sky of uniform luminance
    [0.0, -1.00, 2.0, -1.5, 0.15], // 6  partly cloudy, no gradation, slight brightening
    [0.0, -1.00, 5.0, -2.5, 0.30], // 7  partly cloudy, no gradation, brighter circumsolar
    [0.0, -1.00, 10.0, -3.0, 0.45], // 8  partly cloudy, no gradation, distinct solar corona
    [-1.0, -0.55, 2.0, -1.5, 0.15], // 9  partly cloudy, obscured sun
    [-1.0, -0.55, 5.0, -2.5, 0.30], // 10 partly cloudy, brighter circumsolar region
    [-1.0, -0.55, 10.0, -3.0, 0.45], // 11 white-blue sky, distinct solar corona
    [-1.0, -0.32, 10.0, -3.0, 0.45], // 12 CIE standard clear sky (1973), low turbidity
    [-1.0, -0.32, 16.0, -3.0, 0.30], // 13 CIE standard clear sky, polluted atmosphere
    [-1.0, -0.15, 16.0, -3.0, 0.30], // 14 cloudless turbid sky, broad solar corona
    [-1.0, -0.15, 24.0, -2.8, 0.15], // 15 white-blue turbid sky, broad solar corona
];

impl CieParams {
    /// Parameters of standard type `k` (1..=15).
    pub fn standard(k: u8) -> Result<Self> {
        if !(1..=15).contains(&k) {
            return Err(Error::UnknownSky(format!("cie:{k}")));
        }
        let [a, b, c, d, e] = CIE_TYPES[k as usize - 1];
        Ok(Self { a, b, c, d, e })
    }

    /// Gradation `phi(Z)` from `cos Z` (> 0).
    #[inline]
    pub fn gradation(&self, cos_z: f64) -> f64 {
        if self.a == 0.0 {
            1.0
        } else {
            1.0 + self.a * (self.b / cos_z).exp()
        }
    }

    /// Scattering indicatrix `f(chi)` from the angle `chi` and its cosine.
    #[inline]
    pub fn indicatrix(&self, chi: f64, cos_chi: f64) -> f64 {
        let circumsolar = if self.c == 0.0 {
            0.0
        } else {
            self.c * ((self.d * chi).exp() - (self.d * FRAC_PI_2).exp())
        };
        1.0 + circumsolar + self.e * cos_chi * cos_chi
    }
}

/// A CIE general sky with its sun and zenith luminance.
#[derive(Clone, Debug, PartialEq)]
pub struct CieSky {
    pub params: CieParams,
    pub sun: Sun,
    /// cd/m^2.
    pub zenith_luminance: f64,
    sun_dir: DVec3,
    /// `Lz / (phi(0) f(Zs))`.
    scale: f64,
}

impl CieSky {
    /// Builds the sky; `zenith_luminance` in cd/m^2. Valid for any sun altitude: with the sun
    /// below the horizon `f(Zs)` is still positive for every standard type.
    pub fn new(params: CieParams, sun: Sun, zenith_luminance: f64) -> Self {
        let zs = sun.zenith_angle();
        let phi0 = params.gradation(1.0);
        let fzs = params.indicatrix(zs, zs.cos());
        Self {
            params,
            sun,
            zenith_luminance,
            sun_dir: sun.direction(),
            scale: zenith_luminance / (phi0 * fzs),
        }
    }

    /// Luminance (cd/m^2) along the unit world direction `dir`; 0 at and below the horizon.
    #[inline]
    pub fn luminance(&self, dir: DVec3) -> f64 {
        let cos_z = dir.y;
        if cos_z <= 0.0 {
            return 0.0;
        }
        let cos_chi = dir.dot(self.sun_dir).clamp(-1.0, 1.0);
        let chi = cos_chi.acos();
        self.scale * self.params.gradation(cos_z) * self.params.indicatrix(chi, cos_chi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sky::{Sky, SkyModel};

    /// CIE 1973 clear sky (CIE Publication 22), as Kittler wrote it.
    fn cie1973(z: f64, chi: f64, zs: f64, lz: f64, c091: f64) -> f64 {
        let num = (c091 + 10.0 * (-3.0 * chi).exp() + 0.45 * chi.cos().powi(2))
            * (1.0 - (-0.32 / z.cos()).exp());
        let den =
            (c091 + 10.0 * (-3.0 * zs).exp() + 0.45 * zs.cos().powi(2)) * (1.0 - (-0.32f64).exp());
        lz * num / den
    }

    #[test]
    fn type_12_is_the_1973_clear_sky() {
        // ISO 15469's form carries 1 - 10 exp(-3 pi / 2) = 0.910198...; CIE 1973 rounds it to 0.91.
        let exact = 1.0 - 10.0 * (-3.0 * FRAC_PI_2).exp();
        let mut max_rounded = 0.0f64;
        for sun_alt in [0.0f64, 5.0, 20.0, 45.0, 80.0, 90.0] {
            let sun = Sun::from_degrees(sun_alt, 135.0).unwrap();
            let sky = Sky::new(SkyModel::Cie(12), sun, 5000.0).unwrap();
            let sd = sun.direction();
            for i in 0..40 {
                for j in 0..80 {
                    let z = (i as f64 + 0.5) / 40.0 * FRAC_PI_2;
                    let az = j as f64 / 80.0 * std::f64::consts::TAU;
                    let dir = DVec3::new(z.sin() * az.sin(), z.cos(), -z.sin() * az.cos());
                    let chi = dir.dot(sd).clamp(-1.0, 1.0).acos();
                    let l = sky.luminance(dir);
                    let want = cie1973(z, chi, sun.zenith_angle(), 5000.0, exact);
                    assert!((l - want).abs() <= 1e-12 * want, "{l} vs {want}");
                    let rounded = cie1973(z, chi, sun.zenith_angle(), 5000.0, 0.91);
                    max_rounded = max_rounded.max((l - rounded).abs() / rounded);
                }
            }
        }
        // Bound of the rounding: |0.910198 - 0.91| / 0.91 in numerator and denominator.
        let bound = 2.0 * (exact - 0.91) / 0.91;
        assert!(
            max_rounded <= bound,
            "rounded 0.91 differs by {max_rounded} > {bound}"
        );
    }

    #[test]
    fn zenith_luminance_is_the_scale() {
        for k in 1..=15 {
            for alt in [-10.0, 0.0, 30.0, 90.0] {
                let sky = Sky::new(
                    SkyModel::Cie(k),
                    Sun::from_degrees(alt, 10.0).unwrap(),
                    1234.0,
                )
                .unwrap();
                let l = sky.luminance(DVec3::Y);
                assert!((l - 1234.0).abs() < 1e-9, "type {k} alt {alt}: {l}");
                assert_eq!(sky.luminance(DVec3::new(1.0, 0.0, 0.0)), 0.0);
                assert_eq!(sky.luminance(DVec3::new(0.0, -1.0, 0.0)), 0.0);
            }
        }
    }

    #[test]
    fn clear_sky_is_brightest_near_the_sun_and_darkest_opposite() {
        let sun = Sun::from_degrees(30.0, 180.0).unwrap();
        let sky = Sky::new(SkyModel::Cie(12), sun, 1.0).unwrap();
        let near = sky.luminance((sun.direction() + DVec3::Y * 0.02).normalize());
        let zen = sky.luminance(DVec3::Y);
        assert!(near > 5.0 * zen, "circumsolar {near} vs zenith {zen}");
        // CIE 1973: the darkest point is 90 deg from the sun, on the sun's vertical.
        let dark = Sun::from_degrees(60.0, 0.0).unwrap().direction();
        assert!(sky.luminance(dark) < zen);
    }

    #[test]
    fn type_1_horizon_ratio() {
        // phi(pi/2) / phi(0) = 1 / (1 + 4 exp(-0.7)) for the azimuth-uniform type 1.
        let sky = Sky::new(SkyModel::Cie(1), Sun::from_degrees(30.0, 0.0).unwrap(), 1.0).unwrap();
        let h = sky.luminance(DVec3::new(0.0, 1e-9, 1.0).normalize());
        let want = 1.0 / (1.0 + 4.0 * (-0.7f64).exp());
        assert!((h - want).abs() < 1e-6, "{h} vs {want}");
    }
}
