//! Narrow specular lobes integrated per surface with their own visibility rays, instead of
//! through the basis (the glossy issue's narrow-lobe representation).
//!
//! A degree-N Fourier series cannot hold a lobe much narrower than `pi / N` next to an occluder
//! edge (`docs/numerics.md`: Beckmann slope 0.15 walls are off by 60-130% in single pixels at
//! N = 10). But a surface's normal and view are fixed by the camera, so its lobe sits at a
//! known place of the sky: the relighter traces, once per surface, one ray for each stratum of
//! the lobe's own microfacet distribution ([`rings`] x [`AZIMUTHS`]: the strata of
//! [`Brdf::sample_lobe`] with the tail stretched), keeps what is visible, and at every move sums
//! `weight · L(direction)` against a table of the sky.
//!
//! **The rule.** A term that is a Beckmann lobe alone (a conductor without a diffuse part: the
//! aluminium preset) of slope below [`SAMPLED_WIDTH`] is *sampled* ([`LobeSplit`]); GGX lobes
//! (glTF, glass) stay in the weight table: their heavy tails reach the whole hemisphere, and
//! sampled with these rings they were off by 5-13% at points whose core was blocked
//! (`docs/pipeline.md`, "Narrow lobes"). Per surface the strata are merged into clusters of [`CLUSTER`] strata: a cluster keeps the sum of its visible strata's
//! weights per colour channel and their weighted mean direction, so the sky, which varies
//! slowly over a few strata, is evaluated once a cluster (the error is second order in the
//! cluster's size) while the visibility is resolved stratum by stratum.
//!
//! **Colour.** A grey term's weight is exact per stratum. A spectral term (aluminium's
//! per-wavelength Fresnel, glass's) keeps per cluster the colour it gives to the achromatic
//! skies' spectrum (D65) at the cluster's mean direction, exact under those skies up to that
//! direction; under a sky whose spectrum varies over the sky (physical, HDR) the term's colour
//! is applied per linear-sRGB channel to the sky's channels (the reflectance's variation inside
//! one channel's band is neglected: aluminium's Fresnel changes by under 1% across a band).
//!
//! **The sky table**: luminance (achromatic skies) or linear sRGB on a `NX x NY` grid of
//! azimuth and altitude (1 degree; 0.5 degrees changed Table 1's worst pixel by 0.02 points and
//! cost five times as much), interpolated bilinearly; the sun disc is not in it (direct sun is separate), and directions
//! below the horizon see no sky, as in the weight table and the brute force.

use std::f64::consts::{FRAC_PI_2, TAU};
use std::sync::{Arc, Mutex};

use glam::{DVec3, Vec3A};
use rayon::prelude::*;

use crate::Result;
use crate::brdf::{Brdf, CookTorrance};
use crate::frame::LocalFrame;
use crate::material::{Resolved, Shading, Term};
use crate::scene::Tracer;
use crate::sky::Sky;
use crate::spectrum::{Sampling, SamplingMode};

/// Beckmann lobes narrower than this (RMS slope) are sampled per surface: the aluminium
/// preset's default 0.15.
pub const SAMPLED_WIDTH: f64 = 0.2;

/// Polar rings of a sampled lobe's half vectors: [`CORE_RINGS`] uniform in the microfacet
/// distribution's cumulative probability up to `1 - TAIL_START`, then [`TAIL_RINGS`] whose
/// remaining probability falls geometrically from [`TAIL_START`] to [`TAIL_END`] (the last
/// one takes all the rest), so the tail that reaches past an occluder or the horizon when
/// the core does not is sampled too.
pub const CORE_RINGS: usize = 12;
pub const TAIL_RINGS: usize = 8;
pub const TAIL_START: f64 = 0.05;
pub const TAIL_END: f64 = 1e-6;

/// Azimuthal strata of each ring (one visibility ray each).
pub const AZIMUTHS: usize = 24;

/// Sub-strata a side of a stratum on an edge (its visibility differs from a neighbour's): the
/// brute force's refinement.
pub const REFINE: usize = 8;

/// An edge stratum whose probability is below this share of what the surface's visible strata
/// hold is not refined (its error is at most its own share).
pub const REFINE_SHARE: f64 = 1e-3;

/// One polar ring of a sampled lobe: the remaining probability `1 - u` of the microfacet
/// distribution at its two bounds, and whether it is split linearly in `u` (core) or
/// geometrically in `1 - u` (tail).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ring {
    hi: f64,
    lo: f64,
    geometric: bool,
}

