//! Relighting a precomputed view: sky light as `Σ w · g` per pixel through a lazily filled
//! weight table, plus direct sun with one shadow ray per pixel (METHOD.md sections 7 and 9).
//!
//! ## The weight table
//!
//! Weights live in the shared frame ([`crate::weights`]), so they do not depend on the pixel.
//! Each term ([`crate::material`]) of a pixel takes its light from one of three kinds of entry:
//!
//! * a **constant BRDF** (Lambert) has three entries for the whole view ([`Part::Lambert`]),
//!   and the pixel weights them by its normal's east, north and up components:
//!   `I = Σ_c n_c (w_c · g)`, whatever the normals;
//! * a **view-dependent BRDF** (glTF, the spectral presets) on a **facet**, an exact normal that
//!   at least [`FACET_PIXELS`] pixels share (planar architecture), has whole-BRDF entries
//!   ([`Part::Whole`]) at that normal on a regular `(theta_v, phi_v)` grid in the facet's frame
//!   of step [`Shading::view_step`] (half the lobe's width, 0.5 to 5 degrees); the pixel
//!   interpolates its view bilinearly between four of them (the normal is exact);
//! * a view-dependent BRDF elsewhere has three entries per **group** of pixels
//!   ([`Part::Cosine`]: the group's BRDF times `s_c`). Pixels are grouped by their mirror
//!   direction on a cubic lattice of the same step and by their normal on a lattice
//!   [`NORMAL_STEPS`] times as coarse; a group's entries are exact at its members' mean normal
//!   and the view that mirrors their mean mirror direction, and each pixel applies its own
//!   normal to the cosine, so only the BRDF's own dependence on the normal and view is taken
//!   from the group.
//!
//! `docs/pipeline.md` measures the kinds against each other and the brute force.
//!
//! Only the entries the image uses exist; [`Relighter::relight`] fills them for the current sky
//! on one shared sky grid per grid size, then does the per-pixel dot products.

use std::collections::HashMap;
use std::f64::consts::{FRAC_PI_2, PI, TAU};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Instant;

use glam::{DVec3, Vec3, Vec3A};
use rayon::prelude::*;

use super::gbuffer::{GBuffer, SKY, Surface};
use super::light::{Backdrop, Lighting};
use super::lobes::{LobeCache, LobeSet, LobeSplit, SkyTable, SurfaceLobe};
use super::precompute::BasisImage;
use crate::basis::coefficients;
use crate::brdf::Brdf;
use crate::frame::{LocalFrame, shared};
use crate::image::Image;
use crate::kernels::{MAX_DOTS, multi_dot, prefetch};
use crate::material::{Resolved, Shading, Term, view_step_of};
use crate::scene::Tracer;
use crate::spectrum::{Sampling, SamplingMode};
use crate::sun::SunLight;
use crate::weights::nodes::{self, NodeTable};
use crate::weights::{
    ColourGrid, Part, Quadrature, colour_kernel, compute_colour_with, compute_cosines_with,
    cosine_kernel, has_kernel, kernel_len, quadrature, shared_local,
};
use crate::{Error, Result};

/// Largest view polar angle a residual entry uses (radians): grazing views are clamped here,
/// where Cook–Torrance's `1 / (n·v)` stays finite.
const MAX_VIEW_THETA: f64 = 89.5 * PI / 180.0;

/// Pixels that share one exact normal from which a view-dependent term gets a view grid on
/// that facet (whole-BRDF entries at its normal, bilinear in the view) instead of the groups:
/// planar architecture, where a facet covers many pixels and the view varies smoothly across
/// it (docs/pipeline.md measures both on the demo and Sponza).
pub const FACET_PIXELS: usize = 256;

/// One job of a weight table: its first entry, and its slices of the table's values and mono
/// flags.
type TableJob<'t> = (usize, &'t mut [f32], &'t mut [bool]);

/// Node jobs of a glTF material's two terms at the same places: `(table, term a, term b)` and
/// the pairs of jobs.
type PairJobs<'t> = ((usize, u32, u32), Vec<[TableJob<'t>; 2]>);

/// How a relight's node entries are batched: pairs (by entry index) of a glTF material's two
/// terms at the same places, `(table, term a, term b)`, and the rest by `(table, term)`.
#[derive(Debug, PartialEq)]
struct NodeBatches {
    pairs: Vec<PairIds>,
    singles: Vec<NodeIds>,
}

/// Entry indices of one `(table, term)`.
type NodeIds = ((usize, u32), Vec<usize>);

/// Entry pairs of `(table, term a, term b)`.
type PairIds = ((usize, u32, u32), Vec<[usize; 2]>);

/// Pairs the node entries of `layout` (entry indices per `(table, term)`, sorted by key) whose
/// terms are `sibling`s at the same `place`, one by one in entry order; the rest stay single.
fn pair_node_jobs<P: std::hash::Hash + Eq>(
    layout: &[NodeIds],
    sibling: impl Fn(u32, u32) -> bool,
    place: impl Fn(usize) -> P,
) -> NodeBatches {
    let mut left: Vec<Vec<Option<usize>>> = layout
        .iter()
        .map(|(_, ids)| ids.iter().copied().map(Some).collect())
        .collect();
    let mut pairs = Vec::new();
    for i in 0..layout.len() {
        let (table, ta) = layout[i].0;
        for j in i + 1..layout.len() {
            let (table_b, tb) = layout[j].0;
            if table_b != table || !sibling(ta, tb) {
                continue;
            }
            // Entries of one place (facets of the same normal have view-grid entries at the
            // same normal and view) pair off one by one.
            let mut at: HashMap<P, Vec<usize>> = HashMap::new();
            for (k, id) in left[j].iter().enumerate() {
                if let Some(id) = id {
                    at.entry(place(*id)).or_default().push(k);
                }
            }
            let mut found = Vec::new();
            for slot in 0..left[i].len() {
                let Some(a) = left[i][slot] else {
                    continue;
                };
                let Some(k) = at.get_mut(&place(a)).and_then(|ks| ks.pop()) else {
                    continue;
                };
                let b = left[j][k].take().expect("listed once");
                left[i][slot] = None;
                found.push([a, b]);
            }
            if !found.is_empty() {
                pairs.push(((table, ta, tb), found));
            }
        }
    }
    let singles = layout
        .iter()
        .zip(left)
        .map(|((key, _), ids)| (*key, ids.into_iter().flatten().collect::<Vec<_>>()))
        .filter(|(_, ids)| !ids.is_empty())
        .collect();
    NodeBatches { pairs, singles }
}

/// Node-table entries computed together ([`NodeTable::batch`]).
const NODE_BATCH: usize = 32;

/// The normal lattice of view-dependent groups, in steps of the mirror-direction lattice
/// (docs/pipeline.md measures coarser ones).
pub const NORMAL_STEPS: f64 = 1.0;

/// A local view direction with its polar angle clamped to [`MAX_VIEW_THETA`].
fn clamp_view(v: DVec3) -> DVec3 {
    let (sin_max, cos_max) = MAX_VIEW_THETA.sin_cos();
    if v.z >= cos_max {
        return v;
    }
    let xy = glam::DVec2::new(v.x, v.y).normalize_or(glam::DVec2::X) * sin_max;
    DVec3::new(xy.x, xy.y, cos_max)
}

/// Wall-clock seconds of the stages of one relight.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Timings {
    /// Sky grids and weight entries.
    pub weights: f64,
    /// Weight entries computed.
    pub entries: usize,
    /// Pair products (under [`Evaluation::Pairs`]), per-pixel dot products, sun and sky pixels.
    pub pixels: f64,
    pub total: f64,
}

#[derive(Clone, Copy, Debug)]
struct Entry {
    term: u32,
    part: Part,
    /// Unit normal and view direction (towards the eye) of a residual entry, world frame: the
    /// mean of its group's pixels. Unused for Lambertian parts.
    normal: DVec3,
    view: DVec3,
}

#[derive(Clone, Copy, Debug, Default)]
struct Corner {
    entry: u32,
    weight: f32,
}

#[derive(Clone, Copy, Debug)]
struct PixelSetup {
    /// Index into [`Relighter`]'s frames.
    frame: u32,
    material: u32,
    /// Corners per term of the material (first `count` used): the Lambertian part's three
    /// components and the residual's entry.
    corners: [[Corner; 4]; 3],
    count: [u8; 3],
    coefs: [[f32; 3]; 3],
}

/// One product of a surface as [`Relighter::combine`] takes it: a corner of non-zero weight,
/// its interpolation weight times its term's colour coefficients folded into one factor per
/// channel, so that a surface's sky light is `Σ gain · coef_c · (w_entry,c · B)` over its
/// corners.
#[derive(Clone, Copy, Debug)]
struct PlanCorner {
    entry: u32,
    coef: [f32; 3],
}

/// How many surfaces ahead [`Relighter::combine`] prefetches the basis vector (2, 4 and 8
/// measured: 8 the fastest, by a little).
const PREFETCH: usize = 8;

/// Most products of one surface: three terms of four corners of three channels.
const MAX_PRODUCTS: usize = 36;

/// Every surface's [`PlanCorner`]s, in surface order: surface `s` has
/// `corners[start[s]..start[s + 1]]`.
struct Plan {
    corners: Vec<PlanCorner>,
    start: Vec<u32>,
}

impl Plan {
    fn new(pixels: &[PixelSetup], material_terms: &[Vec<u32>]) -> Self {
        let mut corners = Vec::with_capacity(pixels.len() * 4);
        let mut start = Vec::with_capacity(pixels.len() + 1);
        start.push(0);
        for px in pixels {
            let terms = material_terms[px.material as usize].len();
            for t in 0..terms {
                for c in &px.corners[t][..px.count[t] as usize] {
                    let coef = std::array::from_fn(|ch| c.weight * px.coefs[ch][t]);
                    if coef != [0.0; 3] {
                        corners.push(PlanCorner {
                            entry: c.entry,
                            coef,
                        });
                    }
                }
            }
            start.push(corners.len() as u32);
        }
        Self { corners, start }
    }

    fn of(&self, s: usize) -> std::ops::Range<usize> {
        self.start[s] as usize..self.start[s + 1] as usize
    }
}

