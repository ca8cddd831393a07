//! Small analytic scenes for tests and benchmarks: axis-aligned boxes as occluders, with exact
//! ray tests, so visibility can be computed independently of any BVH.

use glam::DVec3;

/// An axis-aligned box occluder.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: DVec3,
    pub max: DVec3,
}

impl Aabb {
    pub fn new(min: DVec3, max: DVec3) -> Self {
        Self { min, max }
    }

    /// Whether the ray `origin + t dir`, `t > 0`, hits the box (slab test).
    pub fn hit(&self, origin: DVec3, dir: DVec3) -> bool {
        let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
        for k in 0..3 {
            let (o, d) = (origin[k], dir[k]);
            if d.abs() < 1e-300 {
                if o < self.min[k] || o > self.max[k] {
                    return false;
                }
                continue;
            }
            let (mut a, mut b) = ((self.min[k] - o) / d, (self.max[k] - o) / d);
            if a > b {
                std::mem::swap(&mut a, &mut b);
            }
            t0 = t0.max(a);
            t1 = t1.min(b);
            if t0 > t1 {
                return false;
            }
        }
        t1 > 0.0
    }
}

/// A set of box occluders seen from one point.
#[derive(Clone, Debug, Default)]
pub struct BoxScene {
    pub boxes: Vec<Aabb>,
}

impl BoxScene {
    /// Whether the sky is visible from `origin` along `dir`.
    pub fn visible(&self, origin: DVec3, dir: DVec3) -> bool {
        !self.boxes.iter().any(|b| b.hit(origin, dir))
    }
}

/// The 12 triangles of a box's six faces (outward winding), for triangle scenes.
pub fn box_triangles(b: &Aabb) -> Vec<[glam::Vec3; 3]> {
    let (lo, hi) = (b.min.as_vec3(), b.max.as_vec3());
    let c = |i: u32| {
        glam::Vec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        )
    };
    // Faces as corner-index quads, counter-clockwise seen from outside.
    let quads = [
        [0, 4, 6, 2], // -X
        [1, 3, 7, 5], // +X
        [0, 1, 5, 4], // -Y
        [2, 6, 7, 3], // +Y
        [0, 2, 3, 1], // -Z
        [4, 5, 7, 6], // +Z
    ];
    quads
        .iter()
        .flat_map(|q| [[c(q[0]), c(q[1]), c(q[2])], [c(q[0]), c(q[2]), c(q[3])]])
        .collect()
}

/// Panics unless two lists of visible sections have the same count and every end agrees within
/// `tol` radians; `what` names the line in the message.
/// A seeded xorshift64 generator of uniform `f32` in `[0, 1)`, for tests' random scenes.
pub fn xorshift(mut seed: u64) -> impl FnMut() -> f32 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f32 / (1u64 << 53) as f32
    }
}

/// [`box_triangles`] with every face subdivided `k x k` (two triangles a cell, outward).
pub fn subdivided_box_triangles(b: &Aabb, k: usize) -> Vec<[glam::Vec3; 3]> {
    use glam::Vec3;
    let (lo, hi) = (b.min.as_vec3(), b.max.as_vec3());
    let size = hi - lo;
    let mut out = Vec::new();
    // Each face: a corner and two edges whose cross product points out.
    let faces = [
        (lo, Vec3::Z * size.z, Vec3::Y * size.y),
        (
            Vec3::new(hi.x, lo.y, lo.z),
            Vec3::Y * size.y,
            Vec3::Z * size.z,
        ),
        (lo, Vec3::X * size.x, Vec3::Z * size.z),
        (
            Vec3::new(lo.x, hi.y, lo.z),
            Vec3::Z * size.z,
            Vec3::X * size.x,
        ),
        (lo, Vec3::Y * size.y, Vec3::X * size.x),
        (
            Vec3::new(lo.x, lo.y, hi.z),
            Vec3::X * size.x,
            Vec3::Y * size.y,
        ),
    ];
    for (o, u, v) in faces {
        let p = |i: usize, j: usize| o + u * (i as f32 / k as f32) + v * (j as f32 / k as f32);
        for i in 0..k {
            for j in 0..k {
                out.push([p(i, j), p(i + 1, j), p(i + 1, j + 1)]);
                out.push([p(i, j), p(i + 1, j + 1), p(i, j + 1)]);
            }
        }
    }
    out
}

pub fn assert_same_sections(got: &[(f64, f64)], want: &[(f64, f64)], tol: f64, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: {got:?} vs {want:?}");
    for (a, b) in got.iter().zip(want) {
        assert!(
            (a.0 - b.0).abs() < tol && (a.1 - b.1).abs() < tol,
            "{what}: {got:?} vs {want:?}"
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slab_test() {
        let b = Aabb::new(DVec3::new(1.0, 0.0, -1.0), DVec3::new(2.0, 1.0, 1.0));
        assert!(b.hit(DVec3::ZERO, DVec3::new(1.0, 0.2, 0.0).normalize()));
        assert!(!b.hit(DVec3::ZERO, DVec3::new(1.0, 1.5, 0.0).normalize()));
        assert!(!b.hit(DVec3::ZERO, DVec3::new(-1.0, 0.2, 0.0).normalize()));
        assert!(!b.hit(DVec3::new(0.0, 0.5, 0.0), DVec3::Y));
    }
}