impl Ring {
    /// `(u, 1 - u)` at fraction `t` of the way from the ring's inner bound to its outer one.
    #[inline]
    fn at(&self, t: f64) -> (f64, f64) {
        let rest = if self.geometric {
            self.hi * (self.lo / self.hi).powf(t)
        } else {
            self.hi + (self.lo - self.hi) * t
        };
        (1.0 - rest, rest)
    }

    /// Probability between fractions `a` and `b` of the ring.
    #[inline]
    fn mass(&self, a: f64, b: f64) -> f64 {
        self.at(a).1 - self.at(b).1
    }
}

/// The polar rings ([`CORE_RINGS`]).
pub fn rings() -> Vec<Ring> {
    let core = 1.0 - TAIL_START;
    let mut out: Vec<Ring> = (0..CORE_RINGS)
        .map(|i| Ring {
            hi: 1.0 - core * i as f64 / CORE_RINGS as f64,
            lo: 1.0 - core * (i + 1) as f64 / CORE_RINGS as f64,
            geometric: false,
        })
        .collect();
    let bound = |k: usize| TAIL_START * (TAIL_END / TAIL_START).powf(k as f64 / TAIL_RINGS as f64);
    out.extend((0..TAIL_RINGS).map(|k| Ring {
        hi: bound(k),
        lo: bound(k + 1),
        geometric: true,
    }));
    out
}

/// Strata a cluster merges, polar (cumulative probability) x azimuthal.
pub const CLUSTER: (usize, usize) = (2, 3);

/// Azimuth and altitude cells of the sky table.
const NX: usize = 360;
const NY: usize = 90;

/// Where a term's sky light is integrated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LobeSplit {
    /// The weight table integrates the whole term.
    Table,
    /// The term is a Beckmann lobe of this slope alone and is sampled per surface; it has no
    /// weight-table entries.
    Sampled { slope: f64 },
}

impl LobeSplit {
    /// The split of `term` ([module docs](self)): a Cook–Torrance conductor without a diffuse
    /// part (grey, or the spectral aluminium) of slope below [`SAMPLED_WIDTH`] is sampled.
    pub fn of(term: &Term) -> Result<Self> {
        Ok(match term.reference()? {
            Brdf::CookTorrance(c) if c.m < SAMPLED_WIDTH && c.kd == 0.0 => {
                Self::Sampled { slope: c.m }
            }
            _ => Self::Table,
        })
    }

    pub fn is_sampled(&self) -> bool {
        matches!(self, Self::Sampled { .. })
    }
}

/// One surface's lobe, ready to trace: the offset ray origin, its frame and local view, and
/// its sampled terms (of the slope [`LobeSet::trace`] is given) with each one's colour
/// coefficients (`coef[c]` of channel `c`).
pub struct SurfaceLobe<'a> {
    pub origin: Vec3A,
    pub frame: LocalFrame,
    pub view: DVec3,
    pub terms: Vec<([f32; 3], &'a Resolved)>,
}

/// A cluster of visible strata: its sky-table cell and interpolation fractions, and its
/// weight per channel (already times the surface's colour coefficients).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Cluster {
    cell: u32,
    fx: f32,
    fy: f32,
    w: [f32; 3],
}

/// Most bytes of traced lobes a [`LobeCache`] keeps (the oldest go first).
pub const LOBE_CACHE_BYTES: usize = 256 << 20;

/// Traced lobes of one view kept across relighters, per scene material, its shading and the
/// spectral sampling mode (what the clusters depend on besides the view): a material change
/// elsewhere, or back to a shading traced before, reuses them instead of tracing again.
#[derive(Debug, Default)]
pub struct LobeCache {
    sets: Mutex<Vec<(LobeKey, Arc<LobeSet>)>>,
}

/// A kept set's scene material, its shading and the sampling mode.
type LobeKey = (u32, Shading, SamplingMode);