/// One view, ready to relight under any sky.
pub struct Relighter<'a> {
    gbuffer: &'a GBuffer,
    basis: &'a BasisImage,
    tracer: &'a Tracer,
    offset: f32,
    /// Distinct terms.
    terms: Vec<Term>,
    /// Term ids per scene material.
    material_terms: Vec<Vec<u32>>,
    /// Distinct frames (normals) of the view: facets' view grids and the sun use them.
    frames: Vec<LocalFrame>,
    entries: Vec<Entry>,
    pixels: Vec<PixelSetup>,
    /// The pixels' products, compact, for [`Relighter::combine`].
    plan: Plan,
    /// Per surface, the view direction in its frame (the sun's BRDF), from the first
    /// [`Relighter::direct`] on.
    view_local: OnceLock<Vec<DVec3>>,
    /// Distinct (codeword, entry) pairs, when relighting from a codebook that way.
    pairs: Option<Pairs>,
    /// Weight grid M for every entry (`None`: [`quadrature`]'s default for the degree).
    grid: Option<usize>,
    /// How view-dependent entries are integrated.
    lobe_rule: LobeRule,
    /// Per entry, the BRDF side of its sky grid ([`crate::weights::colour_kernel`]) once a
    /// relight has computed it on the direct rule: later relights evaluate no BRDF there.
    kernels: Vec<KeptKernel>,
    /// Per node-table entry (the first of its job), its node values
    /// ([`NodeTable::values`]) once a relight has computed them, within the same budget.
    node_values: Vec<OnceLock<Option<Vec<f32>>>>,
    /// Bytes the kernels hold, against `kernel_budget` ([`KERNEL_BUDGET`] unless set).
    kernel_bytes: AtomicUsize,
    kernel_budget: usize,
    /// A weight table's buffer handed back by [`Relighter::recycle`], for the next
    /// [`Relighter::weight_table`]: a real model's table is tens of MB, which the allocator
    /// would otherwise map afresh (and the kernel fault in page by page) on every move.
    spare: Mutex<Vec<f32>>,
    /// The last relight's node-entry layout and its batches ([`pair_node_jobs`]).
    node_batches: Mutex<Option<NodeLayout>>,
    /// The last relight's split terms with each entry's term and the split pairs
    /// ([`Relighter::split_entries`]).
    split: Mutex<Option<SplitLayout>>,
    /// Per term, whether its lobe is sampled per surface ([`super::lobes`]).
    splits: Vec<LobeSplit>,
    /// The surfaces' sampled lobes per scene material, traced on the first
    /// [`Relighter::direct`] (per sampling mode: the spectral terms' colours depend on it), and
    /// how many of them came from the cache.
    lobes: Mutex<Option<MaterialLobes>>,
    /// Where traced lobes are kept across relighters of the same view.
    lobe_cache: Arc<LobeCache>,
    /// Whether lobes not in the cache start as drafts, traced in full by
    /// [`Relighter::refine_lobes`] ([`Relighter::set_progressive_lobes`]).
    progressive: bool,
    /// The shading of each scene material.
    shadings: Vec<Shading>,
}

/// A relighter's sampled lobes: the sampling mode, those of each material that has any, and
/// how many came from the cache.
type MaterialLobes = (SamplingMode, Vec<Lobes>, usize);

/// One scene material's sampled lobes.
enum Lobes {
    /// Traced in full.
    Full(Arc<LobeSet>),
    /// A progressive relighter's draft of every surface, and the full trace of the first
    /// `done` of them so far, in runs of [`LOBE_CHUNK`].
    Partial {
        material: u32,
        surfaces: Vec<u32>,
        draft: Arc<LobeSet>,
        full: Vec<Arc<LobeSet>>,
        done: usize,
    },
}

/// Surfaces a step of [`Relighter::refine_lobes`] traces in full at a time.
pub const LOBE_CHUNK: usize = 1024;

/// What a relighter's sampled lobes hold and cost ([`Relighter::lobe_stats`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LobeStats {
    /// Surfaces with a sampled lobe.
    pub surfaces: usize,
    /// Visibility rays traced and strata refined on edges.
    pub rays: u64,
    pub refined: u64,
    pub clusters: usize,
    pub bytes: usize,
    /// Seconds their tracing took (when it was done, not reused).
    pub seconds: f64,
    /// Materials whose lobes came from the [`LobeCache`] instead of being traced.
    pub reused: usize,
    /// Surfaces whose lobes are still drafts ([`Relighter::refine_lobes`]).
    pub pending: usize,
}

/// How a relighter integrates narrow lobes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LobeMode {
    /// Lobes narrower than [`super::lobes::SAMPLED_WIDTH`] sampled per surface with their own
    /// visibility rays; the rest in the weight table.
    #[default]
    Sampled,
    /// Every term in the weight table (the Fourier series alone, for comparison).
    Table,
}

/// Entries one weight-table job covers from its first: a cosine group's three components,
/// else one.
fn job_span(part: Part) -> usize {
    if matches!(part, Part::Cosine(_)) {
        3
    } else {
        1
    }
}

/// Node entries per `(table, term)` and how they were batched.
type NodeLayout = (Vec<NodeIds>, Arc<NodeBatches>);

/// Split terms (base-1 term -> its base-0 sibling and smooth term), each entry's term as
/// integrated, and the (base-1 entry, base-0 entry) pairs.
type SplitLayout = (Vec<Option<(u32, u32)>>, Arc<Vec<u32>>, Arc<Vec<(u32, u32)>>);

/// One entry's kept BRDF kernel and the quadrature it was made for (`None`: not kept).
type KeptKernel = OnceLock<Option<(Quadrature, Vec<f32>)>>;

/// Most bytes of BRDF kernels (f32) and node values a relighter keeps (entries past it evaluate
/// their BRDF every relight, as without the cache): Sponza's 15,880 roughness-0.3 grid kernels
/// (70 x 70) fit.
pub const KERNEL_BUDGET: usize = 384 << 20;

/// How a view-dependent entry's weights are integrated ([`crate::weights`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LobeRule {
    /// Node tables ([`crate::weights::nodes`]) for grey terms whose lobe is broad enough, the
    /// direct grid rule for the rest.
    #[default]
    Auto,
    /// The direct grid rule for every entry (the reference the node tables are measured
    /// against).
    Direct,
}

/// How a quantized basis is relit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Evaluation {
    /// One dot product per pixel, term and corner (raw or quantized vectors).
    PerPixel,
    /// One dot product per distinct (codeword, weight entry) pair, gathered per pixel
    /// (METHOD.md section 6): pixels that share a codeword and an entry share the product.
    Pairs,
}

/// The distinct (codeword, entry) pairs of a view and each pixel's pair per term and corner.
struct Pairs {
    /// (codeword, entry); a residual stage's codewords are pairs of their own.
    list: Vec<(u32, u32)>,
    /// `[term * 4 + corner]` per surface.
    ids: Vec<[u32; 12]>,
    /// Per [`Plan`] corner, its pair.
    plan: Vec<u32>,
    /// With a residual stage: the pairs of each surface's residual codeword, as `ids` and
    /// `plan` are of its first.
    residual: Option<(Vec<[u32; 12]>, Vec<u32>)>,
}

impl<'a> Relighter<'a> {
    /// Prepares the table cells and interpolation factors of every pixel. `shadings[i]` is the
    /// shading of scene material `i`.
    pub fn new(
        gbuffer: &'a GBuffer,
        basis: &'a BasisImage,
        tracer: &'a Tracer,
        offset: f32,
        shadings: &[Shading],
    ) -> Result<Self> {
        Self::with_lobes(
            gbuffer,
            basis,
            tracer,
            offset,
            shadings,
            1.0,
            LobeMode::Sampled,
        )
    }

