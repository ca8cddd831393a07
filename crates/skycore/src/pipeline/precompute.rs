//! Basis precompute: band-source visibility at every visible surface point (exact band lines by
//! plane slicing with occlusion culling, [`crate::scene::fan`], in bands that split where
//! visibility changes, [`crate::visibility::adaptive_lines`]; or, for comparison, lines marched
//! with BVH rays), then its basis vector (METHOD.md sections 3 and 9).
//!
//! Only what the scene requires is traced: the lines of the shared frame cover the sky and
//! nothing else, and the part of each line behind the surface's tangent plane is blocked before
//! the traversal starts.

use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};

use glam::{DVec3, Vec3, Vec3A};

use super::gbuffer::GBuffer;
use super::reuse::{self, Reuse};
use crate::basis::{
    BandLayout, BandSink, BasisAccumulator, Visibility, coefficients, tangent_section,
};
use crate::frame::{SHARED, shared};
use crate::scene::Tracer;
use crate::visibility::{
    Adaptive, LineFn, MarchParams, adaptive_lines_into, band_sections, from_lines_into,
    interpolated_lines_into,
};
use crate::vq::Codebook;
use crate::{Error, MAX_DEGREE, Result};

/// Precompute settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PrecomputeParams {
    /// Fourier degree N (N (N + 1) basis luminances per pixel).
    pub degree: usize,
    /// Number of bands.
    pub bands: usize,
    pub visibility: VisibilityParams,
    /// Refuse when the basis would need more memory than this (bytes).
    pub max_bytes: u64,
    /// Exact bases shared between neighbouring pixels ([`super::reuse`]); off unless set.
    pub reuse: Reuse,
}

impl PrecomputeParams {
    pub fn new(degree: usize, bands: usize) -> Self {
        Self {
            degree,
            bands,
            visibility: VisibilityParams::default(),
            max_bytes: 8 << 30,
            reuse: Reuse::OFF,
        }
    }

    /// Checks the degree, the band count and the memory a basis of `surfaces` pixels needs.
    pub fn check(&self, surfaces: usize) -> Result<()> {
        if self.degree == 0 || self.degree > MAX_DEGREE {
            return Err(Error::Degree(self.degree));
        }
        BandLayout::uniform(self.bands)?;
        self.reuse.check()?;
        if self.visibility.march.steps == 0 || self.visibility.march.steps > 1 << 16 {
            return Err(Error::Setting(format!(
                "march steps {} is invalid: between 1 and 65536",
                self.visibility.march.steps
            )));
        }
        let strips = self.visibility.sampling.strips();
        if !matches!(self.visibility.sampling, BandSampling::Centre) && !(1..=64).contains(&strips)
        {
            return Err(Error::Setting(format!(
                "strips per band {strips} is invalid: between 1 and 64"
            )));
        }
        if let BandSampling::Adaptive(a) = self.visibility.sampling
            && !(a.tolerance.is_finite()
                && a.tolerance > 0.0
                && a.tolerance <= 1.0
                && a.min_width.is_finite()
                && a.min_width >= 1e-6
                && a.min_width <= 0.5)
        {
            return Err(Error::Setting(format!(
                "adaptive bands (tolerance {} sr/rad, narrowest band {} rad) are invalid: the tolerance must be in (0, 1] and the narrowest band in [1e-6, 0.5] rad",
                a.tolerance, a.min_width
            )));
        }
        if !(self.visibility.march.tolerance > 0.0 && self.visibility.march.tolerance < 0.1) {
            return Err(Error::Setting(format!(
                "bisection tolerance {} rad is invalid: it must be in (0, 0.1)",
                self.visibility.march.tolerance
            )));
        }
        let bytes = basis_bytes(surfaces, self.degree);
        if bytes > self.max_bytes {
            return Err(Error::Budget(format!(
                "the basis needs {:.2} GiB ({surfaces} surface pixels x N (N + 1) = {} coefficients x 4 bytes), above the limit of {:.2} GiB: lower the degree or the image size",
                bytes as f64 / (1u64 << 30) as f64,
                coefficients(self.degree),
                self.max_bytes as f64 / (1u64 << 30) as f64
            )));
        }
        Ok(())
    }
}

