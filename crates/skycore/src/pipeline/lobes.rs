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
//! **The rule.** A Cook–Torrance conductor without a diffuse part (the aluminium preset) of
//! Beckmann slope below [`SAMPLED_WIDTH`], and a glTF term of GGX alpha below [`SAMPLED_GGX`],
//! have their lobe *sampled* ([`LobeSplit`]); a grey glTF term with a smooth part (a
//! dielectric's base-1 term) keeps that part alone in the weight table. A GGX lobe keeps a few
//! percent of itself over the whole hemisphere, so its rings past the core are even in angle
//! rather than in probability, with more azimuths ([`rings`]): with the Beckmann lobe's rings
//! it was off by 5-13% where its core was blocked (`docs/pipeline.md`, "Narrow lobes").
//! Per surface the strata are merged into clusters of at most [`CLUSTER`] strata whose
//! light directions lie within [`CLUSTER_ANGLE`]: a cluster keeps the sum of its visible
//! strata's weights per colour channel and their weighted mean direction, so the sky, which
//! varies slowly over a few degrees, is evaluated once a cluster (the error is second order
//! in the cluster's size) while the visibility is resolved stratum by stratum. Clusters of a
//! fixed 2 x 3 strata were up to 5% low where the view grazes: neighbouring azimuths then
//! reflect to directions tens of degrees apart, and their mean lies above them, where the
//! sky is darker.
//!
//! A surface whose lobe holds under [`WEAK_SHARE`] of its reflection ([`lobe_share`]: a white
//! dielectric seen from well above the grazing angle) is traced with one ray per cluster and
//! no refinement: its lobe's error matters only in that proportion.
//!
//! **Colour.** A grey term's weight is exact per stratum (a glTF term's Schlick factor
//! through the stratum's `w (1 - v·h)^5`). A spectral term (aluminium's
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
use crate::brdf::{Brdf, CookTorrance, GltfPbr};
use crate::frame::LocalFrame;
use crate::material::{Resolved, Shading, Term};
use crate::scene::Tracer;
use crate::sky::Sky;
use crate::spectrum::{Sampling, SamplingMode};

/// Beckmann lobes narrower than this (RMS slope) are sampled per surface: the aluminium
/// preset's default 0.15.
pub const SAMPLED_WIDTH: f64 = 0.2;

/// GGX lobes narrower than this (alpha, glTF's roughness squared: roughness 0.5) are sampled
/// per surface (beside an occluder edge the weight table at N = 10 is 3.0% off at alpha 0.2,
/// 1.8% at 0.25: `tests/numerics.rs`).
pub const SAMPLED_GGX: f64 = 0.25;

/// Polar rings of a sampled Beckmann lobe's half vectors: [`CORE_RINGS`] uniform in the
/// microfacet distribution's cumulative probability up to `1 - TAIL_START`, then
/// [`TAIL_RINGS`] whose remaining probability falls geometrically from [`TAIL_START`] to
/// [`TAIL_END`], so the tail that reaches past an occluder or the horizon when the core does
/// not is sampled too.
pub const CORE_RINGS: usize = 12;
pub const TAIL_RINGS: usize = 8;
pub const TAIL_START: f64 = 0.05;
pub const TAIL_END: f64 = 1e-6;

/// Azimuthal strata of each Beckmann ring and of a GGX lobe's inner rings (one visibility ray
/// each).
pub const AZIMUTHS: usize = 24;

/// A GGX lobe's rings past its core are this wide in half-vector angle, or this share of
/// their inner angle if that is more (radians; [`rings`]).
pub const ANGLE_STEP: f64 = 0.04;
pub const ANGLE_SHARE: f64 = 0.12;

/// Most azimuthal strata of a GGX ring.
pub const MAX_AZIMUTHS: usize = 96;

/// Sub-strata a side of a stratum on an edge (its visibility differs from a neighbour's): the
/// brute force's refinement.
pub const REFINE: usize = 8;

/// The least probable edge strata are not refined while together they hold under this share
/// of what the surface's visible strata hold (their error is at most that share). A bound per
/// stratum instead left a GGX tail's hundreds of small edge strata unrefined.
pub const REFINE_SHARE: f64 = 1e-3;

/// Below this share of a surface's reflection ([`lobe_share`]) a sampled lobe is weak: it is
/// traced with one sample per cluster of strata and no refinement (a white glTF dielectric
/// seen at n·v above about 0.5, whose lobe reflects 4-7% of the light).
pub const WEAK_SHARE: f64 = 0.1;

/// The microfacet distribution of a sampled lobe and its width.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Lobe {
    /// Beckmann of this RMS slope (Cook–Torrance).
    Beckmann(f64),
    /// GGX of this alpha (glTF: roughness squared).
    Ggx(f64),
}

impl Lobe {
    /// `tan^2` of the half vector's polar angle beyond which probability `rest` remains.
    #[inline]
    fn tan2(&self, rest: f64) -> f64 {
        match *self {
            Lobe::Beckmann(m) => -m * m * rest.ln(),
            Lobe::Ggx(a) => a * a * (1.0 - rest) / rest,
        }
    }