    /// [`Relighter::new`] with the grouping lattice of glossy terms `scale` times as coarse as
    /// [`Shading::view_step`] (the trade-off benchmark's weight-table resolution; 0.1..10) and
    /// narrow lobes integrated as `lobes` says.
    pub fn with_lobes(
        gbuffer: &'a GBuffer,
        basis: &'a BasisImage,
        tracer: &'a Tracer,
        offset: f32,
        shadings: &[Shading],
        scale: f64,
        lobes: LobeMode,
    ) -> Result<Self> {
        if !(scale.is_finite() && (0.1..=10.0).contains(&scale)) {
            return Err(Error::Setting(format!(
                "view-step scale {scale} is invalid: between 0.1 and 10"
            )));
        }
        if basis.surfaces() != gbuffer.surfaces.len() {
            return Err(Error::Mismatch(format!(
                "basis has {} vectors for {} surfaces",
                basis.surfaces(),
                gbuffer.surfaces.len()
            )));
        }
        let mut terms: Vec<Term> = Vec::new();
        let mut material_terms = Vec::with_capacity(shadings.len());
        for s in shadings {
            let mut ids = Vec::new();
            for t in s.terms()? {
                let id = match terms.iter().position(|x| *x == t) {
                    Some(i) => i,
                    None => {
                        terms.push(t);
                        terms.len() - 1
                    }
                };
                ids.push(id as u32);
            }
            material_terms.push(ids);
        }
        // Narrow lobes sampled per surface ([`super::lobes`]): each term's split.
        let mut splits: Vec<LobeSplit> = match lobes {
            LobeMode::Sampled => terms.iter().map(LobeSplit::of).collect::<Result<_>>()?,
            LobeMode::Table => vec![LobeSplit::Table; terms.len()],
        };
        // The sampled terms of one material must share the first one's lobe (its strata serve
        // them all).
        for ids in &material_terms {
            let sampled: Vec<u32> = ids
                .iter()
                .copied()
                .filter(|&t| splits[t as usize].is_sampled())
                .collect();
            if sampled
                .iter()
                .any(|&t| splits[t as usize].lobe() != splits[sampled[0] as usize].lobe())
            {
                for &t in &sampled {
                    splits[t as usize] = LobeSplit::Table;
                }
            }
        }
        // What the table integrates of each term, and per term the grouping step of its
        // view-dependent entries (None: a constant BRDF, or nothing in the table), from its
        // first material's terms as the table integrates them: a glTF dielectric whose lobe is
        // sampled groups its smooth part on the smooth part's lattice.
        let table_brdfs: Vec<Option<Brdf>> = terms
            .iter()
            .zip(&splits)
            .map(|(t, split)| Ok(split.table_brdf(&t.reference()?)))
            .collect::<Result<_>>()?;
        let mut steps: Vec<Option<f64>> = vec![None; terms.len()];
        let mut stepped = vec![false; terms.len()];
        for ids in &material_terms {
            let brdfs: Vec<Brdf> = ids
                .iter()
                .filter_map(|&t| table_brdfs[t as usize].clone())
                .collect();
            let step = view_step_of(&brdfs).map(|x| (x * scale).min(FRAC_PI_2));
            for &t in ids {
                let t = t as usize;
                if !std::mem::replace(&mut stepped[t], true) {
                    steps[t] =
                        step.filter(|_| table_brdfs[t].as_ref().is_some_and(Brdf::depends_on_view));
                }
            }
        }
        // The distinct frames of the view (one per exact normal), each pixel's, and the pixels
        // per frame: a facet that many pixels share gets its own view grid.
        let mut frames: Vec<LocalFrame> = Vec::new();
        let mut frame_pixels: Vec<usize> = Vec::new();
        let mut frame_ids: HashMap<[i64; 6], u32> = HashMap::new();
        let mut pixel_frames = Vec::with_capacity(gbuffer.surfaces.len());
        for s in &gbuffer.surfaces {
            let own = LocalFrame::new(s.normal.as_dvec3())?;
            let f = *frame_ids.entry(own.key()).or_insert_with(|| {
                frames.push(own);
                frame_pixels.push(0);
                frames.len() as u32 - 1
            });
            frame_pixels[f as usize] += 1;
            pixel_frames.push(f);
        }
        let mut view_ids: HashMap<(u32, u32, u32, u32), u32> = HashMap::new();
        let mut entries: Vec<Entry> = Vec::new();
        let mut lambert_ids: HashMap<u32, u32> = HashMap::new();
        // A group's first entry per (term, lattice cell), and the sums of its members' normals
        // and mirror directions.
        let mut group_ids: HashMap<(u32, [i64; 6]), u32> = HashMap::new();
        let mut sums: HashMap<u32, (DVec3, DVec3)> = HashMap::new();
        let mut pixels = Vec::with_capacity(gbuffer.surfaces.len());
        for (s, &f) in gbuffer.surfaces.iter().zip(&pixel_frames) {
            let m = s.material as usize;
            let Some(tids) = material_terms.get(m) else {
                return Err(Error::Material(format!(
                    "surface material {m} has no shading ({} given)",
                    shadings.len()
                )));
            };
            // The pixel's own normal (the frame's is the first of its key's pixels).
            let normal = s.normal.as_dvec3().normalize();
            let frame = frames[f as usize];
            let facet = frame_pixels[f as usize] >= FACET_PIXELS;
            let ns = shared(normal);
            let view = gbuffer.view(s).normalize_or(normal);
            let mut px = PixelSetup {
                frame: f,
                material: s.material,
                corners: [[Corner::default(); 4]; 3],
                count: [0; 3],
                coefs: shadings[m].coefs(s.base),
            };
            for (k, &t) in tids.iter().enumerate() {
                // A sampled lobe alone has nothing in the table.
                if !splits[t as usize].in_table() {
                    continue;
                }
                if let (Some(step), true) = (steps[t as usize], facet) {
                    // A facet many pixels share: whole-BRDF entries at its exact normal on a
                    // view grid in its frame, the pixel's view bilinear between four of them.
                    let v = frame.to_local(view);
                    let nt = (FRAC_PI_2 / step).ceil().max(1.0) as u32;
                    let np = (TAU / step).ceil().max(3.0) as u32;
                    let (dt, dp) = (FRAC_PI_2 / nt as f64, TAU / np as f64);
                    let theta = v.z.clamp(-1.0, 1.0).acos().min(FRAC_PI_2);
                    let phi = v.y.atan2(v.x).rem_euclid(TAU);
                    let ti = ((theta / dt).floor() as u32).min(nt - 1);
                    let pi = ((phi / dp).floor() as u32).min(np - 1);
                    let ft = (theta / dt - ti as f64).clamp(0.0, 1.0);
                    let fp = (phi / dp - pi as f64).clamp(0.0, 1.0);
                    for (j, (a, b, w)) in [
                        (0, 0, (1.0 - ft) * (1.0 - fp)),
                        (1, 0, ft * (1.0 - fp)),
                        (0, 1, (1.0 - ft) * fp),
                        (1, 1, ft * fp),
                    ]
                    .into_iter()
                    .enumerate()
                    {
                        let (it, ip) = (ti + a, (pi + b) % np);
                        let entry = *view_ids.entry((f, t, it, ip)).or_insert_with(|| {
                            let th = (it as f64 * dt).min(MAX_VIEW_THETA);
                            let ph = ip as f64 * dp;
                            let dir =
                                DVec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos());
                            entries.push(Entry {
                                term: t,
                                part: Part::Whole,
                                normal: frame.z,
                                view: frame.to_world(dir),
                            });
                            entries.len() as u32 - 1
                        });
                        px.corners[k][j] = Corner {
                            entry,
                            weight: w as f32,
                        };
                    }
                    px.count[k] = 4;
                    continue;
                }
                let first = match steps[t as usize] {
                    // A constant BRDF: the view's three Lambertian entries of the term.
                    None => *lambert_ids.entry(t).or_insert_with(|| {
                        for comp in 0..3 {
                            entries.push(Entry {
                                term: t,
                                part: Part::Lambert(comp),
                                normal: DVec3::Y,
                                view: DVec3::Y,
                            });
                        }
                        entries.len() as u32 - 3
                    }),
                    // View dependent: the three cosine entries of the pixel's group, keyed by
                    // the mirror direction (where the lobe sits) on the lattice and by the
                    // normal on a lattice NORMAL_STEPS times as coarse.
                    Some(step) => {
                        let r = 2.0 * normal.dot(view) * normal - view;
                        let (cn, cr) =
                            ((normal / (NORMAL_STEPS * step)).round(), (r / step).round());
                        let key = [cn.x, cn.y, cn.z, cr.x, cr.y, cr.z].map(|x| x as i64);
                        let first = *group_ids.entry((t, key)).or_insert_with(|| {
                            for comp in 0..3 {
                                entries.push(Entry {
                                    term: t,
                                    part: Part::Cosine(comp),
                                    normal,
                                    view,
                                });
                            }
                            entries.len() as u32 - 3
                        });
                        let sum = sums.entry(first).or_default();
                        sum.0 += normal;
                        sum.1 += r;
                        first
                    }
                };
                for comp in 0..3 {
                    px.corners[k][comp] = Corner {
                        entry: first + comp as u32,
                        weight: ns[comp] as f32,
                    };
                }
                px.count[k] = 3;
            }
            pixels.push(px);
        }
        // A group's entries: its members' mean normal, and the view that mirrors their mean
        // mirror direction about it (the lobe where the members have it).
        for (&g, &(sn, sr)) in &sums {
            let g = g as usize;
            let e = entries[g];
            let n = sn.normalize_or(e.normal);
            let r = sr.normalize_or(2.0 * e.normal.dot(e.view) * e.normal - e.view);
            let v = (2.0 * n.dot(r) * n - r).normalize_or(e.view);
            for x in &mut entries[g..g + 3] {
                x.normal = n;
                x.view = v;
            }
        }
        let plan = Plan::new(&pixels, &material_terms);
        let mut relighter = Self {
            gbuffer,
            basis,
            tracer,
            offset,
            terms,
            material_terms,
            frames,
            entries,
            pixels,
            plan,
            view_local: OnceLock::new(),
            pairs: None,
            grid: None,
            lobe_rule: LobeRule::Auto,
            kernels: Vec::new(),
            node_values: Vec::new(),
            kernel_bytes: AtomicUsize::new(0),
            kernel_budget: KERNEL_BUDGET,
            spare: Mutex::new(Vec::new()),
            node_batches: Mutex::new(None),
            split: Mutex::new(None),
            splits,
            lobes: Mutex::new(None),
            lobe_cache: Arc::new(LobeCache::default()),
            progressive: false,
            shadings: shadings.to_vec(),
        };
        relighter.kernels = (0..relighter.entries.len())
            .map(|_| OnceLock::new())
            .collect();
        relighter.node_values = (0..relighter.entries.len())
            .map(|_| OnceLock::new())
            .collect();
        if basis.is_quantized() {
            relighter.set_evaluation(Evaluation::Pairs)?;
            // Keep pairs only where they save work.
            let references = relighter.references();
            if relighter
                .pairs
                .as_ref()
                .is_some_and(|p| p.list.len() * 10 > references * 7)
            {
                relighter.pairs = None;
            }
        }
        Ok(relighter)
    }

    /// Sets the weight grid M of every entry (`None`: the default for the degree); checked
    /// against the degree at [`Relighter::weight_table`].
    pub fn set_grid(&mut self, m: Option<usize>) {
        self.grid = m;
    }

    /// Sets the most bytes of BRDF kernels kept (0: none, every relight evaluates its BRDFs on
    /// the grid as the first does); kernels already kept stay.
    pub fn set_kernel_budget(&mut self, bytes: usize) {
        self.kernel_budget = bytes;
    }

    /// The kept node values of `entries` one after another, if every one is kept with
    /// `nodes` values.
    fn kept_values(&self, entries: impl Iterator<Item = usize>, nodes: usize) -> Option<Vec<f32>> {
        let mut out = Vec::new();
        for e in entries {
            let v = self.node_values[e].get()?.as_ref()?;
            if v.len() != nodes {
                return None;
            }
            out.extend_from_slice(v);
        }
        Some(out)
    }

    /// Keeps the node values `rho` (`nodes` per entry, in the order of `entries`) within the
    /// kernel budget.
    fn keep_values(&self, entries: impl Iterator<Item = usize>, rho: &[f32], nodes: usize) {
        for (e, r) in entries.zip(rho.chunks_exact(nodes)) {
            self.node_values[e].get_or_init(|| self.reserve(nodes * 4).then(|| r.to_vec()));
        }
    }

    /// Takes `bytes` of the kernel budget for a kept kernel or node values, if they fit.
    fn reserve(&self, bytes: usize) -> bool {
        let used = self.kernel_bytes.fetch_add(bytes, Ordering::Relaxed);
        used + bytes <= self.kernel_budget
    }

    /// Sets how view-dependent entries are integrated.
    pub fn set_lobe_rule(&mut self, rule: LobeRule) {
        self.lobe_rule = rule;
    }

    /// Dot products a per-pixel relight does (pixels x terms x corners, twice from a two-stage
    /// codebook: the residual codeword's too).
    fn references(&self) -> usize {
        let stages = match self.basis.codebook() {
            Some(cb) if self.basis.is_quantized() && cb.residual.is_some() => 2,
            _ => 1,
        };
        stages
            * self
                .pixels
                .iter()
                .map(|p| p.count.iter().map(|&c| c as usize).sum::<usize>())
                .sum::<usize>()
    }

    /// Chooses the evaluation; [`Evaluation::Pairs`] needs a codebook-only basis.
    pub fn set_evaluation(&mut self, e: Evaluation) -> Result<()> {
        match e {
            Evaluation::PerPixel => self.pairs = None,
            Evaluation::Pairs => {
                let Some(cb) = self.basis.codebook().filter(|_| self.basis.is_quantized()) else {
                    return Err(Error::Mismatch(
                        "pairwise relighting needs a basis held as a codebook only".into(),
                    ));
                };
                let mut map: HashMap<(u32, u32), u32> = HashMap::new();
                let mut list = Vec::new();
                let mut stage = |codeword: &dyn Fn(usize) -> u32| {
                    let ids: Vec<[u32; 12]> = self
                        .pixels
                        .iter()
                        .enumerate()
                        .map(|(si, px)| {
                            let k = codeword(si);
                            let mut ids = [0u32; 12];
                            for t in 0..3 {
                                for c in 0..px.count[t] as usize {
                                    let key = (k, px.corners[t][c].entry);
                                    ids[t * 4 + c] = *map.entry(key).or_insert_with(|| {
                                        list.push(key);
                                        list.len() as u32 - 1
                                    });
                                }
                            }
                            ids
                        })
                        .collect();
                    // The plan's corners are the same pairs (those of non-zero weight).
                    let mut plan = Vec::with_capacity(self.plan.corners.len());
                    for si in 0..self.pixels.len() {
                        let k = codeword(si);
                        for c in &self.plan.corners[self.plan.of(si)] {
                            plan.push(map[&(k, c.entry)]);
                        }
                    }
                    (ids, plan)
                };
                let (ids, plan) = stage(&|si| cb.indices[si]);
                let residual = cb.residual.as_ref().map(|r| stage(&|si| r.indices[si]));
                self.pairs = Some(Pairs {
                    list,
                    ids,
                    plan,
                    residual,
                });
            }
        }
        Ok(())
    }

    /// The evaluation in use and its dot products per relight.
    pub fn evaluation(&self) -> (Evaluation, usize) {
        match &self.pairs {
            Some(p) => (Evaluation::Pairs, p.list.len()),
            None => (Evaluation::PerPixel, self.references()),
        }
    }

    /// Distinct normals of the view (their frames, to 1e-5).
    pub fn normals(&self) -> usize {
        self.frames.len()
    }

    /// Weight-table entries the view uses.
    pub fn entries(&self) -> usize {
        self.entries.len()
    }

    /// Renders the view under `lighting`: [`Relighter::weight_table`], [`Relighter::direct`],
    /// then [`Relighter::combine`].
    pub fn relight(&self, lighting: &Lighting) -> Result<(Image, Timings)> {
        let t0 = Instant::now();
        let table = self.weight_table(lighting)?;
        let t_weights = t0.elapsed().as_secs_f64();
        let direct = self.direct(lighting)?;
        let image = self.combine(&table, &direct)?;
        self.recycle(table);
        let total = t0.elapsed().as_secs_f64();
        Ok((
            image,
            Timings {
                weights: t_weights,
                entries: self.entries.len(),
                pixels: total - t_weights,
                total,
            },
        ))
    }

    /// The weight of every table entry for the sky of `lighting` at its degree n (the part of
    /// a relight that depends on the sky and the materials but not on the pixel).
    pub fn weight_table(&self, lighting: &Lighting) -> Result<WeightTable> {
        let n = lighting.degree;
        let ns = self.basis.degree;
        if n == 0 || n > ns {
            return Err(Error::Setting(format!(
                "degree n = {n} is invalid: the basis was computed to N = {ns}, use 1..={ns}"
            )));
        }
        let sky = &lighting.sky;
        let sampling = &*lighting.sampling;
        if let Some(own) = sky.sampling()
            && **own != *sampling
        {
            return Err(Error::Mismatch(format!(
                "the sky was built for spectral sampling {} but the lighting uses {}",
                own.mode, sampling.mode
            )));
        }
        // Each term as the table integrates it: a glTF term whose lobe is sampled per surface
        // by its smooth part alone (a term sampled whole has no entries; it keeps its BRDF).
        let mut resolved: Vec<Resolved> = self
            .terms
            .iter()
            .zip(&self.splits)
            .map(|(t, split)| {
                let r = t.resolve(sampling)?;
                Ok(split.table_term(&r).unwrap_or(r))
            })
            .collect::<Result<_>>()?;
        // A glTF dielectric whose lobe takes the grid: its base-1 term is its base-0 term (the
        // lobe alone) plus its smooth part, which is broad and goes on node tables, so the grid
        // integrates the lobe once a place instead of twice. The smooth parts are extra terms
        // past the material terms (`smooth_of`), used only here.
        let material_terms = resolved.len();
        let mut smooth_of: Vec<Option<(u32, u32)>> = vec![None; material_terms];
        if self.lobe_rule == LobeRule::Auto {
            for t1 in 0..material_terms {
                let Resolved::Grey(Brdf::Gltf(g1)) = resolved[t1] else {
                    continue;
                };
                let narrow = nodes::nodes_for(g1.alpha()).is_none();
                if g1.base != 1.0 || g1.metallic != 0.0 || !narrow {
                    continue;
                }
                let base0 = (0..material_terms).find(|&t0| {
                    matches!(resolved[t0], Resolved::Grey(Brdf::Gltf(g0))
                        if g0.base == 0.0 && g0.metallic == 0.0 && g0.roughness == g1.roughness)
                });
                if let Some(t0) = base0 {
                    smooth_of[t1] = Some((t0 as u32, resolved.len() as u32));
                    resolved.push(Resolved::Grey(Brdf::GltfSmooth(g1)));
                }
            }
        }
        // Lambertian parts need no lobe resolution: the plain rule for the degree.
        let lambert_quad = quadrature(n, &Brdf::lambert(1.0)?, self.grid)?;
        let quads: Vec<_> = resolved
            .iter()
            .map(|t| quadrature(n, t.reference(), self.grid))
            .collect::<Result<_>>()?;
        // Each entry's term as integrated: a split base-1 entry whose base-0 sibling has an
        // entry at the same place takes the smooth term, and the sibling's weights are added
        // to it at the end (`split_pairs`: base-1 entry, base-0 entry).
        let (eff, split_pairs) = self.split_entries(&smooth_of);
        let quad = |ei: usize| match self.entries[ei].part {
            Part::Lambert(_) => lambert_quad,
            _ => quads[eff[ei] as usize],
        };
        // Node tables for grey terms whose lobe is broad enough (nodes::nodes_for), on the
        // grid the sky alone needs (the Lambertian rule's): each term's nodes per axis.
        let term_nodes: Vec<Option<usize>> = resolved
            .iter()
            .zip(&quads)
            .map(|(t, q)| match (self.lobe_rule, t) {
                (LobeRule::Auto, Resolved::Grey(b)) if q.lobe_q.is_none() => {
                    b.lobe_width().and_then(nodes::nodes_for)
                }
                _ => None,
            })
            .collect();
        // An entry's nodes per axis, or `None` on the direct rule.
        let entry_nodes = |ei: usize| match self.entries[ei].part {
            Part::Lambert(_) => None,
            _ => term_nodes[eff[ei] as usize],
        };
        // One shared sky grid per grid size M.
        let mut sizes: Vec<usize> = (0..self.entries.len())
            .map(|ei| match entry_nodes(ei) {
                Some(_) => lambert_quad.m,
                None => quad(ei).m,
            })
            .collect();
        sizes.sort_unstable();
        sizes.dedup();
        let spectral = resolved.iter().any(|t| !t.is_grey());
        let grids: Vec<ColourGrid> = sizes
            .par_iter()
            .map(|&m| ColourGrid::new(sky, sampling, m, spectral))
            .collect();
        let grid_of = |m: usize| &grids[sizes.binary_search(&m).expect("a grid per size")];
        let mut node_sizes: Vec<usize> = (0..self.entries.len()).filter_map(entry_nodes).collect();
        node_sizes.sort_unstable();
        node_sizes.dedup();
        let tables: Vec<NodeTable> = node_sizes
            .par_iter()
            .map(|&p| NodeTable::new(grid_of(lambert_quad.m), n, p))
            .collect::<Result<_>>()?;
        let nn = coefficients(n);
        // Jobs: Lambertian and whole-BRDF entries one by one, cosine entries three at a time
        // (from their first), each with its own slice of the table; node jobs by table and
        // term, so that a batch shares both.
        let len = self.entries.len() * 3 * nn;
        let mut values = std::mem::take(&mut *self.spare.lock().unwrap_or_else(|e| e.into_inner()));
        if values.len() != len {
            values.clear();
            values.resize(len, 0.0);
        }
        // Every entry's job below writes all of its slice, so a recycled table of this view is
        // not cleared (32 MB a move on Sponza's glTF materials). Builds with debug assertions
        // (the tests) poison it first and check below that nothing was left out.
        if cfg!(debug_assertions) {
            values.fill(f32::NAN);
        }
        let mut mono = vec![false; self.entries.len()];
        let mut direct_jobs = Vec::new();
        let mut node_ids: HashMap<(usize, u32), Vec<usize>> = HashMap::new();
        let mut slots: Vec<Option<TableJob<'_>>> = Vec::new();
        let (mut rest, mut rest_mono) = (&mut values[..], &mut mono[..]);
        let mut ei = 0;
        while ei < self.entries.len() {
            let e = &self.entries[ei];
            let count = job_span(e.part);
            let (v, r) = std::mem::take(&mut rest).split_at_mut(count * 3 * nn);
            let (mo, rm) = std::mem::take(&mut rest_mono).split_at_mut(count);
            (rest, rest_mono) = (r, rm);
            match entry_nodes(ei) {
                Some(p) => {
                    let table = node_sizes.binary_search(&p).expect("a table per size");
                    node_ids.entry((table, eff[ei])).or_default().push(ei);
                    if slots.len() <= ei {
                        slots.resize_with(ei + 1, || None);
                    }
                    slots[ei] = Some((ei, v, mo));
                }
                None => direct_jobs.push((ei, v, mo)),
            }
            ei += count;
        }
        let write = |out: &mut [f32], w: &[Vec<f64>]| {
            for (o, wc) in out.chunks_exact_mut(nn).zip(w) {
                o.iter_mut().zip(wc).for_each(|(o, &x)| *o = x as f32);
            }
        };
        direct_jobs
            .par_iter_mut()
            .try_for_each(|(ei, out, mo)| -> Result<()> {
                let e = &self.entries[*ei];
                let q = quad(*ei);
                let grid = grid_of(q.m);
                let frame = LocalFrame::new(e.normal)?;
                let view = clamp_view(frame.to_local(e.view));
                let t = &resolved[e.term as usize];
                // The BRDF side of the entry's grid, kept from the first relight within the
                // budget, for the quadrature it was made for (a relight at another degree may
                // take another).
                // Past the budget the kernel is made for this relight alone, so that kept and
                // unkept entries integrate the same f32 values (the same weights to the bit).
                let make = || match e.part {
                    Part::Cosine(_) => cosine_kernel(grid, t, &frame, view, q),
                    part => colour_kernel(grid, t, part, &frame, view, q),
                };
                let kept = self.kernels[*ei]
                    .get_or_init(|| {
                        if !has_kernel(t, e.part) || !self.reserve(kernel_len(t, q.m) * 4) {
                            return None;
                        }
                        make().map(|k| (q, k))
                    })
                    .as_ref()
                    .filter(|(kq, _)| *kq == q)
                    .map(|(_, k)| k.as_slice());
                let fresh = match kept {
                    None if has_kernel(t, e.part) => make(),
                    _ => None,
                };
                let kernel = kept.or(fresh.as_deref());
                match e.part {
                    Part::Cosine(_) => {
                        let (w, is_mono) = compute_cosines_with(
                            grid, sky, sampling, t, &frame, view, n, q, kernel,
                        )?;
                        for (c, wc) in w.iter().enumerate() {
                            write(&mut out[c * 3 * nn..(c + 1) * 3 * nn], wc);
                            mo[c] = is_mono;
                        }
                    }
                    part => {
                        let (w, is_mono) = compute_colour_with(
                            grid, sky, sampling, t, part, &frame, view, n, q, kernel,
                        )?;
                        write(out, &w);
                        mo[0] = is_mono;
                    }
                }
                Ok(())
            })?;
        // Node entries in batches (a batch reads its table once). The two terms of a glTF
        // material (base 0 and 1: the same lobe) have entries at the same normals and views:
        // those go in pairs, whose BRDF values share the lobe's geometry.
        let row = 3 * nn;
        let sibling = |a: u32, b: u32| match (&resolved[a as usize], &resolved[b as usize]) {
            (Resolved::Grey(Brdf::Gltf(x)), Resolved::Grey(Brdf::Gltf(y))) => {
                x.metallic == y.metallic && x.roughness == y.roughness
            }
            _ => false,
        };
        let place = |ei: usize| {
            let e = &self.entries[ei];
            let bits = |v: DVec3| v.to_array().map(f64::to_bits);
            (
                matches!(e.part, Part::Cosine(_)),
                bits(e.normal),
                bits(e.view),
            )
        };
        let mut layout: Vec<NodeIds> = node_ids.into_iter().collect();
        layout.sort_unstable();
        // The pairing depends only on which entries go to which table and term: kept from the
        // last relight of the same layout (on Sponza it hashed every entry, ~5 ms a move).
        let batches = {
            let mut kept = self.node_batches.lock().unwrap_or_else(|e| e.into_inner());
            match kept.as_ref() {
                Some((l, b)) if *l == layout => b.clone(),
                _ => {
                    let b = Arc::new(pair_node_jobs(&layout, sibling, place));
                    *kept = Some((layout, b.clone()));
                    b
                }
            }
        };
        let mut take = |ei: usize| slots[ei].take().expect("each node entry batched once");
        let pairs: Vec<PairJobs<'_>> = batches
            .pairs
            .iter()
            .map(|(key, list)| {
                (
                    *key,
                    list.iter().map(|&[a, b]| [take(a), take(b)]).collect(),
                )
            })
            .collect();
        let singles: Vec<(_, Vec<TableJob<'_>>)> = batches
            .singles
            .iter()
            .map(|(key, list)| (*key, list.iter().map(|&ei| take(ei)).collect()))
            .collect();
        // Every node entry is computed once: paired or on its own.
        assert!(
            slots.iter().all(Option::is_none),
            "node entries lost in pairing"
        );
        // Writes item `b` of a batch's weights into its entry's slice of the table.
        let store = |acc: &[f32], b: usize, chs: usize, (ei, out, mo): &mut TableJob<'_>| {
            // Component c of channel ch (an achromatic table's one channel for all three).
            let part = |ch: usize, c: usize| {
                let at = (b * chs + ch.min(chs - 1)) * row + c * nn;
                &acc[at..at + nn]
            };
            let e = &self.entries[*ei];
            match e.part {
                Part::Cosine(_) => {
                    for c in 0..3 {
                        for ch in 0..3 {
                            out[(c * 3 + ch) * nn..(c * 3 + ch + 1) * nn]
                                .copy_from_slice(part(ch, c));
                        }
                        mo[c] = chs == 1;
                    }
                }
                _ => {
                    // Whole = Σ_c n_c Cosine(c) at the entry's own normal.
                    let ns = shared(e.normal.normalize()).as_vec3();
                    for ch in 0..3 {
                        let o = &mut out[ch * nn..(ch + 1) * nn];
                        let (x, y, z) = (part(ch, 0), part(ch, 1), part(ch, 2));
                        for (i, v) in o.iter_mut().enumerate() {
                            *v = ns.x * x[i] + ns.y * y[i] + ns.z * z[i];
                        }
                    }
                    mo[0] = chs == 1;
                }
            }
        };
        let item = |ei: usize| -> Result<(LocalFrame, DVec3)> {
            let e = &self.entries[ei];
            let frame = LocalFrame::new(e.normal)?;
            Ok((shared_local(&frame), clamp_view(frame.to_local(e.view))))
        };
        for ((table, ta, tb), mut jobs) in pairs {
            let table = &tables[table];
            let chs = table.channels();
            let (a, b) = (
                resolved[ta as usize].reference(),
                resolved[tb as usize].reference(),
            );
            jobs.par_chunks_mut(NODE_BATCH)
                .try_for_each(|batch| -> Result<()> {
                    let ids: Vec<[usize; 2]> = batch.iter().map(|[ja, jb]| [ja.0, jb.0]).collect();
                    let [ra, rb] = match (
                        self.kept_values(ids.iter().map(|x| x[0]), table.nodes()),
                        self.kept_values(ids.iter().map(|x| x[1]), table.nodes()),
                    ) {
                        (Some(ra), Some(rb)) => [ra, rb],
                        _ => {
                            let items: Vec<_> =
                                ids.iter().map(|x| item(x[0])).collect::<Result<_>>()?;
                            let r = table.values_two(a, b, &items);
                            self.keep_values(ids.iter().map(|x| x[0]), &r[0], table.nodes());
                            self.keep_values(ids.iter().map(|x| x[1]), &r[1], table.nodes());
                            r
                        }
                    };
                    let (acc_a, acc_b) = (
                        table.contract(&ra, batch.len()),
                        table.contract(&rb, batch.len()),
                    );
                    for (k, [ja, jb]) in batch.iter_mut().enumerate() {
                        store(&acc_a, k, chs, ja);
                        store(&acc_b, k, chs, jb);
                    }
                    Ok(())
                })?;
        }
        for ((table, term), mut jobs) in singles {
            let table = &tables[table];
            let chs = table.channels();
            let brdf = resolved[term as usize].reference();
            jobs.par_chunks_mut(NODE_BATCH)
                .try_for_each(|batch| -> Result<()> {
                    let ids: Vec<usize> = batch.iter().map(|j| j.0).collect();
                    let rho = match self.kept_values(ids.iter().copied(), table.nodes()) {
                        Some(r) => r,
                        None => {
                            let items: Vec<_> =
                                ids.iter().map(|&i| item(i)).collect::<Result<_>>()?;
                            let r = table.values(brdf, &items);
                            self.keep_values(ids.iter().copied(), &r, table.nodes());
                            r
                        }
                    };
                    let acc = table.contract(&rho, batch.len());
                    for (k, job) in batch.iter_mut().enumerate() {
                        store(&acc, k, chs, job);
                    }
                    Ok(())
                })?;
        }
        drop(direct_jobs);
        drop(slots);
        // A split base-1 entry holds its smooth part: add its base-0 sibling's lobe.
        // Per entry its slice of the table: the split base-1 entries' slices taken out to be
        // added to, the rest (their base-0 siblings among them) read; then on every core.
        let mut slices: Vec<Option<&mut [f32]>> = values.chunks_mut(3 * nn).map(Some).collect();
        let mut targets = Vec::new();
        for &(e1, e0) in split_pairs.iter() {
            for c in 0..job_span(self.entries[e1 as usize].part) {
                let t = slices[e1 as usize + c]
                    .take()
                    .expect("a base-1 entry split once");
                targets.push((t, e0 as usize + c));
                mono[e1 as usize + c] &= mono[e0 as usize + c];
            }
        }
        let sources: Vec<Option<&[f32]>> = slices.into_iter().map(|s| s.map(|s| &*s)).collect();
        targets.par_iter_mut().for_each(|(t, e0)| {
            let s = sources[*e0].expect("a base-0 sibling is not split itself");
            t.iter_mut().zip(s).for_each(|(t, s)| *t += s);
        });
        debug_assert!(
            !values.iter().any(|v| v.is_nan()),
            "every weight written, none NaN"
        );
        Ok(WeightTable {
            degree: n,
            values,
            mono,
        })
    }

    /// Each entry's term as the weight table integrates it, and the split pairs (module docs
    /// of [`Relighter::weight_table`]): a base-1 entry of a term in `smooth_of` whose base-0
    /// sibling has an entry of the same part at the same normal and view takes the smooth
    /// term. Kept from the last relight with the same split terms (hashing every entry cost
    /// milliseconds a move on Sponza).
    #[allow(clippy::type_complexity)]
    fn split_entries(
        &self,
        smooth_of: &[Option<(u32, u32)>],
    ) -> (Arc<Vec<u32>>, Arc<Vec<(u32, u32)>>) {
        let mut kept = self.split.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((key, eff, pairs)) = kept.as_ref()
            && key.as_slice() == smooth_of
        {
            return (eff.clone(), pairs.clone());
        }
        let mut eff: Vec<u32> = self.entries.iter().map(|e| e.term).collect();
        let mut pairs = Vec::new();
        if smooth_of.iter().any(Option::is_some) {
            let bits = |v: DVec3| v.to_array().map(f64::to_bits);
            let key = |e: &Entry| {
                (
                    e.term,
                    matches!(e.part, Part::Cosine(_)),
                    bits(e.normal),
                    bits(e.view),
                )
            };
            // Facets' whole-BRDF entries too: on the demo (kernels all kept) their node
            // entries cost 0.8 ms more weights than the grid (a whole entry contracts three
            // components); on Sponza without them the grid kernels overflow the budget and
            // roughness 0.3 took 0.69 s of weights against 0.50-0.61 s with them (single runs
            // of `relight_parts`, 2026-12-18).
            let first = |e: &Entry| matches!(e.part, Part::Whole | Part::Cosine(0));
            let places: HashMap<_, usize> = self
                .entries
                .iter()
                .enumerate()
                .filter(|(_, e)| first(e))
                .map(|(ei, e)| (key(e), ei))
                .collect();
            let mut ei = 0;
            while ei < self.entries.len() {
                let e = &self.entries[ei];
                let count = job_span(e.part);
                if first(e)
                    && let Some(Some((t0, smooth))) = smooth_of.get(e.term as usize)
                {
                    let sibling = Entry { term: *t0, ..*e };
                    if let Some(&e0) = places.get(&key(&sibling)) {
                        eff[ei..ei + count].fill(*smooth);
                        pairs.push((ei as u32, e0 as u32));
                    }
                }
                ei += count;
            }
        }
        let (eff, pairs) = (Arc::new(eff), Arc::new(pairs));
        *kept = Some((smooth_of.to_vec(), eff.clone(), pairs.clone()));
        (eff, pairs)
    }

    /// Hands a weight table's buffer back for the next [`Relighter::weight_table`] to fill (a
    /// real model's table is tens of MB: reusing it saves mapping and faulting it in again).
    /// Optional: a table that is simply dropped costs only that.
    pub fn recycle(&self, table: WeightTable) {
        let mut spare = self.spare.lock().unwrap_or_else(|e| e.into_inner());
        if table.values.capacity() > spare.capacity() {
            *spare = table.values;
        }
    }

    /// Light that does not go through the basis, per image pixel, in linear sRGB: the
    /// [`Backdrop`] (sky or ground beyond the model) where a view ray leaves the model, and at
    /// surfaces the direct sun mixed by the pixel's colour coefficients, times the fraction of
    /// the pixel that sees the sun ([`shadow_fractions`]); 0 without a sun. Edge pixels mix
    /// their parts ([`GBuffer::resolve_rgb`]).
    pub fn direct(&self, lighting: &Lighting) -> Result<Vec<[f32; 3]>> {
        let g = self.gbuffer;
        let view_local = self.view_local();
        let sampling = &*lighting.sampling;
        let resolved: Vec<Resolved> = self
            .terms
            .iter()
            .map(|t| t.resolve(sampling))
            .collect::<Result<_>>()?;
        let sun = lighting
            .sun
            .filter(|s| s.sun.altitude > 0.0)
            .map(|s| SunColour::new(s, sampling));
        let backdrop = Backdrop::new(lighting);
        let mut per_surface = vec![[0f32; 3]; g.surfaces.len()];
        if let Some(s) = &sun {
            // The sun in every frame once ([`sun_unshadowed`] per surface, the same values).
            let sun_in_frame: Vec<DVec3> = self
                .frames
                .par_iter()
                .map(|f| f.to_local(s.direction))
                .collect();
            // Shadows first, then the BRDF only where the sun reaches (in a courtyard most
            // surfaces that face the sun are in shadow: 95% of the Sponza atrium's at 40°). A
            // surface takes a shadow ray where the sun and the eye are both above its plane
            // (else every BRDF is 0) and its colour is not black.
            let facing: Vec<bool> = (0..g.surfaces.len())
                .into_par_iter()
                .map(|si| {
                    let px = &self.pixels[si];
                    g.surfaces[si].normal.as_dvec3().dot(s.direction) > 0.0
                        && view_local[si].z > 0.0
                        && px.coefs.iter().flatten().any(|&c| c != 0.0)
                })
                .collect();
            let lit = shadow_fractions(g, self.tracer, self.offset, s.direction, &facing);
            per_surface.par_iter_mut().enumerate().for_each(|(si, o)| {
                if lit[si] == 0.0 {
                    return;
                }
                let cos = g.surfaces[si].normal.as_dvec3().dot(s.direction);
                let px = &self.pixels[si];
                let tids = &self.material_terms[px.material as usize];
                let terms = tids.iter().map(|&t| &resolved[t as usize]);
                let ll = sun_in_frame[px.frame as usize];
                let e = sun_local(cos, ll, view_local[si], terms, s);
                *o = mix(&px.coefs, &e, tids.len()).map(|v| (v * lit[si] as f64) as f32);
            });
        }
        let lobes = self.lobes(sampling, &resolved, view_local);
        if lobes.iter().any(|(l, _)| l.surfaces() > 0) {
            let table = SkyTable::new(&lighting.sky, sampling);
            for (l, from) in &lobes {
                l.add_light_from(&table, &mut per_surface, *from);
            }
        }
        Ok(g.resolve_rgb(&per_surface, |d| backdrop.rgb(d)))
    }

    /// Keeps traced lobes in `cache`, shared with other relighters of the same view (a view's
    /// [`crate::view::View`] does; by default a relighter has its own).
    pub fn set_lobe_cache(&mut self, cache: Arc<LobeCache>) {
        self.lobe_cache = cache;
    }

    /// Makes lobes that are not in the cache start as drafts (every surface one ray a cluster,
    /// [`LobeSet::trace`]) for [`Relighter::refine_lobes`] to trace in full a run at a time: a
    /// viewer's first picture after a material change, and its moves meanwhile.
    pub fn set_progressive_lobes(&mut self, on: bool) {
        self.progressive = on;
    }

    /// The sampled lobes of the last relight ([`super::lobes`]), once one has made them.
    pub fn lobe_stats(&self) -> Option<LobeStats> {
        let kept = self.lobes.lock().unwrap_or_else(|e| e.into_inner());
        kept.as_ref().map(|(_, sets, reused)| {
            let mut s = LobeStats {
                reused: *reused,
                ..LobeStats::default()
            };
            let mut add = |set: &LobeSet| {
                s.rays += set.rays;
                s.refined += set.refined;
                s.clusters += set.clusters();
                s.bytes += set.bytes();
                s.seconds += set.seconds;
            };
            for l in sets {
                match l {
                    Lobes::Full(set) => {
                        add(set);
                        s.surfaces += set.surfaces();
                    }
                    Lobes::Partial {
                        surfaces,
                        draft,
                        full,
                        done,
                        ..
                    } => {
                        add(draft);
                        full.iter().for_each(|f| add(f));
                        s.surfaces += draft.surfaces();
                        s.pending += surfaces.len() - done;
                    }
                }
            }
            s
        })
    }

    /// Surfaces whose lobes are still drafts (0 once [`Relighter::refine_lobes`] is done, or
    /// when the relighter is not progressive).
    pub fn lobes_pending(&self) -> usize {
        self.lobe_stats().map_or(0, |s| s.pending)
    }

    /// Traces drafted lobes in full ([`Relighter::set_progressive_lobes`]) for about `budget`
    /// (whole runs of [`LOBE_CHUNK`] surfaces, at least one), and returns how many surfaces are
    /// still drafts.
    /// A material whose trace is done goes to the lobe cache as a whole, the same set a
    /// relighter that is not progressive traces.
    pub fn refine_lobes(&self, lighting: &Lighting, budget: std::time::Duration) -> Result<usize> {
        let sampling = &*lighting.sampling;
        let resolved: Vec<Resolved> = self
            .terms
            .iter()
            .map(|t| t.resolve(sampling))
            .collect::<Result<_>>()?;
        let view_local = self.view_local();
        self.lobes(sampling, &resolved, view_local);
        let t0 = Instant::now();
        let mut kept = self.lobes.lock().unwrap_or_else(|e| e.into_inner());
        let Some((mode, sets, _)) = kept.as_mut() else {
            return Ok(0);
        };
        let (mut pending, mut first) = (0, true);
        for l in sets.iter_mut() {
            let Lobes::Partial {
                material,
                surfaces,
                full,
                done,
                ..
            } = l
            else {
                continue;
            };
            // At least one run a call, whatever the budget.
            while *done < surfaces.len() && (first || t0.elapsed() < budget) {
                first = false;
                let run = &surfaces[*done..(*done + LOBE_CHUNK).min(surfaces.len())];
                let set = self.trace_lobes(*material, run, sampling, &resolved, view_local, false);
                full.push(Arc::new(set));
                *done += run.len();
            }
            if *done == surfaces.len() {
                let set = Arc::new(LobeSet::concat(full));
                let m = *material as usize;
                self.lobe_cache
                    .insert(*material, &self.shadings[m], *mode, set.clone());
                *l = Lobes::Full(set);
            } else {
                pending += surfaces.len() - *done;
            }
        }
        Ok(pending)
    }

    /// Each pixel's view in its frame.
    fn view_local(&self) -> &[DVec3] {
        let g = self.gbuffer;
        self.view_local.get_or_init(|| {
            g.surfaces
                .par_iter()
                .zip(&self.pixels)
                .map(|(surf, px)| self.frames[px.frame as usize].to_local(g.view(surf)))
                .collect()
        })
    }

    /// The surfaces of each scene material that has a sampled term (ascending).
    fn sampled_surfaces(&self) -> Vec<Option<Vec<u32>>> {
        let mut out: Vec<Option<Vec<u32>>> = self
            .material_terms
            .iter()
            .map(|tids| {
                tids.iter()
                    .any(|&t| self.splits[t as usize].is_sampled())
                    .then(Vec::new)
            })
            .collect();
        for (si, px) in self.pixels.iter().enumerate() {
            if let Some(Some(list)) = out.get_mut(px.material as usize) {
                list.push(si as u32);
            }
        }
        out
    }

    /// Traces the lobes of `surfaces` of material `m` (in full, or a draft).
    fn trace_lobes(
        &self,
        m: u32,
        surfaces: &[u32],
        sampling: &Sampling,
        resolved: &[Resolved],
        view_local: &[DVec3],
        draft: bool,
    ) -> LobeSet {
        let g = self.gbuffer;
        let tids = &self.material_terms[m as usize];
        // Its sampled terms share one lobe (checked when the relighter was made).
        let lobe = tids
            .iter()
            .find_map(|&t| self.splits[t as usize].lobe())
            .expect("a material with a sampled term");
        LobeSet::trace(
            surfaces,
            lobe,
            |si| {
                let px = &self.pixels[si];
                let terms: Vec<([f32; 3], &Resolved)> = tids
                    .iter()
                    .enumerate()
                    .filter(|&(_, &t)| self.splits[t as usize].is_sampled())
                    .map(|(k, &t)| {
                        let coef = std::array::from_fn(|c| px.coefs[c][k.min(2)]);
                        (coef, &resolved[t as usize])
                    })
                    .collect();
                let s = &g.surfaces[si];
                SurfaceLobe {
                    origin: Vec3A::from(s.pos + s.normal * self.offset),
                    frame: self.frames[px.frame as usize],
                    view: view_local[si],
                    terms,
                }
            },
            self.tracer,
            sampling,
            draft,
        )
    }

    /// The surfaces' sampled lobes under `sampling` (from the cache, traced on first use, or a
    /// progressive relighter's drafts), as sets to add and the first surface each one serves.
    fn lobes(
        &self,
        sampling: &Sampling,
        resolved: &[Resolved],
        view_local: &[DVec3],
    ) -> Vec<(Arc<LobeSet>, u32)> {
        let mut kept = self.lobes.lock().unwrap_or_else(|e| e.into_inner());
        if !matches!(kept.as_ref(), Some((mode, ..)) if *mode == sampling.mode) {
            let (mut sets, mut reused) = (Vec::new(), 0);
            for (m, surfaces) in self.sampled_surfaces().into_iter().enumerate() {
                let Some(surfaces) = surfaces else {
                    continue;
                };
                let (m, shading) = (m as u32, &self.shadings[m]);
                let trace =
                    |draft| self.trace_lobes(m, &surfaces, sampling, resolved, view_local, draft);
                if self.progressive {
                    if let Some(set) = self.lobe_cache.get(m, shading, sampling.mode) {
                        reused += 1;
                        sets.push(Lobes::Full(set));
                    } else {
                        sets.push(Lobes::Partial {
                            material: m,
                            draft: Arc::new(trace(true)),
                            surfaces,
                            full: Vec::new(),
                            done: 0,
                        });
                    }
                } else {
                    let (set, hit) =
                        self.lobe_cache
                            .get_or_trace(m, shading, sampling.mode, || trace(false));
                    reused += hit as usize;
                    sets.push(Lobes::Full(set));
                }
            }
            *kept = Some((sampling.mode, sets, reused));
        }
        let (_, sets, _) = kept.as_ref().expect("set above");
        let mut out = Vec::new();
        for l in sets {
            match l {
                Lobes::Full(set) => out.push((set.clone(), 0)),
                Lobes::Partial {
                    surfaces,
                    draft,
                    full,
                    done,
                    ..
                } => {
                    out.extend(full.iter().map(|f| (f.clone(), 0)));
                    if let Some(&first) = surfaces.get(*done) {
                        out.push((draft.clone(), first));
                    }
                }
            }
        }
        out
    }

    /// The image from a weight table and the direct light: per surface pixel, term and
    /// channel `J_tc = Σ_corners c · gain · (w_c · B)`, then `rgb_c = max(Σ_t coef_ct J_tc +
    /// direct_c, 0)`.
    pub fn combine(&self, table: &WeightTable, direct: &[[f32; 3]]) -> Result<Image> {
        let g = self.gbuffer;
        let (n, ns) = (table.degree, self.basis.degree);
        if n == 0
            || n > ns
            || table.values.len() != self.entries.len() * 3 * coefficients(n)
            || table.mono.len() != self.entries.len()
        {
            return Err(Error::Mismatch(format!(
                "weight table of degree {n} with {} values does not fit this view ({} entries, 3 channels, N = {ns})",
                table.values.len(),
                self.entries.len()
            )));
        }
        if direct.len() != g.width * g.height {
            return Err(Error::Mismatch(format!(
                "direct light has {} pixels for a {}x{} view",
                direct.len(),
                g.width,
                g.height
            )));
        }
        let nn = coefficients(n);
        let weights = |e: u32, c: usize| {
            let i = e as usize * 3 + c;
            &table.values[i * nn..(i + 1) * nn]
        };
        let dots = |e: u32, b: &[f32]| -> [f32; 3] {
            let mut d = [0f32; 3];
            if table.mono[e as usize] {
                multi_dot_truncated(&[weights(e, 0)], b, n, ns, &mut d);
                [d[0]; 3]
            } else {
                let ws = [weights(e, 0), weights(e, 1), weights(e, 2)];
                multi_dot_truncated(&ws, b, n, ns, &mut d);
                d
            }
        };
        // Under pairwise evaluation, one product per distinct (codeword, entry) pair first.
        let pair_dots: Option<Vec<[f32; 3]>> = self.pairs.as_ref().map(|p| {
            let cb = self.basis.codebook().expect("pairs come with a codebook");
            p.list
                .par_iter()
                .map(|&(k, e)| dots(e, cb.codeword(k as usize)))
                .collect()
        });
        // Sky light per surface, then per pixel (edge pixels mix their parts).
        let per_surface: Vec<[f32; 3]> = (0..g.surfaces.len())
            .into_par_iter()
            .map(|si| {
                let range = self.plan.of(si);
                let corners = &self.plan.corners[range.clone()];
                let v = self.basis.vector_gain(si);
                let (b, gain) = (v.vector, v.gain);
                let mut rgb = [0f32; 3];
                if let (Some(d), Some(p)) = (&pair_dots, &self.pairs) {
                    // The first codeword's pairs, then the residual codeword's.
                    let plans = std::iter::once(&p.plan).chain(p.residual.as_ref().map(|r| &r.1));
                    for plan in plans {
                        for (c, &id) in corners.iter().zip(&plan[range.clone()]) {
                            let d = d[id as usize];
                            for ch in 0..3 {
                                rgb[ch] += c.coef[ch] * d[ch];
                            }
                        }
                    }
                    return rgb.map(|v| v * gain);
                }
                // The vector a few surfaces on, on its way while this one is multiplied: the
                // stream alone does not keep the products fed (combine -9%).
                if si + PREFETCH < g.surfaces.len() {
                    prefetch(self.basis.vector_gain(si + PREFETCH).vector);
                }
                // Every product in one pass over the basis vector (a pass per MAX_DOTS
                // products): per corner one (grey entry) or three (a channel each) weight
                // vectors.
                let mut ws: [&[f32]; MAX_PRODUCTS] = [&[]; MAX_PRODUCTS];
                let mut into: [(u8, u8); MAX_PRODUCTS] = [(0, 3); MAX_PRODUCTS];
                let mut count = 0;
                for (ci, c) in corners.iter().enumerate() {
                    if table.mono[c.entry as usize] {
                        ws[count] = weights(c.entry, 0);
                        into[count] = (ci as u8, 3);
                        count += 1;
                    } else {
                        for ch in 0..3 {
                            ws[count] = weights(c.entry, ch);
                            into[count] = (ci as u8, ch as u8);
                            count += 1;
                        }
                    }
                }
                let mut d = [0f32; MAX_PRODUCTS];
                for (w, o) in ws[..count].chunks(MAX_DOTS).zip(d.chunks_mut(MAX_DOTS)) {
                    multi_dot_truncated(w, b, n, ns, o);
                }
                // A residual codeword's products add to the first's.
                if let Some(rv) = v.residual {
                    let mut e = [0f32; MAX_PRODUCTS];
                    for (w, o) in ws[..count].chunks(MAX_DOTS).zip(e.chunks_mut(MAX_DOTS)) {
                        multi_dot_truncated(w, rv, n, ns, o);
                    }
                    d.iter_mut().zip(&e).for_each(|(a, b)| *a += b);
                }
                let (mut r, mut gr, mut bl) = (0f32, 0f32, 0f32);
                for (&(c, ch), &dk) in into[..count].iter().zip(&d) {
                    let k = &corners[c as usize].coef;
                    match ch {
                        0 => r += k[0] * dk,
                        1 => gr += k[1] * dk,
                        2 => bl += k[2] * dk,
                        _ => {
                            r += k[0] * dk;
                            gr += k[1] * dk;
                            bl += k[2] * dk;
                        }
                    }
                }
                [r * gain, gr * gain, bl * gain]
            })
            .collect();
        let mut rgb = g.resolve_rgb(&per_surface, |_| [0.0; 3]);
        rgb.par_iter_mut().zip(direct).for_each(|(o, d)| {
            *o = std::array::from_fn(|ch| (o[ch] + d[ch]).max(0.0));
        });
        let surface = g.index.iter().map(|&s| s != SKY).collect();
        Ok(Image {
            width: g.width,
            height: g.height,
            rgb,
            surface,
        })
    }

    /// Every surface pixel's relighting recipe, for a GPU (or any other) evaluation of
    /// [`Relighter::combine`] against [`BasisImage::relight_vectors`].
    pub fn pixel_records(&self) -> Vec<PixelRecord> {
        let quantized = self.basis.is_quantized();
        self.pixels
            .iter()
            .enumerate()
            .map(|(si, px)| {
                let (vector, residual, gain) = match self.basis.codebook() {
                    Some(cb) if quantized => (
                        cb.indices[si],
                        cb.residual_index(si).unwrap_or(NO_VECTOR),
                        cb.gain(si),
                    ),
                    _ => (si as u32, NO_VECTOR, 1.0),
                };
                let mut r = PixelRecord {
                    vector,
                    residual,
                    residual_entries: [0; 12],
                    gain,
                    terms: self.material_terms[px.material as usize].len() as u32,
                    entries: [0; 12],
                    weights: [0.0; 12],
                    coefs: px.coefs,
                };
                for t in 0..3 {
                    for c in 0..px.count[t] as usize {
                        r.entries[t * 4 + c] = px.corners[t][c].entry;
                        r.weights[t * 4 + c] = px.corners[t][c].weight;
                    }
                }
                r
            })
            .collect()
    }

    /// Under [`Evaluation::Pairs`]: the distinct (codeword, entry) pairs and every surface
    /// pixel's record with [`PixelRecord::entries`] holding pair ids instead of entry ids (the
    /// value of a corner is then `pair_dot[id]`, `W[entry] · V[codeword]` of its pair).
    pub fn pair_records(&self) -> Option<(Vec<[u32; 2]>, Vec<PixelRecord>)> {
        let p = self.pairs.as_ref()?;
        let mut records = self.pixel_records();
        for (si, (r, ids)) in records.iter_mut().zip(&p.ids).enumerate() {
            for (j, e) in r.entries.iter_mut().enumerate() {
                *e = if r.weights[j] != 0.0 { ids[j] } else { 0 };
            }
            if let Some((second, _)) = &p.residual {
                for (j, e) in r.residual_entries.iter_mut().enumerate() {
                    *e = if r.weights[j] != 0.0 {
                        second[si][j]
                    } else {
                        0
                    };
                }
            }
        }
        Some((p.list.iter().map(|&(k, e)| [k, e]).collect(), records))
    }
}