impl LobeCache {
    /// The lobes of `material` under `shading` and `mode`, traced by `trace` when not kept.
    pub fn get_or_trace(
        &self,
        material: u32,
        shading: &Shading,
        mode: SamplingMode,
        trace: impl FnOnce() -> LobeSet,
    ) -> (Arc<LobeSet>, bool) {
        let key = (material, shading.clone(), mode);
        {
            let sets = self.sets.lock().unwrap_or_else(|e| e.into_inner());
            if let Some((_, set)) = sets.iter().find(|(k, _)| *k == key) {
                return (set.clone(), true);
            }
        }
        let set = Arc::new(trace());
        let mut sets = self.sets.lock().unwrap_or_else(|e| e.into_inner());
        sets.push((key, set.clone()));
        while sets.len() > 1
            && sets.iter().map(|(_, s)| s.bytes()).sum::<usize>() > LOBE_CACHE_BYTES
        {
            sets.remove(0);
        }
        (set, false)
    }
}

/// Sampled surfaces' clusters: surface `index[k]` has `clusters[start[k]..start[k + 1]]`.
#[derive(Debug, Default)]
pub struct LobeSet {
    index: Vec<u32>,
    start: Vec<u32>,
    clusters: Vec<Cluster>,
    /// Visibility rays traced.
    pub rays: u64,
    /// Strata refined on an edge.
    pub refined: u64,
    /// Wall-clock seconds the tracing took.
    pub seconds: f64,
}

/// The strata of a Beckmann lobe of one slope: per ring its polar position and mass whole and
/// in [`REFINE`] parts, per azimuthal stratum its direction whole and in [`REFINE`] parts.
struct Pattern {
    /// `(cos, sin)` of the half vector's polar angle and the probability, per ring.
    polar: Vec<(f64, f64, f64)>,
    /// The same per ring and part, `[ring * REFINE + x]`.
    polar_sub: Vec<(f64, f64, f64)>,
    /// `(cos, sin)` of the azimuth per stratum, and `[j * REFINE + y]` per part.
    az: Vec<(f64, f64)>,
    az_sub: Vec<(f64, f64)>,
    /// The same in `REFINE / 2` parts (the first level of an edge's refinement).
    polar_half: Vec<(f64, f64, f64)>,
    az_half: Vec<(f64, f64)>,
}

impl Pattern {
    fn new(m: f64) -> Self {
        let rings = rings();
        // A stratum's sample sits at the middle of its probability (the midpoint rule in `u`,
        // whatever the spacing of the bounds).
        let polar_at = |ring: &Ring, a: f64, b: f64| {
            let rest = 0.5 * (ring.at(a).1 + ring.at(b).1);
            let tan2 = -m * m * rest.ln();
            let cos = 1.0 / (1.0 + tan2).sqrt();
            (cos, (1.0 - cos * cos).max(0.0).sqrt(), ring.mass(a, b))
        };
        let r = REFINE as f64;
        let polar = rings.iter().map(|g| polar_at(g, 0.0, 1.0)).collect();
        let polar_sub = rings
            .iter()
            .flat_map(|g| (0..REFINE).map(move |x| polar_at(g, x as f64 / r, (x + 1) as f64 / r)))
            .collect();
        let az_at = |p: f64| {
            let (s, c) = (TAU * p / AZIMUTHS as f64).sin_cos();
            (c, s)
        };
        let az = (0..AZIMUTHS).map(|j| az_at(j as f64 + 0.5)).collect();
        let az_sub = (0..AZIMUTHS * REFINE)
            .map(|k| az_at((k as f64 + 0.5) / r))
            .collect();
        let h = (REFINE / 2) as f64;
        let polar_half = rings
            .iter()
            .flat_map(|g| {
                (0..REFINE / 2).map(move |x| polar_at(g, x as f64 / h, (x + 1) as f64 / h))
            })
            .collect();
        let az_half = (0..AZIMUTHS * REFINE / 2)
            .map(|k| az_at((k as f64 + 0.5) / h))
            .collect();
        Self {
            polar,
            polar_sub,
            az,
            az_sub,
            polar_half,
            az_half,
        }
    }
}

