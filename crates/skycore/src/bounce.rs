//! Diffuse interreflection: the light of sky and sun that reaches a point after bouncing off
//! scene surfaces, with the reflectances applied per slider move (materials stay live).
//! Measurements and the alternative that was dropped: `docs/bounce.md`.
//!
//! ## Design ("patches and transfers", receivers' first bounce exact)
//!
//! * **Patches** (precompute): the surfaces are sampled by area around a focus (the receivers'
//!   bounds) — `spacing` metres apart near it, twice as far each time the distance to it
//!   doubles — with at least one sample on every piece, and the samples are binned into
//!   patches by a voxel key (level, cell, the axis class of the normal facing the side it
//!   lights); each sample gives a patch on either side of its surface, so single-sided and
//!   badly wound meshes bounce from the side that is lit.
//! * **Transfers** (precompute, Monte Carlo with a fixed seed): every patch casts `rays`
//!   cosine-distributed rays from its points; a ray that escapes counts towards one of the sky
//!   bins (about equal solid angle, [`SKY_BINS`]), a ray that hits a surface towards the patch
//!   at the hit (same key). Patch `i`'s row of `T` holds the fractions of its rays per patch,
//!   its sky row the fractions per bin.
//! * **Receivers** (precompute): each casts its own cosine rays ([`Patches::gather`]); every hit
//!   keeps its point, normal, material and base colour ([`Hit`]), casts rays of its own into
//!   the sky bins ([`FirstSky`]) and rays of its own on to the patches ([`Onward`]), out of
//!   fixed budgets a receiver ([`FIRST_SKY_BUDGET`], [`ONWARD_BUDGET`], [`per_hit`]).
//! * **Where patches are measured**: a patch the hits' onward rays land on takes its points
//!   from those landings ([`Patches::adopt`]), and a patch those patches see from their rays'
//!   hits ([`Patches::adopt_second`]), before the transfers are traced: the light that reaches
//!   a receiver from a patch is then measured where it comes from (docs/bounce.md).
//! * **Per move**: the sky's mean luminance per bin, each patch's direct irradiance
//!   `E0 = pi Σ_b s_ib L_b + E_sun max(0, n·s) mean_j V_j` over its points `j` (each shadow
//!   ray leaving along the surface's own normal there), `K - 2` bounces
//!   `E_k = T (rho E_{k-1})` among patches; a receiver's indirect irradiance is, per hit,
//!   `rho_hit (E_sun cos V_hit + pi Σ_b s_hit,b L_b + Σ_A o_hit,A rho_A Σ_{k<=K-2} E_k(A))`
//!   with `o_hit,A` the fraction of the hit's onward rays landing on patch `A`: its first
//!   bounce exact in geometry, the second measured from the hit itself, later ones through the
//!   patches. `K` reflections off scene surfaces before the light reaches the receiver
//!   (Radiance's `-ab K+1`).
//!
//! ## What is approximated
//!
//! * Lambertian bounces: a surface reflects its diffuse albedo ([`diffuse_albedo`]); glossy
//!   and metallic parts (the specular lobe of glTF's BRDF, aluminium, glass) reflect nothing
//!   into the bounces.
//! * Light that has bounced at least once is piecewise constant per patch, measured where the
//!   receivers (and the patches they see) look at it; every transfer is Monte
//!   Carlo (noise falls as `1 / sqrt` of the rays). Skies are binned ([`SKY_BINS`], 573 bins,
//!   6° rings): a circumsolar peak is spread over a bin.
//! * Colour: reflectances and irradiance are linear sRGB; the sky's colour per bin, the sun
//!   white (D65). Sensors report the luminance.

use std::collections::HashMap;
use std::f64::consts::PI;

use glam::{DVec3, Vec3, Vec3A};
use rayon::prelude::*;

use crate::material::Shading;
use crate::scene::{Scene, Tracer};
use crate::sky::Sky;
use crate::spectrum::Sampling;
use crate::sun::SunLight;
use crate::vq::Rng;
use crate::{Error, Result};

/// Rings of the sky bins (6° of altitude each).
const RINGS: usize = 15;

/// Azimuth bins of ring `r` (about equal solid angle: proportional to the ring's cosine).
fn ring_bins(r: usize) -> usize {
    let mid = (r as f64 + 0.5) * (PI / 2.0) / RINGS as f64;
    ((60.0 * mid.cos()).round() as usize).max(3)
}

/// Number of sky bins.
pub static SKY_BINS: std::sync::LazyLock<usize> =
    std::sync::LazyLock::new(|| (0..RINGS).map(ring_bins).sum());

/// First bin of each ring.
fn ring_starts() -> Vec<usize> {
    let mut s = Vec::with_capacity(RINGS + 1);
    let mut acc = 0;
    for r in 0..RINGS {
        s.push(acc);
        acc += ring_bins(r);
    }
    s.push(acc);
    s
}

/// The sky bin of an upward unit world direction.
fn sky_bin(dir: DVec3, starts: &[usize]) -> usize {
    let alt = dir.y.clamp(0.0, 1.0).asin();
    let r = ((alt / (PI / 2.0) * RINGS as f64) as usize).min(RINGS - 1);
    let az = dir.x.atan2(-dir.z).rem_euclid(2.0 * PI);
    let n = ring_bins(r);
    starts[r] + ((az / (2.0 * PI) * n as f64) as usize).min(n - 1)
}

/// The mean linear sRGB luminance of each sky bin (4 x 4 samples a bin).
pub fn bin_luminance(sky: &Sky, sampling: &Sampling) -> Vec<[f64; 3]> {
    let mut out = Vec::with_capacity(*SKY_BINS);
    for r in 0..RINGS {
        let n = ring_bins(r);
        for k in 0..n {
            let mut acc = [0.0; 3];
            let mut w = 0.0;
            for u in 0..4 {
                let alt = (r as f64 + (u as f64 + 0.5) / 4.0) * (PI / 2.0) / RINGS as f64;
                let (sa, ca) = alt.sin_cos();
                for v in 0..4 {
                    let az = (k as f64 + (v as f64 + 0.5) / 4.0) * 2.0 * PI / n as f64;
                    let dir = DVec3::new(ca * az.sin(), sa, -ca * az.cos());
                    let c = sky.rgb(dir, sampling);
                    // Solid angle of a sub-cell is proportional to cos(alt).
                    for ch in 0..3 {
                        acc[ch] += c[ch] * ca;
                    }
                    w += ca;
                }
            }
            out.push(acc.map(|x| x / w));
        }
    }
    out
}

/// Diffuse (Lambertian) albedo of a shading at linear base colour `base`, linear sRGB: the
/// glTF diffuse lobe `(1 - metallic) base` less the 4% a dielectric reflects specularly;
/// a grey Lambert its albedo; the spectral diffuse presets their reflectance at 610 / 550 /
/// 450 nm as R, G, B; aluminium and glass 0 (they reflect only specularly).
pub fn diffuse_albedo(shading: &Shading, base: [f32; 3]) -> [f32; 3] {
    let dielectric = 0.96f32;
    match shading {
        Shading::Gltf { metallic, .. } => {
            base.map(|b| b.clamp(0.0, 1.0) * (1.0 - *metallic as f32) * dielectric)
        }
        Shading::Lambert { albedo } => [*albedo as f32; 3],
        Shading::GltfGrey { base, metallic, .. } => {
            [(*base * (1.0 - metallic)) as f32 * dielectric; 3]
        }
        Shading::GltfColor { base, metallic, .. } => {
            base.map(|b| (b * (1.0 - metallic)) as f32 * dielectric)
        }
        Shading::Aluminium { .. } | Shading::Glass { .. } => [0.0; 3],
        Shading::Measured { index } => {
            let c = crate::material::Curve::Table(*index);
            [610.0, 550.0, 450.0].map(|l| c.at(l) as f32 * dielectric)
        }
    }
}

/// Settings of the bounce precompute.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BounceParams {
    /// Patch spacing inside the focus, metres.
    pub spacing: f64,
    /// Rays per patch.
    pub rays: usize,
    /// Rays per receiver.
    pub gather_rays: usize,
    /// Most patches (a larger spacing is asked for beyond).
    pub max_patches: usize,
    pub seed: u64,
}

impl Default for BounceParams {
    fn default() -> Self {
        Self {
            spacing: 0.5,
            rays: 256,
            gather_rays: 65_536,
            max_patches: 400_000,
            seed: 0x5eed,
        }
    }
}

impl BounceParams {
    pub fn check(&self) -> Result<()> {
        if !(self.spacing.is_finite() && self.spacing > 0.0) {
            return Err(Error::Setting(format!(
                "bounce patch spacing {} m is invalid: it must be positive",
                self.spacing
            )));
        }
        if !(16..=1 << 20).contains(&self.rays) || !(16..=1 << 22).contains(&self.gather_rays) {
            return Err(Error::Setting(format!(
                "bounce rays {} / gather rays {} are invalid: 16 .. 1M",
                self.rays, self.gather_rays
            )));
        }
        Ok(())
    }
}

/// The generator of the bounces: the crate's SplitMix64 ([`crate::vq::Rng`]) with the seed
/// offset by the golden-ratio increment, so that seed 0 does not start at the raw state.
fn rng(seed: u64) -> Rng {
    Rng::new(seed ^ 0x9e37_79b9_7f4a_7c15)
}