/// The weights of every table entry of a view for one sky and degree ([`Relighter::weight_table`]).
#[derive(Clone, Debug)]
pub struct WeightTable {
    pub degree: usize,
    /// `entries x 3 channels x n (n + 1)`: entry `e`, channel `c` at `(3 e + c) n (n + 1)`,
    /// index `(l-1)(n+1) + m` within.
    pub values: Vec<f32>,
    /// Per entry: its three channels are equal (achromatic sky, grey term).
    pub mono: Vec<bool>,
}

/// [`PixelRecord::residual`] of a pixel without a residual codeword.
pub const NO_VECTOR: u32 = u32::MAX;

/// How one surface pixel is relit: per term `t < terms` and channel `c`, `J_tc = Σ_k
/// weights[4t+k] · gain · (W[entries[4t+k], c] · (V[vector] + V[residual]))` (without the
/// second term when `residual` is [`NO_VECTOR`]), then `rgb_c = max(Σ_t coefs[c][t] J_tc +
/// direct_c, 0)`. Unused corners have weight 0. Under pairwise evaluation `entries` and
/// `residual_entries` hold the pair ids of the first and the residual codeword.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelRecord {
    pub vector: u32,
    /// The residual codeword of a two-stage codebook, or [`NO_VECTOR`].
    pub residual: u32,
    /// Pair ids of the residual codeword's corners (pairwise evaluation with a residual
    /// stage; else 0).
    pub residual_entries: [u32; 12],
    pub gain: f32,
    pub terms: u32,
    pub entries: [u32; 12],
    pub weights: [f32; 12],
    pub coefs: [[f32; 3]; 3],
}

