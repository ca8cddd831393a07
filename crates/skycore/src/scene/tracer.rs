//! Ray queries against a [`Scene`]: an obvhs compressed-wide BVH (CWBVH) over the triangles,
//! closest hits for primary rays and any-hit occlusion for visibility and shadows. Triangles
//! are two-sided.

use std::time::Duration;

use std::f64::consts::PI;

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

/// Largest vertex coordinate a scene may have (metres).
pub const MAX_COORDINATE: f32 = 1.0e12;

impl Tracer {
    /// Builds the BVH. Fails on a scene without triangles, with non-finite vertices or with
    /// vertices beyond [`MAX_COORDINATE`].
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

/// Hit mask of the children of `node` whose boxes the plane `m · (q - o) = 0` crosses (the
/// node test of a plane query, in the form the `traverse!` macro expects).
#[inline(always)]
fn plane_hitmask(node: &obvhs::cwbvh::node::CwBvhNode, o: Vec3A, m: Vec3A, oct_inv4: u32) -> u32 {
    let (child_bits8, bit_index8) = node.get_child_and_index_bits(oct_inv4);
    let mut hit_mask = 0;
    let am = m.abs();
    for child in 0..8 {
        let b = node.child_aabb(child);
        let c = 0.5 * (b.min + b.max) - o;
        let e = 0.5 * (b.max - b.min);
        if m.dot(c).abs() <= am.dot(e) {
            let child_bits = obvhs::cwbvh::node::extract_byte64(child_bits8, child);
            let bit_index = obvhs::cwbvh::node::extract_byte64(bit_index8, child);
            hit_mask |= child_bits << bit_index;
        }
    }
    hit_mask
}

impl Tracer {
    /// Exact visibility of the half-plane fan `s(a) = cos a x + sin a u`, `a ∈ [0, pi]`, from
    /// `origin` (Nishita's plane slicing, METHOD.md section 3): every triangle the plane
    /// through `origin` spanned by the unit, orthogonal `x` and `u` crosses is cut to a
    /// segment, each segment blocks the angles it subtends, and the visible sections are what
    /// the union of those leaves. Returns the sections and the number of triangles cut.
    pub fn slice_sections(&self, origin: Vec3A, x: Vec3A, u: Vec3A) -> (Vec<(f64, f64)>, usize) {
        use glam::UVec2;
        let m = x.cross(u);
        let mut blocked: Vec<(f64, f64)> = Vec::new();
        let mut cut = 0usize;
        let mut state = self.bvh.new_traversal(m);
        let mut node;
        obvhs::traverse!(
            self.bvh,
            node,
            state,
            plane_hitmask(node, origin, m, state.oct_inv4),
            {
                let t = &self.tris[state.primitive_id as usize];
                if let Some(iv) = subtended(t, origin, x, u, m) {
                    blocked.push(iv);
                    cut += 1;
                }
            }
        );
        (complement(blocked), cut)
    }
}

/// The angles `[a0, a1] ⊂ [0, pi]` that triangle `t` blocks in the half-plane fan, if any.
fn subtended(t: &Triangle, o: Vec3A, x: Vec3A, u: Vec3A, m: Vec3A) -> Option<(f64, f64)> {
    let v = [t.v0 - o, t.v1 - o, t.v2 - o];
    let s = v.map(|p| m.dot(p) as f64);
    if (s[0] > 0.0 && s[1] > 0.0 && s[2] > 0.0) || (s[0] < 0.0 && s[1] < 0.0 && s[2] < 0.0) {
        return None;
    }
    if s.iter().all(|&x| x == 0.0) {
        return None; // in the plane: no area to block
    }
    // Points where the triangle meets the plane, in plane coordinates (alpha, beta).
    let coords = |p: Vec3A| (p.dot(x) as f64, p.dot(u) as f64);
    let mut pts: [(f64, f64); 3] = [(0.0, 0.0); 3];
    let mut n = 0;
    for i in 0..3 {
        let j = (i + 1) % 3;
        if s[i] == 0.0 {
            if n < 3 {
                pts[n] = coords(v[i]);
                n += 1;
            }
        } else if s[i] * s[j] < 0.0 {
            let f = (s[i] / (s[i] - s[j])) as f32;
            if n < 3 {
                pts[n] = coords(v[i] + (v[j] - v[i]) * f);
                n += 1;
            }
        }
    }
    if n < 2 {
        return None;
    }
    let (mut p0, mut p1) = (pts[0], pts[1]);
    // Keep the part with beta >= 0 (the fan's side).
    if p0.1 < 0.0 && p1.1 < 0.0 {
        return None;
    }
    if p0.1 < 0.0 || p1.1 < 0.0 {
        if p0.1 < 0.0 {
            std::mem::swap(&mut p0, &mut p1);
        }
        let f = p0.1 / (p0.1 - p1.1);
        p1 = (p0.0 + f * (p1.0 - p0.0), 0.0);
    }
    let a0 = p0.1.atan2(p0.0).clamp(0.0, PI);
    let a1 = p1.1.atan2(p1.0).clamp(0.0, PI);
    let (lo, hi) = if a0 <= a1 { (a0, a1) } else { (a1, a0) };
    // A segment through the origin itself blocks nothing we can see past.
    let through = (p0.0 * p1.1 - p0.1 * p1.0).abs() < 1e-12 && p0.0 * p1.0 < 0.0;
    (!through && hi > lo).then_some((lo, hi))
}

/// `[0, pi]` minus the union of `blocked`; sections shorter than 1e-7 rad (cracks between
/// triangles that share an edge, from rounding) are dropped.
fn complement(mut blocked: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    blocked.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out = Vec::new();
    let mut at = 0.0;
    for (lo, hi) in blocked {
        if lo > at + 1e-7 {
            out.push((at, lo));
        }
        at = f64::max(at, hi);
    }
    if at < PI - 1e-7 {
        out.push((at, PI));
    }
    out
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
