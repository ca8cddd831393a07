//! Exact visibility of a half-plane fan of directions by plane slicing with occlusion culling.
//!
//! A band line is the fan `s(a) = cos a x + sin a u`, `a ∈ [0, pi]`, from a point `o`: every
//! direction of the half-plane through `o` spanned by `x` and `u` on `u`'s side. A triangle the
//! plane crosses is cut to a segment, and the segment blocks the angles it subtends; the visible
//! sections are `[0, pi]` less the union of those angles (Nishita's plane slicing). That is exact
//! for the mesh as given, whatever the size of its features.
//!
//! Slicing every triangle the plane crosses costs what the plane cuts (150,000 triangles a line
//! on Sponza). This query keeps, front to back, the union of the angles blocked so far and skips
//! every BVH node whose cross-section with the plane subtends only angles that are already
//! blocked: the cost follows what is *visible* (the nearest occluders and the edges of the sky),
//! not what the plane cuts. The test is conservative (a node is skipped only when its whole
//! cross-section lies behind blocked angles), so culling changes no section.
//!
//! Angles are held as the *diamond angle* `q = 1 - alpha / (|alpha| + beta)` of the in-plane
//! coordinates `(alpha, beta) = ((p - o)·x, (p - o)·u)`, `beta >= 0`: it runs monotonically from
//! 0 (along `x`) to 2 (along `-x`) with `a`, needs no trigonometry, and is turned into `a` only
//! for the final sections.
//!
//! Precision: vertices are f32 (as the file stores them) and everything after subtracting `o` is
//! f64. The point where the plane crosses an edge is computed from the edge's two vertices in a
//! fixed order, so two triangles sharing an edge get the same point to the bit and leave no crack.

use glam::{DVec3, Vec3, Vec3A};
use obvhs::BvhBuildParams;
use obvhs::aabb::Aabb;
use obvhs::bvh2::Bvh2;
use obvhs::bvh2::builder::build_bvh2;
use obvhs::triangle::Triangle;

use super::coplanar::{self, MAX_CORNERS, Polygons};
use std::f64::consts::PI;
use std::time::Duration;

/// Work of one fan query (the cost model of the precompute).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FanWork {
    /// BVH nodes whose box the test was run on.
    pub nodes: u64,
    /// Occluders (triangles, merged polygons) cut by the plane and not already hidden.
    pub cuts: u64,
    /// Blocked intervals kept at the end (after merging).
    pub intervals: u64,
}

impl std::ops::AddAssign for FanWork {
    fn add_assign(&mut self, o: Self) {
        self.nodes += o.nodes;
        self.cuts += o.cuts;
        self.intervals += o.intervals;
    }
}

/// A binary BVH for fan queries (obvhs PLOC build) over the scene's triangles with coplanar
/// neighbours merged into convex polygons ([`coplanar`]: one cut per face a line crosses, not
/// one per triangle of it), in leaf order as the f32 vertices the scene holds (half the memory
/// of f64 ones, so more of a real model stays in cache; widening to f64 is exact).
pub struct FanBvh {
    bvh: Bvh2,
    polys: Polygons,
}

/// The union of blocked diamond-angle intervals: sorted, disjoint, merged where they touch.
#[derive(Clone, Debug, Default)]
pub struct Blocked {
    iv: Vec<(f64, f64)>,
}

/// Diamond angle range of the whole fan.
const Q_MAX: f64 = 2.0;
/// Blocked intervals closer than this (in q) are merged; a visible gap this narrow is a rounding
/// crack, not sky (2e-12 in q is below 1e-11 rad).
const MERGE: f64 = 2e-12;

impl Blocked {
    /// Nothing blocked.
    pub fn new() -> Self {
        Self { iv: Vec::new() }
    }

    /// Whether `[lo, hi]` is wholly blocked.
    #[inline]
    pub fn covers(&self, lo: f64, hi: f64) -> bool {
        // Last interval starting at or before lo.
        let k = self.iv.partition_point(|x| x.0 <= lo);
        k > 0 && self.iv[k - 1].1 >= hi
    }

    /// Whether the whole fan is blocked.
    #[inline]
    pub fn full(&self) -> bool {
        self.iv.len() == 1 && self.iv[0].0 <= 0.0 && self.iv[0].1 >= Q_MAX
    }