/// The direct sun in one sampling: its light and colour.
#[derive(Clone, Debug)]
pub struct SunColour<'s> {
    pub light: SunLight,
    /// Linear sRGB of the direct normal illuminance (lux per channel).
    pub rgb: [f64; 3],
    /// Spectral irradiance samples (W m^-2 nm^-1).
    pub samples: Vec<f64>,
    pub sampling: &'s Sampling,
    /// Unit vector towards the sun (world frame), computed once: every surface needs it.
    pub direction: DVec3,
}

impl<'s> SunColour<'s> {
    pub fn new(light: SunLight, sampling: &'s Sampling) -> Self {
        let samples = light.samples(sampling);
        Self {
            light,
            rgb: light.rgb(sampling, &samples),
            samples,
            sampling,
            direction: light.sun.direction(),
        }
    }
}

/// `Σ_t coefs[c][t] e_t[c]` for the first `terms` terms.
#[inline]
pub fn mix(coefs: &[[f32; 3]; 3], e: &[[f64; 3]; 3], terms: usize) -> [f64; 3] {
    std::array::from_fn(|c| (0..terms).map(|t| coefs[c][t] as f64 * e[t][c]).sum())
}

/// Direct sun per term and channel at a surface: `rho_t(sun, v) E_vn cos` where one shadow
/// ray from the offset surface point sees the sun, else 0 (METHOD.md section 7).
pub fn sun_terms<'b>(
    tracer: &Tracer,
    offset: f32,
    surf: &Surface,
    frame: &LocalFrame,
    view_world: DVec3,
    terms: impl Iterator<Item = &'b Resolved>,
    sun: &SunColour<'_>,
) -> [[f64; 3]; 3] {
    let out = sun_unshadowed(surf, frame, view_world, terms, sun);
    if out == [[0.0; 3]; 3] || !sees_sun(tracer, offset, surf.pos, surf.normal, sun.direction) {
        return [[0.0; 3]; 3];
    }
    out
}

