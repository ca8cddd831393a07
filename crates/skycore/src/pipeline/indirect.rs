//! Interreflection in images: the bounced light of sky and sun at every surface pixel of a
//! view, relit per slider move with live materials ([`crate::bounce`] holds the patches and
//! transfers it shares with the sensors; measurements in `docs/bounce.md`).
//!
//! ## Design ("sparse final gather", patches measured where the view sees them)
//!
//! * **Gather points** (precompute): the surface pixels on a grid every [`ImageParams::stride`]
//!   pixels, plus every pixel whose grid corners all lie on other surfaces (a crease, an
//!   edge, a gap: the corners' plane or normal disagrees with its own). Each casts
//!   [`ImageParams::rays`] stratified cosine rays; the fractions of them hitting each patch
//!   are its row of the gather ([`ImageBounces::gather`]).
//! * **Links** (precompute): every surface pixel interpolates its grid corners bilinearly,
//!   keeping only the corners on its own surface ([`compatible`]), or is a gather point itself.
//! * **Patches** ([`crate::bounce::Patches::build`] around the gather points within twice
//!   their median distance from the eye, at least [`REACH_CELLS`] across that focus), with
//!   their points moved
//!   to where the gather rays hit them and one level further ([`Patches::adopt`]'s
//!   reason: a view sees a patch's exposed part, brighter than its average), then their
//!   transfers traced.
//! * **Per move**: each patch's direct irradiance from the sky bins and the sun (a shadow ray
//!   from each of its points), `K - 1` bounces among the patches, and per gather point
//!   `E = Σ_j g_j rho_j Σ_{k<K} E_k(j)`; a pixel adds `rho_pixel / pi` times its links'
//!   interpolation of `E` to the direct light ([`ImageBounces::radiance`]). `K` counts
//!   reflections before the light reaches the pixel (Radiance's `-ab K+1`); `K = 0` adds
//!   nothing.
//!
//! What this approximates beyond [`crate::bounce`]'s list: the first bounce too goes through
//! the patches (a sensor's first bounce is exact per gather hit; per pixel that would cost a
//! shadow ray per hit and move), and the indirect light is interpolated between gather points
//! on the same surface.

use std::f64::consts::PI;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use glam::Vec3;
use rayon::prelude::*;

use crate::bounce::{
    BounceParams, MAX_BOUNCES, Patches, PathJudge, Rows, bin_luminance, diffuse_albedo,
};
use crate::material::Shading;
use crate::pipeline::gbuffer::{GBuffer, SKY, Surface};
use crate::pipeline::light::Lighting;
use crate::scene::{Scene, Tracer};
use crate::{Error, Result};

/// Patch cells across the focus at the finest level: a wide view of a large scene gets
/// patches `focus / REACH_CELLS` apart when that is coarser than the asked spacing, so the
/// bounce precompute follows what the view resolves, not the size of the model.
pub const REACH_CELLS: f64 = 100.0;

/// Sampling of the gather points of an image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ImageParams {
    /// Pixels between grid gather points (1: every surface pixel gathers).
    pub stride: usize,
    /// Cosine rays per gather point.
    pub rays: usize,
}

impl Default for ImageParams {
    fn default() -> Self {
        Self {
            stride: 4,
            rays: 512,
        }
    }
}

impl ImageParams {
    pub fn check(&self) -> Result<()> {
        if !(1..=64).contains(&self.stride) {
            return Err(Error::Setting(format!(
                "bounce gather stride {} is invalid: 1 .. 64 pixels",
                self.stride
            )));
        }
        if !(16..=1 << 16).contains(&self.rays) {
            return Err(Error::Setting(format!(
                "bounce gather rays {} per point are invalid: 16 .. 65536",
                self.rays
            )));
        }
        Ok(())
    }
}

