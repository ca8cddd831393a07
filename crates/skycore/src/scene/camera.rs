//! Pinhole cameras: an eye, a unit forward direction, an up hint and a vertical field of view.
//! Pixel `(x, y)` (y down, origin at the top left) is sampled at its centre.

use glam::DVec3;

use crate::error::check_range;
use crate::{Error, Result};

/// A perspective camera in the scene frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub eye: DVec3,
    /// Unit viewing direction.
    pub forward: DVec3,
    /// Unit up direction, orthogonal to `forward`.
    pub up: DVec3,
    /// Vertical field of view, radians, `(0, pi)`.
    pub yfov: f64,
}

impl Camera {
    /// A camera at `eye` looking at `target` with vertical field of view `fov_deg` degrees and
    /// the scene's up (+Y) as up hint.
    pub fn look_at(eye: DVec3, target: DVec3, fov_deg: f64) -> Result<Self> {
        Self::new(eye, target - eye, DVec3::Y, fov_deg.to_radians())
    }

    /// The atrium view of `assets/sponza_lod4.glb` that the benchmarks, the tests and the
    /// trade tables measure Sponza from (`--eye 7,1.7,0.05 --target -2.396926,5.120201,0.05
    /// --fov 60`): the floor, the arcades and the galleries under the open roof.
    pub fn sponza_atrium() -> Self {
        Self::look_at(
            DVec3::new(7.0, 1.7, 0.05),
            DVec3::new(-2.396926, 5.120201, 0.05),
            60.0,
        )
        .expect("a valid camera")
    }

    /// A camera from its eye, forward direction (any length), up hint and vertical fov
    /// (radians). Fails on NaNs, a zero forward, a forward along the up hint or a fov outside
    /// `(0, 179]` degrees.
    pub fn new(eye: DVec3, forward: DVec3, up_hint: DVec3, yfov: f64) -> Result<Self> {
        for (name, v) in [("eye", eye), ("view direction", forward), ("up", up_hint)] {
            if !v.is_finite() {
                return Err(Error::Camera(format!(
                    "camera {name} {v} is not a finite vector"
                )));
            }
        }
        check_range("field of view (degrees)", yfov.to_degrees(), 1e-3, 179.0)?;
        let f = forward.normalize_or_zero();
        if f == DVec3::ZERO {
            return Err(Error::Camera(
                "camera target equals the eye: no view direction".into(),
            ));
        }
        let right = f.cross(up_hint);
        let right = if right.length() < 1e-9 {
            // Looking straight up or down: any horizontal right vector.
            f.cross(DVec3::Z).normalize()
        } else {
            right.normalize()
        };
        let up = right.cross(f);
        Ok(Self {
            eye,
            forward: f,
            up,
            yfov,
        })
    }

    /// Unit direction of the ray through the centre of pixel `(x, y)` of a `width x height`
    /// image.
    pub fn ray(&self, x: usize, y: usize, width: usize, height: usize) -> DVec3 {
        self.ray_at(x as f64 + 0.5, y as f64 + 0.5, width, height)
    }

    /// Unit direction of the ray through the point `(fx, fy)` of the image plane, in pixels
    /// from the top left corner (`(x + 0.5, y + 0.5)` is pixel `(x, y)`'s centre).
    pub fn ray_at(&self, fx: f64, fy: f64, width: usize, height: usize) -> DVec3 {
        let t = (0.5 * self.yfov).tan();
        let aspect = width as f64 / height as f64;
        let sx = (2.0 * fx / width as f64 - 1.0) * t * aspect;
        let sy = (1.0 - 2.0 * fy / height as f64) * t;
        let right = self.forward.cross(self.up);
        (self.forward + right * sx + self.up * sy).normalize()
    }

    /// Parameters as numbers, for hashing and files: eye, forward, up, yfov.
    pub fn to_array(&self) -> [f64; 10] {
        let (e, f, u) = (self.eye, self.forward, self.up);
        [e.x, e.y, e.z, f.x, f.y, f.z, u.x, u.y, u.z, self.yfov]
    }

    /// Inverse of [`Camera::to_array`], bit-exact (checked like [`Camera::new`]).
    pub fn from_array(a: [f64; 10]) -> Result<Self> {
        let c = Self {
            eye: DVec3::new(a[0], a[1], a[2]),
            forward: DVec3::new(a[3], a[4], a[5]),
            up: DVec3::new(a[6], a[7], a[8]),
            yfov: a[9],
        };
        Self::new(c.eye, c.forward, c.up, c.yfov)?;
        let unit = |v: DVec3| (v.length() - 1.0).abs() < 1e-9;
        if !unit(c.forward) || !unit(c.up) || c.forward.dot(c.up).abs() > 1e-9 {
            return Err(Error::Camera(
                "camera forward and up must be orthonormal".into(),
            ));
        }
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_pixel_looks_forward_and_corners_span_the_fov() {
        let c = Camera::look_at(DVec3::ZERO, DVec3::new(0.0, 0.0, -10.0), 60.0).unwrap();
        let mid = c.ray(50, 50, 101, 101);
        assert!((mid - DVec3::NEG_Z).length() < 1e-12);
        // Top edge row centre: half the fov (less half a pixel) above the axis.
        let top = c.ray(50, 0, 101, 101);
        let angle = top.dot(DVec3::NEG_Z).acos().to_degrees();
        assert!((angle - 30.0).abs() < 0.5, "{angle}");
        assert!(top.y > 0.0);
        assert!(
            c.ray(100, 50, 101, 101).x > 0.0,
            "right is +X when looking north"
        );
    }

    #[test]
    fn degenerate_cameras_are_errors() {
        assert!(Camera::look_at(DVec3::ONE, DVec3::ONE, 60.0).is_err());
        assert!(Camera::look_at(DVec3::ZERO, DVec3::X, 0.0).is_err());
        assert!(Camera::look_at(DVec3::ZERO, DVec3::X, 180.0).is_err());
        assert!(Camera::look_at(DVec3::NAN, DVec3::X, 60.0).is_err());
        // Straight down is fine.
        assert!(Camera::look_at(DVec3::Y, DVec3::ZERO, 60.0).is_ok());
    }
}
