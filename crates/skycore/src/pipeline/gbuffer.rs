//! The G-buffer: one primary ray per pixel gives the visible surface point, its normal
//! (geometric, turned towards the eye: surfaces are two-sided), its material and its base
//! colour (texture sampled at the hit). Pixels whose ray escapes see the sky.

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
    /// Traces the primary rays. Fails on a bad size, and on a camera inside geometry (no pixel
    /// sees the sky and more than 90% of the hits are back faces).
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
                                    normal: n,
                                    material: scene.triangle_material[h.triangle],
                                    base: scene.base_color(h.triangle, h.bary),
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
        if sky == 0 && back * 10 > surfaces.len() * 9 {
            return Err(Error::Scene {
                path: scene.source.clone(),
                reason: format!(
                    "the camera at {} seems to be inside geometry: no pixel sees the sky and {:.0}% of the primary rays hit back faces",
                    camera.eye,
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

    /// Direction of pixel `i`'s primary ray.
    pub fn ray(&self, i: usize) -> DVec3 {
        self.camera
            .ray(i % self.width, i / self.width, self.width, self.height)
    }
}
