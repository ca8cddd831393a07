//! The brute-force image (the seed's "previous method"): at every pixel, a dense quadrature
//! of the hemisphere with one visibility ray per direction — no bands, no basis, no weight
//! table — so that comparing the method against it measures every approximation at once.
//!
//! Rule: midpoint rule on `K` polar x `2K` azimuthal cells of the normal's hemisphere,
//! `dω = sin θ dθ dφ`, one ray per cell centre (directions where the sky is dark are not
//! traced). A cell whose state (sky visible, blocked, dark below the horizon) differs from a
//! neighbour's straddles an edge; it is integrated again with `R x R` sub-cells, one ray each
//! (the midpoint rule's error is all at edges, so this buys the accuracy of an `R` times
//! finer grid for a few times the rays). A glossy term whose lobe width is below four polar steps has its core (half
//! vectors within `core_angle` of the normal) integrated by `q x q` strata of its microfacet
//! distribution, each with its own ray and refined on edges the same way, and the grid takes
//! the rest (as the weights do). The
//! direct sun is the same as the method's ([`super::relight::sun_terms`]).
//! Its own convergence is measured by doubling `K` (`docs/pipeline.md`).

use std::f64::consts::PI;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

use glam::{DVec3, Vec3A};
use rayon::prelude::*;

use super::gbuffer::{GBuffer, SKY};
use super::light::{Backdrop, Lighting};
use super::relight::{SunColour, mix, shadow_fractions, sun_unshadowed};
use crate::frame::LocalFrame;
use crate::image::Image;
use crate::material::{Resolved, Shading};
use crate::scene::Tracer;
use crate::sky::Sky;
use crate::spectrum::Sampling;
use crate::weights::core_angle;
use crate::{Error, Result};

/// Settings of the brute-force quadrature.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BruteParams {
    /// Polar cells (the azimuth has twice as many).
    pub k: usize,
    /// Lobe samples per dimension for narrow lobes.
    pub lobe_q: usize,
    /// Sub-cells per dimension of cells on an edge (1: no refinement).
    pub refine: usize,
}

impl Default for BruteParams {
    fn default() -> Self {
        Self {
            k: 64,
            lobe_q: 64,
            refine: 8,
        }
    }
}

impl BruteParams {
    pub fn check(&self) -> Result<()> {
        if !(2..=4096).contains(&self.k)
            || !(2..=4096).contains(&self.lobe_q)
            || !(1..=64).contains(&self.refine)
        {
            return Err(Error::Setting(format!(
                "reference samples K = {}, lobe q = {}, refine = {} are invalid: K and q between 2 and 4096, refine between 1 and 64",
                self.k, self.lobe_q, self.refine
            )));
        }
        Ok(())
    }

    /// Directions per pixel of the hemisphere grid.
    pub fn directions(&self) -> usize {
        2 * self.k * self.k
    }

    /// The settings for judging `shadings`: the defaults, with enough polar cells that every
    /// lobe down to 4 of the default's cells wide is integrated by the refined grid rather than
    /// by sampling its core (up to K = 128). At K = 64 the demo's roughness-0.3 metal facade
    /// (GGX alpha 0.09, under the 0.098 that puts a lobe on the grid) had its core sampled in
    /// rings tens of degrees wide past the core: that judge was 4.7% off K = 128 in one facade
    /// pixel at the low sun, where K = 72 is within 0.41% of K = 128 and K = 128 within 0.26%
    /// of K = 256 (`docs/pipeline.md`, "Narrow lobes").
    pub fn judging(shadings: &[Shading]) -> Result<Self> {
        let mut narrowest = f64::INFINITY;
        for s in shadings {
            for t in s.terms()? {
                if let Some(w) = t.reference()?.lobe_width() {
                    narrowest = narrowest.min(w);
                }
            }
        }
        Ok(Self::default().gridding(narrowest, 128))
    }