    /// The probability beyond half-vector polar angle `theta`.
    fn rest(&self, theta: f64) -> f64 {
        if theta >= FRAC_PI_2 {
            return 0.0;
        }
        let t2 = theta.tan().powi(2);
        match *self {
            Lobe::Beckmann(m) => (-t2 / (m * m)).exp(),
            Lobe::Ggx(a) => a * a / (a * a + t2),
        }
    }

    /// The half-vector polar angle beyond which probability `rest` remains.
    fn theta(&self, rest: f64) -> f64 {
        self.tan2(rest).sqrt().atan()
    }

    /// The sample weight `lobe (n·l) / pdf(l)` without the Fresnel factor (`l` reflected about
    /// `h`, both above the surface).
    #[inline]
    fn sample_geometry(&self, l: DVec3, v: DVec3, h: DVec3) -> f64 {
        match *self {
            Lobe::Beckmann(_) => CookTorrance::sample_geometry(l, v, h),
            Lobe::Ggx(a) => GltfPbr::sample_geometry(a, l, v, h),
        }
    }

    /// The lobe without its Fresnel factor at `(l, v)` and its `v·h` (`None` where zero).
    fn geometry(&self, l: DVec3, v: DVec3) -> Option<(f64, f64)> {
        match *self {
            Lobe::Beckmann(m) => CookTorrance::lobe_geometry(m, l, v, true),
            Lobe::Ggx(a) => GltfPbr::lobe_geometry(a, l, v),
        }
    }
}

/// One polar ring of a sampled lobe: the remaining probability `1 - u` of the microfacet
/// distribution at its two bounds, how it is split into parts, and its azimuthal strata.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ring {
    hi: f64,
    lo: f64,
    spacing: Spacing,
    /// Azimuthal strata.
    pub azimuths: usize,
}

/// How a ring's parts divide it.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Spacing {
    /// Evenly in `u`.
    Linear,
    /// Geometrically in `1 - u`.
    Geometric,
    /// Evenly in the half vector's polar angle, between these two.
    Angle(f64, f64),
}

impl Ring {
    /// `(u, 1 - u)` at fraction `t` of the way from the ring's inner bound to its outer one.
    #[inline]
    fn at(&self, lobe: &Lobe, t: f64) -> (f64, f64) {
        let rest = match self.spacing {
            Spacing::Linear => self.hi + (self.lo - self.hi) * t,
            Spacing::Geometric => self.hi * (self.lo / self.hi).powf(t),
            Spacing::Angle(a, b) => lobe.rest(a + (b - a) * t),
        };
        (1.0 - rest, rest)
    }

    /// Probability between fractions `a` and `b` of the ring.
    #[inline]
    fn mass(&self, lobe: &Lobe, a: f64, b: f64) -> f64 {
        self.at(lobe, a).1 - self.at(lobe, b).1
    }
}

/// The polar rings of `lobe`. Beckmann: [`CORE_RINGS`] and [`TAIL_RINGS`] of [`AZIMUTHS`]
/// each. GGX, whose tail keeps a few percent of the lobe over the whole hemisphere (2.4% of a
/// roughness-0.3 lobe beyond 30 degrees of half vector), so that rings even in probability
/// there would be tens of degrees wide: rings even in probability ([`CORE_RINGS`] to 0.95)
/// while they are narrower than `max(ANGLE_STEP, ANGLE_SHARE theta)`, then rings of that
/// width until `TAIL_END` remains; each pair of rings (a cluster's) takes as many azimuths as
/// keep its strata about as wide as long in light directions (twice the half vector's angles
/// near the mirror direction), from [`AZIMUTHS`] to [`MAX_AZIMUTHS`], rounded up to a
/// multiple of [`CLUSTER`]'s azimuths.
pub fn rings(lobe: &Lobe) -> Vec<Ring> {
    let core = 1.0 - TAIL_START;
    let ring = |hi: f64, lo: f64, spacing| Ring {
        hi,
        lo,
        spacing,
        azimuths: AZIMUTHS,
    };
    match lobe {
        Lobe::Beckmann(_) => {
            let mut out: Vec<Ring> = (0..CORE_RINGS)
                .map(|i| {
                    ring(
                        1.0 - core * i as f64 / CORE_RINGS as f64,
                        1.0 - core * (i + 1) as f64 / CORE_RINGS as f64,
                        Spacing::Linear,
                    )
                })
                .collect();
            let bound =
                |k: usize| TAIL_START * (TAIL_END / TAIL_START).powf(k as f64 / TAIL_RINGS as f64);
            out.extend((0..TAIL_RINGS).map(|k| ring(bound(k), bound(k + 1), Spacing::Geometric)));
            out
        }
        Lobe::Ggx(_) => {
            let step = |theta: f64| ANGLE_STEP.max(ANGLE_SHARE * theta);
            let mut out = Vec::new();
            let (mut rest, mut theta) = (1.0, 0.0);
            for i in 1..=CORE_RINGS {
                let next = 1.0 - core * i as f64 / CORE_RINGS as f64;
                let t = lobe.theta(next);
                if t - theta > step(theta) {
                    break;
                }
                out.push(ring(rest, next, Spacing::Linear));
                (rest, theta) = (next, t);
            }
            while theta < FRAC_PI_2 && rest > TAIL_END {
                let t = (theta + step(theta)).min(FRAC_PI_2);
                let next = lobe.rest(t);
                out.push(ring(rest, next, Spacing::Angle(theta, t)));
                (rest, theta) = (next, t);
            }
            let ca = CLUSTER.1;
            for pair in out.chunks_mut(CLUSTER.0) {
                let outer = pair.last().map_or(0.0, |r| lobe.theta(r.lo.max(1e-300)));
                let width = 2.0 * step(outer);
                let around = TAU * (2.0 * outer).min(FRAC_PI_2).sin();
                let q = ((around / width).ceil() as usize).clamp(AZIMUTHS, MAX_AZIMUTHS);
                let q = q.div_ceil(ca) * ca;
                for r in pair {
                    r.azimuths = q;
                }
            }
            out
        }
    }
}

