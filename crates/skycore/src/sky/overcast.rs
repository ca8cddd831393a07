//! Traditional CIE overcast sky (Moon and Spencer 1942; CIE 1955): `L = Lz (1 + 2 cos Z) / 3`.
//! Its horizontal illuminance is `(7/9) pi Lz`.

use glam::DVec3;

/// Moon–Spencer overcast sky; independent of the sun's position.
#[derive(Clone, Debug, PartialEq)]
pub struct OvercastSky {
    /// cd/m^2.
    pub zenith_luminance: f64,
}

impl OvercastSky {
    pub fn new(zenith_luminance: f64) -> Self {
        Self { zenith_luminance }
    }

    /// Luminance (cd/m^2) along the unit world direction `dir`; 0 below the horizon.
    #[inline]
    pub fn luminance(&self, dir: DVec3) -> f64 {
        if dir.y <= 0.0 {
            0.0
        } else {
            self.zenith_luminance * (1.0 + 2.0 * dir.y) / 3.0
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::sky::{Sky, SkyModel, Sun};
    use std::f64::consts::PI;

    #[test]
    fn horizontal_illuminance_is_seven_ninths_pi_lz() {
        let sky = Sky::new(
            SkyModel::Overcast,
            Sun::from_degrees(40.0, 0.0).unwrap(),
            3000.0,
        )
        .unwrap();
        let e = sky.horizontal_illuminance();
        let want = 7.0 / 9.0 * PI * 3000.0;
        assert!((e - want).abs() < 1e-5 * want, "{e} vs {want}");
    }
}
