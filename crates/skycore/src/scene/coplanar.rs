//! Coplanar triangles merged into convex polygons, the occluders of the exact band lines.
//!
//! A plane that slices a face cuts every triangle the face is made of along its cross-section,
//! and on a face subdivided into many coplanar triangles (a CAD export's walls, a generated
//! city's boxes) that is dozens of cuts where one would do: the union of their segments is the
//! one segment the face's plane section is. Merging the triangles of one plane into convex
//! polygons before the BVH is built makes that one cut (`scene::fan`), so a line's cost follows
//! the faces it crosses, not their tessellation.
//!
//! The merge is exact for the mesh as given: two polygons are merged only when they share a
//! chain of edges (the same vertices, bit for bit), lie in one plane perpendicular to a world
//! axis (every corner with the same coordinate on it, bit for bit: walls, floors and roofs of a
//! model built along its axes), and their union is convex; corners where the boundary runs
//! straight on (collinear to 1e-13 of the edges' lengths) are dropped. A polygon is then the
//! union of its triangles, so a plane cuts it along the segment it cuts from them (a dropped
//! corner moves the edge point a segment ends on by under 1e-13 of the edge; the fan's blocked
//! intervals merge across cracks of 2e-12). Slanted faces are not merged: their f32 corners
//! are off any one plane by their rounding, and a polygon through them opened slivers of sky
//! (4e-8 rad) where their triangles, cut near grazing, close it (measured in the tests that
//! merging passed). Triangles that are slanted, degenerate or share no edge stay triangles, so a
//! mesh without axis-aligned coplanar neighbours is unchanged.
//!
//! Unions go across the longest shared chain first, so a subdivided face becomes its rectangle
//! whatever its diagonals.

use glam::{DVec2, Vec3};
use rayon::prelude::*;
use std::collections::{BinaryHeap, HashMap};
use std::hash::{BuildHasherDefault, Hasher};

/// A multiply-rotate hasher (FxHash's) with splitmix64's finaliser, for the vertex and edge
/// maps: their keys come from the file, not from an adversary, and SipHash took most of a
/// 1M-triangle merge. The finaliser matters: a vertex's f32 bits end in zeros on a grid of
/// round coordinates, and without it their low bits (the table's index) collided.
#[derive(Clone, Copy, Default)]
struct Mix(u64);