/// A cosine-distributed direction about unit `n` from `(u, v)` in the unit square.
pub fn cosine_dir(n: DVec3, u: f64, v: f64) -> DVec3 {
    let (t, b) = n.any_orthonormal_pair();
    let r = u.sqrt();
    let phi = 2.0 * PI * v;
    (t * (r * phi.cos()) + b * (r * phi.sin()) + n * (1.0 - u).max(0.0).sqrt()).normalize()
}

/// `i`-th of `count` points in the unit square: jittered strata on the largest square grid
/// that fits in `count`, uniform for the rest (so every point is uniformly distributed).
pub fn stratified(i: usize, count: usize, rng: &mut Rng) -> (f64, f64) {
    let side = ((count as f64).sqrt().floor() as usize).max(1);
    if i >= side * side {
        return (rng.uniform(), rng.uniform());
    }
    let (a, b) = (i % side, i / side);
    (
        ((a as f64 + rng.uniform()) / side as f64).min(1.0 - 1e-12),
        ((b as f64 + rng.uniform()) / side as f64).min(1.0 - 1e-12),
    )
}

/// Where patches are fine.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Focus {
    lo: Vec3,
    hi: Vec3,
    /// Distance beyond which the spacing grows.
    reach: f32,
}

impl Focus {
    fn distance(&self, p: Vec3) -> f32 {
        (self.lo - p).max(p - self.hi).max(Vec3::ZERO).length()
    }

    /// Level of the nearest point of the box `lo..hi` ([`Focus::level`]).
    fn level_of_box(&self, lo: Vec3, hi: Vec3) -> u32 {
        let gap = (self.lo - hi).max(lo - self.hi).max(Vec3::ZERO).length();
        self.level_at(gap)
    }

    /// Level of a point: 0 within `reach` of the box, +1 each doubling beyond.
    fn level(&self, p: Vec3) -> u32 {
        self.level_at(self.distance(p))
    }

    fn level_at(&self, distance: f32) -> u32 {
        let d = distance / self.reach;
        if d <= 1.0 {
            0
        } else {
            (d.log2().floor() as u32 + 1).min(20)
        }
    }
}

/// Voxel key of an oriented surface point.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct Key {
    level: u32,
    cell: [i32; 3],
    class: u8,
}

fn axis_class(n: Vec3) -> u8 {
    let a = n.abs();
    if a.x >= a.y && a.x >= a.z {
        if n.x >= 0.0 { 0 } else { 1 }
    } else if a.y >= a.z {
        if n.y >= 0.0 { 2 } else { 3 }
    } else if n.z >= 0.0 {
        4
    } else {
        5
    }
}

/// A sparse matrix by rows.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Rows {
    pub start: Vec<u32>,
    pub col: Vec<u32>,
    pub weight: Vec<f32>,
}

impl Rows {
    /// Rows from their `(column, weight)` lists.
    pub fn from_rows(rows: Vec<Vec<(u32, f32)>>) -> Self {
        let mut out = Rows {
            start: Vec::with_capacity(rows.len() + 1),
            ..Default::default()
        };
        out.start.push(0);
        for r in rows {
            for (c, w) in r {
                out.col.push(c);
                out.weight.push(w);
            }
            out.start.push(out.col.len() as u32);
        }
        out
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.start.len().saturating_sub(1)
    }

    /// Whether the row starts are a valid partition of the entries (a file's rows are checked
    /// before use).
    pub fn is_consistent(&self) -> bool {
        !self.start.is_empty()
            && self.start[0] == 0
            && self.start.windows(2).all(|w| w[0] <= w[1])
            && *self.start.last().expect("not empty") as usize == self.col.len()
            && self.col.len() == self.weight.len()
    }

    /// Row `i`'s `(column, weight)` entries.
    pub fn row(&self, i: usize) -> impl Iterator<Item = (usize, f32)> + '_ {
        let (a, b) = (self.start[i] as usize, self.start[i + 1] as usize);
        self.col[a..b]
            .iter()
            .zip(&self.weight[a..b])
            .map(|(&c, &w)| (c as usize, w))
    }

    /// Every row's weighted sum of `x` (per channel): `y_i = Σ_j w_ij x_j`, rows on every core.
    pub fn apply(&self, x: &[[f32; 3]]) -> Vec<[f32; 3]> {
        (0..self.rows())
            .into_par_iter()
            .map(|i| {
                let mut e = [0.0f32; 3];
                for (j, w) in self.row(i) {
                    for ch in 0..3 {
                        e[ch] += w * x[j][ch];
                    }
                }
                e
            })
            .collect()
    }

    pub fn bytes(&self) -> usize {
        4 * self.start.len() + 8 * self.col.len()
    }
}

/// The exact fraction of the cosine distribution about the unit normal `n` (density
/// `max(0, n·ω) / pi`) that falls in each sky bin, above the horizon only: 8 x 8 midpoint cells
/// a bin, each weighted by its exact solid angle (relative error about 1e-5). What a patch
/// under open sky sees of the sky, without its rays' noise.
pub fn open_fractions(n: DVec3) -> Vec<f64> {
    const SUB: usize = 8;
    let ring = (PI / 2.0) / RINGS as f64;
    let mut out = Vec::with_capacity(*SKY_BINS);
    for r in 0..RINGS {
        let bins = ring_bins(r);
        let step = 2.0 * PI / (bins * SUB) as f64;
        for k in 0..bins {
            let mut acc = 0.0;
            for u in 0..SUB {
                let a0 = (r as f64 + u as f64 / SUB as f64) * ring;
                let a1 = (r as f64 + (u + 1) as f64 / SUB as f64) * ring;
                let (sa, ca) = (0.5 * (a0 + a1)).sin_cos();
                let dw = (a1.sin() - a0.sin()) * step;
                for v in 0..SUB {
                    let az = (k * SUB + v) as f64 * step + 0.5 * step;
                    let dir = DVec3::new(ca * az.sin(), sa, -ca * az.cos());
                    acc += n.dot(dir).max(0.0) * dw;
                }
            }
            out.push(acc / PI);
        }
    }
    out
}

/// One origin's rays ([`Patches::trace_transfers`]): fractions per patch hit, per sky bin
/// escaped into, and per sky bin blocked on the way up.
#[derive(Default)]
struct Traced {
    hits: Vec<(u32, f32)>,
    escaped: Vec<(u32, f32)>,
    blocked: Vec<(u32, f32)>,
}

/// The patches whose sky rows are complements (their blocked rays: a patch under open sky
/// sees most of it, and its row would list nearly every bin), with the open sky of their
/// normals: per distinct normal, [`open_fractions`].
#[derive(Clone, Debug, Default, PartialEq)]
struct OpenSky {
    /// Per patch: the index of its normal's table in `fractions`; `u32::MAX` where the row
    /// lists what escaped.
    of: Vec<u32>,
    /// A table of `SKY_BINS` fractions per distinct normal.
    fractions: Vec<f32>,
}

/// The exact bits of a patch's mean normal: patches of one normal share its open-sky table.
fn normal_key(p: &Patch) -> [u32; 3] {
    p.normal.to_array().map(f32::to_bits)
}

impl OpenSky {
    fn new(patches: &[Patch], open: &[bool]) -> Self {
        let mut index: HashMap<[u32; 3], u32> = HashMap::new();
        let mut normals = Vec::new();
        let of = patches
            .iter()
            .zip(open)
            .map(|(p, &o)| {
                if !o {
                    return u32::MAX;
                }
                *index.entry(normal_key(p)).or_insert_with(|| {
                    normals.push(p.normal);
                    (normals.len() - 1) as u32
                })
            })
            .collect();
        let fractions = normals
            .par_iter()
            .flat_map_iter(|n: &Vec3| open_fractions(n.as_dvec3()).into_iter().map(|x| x as f32))
            .collect();
        Self { of, fractions }
    }

    /// Per normal, the open sky's `Σ_b c_b L_b` under the bins' luminance `bins`, for the
    /// normals of patches `needed` marks (0 for the rest).
    fn values(&self, bins: &[[f64; 3]], needed: Option<&[bool]>) -> Vec<[f64; 3]> {
        let mut want = vec![needed.is_none(); self.fractions.len() / *SKY_BINS];
        if let Some(needed) = needed {
            for (&k, &n) in self.of.iter().zip(needed) {
                if n && k != u32::MAX {
                    want[k as usize] = true;
                }
            }
        }
        let bins_n = bins.len();
        want.par_iter()
            .enumerate()
            .map(|(k, &w)| {
                let mut e = [0.0f64; 3];
                if w {
                    for (c, l) in self.fractions[k * bins_n..(k + 1) * bins_n]
                        .iter()
                        .zip(bins)
                    {
                        for ch in 0..3 {
                            e[ch] += *c as f64 * l[ch];
                        }
                    }
                }
                e
            })
            .collect()
    }

    fn bytes(&self) -> usize {
        4 * (self.of.len() + self.fractions.len())
    }
}

/// Most sample points a patch keeps (its sun visibility is their lit fraction). Eight were
/// measured (docs/bounce.md, "Four points a patch or eight"): the Sponza atrium's pictures
/// closer to the path tracer, its sensors and the demo's image test not, so four are kept.
pub const PATCH_POINTS: usize = 4;