impl LobeSet {
    /// Traces the lobes of the surfaces `surfaces`, `surface(s)` giving each one's, every one a
    /// Beckmann lobe of slope `slope`.
    pub fn trace<'a>(
        surfaces: &[u32],
        slope: f64,
        surface: impl Fn(usize) -> SurfaceLobe<'a> + Sync,
        tracer: &Tracer,
        sampling: &Sampling,
    ) -> Self {
        let t0 = std::time::Instant::now();
        let pat = Pattern::new(slope);
        let per: Vec<(Vec<Cluster>, u64, u64)> = surfaces
            .par_iter()
            .map(|&si| surface_clusters(&surface(si as usize), slope, &pat, tracer, sampling))
            .collect();
        let mut index = Vec::new();
        let mut start = vec![0u32];
        let mut clusters = Vec::with_capacity(per.iter().map(|p| p.0.len()).sum());
        let (mut rays, mut refined) = (0, 0);
        for (&si, (c, r, e)) in surfaces.iter().zip(per) {
            rays += r;
            refined += e;
            if !c.is_empty() {
                index.push(si);
                clusters.extend(c);
                start.push(clusters.len() as u32);
            }
        }
        Self {
            index,
            start,
            clusters,
            rays,
            refined,
            seconds: t0.elapsed().as_secs_f64(),
        }
    }

    /// Surfaces with a sampled lobe (some of it visible).
    pub fn surfaces(&self) -> usize {
        self.index.len()
    }

    /// Clusters kept.
    pub fn clusters(&self) -> usize {
        self.clusters.len()
    }

    /// Bytes the clusters hold.
    pub fn bytes(&self) -> usize {
        self.clusters.len() * std::mem::size_of::<Cluster>()
            + (self.start.len() + self.index.len()) * 4
    }

    /// Adds each surface's sampled sky light (linear sRGB, cd/m^2) under `table` to `out`.
    pub fn add_light(&self, table: &SkyTable, out: &mut [[f32; 3]]) {
        let light: Vec<[f32; 3]> = (0..self.index.len())
            .into_par_iter()
            .map(|k| {
                let clusters = &self.clusters[self.start[k] as usize..self.start[k + 1] as usize];
                let mut acc = [0f32; 3];
                match &table.values {
                    Values::Luminance(v) => {
                        for c in clusters {
                            let l = bilinear(v, c, |x, y, f| x + f * (y - x));
                            for (a, w) in acc.iter_mut().zip(c.w) {
                                *a += w * l;
                            }
                        }
                    }
                    Values::Rgb(v) => {
                        for c in clusters {
                            let l = bilinear(v, c, |x, y, f| {
                                std::array::from_fn(|k| x[k] + f * (y[k] - x[k]))
                            });
                            for ((a, w), l) in acc.iter_mut().zip(c.w).zip(l) {
                                *a += w * l;
                            }
                        }
                    }
                }
                acc
            })
            .collect();
        for (&si, l) in self.index.iter().zip(light) {
            let o = &mut out[si as usize];
            for (o, l) in o.iter_mut().zip(l) {
                *o += l;
            }
        }
    }
}

