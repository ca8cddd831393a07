//! The G-buffer: one primary ray per pixel gives the visible surface point, its normal
//! (geometric, turned towards the eye: surfaces are two-sided), its material and its base
//! colour (texture filtered over the pixel's footprint). Pixels whose ray escapes see the sky.

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use crate::scene::{Camera, Scene, Tracer};
use crate::{Error, Result};

/// Largest image side accepted.
pub const MAX_SIDE: usize = 16384;

/// Marks a sky pixel in [`GBuffer::index`].
pub const SKY: u32 = u32::MAX;

/// A visible surface point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Surface {
    pub pos: Vec3,
    /// Unit geometric normal on the side of the eye.
    pub normal: Vec3,
    /// Scene material index.
    pub material: u32,
    /// Linear base colour (factor x texture).
    pub base: [f32; 3],
}

/// Per-pixel surfaces of one camera view.
#[derive(Clone, Debug, PartialEq)]
pub struct GBuffer {
    pub width: usize,
    pub height: usize,
    pub camera: Camera,
    /// Per pixel (row-major, top row first): index into `surfaces`, or [`SKY`].
    pub index: Vec<u32>,
    pub surfaces: Vec<Surface>,
}

/// Checks an image size.
pub fn check_size(width: usize, height: usize) -> Result<()> {
    if width == 0 || height == 0 || width > MAX_SIDE || height > MAX_SIDE {
        return Err(Error::Input(format!(
            "image size {width}x{height} is invalid: each side must be between 1 and {MAX_SIDE}"
        )));
    }
    Ok(())
}

impl GBuffer {
    /// Traces the primary rays. Fails on a bad size, and on a camera inside geometry (under 5%
    /// of the pixels see the sky and more than 90% of the hits are back faces).
    pub fn trace(
        scene: &Scene,
        tracer: &Tracer,
        camera: Camera,
        width: usize,
        height: usize,
    ) -> Result<Self> {
        check_size(width, height)?;
        let eye = camera.eye.as_vec3();
        let rows: Vec<Vec<(Option<Surface>, bool)>> = (0..height)
            .into_par_iter()
            .map(|y| {
                (0..width)
                    .map(|x| {
                        let dir = camera.ray(x, y, width, height).as_vec3();
                        match tracer.closest(eye, dir) {
                            None => (None, false),
                            Some(h) => {
                                let n = scene.normal(h.triangle);
                                let back = n.dot(dir) > 0.0;
                                let n = if n == Vec3::ZERO {
                                    -dir
                                } else if back {
                                    -n
                                } else {
                                    n
                                };
                                let s = Surface {
                                    pos: eye + dir * h.t,
                                    normal: canonical(n),
                                    material: scene.triangle_material[h.triangle],
                                    base: footprint_color(
                                        scene, &camera, h.triangle, h.bary, x, y, width, height,
                                    ),
                                };
                                (Some(s), back)
                            }
                        }
                    })
                    .collect()
            })
            .collect();
        let mut index = Vec::with_capacity(width * height);
        let mut surfaces = Vec::new();
        let mut back = 0usize;
        for (s, b) in rows.into_iter().flatten() {
            match s {
                Some(s) => {
                    index.push(surfaces.len() as u32);
                    surfaces.push(s);
                    back += b as usize;
                }
                None => index.push(SKY),
            }
        }
        let sky = width * height - surfaces.len();
        // (Rays slip through the shared edges of a closed mesh now and then, so "no sky" is
        // "under 5% sky".)
        if sky * 20 < width * height && back * 10 > surfaces.len() * 9 {
            return Err(Error::Scene {
                path: scene.source.clone(),
                reason: format!(
                    "the camera at {} seems to be inside geometry: {} pixels see the sky and {:.0}% of the primary rays hit back faces",
                    camera.eye,
                    sky,
                    100.0 * back as f64 / surfaces.len() as f64
                ),
            });
        }
        Ok(Self {
            width,
            height,
            camera,
            index,
            surfaces,
        })
    }

    /// Unit direction from a surface point towards the eye.
    pub fn view(&self, s: &Surface) -> DVec3 {
        (self.camera.eye - s.pos.as_dvec3()).normalize_or(s.normal.as_dvec3())
    }

    /// Snaps every normal to the nearest node of a grid of spacing `tolerance` (radians) on
    /// the sphere, [`snap_normal`]: the basis and the weights then share a few hundred
    /// normals instead of one per facet of a curved, decimated mesh, at the price of normals
    /// off by up to half the spacing. `tolerance = 0` leaves them as they are.
    pub fn snap_normals(&mut self, tolerance: f64) -> Result<()> {
        if !(0.0..=0.2).contains(&tolerance) {
            return Err(Error::Input(format!(
                "normal tolerance {} degrees is invalid: between 0 and 11.4",
                tolerance.to_degrees()
            )));
        }
        if tolerance > 0.0 {
            let eye = self.camera.eye.as_vec3();
            for s in &mut self.surfaces {
                let n = snap_normal(s.normal.as_dvec3(), tolerance).as_vec3();
                // Keep the snapped normal on the eye's side.
                s.normal = if n.dot(eye - s.pos) < 0.0 && s.normal.dot(eye - s.pos) >= 0.0 {
                    s.normal
                } else {
                    n
                };
            }
        }
        Ok(())
    }

