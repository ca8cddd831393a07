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
//! vectors within `core_angle` of the normal) integrated by `q x q` samples of its microfacet
//! distribution, each with its own ray, and the grid takes the rest (as the weights do). The
//! direct sun is the same as the method's ([`super::relight::sun_terms`]).
//! Its own convergence is measured by doubling `K` (`docs/pipeline.md`).

use std::f64::consts::PI;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

use glam::{DVec3, Vec3A};
use rayon::prelude::*;

use super::gbuffer::{GBuffer, SKY};
use super::relight::{Image, Lighting, sun_terms};
use super::shading::Shading;
use crate::brdf::Brdf;
use crate::frame::LocalFrame;
use crate::scene::Tracer;
use crate::sky::Sky;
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
            return Err(Error::Input(format!(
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
}

/// Sky light of each term (`∫ rho_t L cos V dω`, cd/m^2) at `origin` (already offset off
/// the surface) with frame `frame` and local view `view`; also the number of rays.
pub fn point_terms(
    tracer: &Tracer,
    origin: Vec3A,
    frame: &LocalFrame,
    view: DVec3,
    sky: &Sky,
    terms: &[&Brdf],
    params: BruteParams,
) -> (Vec<f64>, u64) {
    let k = params.k;
    let (dt, dp) = (0.5 * PI / k as f64, PI / k as f64);
    let sampled: Vec<Option<f64>> = terms
        .iter()
        .map(|b| {
            b.lobe_width()
                .filter(|&w| w < 4.0 * dt)
                .map(|w| core_angle(w, dt))
        })
        .collect();
    let nt = terms.len();
    let mut rays = 0u64;
    let visible = |dir: DVec3| tracer.sees_sky(origin, Vec3A::from(dir.as_vec3()));
    // One sample: its state (0 dark, 1 blocked, 2 visible) and its contribution per term.
    let mut sample = |theta: f64, phi: f64, dw: f64, out: &mut [f64]| -> u8 {
        let (st, ct) = theta.sin_cos();
        let (sp, cp) = phi.sin_cos();
        let l = DVec3::new(st * cp, st * sp, ct);
        let world = frame.to_world(l);
        let lum = sky.luminance(world);
        if lum == 0.0 {
            return 0;
        }
        rays += 1;
        if !visible(world) {
            return 1;
        }
        for (t, b) in terms.iter().enumerate() {
            let rho = match sampled[t] {
                None => b.eval(l, view),
                Some(core) => b.smooth(l, view) + b.lobe_tail(l, view, core.cos()),
            };
            out[t] += rho * lum * ct * dw;
        }
        2
    };
    let cells = 2 * k;
    let mut state = vec![0u8; k * cells];
    let mut contrib = vec![0.0; k * cells * nt];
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
    let mut acc = vec![0.0; nt];
    let r = params.refine;
    let mut sub = vec![0.0; nt];
    for i in 0..k {
        for j in 0..cells {
            let c = i * cells + j;
            let neighbours = [
                (i > 0).then(|| (i - 1) * cells + j),
                (i + 1 < k).then(|| (i + 1) * cells + j),
                Some(i * cells + (j + cells - 1) % cells),
                Some(i * cells + (j + 1) % cells),
            ];
            let edge = r > 1 && neighbours.iter().flatten().any(|&n| state[n] != state[c]);
            if !edge {
                for t in 0..nt {
                    acc[t] += contrib[c * nt + t];
                }
                continue;
            }
            sub.iter_mut().for_each(|x| *x = 0.0);
            let (sdt, sdp) = (dt / r as f64, dp / r as f64);
            for u in 0..r {
                let theta = i as f64 * dt + (u as f64 + 0.5) * sdt;
                let dw = theta.sin() * sdt * sdp;
                for v in 0..r {
                    let phi = j as f64 * dp + (v as f64 + 0.5) * sdp;
                    sample(theta, phi, dw, &mut sub);
                }
            }
            for t in 0..nt {
                acc[t] += sub[t];
            }
        }
    }
    for (t, b) in terms.iter().enumerate() {
        if let Some(core) = sampled[t] {
            for s in b.sample_lobe(view, params.lobe_q, core) {
                let world = frame.to_world(s.dir);
                let lum = sky.luminance(world);
                if lum == 0.0 {
                    continue;
                }
                rays += 1;
                if visible(world) {
                    acc[t] += s.weight * lum;
                }
            }
        }
    }
    (acc, rays)
}

/// The brute-force image of a G-buffer; `progress(done, total)` as rows finish. Also returns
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
    let terms: Vec<Vec<Brdf>> = shadings.iter().map(|s| s.terms()).collect::<Result<_>>()?;
    if let Some(s) = gbuffer
        .surfaces
        .iter()
        .find(|s| s.material as usize >= shadings.len())
    {
        return Err(Error::Input(format!(
            "surface material {} has no shading",
            s.material
        )));
    }
    let (w, h) = (gbuffer.width, gbuffer.height);
    let sky = &lighting.sky;
    let rays = AtomicU64::new(0);
    let done = AtomicUsize::new(0);
    let mut rgb = vec![[0f32; 3]; w * h];
    let mut surface = vec![false; w * h];
    rgb.par_chunks_mut(w)
        .zip(surface.par_chunks_mut(w))
        .enumerate()
        .try_for_each(|(y, (row, mask))| -> Result<()> {
            for x in 0..w {
                let i = y * w + x;
                let si = gbuffer.index[i];
                if si == SKY {
                    row[x] = [sky.luminance(gbuffer.ray(i)) as f32; 3];
                    continue;
                }
                mask[x] = true;
                let s = &gbuffer.surfaces[si as usize];
                let m = s.material as usize;
                let frame = LocalFrame::new(s.normal.as_dvec3())?;
                let view_world = gbuffer.view(s);
                let refs: Vec<&Brdf> = terms[m].iter().collect();
                let origin = Vec3A::from(s.pos + s.normal * offset);
                let (mut j, r) = point_terms(
                    tracer,
                    origin,
                    &frame,
                    frame.to_local(view_world),
                    sky,
                    &refs,
                    params,
                );
                rays.fetch_add(r, Ordering::Relaxed);
                if let Some(sun) = &lighting.sun {
                    let e = sun_terms(tracer, offset, s, &frame, view_world, refs.into_iter(), sun);
                    for (a, b) in j.iter_mut().zip(e) {
                        *a += b;
                    }
                }
                let c = shadings[m].coefs(s.base);
                for ch in 0..3 {
                    let v: f64 = j.iter().enumerate().map(|(k, x)| c[ch][k] as f64 * x).sum();
                    row[x][ch] = v.max(0.0) as f32;
                }
            }
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, h);
            Ok(())
        })?;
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