/// One patch: where its samples are and what they are made of.
#[derive(Clone, Debug, PartialEq)]
pub struct Patch {
    /// Up to [`PATCH_POINTS`] sample points (rays and the sun start here), with the oriented
    /// normal.
    pub points: Vec<Vec3>,
    /// The surface's own unit normal at each point, on the patch's side (its shadow ray leaves
    /// along it).
    pub normals: Vec<Vec3>,
    pub normal: Vec3,
    /// Area per material, and the area-weighted mean base colour per material.
    pub materials: Vec<(u32, f32, [f32; 3])>,
}

/// The patches of a scene and the transfers among them.
#[derive(Clone, Debug)]
pub struct Patches {
    pub patches: Vec<Patch>,
    focus: Focus,
    spacing: f32,
    keys: HashMap<Key, u32>,
    /// Patch to patch: fraction of a patch's rays hitting each patch.
    pub transfer: Rows,
    /// Patch to sky bin: fraction of its rays escaping into each bin, or for a patch whose
    /// [`Patches::is_open`] holds, of its rays blocked in each bin's direction (its sky light
    /// is then the open sky's, exact, less what the blocked rays would have seen).
    pub sky: Rows,
    /// Which patches' sky rows are complements, with the open sky of their normals.
    open: OpenSky,
    offset: f32,
    /// Unit normal of every scene triangle (zero for degenerate ones).
    normals: Vec<Vec3>,
    pub params: BounceParams,
}

impl Patches {
    /// Samples the scene around the receivers' points, bins the samples into patches and traces
    /// the transfers (module docs).
    pub fn new(
        scene: &Scene,
        tracer: &Tracer,
        receivers: &[Vec3],
        params: BounceParams,
    ) -> Result<Self> {
        Self::build(scene, tracer, receivers, params, true)
    }