/// Strata a cluster merges: polar (rings) x at most so many azimuths, those within
/// [`CLUSTER_ANGLE`] of the first.
pub const CLUSTER: (usize, usize) = (2, 3);

/// Most angle between the light directions of a cluster's first and last azimuth (radians).
pub const CLUSTER_ANGLE: f64 = 0.14;

/// Azimuth and altitude cells of the sky table.
const NX: usize = 360;
const NY: usize = 90;

/// Where a term's sky light is integrated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LobeSplit {
    /// The weight table integrates the whole term.
    Table,
    /// The term is this lobe alone and is sampled per surface; it has no weight-table
    /// entries.
    Sampled(Lobe),
    /// The term's lobe is sampled per surface and the weight table integrates its smooth part
    /// alone ([`Brdf::GltfSmooth`]): a grey glTF term with a smooth part (metallic below 1,
    /// base colour above 0), such as a dielectric's base-1 term.
    Smooth(Lobe),
}

impl LobeSplit {
    /// The split of `term` ([module docs](self)): a Cook–Torrance conductor without a diffuse
    /// part (grey, or the spectral aluminium) of slope below [`SAMPLED_WIDTH`] and a glTF term
    /// of alpha below [`SAMPLED_GGX`] have their lobe sampled; a grey glTF term with a smooth
    /// part (metallic below 1, base colour above 0) keeps that part in the table.
    pub fn of(term: &Term) -> Result<Self> {
        Ok(match term.reference()? {
            Brdf::CookTorrance(c) if c.m < SAMPLED_WIDTH && c.kd == 0.0 => {
                Self::Sampled(Lobe::Beckmann(c.m))
            }
            Brdf::Gltf(g) if g.alpha() < SAMPLED_GGX => {
                if g.metallic == 1.0 || g.base == 0.0 {
                    Self::Sampled(Lobe::Ggx(g.alpha()))
                } else if matches!(term, Term::Grey(_)) {
                    Self::Smooth(Lobe::Ggx(g.alpha()))
                } else {
                    // A spectral base colour's smooth part (the measured presets, all rough).
                    Self::Table
                }
            }
            _ => Self::Table,
        })
    }

    /// The lobe sampled per surface, if any.
    pub fn lobe(&self) -> Option<Lobe> {
        match *self {
            Self::Table => None,
            Self::Sampled(lobe) | Self::Smooth(lobe) => Some(lobe),
        }
    }

    pub fn is_sampled(&self) -> bool {
        self.lobe().is_some()
    }

    /// Whether the weight table integrates some of the term.
    pub fn in_table(&self) -> bool {
        !matches!(self, Self::Sampled(_))
    }

    /// What the weight table integrates of the term `reference` (resolved or not): itself, its
    /// smooth part, or nothing.
    pub fn table_brdf(&self, reference: &Brdf) -> Option<Brdf> {
        match (self, reference) {
            (Self::Table, b) => Some(b.clone()),
            (Self::Smooth(_), Brdf::Gltf(g)) => Some(Brdf::GltfSmooth(*g)),
            (Self::Smooth(_), b) => unreachable!("a smooth split of {b:?}"),
            (Self::Sampled(_), _) => None,
        }
    }

    /// [`LobeSplit::table_brdf`] of a resolved term (the term itself where the table takes it
    /// whole; `None` where it takes nothing).
    pub fn table_term(&self, term: &Resolved) -> Option<Resolved> {
        match (self, term) {
            (Self::Table, t) => Some(t.clone()),
            (Self::Smooth(_), Resolved::Grey(b)) => self.table_brdf(b).map(Resolved::Grey),
            (Self::Smooth(_), t) => unreachable!("a smooth split of {t:?}"),
            (Self::Sampled(_), _) => None,
        }
    }
}

