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
//! Both treat the dark sky below the horizon the same way: lines there are not traced (the
//! frame's x axis is horizontal, so a line is wholly above or wholly below the horizon) and
//! copy the nearest traced line to their mirror image about the horizon. Any visibility gives
//! the same true integral where the sky is dark; the mirror keeps `H` continuous across the
//! horizon. Leaving those bands empty would put an edge of `H` on the sky's own jump there,
//! where the two truncated series reinforce each other and the error falls only as 1/N
//! (1.9% at N = 16 on an open wall, measured; 0.01% with the mirror).

use crate::basis::{BandLayout, BandVisibility, Visibility};
use crate::frame::{LocalFrame, UP};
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

/// Visible sections of the line `d` by marching and bisection; also returns the number of
/// predicate calls made.
pub fn band_sections(
    frame: &LocalFrame,
    d: f64,
    params: MarchParams,
    visible: &impl Fn(DVec3) -> bool,
) -> (Vec<(f64, f64)>, usize) {
    let steps = params.steps.max(1);
    let mut calls = 0usize;
    let mut test = |a: f64| {
        calls += 1;
        visible(frame.direction(a, d))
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

/// Which lines of a frame lie above the horizon, and their mirror images about it.
#[derive(Clone, Copy, Debug)]
struct Horizon {
    y_up: f64,
    z_up: f64,
    /// Tilt `d` of the horizon (where the line's up-component changes sign).
    d_h: f64,
}

impl Horizon {
    fn new(frame: &LocalFrame) -> Self {
        let (y_up, z_up) = (frame.y.dot(UP), frame.z.dot(UP));
        Self {
            y_up,
            z_up,
            d_h: (-y_up.atan2(z_up)).rem_euclid(PI),
        }
    }

    /// Whether the line at tilt `d` points above or along the horizon
    /// (`sin a (cos d y.up + sin d z.up) >= 0`, to rounding). A wall's horizon line is traced:
    /// it bounds the band just above it.
    fn above(&self, d: f64) -> bool {
        d.cos() * self.y_up + d.sin() * self.z_up > -1e-9
    }
}

/// The visible sections of the line at tilt `d`, and the work it took (rays, or triangles
/// sliced).
pub type LineFn<'a> = dyn FnMut(f64) -> (Vec<(f64, f64)>, usize) + 'a;

/// Traces lines above the horizon and caches them; lines below copy the traced line nearest
/// to their mirror image.
struct LineTracer<'a, 'b> {
    line: &'a mut LineFn<'b>,
    horizon: Horizon,
    traced: Vec<(f64, Vec<(f64, f64)>)>,
    calls: usize,
}

impl<'a, 'b> LineTracer<'a, 'b> {
    fn new(frame: &LocalFrame, line: &'a mut LineFn<'b>) -> Self {
        Self {
            line,
            horizon: Horizon::new(frame),
            traced: Vec::new(),
            calls: 0,
        }
    }

    /// Traces (if above the horizon) the line at `d`; `None` below it.
    fn trace(&mut self, d: f64) -> Option<Vec<(f64, f64)>> {
        if !self.horizon.above(d) {
            return None;
        }
        let (s, c) = (self.line)(d);
        self.calls += c;
        self.traced.push((d, s.clone()));
        Some(s)
    }

    /// The sections at `d`: traced above the horizon, mirrored below it.
    fn get(&mut self, d: f64) -> Vec<(f64, f64)> {
        self.trace(d).unwrap_or_else(|| self.mirror(d))
    }

    fn mirror(&self, d: f64) -> Vec<(f64, f64)> {
        let m = 2.0 * self.horizon.d_h - d;
        self.traced
            .iter()
            .min_by(|x, y| (x.0 - m).abs().total_cmp(&(y.0 - m).abs()))
            .map(|x| x.1.clone())
            .unwrap_or_default()
    }
}

/// Visibility of every band of `layout` from one line at each band's centre (the seed's band
/// sources; module docs), lines by march and bisection of `visible`; also returns the number
/// of predicate calls.
pub fn from_predicate(
    frame: &LocalFrame,
    layout: &BandLayout,
    params: MarchParams,
    visible: impl Fn(DVec3) -> bool,
) -> (Visibility, usize) {
    let mut line = |d: f64| band_sections(frame, d, params, &visible);
    from_lines(frame, layout, &mut line)
}

/// [`from_predicate`] with any line source.
pub fn from_lines(
    frame: &LocalFrame,
    layout: &BandLayout,
    line: &mut LineFn<'_>,
) -> (Visibility, usize) {
    let mut lt = LineTracer::new(frame, line);
    let lines: Vec<Option<Vec<(f64, f64)>>> = (0..layout.len())
        .map(|i| lt.trace(layout.band(i).1))
        .collect();
    let bands = lines
        .into_iter()
        .enumerate()
        .map(|(i, s)| {
            let (lo, mid, hi) = layout.band(i);
            BandVisibility {
                d_lo: lo,
                d_hi: hi,
                sections: s.unwrap_or_else(|| lt.mirror(mid)),
            }
        })
        .collect();
    (Visibility { bands }, lt.calls)
}

/// Visibility from lines at the band edges with sections interpolated over `strips` strips
/// per band (module docs), lines by march and bisection of `visible`; also returns the number
/// of predicate calls. The returned visibility has at least `layout.len() * strips` thin bands.
pub fn interpolated(
    frame: &LocalFrame,
    layout: &BandLayout,
    params: MarchParams,
    strips: usize,
    visible: impl Fn(DVec3) -> bool,
) -> (Visibility, usize) {
    let mut line = |d: f64| band_sections(frame, d, params, &visible);
    interpolated_lines(frame, layout, strips, &mut line)
}

/// [`interpolated`] with any line source.
pub fn interpolated_lines(
    frame: &LocalFrame,
    layout: &BandLayout,
    strips: usize,
    line: &mut LineFn<'_>,
) -> (Visibility, usize) {
    let strips = strips.max(1);
    let mut lt = LineTracer::new(frame, line);
    // Edge lines, nudged off the tangent plane (d = 0, pi), where rays would graze the surface.
    let nudge = 1e-3;
    let edges: Vec<f64> = (0..=layout.len())
        .map(|i| {
            let d = if i < layout.len() {
                layout.band(i).0
            } else {
                PI
            };
            d.clamp(nudge, PI - nudge)
        })
        .collect();
    let traced: Vec<Option<Vec<(f64, f64)>>> = edges.iter().map(|&d| lt.trace(d)).collect();
    let lines: Vec<Vec<(f64, f64)>> = traced
        .into_iter()
        .zip(&edges)
        .map(|(s, &d)| s.unwrap_or_else(|| lt.mirror(d)))
        .collect();
    let mut bands = Vec::with_capacity(layout.len() * strips);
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
            &mut bands,
        );
    }
    (Visibility { bands }, lt.calls)
}