    /// Adds `[lo, hi]` (clamped to the fan) and merges.
    pub fn insert(&mut self, lo: f64, hi: f64) {
        let (lo, hi) = (lo.max(0.0), hi.min(Q_MAX));
        if hi < lo {
            return;
        }
        // First interval that could touch [lo, hi]: ends at or after lo - MERGE.
        let i = self.iv.partition_point(|x| x.1 < lo - MERGE);
        // One past the last that starts at or before hi + MERGE.
        let j = self.iv.partition_point(|x| x.0 <= hi + MERGE);
        if i >= j {
            self.iv.insert(i, (lo, hi));
        } else {
            let nlo = lo.min(self.iv[i].0);
            let nhi = hi.max(self.iv[j - 1].1);
            self.iv[i] = (nlo, nhi);
            self.iv.drain(i + 1..j);
        }
    }

    /// Number of disjoint intervals.
    pub fn len(&self) -> usize {
        self.iv.len()
    }

    /// Whether nothing is blocked.
    pub fn is_empty(&self) -> bool {
        self.iv.is_empty()
    }

    /// The visible sections in `a` (radians): `[0, pi]` less the union.
    pub fn sections(&self) -> Vec<(f64, f64)> {
        let mut out = Vec::with_capacity(self.iv.len() + 1);
        let mut at = 0.0;
        for &(lo, hi) in &self.iv {
            if lo > at {
                out.push((q_to_a(at), q_to_a(lo)));
            }
            at = f64::max(at, hi);
        }
        if at < Q_MAX {
            out.push((q_to_a(at), PI));
        }
        out.retain(|s| s.1 > s.0);
        out
    }
}

/// Diamond angle of the in-plane point `(alpha, beta)`, `beta >= 0`, not the origin.
#[inline]
fn diamond(alpha: f64, beta: f64) -> f64 {
    1.0 - alpha / (alpha.abs() + beta)
}

/// The fan angle `a` of a diamond angle.
#[inline]
pub fn q_to_a(q: f64) -> f64 {
    if q <= 0.0 {
        return 0.0;
    }
    if q >= Q_MAX {
        return PI;
    }
    let alpha = 1.0 - q;
    let beta = 1.0 - alpha.abs();
    beta.atan2(alpha)
}

/// The diamond angle of the fan angle `a ∈ [0, pi]`.
#[inline]
pub fn a_to_q(a: f64) -> f64 {
    let (s, c) = a.sin_cos();
    diamond(c, s.max(0.0))
}

/// In-plane points of a convex set, gathered to find the angles it subtends from the origin.
struct Span {
    lo: f64,
    hi: f64,
    /// Extent on the line `beta = 0` of the set's crossing of it (hull of the crossing points).
    cross_lo: f64,
    cross_hi: f64,
    any_up: bool,
}

impl Span {
    fn new() -> Self {
        Self {
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
            cross_lo: f64::INFINITY,
            cross_hi: f64::NEG_INFINITY,
            any_up: false,
        }
    }

    /// The diamond-angle range `[lo, hi]` the convex hull of `pts` (in-plane, `(alpha, beta)`)
    /// subtends on the fan's side, `None` if it has nothing there, `Some((0, 2))` if it holds
    /// the origin.
    fn of(pts: &[(f64, f64)]) -> Option<(f64, f64)> {
        let mut s = Span::new();
        for &(al, be) in pts {
            if be >= 0.0 {
                s.any_up = true;
                if be == 0.0 {
                    s.cross_lo = s.cross_lo.min(al);
                    s.cross_hi = s.cross_hi.max(al);
                }
                if al != 0.0 || be != 0.0 {
                    let q = diamond(al, be);
                    s.lo = s.lo.min(q);
                    s.hi = s.hi.max(q);
                } else {
                    return Some((0.0, Q_MAX));
                }
            }
        }
        if !s.any_up {
            return None;
        }
        // Crossings of beta = 0 between points on either side.
        for &(a0, b0) in pts.iter().filter(|p| p.1 > 0.0) {
            for &(a1, b1) in pts.iter().filter(|p| p.1 < 0.0) {
                let t = b0 / (b0 - b1);
                let al = a0 + t * (a1 - a0);
                s.cross_lo = s.cross_lo.min(al);
                s.cross_hi = s.cross_hi.max(al);
            }
        }
        if s.cross_lo <= s.cross_hi {
            if s.cross_lo <= 0.0 && s.cross_hi >= 0.0 {
                return Some((0.0, Q_MAX));
            }
            if s.cross_lo > 0.0 {
                s.lo = 0.0;
            } else {
                s.hi = Q_MAX;
            }
        }
        Some((s.lo, s.hi))
    }
}