/// One surface's clusters ([`LobeSet::trace`]) for a Beckmann lobe of slope `m` on the strata
/// `pat`, with the rays it traced and the strata it refined.
fn surface_clusters(
    s: &SurfaceLobe,
    m: f64,
    pat: &Pattern,
    tracer: &Tracer,
    sampling: &Sampling,
) -> (Vec<Cluster>, u64, u64) {
    let (cr, ca) = CLUSTER;
    let q = AZIMUTHS;
    let nrings = CORE_RINGS + TAIL_RINGS;
    let (nr, na) = (nrings.div_ceil(cr), q.div_ceil(ca));
    let v = s.view;
    if v.z <= 0.0 {
        return (Vec::new(), 0, 0);
    }
    // One sample at polar `(cos, sin, mass)` and azimuth `(cos, sin)` of
    // azimuthal share `share`: its state (0 below the surface, 1 below the
    // horizon, 2 blocked, 3 visible) and, when visible, its weight and weighted
    // direction. The weight leaves out the Fresnel factor: the terms' colours take
    // it per cluster (a conductor's exact Fresnel is dear, and it varies little
    // over a cluster).
    let mut rays = 0u64;
    let mut sample = |(ct, st, mass): (f64, f64, f64), (cp, sp): (f64, f64), share: f64| {
        let h = DVec3::new(st * cp, st * sp, ct);
        let vh = v.dot(h);
        let l = 2.0 * vh * h - v;
        if vh <= 0.0 || l.z <= 0.0 {
            return (0u8, 0.0, DVec3::ZERO);
        }
        let world = s.frame.to_world(l);
        if world.y <= 0.0 {
            return (1, 0.0, DVec3::ZERO);
        }
        rays += 1;
        if !tracer.sees_sky(s.origin, Vec3A::from(world.as_vec3())) {
            return (2, 0.0, DVec3::ZERO);
        }
        let w = CookTorrance::sample_geometry(l, v, h) * mass * share;
        (3, w, w * world)
    };
    let mut states = vec![0u8; nrings * q];
    let mut base = vec![(0.0f64, DVec3::ZERO); nrings * q];
    for i in 0..nrings {
        for j in 0..q {
            let (st, w, d) = sample(pat.polar[i], pat.az[j], 1.0 / q as f64);
            states[i * q + j] = st;
            base[i * q + j] = (w, d);
        }
    }
    // The probability the visible strata hold: an edge stratum of less than
    // REFINE_SHARE of it is not refined.
    let seen: f64 = (0..nrings)
        .map(|i| {
            let n = states[i * q..(i + 1) * q]
                .iter()
                .filter(|&&x| x == 3)
                .count();
            pat.polar[i].2 * n as f64 / q as f64
        })
        .sum();
    // Per cluster: the weight sum and the weighted direction sum.
    let add = |c: &mut (f64, DVec3), (w, d): (f64, DVec3)| {
        c.0 += w;
        c.1 += d;
    };
    let mut sums = vec![(0.0f64, DVec3::ZERO); nr * na];
    let mut refined = 0u64;
    let share = 1.0 / (q * REFINE) as f64;
    for i in 0..nrings {
        let small = pat.polar[i].2 / (q as f64) < REFINE_SHARE * seen;
        for j in 0..q {
            let me = states[i * q + j];
            let edge = !small
                && [
                    (i > 0).then(|| (i - 1) * q + j),
                    (i + 1 < nrings).then(|| (i + 1) * q + j),
                    Some(i * q + (j + q - 1) % q),
                    Some(i * q + (j + 1) % q),
                ]
                .iter()
                .flatten()
                .any(|&o| states[o] != me);
            let c = &mut sums[(i / cr) * na + j / ca];
            if !edge {
                if me == 3 {
                    add(c, base[i * q + j]);
                }
                continue;
            }
            refined += 1;
            // Two levels: REFINE / 2 parts a side, then each part whose state
            // differs from a neighbour's in halves again (REFINE a side there).
            const H: usize = REFINE / 2;
            let mut part = [(0u8, 0.0f64, DVec3::ZERO); H * H];
            for x in 0..H {
                for y in 0..H {
                    part[x * H + y] = sample(
                        pat.polar_half[i * H + x],
                        pat.az_half[j * H + y],
                        2.0 * share,
                    );
                }
            }
            for x in 0..H {
                for y in 0..H {
                    let (st, w, d) = part[x * H + y];
                    let differs = [
                            (x > 0).then(|| (x - 1) * H + y),
                            (x + 1 < H).then(|| (x + 1) * H + y),
                            (y > 0).then(|| x * H + y - 1),
                            (y + 1 < H).then(|| x * H + y + 1),
                        ]
                        .iter()
                        .flatten()
                        .any(|&o| part[o].0 != st)
                            // On the stratum's border, against the neighbour beyond.
                            || [
                                (x == 0 && i > 0).then(|| (i - 1) * q + j),
                                (x + 1 == H && i + 1 < nrings).then(|| (i + 1) * q + j),
                                (y == 0).then(|| i * q + (j + q - 1) % q),
                                (y + 1 == H).then(|| i * q + (j + 1) % q),
                            ]
                            .iter()
                            .flatten()
                            .any(|&o| states[o] != st);
                    if !differs {
                        if st == 3 {
                            add(c, (w, d));
                        }
                        continue;
                    }
                    for (a, b) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                        let (st, w, d) = sample(
                            pat.polar_sub[i * REFINE + 2 * x + a],
                            pat.az_sub[j * REFINE + 2 * y + b],
                            share,
                        );
                        if st == 3 {
                            add(c, (w, d));
                        }
                    }
                }
            }
        }
    }
    let mut out = Vec::new();
    for (w, d) in sums {
        if w <= 0.0 {
            continue;
        }
        let dir = d.normalize();
        let local = s.frame.to_local(dir);
        let Some((g, _)) = CookTorrance::lobe_geometry(m, local, v, true) else {
            continue;
        };
        let mut rgb = [0.0f64; 3];
        for (coef, t) in s.terms.iter().take(3) {
            // The term's value per unit luminance of the achromatic skies, over its
            // lobe without the Fresnel factor: its colour at the cluster.
            let col = t.eval_channels([1.0; 3], &sampling.white, sampling, local, v);
            for ch in 0..3 {
                rgb[ch] += coef[ch] as f64 * w * col[ch] / g;
            }
        }
        let (cell, fx, fy) = cell_of(dir);
        out.push(Cluster {
            cell,
            fx,
            fy,
            w: rgb.map(|x| x as f32),
        });
    }
    (out, rays, refined)
}