    /// These settings with enough polar cells, up to `most`, that a lobe of width `width` is
    /// integrated on the refined grid instead of by sampling its core ([`point_terms`] samples
    /// a lobe narrower than four polar steps `dt = (pi / 2) / K`); unchanged if that takes
    /// more than `most`.
    pub fn gridding(self, width: f64, most: usize) -> Self {
        let k = (2.0 * PI / width).ceil();
        if k <= most as f64 {
            Self {
                k: self.k.max(k as usize),
                ..self
            }
        } else {
            self
        }
    }
}

/// Sky light of each term per colour channel (`∫ rho_t L_c cos V dω`, cd/m^2) at `origin`
/// (already offset off the surface) with frame `frame` and local view `view`, under
/// `sampling`; also the number of rays.
#[allow(clippy::too_many_arguments)]
pub fn point_terms(
    tracer: &Tracer,
    origin: Vec3A,
    frame: &LocalFrame,
    view: DVec3,
    sky: &Sky,
    sampling: &Sampling,
    terms: &[&Resolved],
    params: BruteParams,
) -> (Vec<[f64; 3]>, u64) {
    let k = params.k;
    let (dt, dp) = (0.5 * PI / k as f64, PI / k as f64);
    let sampled: Vec<Option<f64>> = terms
        .iter()
        .map(|t| {
            t.reference()
                .lobe_width()
                .filter(|&w| w < 4.0 * dt)
                .map(|w| core_angle(w, dt))
        })
        .collect();
    let spectral = terms.iter().any(|t| !t.is_grey());
    let nt = terms.len();
    let mut rays = 0u64;
    let visible = |dir: DVec3| tracer.sees_sky(origin, Vec3A::from(dir.as_vec3()));
    let mut buf = vec![0.0; sampling.len()];
    // One sample: its state (0 dark, 1 blocked, 2 visible) and its contribution per term.
    let mut sample = |theta: f64, phi: f64, dw: f64, out: &mut [[f64; 3]]| -> u8 {
        let (st, ct) = theta.sin_cos();
        let (sp, cp) = phi.sin_cos();
        let l = DVec3::new(st * cp, st * sp, ct);
        let world = frame.to_world(l);
        let rgb = sky.rgb(world, sampling);
        if rgb == [0.0; 3] {
            return 0;
        }
        rays += 1;
        if !visible(world) {
            return 1;
        }
        if spectral {
            sky.samples(world, sampling, &mut buf);
        }
        for (t, term) in terms.iter().enumerate() {
            let c = term.channels(rgb, &buf, sampling, |b| match sampled[t] {
                None => b.eval(l, view),
                Some(core) => b.smooth(l, view) + b.lobe_tail(l, view, core.cos()),
            });
            for ch in 0..3 {
                out[t][ch] += c[ch] * ct * dw;
            }
        }
        2
    };
    let cells = 2 * k;
    let mut state = vec![0u8; k * cells];
    let mut contrib = vec![[0.0; 3]; k * cells * nt];
    for i in 0..k {
        let theta = (i as f64 + 0.5) * dt;
        let dw = theta.sin() * dt * dp;
        for j in 0..cells {
            let c = i * cells + j;
            state[c] = sample(
                theta,
                (j as f64 + 0.5) * dp,
                dw,
                &mut contrib[c * nt..(c + 1) * nt],
            );
        }
    }
    let mut acc = vec![[0.0; 3]; nt];
    let add = |acc: &mut [[f64; 3]], x: &[[f64; 3]]| {
        for (a, b) in acc.iter_mut().zip(x) {
            for ch in 0..3 {
                a[ch] += b[ch];
            }
        }
    };
    let r = params.refine;
    let mut sub = vec![[0.0; 3]; nt];
    for i in 0..k {
        for j in 0..cells {
            let c = i * cells + j;
            if !(r > 1 && on_edge(&state, cells, i, j)) {
                add(&mut acc, &contrib[c * nt..(c + 1) * nt]);
                continue;
            }
            sub.iter_mut().for_each(|x| *x = [0.0; 3]);
            let (sdt, sdp) = (dt / r as f64, dp / r as f64);
            for u in 0..r {
                let theta = i as f64 * dt + (u as f64 + 0.5) * sdt;
                let dw = theta.sin() * sdt * sdp;
                for v in 0..r {
                    let phi = j as f64 * dp + (v as f64 + 0.5) * sdp;
                    sample(theta, phi, dw, &mut sub);
                }
            }
            add(&mut acc, &sub);
        }
    }
    // Sampled cores: `lobe_q x lobe_q` strata of the microfacet distribution, one ray each;
    // a stratum whose state differs from a neighbour's is integrated again with `R x R`
    // sub-strata (as the grid's cells: an occluder edge through the core).
    let mut buf = vec![0.0; sampling.len()];
    for (t, term) in terms.iter().enumerate() {
        let Some(core) = sampled[t] else {
            continue;
        };
        let reference = term.reference();
        let q = params.lobe_q;
        let u_max = reference.lobe_cdf(core);
        let (du, dp) = (u_max / q as f64, 2.0 * PI / q as f64);
        // One stratum: its state (0 below the surface or dark, 1 blocked, 2 visible) and
        // its contribution per channel.
        let mut stratum = |u: [f64; 2], phi: [f64; 2]| -> (u8, [f64; 3]) {
            let Some(s) = reference.lobe_stratum(view, u, phi) else {
                return (0, [0.0; 3]);
            };
            let world = frame.to_world(s.dir);
            let rgb = sky.rgb(world, sampling);
            if rgb == [0.0; 3] {
                return (0, [0.0; 3]);
            }
            rays += 1;
            if !visible(world) {
                return (1, [0.0; 3]);
            }
            if !term.is_grey() {
                sky.samples(world, sampling, &mut buf);
            }
            (
                2,
                term.lobe_channels(rgb, &buf, sampling, s.dir, view, s.weight),
            )
        };
        let mut state = vec![0u8; q * q];
        let mut contrib = vec![[0.0; 3]; q * q];
        for i in 0..q {
            for j in 0..q {
                let u = [i as f64 * du, (i + 1) as f64 * du];
                let phi = [j as f64 * dp, (j + 1) as f64 * dp];
                (state[i * q + j], contrib[i * q + j]) = stratum(u, phi);
            }
        }
        let r = params.refine;
        for i in 0..q {
            for j in 0..q {
                let c = i * q + j;
                if !(r > 1 && on_edge(&state, q, i, j)) {
                    for ch in 0..3 {
                        acc[t][ch] += contrib[c][ch];
                    }
                    continue;
                }
                let (su, sp) = (du / r as f64, dp / r as f64);
                for a in 0..r {
                    let u0 = i as f64 * du + a as f64 * su;
                    for b in 0..r {
                        let p0 = j as f64 * dp + b as f64 * sp;
                        let (_, x) = stratum([u0, u0 + su], [p0, p0 + sp]);
                        for ch in 0..3 {
                            acc[t][ch] += x[ch];
                        }
                    }
                }
            }
        }
    }
    (acc, rays)
}

