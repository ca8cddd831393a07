//! The local frame of a calculation point (METHOD.md section 1).
//!
//! `z = n`; `x = normalize(up × n)`, a horizontal tangent, or world east when `n` is (nearly)
//! vertical; `y = z × x`. A hemisphere direction is
//! `s(a, d) = cos a x + sin a (cos d y + sin d z)` with `a, d ∈ [0, pi]`,
//! `dω = sin a da dd` and `s·n = sin a sin d`. The frame is a pure function of `n`, so weights
//! keyed by directions expressed in it can be shared between pixels.
//!
//! The basis and its weights no longer live in this frame: they use the [`SHARED`] frame of
//! METHOD.md section 9 (east, north, up for every point). The local frame stays where a BRDF
//! needs directions relative to the normal (`l.z = n·l`).

use glam::DVec3;

use crate::{Error, Result};

/// World up: glTF's +Y.
pub const UP: DVec3 = DVec3::Y;
/// World east: glTF's +X.
pub const EAST: DVec3 = DVec3::X;
/// World north: glTF's -Z.
pub const NORTH: DVec3 = DVec3::NEG_Z;

/// The shared frame (METHOD.md section 9): `x` east, `y` north, `z` up, the same at every
/// point. Its angles `(a, d) ∈ [0, pi]^2` cover exactly the sky (the upper hemisphere), and
/// every band plane contains the east-west axis.
pub const SHARED: LocalFrame = LocalFrame {
    x: EAST,
    y: NORTH,
    z: UP,
};

/// Components of a world vector in the [`SHARED`] frame: `(east, north, up)`.
#[inline]
pub fn shared(v: DVec3) -> DVec3 {
    SHARED.to_local(v)
}

/// Below this `|up × n|` the normal counts as vertical and `x` is world east.
const VERTICAL_EPS: f64 = 1e-9;

/// Orthonormal frame at a calculation point: `z` is the surface normal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalFrame {
    pub x: DVec3,
    pub y: DVec3,
    pub z: DVec3,
}

impl LocalFrame {
    /// Builds the frame of METHOD.md section 1 from a normal (need not be unit length).
    pub fn new(normal: DVec3) -> Result<Self> {
        let len = normal.length();
        if !len.is_finite() || len < 1e-12 {
            return Err(Error::Parameter {
                name: "normal length",
                value: len,
                reason: "a normal must be finite and non-zero",
            });
        }
        let z = normal / len;
        let c = UP.cross(z);
        let x = if c.length() > VERTICAL_EPS {
            c.normalize()
        } else {
            // Roof or ground: east, made exactly orthogonal to z.
            (EAST - EAST.dot(z) * z).normalize()
        };
        let y = z.cross(x);
        Ok(Self { x, y, z })
    }

    /// A hashable key of the frame: its x and z axes rounded to 1e-5. Anything that caches
    /// weights (which are expressed in a frame) must key them by this, not by the normal
    /// alone: near-vertical normals that round alike can have x axes turned far apart (the
    /// east fallback against `normalize(up x n)`), and weights must be in the basis's frame.
    pub fn key(&self) -> [i64; 6] {
        let (x, z) = ((self.x * 1e5).round(), (self.z * 1e5).round());
        [x.x, x.y, x.z, z.x, z.y, z.z].map(|v| v as i64)
    }

    /// World direction of the local angles `(a, d)`.
    #[inline]
    pub fn direction(&self, a: f64, d: f64) -> DVec3 {
        let (sa, ca) = a.sin_cos();
        let (sd, cd) = d.sin_cos();
        self.x * ca + self.y * (sa * cd) + self.z * (sa * sd)
    }

    /// Components of a world vector in this frame (`z` component = cosine to the normal).
    #[inline]
    pub fn to_local(&self, v: DVec3) -> DVec3 {
        DVec3::new(v.dot(self.x), v.dot(self.y), v.dot(self.z))
    }

    /// World vector of local components.
    #[inline]
    pub fn to_world(&self, v: DVec3) -> DVec3 {
        self.x * v.x + self.y * v.y + self.z * v.z
    }

    /// Local angles `(a, d)` of a world direction, or `None` below the tangent plane.
    pub fn angles(&self, dir: DVec3) -> Option<(f64, f64)> {
        let l = self.to_local(dir.normalize());
        if l.z < 0.0 {
            return None;
        }
        let a = l.x.clamp(-1.0, 1.0).acos();
        let d = l.z.atan2(l.y);
        Some((a, d.clamp(0.0, std::f64::consts::PI)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    #[test]
    fn frame_is_orthonormal_and_right_handed_for_extreme_normals() {
        for n in [
            DVec3::Y,
            DVec3::NEG_Y,
            DVec3::X,
            DVec3::NEG_Z,
            DVec3::new(1e-12, 1.0, 0.0),
            DVec3::new(0.3, -0.2, 0.9),
        ] {
            let f = LocalFrame::new(n).unwrap();
            for (u, v) in [(f.x, f.y), (f.y, f.z), (f.x, f.z)] {
                assert!(u.dot(v).abs() < 1e-12);
            }
            assert!((f.x.cross(f.y) - f.z).length() < 1e-12);
            assert!((f.z - n.normalize()).length() < 1e-12);
        }
    }

    #[test]
    fn wall_horizon_is_the_plane_d_half_pi() {
        let f = LocalFrame::new(DVec3::Z).unwrap();
        assert!(f.x.y.abs() < 1e-15, "x is horizontal");
        for a in [0.1, 1.0, 2.5] {
            assert!(f.direction(a, FRAC_PI_2).y.abs() < 1e-12);
            assert!(f.direction(a, 0.3).y > 0.0, "d < pi/2 looks up");
        }
    }

    #[test]
    fn angles_invert_direction() {
        let f = LocalFrame::new(DVec3::new(0.2, 0.5, -0.7)).unwrap();
        for (a, d) in [(0.3, 0.2), (1.5, 1.5), (3.0, 2.9)] {
            let (a2, d2) = f.angles(f.direction(a, d)).unwrap();
            assert!((a - a2).abs() < 1e-12 && (d - d2).abs() < 1e-12);
        }
        assert!(f.angles(-f.z).is_none());
        let _ = PI;
    }

    #[test]
    fn shared_frame_covers_the_sky() {
        assert!(
            (SHARED.x.cross(SHARED.y) - SHARED.z).length() < 1e-15,
            "right-handed"
        );
        for (a, d) in [(0.1, 0.1), (1.5, 1.5), (3.0, 3.0)] {
            assert!(SHARED.direction(a, d).dot(UP) > 0.0);
        }
        assert_eq!(shared(UP), DVec3::Z);
        assert_eq!(shared(NORTH), DVec3::Y);
    }

    #[test]
    fn rejects_degenerate_normals() {
        assert!(LocalFrame::new(DVec3::ZERO).is_err());
        assert!(LocalFrame::new(DVec3::new(f64::NAN, 1.0, 0.0)).is_err());
    }
}