/// The sky-table cell below and west of the unit world direction `dir` (above the horizon)
/// and its fractions towards the next ones.
fn cell_of(dir: DVec3) -> (u32, f32, f32) {
    let alt = dir.y.clamp(0.0, 1.0).asin();
    let az = dir.x.atan2(-dir.z).rem_euclid(TAU);
    let x = az / TAU * NX as f64;
    let y = alt / FRAC_PI_2 * NY as f64;
    let (ix, iy) = (
        (x.floor() as usize).min(NX - 1),
        (y.floor() as usize).min(NY - 1),
    );
    (
        (iy * (NX + 1) + ix) as u32,
        (x - ix as f64).clamp(0.0, 1.0) as f32,
        (y - iy as f64).clamp(0.0, 1.0) as f32,
    )
}

/// The sky's linear sRGB (cd/m^2) on a grid of azimuth and altitude ([module docs](self)).
pub struct SkyTable {
    /// `(NY + 1) x (NX + 1)`, row `iy` at altitude `iy 90 / NY` degrees, column `ix` at azimuth
    /// `ix 360 / NX` degrees (clockwise from north; the last column repeats the first): the
    /// luminance of an achromatic sky (every channel alike), else linear sRGB.
    values: Values,
}

enum Values {
    Luminance(Vec<f32>),
    Rgb(Vec<[f32; 3]>),
}

impl SkyTable {
    pub fn new(sky: &Sky, sampling: &Sampling) -> Self {
        let dir = |ix: usize, iy: usize| {
            let az = (ix % NX) as f64 * TAU / NX as f64;
            // Just above the horizon on the first row (the sky is 0 below it).
            let alt = (iy as f64 * FRAC_PI_2 / NY as f64).max(1e-9);
            DVec3::new(alt.cos() * az.sin(), alt.sin(), -alt.cos() * az.cos())
        };
        let values = if sky.is_achromatic() {
            Values::Luminance(
                (0..=NY)
                    .into_par_iter()
                    .flat_map_iter(|iy| (0..=NX).map(move |ix| sky.luminance(dir(ix, iy)) as f32))
                    .collect(),
            )
        } else {
            Values::Rgb(
                (0..=NY)
                    .into_par_iter()
                    .flat_map_iter(|iy| {
                        (0..=NX).map(move |ix| sky.rgb(dir(ix, iy), sampling).map(|c| c as f32))
                    })
                    .collect(),
            )
        };
        Self { values }
    }
}

/// Bilinear interpolation at a cluster's cell and fractions of a table of `T`.
#[inline]
fn bilinear<T: Copy>(v: &[T], c: &Cluster, lerp: impl Fn(T, T, f32) -> T) -> T {
    let i = c.cell as usize;
    let lo = lerp(v[i], v[i + 1], c.fx);
    let hi = lerp(v[i + NX + 1], v[i + NX + 2], c.fx);
    lerp(lo, hi, c.fy)
}