    /// [`Patches::new`], with the transfers traced or not (`trace`; then
    /// [`Patches::trace_transfers`] must run before the patches are used).
    pub fn build(
        scene: &Scene,
        tracer: &Tracer,
        receivers: &[Vec3],
        params: BounceParams,
        trace: bool,
    ) -> Result<Self> {
        params.check()?;
        if receivers.is_empty() {
            return Err(Error::Empty("bounces need at least one receiver".into()));
        }
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for p in receivers {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        let extent = (hi - lo).max_element();
        let focus = Focus {
            lo,
            hi,
            reach: (0.5 * extent).max(20.0 * params.spacing as f32).max(10.0),
        };
        Self::build_focus(scene, tracer, focus, params, trace)
    }

    fn build_focus(
        scene: &Scene,
        tracer: &Tracer,
        focus: Focus,
        params: BounceParams,
        trace: bool,
    ) -> Result<Self> {
        let spacing = params.spacing as f32;
        let cell = |level: u32| spacing * (1u32 << level) as f32;
        // Samples: triangles split until their edges are within twice the local spacing, then
        // a Poisson-rounded number of points by area (deterministic per triangle).
        type Sample = (Vec3, Vec3, u32, [f32; 3], f32);
        let per_triangle: Vec<Vec<Sample>> = (0..scene.triangles.len())
            .into_par_iter()
            .map(|t| {
                let n = scene.normal(t);
                if n == Vec3::ZERO {
                    return Vec::new();
                }
                let mut out = Vec::new();
                let mut rng = rng(params.seed ^ (t as u64).wrapping_mul(0x2545_f491_4f6c_dd1d));
                let [a, b, c] = scene.triangles[t];
                let mut stack = vec![(a, b, c, Vec2Bary::corners())];
                while let Some((p0, p1, p2, bary)) = stack.pop() {
                    // The level of the piece's point nearest the focus (a large piece that
                    // reaches into the focus is split as finely as its nearest part needs).
                    let s = cell(focus.level_of_box(p0.min(p1).min(p2), p0.max(p1).max(p2)));
                    let longest = (p1 - p0)
                        .length()
                        .max((p2 - p1).length())
                        .max((p0 - p2).length());
                    if longest > 2.0 * s && stack.len() < 1 << 20 && out.len() < 1 << 24 {
                        let (m01, m12, m20) = ((p0 + p1) / 2.0, (p1 + p2) / 2.0, (p2 + p0) / 2.0);
                        let [b0, b1, b2] = bary.0;
                        let (q01, q12, q20) = ((b0 + b1) / 2.0, (b1 + b2) / 2.0, (b2 + b0) / 2.0);
                        stack.push((p0, m01, m20, Vec2Bary([b0, q01, q20])));
                        stack.push((m01, p1, m12, Vec2Bary([q01, b1, q12])));
                        stack.push((m20, m12, p2, Vec2Bary([q20, q12, b2])));
                        stack.push((m01, m12, m20, Vec2Bary([q01, q12, q20])));
                        continue;
                    }
                    let area = 0.5 * (p1 - p0).cross(p2 - p0).length();
                    let expected = area / (s * s);
                    // At least one sample on every piece, so that every surface a ray can
                    // hit has a patch in its own cell (a cell without one would send its
                    // hits to a neighbour, often another surface).
                    let count = (expected.floor() as usize
                        + usize::from(rng.uniform() < expected.fract() as f64))
                    .max(1);
                    for _ in 0..count {
                        let (mut u, mut v) = (rng.uniform() as f32, rng.uniform() as f32);
                        if u + v > 1.0 {
                            (u, v) = (1.0 - u, 1.0 - v);
                        }
                        let p = p0 + (p1 - p0) * u + (p2 - p0) * v;
                        let [b0, b1, b2] = bary.0;
                        let uv = b0 + (b1 - b0) * u + (b2 - b0) * v;
                        let base = scene.base_color(t, uv);
                        // Each sample stands for its share of the piece's area.
                        out.push((p, n, scene.triangle_material[t], base, area / count as f32));
                    }
                }
                out
            })
            .collect();
        let total: usize = per_triangle.iter().map(Vec::len).sum();
        if total > 20_000_000 {
            return Err(Error::Budget(format!(
                "bounce patches at {} m spacing: {total} surface samples, too many: give a larger spacing",
                params.spacing
            )));
        }
        let key_of = |p: Vec3, n: Vec3| {
            let level = focus.level(p);
            let c = cell(level);
            Key {
                level,
                cell: [
                    (p.x / c).floor() as i32,
                    (p.y / c).floor() as i32,
                    (p.z / c).floor() as i32,
                ],
                class: axis_class(n),
            }
        };
        let mut keys: HashMap<Key, u32> = HashMap::new();
        let mut patches: Vec<Patch> = Vec::new();
        let mut normal_sums: Vec<Vec3> = Vec::new();
        let mut weight_sums: Vec<f32> = Vec::new();
        for (p, n, m, base, area) in per_triangle.into_iter().flatten() {
            for side in [n, -n] {
                let k = key_of(p, side);
                let id = *keys.entry(k).or_insert_with(|| {
                    patches.push(Patch {
                        points: Vec::new(),
                        normals: Vec::new(),
                        normal: Vec3::ZERO,
                        materials: Vec::new(),
                    });
                    normal_sums.push(Vec3::ZERO);
                    weight_sums.push(0.0);
                    patches.len() as u32 - 1
                }) as usize;
                let patch = &mut patches[id];
                // PATCH_POINTS points drawn by area from all of the patch's samples (reservoir).
                weight_sums[id] += area;
                if patch.points.len() < PATCH_POINTS {
                    patch.points.push(p);
                    patch.normals.push(side);
                } else {
                    let mut h = (id as u64)
                        ^ (weight_sums[id].to_bits() as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
                    h ^= h >> 29;
                    let u =
                        (h.wrapping_mul(0xbf58_476d_1ce4_e5b9) >> 11) as f64 / (1u64 << 53) as f64;
                    if u < PATCH_POINTS as f64 * area as f64 / weight_sums[id] as f64 {
                        let slot = (h % PATCH_POINTS as u64) as usize;
                        patch.points[slot] = p;
                        patch.normals[slot] = side;
                    }
                }
                normal_sums[id] += side * area;
                match patch.materials.iter_mut().find(|x| x.0 == m) {
                    Some(x) => {
                        let a = x.1 + area;
                        for (c, b) in x.2.iter_mut().zip(base) {
                            *c = (*c * x.1 + b * area) / a.max(1e-30);
                        }
                        x.1 = a;
                    }
                    None => patch.materials.push((m, area, base)),
                }
            }
        }
        if patches.len() > params.max_patches {
            return Err(Error::Budget(format!(
                "{} bounce patches at {} m spacing, more than {}: give a larger spacing",
                patches.len(),
                params.spacing,
                params.max_patches
            )));
        }
        for (patch, s) in patches.iter_mut().zip(normal_sums) {
            patch.normal = s.normalize_or_zero();
        }
        let mut out = Self {
            patches,
            focus,
            spacing,
            keys,
            transfer: Rows::default(),
            sky: Rows::default(),
            open: OpenSky::default(),
            offset: scene.ray_offset(),
            normals: (0..scene.triangles.len())
                .map(|t| scene.normal(t))
                .collect(),
            params,
        };
        if trace {
            out.trace_transfers(tracer);
        }
        Ok(out)
    }

    /// Traces every patch's transfers and sky rows from its current points.
    pub fn trace_transfers(&mut self, tracer: &Tracer) {
        let origins: Vec<(Vec<Vec3>, Vec3)> = self
            .patches
            .iter()
            .map(|p| (p.points.clone(), p.normal))
            .collect();
        let traced = self.trace(tracer, &origins, self.params.rays);
        // The shorter list: a patch under open sky keeps the few rays that were blocked. The
        // open sky of its normal costs a table of SKY_BINS fractions (half a row entry's bytes
        // each, and as much work a move), shared by the patches of that normal: a normal's
        // patches take complements when the entries they save outweigh it.
        let saving = |t: &Traced| t.escaped.len() as i64 - t.blocked.len() as i64;
        let mut saved: HashMap<[u32; 3], i64> = HashMap::new();
        for (p, t) in self.patches.iter().zip(&traced) {
            if saving(t) > 0 {
                *saved.entry(normal_key(p)).or_default() += saving(t);
            }
        }
        let mut open = Vec::with_capacity(traced.len());
        let (mut transfer, mut sky) = (Vec::new(), Vec::new());
        for (p, t) in self.patches.iter().zip(traced) {
            let complement = saving(&t) > 0 && 2 * saved[&normal_key(p)] > *SKY_BINS as i64;
            open.push(complement);
            sky.push(if complement { t.blocked } else { t.escaped });
            transfer.push(t.hits);
        }
        self.transfer = Rows::from_rows(transfer);
        self.sky = Rows::from_rows(sky);
        self.open = OpenSky::new(&self.patches, &open);
    }

    /// Gives every patch with points in `seen` (surface point, the normal of the side seen) up
    /// to [`PATCH_POINTS`] of them, evenly spread over the list; returns which patches took
    /// some. Light that reaches the receivers from a patch is then measured where they (or
    /// their hits' rays) see it, brighter than the patch's average (docs/bounce.md).
    pub fn adopt(&mut self, seen: Vec<Vec<(Vec3, Vec3)>>) -> Vec<bool> {
        let mut taken = vec![false; self.patches.len()];
        for ((p, pts), t) in self.patches.iter_mut().zip(seen).zip(&mut taken) {
            if pts.is_empty() {
                continue;
            }
            // The middle of each of k equal runs of the list: the hits come in ray order, so
            // runs starting at its head would leave the last rays' part of the patch out
            // (an up-facing receiver's grazing rays: Sponza's gallery sensor's second bounce of
            // sun 10-18% low over four seeds, within 0.2% with the middles).
            let k = pts.len().min(PATCH_POINTS);
            let at = |i: usize| (2 * i + 1) * pts.len() / (2 * k);
            p.points = (0..k).map(|i| pts[at(i)].0).collect();
            p.normals = (0..k).map(|i| pts[at(i)].1).collect();
            *t = true;
        }
        taken
    }

    /// One level further: the patches that the patches marked `seen` (those that took points
    /// where the receivers' rays land on them, [`Patches::adopt`]) see take their points where
    /// those see them (`rays` rays from each seen patch), unless they are marked themselves.
    /// The next bounce is then measured where it is reflected from.
    pub fn adopt_second(&mut self, tracer: &Tracer, seen: &[bool], rays: usize) {
        let found: Vec<Vec<(u32, Vec3, Vec3)>> = (0..self.patches.len())
            .into_par_iter()
            .map(|i| {
                let p = &self.patches[i];
                if !seen[i] || p.points.is_empty() || p.normal == Vec3::ZERO {
                    return Vec::new();
                }
                let mut rng = rng(self.params.seed ^ 0x5ec0 ^ (i as u64).wrapping_mul(0x9e37_79b9));
                let mut out = Vec::new();
                for r in 0..rays {
                    let (u, v) = stratified(r, rays, &mut rng);
                    let d = cosine_dir(p.normal.as_dvec3(), u, v).as_vec3();
                    let o = p.points[r % p.points.len()] + p.normal * self.offset;
                    if let Some((id, x, tn)) = self.landing(tracer, o, d)
                        && !seen[id as usize]
                    {
                        out.push((id, x, tn));
                    }
                }
                out
            })
            .collect();
        let mut points: Vec<Vec<(Vec3, Vec3)>> = vec![Vec::new(); self.patches.len()];
        for (id, x, n) in found.into_iter().flatten() {
            points[id as usize].push((x, n));
        }
        self.adopt(points);
    }

    /// Where a ray from `origin` along unit `dir` lands: the patch there, the point and the
    /// normal of the side it hits (`None` when it escapes or finds no patch).
    fn landing(&self, tracer: &Tracer, origin: Vec3, dir: Vec3) -> Option<(u32, Vec3, Vec3)> {
        let hit = tracer.closest(origin, dir)?;
        let x = origin + dir * hit.t;
        let n = facing(self.normals[hit.triangle], dir);
        self.patch_at(x, n).map(|id| (id, x, n))
    }

    /// The patch at a surface point whose side facing the ray has normal `n`.
    pub fn patch_at(&self, p: Vec3, n: Vec3) -> Option<u32> {
        let level = self.focus.level(p);
        let c = self.spacing * (1u32 << level) as f32;
        let class = axis_class(n);
        let cell = [
            (p.x / c).floor() as i32,
            (p.y / c).floor() as i32,
            (p.z / c).floor() as i32,
        ];
        if let Some(&id) = self.keys.get(&Key { level, cell, class }) {
            return Some(id);
        }
        // A sliver without a sample of its own: the nearest cell around it with one.
        let mut best: Option<(f32, u32)> = None;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let k = Key {
                        level,
                        cell: [cell[0] + dx, cell[1] + dy, cell[2] + dz],
                        class,
                    };
                    if let Some(&id) = self.keys.get(&k) {
                        let d = (self.patches[id as usize].points[0] - p).length_squared();
                        if best.is_none_or(|b| d < b.0) {
                            best = Some((d, id));
                        }
                    }
                }
            }
        }
        best.map(|b| b.1)
    }

    /// Per origin (points sharing an oriented normal), the fractions of `rays` cosine rays
    /// hitting each patch, escaping into each sky bin, and blocked in each sky bin's direction
    /// (hitting anything on the way up).
    fn trace(&self, tracer: &Tracer, origins: &[(Vec<Vec3>, Vec3)], rays: usize) -> Vec<Traced> {
        let starts = ring_starts();
        origins
            .par_iter()
            .enumerate()
            .map(|(i, (points, n))| {
                let mut rng = rng(self.params.seed ^ 0xb0b ^ (i as u64).wrapping_mul(0x9e37_79b9));
                let mut hits: HashMap<u32, u32> = HashMap::new();
                let mut escaped: HashMap<u32, u32> = HashMap::new();
                let mut blocked: HashMap<u32, u32> = HashMap::new();
                let nd = n.as_dvec3();
                if points.is_empty() || nd == DVec3::ZERO {
                    return Traced::default();
                }
                for r in 0..rays {
                    let p = points[r % points.len()];
                    let (u, v) = stratified(r, rays, &mut rng);
                    let dir = cosine_dir(nd, u, v);
                    let origin = p + *n * self.offset;
                    let d32 = dir.as_vec3();
                    match tracer.closest(origin, d32) {
                        Some(hit) => {
                            let x = origin + d32 * hit.t;
                            let tn = facing(self.normals[hit.triangle], d32);
                            if let Some(id) = self.patch_at(x, tn) {
                                *hits.entry(id).or_default() += 1;
                            }
                            if dir.y > 0.0 {
                                *blocked.entry(sky_bin(dir, &starts) as u32).or_default() += 1;
                            }
                        }
                        None if dir.y > 0.0 => {
                            *escaped.entry(sky_bin(dir, &starts) as u32).or_default() += 1;
                        }
                        None => {}
                    }
                }
                let norm = |m: HashMap<u32, u32>| {
                    let mut v: Vec<(u32, f32)> = m
                        .into_iter()
                        .map(|(k, c)| (k, c as f32 / rays as f32))
                        .collect();
                    v.sort_unstable_by_key(|x| x.0);
                    v
                };
                Traced {
                    hits: norm(hits),
                    escaped: norm(escaped),
                    blocked: norm(blocked),
                }
            })
            .collect()
    }

    /// Gather rows of many receivers (point on the surface, unit normal): per receiver the
    /// fraction of `rays` stratified cosine rays hitting each patch, and per patch the hit
    /// points of every `keep`-th ray (where the receivers see it, for the adoption of points).
    pub fn gather_rows(
        &self,
        tracer: &Tracer,
        receivers: &[(Vec3, Vec3)],
        rays: usize,
        keep: usize,
    ) -> (Rows, Vec<Vec<(Vec3, Vec3)>>) {
        type Row = (Vec<(u32, f32)>, Vec<(u32, Vec3, Vec3)>);
        let per: Vec<Row> = receivers
            .par_iter()
            .enumerate()
            .map(|(i, &(p, n))| {
                let mut rng = rng(self.params.seed ^ 0x1a6e ^ (i as u64).wrapping_mul(0x9e37_79b9));
                let mut hits: HashMap<u32, u32> = HashMap::new();
                let mut kept = Vec::new();
                let origin = p + n * self.offset;
                for r in 0..rays {
                    let (u, v) = stratified(r, rays, &mut rng);
                    let dir = cosine_dir(n.as_dvec3(), u, v).as_vec3();
                    if let Some((id, x, tn)) = self.landing(tracer, origin, dir) {
                        *hits.entry(id).or_default() += 1;
                        if r % keep.max(1) == 0 {
                            kept.push((id, x, tn));
                        }
                    }
                }
                let mut row: Vec<(u32, f32)> = hits
                    .into_iter()
                    .map(|(k, c)| (k, c as f32 / rays as f32))
                    .collect();
                row.sort_unstable_by_key(|x| x.0);
                (row, kept)
            })
            .collect();
        let mut seen: Vec<Vec<(Vec3, Vec3)>> = vec![Vec::new(); self.patches.len()];
        let mut rows = Vec::with_capacity(per.len());
        for (row, kept) in per {
            for (id, x, n) in kept {
                seen[id as usize].push((x, n));
            }
            rows.push(row);
        }
        (Rows::from_rows(rows), seen)
    }

    /// Gather of receivers (point and unit normal): `rays` stratified cosine rays each; every
    /// hit keeps its point, normal, material and base colour (its first bounce of sun light is
    /// measured there each move), casts [`per_hit`]`(FIRST_SKY_BUDGET, rays)` rays into the
    /// sky bins and `per_hit(ONWARD_BUDGET, rays)` rays into the patches (module docs). Also
    /// returns, per patch, where those onward rays landed (up to about [`KEPT_LANDINGS`] a
    /// receiver), for [`Patches::adopt`].
    pub fn gather(
        &self,
        scene: &Scene,
        tracer: &Tracer,
        receivers: &[(Vec3, Vec3)],
        rays: usize,
    ) -> (Gather, Vec<Vec<(Vec3, Vec3)>>) {
        let starts = ring_starts();
        let (sky_rays, onward_rays) = (
            per_hit(FIRST_SKY_BUDGET, rays),
            per_hit(ONWARD_BUDGET, rays),
        );
        let keep = (rays * onward_rays).div_ceil(KEPT_LANDINGS).max(1);
        type Row = (Vec<Hit>, Vec<FirstSky>, Vec<Onward>, Vec<(u32, Vec3, Vec3)>);
        let per: Vec<Row> = receivers
            .par_iter()
            .enumerate()
            .map(|(i, &(p, n))| {
                let mut rng = rng(self.params.seed ^ 0x9a7e ^ (i as u64).wrapping_mul(0x9e37_79b9));
                let mut hits = Vec::new();
                let mut first: HashMap<(u32, u32), (f32, [f32; 3])> = HashMap::new();
                let mut onward: HashMap<(u32, u32), (f32, [f32; 3])> = HashMap::new();
                let mut landed = Vec::new();
                let w = 1.0 / rays as f32;
                let origin = p + n * self.offset;
                let mut count = 0usize;
                for r in 0..rays {
                    let (u, v) = stratified(r, rays, &mut rng);
                    let dir = cosine_dir(n.as_dvec3(), u, v).as_vec3();
                    let Some(hit) = tracer.closest(origin, dir) else {
                        continue;
                    };
                    let x = origin + dir * hit.t;
                    let tn = facing(self.normals[hit.triangle], dir);
                    let material = scene.triangle_material[hit.triangle];
                    let base = scene.base_color(hit.triangle, hit.bary);
                    let from = x + tn * self.offset;
                    let add = |map: &mut HashMap<(u32, u32), (f32, [f32; 3])>, key, ws: f32| {
                        let e = map.entry((material, key)).or_insert((0.0, [0.0; 3]));
                        e.0 += ws;
                        for (c, b) in e.1.iter_mut().zip(base) {
                            *c += ws * b;
                        }
                    };
                    // The hit's own sky (the first bounce of sky light, exact in geometry):
                    // which sky bins its cosine rays reach, by material and base colour.
                    let ws = w / sky_rays as f32;
                    for q in 0..sky_rays {
                        let (a, c) = stratified(q, sky_rays, &mut rng);
                        let d = cosine_dir(tn.as_dvec3(), a, c);
                        if d.y > 0.0 && tracer.sees_sky(Vec3A::from(from), Vec3A::from(d.as_vec3()))
                        {
                            add(&mut first, sky_bin(d, &starts) as u32, ws);
                        }
                    }
                    // Its own rays on to the patches (the second and later bounces measured
                    // from where the receiver sees the surface, not from the patch's points).
                    let ws = w / onward_rays as f32;
                    for q in 0..onward_rays {
                        let (a, c) = stratified(q, onward_rays, &mut rng);
                        let d = cosine_dir(tn.as_dvec3(), a, c).as_vec3();
                        if let Some((id, y, yn)) = self.landing(tracer, from, d) {
                            add(&mut onward, id, ws);
                            if count.is_multiple_of(keep) {
                                landed.push((id, y, yn));
                            }
                            count += 1;
                        }
                    }
                    hits.push(Hit {
                        pos: from,
                        normal: tn,
                        material,
                        base,
                        weight: w,
                    });
                }
                let sky = sorted_terms(first, |material, bin, weight, weighted_base| FirstSky {
                    material,
                    bin,
                    weight,
                    weighted_base,
                });
                let on = sorted_terms(onward, |material, patch, weight, weighted_base| Onward {
                    material,
                    patch,
                    weight,
                    weighted_base,
                });
                (hits, sky, on, landed)
            })
            .collect();
        let mut landings: Vec<Vec<(Vec3, Vec3)>> = vec![Vec::new(); self.patches.len()];
        let mut gather = Gather::default();
        for (hits, sky, on, landed) in per {
            for (id, y, yn) in landed {
                landings[id as usize].push((y, yn));
            }
            gather.hits.push(hits);
            gather.first_sky.push(sky);
            gather.onward.push(on);
        }
        (gather, landings)
    }

    /// Each patch's diffuse albedo under `shadings` (per scene material).
    pub fn albedo(&self, shadings: &[Shading]) -> Vec<[f32; 3]> {
        self.albedo_where(shadings, None)
    }

    /// [`Patches::albedo`] of the patches `needed` marks (all when `None`; 0 elsewhere).
    pub fn albedo_where(&self, shadings: &[Shading], needed: Option<&[bool]>) -> Vec<[f32; 3]> {
        self.patches
            .par_iter()
            .enumerate()
            .map(|(i, p)| {
                let mut a = [0.0f32; 3];
                if needed.is_some_and(|n| !n[i]) {
                    return a;
                }
                let total: f32 = p.materials.iter().map(|m| m.1).sum();
                for &(m, area, base) in &p.materials {
                    let rho = shadings
                        .get(m as usize)
                        .map_or([0.0; 3], |s| diffuse_albedo(s, base));
                    for ch in 0..3 {
                        a[ch] += rho[ch] * area / total.max(1e-30);
                    }
                }
                a
            })
            .collect()
    }

    /// Direct irradiance (lux, linear sRGB) of every patch from the sky bins' luminance and
    /// the sun (a shadow ray from each of the patch's sample points).
    pub fn direct(
        &self,
        tracer: &Tracer,
        bins: &[[f64; 3]],
        sun: Option<&SunLight>,
    ) -> Vec<[f32; 3]> {
        self.direct_where(tracer, bins, sun, None)
    }

    /// [`Patches::direct`] of the patches `needed` marks (all when `None`; 0 elsewhere).
    pub fn direct_where(
        &self,
        tracer: &Tracer,
        bins: &[[f64; 3]],
        sun: Option<&SunLight>,
        needed: Option<&[bool]>,
    ) -> Vec<[f32; 3]> {
        let open = self.open.values(bins, needed);
        (0..self.patches.len())
            .into_par_iter()
            .map(|i| {
                let mut e = [0.0f64; 3];
                if needed.is_some_and(|n| !n[i]) {
                    return [0.0; 3];
                }
                for (b, w) in self.sky.row(i) {
                    for ch in 0..3 {
                        e[ch] += w as f64 * bins[b][ch];
                    }
                }
                let k = self.open.of.get(i).copied().unwrap_or(u32::MAX);
                for ch in 0..3 {
                    // A complement: the open sky less what the blocked rays would have seen
                    // (never below nothing, where the estimate's noise would take it).
                    e[ch] = PI
                        * if k == u32::MAX {
                            e[ch]
                        } else {
                            (open[k as usize][ch] - e[ch]).max(0.0)
                        };
                }
                let p = &self.patches[i];
                if let Some(s) = sun
                    && !p.points.is_empty()
                {
                    // The sun's cosine on the patch's mean normal times the fraction of its
                    // points (up to PATCH_POINTS) whose shadow ray, leaving along the surface's own
                    // normal there, reaches the sky. (The cosine of each point's own normal
                    // was measured worse: Sponza's sensors 4.2% off at K 2 against 3.6%.)
                    let dir = s.sun.direction();
                    let cos = p.normal.as_dvec3().dot(dir);
                    let mut sum = 0.0;
                    if cos > 0.0 {
                        for (x, n) in p.points.iter().zip(&p.normals) {
                            if tracer.sees_sky(
                                Vec3A::from(*x + *n * self.offset),
                                Vec3A::from(dir.as_vec3()),
                            ) {
                                sum += cos;
                            }
                        }
                    }
                    for v in &mut e {
                        *v += s.illuminance * sum / p.points.len() as f64;
                    }
                }
                e.map(|v| v as f32)
            })
            .collect()
    }

    /// Irradiance of every patch summed over `E_0 .. E_{K-1}` (`K = bounces`; module docs),
    /// and the same without `E_0` (what has bounced at least once).
    pub fn irradiance(
        &self,
        direct: &[[f32; 3]],
        albedo: &[[f32; 3]],
        bounces: usize,
    ) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
        self.irradiance_within(direct, albedo, bounces, None)
    }

    /// [`Patches::irradiance`], with bounce `k` computed only at patches whose `hops` (the
    /// fewest transfers to where the light is gathered) are at most `bounces - 1 - k`: beyond,
    /// its light would not reach the receivers within the bounce count (those patches' sums
    /// then stop short; `None` computes every patch fully).
    pub fn irradiance_within(
        &self,
        direct: &[[f32; 3]],
        albedo: &[[f32; 3]],
        bounces: usize,
        hops: Option<&[u8]>,
    ) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
        let n = self.patches.len();
        let mut total: Vec<[f32; 3]> = direct.to_vec();
        let mut bounced = vec![[0.0f32; 3]; n];
        let mut reflected: Vec<[f32; 3]> = direct
            .par_iter()
            .zip(albedo)
            .map(|(e, a)| [e[0] * a[0], e[1] * a[1], e[2] * a[2]])
            .collect();
        let mut last = vec![[0.0f32; 3]; n];
        for k in 1..bounces {
            let reach = bounces - 1 - k;
            last.par_iter_mut().enumerate().for_each(|(i, e)| {
                *e = [0.0f32; 3];
                if hops.is_some_and(|h| h[i] as usize > reach) {
                    return;
                }
                for (j, w) in self.transfer.row(i) {
                    for ch in 0..3 {
                        e[ch] += w * reflected[j][ch];
                    }
                }
            });
            (
                total.par_iter_mut(),
                bounced.par_iter_mut(),
                reflected.par_iter_mut(),
            )
                .into_par_iter()
                .zip(last.par_iter().zip(albedo))
                .for_each(|((t, b, r), (l, a))| {
                    for ch in 0..3 {
                        t[ch] += l[ch];
                        b[ch] += l[ch];
                        r[ch] = l[ch] * a[ch];
                    }
                });
        }
        (total, bounced)
    }

    /// Patches for relighting only, from their stored parts (a basis file's): the patch
    /// lookup of the precompute ([`Patches::patch_at`]) finds nothing in them.
    /// `open[i]`: patch `i`'s sky row lists its blocked rays ([`Patches::sky`]).
    pub fn from_parts(
        patches: Vec<Patch>,
        transfer: Rows,
        sky: Rows,
        open: &[bool],
        offset: f32,
        params: BounceParams,
    ) -> Self {
        Self {
            open: OpenSky::new(&patches, open),
            patches,
            focus: Focus {
                lo: Vec3::ZERO,
                hi: Vec3::ZERO,
                reach: 1.0,
            },
            spacing: params.spacing as f32,
            keys: HashMap::new(),
            transfer,
            sky,
            offset,
            normals: Vec::new(),
            params,
        }
    }

    /// Ray offset off the surfaces (metres).
    pub fn offset(&self) -> f32 {
        self.offset
    }

    /// Whether patch `i`'s sky row lists its blocked rays rather than its escaped ones (the
    /// row is then the shorter: a patch under open sky).
    pub fn is_open(&self, i: usize) -> bool {
        self.open.of.get(i).is_some_and(|&k| k != u32::MAX)
    }

    /// Whether the transfers and sky rows are consistent with the patches.
    pub fn fits(&self) -> bool {
        let n = self.patches.len();
        self.open.of.len() == n
            && self.transfer.is_consistent()
            && self.sky.is_consistent()
            && self.transfer.rows() == n
            && self.sky.rows() == n
            && self.transfer.col.iter().all(|&j| (j as usize) < n)
            && self.sky.col.iter().all(|&b| (b as usize) < *SKY_BINS)
            && self
                .patches
                .iter()
                .all(|p| p.points.len() <= PATCH_POINTS && p.normals.len() == p.points.len())
    }

    /// Bytes of the patches and transfers.
    pub fn bytes(&self) -> usize {
        self.transfer.bytes()
            + self.sky.bytes()
            + self.open.bytes()
            + self.patches.len() * (64 + 24)
    }
}