/// Extra halvings, beyond the strip size, that locate a change of topology between lines.
pub const EXTRA_DEPTH: u32 = 3;

/// Whether sections can be interpolated between two lines `dd` apart: the same number of
/// sections, and every end moving by at most `4 dd` (an edge at least 14 degrees from the
/// band lines; closer to parallel, or a section that ends and another that begins, is
/// refined instead).
fn compatible(s0: &[(f64, f64)], s1: &[(f64, f64)], dd: f64) -> bool {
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
    out: &mut Vec<BandVisibility>,
) {
    if compatible(s0, s1, d1 - d0) {
        for k in 0..strips {
            let (u0, u1) = (k as f64 / strips as f64, (k + 1) as f64 / strips as f64);
            let t = 0.5 * (u0 + u1);
            let sections = s0
                .iter()
                .zip(s1)
                .map(|(x, y)| (x.0 + t * (y.0 - x.0), x.1 + t * (y.1 - x.1)))
                .filter(|x| x.1 > x.0)
                .collect();
            out.push(BandVisibility {
                d_lo: d0 + u0 * (d1 - d0),
                d_hi: d0 + u1 * (d1 - d0),
                sections,
            });
        }
    } else if depth > 0 {
        let dm = 0.5 * (d0 + d1);
        let sm = lt.get(dm);
        let left = (strips / 2).max(1);
        let right = (strips - strips / 2).max(1);
        refine(d0, s0, dm, &sm, left, depth - 1, lt, out);
        refine(dm, &sm, d1, s1, right, depth - 1, lt, out);
    } else {
        let sections = lt.get(0.5 * (d0 + d1));
        out.push(BandVisibility {
            d_lo: d0,
            d_hi: d1,
            sections,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bisection_finds_a_cone_edge() {
        // Occluder: everything within 0.5 rad of world +X is blocked.
        let frame = LocalFrame::new(DVec3::Y).unwrap(); // x = east = +X
        let (s, _) = band_sections(&frame, PI / 2.0, MarchParams::default(), &|dir: DVec3| {
            dir.x < 0.5f64.cos()
        });
        // On d = pi/2 the line passes through +X at a = 0: blocked for a < 0.5.
        assert_eq!(s.len(), 1);
        assert!((s[0].0 - 0.5).abs() < 1e-4 && s[0].1 == PI, "{s:?}");
    }
}
