//! Band-source visibility from an occlusion predicate (METHOD.md section 3): march along a
//! sample line `a ∈ [0, pi]` at tilt `d`, then bisect every change of visibility to a
//! tolerance. The predicate is any `Fn(world direction) -> visible`; the scene pipeline passes
//! BVH occlusion rays, tests pass analytic occluders.
//!
//! Two ways to turn lines into bands:
//!
//! * [`from_predicate`] — the seed's band sources: one line at each band's centre, its
//!   sections held across the band. First order in the band width: an occluder edge that
//!   crosses bands obliquely is a staircase, and the error depends erratically on how the
//!   lines fall on the geometry (a canyon wall: +3.2% at 32 bands, −2.8% at 128, measured).
//! * [`interpolated`] — lines at the band *edges*; within a band each section's ends are
//!   interpolated linearly in `d` over `strips` thin strips. Where the two edge lines are not
//!   compatible (a different number of sections, a section that ends where another begins, or
//!   an edge within 14 degrees of parallel to the lines) the interval is halved with a new
//!   line, down to 1/8 of a strip, and an interval still incompatible takes its centre line.
//!   Second order for oblique edges, and edges parallel to the lines (a canyon's opposite
//!   roof line, for a wall) are located to 1/8 strip, for a few more lines per point. It is
//!   the pipeline's default.
//!
//! Lines live in the shared frame ([`crate::frame::SHARED`]): every line of every point is the
//! upper half of a plane through the east-west axis, so the sky is exactly `[0, pi]^2` and no
//! line is ever below the horizon. The surface's own tangent plane cuts each line in one
//! interval ([`crate::basis::tangent_section`]); every line a source returns is clipped to it
//! here, so whatever the source (rays, plane slicing, analytic occluders), `H` holds the cut.

use crate::basis::{BandLayout, BandSink, Visibility, tangent_section};
use crate::frame::{SHARED, shared};
use glam::DVec3;
use std::f64::consts::PI;

/// March and bisection settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarchParams {
    /// Samples along each band line (features narrower than `pi / steps` may be missed).
    pub steps: usize,
    /// Bisection stops when a bracket is narrower than this (radians).
    pub tolerance: f64,
}

impl Default for MarchParams {
    fn default() -> Self {
        Self {
            steps: 64,
            tolerance: 1e-4,
        }
    }
}