/// Bytes of an f32 basis of `surfaces` pixels at degree `n`.
pub fn basis_bytes(surfaces: usize, n: usize) -> u64 {
    surfaces as u64 * coefficients(n) as u64 * 4
}

/// How a basis holds its vectors (`surfaces x N (N + 1)`, index `(l-1)(N+1) + m`).
#[derive(Clone, Debug, PartialEq)]
pub enum Storage {
    /// The raw f32 vectors.
    Raw(Vec<f32>),
    /// Only the vector-quantized basis ([`crate::vq`]): relit from its codewords.
    Quantized(Codebook),
    /// Both: relit from the raw vectors, the codebook kept for the file.
    Both { raw: Vec<f32>, codebook: Codebook },
}

/// One surface's basis vector as held: `gain (vector + residual)`.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceVector<'a> {
    /// The raw vector, or the first-stage codeword.
    pub vector: &'a [f32],
    /// The residual-stage codeword, with a two-stage codebook.
    pub residual: Option<&'a [f32]>,
    pub gain: f32,
}

/// The basis of every surface pixel of a G-buffer.
#[derive(Clone, Debug, PartialEq)]
pub struct BasisImage {
    pub degree: usize,
    pub bands: usize,
    pub visibility: VisibilityParams,
    /// Work of the visibility: BVH nodes visited, or occlusion rays traced.
    pub rays: u64,
    /// Surfaces whose vector was interpolated from exact neighbours ([`super::reuse`]; 0 for a
    /// basis read from a file).
    pub interpolated: usize,
    /// Number of surface pixels.
    count: usize,
    storage: Storage,
}

impl BasisImage {
    /// A basis of `count` surface pixels at degree `degree`; the storage must hold `count`
    /// vectors of [`coefficients`]`(degree)`.
    pub fn new(
        degree: usize,
        bands: usize,
        visibility: VisibilityParams,
        count: usize,
        storage: Storage,
    ) -> Result<Self> {
        if degree == 0 || degree > MAX_DEGREE {
            return Err(Error::Degree(degree));
        }
        let dim = coefficients(degree);
        let check_raw = |raw: &[f32]| {
            if raw.len() != count * dim {
                return Err(Error::Mismatch(format!(
                    "raw basis of {} values for {count} surfaces of {dim} coefficients",
                    raw.len()
                )));
            }
            Ok(())
        };
        let check_cb = |cb: &Codebook| {
            if cb.dim != dim || cb.indices.len() != count || cb.is_empty() {
                return Err(Error::Mismatch(format!(
                    "codebook of dimension {} with {} indices for {count} surfaces of {dim} coefficients",
                    cb.dim,
                    cb.indices.len()
                )));
            }
            if cb.gains.as_ref().is_some_and(|g| g.len() != count) {
                return Err(Error::Mismatch(
                    "codebook gains do not match its indices".into(),
                ));
            }
            cb.check_indices().map_err(Error::Mismatch)
        };
        match &storage {
            Storage::Raw(raw) => check_raw(raw)?,
            Storage::Quantized(cb) => check_cb(cb)?,
            Storage::Both { raw, codebook } => {
                check_raw(raw)?;
                check_cb(codebook)?;
            }
        }
        Ok(Self {
            degree,
            bands,
            visibility,
            rays: 0,
            interpolated: 0,
            count,
            storage,
        })
    }

    /// Number of surface pixels.
    pub fn surfaces(&self) -> usize {
        self.count
    }

    /// How the vectors are held.
    pub fn storage(&self) -> &Storage {
        &self.storage
    }

    /// The raw vectors, when kept.
    pub fn raw(&self) -> Option<&[f32]> {
        match &self.storage {
            Storage::Raw(raw) | Storage::Both { raw, .. } => Some(raw),
            Storage::Quantized(_) => None,
        }
    }

    /// The raw vectors to change in place (a PCA projection), when kept; a codebook made from
    /// them is dropped, since it no longer describes them.
    pub fn raw_mut(&mut self) -> Option<&mut [f32]> {
        if let Storage::Both { raw, .. } = &mut self.storage {
            self.storage = Storage::Raw(std::mem::take(raw));
        }
        match &mut self.storage {
            Storage::Raw(raw) => Some(raw),
            _ => None,
        }
    }