/// A receiver's ray that hit a surface: the first bounce of sun light is measured here each
/// move (its own shadow ray).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Already offset off the surface.
    pub pos: Vec3,
    pub normal: Vec3,
    pub material: u32,
    pub base: [f32; 3],
    pub weight: f32,
}

/// Sky rays of a receiver's first bounce, all its hits together.
pub const FIRST_SKY_BUDGET: usize = 1 << 19;

/// Rays of a receiver's hits on to the patches (its second and later bounces), all together.
pub const ONWARD_BUDGET: usize = 1 << 18;

/// Landings of the onward rays a receiver keeps for the patches' points.
pub const KEPT_LANDINGS: usize = 16_384;

/// Rays each of a receiver's `rays` hits casts out of a `budget` for them all (1 to 32).
pub fn per_hit(budget: usize, rays: usize) -> usize {
    (budget / rays.max(1)).clamp(1, 32)
}

/// One term of a receiver's first bounce of sky light: the weight of the sky bin `bin` seen by
/// the receiver's hits on material `material`, and that weight times their base colour (the
/// albedo is linear in the base colour, so materials stay live).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FirstSky {
    pub material: u32,
    pub bin: u32,
    pub weight: f32,
    pub weighted_base: [f32; 3],
}

/// One term of a receiver's second and later bounces: the weight of the onward rays of its
/// hits on material `material` that landed on patch `patch`, and that weight times their base
/// colour (so the hits' albedo stays live, as in [`FirstSky`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Onward {
    pub material: u32,
    pub patch: u32,
    pub weight: f32,
    pub weighted_base: [f32; 3],
}

