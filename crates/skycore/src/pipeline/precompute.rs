//! Basis precompute: band-source visibility at every visible surface point by BVH rays
//! (march + bisection, [`crate::visibility`]), then its basis vector (METHOD.md sections 2–3).
//!
//! Only what the scene requires is traced: lines below the horizon (where the sky is dark) get
//! no ray — half the bands of a wall, none of a roof's ([`crate::visibility`] says what they
//! hold instead).

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

use glam::{DVec3, Vec3, Vec3A};
use rayon::prelude::*;

use super::gbuffer::GBuffer;
use crate::basis::{BandLayout, Visibility, basis_vector};
use crate::frame::LocalFrame;
use crate::scene::Tracer;
use crate::visibility::{MarchParams, from_predicate, interpolated};
use crate::{Error, MAX_DEGREE, Result};

/// Precompute settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PrecomputeParams {
    /// Fourier degree N (N^2 basis luminances per pixel).
    pub degree: usize,
    /// Number of bands.
    pub bands: usize,
    pub march: MarchParams,
    pub sampling: Sampling,
    /// Refuse when the basis would need more memory than this (bytes).
    pub max_bytes: u64,
}

impl PrecomputeParams {
    pub fn new(degree: usize, bands: usize) -> Self {
        Self {
            degree,
            bands,
            march: MarchParams::default(),
            sampling: Sampling::Interpolated(DEFAULT_STRIPS),
            max_bytes: 8 << 30,
        }
    }

    /// Checks the degree, the band count and the memory a basis of `surfaces` pixels needs.
    pub fn check(&self, surfaces: usize) -> Result<()> {
        if self.degree == 0 || self.degree > MAX_DEGREE {
            return Err(Error::Degree(self.degree));
        }
        BandLayout::uniform(self.bands)?;
        if self.march.steps == 0 || self.march.steps > 1 << 16 {
            return Err(Error::Input(format!(
                "march steps {} is invalid: between 1 and 65536",
                self.march.steps
            )));
        }
        if let Sampling::Interpolated(s) = self.sampling
            && !(1..=64).contains(&s)
        {
            return Err(Error::Input(format!(
                "strips per band {s} is invalid: between 1 and 64"
            )));
        }
        if !(self.march.tolerance > 0.0 && self.march.tolerance < 0.1) {
            return Err(Error::Input(format!(
                "bisection tolerance {} rad is invalid: it must be in (0, 0.1)",
                self.march.tolerance
            )));
        }
        let bytes = basis_bytes(surfaces, self.degree);
        if bytes > self.max_bytes {
            return Err(Error::Input(format!(
                "the basis needs {:.2} GiB ({surfaces} surface pixels x N^2 = {} coefficients x 4 bytes), above the limit of {:.2} GiB: lower the degree or the image size",
                bytes as f64 / (1u64 << 30) as f64,
                self.degree * self.degree,
                self.max_bytes as f64 / (1u64 << 30) as f64
            )));
        }
        Ok(())
    }
}

/// Bytes of an f32 basis of `surfaces` pixels at degree `n`.
pub fn basis_bytes(surfaces: usize, n: usize) -> u64 {
    surfaces as u64 * (n * n) as u64 * 4
}

/// The basis of every surface pixel of a G-buffer.
#[derive(Clone, Debug, PartialEq)]
pub struct BasisImage {
    pub degree: usize,
    pub bands: usize,
    pub march: MarchParams,
    pub sampling: Sampling,
    /// `surfaces x N^2`, f32, index `(l-1) N + (m-1)` per surface.
    pub data: Vec<f32>,
    /// Occlusion rays traced.
    pub rays: u64,
}

impl BasisImage {
    /// The basis vector of surface `i`.
    pub fn vector(&self, i: usize) -> &[f32] {
        let k = self.degree * self.degree;
        &self.data[i * k..(i + 1) * k]
    }
}

/// How band visibility is sampled ([`crate::visibility`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sampling {
    /// One line per band centre (the seed's band sources).
    Centre,
    /// Lines at the band edges, sections interpolated over this many strips per band.
    Interpolated(usize),
}

/// Default strips per band of [`Sampling::Interpolated`].
pub const DEFAULT_STRIPS: usize = 4;

impl Sampling {
    /// From a strip count: 0 means [`Sampling::Centre`].
    pub fn from_strips(strips: usize) -> Self {
        if strips == 0 {
            Sampling::Centre
        } else {
            Sampling::Interpolated(strips)
        }
    }

    /// Strip count, 0 for [`Sampling::Centre`].
    pub fn strips(&self) -> usize {
        match self {
            Sampling::Centre => 0,
            Sampling::Interpolated(s) => *s,
        }
    }
}

/// Band visibility at a point: rays from `pos + offset n` (`n` unit). Returns the visibility
/// and the number of rays.
pub fn point_visibility(
    tracer: &Tracer,
    pos: Vec3,
    normal: Vec3,
    offset: f32,
    layout: &BandLayout,
    march: MarchParams,
    sampling: Sampling,
) -> Result<(Visibility, u64)> {
    let frame = LocalFrame::new(normal.as_dvec3())?;
    let origin = Vec3A::from(pos + normal * offset);
    let visible = |dir: DVec3| tracer.sees_sky(origin, Vec3A::from(dir.as_vec3()));
    let (vis, calls) = match sampling {
        Sampling::Centre => from_predicate(&frame, layout, march, visible),
        Sampling::Interpolated(s) => interpolated(&frame, layout, march, s, visible),
    };
    Ok((vis, calls as u64))
}

/// Computes the basis of every surface of `gbuffer` in parallel; `progress(done, total)` is
/// called as rows finish.
pub fn precompute(
    tracer: &Tracer,
    gbuffer: &GBuffer,
    offset: f32,
    params: PrecomputeParams,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<BasisImage> {
    params.check(gbuffer.surfaces.len())?;
    let layout = BandLayout::uniform(params.bands)?;
    let n = params.degree;
    let k = n * n;
    let rays = AtomicU64::new(0);
    let done = AtomicUsize::new(0);
    let total = gbuffer.surfaces.len();
    let mut data = vec![0f32; total * k];
    let chunk = 256;
    data.par_chunks_mut(chunk * k)
        .enumerate()
        .try_for_each(|(c, out)| -> Result<()> {
            for (j, o) in out.chunks_mut(k).enumerate() {
                let s = &gbuffer.surfaces[c * chunk + j];
                let (vis, r) = point_visibility(
                    tracer,
                    s.pos,
                    s.normal,
                    offset,
                    &layout,
                    params.march,
                    params.sampling,
                )?;
                rays.fetch_add(r, Ordering::Relaxed);
                let b = basis_vector(&vis, n)?;
                for (x, y) in o.iter_mut().zip(&b) {
                    *x = *y as f32;
                }
            }
            let d = done.fetch_add(out.len() / k, Ordering::Relaxed) + out.len() / k;
            progress(d, total);
            Ok(())
        })?;
    Ok(BasisImage {
        degree: n,
        bands: params.bands,
        march: params.march,
        sampling: params.sampling,
        data,
        rays: rays.into_inner(),
    })
}