/// Solid angle of one sky-table cell at altitude row `iy` (for checks).
#[cfg(test)]
fn cell_solid_angle(iy: usize) -> f64 {
    let (a, b) = (
        iy as f64 * FRAC_PI_2 / NY as f64,
        (iy + 1) as f64 * FRAC_PI_2 / NY as f64,
    );
    (b.sin() - a.sin()) * TAU / NX as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::Shading;
    use crate::pipeline::brute::{BruteParams, point_terms};
    use crate::scene::{Material, Scene};
    use crate::sky::{SkyModel, Sun};
    use glam::Vec3;

    /// The sampled lobe of one surface against the brute force's quadrature at the same point.
    fn sampled_and_brute(
        tracer: &Tracer,
        shading: &Shading,
        origin: Vec3A,
        normal: DVec3,
        view: DVec3,
        sky: &Sky,
        sampling: &Sampling,
    ) -> ([f64; 3], [f64; 3]) {
        let frame = LocalFrame::new(normal).unwrap();
        let terms: Vec<Resolved> = shading
            .terms()
            .unwrap()
            .iter()
            .map(|t| t.resolve(sampling).unwrap())
            .collect();
        let coefs = shading.coefs([0.8, 0.6, 0.4]);
        let v = frame.to_local(view);
        let LobeSplit::Sampled { slope } = LobeSplit::of(&shading.terms().unwrap()[0]).unwrap()
        else {
            panic!("{shading:?} is not sampled");
        };
        let set = LobeSet::trace(
            &[0],
            slope,
            |_| SurfaceLobe {
                origin,
                frame,
                view: v,
                terms: terms
                    .iter()
                    .enumerate()
                    .map(|(k, t)| (std::array::from_fn(|c| coefs[c][k]), t))
                    .collect(),
            },
            tracer,
            sampling,
        );
        let mut out = [[0f32; 3]];
        set.add_light(&SkyTable::new(sky, sampling), &mut out);
        let refs: Vec<&Resolved> = terms.iter().collect();
        let params = BruteParams {
            k: 256,
            lobe_q: 128,
            refine: 8,
        };
        let (j, _) = point_terms(tracer, origin, &frame, v, sky, sampling, &refs, params);
        let mut want = [0.0; 3];
        for (k, jt) in j.iter().enumerate() {
            for c in 0..3 {
                want[c] += coefs[c][k] as f64 * jt[c];
            }
        }
        (out[0].map(|x| x as f64), want)
    }

    #[test]
    fn sampled_lobes_match_the_brute_force() {
        // A tower east of the point (its edge through some of the lobes) under a clear sky.
        let tris = crate::test_util::box_triangles(&crate::test_util::Aabb::new(
            DVec3::new(3.0, -1.0, -2.0),
            DVec3::new(5.0, 6.0, 2.0),
        ));
        let scene = Scene::from_triangles(tris, Material::gltf_default());
        let tracer = Tracer::new(&scene).unwrap();
        let sampling = Sampling::new(Default::default()).unwrap();
        let sun = Sun::from_degrees(30.0, 120.0).unwrap();
        let sky = Sky::with_default_scale(SkyModel::Cie(12), sun).unwrap();
        let origin = Vec3A::from(Vec3::new(0.0, 0.5, 0.0));
        let floor = 1e-3 * sky.zenith_luminance();
        let mut worst: f64 = 0.0;
        for shading in [
            Shading::parse_preset("aluminium").unwrap(),
            Shading::parse_preset("aluminium:0.08").unwrap(),
        ] {
            for (normal, view) in [
                (DVec3::Y, DVec3::new(-1.0, 1.0, 0.0)),
                (DVec3::Y, DVec3::new(-1.0, 0.3, 0.2)),
                (DVec3::NEG_X, DVec3::new(-1.0, -0.2, 0.3)),
                (DVec3::NEG_X, DVec3::new(-1.0, 0.5, -0.3)),
                (DVec3::new(1.0, 1.0, 0.0), DVec3::new(0.2, 1.0, 0.1)),
                (DVec3::new(0.0, 1.0, -1.0), DVec3::new(0.0, 1.0, 0.4)),
            ] {
                let (n, v) = (normal.normalize(), view.normalize());
                let (got, want) =
                    sampled_and_brute(&tracer, &shading, origin, n, v, &sky, &sampling);
                // Relative, floored at 0.1% of the zenith's luminance (a lobe whose core is
                // blocked keeps only its tail, a few cd/m^2).
                for c in 0..3 {
                    let e = (got[c] - want[c]).abs() / want[c].max(floor);
                    worst = worst.max(e);
                }
            }
        }
        assert!(worst < 0.03, "worst {worst}");
    }

    #[test]
    fn table_cells_cover_the_upper_hemisphere() {
        let total: f64 = (0..NY).map(cell_solid_angle).sum::<f64>() * NX as f64;
        assert!((total - TAU).abs() < 1e-9, "{total}");
        // A direction's cell and fractions give it back.
        for &(az, alt) in &[(0.3f64, 0.2f64), (3.0, 1.2), (6.2, 0.01), (1.0, 1.5)] {
            let d = DVec3::new(alt.cos() * az.sin(), alt.sin(), -alt.cos() * az.cos());
            let (cell, fx, fy) = cell_of(d);
            let (ix, iy) = (cell as usize % (NX + 1), cell as usize / (NX + 1));
            let az2 = (ix as f64 + fx as f64) * TAU / NX as f64;
            let alt2 = (iy as f64 + fy as f64) * FRAC_PI_2 / NY as f64;
            assert!((az2 - az).abs() < 1e-5 && (alt2 - alt).abs() < 1e-5);
        }
    }
}