/// Visible sections of the shared-frame line `d` by marching and bisection (not yet clipped to
/// a tangent plane); also returns the number of predicate calls made.
pub fn band_sections(
    d: f64,
    params: MarchParams,
    visible: &impl Fn(DVec3) -> bool,
) -> (Vec<(f64, f64)>, usize) {
    let steps = params.steps.max(1);
    let mut calls = 0usize;
    let mut test = |a: f64| {
        calls += 1;
        visible(SHARED.direction(a, d))
    };
    let mut sections = Vec::new();
    let mut prev_a = 0.0;
    let mut prev_v = test(0.0);
    let mut start = if prev_v { Some(0.0) } else { None };
    for k in 1..=steps {
        let a = PI * k as f64 / steps as f64;
        let v = test(a);
        if v != prev_v {
            // Bisect [prev_a, a] for the change.
            let (mut lo, mut hi) = (prev_a, a);
            while hi - lo > params.tolerance {
                let mid = 0.5 * (lo + hi);
                if test(mid) == prev_v {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let edge = 0.5 * (lo + hi);
            if v {
                start = Some(edge);
            } else if let Some(s) = start.take() {
                sections.push((s, edge));
            }
        }
        prev_a = a;
        prev_v = v;
    }
    if let Some(s) = start {
        sections.push((s, PI));
    }
    (sections, calls)
}

/// The visible sections of the line at tilt `d`, and the work it took (rays, or triangles
/// sliced).
pub type LineFn<'a> = dyn FnMut(f64) -> (Vec<(f64, f64)>, usize) + 'a;

/// `sections` restricted to `[lo, hi]` (`None`: nothing).
pub fn clip(sections: &[(f64, f64)], keep: Option<(f64, f64)>) -> Vec<(f64, f64)> {
    let Some((lo, hi)) = keep else {
        return Vec::new();
    };
    sections
        .iter()
        .map(|&(a0, a1)| (a0.max(lo), a1.min(hi)))
        .filter(|(a0, a1)| a1 > a0)
        .collect()
}

/// Traces lines of one point and clips each to the point's tangent plane.
struct LineTracer<'a, 'b> {
    line: &'a mut LineFn<'b>,
    /// Unit normal, shared-frame components.
    normal: DVec3,
    calls: usize,
    /// Sections of the strip being emitted.
    scratch: Vec<(f64, f64)>,
}

impl<'a, 'b> LineTracer<'a, 'b> {
    fn new(normal: DVec3, line: &'a mut LineFn<'b>) -> Self {
        Self {
            line,
            normal: shared(normal.normalize_or(DVec3::Y)),
            calls: 0,
            scratch: Vec::new(),
        }
    }

    /// The sections at `d`, clipped to the tangent plane.
    fn get(&mut self, d: f64) -> Vec<(f64, f64)> {
        let (s, c) = (self.line)(d);
        self.calls += c;
        clip(&s, tangent_section(self.normal, d))
    }

    /// The sections at every band edge of `layout`, the edges at 0 and pi nudged off the
    /// horizon, where rays would graze a ground plane.
    fn edge_lines(&mut self, layout: &BandLayout) -> Vec<Vec<(f64, f64)>> {
        let nudge = 1e-3;
        (0..=layout.len())
            .map(|i| {
                let d = if i < layout.len() {
                    layout.band(i).0
                } else {
                    PI
                };
                self.get(d.clamp(nudge, PI - nudge))
            })
            .collect()
    }
}

/// Visibility of every band of `layout` from one line at each band's centre (the seed's band
/// sources; module docs), lines by march and bisection of `visible`; also returns the number
/// of predicate calls.
pub fn from_predicate(
    normal: DVec3,
    layout: &BandLayout,
    params: MarchParams,
    visible: impl Fn(DVec3) -> bool,
) -> (Visibility, usize) {
    let mut line = |d: f64| band_sections(d, params, &visible);
    from_lines(normal, layout, &mut line)
}

/// [`from_predicate`] with any line source.
pub fn from_lines(
    normal: DVec3,
    layout: &BandLayout,
    line: &mut LineFn<'_>,
) -> (Visibility, usize) {
    let mut bands = Vec::with_capacity(layout.len());
    let calls = from_lines_into(normal, layout, line, &mut bands);
    (Visibility { bands }, calls)
}

/// [`from_lines`] into any [`BandSink`]; returns the line calls.
pub fn from_lines_into(
    normal: DVec3,
    layout: &BandLayout,
    line: &mut LineFn<'_>,
    out: &mut dyn BandSink,
) -> usize {
    let mut lt = LineTracer::new(normal, line);
    for i in 0..layout.len() {
        let (lo, mid, hi) = layout.band(i);
        let sections = lt.get(mid);
        out.band(lo, hi, &sections);
    }
    lt.calls
}

/// Visibility from lines at the band edges with sections interpolated over `strips` strips
/// per band (module docs), lines by march and bisection of `visible`; also returns the number
/// of predicate calls. The returned visibility has at least `layout.len() * strips` thin bands.
pub fn interpolated(
    normal: DVec3,
    layout: &BandLayout,
    params: MarchParams,
    strips: usize,
    visible: impl Fn(DVec3) -> bool,
) -> (Visibility, usize) {
    let mut line = |d: f64| band_sections(d, params, &visible);
    interpolated_lines(normal, layout, strips, &mut line)
}

/// [`interpolated`] with any line source.
pub fn interpolated_lines(
    normal: DVec3,
    layout: &BandLayout,
    strips: usize,
    line: &mut LineFn<'_>,
) -> (Visibility, usize) {
    let mut bands = Vec::with_capacity(layout.len() * strips.max(1));
    let calls = interpolated_lines_into(normal, layout, strips, line, &mut bands);
    (Visibility { bands }, calls)
}

/// [`interpolated_lines`] into any [`BandSink`]; returns the line calls.
pub fn interpolated_lines_into(
    normal: DVec3,
    layout: &BandLayout,
    strips: usize,
    line: &mut LineFn<'_>,
    out: &mut dyn BandSink,
) -> usize {
    let strips = strips.max(1);
    let mut lt = LineTracer::new(normal, line);
    let lines = lt.edge_lines(layout);
    for i in 0..layout.len() {
        let (lo, _, hi) = layout.band(i);
        let depth = strips.next_power_of_two().trailing_zeros() + EXTRA_DEPTH;
        refine(
            lo,
            &lines[i],
            hi,
            &lines[i + 1],
            strips,
            depth,
            &mut lt,
            out,
        );
    }
    lt.calls
}

/// Extra halvings, beyond the strip size, that locate a change of topology between lines.
pub const EXTRA_DEPTH: u32 = 3;

/// Whether sections can be interpolated between two lines `dd` apart: the same number of
/// sections, and every end moving by at most `4 dd` (an edge at least 14 degrees from the
/// band lines; closer to parallel, or a section that ends and another that begins, is
/// refined instead).
pub fn compatible(s0: &[(f64, f64)], s1: &[(f64, f64)], dd: f64) -> bool {
    s0.len() == s1.len()
        && s0
            .iter()
            .zip(s1)
            .all(|(x, y)| (x.0 - y.0).abs() <= 4.0 * dd && (x.1 - y.1).abs() <= 4.0 * dd)
}

/// Strips of `[d0, d1]` between edge sections `s0` and `s1` (see [`interpolated`]): `strips`
/// interpolated strips where the lines are compatible, else halved with a new line, at most
/// `depth` times; an interval still incompatible then takes its centre line.
#[allow(clippy::too_many_arguments)]
fn refine(
    d0: f64,
    s0: &[(f64, f64)],
    d1: f64,
    s1: &[(f64, f64)],
    strips: usize,
    depth: u32,
    lt: &mut LineTracer<'_, '_>,
    out: &mut dyn BandSink,
) {
    if compatible(s0, s1, d1 - d0) {
        push_strips(d0, s0, d1, s1, strips, &mut lt.scratch, out);
    } else if depth > 0 {
        let dm = 0.5 * (d0 + d1);
        let sm = lt.get(dm);
        let left = (strips / 2).max(1);
        let right = (strips - strips / 2).max(1);
        refine(d0, s0, dm, &sm, left, depth - 1, lt, out);
        refine(dm, &sm, d1, s1, right, depth - 1, lt, out);
    } else {
        let sections = lt.get(0.5 * (d0 + d1));
        out.band(d0, d1, &sections);
    }
}

/// Adaptive band refinement ([`adaptive_lines`]): how finely bands split where visibility
/// changes between lines.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Adaptive {
    /// Allowed visibility error per radian of tilt `d` (steradians of sky, each weighted by
    /// `sin a`, the solid angle): a band of width `w` is accepted when its estimated error is at
    /// most `tolerance w`, so a whole line fan errs by at most about `pi tolerance` sr.
    pub tolerance: f64,
    /// Bands narrower than this (radians) are not split further: an occluder edge parallel to
    /// the lines is located to within it.
    pub min_width: f64,
    /// Interpolated strips of a band whose edge lines are compatible.
    pub strips: usize,
}

/// `∫ |1_A - 1_B| sin a da` over `[0, pi]`: the solid angle per radian of `d` where two lines'
/// sections disagree.
pub fn disagreement(a: &[(f64, f64)], b: &[(f64, f64)]) -> f64 {
    let mut ev: Vec<f64> = Vec::with_capacity(2 * (a.len() + b.len()));
    for &(lo, hi) in a.iter().chain(b) {
        ev.push(lo);
        ev.push(hi);
    }
    ev.sort_by(f64::total_cmp);
    let inside = |s: &[(f64, f64)], x: f64| s.iter().any(|&(lo, hi)| x > lo && x < hi);
    let mut total = 0.0;
    for w in ev.windows(2) {
        let (x0, x1) = (w[0], w[1]);
        if x1 <= x0 {
            continue;
        }
        let mid = 0.5 * (x0 + x1);
        if inside(a, mid) != inside(b, mid) {
            total += x0.cos() - x1.cos();
        }
    }
    total
}

/// Sections interpolated a fraction `t` of the way from `s0` to `s1` (same count), into `out`
/// (cleared first).
fn lerp_sections_into(s0: &[(f64, f64)], s1: &[(f64, f64)], t: f64, out: &mut Vec<(f64, f64)>) {
    out.clear();
    out.extend(
        s0.iter()
            .zip(s1)
            .map(|(x, y)| (x.0 + t * (y.0 - x.0), x.1 + t * (y.1 - x.1)))
            .filter(|x| x.1 > x.0),
    );
}

/// `strips` strips of `[d0, d1]` whose sections are interpolated at each strip's centre from
/// the compatible edge sections `s0` and `s1` (`scratch` holds each strip's sections).
fn push_strips(
    d0: f64,
    s0: &[(f64, f64)],
    d1: f64,
    s1: &[(f64, f64)],
    strips: usize,
    scratch: &mut Vec<(f64, f64)>,
    out: &mut dyn BandSink,
) {
    // Edges exactly d0 and d1 at the ends, so that consecutive bands share their edge bit for
    // bit (the basis accumulator reuses the shared edge's sines).
    let edge = |k: usize| match k {
        0 => d0,
        k if k == strips => d1,
        k => d0 + (k as f64 / strips as f64) * (d1 - d0),
    };
    for k in 0..strips {
        let (u0, u1) = (k as f64 / strips as f64, (k + 1) as f64 / strips as f64);
        lerp_sections_into(s0, s1, 0.5 * (u0 + u1), scratch);
        out.band(edge(k), edge(k + 1), scratch);
    }
}

/// Visibility with bands that split where it changes (the pipeline's default): lines at the
/// edges of `layout`'s bands, then each band `[d0, d1]` is tested with its centre line. The
/// centre line is predicted from the edge lines (interpolated where they are
/// [compatible], else held from the nearer edge) and the band's error is estimated
/// as a quarter of the prediction's [`disagreement`] times its width (the error of the halves
/// that the centre line then bounds: second order where interpolated, a single transition per
/// half where held). A band whose estimate exceeds `tolerance x width` is halved and each half
/// tested again, down to `min_width`. Accepted halves are interpolated over `strips` strips
/// where their lines are compatible and held from their nearer line otherwise.
///
/// Stated bound: the visible solid angle of the whole dome errs by at most `pi tolerance` sr
/// plus `2 min_width` sr for each occluder edge that runs parallel to the lines (located only
/// to `min_width`), under the assumption that visibility between two accepted lines changes
/// monotonically; a feature narrower than the initial line spacing that touches no line at all
/// can be missed (`docs/visibility.md`).
pub fn adaptive_lines(
    normal: DVec3,
    layout: &BandLayout,
    params: Adaptive,
    line: &mut LineFn<'_>,
) -> (Visibility, usize) {
    let mut bands = Vec::new();
    let calls = adaptive_lines_into(normal, layout, params, line, &mut bands);
    (Visibility { bands }, calls)
}

/// [`adaptive_lines`] into any [`BandSink`]; returns the line calls.
pub fn adaptive_lines_into(
    normal: DVec3,
    layout: &BandLayout,
    params: Adaptive,
    line: &mut LineFn<'_>,
    out: &mut dyn BandSink,
) -> usize {
    let mut lt = LineTracer::new(normal, line);
    let lines = lt.edge_lines(layout);
    for i in 0..layout.len() {
        let (lo, _, hi) = layout.band(i);
        adapt(lo, &lines[i], hi, &lines[i + 1], params, &mut lt, out);
    }
    lt.calls
}

/// One band of [`adaptive_lines`].
fn adapt(
    d0: f64,
    s0: &[(f64, f64)],
    d1: f64,
    s1: &[(f64, f64)],
    p: Adaptive,
    lt: &mut LineTracer<'_, '_>,
    out: &mut dyn BandSink,
) {
    let w = d1 - d0;
    if w <= p.min_width * (1.0 + 1e-9) {
        emit(d0, s0, d1, s1, p.strips, &mut lt.scratch, out);
        return;
    }
    let dm = 0.5 * (d0 + d1);
    let sm = lt.get(dm);
    let miss = if compatible(s0, s1, w) {
        let mut mid = std::mem::take(&mut lt.scratch);
        lerp_sections_into(s0, s1, 0.5, &mut mid);
        let m = disagreement(&sm, &mid);
        lt.scratch = mid;
        m
    } else {
        disagreement(s0, &sm) + disagreement(&sm, s1)
    };
    if 0.25 * miss * w <= p.tolerance * w {
        emit(d0, s0, dm, &sm, p.strips, &mut lt.scratch, out);
        emit(dm, &sm, d1, s1, p.strips, &mut lt.scratch, out);
    } else {
        adapt(d0, s0, dm, &sm, p, lt, out);
        adapt(dm, &sm, d1, s1, p, lt, out);
    }
}

/// An accepted band between two lines: interpolated strips where they are compatible, else
/// each half held from its line.
fn emit(
    d0: f64,
    s0: &[(f64, f64)],
    d1: f64,
    s1: &[(f64, f64)],
    strips: usize,
    scratch: &mut Vec<(f64, f64)>,
    out: &mut dyn BandSink,
) {
    if compatible(s0, s1, d1 - d0) {
        push_strips(d0, s0, d1, s1, strips.max(1), scratch, out);
    } else {
        let dm = 0.5 * (d0 + d1);
        out.band(d0, dm, s0);
        out.band(dm, d1, s1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Visible solid angle `Σ (d_hi - d_lo) Σ (cos a0 - cos a1)` of a visibility.
    fn solid_angle(v: &Visibility) -> f64 {
        v.bands
            .iter()
            .map(|b| {
                (b.d_hi - b.d_lo)
                    * b.sections
                        .iter()
                        .map(|s| s.0.cos() - s.1.cos())
                        .sum::<f64>()
            })
            .sum()
    }

    #[test]
    fn adaptive_bands_locate_edges_parallel_and_oblique_to_the_lines() {
        // A roof (no tangent cut). Sky visible through a gap between two edges
        // parallel to the lines (d in [1.0, 1.15]) for a > 0.3, and above an oblique edge
        // a > 0.5 + 0.6 d for d in [2.0, 2.6].
        let layout = BandLayout::uniform(32).unwrap();
        let exact = 0.15 * (0.3f64.cos() + 1.0) + {
            // ∫_{2}^{2.6} (cos(0.5 + 0.6 d) + 1) dd
            let f = |d: f64| (0.5 + 0.6 * d).sin() / 0.6 + d;
            f(2.6) - f(2.0)
        };
        for (tol, min_width) in [(1e-2, PI / 256.0), (1e-3, PI / 1024.0), (1e-4, PI / 4096.0)] {
            let p = Adaptive {
                tolerance: tol,
                min_width,
                strips: 4,
            };
            let mut line = |d: f64| {
                let mut s = Vec::new();
                if (1.0..=1.15).contains(&d) {
                    s.push((0.3, PI));
                }
                if (2.0..=2.6).contains(&d) {
                    s.push((0.5 + 0.6 * d, PI));
                }
                (s, 1)
            };
            let (v, lines) = adaptive_lines(DVec3::Y, &layout, p, &mut line);
            v.validate().unwrap();
            let err = (solid_angle(&v) - exact).abs();
            // The stated bound: pi tolerance, plus 2 min_width per parallel edge (four here:
            // the gap's two and the oblique patch's ends at d = 2.0 and 2.6).
            let bound = PI * tol + 4.0 * 2.0 * min_width;
            assert!(
                err <= bound,
                "tol {tol}: error {err:.2e} sr > bound {bound:.2e}"
            );
            // And it is not achieved by brute force: fewer than half the lines uniform bands
            // at min_width would need.
            assert!(
                lines < (PI / min_width) as usize / 2,
                "tol {tol}: {lines} lines"
            );
        }
    }

    #[test]
    fn disagreement_measures_the_symmetric_difference() {
        let a = [(0.0, 1.0), (2.0, 3.0)];
        let b = [(0.5, 2.5)];
        // Differ on [0, 0.5], [1, 2], [2.5, 3].
        let want =
            (1.0 - 0.5f64.cos()) + (1.0f64.cos() - 2.0f64.cos()) + (2.5f64.cos() - 3.0f64.cos());
        assert!((disagreement(&a, &b) - want).abs() < 1e-12);
        assert_eq!(disagreement(&a, &a), 0.0);
    }

    #[test]
    fn bisection_finds_a_cone_edge() {
        // Occluder: everything within 0.5 rad of world +X is blocked.
        // The shared frame's x = east = +X.
        let (s, _) = band_sections(PI / 2.0, MarchParams::default(), &|dir: DVec3| {
            dir.x < 0.5f64.cos()
        });
        // On d = pi/2 the line passes through +X at a = 0: blocked for a < 0.5.
        assert_eq!(s.len(), 1);
        assert!((s[0].0 - 0.5).abs() < 1e-4 && s[0].1 == PI, "{s:?}");
    }
}