/// A sampled term's lobe per linear-sRGB channel at `(l, v)` (its value per unit luminance of
/// the achromatic skies' spectrum): a glTF term's lobe without its smooth part.
fn lobe_channels(t: &Resolved, sampling: &Sampling, l: DVec3, v: DVec3) -> [f64; 3] {
    match t {
        Resolved::Grey(b) => [b.lobe(l, v); 3],
        _ => t.eval_channels([1.0; 3], &sampling.white, sampling, l, v),
    }
}

/// One surface's lobe, ready to trace: the offset ray origin, its frame and local view, and
/// its sampled terms (of the lobe [`LobeSet::trace`] is given) with each one's colour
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
        if let Some(set) = self.get(material, shading, mode) {
            return (set, true);
        }
        let set = Arc::new(trace());
        self.insert(material, shading, mode, set.clone());
        (set, false)
    }

    /// The kept lobes of `material` under `shading` and `mode`, if any.
    pub fn get(
        &self,
        material: u32,
        shading: &Shading,
        mode: SamplingMode,
    ) -> Option<Arc<LobeSet>> {
        let key = (material, shading.clone(), mode);
        let sets = self.sets.lock().unwrap_or_else(|e| e.into_inner());
        sets.iter().find(|(k, _)| *k == key).map(|(_, s)| s.clone())
    }

    /// Keeps `set` as the lobes of `material` under `shading` and `mode` (the oldest sets go
    /// while the kept ones are over [`LOBE_CACHE_BYTES`]).
    pub fn insert(&self, material: u32, shading: &Shading, mode: SamplingMode, set: Arc<LobeSet>) {
        let key = (material, shading.clone(), mode);
        let mut sets = self.sets.lock().unwrap_or_else(|e| e.into_inner());
        sets.retain(|(k, _)| *k != key);
        sets.push((key, set));
        while sets.len() > 1
            && sets.iter().map(|(_, s)| s.bytes()).sum::<usize>() > LOBE_CACHE_BYTES
        {
            sets.remove(0);
        }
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

/// Parts a side of an edge stratum at the first level of its refinement.
const H: usize = REFINE / 2;

/// `(cos, sin)` of a half vector's polar angle and the probability of its stratum in polar
/// angle.
type Polar = (f64, f64, f64);

/// The strata of one lobe: per ring its polar position and mass whole, in [`H`] and in
/// [`REFINE`] parts, its azimuths likewise, and where its strata and clusters start.
struct PatternRing {
    polar: Polar,
    half: [Polar; H],
    sub: [Polar; REFINE],
    /// `(cos, sin)` of the azimuth per stratum, `[j * H + y]` per half part and
    /// `[j * REFINE + y]` per part.
    az: Vec<(f64, f64)>,
    az_half: Vec<(f64, f64)>,
    az_sub: Vec<(f64, f64)>,
    /// Index of its first stratum.
    start: usize,
}

impl PatternRing {
    fn q(&self) -> usize {
        self.az.len()
    }
}

struct Pattern {
    rings: Vec<PatternRing>,
    strata: usize,
    /// Per ring pair (a cluster's rings), its polar position at the middle of its probability
    /// and its mass: a weak lobe's one sample per cluster ([`surface_clusters`]).
    pairs: Vec<Polar>,
}

impl Pattern {
    fn new(lobe: &Lobe) -> Self {
        // A stratum's sample sits at the middle of its probability (the midpoint rule in `u`,
        // whatever the spacing of the bounds).
        let polar_at = |ring: &Ring, a: f64, b: f64| {
            let rest = 0.5 * (ring.at(lobe, a).1 + ring.at(lobe, b).1);
            let tan2 = lobe.tan2(rest);
            let cos = 1.0 / (1.0 + tan2).sqrt();
            (
                cos,
                (1.0 - cos * cos).max(0.0).sqrt(),
                ring.mass(lobe, a, b),
            )
        };
        let az_at = |q: usize, p: f64| {
            let (s, c) = (TAU * p / q as f64).sin_cos();
            (c, s)
        };
        let (r, h) = (REFINE as f64, H as f64);
        let mut strata = 0;
        let layout = rings(lobe);
        let rings = layout
            .iter()
            .map(|g| {
                let q = g.azimuths;
                let ring = PatternRing {
                    polar: polar_at(g, 0.0, 1.0),
                    half: std::array::from_fn(|x| polar_at(g, x as f64 / h, (x + 1) as f64 / h)),
                    sub: std::array::from_fn(|x| polar_at(g, x as f64 / r, (x + 1) as f64 / r)),
                    az: (0..q).map(|j| az_at(q, j as f64 + 0.5)).collect(),
                    az_half: (0..q * H).map(|k| az_at(q, (k as f64 + 0.5) / h)).collect(),
                    az_sub: (0..q * REFINE)
                        .map(|k| az_at(q, (k as f64 + 0.5) / r))
                        .collect(),
                    start: strata,
                };
                strata += q;
                ring
            })
            .collect();
        let pairs = layout
            .chunks(CLUSTER.0)
            .map(|pair| {
                let (hi, lo) = (
                    pair[0].at(lobe, 0.0).1,
                    pair[pair.len() - 1].at(lobe, 1.0).1,
                );
                let cos = 1.0 / (1.0 + lobe.tan2(0.5 * (hi + lo))).sqrt();
                (cos, (1.0 - cos * cos).max(0.0).sqrt(), hi - lo)
            })
            .collect();
        Self {
            rings,
            strata,
            pairs,
        }
    }

    /// The stratum of ring `i` at azimuth fraction `f` of the turn.
    #[inline]
    fn at(&self, i: usize, f: f64) -> usize {
        let g = &self.rings[i];
        g.start + ((f * g.q() as f64) as usize).min(g.q() - 1)
    }
}

impl LobeSet {
    /// Traces the lobes of the surfaces `surfaces` (ascending), `surface(s)` giving each
    /// one's, every one of the distribution `lobe`; a `draft` traces every surface as a weak
    /// lobe is (one ray a cluster, no refinement: a first picture while the full trace runs,
    /// [`crate::pipeline::relight::Relighter::refine_lobes`]).
    pub fn trace<'a>(
        surfaces: &[u32],
        lobe: Lobe,
        surface: impl Fn(usize) -> SurfaceLobe<'a> + Sync,
        tracer: &Tracer,
        sampling: &Sampling,
        draft: bool,
    ) -> Self {
        let t0 = std::time::Instant::now();
        let pat = Pattern::new(&lobe);
        let per: Vec<(Vec<Cluster>, u64, u64)> = surfaces
            .par_iter()
            .map(|&si| {
                let s = surface(si as usize);
                surface_clusters(&s, &lobe, &pat, tracer, sampling, draft)
            })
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

    /// The sets `parts` of disjoint, ascending runs of surfaces, in that order, as one.
    pub fn concat(parts: &[Arc<LobeSet>]) -> Self {
        let mut out = Self {
            start: vec![0],
            ..Self::default()
        };
        for p in parts {
            let base = out.clusters.len() as u32;
            debug_assert!(
                out.index
                    .last()
                    .zip(p.index.first())
                    .is_none_or(|(a, b)| a < b),
                "ascending runs"
            );
            out.index.extend_from_slice(&p.index);
            out.start.extend(p.start[1..].iter().map(|s| s + base));
            out.clusters.extend_from_slice(&p.clusters);
            out.rays += p.rays;
            out.refined += p.refined;
            out.seconds += p.seconds;
        }
        out
    }

    /// Adds each surface's sampled sky light (linear sRGB, cd/m^2) under `table` to `out`.
    pub fn add_light(&self, table: &SkyTable, out: &mut [[f32; 3]]) {
        self.add_light_from(table, out, 0);
    }

    /// [`LobeSet::add_light`] for the surfaces `from` and on (a draft's, beyond what a full
    /// trace has done).
    pub fn add_light_from(&self, table: &SkyTable, out: &mut [[f32; 3]], from: u32) {
        let first = self.index.partition_point(|&si| si < from);
        let light: Vec<[f32; 3]> = (first..self.index.len())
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
        for (&si, l) in self.index[first..].iter().zip(light) {
            let o = &mut out[si as usize];
            for (o, l) in o.iter_mut().zip(l) {
                *o += l;
            }
        }
    }
}

/// Visible strata summed: their weight without the Fresnel factor, that weight times
/// `(1 - v·h)^5` (Schlick's Fresnel factor is affine in it) and times the light direction.
#[derive(Clone, Copy, Debug)]
struct Sums {
    w: f64,
    w5: f64,
    d: DVec3,
}

impl Sums {
    const ZERO: Self = Self {
        w: 0.0,
        w5: 0.0,
        d: DVec3::ZERO,
    };

    #[inline]
    fn of(w: f64, vh: f64, dir: DVec3) -> Self {
        Self {
            w,
            w5: w * (1.0 - vh).clamp(0.0, 1.0).powi(5),
            d: w * dir,
        }
    }
}

impl std::ops::Add for Sums {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        Self {
            w: self.w + o.w,
            w5: self.w5 + o.w5,
            d: self.d + o.d,
        }
    }
}

