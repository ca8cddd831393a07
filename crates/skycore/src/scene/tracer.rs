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
#[cfg(test)]
use std::f64::consts::PI;

use super::Scene;
use super::fan::{Blocked, Fan, FanBvh, FanWork, a_to_q};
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
    /// Binary BVH for exact fan (band line) queries with occlusion culling.
    fan: FanBvh,
}

/// Largest vertex coordinate a scene may have (metres).
pub const MAX_COORDINATE: f32 = 1.0e12;

impl Tracer {
    /// Builds the BVH. Fails on a scene without triangles, with non-finite vertices or with
    /// vertices beyond [`MAX_COORDINATE`].
    pub fn new(scene: &Scene) -> Result<Self> {
        Self::build(scene, true)
    }

    /// [`Tracer::new`] whose band lines cut every triangle on its own instead of coplanar
    /// neighbours merged into polygons (the same sections to rounding, [`super::coplanar`]):
    /// for comparisons.
    pub fn unmerged(scene: &Scene) -> Result<Self> {
        Self::build(scene, false)
    }

    /// Occluders of the band lines: triangles, and polygons of merged coplanar triangles.
    pub fn fan_occluders(&self) -> usize {
        self.fan.occluders()
    }

    fn build(scene: &Scene, merge: bool) -> Result<Self> {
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
        // Beyond this the BVH builder's surface areas overflow f32 (obvhs indexed out of bounds
        // on such a scene: found by fuzzing); no building is that large.
        if let Some((i, v)) = scene.triangles.iter().enumerate().find_map(|(i, t)| {
            t.iter()
                .find(|v| v.abs().max_element() > MAX_COORDINATE)
                .map(|v| (i, *v))
        }) {
            return Err(Error::Scene {
                path: scene.source.clone(),
                reason: format!(
                    "triangle {i} has a vertex at {v}, beyond {MAX_COORDINATE:e} m from the origin (are the model's units right?)"
                ),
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
        let fan = if merge {
            FanBvh::new(&tris)
        } else {
            FanBvh::unmerged(&tris)
        };
        Ok(Self {
            bvh,
            tris: ordered,
            ids,
            fan,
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

impl Tracer {
    /// Exact visibility of the half-plane fan `s(a) = cos a x + sin a u`, `a ∈ [0, pi]`, from
    /// `origin` (Nishita's plane slicing with occlusion culling, [`super::fan`]): `x` and `u`
    /// unit and orthogonal. Returns the visible sections and the work.
    pub fn slice_sections(&self, origin: Vec3A, x: Vec3A, u: Vec3A) -> (Vec<(f64, f64)>, FanWork) {
        let fan = Fan::new(origin.as_dvec3(), x.as_dvec3(), u.as_dvec3());
        self.fan.sections(&fan)
    }

    /// [`Tracer::slice_sections`] restricted to the angles `keep` (a point's tangent plane:
    /// the rest is blocked before the traversal, so occluders behind the surface are culled;
    /// `None`: nothing to trace), with occluder hints carried from line to line
    /// ([`FanBvh::block_hinted`]).
    pub fn slice_sections_hinted(
        &self,
        origin: Vec3A,
        x: Vec3A,
        u: Vec3A,
        keep: Option<(f64, f64)>,
        hint: &mut Vec<u32>,
    ) -> (Vec<(f64, f64)>, FanWork) {
        let Some((lo, hi)) = keep else {
            return (Vec::new(), FanWork::default());
        };
        let fan = Fan::new(origin.as_dvec3(), x.as_dvec3(), u.as_dvec3());
        let mut b = Blocked::new();
        if lo > 0.0 {
            b.insert(0.0, a_to_q(lo));
        }
        if hi < std::f64::consts::PI {
            b.insert(a_to_q(hi), 2.0);
        }
        let w = self.fan.block_hinted(&fan, &mut b, hint);
        (b.sections(), w)
    }

    /// Every triangle the plane cuts, without culling: the brute force the culled query is
    /// tested against.
    pub fn slice_sections_unculled(&self, origin: Vec3A, x: Vec3A, u: Vec3A) -> Vec<(f64, f64)> {
        let fan = Fan::new(origin.as_dvec3(), x.as_dvec3(), u.as_dvec3());
        self.fan.sections_unculled(&fan)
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
    fn plane_slices_agree_with_rays() {
        // A box east of the origin and a floating slab overhead: slice a few fans and
        // check every section end against rays either side of it.
        let mut tris = Vec::new();
        for (lo, hi) in [
            (Vec3::new(2.0, -1.0, -3.0), Vec3::new(4.0, 5.0, 3.0)),
            (Vec3::new(-3.0, 6.0, -1.0), Vec3::new(1.0, 6.5, 4.0)),
        ] {
            tris.extend(crate::test_util::box_triangles(
                &crate::test_util::Aabb::new(lo.as_dvec3(), hi.as_dvec3()),
            ));
        }
        let scene = Scene::from_triangles(tris, Material::gltf_default());
        let t = Tracer::new(&scene).unwrap();
        let o = Vec3A::new(0.0, 0.1, 0.0);
        for k in 0..12 {
            let d = (k as f32 + 0.5) * std::f32::consts::PI / 12.0;
            let x = Vec3A::X;
            let u = Vec3A::new(0.0, d.sin(), -d.cos()); // y = north (-Z), z = up
            let (sections, _) = t.slice_sections(o, x, u);
            let dir = |a: f64| x * a.cos() as f32 + u * a.sin() as f32;
            for &(lo, hi) in &sections {
                let mid = 0.5 * (lo + hi);
                assert!(t.sees_sky(o, dir(mid)), "d {d}: [{lo}, {hi}] mid blocked");
                for (e, outside) in [(lo, lo - 1e-4), (hi, hi + 1e-4)] {
                    if (1e-4..PI - 1e-4).contains(&e) {
                        assert!(!t.sees_sky(o, dir(outside)), "d {d}: end {e} not an edge");
                    }
                }
            }
        }
    }

    /// `count` random triangles of every size (0.05 to 3 m) in a 40 x 20 x 40 m block.
    fn soup(rnd: &mut impl FnMut() -> f32, count: usize) -> Vec<[Vec3; 3]> {
        (0..count)
            .map(|_| {
                let c = Vec3::new(rnd() * 40.0 - 20.0, rnd() * 20.0, rnd() * 40.0 - 20.0);
                let size = 0.05 + 3.0 * rnd() * rnd();
                let mut v = || c + (Vec3::new(rnd(), rnd(), rnd()) - 0.5) * size;
                [v(), v(), v()]
            })
            .collect()
    }

    /// A fan `(origin, x, u)` from a random point of the soup's block; `aligned`: `x` is +X.
    fn random_fan(rnd: &mut impl FnMut() -> f32, aligned: bool) -> (Vec3A, Vec3A, Vec3A) {
        let o = Vec3A::new(rnd() * 30.0 - 15.0, rnd() * 15.0, rnd() * 30.0 - 15.0);
        let x = if aligned {
            Vec3A::X
        } else {
            Vec3A::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5).normalize()
        };
        let w = Vec3A::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5);
        (o, x, (w - x * w.dot(x)).normalize())
    }

    /// A soup of random triangles of every size and fans from random points among them, each
    /// fan's culled sections against those of every triangle its plane cuts; `aligned`: the
    /// fans' `x` is +X (the shared frame, whose box test is [`super::super::fan`]'s rectangle).
    fn culled_fans_match_unculled(aligned: bool) {
        let mut rnd = crate::test_util::xorshift(0x2545_f491_4f6c_dd1d);
        let scene = Scene::from_triangles(soup(&mut rnd, 3000), Material::gltf_default());
        let t = Tracer::new(&scene).unwrap();
        let mut lines = 0;
        for _ in 0..300 {
            let (o, x, u) = random_fan(&mut rnd, aligned);
            let (culled, work) = t.slice_sections(o, x, u);
            let all = t.slice_sections_unculled(o, x, u);
            crate::test_util::assert_same_sections(&culled, &all, 1e-12, &format!("{o} {x} {u}"));
            lines += (!all.is_empty() && work.cuts > 0) as usize;
        }
        assert!(
            lines > 100,
            "too few lines saw both sky and triangles: {lines}"
        );
    }

    /// Boxes with faces subdivided into coplanar triangles (every third turned about a random
    /// axis: slanted faces, whose vertices are rounded off their planes and stay triangles)
    /// among a soup of random triangles: the merged occluders' sections against every
    /// triangle's, to 1e-12 rad.
    fn merged_fans_match_triangles(aligned: bool) {
        let mut rnd = crate::test_util::xorshift(0x9e37_79b9_7f4a_7c15);
        let mut tris = Vec::new();
        // Occluders expected: a face of an unturned box is one rectangle.
        let mut expected = 0;
        for b in 0..40 {
            let lo = Vec3::new(rnd() * 40.0 - 20.0, rnd() * 4.0, rnd() * 40.0 - 20.0);
            let size = Vec3::new(1.0 + 6.0 * rnd(), 1.0 + 12.0 * rnd(), 1.0 + 6.0 * rnd());
            let k = 1 + (rnd() * 8.0) as usize;
            let faces = crate::test_util::subdivided_box_triangles(
                &crate::test_util::Aabb::new(lo.as_dvec3(), (lo + size).as_dvec3()),
                k,
            );
            let turn = if b % 3 == 0 {
                let axis = Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5).normalize();
                glam::Quat::from_axis_angle(axis, rnd() * 3.0)
            } else {
                glam::Quat::IDENTITY
            };
            let c = lo + 0.5 * size;
            expected += if b % 3 == 0 { faces.len() } else { 6 };
            tris.extend(faces.into_iter().map(|t| t.map(|v| c + turn * (v - c))));
        }
        tris.extend(soup(&mut rnd, 500));
        let scene = Scene::from_triangles(tris, Material::gltf_default());
        let merged = Tracer::new(&scene).unwrap();
        let each = Tracer::unmerged(&scene).unwrap();
        assert_eq!(each.fan_occluders(), scene.triangles.len());
        assert_eq!(merged.fan_occluders(), expected + 500);
        let (mut lines, mut fewer) = (0, 0);
        for _ in 0..400 {
            let (o, x, u) = random_fan(&mut rnd, aligned);
            let (got, wm) = merged.slice_sections(o, x, u);
            let (want, wt) = each.slice_sections(o, x, u);
            crate::test_util::assert_same_sections(&got, &want, 1e-12, &format!("{o} {x} {u}"));
            // And the merged brute force (every occluder the plane cuts) agrees.
            let all = merged.slice_sections_unculled(o, x, u);
            crate::test_util::assert_same_sections(&all, &got, 1e-12, &format!("{o} {x} {u}"));
            lines += (!want.is_empty() && wt.cuts > 0) as usize;
            fewer += (wm.cuts < wt.cuts) as usize;
        }
        assert!(lines > 100, "too few lines saw both sky and faces: {lines}");
        assert!(
            fewer > 100,
            "merging cut fewer occluders on only {fewer} lines"
        );
    }

    #[test]
    fn merged_coplanar_faces_block_what_their_triangles_block() {
        merged_fans_match_triangles(false);
    }

    #[test]
    fn merged_coplanar_faces_block_what_their_triangles_block_in_the_shared_frame() {
        merged_fans_match_triangles(true);
    }

    #[test]
    fn culled_fans_equal_every_cut_triangle() {
        // Culling (front to back, skipping hidden nodes) must not change a single section.
        culled_fans_match_unculled(false);
    }

    #[test]
    fn culled_shared_frame_fans_equal_every_cut_triangle() {
        // The same with the rectangle test of boxes that the shared frame's planes allow.
        culled_fans_match_unculled(true);
    }

    #[test]
    fn fan_sections_are_exact_for_a_thin_slit() {
        // Two walls 1 mm apart, 10 m away: the slit subtends 1e-4 rad, far below any march
        // step, and the plane query finds it exactly.
        let mut tris = Vec::new();
        for (lo, hi) in [
            (Vec3::new(10.0, -5.0, -5.0), Vec3::new(10.5, 5.0, -0.0005)),
            (Vec3::new(10.0, -5.0, 0.0005), Vec3::new(10.5, 5.0, 5.0)),
        ] {
            tris.extend(crate::test_util::box_triangles(
                &crate::test_util::Aabb::new(lo.as_dvec3(), hi.as_dvec3()),
            ));
        }
        let scene = Scene::from_triangles(tris, Material::gltf_default());
        let t = Tracer::new(&scene).unwrap();
        // Fan in the horizontal plane from the origin, x = +Z, u = +X: the slit is at a = pi/2.
        let (s, _) = t.slice_sections(Vec3A::ZERO, Vec3A::Z, Vec3A::X);
        let edge = 10.0f64.atan2(5.0); // the walls' near top corners
        let half = (0.0005f64).atan2(10.5); // the slit's far corners bound it
        let want = [
            (0.0, edge),
            (0.5 * PI - half, 0.5 * PI + half),
            (PI - edge, PI),
        ];
        assert_eq!(s.len(), 3, "{s:?}");
        for (g, w) in s.iter().zip(want) {
            assert!(
                (g.0 - w.0).abs() < 1e-9 && (g.1 - w.1).abs() < 1e-9,
                "{s:?} vs {want:?}"
            );
        }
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