/// What receivers gather: their hits one by one (for the sun's first bounce), the first bounce
/// of sky light from their hits' own sky, and their hits' onward rays into the patches.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Gather {
    pub hits: Vec<Vec<Hit>>,
    pub first_sky: Vec<Vec<FirstSky>>,
    pub onward: Vec<Vec<Onward>>,
}

/// A material's diffuse albedo as `slope * base + offset`, per channel ([`diffuse_albedo`] is
/// linear in the base colour).
fn albedo_lines(shadings: &[Shading]) -> Vec<([f32; 3], [f32; 3])> {
    shadings
        .iter()
        .map(|s| {
            let zero = diffuse_albedo(s, [0.0; 3]);
            let one = diffuse_albedo(s, [1.0; 3]);
            (std::array::from_fn(|c| one[c] - zero[c]), zero)
        })
        .collect()
}

impl Gather {
    pub fn bytes(&self) -> usize {
        use std::mem::size_of;
        let rows = |n: usize, each: usize| size_of::<Vec<u8>>() + each * n;
        self.hits
            .iter()
            .map(|h| rows(h.len(), size_of::<Hit>()))
            .sum::<usize>()
            + self
                .first_sky
                .iter()
                .map(|t| rows(t.len(), size_of::<FirstSky>()))
                .sum::<usize>()
            + self
                .onward
                .iter()
                .map(|t| rows(t.len(), size_of::<Onward>()))
                .sum::<usize>()
    }

    /// The first bounce of sky light (lux, linear sRGB) at every receiver under bin luminances
    /// `bins` and materials `shadings`.
    pub fn first_sky(&self, bins: &[[f64; 3]], shadings: &[Shading]) -> Vec<[f32; 3]> {
        reflected(&self.first_sky, shadings, |t| {
            let l = bins[t.bin as usize];
            (
                (t.material, t.weight, t.weighted_base),
                std::array::from_fn(|ch| (PI * l[ch]) as f32),
            )
        })
    }

    /// The first bounce of sun light (lux, linear sRGB) at every receiver: per hit its albedo
    /// times the sun's illuminance on it, by its own shadow ray.
    pub fn first_sun(
        &self,
        tracer: &Tracer,
        shadings: &[Shading],
        sun: &SunLight,
    ) -> Vec<[f32; 3]> {
        let (d, lux) = (sun.sun.direction(), sun.illuminance);
        let dir = Vec3A::from(d.as_vec3());
        self.hits
            .par_iter()
            .map(|hits| {
                let mut e = [0.0f32; 3];
                for h in hits {
                    let cos = h.normal.as_dvec3().dot(d);
                    if cos <= 0.0 || !tracer.sees_sky(Vec3A::from(h.pos), dir) {
                        continue;
                    }
                    let rho = shadings
                        .get(h.material as usize)
                        .map_or([0.0; 3], |s| diffuse_albedo(s, h.base));
                    for ch in 0..3 {
                        e[ch] += h.weight * rho[ch] * (lux * cos) as f32;
                    }
                }
                e
            })
            .collect()
    }

    /// The later bounces (lux, linear sRGB) at every receiver: per onward term the hits'
    /// albedo times the radiosity `albedo * irradiance` of the patch their rays landed on
    /// (`irradiance`: the patches' `E_0 + .. + E_{K-2}` for `K` bounces).
    pub fn onward(
        &self,
        irradiance: &[[f32; 3]],
        albedo: &[[f32; 3]],
        shadings: &[Shading],
    ) -> Vec<[f32; 3]> {
        reflected(&self.onward, shadings, |t| {
            let (irr, a) = (irradiance[t.patch as usize], albedo[t.patch as usize]);
            (
                (t.material, t.weight, t.weighted_base),
                std::array::from_fn(|ch| a[ch] * irr[ch]),
            )
        })
    }
}