impl Mix {
    #[inline]
    fn add(&mut self, x: u64) {
        self.0 = (self.0.rotate_left(5) ^ x).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

impl Hasher for Mix {
    fn finish(&self) -> u64 {
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn write(&mut self, bytes: &[u8]) {
        for c in bytes.chunks(8) {
            let mut b = [0u8; 8];
            b[..c.len()].copy_from_slice(c);
            self.add(u64::from_le_bytes(b));
        }
    }
    fn write_u32(&mut self, x: u32) {
        self.add(u64::from(x));
    }
    fn write_usize(&mut self, x: usize) {
        self.add(x as u64);
    }
}

type Fast = BuildHasherDefault<Mix>;

/// Most corners a merged polygon may have (after its collinear corners are dropped).
pub const MAX_CORNERS: usize = 32;

/// Relative turn below which a corner counts as straight (its polygon still convex; the corner
/// dropped at the end).
const STRAIGHT: f64 = 1e-13;

/// Convex polygons, corner lists one after another: polygon `k` is
/// `corners[start[k]..start[k + 1]]`, counter-clockwise or clockwise (the fan cut does not
/// care which).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Polygons {
    pub corners: Vec<Vec3>,
    pub start: Vec<u32>,
}

impl Polygons {
    /// Every triangle its own polygon (what [`merge`] starts from).
    pub fn triangles(tris: &[[Vec3; 3]]) -> Self {
        Self {
            corners: tris.iter().flatten().copied().collect(),
            start: (0..=tris.len() as u32).map(|k| 3 * k).collect(),
        }
    }

    /// Number of polygons.
    pub fn len(&self) -> usize {
        self.start.len().saturating_sub(1)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The corners of polygon `k`.
    #[inline]
    pub fn get(&self, k: usize) -> &[Vec3] {
        &self.corners[self.start[k] as usize..self.start[k + 1] as usize]
    }

    /// The polygons in the order `order` gives (a BVH's leaf order).
    pub fn reordered(&self, order: &[u32]) -> Self {
        let mut out = Self {
            corners: Vec::with_capacity(self.corners.len()),
            start: Vec::with_capacity(order.len() + 1),
        };
        out.start.push(0);
        for &k in order {
            out.corners.extend_from_slice(self.get(k as usize));
            out.start.push(out.corners.len() as u32);
        }
        out
    }
}

/// The plane of a mergeable polygon: perpendicular to the world axis `axis`, at `at` (the
/// coordinate every corner has, bit for bit), so that "on the plane" is exact and the 2-D
/// projection (the other two coordinates) loses nothing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct Plane {
    axis: usize,
    at: u32,
}

impl Plane {
    /// The plane of a triangle whose corners share a coordinate exactly, and whether they run
    /// counter-clockwise in its projection; `None` for any other triangle (slanted, or with no
    /// area), which is then never merged.
    fn of(t: &[Vec3; 3]) -> Option<(Self, bool)> {
        let [a, b, c] = t.map(|v| (v + Vec3::ZERO).to_array());
        let axis = (0..3)
            .find(|&k| a[k].to_bits() == b[k].to_bits() && a[k].to_bits() == c[k].to_bits())?;
        let plane = Self {
            axis,
            at: a[axis].to_bits(),
        };
        let [pa, pb, pc] = t.map(|v| plane.project(v));
        let area = (pb - pa).perp_dot(pc - pa);
        (area != 0.0 && area.is_finite()).then_some((plane, area > 0.0))
    }

    #[inline]
    fn project(&self, v: Vec3) -> DVec2 {
        let v = v.as_dvec3();
        DVec2::new(v[(self.axis + 1) % 3], v[(self.axis + 2) % 3])
    }
}

/// The turn `(b - a) x (c - b)` and the scale it is judged against.
#[inline]
fn turn(a: DVec2, b: DVec2, c: DVec2) -> (f64, f64) {
    let (u, w) = (b - a, c - b);
    (u.perp_dot(w), u.length() * w.length())
}

/// Whether the corner `b` between `a` and `c` runs straight on.
#[inline]
fn straight(a: DVec2, b: DVec2, c: DVec2) -> bool {
    let (t, s) = turn(a, b, c);
    t.abs() <= STRAIGHT * s
}

struct Poly {
    /// Vertex ids, counter-clockwise in the plane's projection.
    ids: Vec<u32>,
    /// `None`: a degenerate triangle, never merged.
    plane: Option<Plane>,
    /// Bumped by every merge, so that queued unions of its older shape are skipped.
    version: u32,
    /// Corners that turn (not straight).
    corners: usize,
    alive: bool,
}

/// A polygon's best union waiting in the queue: the longest shared chain first.
struct Candidate {
    len: f64,
    k: u32,
    q: u32,
    versions: (u32, u32),
    chain: Chain,
}

impl PartialEq for Candidate {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == std::cmp::Ordering::Equal
    }
}
impl Eq for Candidate {}
impl PartialOrd for Candidate {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Candidate {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        // Longest chain first; ties to the lower indices (deterministic).
        self.len
            .total_cmp(&o.len)
            .then_with(|| (o.k, o.q).cmp(&(self.k, self.q)))
    }
}

/// Merges coplanar edge-sharing triangles into convex polygons (module docs), the unions across
/// the longest shared chains first (a subdivided face becomes its rectangle, whatever its
/// diagonals). Triangles that merge with nothing come out as they went in, in their own corner
/// order; a polygon comes out where the first of its triangles was.
pub fn merge(tris: &[[Vec3; 3]]) -> Polygons {
    // One plane at a time (on both cores): its vertex and edge maps stay in cache, where one
    // map of a million-triangle scene's edges made every lookup a miss.
    let mut groups: HashMap<Plane, Vec<u32>, Fast> = HashMap::default();
    for (k, t) in tris.iter().enumerate() {
        if let Some((plane, _)) = Plane::of(t) {
            groups.entry(plane).or_default().push(k as u32);
        }
    }
    let mut groups: Vec<Vec<u32>> = groups.into_values().filter(|g| g.len() > 1).collect();
    groups.sort_unstable_by_key(|g| g[0]);
    let merged: Vec<Vec<(u32, Vec<Vec<Vec3>>)>> = groups
        .par_iter()
        .map(|members| {
            let local: Vec<[Vec3; 3]> = members.iter().map(|&k| tris[k as usize]).collect();
            merge_plane(&local)
                .into_iter()
                .map(|(k, corners)| (members[k as usize], corners))
                .collect()
        })
        .collect();
    // What became of each triangle: kept as it is, the first of a polygon, or inside one.
    const KEEP: u32 = u32::MAX;
    const INSIDE: u32 = u32::MAX - 1;
    let mut fate = vec![KEEP; tris.len()];
    let mut polygons: Vec<&[Vec<Vec3>]> = Vec::new();
    for (members, group) in groups.iter().zip(&merged) {
        for &k in members {
            fate[k as usize] = INSIDE;
        }
        for (k, pieces) in group {
            if pieces.is_empty() {
                fate[*k as usize] = KEEP;
            } else {
                fate[*k as usize] = polygons.len() as u32;
                polygons.push(pieces);
            }
        }
    }
    let mut out = Polygons {
        corners: Vec::with_capacity(3 * tris.len()),
        start: Vec::with_capacity(tris.len() + 1),
    };
    out.start.push(0);
    for (k, t) in tris.iter().enumerate() {
        match fate[k] {
            INSIDE => {}
            KEEP => {
                out.corners.extend_from_slice(t);
                out.start.push(out.corners.len() as u32);
            }
            p => {
                for piece in polygons[p as usize] {
                    out.corners.extend_from_slice(piece);
                    out.start.push(out.corners.len() as u32);
                }
            }
        }
    }
    out
}

/// The merge of one plane's triangles: each surviving polygon as (the index of its first
/// triangle, its corner lists: one polygon, or none for a triangle that merged with nothing).
fn merge_plane(tris: &[[Vec3; 3]]) -> Vec<(u32, Vec<Vec<Vec3>>)> {
    // Vertex ids by bit pattern (0.0 and -0.0 one vertex).
    let key = |v: Vec3| (v + Vec3::ZERO).to_array().map(f32::to_bits);
    let mut ids: HashMap<[u32; 3], u32, Fast> =
        HashMap::with_capacity_and_hasher(tris.len(), Fast::default());
    let mut verts: Vec<Vec3> = Vec::with_capacity(tris.len());
    let mut id = |v: Vec3| {
        *ids.entry(key(v)).or_insert_with(|| {
            verts.push(v);
            verts.len() as u32 - 1
        })
    };
    let mut polys: Vec<Poly> = tris
        .iter()
        .map(|t| {
            let mut v = t.map(&mut id).to_vec();
            let plane = Plane::of(t).map(|(plane, ccw)| {
                if !ccw {
                    v.reverse();
                }
                plane
            });
            Poly {
                ids: v,
                plane,
                version: 0,
                corners: 3,
                alive: true,
            }
        })
        .collect();
    drop(ids);
    // Directed edges of the mergeable polygons: the polygon across `(u, v)` holds `(v, u)`.
    let mut edges: HashMap<(u32, u32), u32, Fast> =
        HashMap::with_capacity_and_hasher(3 * tris.len(), Fast::default());
    for (k, p) in polys.iter().enumerate() {
        if p.plane.is_some() {
            for i in 0..3 {
                edges.insert((p.ids[i], p.ids[(i + 1) % 3]), k as u32);
            }
        }
    }
    // Every union of a polygon with a neighbour that is allowed, into the queue.
    let offer = |k: u32,
                 polys: &[Poly],
                 edges: &HashMap<(u32, u32), u32, Fast>,
                 heap: &mut BinaryHeap<Candidate>| {
        let p = &polys[k as usize];
        let mut tried: Vec<u32> = Vec::new();
        let mut best: Option<Candidate> = None;
        let n = p.ids.len();
        for i in 0..n {
            let (u, v) = (p.ids[i], p.ids[(i + 1) % n]);
            let Some(&q) = edges.get(&(v, u)) else {
                continue;
            };
            // A neighbour along a chain of edges is the same union from each of them.
            if q == k || tried.contains(&q) {
                continue;
            }
            tried.push(q);
            let qp = &polys[q as usize];
            if let Some(chain) = chain(p, qp, i, &verts)
                && best.as_ref().is_none_or(|b: &Candidate| chain.len > b.len)
            {
                best = Some(Candidate {
                    len: chain.len,
                    k,
                    q,
                    versions: (p.version, qp.version),
                    chain,
                });
            }
        }
        // Only the best: a polygon whose partner changes before their turn offers again then
        // (so the queue holds about one entry a polygon, not one a pair).
        if let Some(b) = best {
            heap.push(b);
        }
    };
    let mut heap = BinaryHeap::new();
    for k in 0..polys.len() as u32 {
        if polys[k as usize].plane.is_some() {
            offer(k, &polys, &edges, &mut heap);
        }
    }
    let mut marks = vec![0u32; verts.len()];
    let mut stamp = 0;
    while let Some(c) = heap.pop() {
        let (k, q) = (c.k as usize, c.q as usize);
        if !polys[k].alive || polys[k].version != c.versions.0 {
            continue;
        }
        if !polys[q].alive || polys[q].version != c.versions.1 {
            // The partner merged elsewhere first: `k` looks again.
            offer(c.k, &polys, &edges, &mut heap);
            continue;
        }
        stamp += 1;
        let Some(u) = build(&polys[k], &polys[q], c.chain, &mut marks, stamp) else {
            continue;
        };
        // The shared chain's edges go (both ways); the rest of `q`'s are `k`'s now. In place:
        // removing and inserting every edge of both filled the table with tombstones.
        let ch = c.chain;
        let (pk, pq) = (&polys[k].ids, &polys[q].ids);
        for t in ch.s..ch.e {
            let (a, b) = (at(pk, t), at(pk, t + 1));
            edges.remove(&(a, b));
            edges.remove(&(b, a));
        }
        let m = pq.len() as isize;
        for t in ch.qa..ch.qb + m {
            if let Some(owner) = edges.get_mut(&(at(pq, t), at(pq, t + 1))) {
                *owner = c.k;
            }
        }
        polys[k].ids = u;
        polys[k].corners = c.chain.corners;
        polys[k].version += 1;
        polys[q].alive = false;
        polys[q].ids = Vec::new();
        offer(c.k, &polys, &edges, &mut heap);
    }
    let mut out = Vec::new();
    for (k, p) in polys.iter().enumerate() {
        if !p.alive {
            continue;
        }
        let mut pieces = Vec::new();
        if let Some(plane) = p.plane
            && p.ids.len() > 3
        {
            let pts: Vec<DVec2> = p
                .ids
                .iter()
                .map(|&i| plane.project(verts[i as usize]))
                .collect();
            let m = pts.len();
            let mut corners = Vec::new();
            if let Some(mut prev) = (0..m)
                .rev()
                .find(|&i| !straight(pts[(i + m - 1) % m], pts[i], pts[(i + 1) % m]))
            {
                for i in 0..m {
                    if !straight(pts[prev], pts[i], pts[(i + 1) % m]) {
                        corners.push(verts[p.ids[i] as usize]);
                        prev = i;
                    }
                }
            }
            if (3..=MAX_CORNERS).contains(&corners.len()) {
                pieces.push(corners);
            } else {
                // The corner count the merge kept and the one the straight corners leave
                // disagree at the 1e-13 threshold (needle triangles): the convex polygon as the
                // fan of triangles from its first corner, which is exactly its area.
                let v = |k: usize| verts[p.ids[k] as usize];
                pieces.extend(
                    (1..m - 1)
                        .filter(|&k| turn(pts[0], pts[k], pts[k + 1]).0 != 0.0)
                        .map(|k| vec![v(0), v(k), v(k + 1)]),
                );
            }
        }
        out.push((k as u32, pieces));
    }
    out
}

/// Where `p` and `q` meet: the chain `p[s ..= e]` that `q` runs backwards from `q[qb]` (=
/// `p[e]`) to `q[qa]` (= `p[s]`), indices unreduced (mod the lengths), and its length.
#[derive(Clone, Copy, Debug)]
struct Chain {
    s: isize,
    e: isize,
    qa: isize,
    qb: isize,
    len: f64,
    /// Corners of the union that turn.
    corners: usize,
}

#[inline]
fn at(ids: &[u32], k: isize) -> u32 {
    ids[k.rem_euclid(ids.len() as isize) as usize]
}

/// The chain `p` and `q` share through the edge `i` of `p` (which `q` holds reversed), if their
/// union is allowed: one plane, convex at the chain's two ends, at most [`MAX_CORNERS`] corners
/// that turn. O(chain): the corners away from the chain keep their turns.
fn chain(p: &Poly, q: &Poly, i: usize, verts: &[Vec3]) -> Option<Chain> {
    let plane = p.plane?;
    if q.plane? != plane {
        return None;
    }
    let (p_ids, q_ids) = (&p.ids[..], &q.ids[..]);
    let (n, m) = (p_ids.len(), q_ids.len());
    let (pi, qi) = (|k: isize| at(p_ids, k), |k: isize| at(q_ids, k));
    let (mut s, mut e) = (i as isize, i as isize + 1);
    let j = q_ids.iter().position(|&x| x == pi(e))? as isize;
    if qi(j + 1) != pi(s) {
        return None;
    }
    let (mut qa, mut qb) = (j + 1, j);
    while ((e - s) as usize) < n - 1 && ((qa - qb) as usize) < m - 1 && pi(e + 1) == qi(qb - 1) {
        e += 1;
        qb -= 1;
    }
    while ((e - s) as usize) < n - 1 && ((qa - qb) as usize) < m - 1 && pi(s - 1) == qi(qa + 1) {
        s -= 1;
        qa += 1;
    }
    let pt = |v: u32| plane.project(verts[v as usize]);
    // Whether the corner b (between a and c) turns, or `None` if it turns the wrong way.
    let corner = |a: u32, b: u32, c: u32| -> Option<bool> {
        let (t, sc) = turn(pt(a), pt(b), pt(c));
        if t < -STRAIGHT * sc {
            None
        } else {
            Some(t > STRAIGHT * sc)
        }
    };
    // The union's corners at the chain's ends: p[s] between p[s - 1] and q's first corner past
    // the chain (or p[e] when q has none), p[e] between q's last (or p[s]) and p[e + 1].
    let inner_q = qb + m as isize - qa - 1;
    let (after_s, before_e) = if inner_q > 0 {
        (qi(qa + 1), qi(qb - 1))
    } else {
        (pi(e), pi(s))
    };
    let at_s = corner(pi(s - 1), pi(s), after_s)?;
    let at_e = corner(before_e, pi(e), pi(e + 1))?;
    // Corners: p's and q's, less those on the chain, plus the two ends anew.
    let on_chain_p = (s..=e)
        .filter(|&k| corner(pi(k - 1), pi(k), pi(k + 1)) == Some(true))
        .count();
    let on_chain_q = (qb..=qa)
        .filter(|&k| corner(qi(k - 1), qi(k), qi(k + 1)) == Some(true))
        .count();
    let corners = (p.corners + q.corners + at_s as usize + at_e as usize)
        .checked_sub(on_chain_p + on_chain_q)?;
    if !(3..=MAX_CORNERS).contains(&corners) {
        return None;
    }
    let len: f64 = (s..e)
        .map(|k| (verts[pi(k + 1) as usize] - verts[pi(k) as usize]).length() as f64)
        .sum();
    Some(Chain {
        s,
        e,
        qa,
        qb,
        len,
        corners,
    })
}

/// The union of `p` and `q` across `c`: `p` from `p[e]` round to `p[s]`, then `q`'s corners
/// strictly between `q[qa]` and `q[qb]`; `None` if a corner would come twice (they also touch
/// elsewhere). `marks` is scratch of one entry a vertex, `stamp` new for each call.
fn build(p: &Poly, q: &Poly, c: Chain, marks: &mut [u32], stamp: u32) -> Option<Vec<u32>> {
    let (n, m) = (p.ids.len() as isize, q.ids.len() as isize);
    let mut union: Vec<u32> = Vec::with_capacity((n + m) as usize);
    union.extend((c.e..=c.s + n).map(|k| at(&p.ids, k)));
    for &v in &union {
        marks[v as usize] = stamp;
    }
    for k in c.qa + 1..c.qb + m {
        let v = at(&q.ids, k);
        if marks[v as usize] == stamp {
            return None;
        }
        union.push(v);
    }
    (union.len() >= 3).then_some(union)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `k x k` grid of unit cells in the plane through `o` spanned by `x` and `y`, two
    /// triangles a cell (diagonals alternating when `alternate`).
    pub(crate) fn grid(k: usize, o: Vec3, x: Vec3, y: Vec3, alternate: bool) -> Vec<[Vec3; 3]> {
        let p = |i: usize, j: usize| o + x * i as f32 + y * j as f32;
        let mut out = Vec::new();
        for i in 0..k {
            for j in 0..k {
                let (a, b, c, d) = (p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1));
                if alternate && (i + j) % 2 == 1 {
                    out.push([a, b, d]);
                    out.push([b, c, d]);
                } else {
                    out.push([a, b, c]);
                    out.push([a, c, d]);
                }
            }
        }
        out
    }

