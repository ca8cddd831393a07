//! The camera orbit: drag to orbit or pan, wheel to dolly.

#[allow(unused_imports)]
use super::*;

/// A camera orbiting a target point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Orbit {
    pub(super) target: DVec3,
    pub(super) distance: f64,
    /// Radians: azimuth of the eye around +Y, and elevation.
    pub(super) yaw: f64,
    pub(super) pitch: f64,
    pub(super) yfov: f64,
}

impl Orbit {
    pub(super) fn from_camera(c: &Camera, scene: &Scene) -> Self {
        let (lo, hi) = scene.bounds();
        let centre = ((lo + hi) * 0.5).as_dvec3();
        let distance = (centre - c.eye)
            .dot(c.forward)
            .max(0.1 * scene.extent() as f64)
            .max(1e-3);
        let back = -c.forward;
        Self {
            target: c.eye + c.forward * distance,
            distance,
            yaw: back.x.atan2(back.z),
            pitch: back.y.clamp(-1.0, 1.0).asin(),
            yfov: c.yfov,
        }
    }

    pub(super) fn eye(&self) -> DVec3 {
        let (sp, cp) = self.pitch.sin_cos();
        let (sy, cy) = self.yaw.sin_cos();
        self.target + DVec3::new(cp * sy, sp, cp * cy) * self.distance
    }

    pub(super) fn camera(&self) -> Result<Camera> {
        Ok(Camera::new(
            self.eye(),
            self.target - self.eye(),
            DVec3::Y,
            self.yfov,
        )?)
    }
}