/// The `(material, key)` sums of a receiver's rays as terms sorted by material and key.
fn sorted_terms<T>(
    sums: HashMap<(u32, u32), (f32, [f32; 3])>,
    term: impl Fn(u32, u32, f32, [f32; 3]) -> T,
) -> Vec<T> {
    let mut v: Vec<_> = sums.into_iter().collect();
    v.sort_unstable_by_key(|x| x.0);
    v.into_iter()
        .map(|((material, key), (weight, weighted_base))| {
            term(material, key, weight, weighted_base)
        })
        .collect()
}

/// Per receiver, the sum over its terms of their hits' albedo times the light each term sees:
/// `parts(term)` gives its `(material, weight, weight times base colour)` and that light. The
/// albedo is [`albedo_lines`]' `slope * base + offset` summed over the term's hits; a term of a
/// material beyond `shadings` adds nothing.
fn reflected<T: Sync>(
    terms: &[Vec<T>],
    shadings: &[Shading],
    parts: impl Fn(&T) -> ((u32, f32, [f32; 3]), [f32; 3]) + Sync,
) -> Vec<[f32; 3]> {
    let lines = albedo_lines(shadings);
    terms
        .par_iter()
        .map(|terms| {
            let mut e = [0.0f32; 3];
            for t in terms {
                let ((material, weight, weighted_base), light) = parts(t);
                let Some((slope, offset)) = lines.get(material as usize) else {
                    continue;
                };
                for ch in 0..3 {
                    let rho_w = slope[ch] * weighted_base[ch] + offset[ch] * weight;
                    e[ch] += light[ch] * rho_w;
                }
            }
            e
        })
        .collect()
}

/// Barycentric corners of a sub-triangle (of the original's vertices 1 and 2, as `Vec2`).
#[derive(Clone, Copy, Debug)]
struct Vec2Bary([glam::Vec2; 3]);

impl Vec2Bary {
    fn corners() -> Self {
        Self([glam::Vec2::ZERO, glam::Vec2::X, glam::Vec2::Y])
    }
}

/// Unit normal `n` of a surface turned to the side a ray along `dir` hits.
fn facing(n: Vec3, dir: Vec3) -> Vec3 {
    if n.dot(dir) > 0.0 { -n } else { n }
}

/// Luminance of linear sRGB.
pub fn luminance(c: [f32; 3]) -> f64 {
    0.2126 * c[0] as f64 + 0.7152 * c[1] as f64 + 0.0722 * c[2] as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sky_bins_cover_the_hemisphere_once() {
        let starts = ring_starts();
        let n = *SKY_BINS;
        assert_eq!(starts[RINGS], n);
        let mut seen = vec![0usize; n];
        let mut rng = rng(1);
        for _ in 0..200_000 {
            let d = cosine_dir(DVec3::Y, rng.uniform(), rng.uniform());
            seen[sky_bin(d, &starts)] += 1;
        }
        assert!(seen.iter().all(|&c| c > 0), "every bin is reachable");
        // A uniform sky's bins all carry its luminance.
        let sky = Sky::new(
            crate::sky::SkyModel::Uniform,
            crate::sky::Sun::from_degrees(30.0, 0.0).unwrap(),
            1000.0,
        )
        .unwrap();
        let sampling = crate::pipeline::light::default_sampling();
        for b in bin_luminance(&sky, &sampling) {
            assert!((b[1] - 1000.0).abs() < 1e-6, "{b:?}");
        }
    }

    #[test]
    fn cosine_directions_have_the_cosine_mean() {
        let mut rng = rng(7);
        let n = DVec3::new(0.3, 0.8, -0.2).normalize();
        let m = 100_000;
        let mean: f64 = (0..m)
            .map(|i| cosine_dir(n, stratified(i, m, &mut rng).0, rng.uniform()).dot(n))
            .sum::<f64>()
            / m as f64;
        // E[cos] under p = cos / pi is 2/3.
        assert!((mean - 2.0 / 3.0).abs() < 2e-3, "{mean}");
    }

    #[test]
    fn open_fractions_are_the_cosine_lobe_in_each_bin() {
        // In all: the part of a cosine lobe tilted by beta that lies above the horizon,
        // (1 + cos beta) / 2 (the sky view factor of an open tilted plane).
        for beta in [0.0f64, 0.3, 1.0, PI / 2.0, 2.0, 2.8, PI] {
            let n = DVec3::new(beta.sin() * 0.6, beta.cos(), beta.sin() * 0.8);
            let sum: f64 = open_fractions(n).iter().sum();
            assert!(
                (sum - (1.0 + beta.cos()) / 2.0).abs() < 1e-4,
                "beta {beta}: {sum}"
            );
        }
        // Bin by bin: cosine rays drawn about the normal and binned as the transfers bin
        // them, within five standard errors of each fraction.
        let n = DVec3::new(0.5, 0.7, -0.3).normalize();
        let c = open_fractions(n);
        let (starts, m) = (ring_starts(), 2_000_000);
        let mut count = vec![0usize; c.len()];
        let mut rng = rng(11);
        for _ in 0..m {
            let d = cosine_dir(n, rng.uniform(), rng.uniform());
            if d.y > 0.0 {
                count[sky_bin(d, &starts)] += 1;
            }
        }
        for (b, (&k, &f)) in count.iter().zip(&c).enumerate() {
            let sigma = (f.max(1e-9) * (1.0 - f) / m as f64).sqrt();
            let got = k as f64 / m as f64;
            assert!(
                (got - f).abs() <= 5.0 * sigma + 1e-6,
                "bin {b}: {got} drawn, {f} exact"
            );
        }
    }

    #[test]
    fn a_complement_row_sees_what_the_escaped_rays_see() {
        // A ground square with a wall on it: ground patches far from the wall see open sky and
        // keep their blocked rays; their sky light (the open sky less the blocked rays) must
        // agree with the escaped rays' count of the same rays, within their noise, and with the
        // exact open sky where nothing blocks.
        let q = |a: Vec3, b: Vec3, c: Vec3, d: Vec3| [[a, b, c], [a, c, d]];
        let mut tris = Vec::new();
        tris.extend(q(
            Vec3::new(-10.0, 0.0, -10.0),
            Vec3::new(10.0, 0.0, -10.0),
            Vec3::new(10.0, 0.0, 10.0),
            Vec3::new(-10.0, 0.0, 10.0),
        ));
        tris.extend(q(
            Vec3::new(-4.0, 0.0, 0.0),
            Vec3::new(4.0, 0.0, 0.0),
            Vec3::new(4.0, 5.0, 0.0),
            Vec3::new(-4.0, 5.0, 0.0),
        ));
        let scene = Scene::from_triangles(tris, crate::scene::Material::gltf_default());
        let tracer = Tracer::new(&scene).unwrap();
        let params = BounceParams {
            spacing: 1.0,
            ..BounceParams::default()
        };
        let patches = Patches::new(&scene, &tracer, &[Vec3::new(0.0, 0.0, 3.0)], params).unwrap();
        let sun = crate::sky::Sun::from_degrees(35.0, 160.0).unwrap();
        let sky = Sky::with_default_scale(crate::sky::SkyModel::Cie(12), sun).unwrap();
        let bins = bin_luminance(&sky, &crate::pipeline::light::default_sampling());
        let kept = patches.direct(&tracer, &bins, None);
        let origins: Vec<(Vec<Vec3>, Vec3)> = patches
            .patches
            .iter()
            .map(|p| (p.points.clone(), p.normal))
            .collect();
        let traced = patches.trace(&tracer, &origins, patches.params.rays);
        let (mut open, mut diffs, mut sum) = (0, Vec::new(), 0.0);
        for (i, t) in traced.iter().enumerate() {
            let escaped: f64 = t
                .escaped
                .iter()
                .map(|&(b, w)| PI * w as f64 * bins[b as usize][1])
                .sum();
            assert!(!patches.is_open(i) || t.blocked.len() < t.escaped.len());
            if !patches.is_open(i) {
                assert!((kept[i][1] as f64 - escaped).abs() <= 1e-4 * escaped.max(1.0));
                continue;
            }
            open += 1;
            let e = kept[i][1] as f64;
            if t.blocked.is_empty() {
                let n = patches.patches[i].normal.as_dvec3();
                let exact: f64 = open_fractions(n)
                    .iter()
                    .zip(&bins)
                    .map(|(c, l)| PI * c * l[1])
                    .sum();
                assert!(
                    (e - exact).abs() <= 1e-5 * exact,
                    "{e} against the open sky's {exact}"
                );
            }
            diffs.push((e - escaped) / e);
            sum += e;
        }
        assert!(
            open > 50,
            "{open} patches under open sky of {}",
            traced.len()
        );
        let mean = diffs.iter().sum::<f64>() / diffs.len() as f64;
        let worst = diffs.iter().fold(0.0f64, |a, d| a.max(d.abs()));
        // 256 stratified rays: a few percent per patch, no bias over the patches.
        assert!(
            mean.abs() < 0.005 && worst < 0.1,
            "mean {mean}, worst {worst} over {open} patches (mean light {})",
            sum / open as f64
        );
    }
}

/// Patches with the gather rows of a set of receivers and a bounce count: what a study needs
/// to add interreflection to its receivers.
#[derive(Clone, Debug)]
pub struct Bounces {
    pub patches: Patches,
    pub gather: Gather,
    pub bounces: usize,
    /// Seconds: patches and their transfers, the receivers' gather.
    pub precompute_s: (f64, f64),
}