/// A fan query's plane and in-plane axes, relative to its origin.
#[derive(Clone, Copy, Debug)]
pub struct Fan {
    pub origin: DVec3,
    pub x: DVec3,
    pub u: DVec3,
    m: DVec3,
    /// `x` is the world's +X axis (the shared frame's east): every box's cross-section is then
    /// a rectangle in the plane's coordinates ([`box_span_aligned`]).
    aligned: bool,
}

impl Fan {
    /// The fan from `origin` spanned by unit, orthogonal `x` and `u`.
    pub fn new(origin: DVec3, x: DVec3, u: DVec3) -> Self {
        Self {
            origin,
            x,
            u,
            m: x.cross(u),
            aligned: x == DVec3::X,
        }
    }

    /// `(signed distance to the plane, alpha, beta)` of a point.
    #[inline]
    fn coords(&self, p: DVec3) -> (f64, f64, f64) {
        let r = p - self.origin;
        (self.m.dot(r), self.x.dot(r), self.u.dot(r))
    }
}

/// Crossing of the plane by the edge `(p, sp)`–`(q, sq)` (signed distances of opposite sign),
/// computed in a fixed vertex order so that triangles sharing the edge agree to the bit.
#[inline]
fn edge_point(p: (f64, f64, f64), q: (f64, f64, f64)) -> (f64, f64) {
    let (p, q) = if (p.1, p.2) <= (q.1, q.2) {
        (p, q)
    } else {
        (q, p)
    };
    let t = p.0 / (p.0 - q.0);
    (p.1 + t * (q.1 - p.1), p.2 + t * (q.2 - p.2))
}

/// Corners `(x, y, z)` bits of the 12 edges of a box: pairs of corner indices.
const BOX_EDGES: [(usize, usize); 12] = [
    (0, 1),
    (2, 3),
    (4, 5),
    (6, 7),
    (0, 2),
    (1, 3),
    (4, 6),
    (5, 7),
    (0, 4),
    (1, 5),
    (2, 6),
    (3, 7),
];

/// The diamond-angle range of the cross-section of a box with the fan's plane, `None` if the
/// plane misses it or the section lies wholly on the far side of the fan's base line.
#[inline]
fn box_span(fan: &Fan, min: Vec3A, max: Vec3A) -> Option<(f64, f64)> {
    if fan.aligned {
        return box_span_aligned(fan, min, max);
    }
    let (mn, mx) = (min.as_dvec3(), max.as_dvec3());
    let mut c = [(0.0, 0.0, 0.0); 8];
    let (mut pos, mut neg) = (false, false);
    for (i, ci) in c.iter_mut().enumerate() {
        let p = DVec3::new(
            if i & 1 == 0 { mn.x } else { mx.x },
            if i & 2 == 0 { mn.y } else { mx.y },
            if i & 4 == 0 { mn.z } else { mx.z },
        );
        *ci = fan.coords(p);
        pos |= ci.0 >= 0.0;
        neg |= ci.0 <= 0.0;
    }
    if !(pos && neg) {
        return None;
    }
    let mut pts = [(0.0, 0.0); 20];
    let mut n = 0;
    for ci in &c {
        if ci.0 == 0.0 {
            pts[n] = (ci.1, ci.2);
            n += 1;
        }
    }
    for &(i, j) in &BOX_EDGES {
        let (p, q) = (c[i], c[j]);
        if p.0 != 0.0 && q.0 != 0.0 && (p.0 < 0.0) != (q.0 < 0.0) {
            pts[n] = edge_point(p, q);
            n += 1;
        }
    }
    Span::of(&pts[..n])
}

/// Relative widening of a box before [`box_span_aligned`] cuts it: the slab divisions round, and
/// a cull test may only ever be wider than the exact section, never narrower.
const BOX_PAD: f64 = 1e-9;