/// Counts and seconds of an image's bounce precompute.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ImageBounceReport {
    /// Patch spacing used within the reach (metres; the asked one, doubled until the patches
    /// fit [`BounceParams::max_patches`]).
    pub spacing: f64,
    /// Size of the focus (metres): the largest side of the box of the gather points within
    /// twice their median distance from the eye.
    pub reach: f64,
    /// Gather points on the grid, and pixels that gather for themselves.
    pub grid_points: usize,
    pub own_points: usize,
    pub patches: usize,
    /// Seconds: sampling the patches, the gather, adopting points and tracing the transfers.
    pub sample_s: f64,
    pub gather_s: f64,
    pub transfer_s: f64,
}

/// A value kept from one move for the next while its key (the materials, the bounce count)
/// stays the same: a sun move reuses what only the materials decide. A clone starts empty.
struct Kept<K, V>(Mutex<Option<(K, Arc<V>)>>);

impl<K: PartialEq + Clone, V> Kept<K, V> {
    fn get_or(&self, key: &K, make: impl FnOnce() -> V) -> Arc<V> {
        let mut kept = self.0.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((k, v)) = kept.as_ref()
            && k == key
        {
            return v.clone();
        }
        let v = Arc::new(make());
        *kept = Some((key.clone(), v.clone()));
        v
    }
}

impl<K, V> Default for Kept<K, V> {
    fn default() -> Self {
        Self(Mutex::new(None))
    }
}

impl<K, V> Clone for Kept<K, V> {
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl<K, V> std::fmt::Debug for Kept<K, V> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Kept")
    }
}

/// The patches a move needs for a bounce count (within `K - 1` transfers of the gather
/// points) and their diffuse albedo under a set of shadings.
struct PatchAlbedo {
    needed: Vec<bool>,
    albedo: Vec<[f32; 3]>,
}

/// What a view needs to add bounced light to its pixels (module docs).
#[derive(Clone, Debug)]
pub struct ImageBounces {
    pub patches: Patches,
    /// Gather point per row of `gather`: surface index in the G-buffer.
    pub points: Vec<u32>,
    /// Per gather point: the fraction of its rays that hit each patch.
    pub gather: Rows,
    /// Per G-buffer surface: gather points (indices into `points`) and their weights (sum 1).
    pub links: Rows,
    /// Most bounces prepared (a relight may apply fewer).
    pub bounces: usize,
    pub image: ImageParams,
    /// Per patch, the fewest transfers from a patch a gather point sees (`u8::MAX` beyond
    /// [`MAX_BOUNCES`]; derived from the gather and the transfers by
    /// [`ImageBounces::from_parts`]): with `K` bounces only patches within `K - 1` of them carry
    /// light to the pixels, so a move computes the others' light not at all.
    hops: Vec<u8>,
    /// The patches' albedo of the last move's shadings and bounce count.
    patch_albedo: Kept<(Vec<Shading>, usize), PatchAlbedo>,
    /// The G-buffer surfaces' diffuse albedo of the last move's shadings (and surface count).
    surface_albedo: Kept<(Vec<Shading>, usize), Vec<[f32; 3]>>,
}

/// Whether a gather point at surface `b` may stand in for surface `a`: normals within 25°
/// and `a` within 2% of its distance to the eye of `b`'s tangent plane (a crease, an edge or a
/// gap between them fails one of the two).
pub fn compatible(a: &Surface, b: &Surface, eye: Vec3) -> bool {
    let depth = (a.pos - eye).length();
    a.normal.dot(b.normal) > 0.906 && b.normal.dot(a.pos - b.pos).abs() <= 0.02 * depth
}