/// [`sun_terms`] without the shadow ray: 0 only where the sun is down or behind the surface.
pub fn sun_unshadowed<'b>(
    surf: &Surface,
    frame: &LocalFrame,
    view_world: DVec3,
    terms: impl Iterator<Item = &'b Resolved>,
    sun: &SunColour<'_>,
) -> [[f64; 3]; 3] {
    let l = sun.direction;
    let cos = surf.normal.as_dvec3().dot(l);
    if sun.light.sun.altitude <= 0.0 || cos <= 0.0 {
        return [[0.0; 3]; 3];
    }
    sun_local(
        cos,
        frame.to_local(l),
        frame.to_local(view_world),
        terms,
        sun,
    )
}

/// [`sun_unshadowed`] of a surface facing the sun (`cos`, its normal's cosine to it, positive)
/// from the sun's and the view's directions in the surface's frame.
#[inline]
fn sun_local<'b>(
    cos: f64,
    ll: DVec3,
    vl: DVec3,
    terms: impl Iterator<Item = &'b Resolved>,
    sun: &SunColour<'_>,
) -> [[f64; 3]; 3] {
    let mut out = [[0.0; 3]; 3];
    let mut terms = terms.peekable();
    let mut k = 0;
    while let Some(t) = terms.next() {
        // Two grey terms in a row (a glTF material's ends in base colour) share the lobe's
        // geometry ([`Brdf::eval_two`], the same values to the bit).
        if let (Resolved::Grey(a), Some(Resolved::Grey(b))) = (t, terms.peek())
            && k + 1 < out.len()
        {
            let [ra, rb] = Brdf::eval_two(a, b, ll, vl);
            out[k] = sun.rgb.map(|c| ra * c * cos);
            out[k + 1] = sun.rgb.map(|c| rb * c * cos);
            terms.next();
            k += 2;
            continue;
        }
        if k >= out.len() {
            break;
        }
        out[k] = t
            .eval_channels(sun.rgb, &sun.samples, sun.sampling, ll, vl)
            .map(|x| x * cos);
        k += 1;
    }
    out
}