impl std::ops::AddAssign for Sums {
    #[inline]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

/// One surface's clusters ([`LobeSet::trace`]) for `lobe` on the strata `pat`, with the rays
/// it traced and the strata it refined.
fn surface_clusters(
    s: &SurfaceLobe,
    lobe: &Lobe,
    pat: &Pattern,
    tracer: &Tracer,
    sampling: &Sampling,
    draft: bool,
) -> (Vec<Cluster>, u64, u64) {
    let nrings = pat.rings.len();
    let v = s.view;
    if v.z <= 0.0 {
        return (Vec::new(), 0, 0);
    }
    // One sample at polar `(cos, sin, mass)` and azimuth `(cos, sin)` of
    // azimuthal share `share`: its state (0 below the surface, 1 below the
    // horizon, 2 blocked, 3 visible) and, when visible, its weight sums. The
    // weight leaves out the Fresnel factor: a glTF term's (Schlick's, affine in
    // `(1 - v·h)^5`) is exact per sample through the weight times that power,
    // a conductor's is taken per cluster (its exact Fresnel is dear, and it
    // varies little over a cluster).
    let mut rays = 0u64;
    let mut sample = |(ct, st, mass): Polar, (cp, sp): (f64, f64), share: f64| {
        let h = DVec3::new(st * cp, st * sp, ct);
        let vh = v.dot(h);
        let l = 2.0 * vh * h - v;
        if vh <= 0.0 || l.z <= 0.0 {
            return (0u8, Sums::ZERO);
        }
        let world = s.frame.to_world(l);
        if world.y <= 0.0 {
            return (1, Sums::ZERO);
        }
        rays += 1;
        if !tracer.sees_sky(s.origin, Vec3A::from(world.as_vec3())) {
            return (2, Sums::ZERO);
        }
        let w = lobe.sample_geometry(l, v, h) * mass * share;
        (3, Sums::of(w, vh, world))
    };
    // A weak lobe (a small share of the surface's reflection), or a draft: one sample per
    // cluster of strata, at the middle of its probability, and no refinement.
    if draft || lobe_share(s) < WEAK_SHARE {
        let mut merged = Vec::new();
        for (p, &pair) in pat.pairs.iter().enumerate() {
            let g = &pat.rings[p * CLUSTER.0];
            let q = g.q();
            debug_assert_eq!(q % CLUSTER.1, 0, "whole clusters a ring");
            let share = CLUSTER.1 as f64 / q as f64;
            for b in 0..q / CLUSTER.1 {
                let (st, w) = sample(pair, g.az[b * CLUSTER.1 + CLUSTER.1 / 2], share);
                if st == 3 {
                    merged.push(w);
                }
            }
        }
        return (clusters_of(s, lobe, sampling, merged), rays, 0);
    }
    let mut states = vec![0u8; pat.strata];
    let mut base = vec![Sums::ZERO; pat.strata];
    for g in &pat.rings {
        let share = 1.0 / g.q() as f64;
        for (j, &az) in g.az.iter().enumerate() {
            let (st, w) = sample(g.polar, az, share);
            states[g.start + j] = st;
            base[g.start + j] = w;
        }
    }
    // The probability the visible strata hold (REFINE_SHARE's base).
    let seen: f64 = pat
        .rings
        .iter()
        .map(|g| {
            let n = states[g.start..g.start + g.q()]
                .iter()
                .filter(|&&x| x == 3)
                .count();
            g.polar.2 * n as f64 / g.q() as f64
        })
        .sum();
    // The strata of the rings inside and outside ring `i` at azimuth fraction `f`.
    let beside = |i: usize, f: f64| {
        [
            (i > 0).then(|| pat.at(i - 1, f)),
            (i + 1 < nrings).then(|| pat.at(i + 1, f)),
        ]
    };
    // Edge strata: their state differs from a neighbour's (the rings inside and
    // outside at the same azimuth, the ring's neighbours).
    let neighbours = |i: usize, j: usize| {
        let g = &pat.rings[i];
        let q = g.q();
        let [inner, outer] = beside(i, (j as f64 + 0.5) / q as f64);
        [
            inner,
            outer,
            Some(g.start + (j + q - 1) % q),
            Some(g.start + (j + 1) % q),
        ]
    };
    let mut edges: Vec<(f64, usize)> = Vec::new();
    for (i, g) in pat.rings.iter().enumerate() {
        for j in 0..g.q() {
            let me = states[g.start + j];
            if neighbours(i, j).iter().flatten().any(|&o| states[o] != me) {
                edges.push((g.polar.2 / g.q() as f64, g.start + j));
            }
        }
    }
    // The least probable edge strata are left as they are while together they hold
    // under REFINE_SHARE of what the surface sees (their error is at most that).
    edges.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut left = REFINE_SHARE * seen;
    let mut refine = vec![false; pat.strata];
    for &(mass, k) in &edges {
        if mass < left {
            left -= mass;
        } else {
            refine[k] = true;
        }
    }
    // Per stratum: the weight sum and the weighted direction sum.
    let mut sums = vec![Sums::ZERO; pat.strata];
    let mut refined = 0u64;
    for (i, g) in pat.rings.iter().enumerate() {
        let q = g.q();
        for j in 0..q {
            let me = states[g.start + j];
            let c = &mut sums[g.start + j];
            if !refine[g.start + j] {
                if me == 3 {
                    *c += base[g.start + j];
                }
                continue;
            }
            refined += 1;
            // Two levels: H parts a side, then each part whose state differs
            // from a neighbour's in halves again (REFINE a side there).
            let (half, sub) = (1.0 / (q * H) as f64, 1.0 / (q * REFINE) as f64);
            let mut part = [(0u8, Sums::ZERO); H * H];
            for x in 0..H {
                for y in 0..H {
                    part[x * H + y] = sample(g.half[x], g.az_half[j * H + y], half);
                }
            }
            for x in 0..H {
                for y in 0..H {
                    let (st, w) = part[x * H + y];
                    let fy = (j as f64 + (y as f64 + 0.5) / H as f64) / q as f64;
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
                                if x == 0 { beside(i, fy)[0] } else { None },
                                if x + 1 == H { beside(i, fy)[1] } else { None },
                                (y == 0).then(|| g.start + (j + q - 1) % q),
                                (y + 1 == H).then(|| g.start + (j + 1) % q),
                            ]
                            .iter()
                            .flatten()
                            .any(|&o| states[o] != st);
                    if !differs {
                        if st == 3 {
                            *c += w;
                        }
                        continue;
                    }
                    for (a, b) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                        let (st, w) =
                            sample(g.sub[2 * x + a], g.az_sub[j * REFINE + 2 * y + b], sub);
                        if st == 3 {
                            *c += w;
                        }
                    }
                }
            }
        }
    }
    // Clusters: a ring pair's strata at one azimuth, then runs of up to `CLUSTER.1`
    // consecutive azimuths whose directions stay within CLUSTER_ANGLE of the run's
    // first (where the view grazes, neighbouring strata can be far apart).
    let cos_max = CLUSTER_ANGLE.cos();
    let mut merged: Vec<Sums> = Vec::new();
    for pair in (0..nrings).step_by(CLUSTER.0) {
        let mut run: Option<(Sums, DVec3, usize)> = None;
        for j in 0..pat.rings[pair].q() {
            let w = (pair..(pair + CLUSTER.0).min(nrings))
                .map(|i| sums[pat.rings[i].start + j])
                .fold(Sums::ZERO, |a, b| a + b);
            let joins = matches!(run, Some((_, first, n))
                if w.w > 0.0 && n < CLUSTER.1 && first.dot(w.d.normalize()) >= cos_max);
            if joins && let Some(r) = run.as_mut() {
                r.0 += w;
                r.2 += 1;
                continue;
            }
            merged.extend(run.take().map(|r| r.0));
            if w.w > 0.0 {
                run = Some((w, w.d.normalize(), 1));
            }
        }
        merged.extend(run.map(|r| r.0));
    }
    (clusters_of(s, lobe, sampling, merged), rays, refined)
}