/// Gather points and links of a G-buffer (module docs): the points (surface indices), how
/// many are on the grid, and the links per surface.
fn links(g: &GBuffer, stride: usize) -> (Vec<u32>, usize, Rows) {
    let eye = g.camera.eye.as_vec3();
    let (w, h) = (g.width, g.height);
    // Grid coordinates of a node along an axis of `len` pixels: multiples of the stride and
    // the last pixel.
    let nodes = |len: usize| -> Vec<usize> {
        let mut v: Vec<usize> = (0..len).step_by(stride).collect();
        if *v.last().expect("a side is at least 1") != len - 1 {
            v.push(len - 1);
        }
        v
    };
    let (nx, ny) = (nodes(w), nodes(h));
    let mut points: Vec<u32> = Vec::new();
    // Gather point of each grid node (u32::MAX: the node shows the sky).
    let mut node_point = vec![u32::MAX; nx.len() * ny.len()];
    for (j, &y) in ny.iter().enumerate() {
        for (i, &x) in nx.iter().enumerate() {
            let s = g.index[y * w + x];
            if s != SKY {
                node_point[j * nx.len() + i] = points.len() as u32;
                points.push(s);
            }
        }
    }
    let grid_points = points.len();
    let mut rows: Vec<Vec<(u32, f32)>> = vec![Vec::new(); g.surfaces.len()];
    let mut own: Vec<u32> = Vec::new();
    for y in 0..h {
        let j0 = (y / stride).min(ny.len() - 1);
        let j1 = (j0 + 1).min(ny.len() - 1);
        for x in 0..w {
            let s = g.index[y * w + x];
            if s == SKY {
                continue;
            }
            let i0 = (x / stride).min(nx.len() - 1);
            let i1 = (i0 + 1).min(nx.len() - 1);
            let fx = if i1 == i0 {
                0.0
            } else {
                (x - nx[i0]) as f32 / (nx[i1] - nx[i0]) as f32
            };
            let fy = if j1 == j0 {
                0.0
            } else {
                (y - ny[j0]) as f32 / (ny[j1] - ny[j0]) as f32
            };
            let a = &g.surfaces[s as usize];
            let mut row: Vec<(u32, f32)> = Vec::with_capacity(4);
            for (i, j, wt) in [
                (i0, j0, (1.0 - fx) * (1.0 - fy)),
                (i1, j0, fx * (1.0 - fy)),
                (i0, j1, (1.0 - fx) * fy),
                (i1, j1, fx * fy),
            ] {
                let p = node_point[j * nx.len() + i];
                if p == u32::MAX || !compatible(a, &g.surfaces[points[p as usize] as usize], eye) {
                    continue;
                }
                // A corner at zero bilinear weight still counts when it is the only one.
                let wt = wt.max(1e-4);
                match row.iter_mut().find(|r| r.0 == p) {
                    Some(r) => r.1 += wt,
                    None => row.push((p, wt)),
                }
            }
            let total: f32 = row.iter().map(|r| r.1).sum();
            if total > 0.0 {
                for r in &mut row {
                    r.1 /= total;
                }
            } else {
                own.push(s);
            }
            rows[s as usize] = row;
        }
    }
    // The edges' further surfaces (after the centres', each in one edge) borrow the links of
    // a compatible centre surface in the 3 x 3 pixels around (one exists across most edges),
    // else get a gather point. The centres' own surfaces were linked above.
    let centres = g.centre_surfaces();
    for e in &g.edges {
        for &(s, _) in &e.parts {
            if (s as usize) < centres {
                continue;
            }
            let a = &g.surfaces[s as usize];
            let near = g.around(e.pixel as usize).map(|i| g.index[i]).find(|&c| {
                c != SKY
                    && !rows[c as usize].is_empty()
                    && compatible(a, &g.surfaces[c as usize], eye)
            });
            match near {
                Some(c) => rows[s as usize] = rows[c as usize].clone(),
                None => own.push(s),
            }
        }
    }
    for s in own {
        rows[s as usize] = vec![(points.len() as u32, 1.0)];
        points.push(s);
    }
    (points, grid_points, Rows::from_rows(rows))
}