    /// The codebook, when made.
    pub fn codebook(&self) -> Option<&Codebook> {
        match &self.storage {
            Storage::Quantized(cb) | Storage::Both { codebook: cb, .. } => Some(cb),
            Storage::Raw(_) => None,
        }
    }

    /// Whether a relight uses the codewords (the raw vectors are not held).
    pub fn is_quantized(&self) -> bool {
        matches!(self.storage, Storage::Quantized(_))
    }

    /// Adds a codebook of these vectors, keeping the raw ones (`keep_raw`) or dropping them.
    pub fn set_codebook(&mut self, codebook: Codebook, keep_raw: bool) -> Result<()> {
        let Some(raw) = self.raw() else {
            return Err(Error::Mismatch(
                "the basis holds no raw vectors to quantize (it is already a codebook only)".into(),
            ));
        };
        let raw = raw.to_vec();
        let storage = if keep_raw {
            Storage::Both { raw, codebook }
        } else {
            Storage::Quantized(codebook)
        };
        *self = Self::new(
            self.degree,
            self.bands,
            self.visibility,
            self.count,
            storage,
        )?
        .with_rays(self.rays);
        Ok(())
    }

    /// Keeps only the raw vectors (an unquantized relight); an error when they were not kept.
    pub fn keep_raw_only(&mut self) -> Result<()> {
        match std::mem::replace(&mut self.storage, Storage::Raw(Vec::new())) {
            Storage::Raw(raw) | Storage::Both { raw, .. } => {
                self.storage = Storage::Raw(raw);
                Ok(())
            }
            q @ Storage::Quantized(_) => {
                self.storage = q;
                Err(Error::Mismatch(
                    "the basis holds only a codebook (quantize with --keep-raw to keep both)"
                        .into(),
                ))
            }
        }
    }

    /// Keeps only the codebook when there is one (relight as stored).
    pub fn keep_codebook_only(&mut self) {
        if !matches!(self.storage, Storage::Both { .. }) {
            return;
        }
        if let Storage::Both { codebook, .. } =
            std::mem::replace(&mut self.storage, Storage::Raw(Vec::new()))
        {
            self.storage = Storage::Quantized(codebook);
        }
    }

    fn with_rays(mut self, rays: u64) -> Self {
        self.rays = rays;
        self
    }

    /// The basis vector of surface `i`: the raw one with gain 1 when kept, else its codewords
    /// and gain.
    pub fn vector_gain(&self, i: usize) -> SurfaceVector<'_> {
        match &self.storage {
            Storage::Quantized(cb) => SurfaceVector {
                vector: cb.vector(i),
                residual: cb.residual_vector(i),
                gain: cb.gain(i),
            },
            _ => SurfaceVector {
                vector: self.vector(i),
                residual: None,
                gain: 1.0,
            },
        }
    }

    /// The vectors a relight indexes ([`super::relight::PixelRecord::vector`]), `N (N + 1)` each:
    /// the codewords of a codebook-only basis, else the raw vectors.
    pub fn relight_vectors(&self) -> &[f32] {
        match &self.storage {
            Storage::Quantized(cb) => &cb.codewords,
            Storage::Raw(raw) | Storage::Both { raw, .. } => raw,
        }
    }

    /// Vector-quantizes the raw vectors into `k` codewords (LBG in the space weighted by
    /// [`crate::vq::luminance_scale`] with exponent `power`, gain-shape when `gain_shape`) and
    /// rounds the codebook to f16 as the file stores it; `progress(iteration, distortion)`.
    ///
    /// With `residual` of at least 2, a residual stage of that many codewords follows
    /// ([`crate::vq::residual_stage`]; 0: none); its LBG reports after the first's, the
    /// iteration count going on.
    pub fn quantize(
        &self,
        k: usize,
        residual: usize,
        power: f32,
        gain_shape: bool,
        progress: &(dyn Fn(usize, f64) + Sync),
    ) -> Result<(Codebook, crate::vq::LbgReport)> {
        let Some(raw) = self.raw() else {
            return Err(Error::Mismatch(
                "the basis holds no raw vectors to quantize (it is already a codebook only)".into(),
            ));
        };
        let scale = crate::vq::luminance_scale(self.degree, power);
        let (mut cb, report) = crate::vq::lbg_scaled(
            raw,
            coefficients(self.degree),
            &scale,
            crate::vq::LbgParams::new(k),
            gain_shape,
            progress,
        )?;
        cb.round_to_f16();
        if residual == 0 {
            return Ok((cb, report));
        }
        let done = report.distortion.len();
        let second = crate::vq::residual_stage(
            &mut cb,
            raw,
            &scale,
            crate::vq::LbgParams::residual(residual),
            &|i, d| progress(done + i, d),
        )?;
        cb.round_to_f16();
        Ok((cb, report.then(second)))
    }

    /// The raw basis vector of surface `i` when kept, else its codeword (without its gain:
    /// see [`BasisImage::vector_gain`]).
    pub fn vector(&self, i: usize) -> &[f32] {
        let k = coefficients(self.degree);
        match &self.storage {
            Storage::Quantized(cb) => cb.vector(i),
            Storage::Raw(raw) | Storage::Both { raw, .. } => &raw[i * k..(i + 1) * k],
        }
    }
}