    fn area(poly: &[Vec3]) -> f64 {
        let o = poly[0].as_dvec3();
        let mut s = glam::DVec3::ZERO;
        for w in poly.windows(2) {
            s += (w[0].as_dvec3() - o).cross(w[1].as_dvec3() - o);
        }
        0.5 * s.length()
    }

    #[test]
    fn a_subdivided_square_becomes_one_rectangle() {
        for alternate in [false, true] {
            let tris = grid(16, Vec3::new(2.0, 0.0, -3.0), Vec3::X, Vec3::Z, alternate);
            let m = merge(&tris);
            assert_eq!(m.len(), 1, "alternate {alternate}");
            assert_eq!(m.get(0).len(), 4);
            assert!((area(m.get(0)) - 256.0).abs() < 1e-9);
        }
    }

    #[test]
    fn a_slanted_face_stays_triangles() {
        // A grid on a plane tilted about two axes: its f32 corners are not on one plane.
        let x = Vec3::new(0.8, 0.6, 0.0);
        let y = Vec3::new(-0.36, 0.48, 0.8);
        let tris = grid(10, Vec3::new(31.7, 2.3, -11.9), x * 0.37, y * 0.37, false);
        assert_eq!(merge(&tris), Polygons::triangles(&tris));
        // Tilted about one axis only, still not perpendicular to an axis.
        let tris = grid(4, Vec3::ZERO, Vec3::X, Vec3::new(0.0, 0.6, 0.8), false);
        assert_eq!(merge(&tris), Polygons::triangles(&tris));
    }