impl ImageBounces {
    /// The bounce precompute of a view for up to `bounces` reflections (module docs).
    pub fn new(
        scene: &Scene,
        tracer: &Tracer,
        g: &GBuffer,
        params: BounceParams,
        image: ImageParams,
        bounces: usize,
    ) -> Result<(Self, ImageBounceReport)> {
        image.check()?;
        if !(1..=MAX_BOUNCES).contains(&bounces) {
            return Err(Error::Setting(format!(
                "bounces {bounces} is invalid for a bounce precompute: 1 .. {MAX_BOUNCES}"
            )));
        }
        if g.surfaces.is_empty() {
            return Err(Error::Empty(
                "the view shows no surface: nothing to bounce light onto".into(),
            ));
        }
        let t = Instant::now();
        let (points, grid_points, links) = links(g, image.stride);
        // Patches finest around what the view sees (the gather points within twice their
        // median distance from the eye: a far horizon does not widen the focus), coarser
        // beyond; the spacing at least the focus's size over REACH_CELLS, and doubled until
        // the patches fit the budget.
        let eye = g.camera.eye.as_vec3();
        let at: Vec<Vec3> = points.iter().map(|&s| g.surfaces[s as usize].pos).collect();
        let mut distances: Vec<f32> = at.iter().map(|p| (*p - eye).length()).collect();
        distances.sort_by(f32::total_cmp);
        let near = 2.0 * distances[distances.len() / 2];
        let focus: Vec<Vec3> = at
            .iter()
            .copied()
            .filter(|p| (*p - eye).length() <= near)
            .collect();
        let (lo, hi) = focus.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        let reach = (hi - lo).max_element() as f64;
        let mut params = params;
        params.spacing = params.spacing.max(reach / REACH_CELLS);
        let mut patches = loop {
            match Patches::build(scene, tracer, &focus, params, false) {
                Ok(p) => break p,
                Err(e) if params.spacing < 1e3 && e.to_string().contains("larger spacing") => {
                    params.spacing *= 2.0;
                }
                Err(e) => return Err(e),
            }
        };
        let sample_s = t.elapsed().as_secs_f64();

        let t = Instant::now();
        let origins: Vec<(Vec3, Vec3)> = points
            .iter()
            .map(|&s| {
                let f = &g.surfaces[s as usize];
                (f.pos, f.normal)
            })
            .collect();
        let (gather, seen) = patches.gather_rows(tracer, &origins, image.rays, 4);
        let gather_s = t.elapsed().as_secs_f64();

        let t = Instant::now();
        let taken = patches.adopt(seen);
        patches.adopt_second(tracer, &taken, 64);
        patches.trace_transfers(tracer);
        let transfer_s = t.elapsed().as_secs_f64();
        let report = ImageBounceReport {
            spacing: patches.params.spacing,
            reach,
            grid_points,
            own_points: points.len() - grid_points,
            patches: patches.patches.len(),
            sample_s,
            gather_s,
            transfer_s,
        };
        let out = Self::from_parts(patches, points, gather, links, bounces, image)?;
        Ok((out, report))
    }

    /// The bounce data from its parts (a precompute's, or a file's), checked to fit together,
    /// with [`ImageBounces::hops`] derived: a breadth-first walk of the transfers backwards
    /// from the patches the gather points see.
    pub fn from_parts(
        patches: Patches,
        points: Vec<u32>,
        gather: Rows,
        links: Rows,
        bounces: usize,
        image: ImageParams,
    ) -> Result<Self> {
        let mut out = Self {
            patches,
            points,
            gather,
            links,
            bounces,
            image,
            hops: Vec::new(),
            patch_albedo: Kept::default(),
            surface_albedo: Kept::default(),
        };
        out.check_sizes()?;
        let n = out.patches.patches.len();
        let mut hops = vec![u8::MAX; n];
        let mut frontier: Vec<usize> = Vec::new();
        for &j in &out.gather.col {
            if hops[j as usize] != 0 {
                hops[j as usize] = 0;
                frontier.push(j as usize);
            }
        }
        // Patch i takes light from patch j when j is in i's transfer row: walk the rows of
        // the patches reached so far.
        for level in 1..=MAX_BOUNCES as u8 {
            let mut next = Vec::new();
            for &i in &frontier {
                for (j, _) in out.patches.transfer.row(i) {
                    if hops[j] == u8::MAX {
                        hops[j] = level;
                        next.push(j);
                    }
                }
            }
            frontier = next;
        }
        out.hops = hops;
        Ok(out)
    }