/// [`box_span`] for a fan whose `x` is the world's +X axis (`fan.aligned`, every line of the
/// shared frame). The plane contains the box's x edges, so its cross-section is the rectangle
/// `[x0, x1] - o.x` in `alpha` times the chord that the plane's trace (the line
/// `o + beta u` in the y-z projection) cuts from the box's y-z rectangle, found by the two slab
/// tests of a 2-D ray. The angles it subtends are those of two of its corners: `q` falls as
/// `alpha` grows, and as `beta` grows where `alpha < 0` but rises where `alpha > 0`.
#[inline]
fn box_span_aligned(fan: &Fan, min: Vec3A, max: Vec3A) -> Option<(f64, f64)> {
    let o = fan.origin;
    let pad = BOX_PAD * (1.0 + o.abs().max_element());
    let (mn, mx) = (min.as_dvec3() - pad, max.as_dvec3() + pad);
    let (mut b0, mut b1) = (f64::NEG_INFINITY, f64::INFINITY);
    for (lo, hi, p, u) in [(mn.y, mx.y, o.y, fan.u.y), (mn.z, mx.z, o.z, fan.u.z)] {
        if u == 0.0 {
            if p < lo || p > hi {
                return None;
            }
        } else {
            let (t0, t1) = ((lo - p) / u, (hi - p) / u);
            let (t0, t1) = if t0 <= t1 { (t0, t1) } else { (t1, t0) };
            b0 = b0.max(t0);
            b1 = b1.min(t1);
        }
    }
    if b0 > b1 || b1 < 0.0 {
        return None;
    }
    let (a0, a1) = (mn.x - o.x, mx.x - o.x);
    if b0 <= 0.0 {
        // Reaches the fan's base line: a = 0 (alpha > 0), a = pi (alpha < 0) or both.
        if a0 <= 0.0 && a1 >= 0.0 {
            return Some((0.0, Q_MAX));
        }
        return Some(if a0 > 0.0 {
            (0.0, diamond(a0, b1))
        } else {
            (diamond(a1, b1), Q_MAX)
        });
    }
    let lo = diamond(a1, if a1 > 0.0 { b0 } else { b1 });
    let hi = diamond(a0, if a0 > 0.0 { b1 } else { b0 });
    Some((lo, hi))
}

/// The diamond-angle interval a convex polygon blocks in the fan, if any: the span of the
/// segment the plane cuts from it ([`triangle_span`] for three corners).
#[inline]
fn polygon_span(fan: &Fan, corners: &[Vec3]) -> Option<(f64, f64)> {
    if let [a, b, c] = corners {
        return triangle_span(fan, &[*a, *b, *c]);
    }
    let n = corners.len();
    debug_assert!(n <= MAX_CORNERS, "a merged polygon of {n} corners");
    let mut c = [(0.0, 0.0, 0.0); MAX_CORNERS];
    let (mut pos, mut neg, mut on) = (false, false, false);
    for (ci, v) in c.iter_mut().zip(corners) {
        *ci = fan.coords(v.as_dvec3());
        pos |= ci.0 > 0.0;
        neg |= ci.0 < 0.0;
        on |= ci.0 == 0.0;
    }
    // As for a triangle: nothing when wholly on one side or in the plane; an edge in the plane
    // blocks what it subtends, a corner alone nothing (below).
    let (crosses, touches) = (pos && neg, on && (pos || neg));
    if !(crosses || touches) {
        return None;
    }
    let mut pts = [(0.0, 0.0); MAX_CORNERS];
    let m = cut_points(&c[..n], &mut pts);
    if m < 2 {
        return None;
    }
    segment_span(&pts[..m])
}

/// Where the fan's plane cuts the boundary of a convex polygon whose corners have the fan
/// coordinates `c` (in order): its corners in the plane and the crossings of the edges whose
/// ends lie on either side ([`edge_point`]), at most `pts.len()` of them; their count.
#[inline(always)]
fn cut_points(c: &[(f64, f64, f64)], pts: &mut [(f64, f64)]) -> usize {
    let n = c.len();
    let mut m = 0;
    for i in 0..n {
        let j = if i + 1 == n { 0 } else { i + 1 };
        if c[i].0 == 0.0 {
            pts[m] = (c[i].1, c[i].2);
            m += 1;
        } else if c[j].0 != 0.0 && (c[i].0 < 0.0) != (c[j].0 < 0.0) {
            pts[m] = edge_point(c[i], c[j]);
            m += 1;
        }
        if m == pts.len() {
            break;
        }
    }
    m
}