/// How band visibility is sampled ([`crate::visibility`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BandSampling {
    /// One line per band centre (the seed's band sources).
    Centre,
    /// Lines at the band edges, sections interpolated over this many strips per band.
    Interpolated(usize),
    /// Bands split where visibility changes ([`crate::visibility::adaptive_lines`]): the
    /// default, with the tolerance of the accuracy preset.
    Adaptive(Adaptive),
}

/// How the visible sections of one line are found ([`crate::visibility`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineMethod {
    /// March with rays and bisect every change ([`MarchParams`]): misses features narrower
    /// than the march step.
    Rays,
    /// Slice the scene with the line's plane ([`Tracer::slice_sections`]): exact, with
    /// occlusion culling.
    Planes,
}

impl LineMethod {
    /// The default for a scene of any size: exact plane slicing. With occlusion culling
    /// ([`crate::scene::fan`]) its cost follows what a line sees, not what its plane cuts, so
    /// the old crossover to rays on large scenes (4,000 triangles, when every cut triangle was
    /// sliced) is gone; rays stay for comparison (docs/visibility.md).
    pub fn auto() -> Self {
        LineMethod::Planes
    }

    /// 0 rays, 1 planes (file code).
    pub fn code(&self) -> u32 {
        match self {
            LineMethod::Rays => 0,
            LineMethod::Planes => 1,
        }
    }

    pub fn from_code(c: u32) -> Option<Self> {
        match c {
            0 => Some(LineMethod::Rays),
            1 => Some(LineMethod::Planes),
            _ => None,
        }
    }
}

/// Default strips per band of [`BandSampling::Interpolated`].
pub const DEFAULT_STRIPS: usize = 4;

impl BandSampling {
    /// From a strip count: 0 means [`BandSampling::Centre`].
    pub fn from_strips(strips: usize) -> Self {
        if strips == 0 {
            BandSampling::Centre
        } else {
            BandSampling::Interpolated(strips)
        }
    }

    /// Strip count, 0 for [`BandSampling::Centre`].
    pub fn strips(&self) -> usize {
        match self {
            BandSampling::Centre => 0,
            BandSampling::Interpolated(s) => *s,
            BandSampling::Adaptive(a) => a.strips,
        }
    }

    /// `(kind, strips, tolerance, min width)` as the basis file stores them (kind 0 centre,
    /// 1 interpolated, 2 adaptive).
    pub fn to_code(&self) -> (u32, usize, f64, f64) {
        match self {
            BandSampling::Centre => (0, 0, 0.0, 0.0),
            BandSampling::Interpolated(s) => (1, *s, 0.0, 0.0),
            BandSampling::Adaptive(a) => (2, a.strips, a.tolerance, a.min_width),
        }
    }

    /// Inverse of [`BandSampling::to_code`].
    pub fn from_code(kind: u32, strips: usize, tolerance: f64, min_width: f64) -> Option<Self> {
        match kind {
            0 => Some(BandSampling::Centre),
            1 => Some(BandSampling::Interpolated(strips)),
            2 => Some(BandSampling::Adaptive(Adaptive {
                tolerance,
                min_width,
                strips,
            })),
            _ => None,
        }
    }
}