    #[test]
    fn non_convex_faces_split_and_other_planes_stay_apart() {
        // An L of three cells: no convex union of all three.
        let mut tris = grid(2, Vec3::ZERO, Vec3::X, Vec3::Y, false);
        tris.truncate(6);
        let m = merge(&tris);
        assert_eq!(m.len(), 2);
        // Two faces of a box meet at an edge but are not coplanar.
        let a = grid(1, Vec3::ZERO, Vec3::X, Vec3::Y, false);
        let b = grid(1, Vec3::ZERO, Vec3::Z, Vec3::Y, false);
        let m = merge(&[a, b].concat());
        assert_eq!(m.len(), 2);
        // A triangle twice (the same face stored twice) is not merged with itself.
        let t = [Vec3::ZERO, Vec3::X, Vec3::Y];
        let m = merge(&[t, [t[0], t[2], t[1]]]);
        assert_eq!(m.len(), 2);
        // A degenerate triangle is kept as it is.
        let d = [Vec3::ZERO, Vec3::X, Vec3::X * 2.0];
        assert_eq!(merge(&[d]).get(0), &d);
    }

    #[test]
    fn jittered_meshes_merge_into_convex_polygons_of_the_same_area() {
        // A 24 x 24 grid in the plane y = 1.5 with its vertices moved at random (some by 1e-7 of
        // a cell: nearly straight corners, needle triangles) and its cells split either way.
        let mut rnd = crate::test_util::xorshift(0x1234_5678_9abc_def1);
        for jitter in [0.3f32, 1e-7, 0.0] {
            let k = 24;
            let mut v = vec![Vec3::ZERO; (k + 1) * (k + 1)];
            for i in 0..=k {
                for j in 0..=k {
                    let inner = i > 0 && i < k && j > 0 && j < k;
                    let d = if inner { jitter } else { 0.0 };
                    v[i * (k + 1) + j] = Vec3::new(
                        i as f32 + d * (rnd() - 0.5),
                        1.5,
                        j as f32 + d * (rnd() - 0.5),
                    );
                }
            }
            let mut tris = Vec::new();
            for i in 0..k {
                for j in 0..k {
                    let p = |a: usize, b: usize| v[a * (k + 1) + b];
                    let (a, b, c, d) = (p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1));
                    if rnd() < 0.5 {
                        tris.extend([[a, b, c], [a, c, d]]);
                    } else {
                        tris.extend([[a, b, d], [b, c, d]]);
                    }
                }
            }
            let m = merge(&tris);
            assert!(m.len() < tris.len(), "jitter {jitter}: nothing merged");
            let mut total = 0.0;
            for q in 0..m.len() {
                let c = m.get(q);
                assert!((3..=MAX_CORNERS).contains(&c.len()), "{} corners", c.len());
                // Convex: every turn one way (x-z projection, either orientation).
                let pts: Vec<DVec2> = c
                    .iter()
                    .map(|p| DVec2::new(p.x as f64, p.z as f64))
                    .collect();
                let n = pts.len();
                let turns: Vec<f64> = (0..n)
                    .map(|i| turn(pts[(i + n - 1) % n], pts[i], pts[(i + 1) % n]).0)
                    .collect();
                let scale = turns.iter().fold(0.0f64, |a, t| a.max(t.abs()));
                assert!(
                    turns.iter().all(|&t| t >= -1e-9 * scale)
                        || turns.iter().all(|&t| t <= 1e-9 * scale),
                    "jitter {jitter}: not convex: {turns:?}"
                );
                total += area(c);
            }
            let want: f64 = tris.iter().map(|t| area(t)).sum();
            assert!(
                (total - want).abs() < 1e-6 * want,
                "jitter {jitter}: {total} vs {want}"
            );
            if jitter == 0.0 {
                assert_eq!(m.len(), 1);
            }
        }
    }

    #[test]
    fn a_corner_count_caps_a_merge() {
        // A fan of 64 triangles around a centre: a 64-gon, above the cap.
        let c = Vec3::new(0.0, 1.0, 0.0);
        let ring = |k: usize| {
            let a = std::f32::consts::TAU * k as f32 / 64.0;
            c + Vec3::new(a.cos(), 0.0, a.sin())
        };
        let tris: Vec<[Vec3; 3]> = (0..64).map(|k| [c, ring(k), ring(k + 1)]).collect();
        let m = merge(&tris);
        assert!(m.len() >= 2);
        assert!((0..m.len()).all(|k| m.get(k).len() <= MAX_CORNERS));
        let total: f64 = (0..m.len()).map(|k| area(m.get(k))).sum();
        let exact = 0.5 * 64.0 * (std::f64::consts::TAU / 64.0).sin();
        assert!((total - exact).abs() < 1e-5, "{total} vs {exact}");
    }
}