/// The angles the segment through the cut points `pts` (at least two) blocks. A segment through
/// the origin itself (an adjacent face of the surface the point lies on) blocks only the two
/// directions along it: nothing that can be seen past.
#[inline(always)]
fn segment_span(pts: &[(f64, f64)]) -> Option<(f64, f64)> {
    match Span::of(pts) {
        Some((lo, hi)) if hi > lo && !(lo == 0.0 && hi == Q_MAX) => Some((lo, hi)),
        _ => None,
    }
}

/// The diamond-angle interval a triangle blocks in the fan, if any (module docs).
#[inline]
fn triangle_span(fan: &Fan, t: &[Vec3; 3]) -> Option<(f64, f64)> {
    // Spelled out: `t.map` compiled to an out-of-line call on this hottest path.
    let c = [
        fan.coords(t[0].as_dvec3()),
        fan.coords(t[1].as_dvec3()),
        fan.coords(t[2].as_dvec3()),
    ];
    let (s0, s1, s2) = (c[0].0, c[1].0, c[2].0);
    if (s0 > 0.0 && s1 > 0.0 && s2 > 0.0) || (s0 < 0.0 && s1 < 0.0 && s2 < 0.0) {
        return None;
    }
    if s0 == 0.0 && s1 == 0.0 && s2 == 0.0 {
        return None; // in the plane: no area to block
    }
    let mut pts = [(0.0, 0.0); 3];
    if cut_points(&c, &mut pts) < 2 {
        return None; // touches the plane at one vertex
    }
    segment_span(&pts[..2])
}

/// Squared distance from `p` to a box (0 inside).
#[inline]
fn box_dist2(p: DVec3, min: Vec3A, max: Vec3A) -> f64 {
    let (mn, mx) = (min.as_dvec3(), max.as_dvec3());
    let d = (mn - p).max(DVec3::ZERO).max(p - mx);
    d.length_squared()
}

impl FanBvh {
    /// Builds the BVH over `tris` (the scene's triangles, already validated finite), coplanar
    /// neighbours merged ([`coplanar::merge`]).
    pub fn new(tris: &[Triangle]) -> Self {
        Self::of(coplanar::merge(&Self::corners(tris)))
    }

    /// [`FanBvh::new`] with every triangle on its own (the same sections to rounding; for
    /// comparisons).
    pub fn unmerged(tris: &[Triangle]) -> Self {
        Self::of(Polygons::triangles(&Self::corners(tris)))
    }

    fn corners(tris: &[Triangle]) -> Vec<[Vec3; 3]> {
        tris.iter()
            .map(|t| [t.v0, t.v1, t.v2].map(Vec3::from))
            .collect()
    }

    fn of(polys: Polygons) -> Self {
        let mut params = BvhBuildParams::medium_build();
        params.pre_split = false;
        params.max_prims_per_leaf = 4;
        let boxes: Vec<Aabb> = (0..polys.len())
            .map(|k| {
                let mut b = Aabb::empty();
                for v in polys.get(k) {
                    b.extend((*v).into());
                }
                b
            })
            .collect();
        let bvh = build_bvh2(&boxes, params, &mut Duration::default());
        let polys = polys.reordered(&bvh.primitive_indices);
        Self { bvh, polys }
    }

    /// Number of occluders: triangles and merged polygons.
    pub fn occluders(&self) -> usize {
        self.polys.len()
    }

    /// Blocks on `blocked` every angle of `fan` that a triangle hides (module docs), front to
    /// back, skipping nodes whose section is already hidden. Angles blocked beforehand (the
    /// surface's own tangent plane) cull too.
    pub fn block(&self, fan: &Fan, blocked: &mut Blocked) -> FanWork {
        self.block_hinted(fan, blocked, &mut Vec::new())
    }