    /// Direction of pixel `i`'s primary ray.
    pub fn ray(&self, i: usize) -> DVec3 {
        self.camera
            .ray(i % self.width, i / self.width, self.width, self.height)
    }
}

/// The base colour at a primary hit, its texture filtered over the pixel's footprint (ray
/// differentials: the next pixels' rays on the hit triangle's plane,
/// [`Scene::base_color_footprint`]).
#[allow(clippy::too_many_arguments)]
fn footprint_color(
    scene: &Scene,
    camera: &Camera,
    tri: usize,
    bary: glam::Vec2,
    x: usize,
    y: usize,
    width: usize,
    height: usize,
) -> [f32; 3] {
    if !scene.is_textured(tri) {
        return scene.base_color(tri, bary);
    }
    let eye = camera.eye.as_vec3();
    let at =
        |x: usize, y: usize| scene.plane_bary(tri, eye, camera.ray(x, y, width, height).as_vec3());
    scene.base_color_footprint(tri, bary, at(x + 1, y), at(x, y + 1))
}

/// `n` with components below 1e-6 set to zero (then renormalised): the f32 noise of a flat
/// roof's normal would otherwise give it a frame of its own ([`crate::frame::LocalFrame`]
/// turns x for any horizontal tilt) and a weight entry of its own.
pub fn canonical(n: Vec3) -> Vec3 {
    let c = Vec3::select(n.abs().cmplt(Vec3::splat(1e-6)), Vec3::ZERO, n);
    c.try_normalize().unwrap_or(n)
}

/// The node nearest to `n` of a grid on the sphere with spacing about `step` radians: rings of
/// constant angle from +Y (up) at multiples of a step that divides 90 degrees, and on each
/// ring a multiple of four nodes, so that up, down and the four horizontal axes are nodes
/// (axis-aligned walls and flat roofs keep their exact normals).
pub fn snap_normal(n: DVec3, step: f64) -> DVec3 {
    let n = n.normalize();
    let quarter = (std::f64::consts::FRAC_PI_2 / step).round().max(1.0);
    let dt = std::f64::consts::FRAC_PI_2 / quarter;
    let theta = n.y.clamp(-1.0, 1.0).acos();
    let ring = (theta / dt).round();
    let t = ring * dt;
    if t.sin() < 1e-9 {
        return DVec3::new(0.0, t.cos().signum(), 0.0);
    }
    let per_ring = 4.0
        * (std::f64::consts::TAU * t.sin() / (4.0 * step))
            .round()
            .max(1.0);
    let dp = std::f64::consts::TAU / per_ring;
    let phi = n.z.atan2(n.x);
    let p = (phi / dp).round() * dp;
    let (st, ct) = t.sin_cos();
    let v = DVec3::new(st * p.cos(), ct, st * p.sin());
    // Exact zeros on the axes (no 6e-17 from cos(pi/2)).
    DVec3::new(
        if v.x.abs() < 1e-12 { 0.0 } else { v.x },
        if v.y.abs() < 1e-12 { 0.0 } else { v.y },
        if v.z.abs() < 1e-12 { 0.0 } else { v.z },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn snapping_keeps_axes_and_stays_within_the_step() {
        let step = 2f64.to_radians();
        for axis in [
            DVec3::X,
            DVec3::NEG_X,
            DVec3::Y,
            DVec3::NEG_Y,
            DVec3::Z,
            DVec3::NEG_Z,
        ] {
            assert_eq!(snap_normal(axis, step), axis);
        }
        let mut k = 0u64;
        for i in 0..2000 {
            // A deterministic spread of directions.
            k = k
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let u = (k >> 11) as f64 / (1u64 << 53) as f64;
            let v = i as f64 * 0.618_033_988_749_895 % 1.0;
            let z = 2.0 * u - 1.0;
            let r = (1.0 - z * z).sqrt();
            let n = DVec3::new(
                r * (v * std::f64::consts::TAU).cos(),
                z,
                r * (v * std::f64::consts::TAU).sin(),
            );
            let s = snap_normal(n, step);
            assert!((s.length() - 1.0).abs() < 1e-12);
            assert!(s.dot(n).clamp(-1.0, 1.0).acos() < step, "{n} -> {s}");
        }
    }
}