/// Whether the shadow ray from `pos`, offset along `normal`, reaches the sun at `l`.
fn sees_sun(tracer: &Tracer, offset: f32, pos: Vec3, normal: Vec3, l: DVec3) -> bool {
    let origin = Vec3A::from(pos + normal * offset);
    tracer.sees_sky(origin, Vec3A::from(l.as_vec3()))
}

/// The fraction of each surface of `g` that sees the sun at `l` (0 where `facing` is false):
/// one shadow ray from its point, and with anti-aliasing (`g.antialias = k > 1`) on pixels
/// where a neighbour's shadow ray disagrees, `k^2` rays from where the pixel's sub-sample
/// rays meet the surface's plane, so shadow edges are as smooth as geometric ones.
pub fn shadow_fractions(
    g: &GBuffer,
    tracer: &Tracer,
    offset: f32,
    l: DVec3,
    facing: &[bool],
) -> Vec<f32> {
    let mut lit: Vec<f32> = (0..g.surfaces.len())
        .into_par_iter()
        .map(|si| {
            let s = &g.surfaces[si];
            (facing[si] && sees_sun(tracer, offset, s.pos, s.normal, l)) as u8 as f32
        })
        .collect();
    let k = g.antialias;
    if k <= 1 {
        return lit;
    }
    let (w, h) = (g.width, g.height);
    let eye = g.camera.eye.as_vec3();
    let refined: Vec<(usize, f32)> = (0..w * h)
        .into_par_iter()
        .filter_map(|i| {
            let si = g.index[i];
            if si == SKY || !facing[si as usize] {
                return None;
            }
            let (x, y) = (i % w, i / w);
            let me = lit[si as usize];
            let differs = [(0, -1), (-1, 0), (1, 0), (0, 1)].iter().any(|&(dx, dy)| {
                let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                    return false;
                }
                let o = g.index[ny as usize * w + nx as usize];
                o != SKY && facing[o as usize] && lit[o as usize] != me
            });
            if !differs {
                return None;
            }
            let s = &g.surfaces[si as usize];
            let seen = g
                .sub_pixels(i)
                .filter(|&(fx, fy)| {
                    let dir = g.camera.ray_at(fx, fy, w, h).as_vec3();
                    let t = s.normal.dot(s.pos - eye) / s.normal.dot(dir);
                    let p = if t.is_finite() && t > 0.0 {
                        eye + dir * t
                    } else {
                        s.pos
                    };
                    sees_sun(tracer, offset, p, s.normal, l)
                })
                .count();
            Some((si as usize, seen as f32 / (k * k) as f32))
        })
        .collect();
    for (si, f) in refined {
        lit[si] = f;
    }
    lit
}