/// What the user asks of the precompute: an accuracy, mapped to visibility settings with a
/// stated error target (docs/visibility.md measures each on the demo and Sponza).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Accuracy {
    /// 16 initial bands, tolerance 1e-2 sr/rad, bands down to pi/256.
    Draft,
    /// 32 initial bands, tolerance 1e-3 sr/rad, bands down to pi/1024 (the default).
    Balanced,
    /// 64 initial bands, tolerance 2e-4 sr/rad, bands down to pi/4096.
    Final,
}

impl Accuracy {
    /// Sub-samples per pixel side on edges ([`crate::pipeline::gbuffer::GBuffer::trace_antialiased`]):
    /// 2 x 2, 3 x 3 (the default) and 4 x 4.
    pub fn antialias(&self) -> usize {
        match self {
            Accuracy::Draft => 2,
            Accuracy::Balanced => 3,
            Accuracy::Final => 4,
        }
    }

    /// Initial (uniform) band count.
    pub fn bands(&self) -> usize {
        match self {
            Accuracy::Draft => 16,
            Accuracy::Balanced => 32,
            Accuracy::Final => 64,
        }
    }

    /// The adaptive refinement of this accuracy.
    pub fn adaptive(&self) -> Adaptive {
        let (tolerance, div) = match self {
            Accuracy::Draft => (1e-2, 256.0),
            Accuracy::Balanced => (1e-3, 1024.0),
            Accuracy::Final => (2e-4, 4096.0),
        };
        Adaptive {
            tolerance,
            min_width: std::f64::consts::PI / div,
            strips: DEFAULT_STRIPS,
        }
    }

    /// Pixel reuse of this accuracy ([`super::reuse`], docs/visibility.md): tiles of 8 x 8
    /// pixels, their tested midpoints within 1% / 0.3% / 0.1% of the interpolation.
    pub fn reuse(&self) -> Reuse {
        Reuse {
            tile: 8,
            tolerance: match self {
                Accuracy::Draft => 1e-2,
                Accuracy::Balanced => 3e-3,
                Accuracy::Final => 1e-3,
            },
        }
    }

    /// Exact lines (plane slicing) with this accuracy's adaptive bands.
    pub fn visibility(&self) -> VisibilityParams {
        VisibilityParams {
            lines: LineMethod::Planes,
            march: MarchParams::default(),
            sampling: BandSampling::Adaptive(self.adaptive()),
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            Accuracy::Draft => "draft",
            Accuracy::Balanced => "balanced",
            Accuracy::Final => "final",
        }
    }
}

/// How lines are found and combined into bands.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VisibilityParams {
    pub lines: LineMethod,
    pub march: MarchParams,
    pub sampling: BandSampling,
}

impl VisibilityParams {
    /// The defaults of the products (what `skycli precompute` and `sensors` use without
    /// flags): exact lines and the balanced accuracy's adaptive bands, for a scene of any size
    /// (the culled plane query's cost follows what is visible, not the mesh size).
    pub fn standard() -> Self {
        Accuracy::Balanced.visibility()
    }
}

impl Default for VisibilityParams {
    fn default() -> Self {
        Self {
            lines: LineMethod::Rays,
            march: MarchParams::default(),
            sampling: BandSampling::Interpolated(DEFAULT_STRIPS),
        }
    }
}

/// Band visibility at a point, from `pos + offset n` (`n` unit), in the shared frame with the
/// tangent-plane cut. Returns the visibility and the work: rays traced, or BVH nodes visited.
pub fn point_visibility(
    tracer: &Tracer,
    pos: Vec3,
    normal: Vec3,
    offset: f32,
    layout: &BandLayout,
    params: VisibilityParams,
) -> Result<(Visibility, u64)> {
    let mut bands = Vec::new();
    let work = point_visibility_into(tracer, pos, normal, offset, layout, params, &mut bands)?;
    Ok((Visibility { bands }, work))
}