    /// Per patch, the fewest transfers from a patch a gather point sees.
    pub fn hops(&self) -> &[u8] {
        &self.hops
    }

    /// Checks that the parts fit each other (sizes and indices in range).
    fn check_sizes(&self) -> Result<()> {
        let n = self.patches.patches.len();
        let surfaces = self.links.rows();
        let fits = self.gather.rows() == self.points.len()
            && self.gather.is_consistent()
            && self.links.is_consistent()
            && self.points.iter().all(|&s| (s as usize) < surfaces)
            && self
                .links
                .col
                .iter()
                .all(|&p| (p as usize) < self.points.len())
            && self.gather.col.iter().all(|&j| (j as usize) < n)
            && self.patches.fits();
        if !fits {
            return Err(Error::Mismatch(format!(
                "the bounce data ({surfaces} linked surfaces, {} gather points, {n} patches) is inconsistent",
                self.points.len(),
            )));
        }
        Ok(())
    }

    /// Indirect irradiance (lux, linear sRGB) of every G-buffer surface after `bounces`
    /// reflections (at most [`ImageBounces::bounces`]) under `lighting`, with `shadings[i]`
    /// the shading of scene material `i`.
    pub fn irradiance(
        &self,
        tracer: &Tracer,
        lighting: &Lighting,
        shadings: &[Shading],
        bounces: usize,
    ) -> Result<Vec<[f32; 3]>> {
        if bounces > self.bounces {
            return Err(Error::Mismatch(format!(
                "--bounces {bounces} is more than the {} the precompute prepared",
                self.bounces
            )));
        }
        let surfaces = self.links.rows();
        if bounces == 0 {
            return Ok(vec![[0.0; 3]; surfaces]);
        }
        let kept = self.patch_albedo.get_or(&(shadings.to_vec(), bounces), || {
            let needed: Vec<bool> = self.hops.iter().map(|&h| (h as usize) < bounces).collect();
            let albedo = self.patches.albedo_where(shadings, Some(&needed));
            PatchAlbedo { needed, albedo }
        });
        let (needed, albedo) = (&kept.needed, &kept.albedo);
        let bins = bin_luminance(&lighting.sky, &lighting.sampling);
        let sun = lighting.sun.as_ref().filter(|s| s.sun.altitude > 0.0);
        let direct = self.patches.direct_where(tracer, &bins, sun, Some(needed));
        // E_k only where it still reaches the pixels.
        let (total, _) = self
            .patches
            .irradiance_within(&direct, albedo, bounces, Some(&self.hops));
        let exitance: Vec<[f32; 3]> = total
            .par_iter()
            .zip(albedo)
            .map(|(e, a)| [e[0] * a[0], e[1] * a[1], e[2] * a[2]])
            .collect();
        // Per gather point its rows' exitance, per surface its links' gather points.
        Ok(self.links.apply(&self.gather.apply(&exitance)))
    }

    /// The bounced light as radiance (cd/m^2, linear sRGB) per image pixel of `g`: each
    /// surface's diffuse albedo under `shadings` over pi times its indirect irradiance
    /// ([`ImageBounces::irradiance`]); 0 where the sky shows.
    pub fn radiance(
        &self,
        g: &GBuffer,
        tracer: &Tracer,
        lighting: &Lighting,
        shadings: &[Shading],
        bounces: usize,
    ) -> Result<Vec<[f32; 3]>> {
        let e = self.irradiance(tracer, lighting, shadings, bounces)?;
        let rho = self
            .surface_albedo
            .get_or(&(shadings.to_vec(), g.surfaces.len()), || {
                g.surfaces
                    .par_iter()
                    .map(|surf| {
                        shadings
                            .get(surf.material as usize)
                            .map_or([0.0; 3], |sh| diffuse_albedo(sh, surf.base))
                    })
                    .collect()
            });
        let per_surface: Vec<[f32; 3]> = rho
            .par_iter()
            .zip(&e)
            .map(|(rho, e)| std::array::from_fn(|c| rho[c] * e[c] / PI as f32))
            .collect();
        Ok(g.resolve_rgb(&per_surface, |_| [0.0; 3]))
    }