/// [`multi_dot`] of weight vectors of degree `n` with a basis vector `b` of degree `ns >= n`
/// (row by row when `n < ns`).
fn multi_dot_truncated(ws: &[&[f32]], b: &[f32], n: usize, ns: usize, out: &mut [f32]) {
    if n == ns {
        return multi_dot(ws, b, out);
    }
    let (wn, wsn) = (n + 1, ns + 1);
    out[..ws.len()].fill(0.0);
    let mut row = [0f32; MAX_DOTS];
    for l in 0..n {
        let mut rows: [&[f32]; MAX_DOTS] = [&[]; MAX_DOTS];
        for (r, w) in rows.iter_mut().zip(ws) {
            *r = &w[l * wn..(l + 1) * wn];
        }
        multi_dot(&rows[..ws.len()], &b[l * wsn..l * wsn + wn], &mut row);
        for (o, r) in out.iter_mut().zip(&row[..ws.len()]) {
            *o += r;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn node_jobs_pair_by_place_and_the_rest_stay_single() {
        // Terms 0 and 1 are siblings, 2 is not; entries 0..6 at places p(ei) = ei % 3.
        let layout: Vec<NodeIds> = vec![
            ((0, 0), vec![0, 1, 2]),
            ((0, 1), vec![3, 4]),
            ((0, 2), vec![5]),
            ((1, 1), vec![6]),
        ];
        let sibling = |a: u32, b: u32| a + b == 1;
        let b = pair_node_jobs(&layout, sibling, |ei| ei % 3);
        // 0 (place 0) finds 3 (place 0), 1 (place 1) finds 4 (place 1); 2 has no partner, and
        // entry 6 is on another table.
        assert_eq!(b.pairs, vec![((0, 0, 1), vec![[0, 3], [1, 4]])]);
        assert_eq!(
            b.singles,
            vec![((0, 0), vec![2]), ((0, 2), vec![5]), ((1, 1), vec![6])]
        );
        let total: usize = 2 * b.pairs.iter().map(|p| p.1.len()).sum::<usize>()
            + b.singles.iter().map(|s| s.1.len()).sum::<usize>();
        assert_eq!(total, 7);
    }
}