/// The indirect illuminance of receivers, split by where the light came from (lux, luminance).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Indirect {
    pub sky: Vec<f64>,
    pub sun: Vec<f64>,
}

impl Bounces {
    /// Patches around `receivers` (point, unit normal) and their gather rows.
    pub fn new(
        scene: &Scene,
        tracer: &Tracer,
        receivers: &[(Vec3, Vec3)],
        params: BounceParams,
        bounces: usize,
    ) -> Result<Self> {
        if bounces > MAX_BOUNCES {
            return Err(Error::Setting(format!(
                "bounces {bounces} is invalid: 0 .. {MAX_BOUNCES}"
            )));
        }
        let t = std::time::Instant::now();
        let points: Vec<Vec3> = receivers.iter().map(|r| r.0).collect();
        let mut patches = Patches::build(scene, tracer, &points, params, false)?;
        let t_sample = t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        let (gather, landings) = patches.gather(scene, tracer, receivers, params.gather_rays);
        let t_gather = t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        let seen = patches.adopt(landings);
        patches.adopt_second(tracer, &seen, 64);
        patches.trace_transfers(tracer);
        Ok(Self {
            patches,
            gather,
            bounces,
            precompute_s: (t_sample + t.elapsed().as_secs_f64(), t_gather),
        })
    }

    /// The receivers' indirect illuminance under `sky` and `sun` with the materials `shadings`
    /// (per scene material): from the sky and from the sun, each carried through the bounces.
    pub fn indirect(
        &self,
        tracer: &Tracer,
        sky: &Sky,
        sampling: &Sampling,
        sun: Option<&SunLight>,
        shadings: &[Shading],
    ) -> Indirect {
        let n = self.gather.hits.len();
        if self.bounces == 0 {
            return Indirect {
                sky: vec![0.0; n],
                sun: vec![0.0; n],
            };
        }
        let albedo = self.patches.albedo(shadings);
        let bins = bin_luminance(sky, sampling);
        // The first bounce from the hits' own sky and sun; the rest from the patches where
        // the hits' own rays land: `E_0 + .. + E_{K-2}` of the patches, reflected there.
        let later = |direct: Vec<[f32; 3]>| {
            let (upto, _) = self.patches.irradiance(&direct, &albedo, self.bounces - 1);
            self.gather.onward(&upto, &albedo, shadings)
        };
        let add = |a: Vec<[f32; 3]>, b: Vec<[f32; 3]>| -> Vec<f64> {
            a.iter()
                .zip(&b)
                .map(|(x, y)| luminance([x[0] + y[0], x[1] + y[1], x[2] + y[2]]))
                .collect()
        };
        let none = || vec![[0.0f32; 3]; n];
        let many = self.bounces > 1;
        let first = self.gather.first_sky(&bins, shadings);
        let rest = if many {
            later(self.patches.direct(tracer, &bins, None))
        } else {
            none()
        };
        let sky_part = add(first, rest);
        let sun_part = match sun {
            Some(s) => {
                let first = self.gather.first_sun(tracer, shadings, s);
                let rest = if many {
                    let dark = vec![[0.0; 3]; bins.len()];
                    later(self.patches.direct(tracer, &dark, Some(s)))
                } else {
                    none()
                };
                add(first, rest)
            }
            None => vec![0.0; n],
        };
        Indirect {
            sky: sky_part,
            sun: sun_part,
        }
    }
}

/// Most bounces.
pub const MAX_BOUNCES: usize = 8;

/// The brute-force judge of interreflection (`skycli bench bounce`, `skycli sensors
/// --bounces`, the bounce tests): `paths` cosine-distributed paths a receiver (stratified
/// first directions), each reflected Lambertianly ([`diffuse_albedo`] of the hit material at
/// the hit's base colour) up to `bounces` times, the sun added at every hit by a shadow ray,
/// the sky where a path escapes after at least one reflection. Independent of the patches: no
/// binning, no voxels, exact geometry at every hit.
#[derive(Clone, Copy)]
pub struct PathJudge<'a> {
    pub scene: &'a Scene,
    pub tracer: &'a Tracer,
    /// Per scene material.
    pub shadings: &'a [Shading],
    pub sampling: &'a Sampling,
    pub bounces: usize,
    pub paths: usize,
}

impl PathJudge<'_> {
    /// The indirect illuminance (lux, luminance) at `receiver` (point, normal) under `sky`
    /// and `sun`, paths seeded `seed`: the mean and its standard error.
    pub fn indirect(
        &self,
        receiver: (Vec3, Vec3),
        sky: &Sky,
        sun: Option<&SunLight>,
        seed: u64,
    ) -> (f64, f64) {
        let (rgb, se) = self.rgb(receiver, sky, sun, seed);
        (luminance(rgb.map(|v| v as f32)), se)
    }

    /// [`PathJudge::indirect`] of the sky and of the sun apart (the sun's under a dark sky,
    /// seed `seed + 3`; zero without a sun): `[(sky, its standard error), (sun, its standard
    /// error)]`.
    pub fn parts(
        &self,
        receiver: (Vec3, Vec3),
        sky: &Sky,
        sun: Option<&SunLight>,
        seed: u64,
    ) -> Result<[(f64, f64); 2]> {
        let from_sky = self.indirect(receiver, sky, None, seed);
        let from_sun = match sun {
            Some(l) => {
                let dark = Sky::new(crate::sky::SkyModel::Uniform, l.sun, 0.0)?;
                self.indirect(receiver, &dark, Some(l), seed + 3)
            }
            None => (0.0, 0.0),
        };
        Ok([from_sky, from_sun])
    }

    /// [`PathJudge::parts`] at every receiver (in parallel), receiver `i` seeded `7 i`: the
    /// judge of `skycli bench bounce`, which `examples/sensor_study` caches, so both seed it
    /// alike.
    pub fn receivers(
        &self,
        receivers: &[(Vec3, Vec3)],
        sky: &Sky,
        sun: Option<&SunLight>,
    ) -> Result<Vec<[(f64, f64); 2]>> {
        receivers
            .par_iter()
            .enumerate()
            .map(|(i, &r)| self.parts(r, sky, sun, 7 * i as u64))
            .collect()
    }

    /// [`PathJudge::indirect`] in linear sRGB (lux per channel), with the standard error of
    /// its luminance.
    pub fn rgb(
        &self,
        receiver: (Vec3, Vec3),
        sky: &Sky,
        sun: Option<&SunLight>,
        seed: u64,
    ) -> ([f64; 3], f64) {
        let PathJudge {
            scene,
            tracer,
            shadings,
            sampling,
            bounces,
            paths,
        } = *self;
        if bounces == 0 || paths == 0 {
            return ([0.0; 3], 0.0);
        }
        let mut total = [0.0f64; 3];
        let offset = scene.ray_offset();
        let (p0, n0) = (receiver.0, receiver.1.normalize());
        let mut rng = rng(seed ^ 0x7a7a);
        let (mut sum, mut sum2) = (0.0f64, 0.0f64);
        let sun_dir = sun.map(|s| s.sun.direction());
        for k in 0..paths {
            let (u, v) = stratified(k, paths, &mut rng);
            let mut dir = cosine_dir(n0.as_dvec3(), u, v);
            let mut origin = p0 + n0 * offset;
            let mut thr = [1.0f64; 3];
            let mut acc = [0.0f64; 3];
            for depth in 1..=bounces + 1 {
                let d32 = dir.as_vec3();
                let Some(hit) = tracer.closest(origin, d32) else {
                    if depth > 1 && dir.y > 0.0 {
                        let l = sky.rgb(dir, sampling);
                        for ch in 0..3 {
                            acc[ch] += thr[ch] * PI * l[ch];
                        }
                    }
                    break;
                };
                if depth > bounces {
                    break;
                }
                let x = origin + d32 * hit.t;
                let n = facing(scene.normal(hit.triangle), d32);
                if n == Vec3::ZERO {
                    break;
                }
                let m = scene.triangle_material[hit.triangle] as usize;
                let rho = shadings.get(m).map_or([0.0; 3], |s| {
                    diffuse_albedo(s, scene.base_color(hit.triangle, hit.bary))
                });
                for ch in 0..3 {
                    thr[ch] *= rho[ch] as f64;
                }
                if thr.iter().all(|&t| t == 0.0) {
                    break;
                }
                origin = x + n * offset;
                if let (Some(s), Some(sd)) = (sun, sun_dir) {
                    let cos = n.as_dvec3().dot(sd);
                    if cos > 0.0 && tracer.sees_sky(Vec3A::from(origin), Vec3A::from(sd.as_vec3()))
                    {
                        for ch in 0..3 {
                            acc[ch] += thr[ch] * s.illuminance * cos;
                        }
                    }
                }
                dir = cosine_dir(n.as_dvec3(), rng.uniform(), rng.uniform());
            }
            let y = 0.2126 * acc[0] + 0.7152 * acc[1] + 0.0722 * acc[2];
            sum += y;
            sum2 += y * y;
            for (t, a) in total.iter_mut().zip(acc) {
                *t += a;
            }
        }
        let n = paths as f64;
        let mean = sum / n;
        let var = (sum2 / n - mean * mean).max(0.0);
        (total.map(|t| t / n), (var / n).sqrt())
    }
}