/// [`point_visibility`] into any [`BandSink`] (the precompute folds the bands into the basis
/// vector as they come, [`BasisAccumulator`]); returns the work.
pub fn point_visibility_into(
    tracer: &Tracer,
    pos: Vec3,
    normal: Vec3,
    offset: f32,
    layout: &BandLayout,
    params: VisibilityParams,
    out: &mut dyn BandSink,
) -> Result<u64> {
    let n = normal.as_dvec3();
    if !(n.is_finite() && n.length() > 1e-12) {
        return Err(Error::Parameter {
            name: "normal length",
            value: n.length(),
            reason: "a normal must be finite and non-zero",
        });
    }
    let n_shared = shared(n.normalize());
    let origin = Vec3A::from(pos + normal * offset);
    let visible = |dir: DVec3| tracer.sees_sky(origin, Vec3A::from(dir.as_vec3()));
    let x = Vec3A::from(SHARED.x.as_vec3());
    let mut rays = |d: f64| band_sections(d, params.march, &visible);
    // Occluders found by one line are tried first on the next (they hide most of it), and the
    // part of each line behind the surface is blocked before the traversal.
    let mut hint = Vec::new();
    let mut planes = |d: f64| {
        let u = SHARED.y * d.cos() + SHARED.z * d.sin();
        let keep = tangent_section(n_shared, d);
        let (s, w) =
            tracer.slice_sections_hinted(origin, x, Vec3A::from(u.as_vec3()), keep, &mut hint);
        (s, w.nodes as usize)
    };
    let line: &mut LineFn<'_> = match params.lines {
        LineMethod::Rays => &mut rays,
        LineMethod::Planes => &mut planes,
    };
    let calls = match params.sampling {
        BandSampling::Centre => from_lines_into(n, layout, line, out),
        BandSampling::Interpolated(s) => interpolated_lines_into(n, layout, s, line, out),
        BandSampling::Adaptive(a) => adaptive_lines_into(n, layout, a, line, out),
    };
    Ok(calls as u64)
}

thread_local! {
    /// Each worker thread's basis accumulator: a point allocates no bands.
    static ACCUMULATOR: RefCell<Option<BasisAccumulator>> = const { RefCell::new(None) };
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
    precompute_cancellable(tracer, gbuffer, offset, params, progress, None)
}

/// [`precompute`] that stops with [`Error::Cancelled`] soon after `cancel` is set (checked
/// before every surface it computes).
pub fn precompute_cancellable(
    tracer: &Tracer,
    gbuffer: &GBuffer,
    offset: f32,
    params: PrecomputeParams,
    progress: &(dyn Fn(usize, usize) + Sync),
    cancel: Option<&AtomicBool>,
) -> Result<BasisImage> {
    params.check(gbuffer.surfaces.len())?;
    if gbuffer.surfaces.is_empty() {
        return Err(Error::Empty(format!(
            "the {}x{} view shows no surface (every pixel sees the sky or nothing): aim the camera at the scene",
            gbuffer.width, gbuffer.height
        )));
    }
    let layout = BandLayout::uniform(params.bands)?;
    let n = params.degree;
    let k = coefficients(n);
    let rays = AtomicU64::new(0);
    let done = AtomicUsize::new(0);
    let total = gbuffer.surfaces.len();
    let mut data = vec![0f32; total * k];
    let report = |count: usize| {
        let d = done.fetch_add(count, Ordering::Relaxed) + count;
        progress(d.min(total), total);
    };
    let exact = |s: usize, out: &mut [f32]| -> Result<()> {
        if cancel.is_some_and(|f| f.load(Ordering::Relaxed)) {
            return Err(Error::Cancelled);
        }
        let s = &gbuffer.surfaces[s];
        ACCUMULATOR.with(|cell| -> Result<()> {
            let mut slot = cell.borrow_mut();
            let acc = match &mut *slot {
                Some(a) if a.degree() == n => a,
                other => other.insert(BasisAccumulator::new(n)?),
            };
            acc.clear();
            let r = point_visibility_into(
                tracer,
                s.pos,
                s.normal,
                offset,
                &layout,
                params.visibility,
                acc,
            )?;
            rays.fetch_add(r, Ordering::Relaxed);
            for (x, y) in out.iter_mut().zip(acc.finish()?) {
                *x = *y as f32;
            }
            Ok(())
        })
    };
    let interpolated = reuse::run(gbuffer, n, params.reuse, &mut data, &exact, &report)?;
    let mut basis = BasisImage::new(
        n,
        params.bands,
        params.visibility,
        total,
        Storage::Raw(data),
    )?
    .with_rays(rays.into_inner());
    basis.interpolated = interpolated;
    Ok(basis)
}