    /// [`FanBvh::block`] that first cuts the triangles of `hint` (leaf-order indices: the
    /// occluders a neighbouring line of the same point found, which most likely hide most of
    /// this one too, so the traversal culls from its first node) and leaves in `hint` the
    /// triangles this line cut. Hints only order the work: the sections are the same.
    pub fn block_hinted(&self, fan: &Fan, blocked: &mut Blocked, hint: &mut Vec<u32>) -> FanWork {
        let mut work = FanWork::default();
        let nodes = &self.bvh.nodes;
        let mut cut: Vec<u32> = Vec::with_capacity(hint.len().max(16));
        for &i in hint.iter() {
            if let Some((lo, hi)) = polygon_span(fan, self.polys.get(i as usize))
                && !blocked.covers(lo, hi)
            {
                blocked.insert(lo, hi);
                cut.push(i);
            }
        }
        work.cuts += cut.len() as u64;
        if nodes.is_empty() || blocked.full() {
            work.intervals = blocked.len() as u64;
            *hint = cut;
            return work;
        }
        let mut stack: Vec<u32> = Vec::with_capacity(64);
        stack.push(0);
        while let Some(ni) = stack.pop() {
            if blocked.full() {
                break;
            }
            let node = &nodes[ni as usize];
            work.nodes += 1;
            let Some((lo, hi)) = box_span(fan, node.aabb.min, node.aabb.max) else {
                continue;
            };
            if blocked.covers(lo, hi) {
                continue;
            }
            if node.prim_count > 0 {
                let first = node.first_index as usize;
                for k in first..first + node.prim_count as usize {
                    if let Some((tlo, thi)) = polygon_span(fan, self.polys.get(k))
                        && !blocked.covers(tlo, thi)
                    {
                        blocked.insert(tlo, thi);
                        work.cuts += 1;
                        cut.push(k as u32);
                    }
                }
            } else {
                // Children nearest the origin first: they hide the most.
                let (l, r) = (node.first_index, node.first_index + 1);
                let (nl, nr) = (&nodes[l as usize], &nodes[r as usize]);
                let dl = box_dist2(fan.origin, nl.aabb.min, nl.aabb.max);
                let dr = box_dist2(fan.origin, nr.aabb.min, nr.aabb.max);
                if dl <= dr {
                    stack.push(r);
                    stack.push(l);
                } else {
                    stack.push(l);
                    stack.push(r);
                }
            }
        }
        work.intervals = blocked.len() as u64;
        *hint = cut;
        work
    }

    /// The visible sections of `fan` with nothing blocked beforehand.
    pub fn sections(&self, fan: &Fan) -> (Vec<(f64, f64)>, FanWork) {
        let mut b = Blocked::new();
        let w = self.block(fan, &mut b);
        (b.sections(), w)
    }

    /// Every triangle's blocked interval without culling (the brute force the culling is
    /// tested against).
    pub fn sections_unculled(&self, fan: &Fan) -> Vec<(f64, f64)> {
        let mut b = Blocked::new();
        for k in 0..self.polys.len() {
            if let Some((lo, hi)) = polygon_span(fan, self.polys.get(k)) {
                b.insert(lo, hi);
            }
        }
        b.sections()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diamond_angle_round_trips_and_is_monotone() {
        let mut prev = -1.0;
        for k in 0..=1000 {
            let a = PI * k as f64 / 1000.0;
            let q = a_to_q(a);
            assert!(q > prev, "not monotone at {a}");
            prev = q;
            assert!((q_to_a(q) - a).abs() < 1e-12, "{a} -> {q} -> {}", q_to_a(q));
        }
    }

    #[test]
    fn blocked_union_merges_and_covers() {
        let mut b = Blocked::new();
        b.insert(0.5, 0.7);
        b.insert(1.0, 1.2);
        assert!(b.covers(0.55, 0.7) && !b.covers(0.6, 1.1));
        b.insert(0.65, 1.05);
        assert_eq!(b.len(), 1);
        assert!(b.covers(0.5, 1.2));
        b.insert(-1.0, 0.1);
        b.insert(1.9, 3.0);
        assert_eq!(b.len(), 3);
        b.insert(0.0, 2.0);
        assert!(b.full());
        assert!(b.sections().is_empty());
    }

    #[test]
    fn span_of_a_set_holding_the_origin_is_everything() {
        assert_eq!(
            Span::of(&[(-1.0, -1.0), (1.0, -1.0), (0.0, 1.0)]),
            Some((0.0, 2.0))
        );
        assert_eq!(Span::of(&[(1.0, -1.0), (2.0, -1.0)]), None);
        // Crosses the base line at alpha > 0: reaches a = 0.
        let (lo, hi) = Span::of(&[(1.0, -1.0), (1.0, 1.0)]).unwrap();
        assert_eq!(lo, 0.0);
        assert!((hi - a_to_q(PI / 4.0)).abs() < 1e-12);
    }
}
