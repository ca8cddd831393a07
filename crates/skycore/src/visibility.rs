//! Band-source visibility from an occlusion predicate (METHOD.md section 3): march along each
//! band's sample line `a ∈ [0, pi]` at `d = d_i`, then bisect every change of visibility to a
//! tolerance. The predicate is any `Fn(world direction) -> visible`; the scene pipeline passes
//! BVH occlusion rays, tests pass analytic occluders.

use crate::basis::{BandLayout, BandVisibility, Visibility};
use crate::frame::LocalFrame;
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

/// Visibility of every band of `layout` at a point with frame `frame`; also returns the number
/// of predicate calls.
pub fn from_predicate(
    frame: &LocalFrame,
    layout: &BandLayout,
    params: MarchParams,
    visible: impl Fn(DVec3) -> bool,
) -> (Visibility, usize) {
    let mut calls = 0;
    let bands = (0..layout.len())
        .map(|i| {
            let (lo, mid, hi) = layout.band(i);
            let (sections, c) = band_sections(frame, mid, params, &visible);
            calls += c;
            BandVisibility {
                d_lo: lo,
                d_hi: hi,
                sections,
            }
        })
        .collect();
    (Visibility { bands }, calls)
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
