//! Uniform sky: constant luminance over the upper hemisphere (horizontal illuminance `pi L`).

use glam::DVec3;

/// Sky of constant luminance.
#[derive(Clone, Debug, PartialEq)]
pub struct UniformSky {
    /// cd/m^2, everywhere above the horizon.
    pub zenith_luminance: f64,
}

impl UniformSky {
    pub fn new(zenith_luminance: f64) -> Self {
        Self { zenith_luminance }
    }

    /// Luminance (cd/m^2) along the unit world direction `dir`; 0 below the horizon.
    #[inline]
    pub fn luminance(&self, dir: DVec3) -> f64 {
        if dir.y <= 0.0 {
            0.0
        } else {
            self.zenith_luminance
        }
    }
}