/// The clusters of summed visible strata `merged` of surface `s`: each one's sky-table cell
/// and its weight per channel, the terms' Fresnel factors and colour coefficients applied.
fn clusters_of(
    s: &SurfaceLobe,
    lobe: &Lobe,
    sampling: &Sampling,
    merged: Vec<Sums>,
) -> Vec<Cluster> {
    let mut out = Vec::new();
    for c in merged {
        let dir = c.d.normalize();
        let local = s.frame.to_local(dir);
        let Some((g, _)) = lobe.geometry(local, s.view) else {
            continue;
        };
        let mut rgb = [0.0f64; 3];
        for (coef, t) in s.terms.iter().take(3) {
            let w = match t {
                // Schlick's factor per sample: `F = F(1) + (F(0) - F(1)) (1 - v·h)^5`.
                Resolved::Grey(Brdf::Gltf(p)) => {
                    let (f1, f0) = (p.fresnel_weight(1.0), p.fresnel_weight(0.0));
                    [f1 * c.w + (f0 - f1) * c.w5; 3]
                }
                // The term's lobe per unit luminance of the achromatic skies, over the lobe
                // without the Fresnel factor: its colour at the cluster.
                _ => lobe_channels(t, sampling, local, s.view).map(|x| c.w * x / g),
            };
            for ch in 0..3 {
                rgb[ch] += coef[ch] as f64 * w[ch];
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
    out
}

/// The most share, over the channels, of surface `s`'s reflection that its sampled lobe
/// holds under an even sky seen alike by the lobe and the smooth part: Fresnel's factor at
/// `n·v` (the mirror direction's `v·h`) against the smooth part's albedo. 1 for a term that
/// is not glTF (a conductor has no smooth part).
pub fn lobe_share(s: &SurfaceLobe) -> f64 {
    let v = s.view;
    let mirror = DVec3::new(-v.x, -v.y, v.z);
    (0..3)
        .map(|c| {
            let (mut lobe, mut smooth) = (0.0, 0.0);
            for (coef, t) in &s.terms {
                let Resolved::Grey(b @ Brdf::Gltf(p)) = t else {
                    return 1.0;
                };
                let k = coef[c] as f64;
                lobe += k * p.fresnel_weight(v.z);
                smooth += k * b.smooth(mirror, v) * std::f64::consts::PI;
            }
            if lobe > 0.0 {
                lobe / (lobe + smooth)
            } else {
                0.0
            }
        })
        .fold(0.0, f64::max)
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

    /// The sampled lobe of one surface against the brute force's quadrature at the same point:
    /// the sampled light, the brute force's of the lobes alone and of the whole terms, and the
    /// surface's [`lobe_share`].
    fn sampled_and_brute(
        tracer: &Tracer,
        shading: &Shading,
        origin: Vec3A,
        normal: DVec3,
        view: DVec3,
        sky: &Sky,
        sampling: &Sampling,
    ) -> ([f64; 3], [f64; 3], [f64; 3], f64) {
        let frame = LocalFrame::new(normal).unwrap();
        let terms: Vec<Resolved> = shading
            .terms()
            .unwrap()
            .iter()
            .map(|t| t.resolve(sampling).unwrap())
            .collect();
        let coefs = shading.coefs([0.8, 0.6, 0.4]);
        let v = frame.to_local(view);
        let Some(lobe) = LobeSplit::of(&shading.terms().unwrap()[0]).unwrap().lobe() else {
            panic!("{shading:?} is not sampled");
        };
        let surface = || SurfaceLobe {
            origin,
            frame,
            view: v,
            terms: terms
                .iter()
                .enumerate()
                .map(|(k, t)| (std::array::from_fn(|c| coefs[c][k]), t))
                .collect(),
        };
        let share = lobe_share(&surface());
        let set = LobeSet::trace(&[0], lobe, |_| surface(), tracer, sampling, false);
        let mut out = [[0f32; 3]];
        set.add_light(&SkyTable::new(sky, sampling), &mut out);
        // The brute force of the whole terms less that of what the table keeps of them (a
        // glTF dielectric's smooth part): the lobes alone.
        let params = BruteParams {
            k: 256,
            lobe_q: 128,
            refine: 8,
        };
        let brute = |refs: &[&Resolved]| {
            point_terms(tracer, origin, &frame, v, sky, sampling, refs, params).0
        };
        let whole = brute(&terms.iter().collect::<Vec<_>>());
        let kept: Vec<Option<Resolved>> = shading
            .terms()
            .unwrap()
            .iter()
            .zip(&terms)
            .map(|(t, r)| LobeSplit::of(t).unwrap().table_term(r))
            .collect();
        let kept_refs: Vec<&Resolved> = kept.iter().flatten().collect();
        let smooth = brute(&kept_refs);
        let (mut want, mut total) = ([0.0; 3], [0.0; 3]);
        let mut next = 0;
        for (k, jt) in whole.iter().enumerate() {
            for c in 0..3 {
                want[c] += coefs[c][k] as f64 * jt[c];
                total[c] += coefs[c][k] as f64 * jt[c];
            }
            if kept[k].is_some() {
                for c in 0..3 {
                    want[c] -= coefs[c][k] as f64 * smooth[next][c];
                }
                next += 1;
            }
        }
        (out[0].map(|x| x as f64), want, total, share)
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
        // The worst error of the lobes alone (surfaces traced in full), and of the whole
        // reflection (weak lobes: one sample a cluster).
        let (mut worst, mut worst_weak): (f64, f64) = (0.0, 0.0);
        let mut weak = 0;
        let shadings = [
            "aluminium",
            "aluminium:0.08",
            "gltf:0.9,1,0.3",
            "gltf:0.9,1,0.15",
            "gltf:0.9,1,0.05",
            "gltf:0.2,1,0.4",
            "gltf:0.5,0,0.3",
            "gltf:0,0,0.15",
            "gltf:0.8,0.5,0.2",
            "gltf:1,0,0.3",
            "gltf:0.7,0,0.1",
            "gltf:0.5,1,0.49",
            "gltf:0.3,0,0.49",
            "glass",
        ]
        .map(|p| Shading::parse_preset(p).unwrap())
        .into_iter()
        .chain([Shading::Gltf {
            metallic: 0.0,
            roughness: 0.3,
        }]);
        for shading in shadings {
            for (normal, view) in [
                (DVec3::Y, DVec3::new(-1.0, 1.0, 0.0)),
                (DVec3::Y, DVec3::new(-1.0, 0.3, 0.2)),
                (DVec3::NEG_X, DVec3::new(-1.0, -0.2, 0.3)),
                (DVec3::NEG_X, DVec3::new(-1.0, 0.5, -0.3)),
                (DVec3::new(1.0, 1.0, 0.0), DVec3::new(0.2, 1.0, 0.1)),
                (DVec3::new(0.0, 1.0, -1.0), DVec3::new(0.0, 1.0, 0.4)),
            ] {
                let (n, v) = (normal.normalize(), view.normalize());
                let (got, want, total, share) =
                    sampled_and_brute(&tracer, &shading, origin, n, v, &sky, &sampling);
                // Relative, floored at 0.1% of the zenith's luminance (a lobe whose core is
                // blocked keeps only its tail, a few cd/m^2).
                for c in 0..3 {
                    let d = (got[c] - want[c]).abs();
                    if share < WEAK_SHARE {
                        worst_weak = worst_weak.max(d / total[c].max(floor));
                    } else {
                        worst = worst.max(d / want[c].max(floor));
                    }
                }
                weak += (share < WEAK_SHARE) as usize;
            }
        }
        assert!(worst < 0.03, "worst {worst}");
        assert!(
            weak >= 6 && worst_weak < 0.01,
            "{weak} weak lobes, worst {worst_weak}"
        );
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