/// Whether cell `(i, j)` of a grid of `cols` columns (the azimuth, which wraps) whose cells
/// have states `state` differs from a neighbour: it straddles an edge.
fn on_edge(state: &[u8], cols: usize, i: usize, j: usize) -> bool {
    let rows = state.len() / cols;
    let c = i * cols + j;
    [
        (i > 0).then(|| c - cols),
        (i + 1 < rows).then(|| c + cols),
        Some(i * cols + (j + cols - 1) % cols),
        Some(i * cols + (j + 1) % cols),
    ]
    .iter()
    .flatten()
    .any(|&n| state[n] != state[c])
}

/// The brute-force image of a G-buffer (edge pixels mix their parts, shadow edges as
/// [`shadow_fractions`]); `progress(done, total)` as surfaces finish. Also returns
/// the number of rays traced.
pub fn render(
    tracer: &Tracer,
    gbuffer: &GBuffer,
    offset: f32,
    shadings: &[Shading],
    lighting: &Lighting,
    params: BruteParams,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<(Image, u64)> {
    params.check()?;
    let sampling = &*lighting.sampling;
    let terms: Vec<Vec<Resolved>> = shadings
        .iter()
        .map(|s| s.terms()?.iter().map(|t| t.resolve(sampling)).collect())
        .collect::<Result<_>>()?;
    let sun = lighting
        .sun
        .filter(|s| s.sun.altitude > 0.0)
        .map(|s| SunColour::new(s, sampling));
    if let Some(s) = gbuffer
        .surfaces
        .iter()
        .find(|s| s.material as usize >= shadings.len())
    {
        return Err(Error::Material(format!(
            "surface material {} has no shading",
            s.material
        )));
    }
    let (w, h) = (gbuffer.width, gbuffer.height);
    let sky = &lighting.sky;
    let backdrop = Backdrop::new(lighting);
    let rays = AtomicU64::new(0);
    let done = AtomicUsize::new(0);
    let total = gbuffer.surfaces.len();
    // Per surface: sky light, and the sun unshadowed (mixed to linear sRGB).
    let per: Vec<([f32; 3], [f32; 3])> = (0..total)
        .into_par_iter()
        .map(|si| -> Result<([f32; 3], [f32; 3])> {
            let s = &gbuffer.surfaces[si];
            let m = s.material as usize;
            let frame = LocalFrame::new(s.normal.as_dvec3())?;
            let view_world = gbuffer.view(s);
            let refs: Vec<&Resolved> = terms[m].iter().collect();
            let origin = Vec3A::from(s.pos + s.normal * offset);
            let (j, r) = point_terms(
                tracer,
                origin,
                &frame,
                frame.to_local(view_world),
                sky,
                sampling,
                &refs,
                params,
            );
            rays.fetch_add(r, Ordering::Relaxed);
            let c = shadings[m].coefs(s.base);
            let n = j.len().min(3);
            let mut e = [[0.0; 3]; 3];
            e[..n].copy_from_slice(&j[..n]);
            let sky_rgb = mix(&c, &e, n).map(|v| v as f32);
            let sun_rgb = sun.as_ref().map_or([0.0; 3], |sun| {
                let e = sun_unshadowed(s, &frame, view_world, refs.into_iter(), sun);
                mix(&c, &e, n).map(|v| v as f32)
            });
            let d = done.fetch_add(1, Ordering::Relaxed) + 1;
            if d.is_multiple_of(256) || d == total {
                progress(d, total);
            }
            Ok((sky_rgb, sun_rgb))
        })
        .collect::<Result<_>>()?;
    let mut per_surface: Vec<[f32; 3]> = per.iter().map(|p| p.0).collect();
    if let Some(sun) = &sun {
        let facing: Vec<bool> = per.iter().map(|p| p.1.iter().any(|&v| v != 0.0)).collect();
        let lit = shadow_fractions(gbuffer, tracer, offset, sun.light.sun.direction(), &facing);
        for ((o, p), f) in per_surface.iter_mut().zip(&per).zip(lit) {
            for (v, sun) in o.iter_mut().zip(p.1) {
                *v += sun * f;
            }
        }
    }
    let rgb: Vec<[f32; 3]> = gbuffer
        .resolve_rgb(&per_surface, |d| backdrop.rgb(d))
        .into_iter()
        .map(|c| c.map(|v| v.max(0.0)))
        .collect();
    let surface = gbuffer.index.iter().map(|&s| s != SKY).collect();
    Ok((
        Image {
            width: w,
            height: h,
            rgb,
            surface,
        },
        rays.into_inner(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gridding_puts_the_narrowest_lobe_on_the_grid() {
        let base = BruteParams::default();
        for (width, k) in [(0.09, 70), (0.15, 64), (0.01, 64), (f64::INFINITY, 64)] {
            let p = base.gridding(width, 128);
            assert_eq!(p.k, k, "width {width}");
            if k > base.k {
                // Not narrower than four polar steps at K, narrower at K - 1.
                let step = |k: usize| 0.5 * PI / k as f64;
                assert!(width >= 4.0 * step(p.k) && width < 4.0 * step(p.k - 1));
            }
        }
    }
}
