//! Ray queries against a [`Scene`]: an obvhs compressed-wide BVH (CWBVH) over the triangles,
//! closest hits for primary rays and any-hit occlusion for visibility and shadows. Triangles
//! are two-sided.

use std::time::Duration;

use glam::{Vec2, Vec3, Vec3A};
use obvhs::BvhBuildParams;
use obvhs::cwbvh::CwBvh;
use obvhs::cwbvh::builder::build_cwbvh_from_tris;
use obvhs::ray::{Ray, RayHit};
use obvhs::triangle::Triangle;

use super::Scene;
use crate::{Error, Result};

/// A closest hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Distance along the (unit) ray.
    pub t: f32,
    /// Index of the triangle in [`Scene::triangles`].
    pub triangle: usize,
    /// Barycentric coordinates of vertices 1 and 2.
    pub bary: Vec2,
}

/// The BVH of a scene.
pub struct Tracer {
    bvh: CwBvh,
    /// Triangles in BVH leaf order (no indirection in the inner loop).
    tris: Vec<Triangle>,
    /// Scene triangle index of each entry of `tris`.
    ids: Vec<u32>,
}

impl Tracer {
    /// Builds the BVH. Fails on a scene without triangles or with non-finite vertices.
    pub fn new(scene: &Scene) -> Result<Self> {
        if scene.triangles.is_empty() {
            return Err(Error::Scene {
                path: scene.source.clone(),
                reason: "it has no triangles".into(),
            });
        }
        if let Some(i) = scene
            .triangles
            .iter()
            .position(|t| t.iter().any(|v| !v.is_finite()))
        {
            return Err(Error::Scene {
                path: scene.source.clone(),
                reason: format!("triangle {i} has a non-finite vertex"),
            });
        }
        let tris: Vec<Triangle> = scene
            .triangles
            .iter()
            .map(|t| Triangle {
                v0: t[0].into(),
                v1: t[1].into(),
                v2: t[2].into(),
            })
            .collect();
        let bvh = build_cwbvh_from_tris(
            &tris,
            BvhBuildParams::medium_build(),
            &mut Duration::default(),
        );
        let ids: Vec<u32> = bvh.primitive_indices.clone();
        let ordered = ids.iter().map(|&i| tris[i as usize]).collect();
        Ok(Self {
            bvh,
            tris: ordered,
            ids,
        })
    }

    /// The closest hit along `origin + t dir`, `t > 0` (`dir` unit length).
    pub fn closest(&self, origin: Vec3, dir: Vec3) -> Option<Hit> {
        let ray = Ray::new(origin.into(), dir.into(), 0.0, f32::INFINITY);
        let mut hit = RayHit::none();
        if self
            .bvh
            .ray_traverse(ray, &mut hit, |r, id| self.tris[id].intersect(r))
        {
            let id = hit.primitive_id as usize;
            let tri = &self.tris[id];
            let bary = barycentric(tri, Vec3A::from(origin) + Vec3A::from(dir) * hit.t);
            Some(Hit {
                t: hit.t,
                triangle: self.ids[id] as usize,
                bary,
            })
        } else {
            None
        }
    }

    /// Whether anything blocks `origin + t dir` for `t` in `(0, tmax)`.
    #[inline]
    pub fn occluded(&self, origin: Vec3A, dir: Vec3A, tmax: f32) -> bool {
        let ray = Ray::new(origin, dir, 0.0, tmax);
        !self
            .bvh
            .ray_traverse_miss(ray, |r, id| self.tris[id].intersect(r))
    }

    /// Whether the sky is visible from `origin` in direction `dir` (nothing blocks the ray).
    #[inline]
    pub fn sees_sky(&self, origin: Vec3A, dir: Vec3A) -> bool {
        !self.occluded(origin, dir, f32::INFINITY)
    }
}

/// Barycentric coordinates `(b1, b2)` of `p` (on the triangle's plane) for vertices 1 and 2.
fn barycentric(t: &Triangle, p: Vec3A) -> Vec2 {
    let (e1, e2, q) = (t.v1 - t.v0, t.v2 - t.v0, p - t.v0);
    let (d11, d12, d22) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
    let (q1, q2) = (q.dot(e1), q.dot(e2));
    let den = d11 * d22 - d12 * d12;
    if den.abs() < f32::MIN_POSITIVE {
        return Vec2::ZERO;
    }
    Vec2::new((d22 * q1 - d12 * q2) / den, (d11 * q2 - d12 * q1) / den)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Material;

    fn quad(y: f32) -> Vec<[Vec3; 3]> {
        let (a, b, c, d) = (
            Vec3::new(-1.0, y, -1.0),
            Vec3::new(1.0, y, -1.0),
            Vec3::new(1.0, y, 1.0),
            Vec3::new(-1.0, y, 1.0),
        );
        vec![[a, b, c], [a, c, d]]
    }

    #[test]
    fn hits_from_both_sides_and_misses_beside() {
        let scene = Scene::from_triangles(quad(2.0), Material::gltf_default());
        let t = Tracer::new(&scene).unwrap();
        let h = t.closest(Vec3::ZERO, Vec3::Y).unwrap();
        assert!((h.t - 2.0).abs() < 1e-6);
        let h = t.closest(Vec3::new(0.2, 5.0, 0.3), Vec3::NEG_Y).unwrap();
        assert!((h.t - 3.0).abs() < 1e-6);
        assert!(t.occluded(Vec3A::ZERO, Vec3A::Y, f32::INFINITY));
        assert!(!t.occluded(Vec3A::ZERO, Vec3A::Y, 1.9));
        assert!(t.sees_sky(Vec3A::new(3.0, 0.0, 0.0), Vec3A::Y));
    }

    #[test]
    fn barycentrics_locate_the_hit() {
        let scene = Scene::from_triangles(quad(2.0), Material::gltf_default());
        let t = Tracer::new(&scene).unwrap();
        let p = Vec3::new(0.5, 0.0, -0.25);
        let h = t.closest(p, Vec3::Y).unwrap();
        let [a, b, c] = scene.triangles[h.triangle];
        let q = a * (1.0 - h.bary.x - h.bary.y) + b * h.bary.x + c * h.bary.y;
        assert!((q - (p + Vec3::Y * 2.0)).length() < 1e-5, "{q}");
    }

    #[test]
    fn empty_scene_is_an_error() {
        let scene = Scene::from_triangles(Vec::new(), Material::gltf_default());
        let e = Tracer::new(&scene).err().unwrap().to_string();
        assert!(e.contains("no triangles"), "{e}");
    }
}