    /// Bytes held: patches and transfers, gather rows, links.
    pub fn bytes(&self) -> usize {
        self.patches.bytes() + self.gather.bytes() + self.links.bytes() + 4 * self.points.len()
    }
}

/// Equal when everything a relight uses is equal (the precompute's patch lookup, which a file
/// does not keep, is left out).
impl PartialEq for ImageBounces {
    fn eq(&self, o: &Self) -> bool {
        let (a, b) = (&self.patches, &o.patches);
        a.patches == b.patches
            && a.transfer == b.transfer
            && a.sky == b.sky
            && (0..a.patches.len()).all(|i| a.is_open(i) == b.is_open(i))
            && a.offset() == b.offset()
            && a.params == b.params
            && self.points == o.points
            && self.gather == o.gather
            && self.links == o.links
            && self.bounces == o.bounces
            && self.image == o.image
    }
}

/// The brute-force bounced light of every pixel of `g` (cd/m^2, linear sRGB): per surface,
/// [`PathJudge::rgb`] with `paths` paths (seed: the surface index) times its diffuse albedo
/// over pi. Also returns each surface's relative standard error (of its indirect
/// luminance; 0 where it is black). `progress(done, total)` as rows finish.
#[allow(clippy::too_many_arguments)]
pub fn path_traced_image(
    scene: &Scene,
    tracer: &Tracer,
    g: &GBuffer,
    shadings: &[Shading],
    lighting: &Lighting,
    bounces: usize,
    paths: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<(Vec<[f32; 3]>, Vec<f64>)> {
    if bounces > MAX_BOUNCES || !(1..=1 << 24).contains(&paths) {
        return Err(Error::Setting(format!(
            "{bounces} bounces with {paths} paths a pixel are invalid: 0 .. {MAX_BOUNCES} bounces, 1 .. 16M paths"
        )));
    }
    let sun = lighting.sun.as_ref().filter(|s| s.sun.altitude > 0.0);
    let done = std::sync::atomic::AtomicUsize::new(0);
    let judge = PathJudge {
        scene,
        tracer,
        shadings,
        sampling: &lighting.sampling,
        bounces,
        paths,
    };
    let per: Vec<([f32; 3], f64)> = g
        .surfaces
        .par_iter()
        .enumerate()
        .map(|(i, surf)| {
            let (e, se) = judge.rgb((surf.pos, surf.normal), &lighting.sky, sun, i as u64);
            let rho = shadings
                .get(surf.material as usize)
                .map_or([0.0; 3], |sh| diffuse_albedo(sh, surf.base));
            let y = crate::bounce::luminance(e.map(|v| v as f32));
            let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            if d.is_multiple_of(1024) || d == g.surfaces.len() {
                progress(d, g.surfaces.len());
            }
            (
                std::array::from_fn(|c| (rho[c] as f64 * e[c] / PI) as f32),
                if y > 0.0 { se / y } else { 0.0 },
            )
        })
        .collect();
    let radiance: Vec<[f32; 3]> = per.iter().map(|p| p.0).collect();
    let radiance = g.resolve_rgb(&radiance, |_| [0.0; 3]);
    Ok((radiance, per.into_iter().map(|p| p.1).collect()))
}

/// Adds `extra` to `light` pixel by pixel (both per image pixel).
pub fn add(light: &mut [[f32; 3]], extra: &[[f32; 3]]) {
    for (l, e) in light.iter_mut().zip(extra) {
        for c in 0..3 {
            l[c] += e[c];
        }
    }
}
