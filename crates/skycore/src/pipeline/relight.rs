//! Relighting a precomputed view: sky light as `Σ w · B` per pixel through a lazily filled
//! weight table, plus direct sun with one shadow ray per pixel (METHOD.md sections 4 and 7).
//!
//! ## The weight table
//!
//! Weights depend on the normal, the view direction (for glossy terms), the sky and the BRDF
//! term ([`super::shading`]), not on the pixel. A [`Relighter`] is built once per view: it
//! finds the distinct normals (planar architecture has a handful), and for every pixel the
//! table cells its view falls in. Keys are `(normal, term, view cell)`; the view grid lives in
//! the normal's local frame, regular in `(theta_v, phi_v)` with the term's step
//! ([`super::shading::Shading::view_step`]), and a pixel interpolates its four corner entries
//! bilinearly. View-independent terms (Lambert) have one entry per normal. Only the cells the
//! image uses exist; [`Relighter::relight`] fills them for the current sky, sharing the sky
//! grid of each normal between its entries, then does the per-pixel dot products.

use std::collections::HashMap;
use std::f64::consts::{FRAC_PI_2, PI, TAU};
use std::sync::Arc;
use std::time::Instant;

use glam::{DVec3, Vec3A};
use rayon::prelude::*;

use super::gbuffer::{GBuffer, SKY, Surface};
use super::precompute::BasisImage;
use super::shading::{Resolved, Shading, Term};
use crate::frame::LocalFrame;
use crate::scene::Tracer;
use crate::sky::Sky;
use crate::spectrum::Sampling;
use crate::sun::SunLight;
use crate::weights::{ColourGrid, compute_colour, quadrature};
use crate::{Error, Result};

/// Largest view polar angle a table corner uses (radians): grazing views are clamped here,
/// where Cook–Torrance's `1 / (n·v)` stays finite.
const MAX_VIEW_THETA: f64 = 89.5 * PI / 180.0;

/// What lights the scene for one image.
#[derive(Clone, Debug)]
pub struct Lighting {
    pub sky: Sky,
    /// `None`: no direct sun (overcast skies, `--no-sun`).
    pub sun: Option<SunLight>,
    /// Degree n used (at most the basis's N).
    pub degree: usize,
    /// Wavelengths of the spectral terms and skies (a physical sky's own).
    pub sampling: Arc<Sampling>,
}

impl Lighting {
    /// Lighting with the sky's own sampling, or the default one.
    pub fn new(sky: Sky, sun: Option<SunLight>, degree: usize) -> Self {
        let sampling = sky.sampling().cloned().unwrap_or_else(default_sampling);
        Self {
            sky,
            sun,
            degree,
            sampling,
        }
    }
}

/// The default [`Sampling`], shared.
pub fn default_sampling() -> Arc<Sampling> {
    super::light::sampling(Default::default()).expect("the default sampling exists")
}

/// A linear image: linear sRGB in cd/m^2 (photometric: the luminance of a pixel is `Y =
/// 0.2126 R + 0.7152 G + 0.0722 B`, [`crate::spectrum`]), and a mask of the pixels that show
/// a surface (the others show the sky).
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<[f32; 3]>,
    pub surface: Vec<bool>,
}

impl Image {
    /// Luminance of pixel `i` (cd/m^2).
    pub fn luminance(&self, i: usize) -> f32 {
        let [r, g, b] = self.rgb[i];
        0.2126 * r + 0.7152 * g + 0.0722 * b
    }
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
    frame: u32,
    term: u32,
    /// View direction of the entry, local frame.
    view: DVec3,
}

#[derive(Clone, Copy, Debug, Default)]
struct Corner {
    entry: u32,
    weight: f32,
}

#[derive(Clone, Copy, Debug)]
struct PixelSetup {
    frame: u32,
    material: u32,
    /// Corners per term of the material (first `count` used).
    corners: [[Corner; 4]; 3],
    count: [u8; 3],
    coefs: [[f32; 3]; 3],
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
    frames: Vec<LocalFrame>,
    entries: Vec<Entry>,
    pixels: Vec<PixelSetup>,
    /// Distinct (codeword, entry) pairs, when relighting from a codebook that way.
    pairs: Option<Pairs>,
    /// Weight grid M for every entry (`None`: [`quadrature`]'s default for the degree).
    grid: Option<usize>,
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
    list: Vec<(u32, u32)>,
    /// `[term * 4 + corner]` per surface.
    ids: Vec<[u32; 12]>,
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
        Self::with_view_step(gbuffer, basis, tracer, offset, shadings, 1.0)
    }

    /// [`Relighter::new`] with the view grid of glossy terms `scale` times as coarse as
    /// [`Shading::view_step`] (the trade-off benchmark's weight-table resolution; 0.1..10).
    pub fn with_view_step(
        gbuffer: &'a GBuffer,
        basis: &'a BasisImage,
        tracer: &'a Tracer,
        offset: f32,
        shadings: &[Shading],
        scale: f64,
    ) -> Result<Self> {
        if !(scale.is_finite() && (0.1..=10.0).contains(&scale)) {
            return Err(Error::Input(format!(
                "view-step scale {scale} is invalid: between 0.1 and 10"
            )));
        }
        if basis.surfaces() != gbuffer.surfaces.len() {
            return Err(Error::Input(format!(
                "basis has {} vectors for {} surfaces",
                basis.surfaces(),
                gbuffer.surfaces.len()
            )));
        }
        let mut terms: Vec<Term> = Vec::new();
        let mut steps: Vec<Option<f64>> = Vec::new();
        let mut material_terms = Vec::with_capacity(shadings.len());
        for s in shadings {
            let mut ids = Vec::new();
            let step = s.view_step()?.map(|x| (x * scale).min(FRAC_PI_2));
            for t in s.terms()? {
                let id = match terms.iter().position(|x| *x == t) {
                    Some(i) => i,
                    None => {
                        let view = t.reference()?.depends_on_view();
                        steps.push(step.filter(|_| view));
                        terms.push(t);
                        terms.len() - 1
                    }
                };
                ids.push(id as u32);
            }
            material_terms.push(ids);
        }

        let mut frames = Vec::new();
        let mut frame_ids: HashMap<[i64; 6], u32> = HashMap::new();
        let mut entries = Vec::new();
        let mut entry_ids: HashMap<(u32, u32, u32, u32), u32> = HashMap::new();
        let mut pixels = Vec::with_capacity(gbuffer.surfaces.len());
        for s in &gbuffer.surfaces {
            let m = s.material as usize;
            let Some(tids) = material_terms.get(m) else {
                return Err(Error::Input(format!(
                    "surface material {m} has no shading ({} given)",
                    shadings.len()
                )));
            };
            let own = LocalFrame::new(s.normal.as_dvec3())?;
            // Normals of one planar face agree to f32 rounding: the first frame seen serves all.
            let key = own.key();
            let f = match frame_ids.get(&key) {
                Some(&f) => f,
                None => {
                    frames.push(own);
                    frame_ids.insert(key, frames.len() as u32 - 1);
                    frames.len() as u32 - 1
                }
            };
            let frame = frames[f as usize];
            let v = frame.to_local(gbuffer.view(s));
            let mut px = PixelSetup {
                frame: f,
                material: s.material,
                corners: [[Corner::default(); 4]; 3],
                count: [0; 3],
                coefs: shadings[m].coefs(s.base),
            };
            for (k, &t) in tids.iter().enumerate() {
                let mut add = |it: u32, ip: u32, view: DVec3| -> u32 {
                    *entry_ids.entry((f, t, it, ip)).or_insert_with(|| {
                        entries.push(Entry {
                            frame: f,
                            term: t,
                            view,
                        });
                        entries.len() as u32 - 1
                    })
                };
                match steps[t as usize] {
                    None => {
                        px.corners[k][0] = Corner {
                            entry: add(0, 0, DVec3::Z),
                            weight: 1.0,
                        };
                        px.count[k] = 1;
                    }
                    Some(step) => {
                        let nt = (FRAC_PI_2 / step).ceil().max(1.0) as u32;
                        let np = (TAU / step).ceil().max(3.0) as u32;
                        let (dt, dp) = (FRAC_PI_2 / nt as f64, TAU / np as f64);
                        let theta = v.z.clamp(-1.0, 1.0).acos().min(FRAC_PI_2);
                        let phi = v.y.atan2(v.x).rem_euclid(TAU);
                        let ti = ((theta / dt).floor() as u32).min(nt - 1);
                        let pi = ((phi / dp).floor() as u32).min(np - 1);
                        let ft = (theta / dt - ti as f64).clamp(0.0, 1.0);
                        let fp = (phi / dp - pi as f64).clamp(0.0, 1.0);
                        let dir = |it: u32, ip: u32| {
                            let th = (it as f64 * dt).min(MAX_VIEW_THETA);
                            let ph = ip as f64 * dp;
                            DVec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos())
                        };
                        let mut c = [Corner::default(); 4];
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
                            c[j] = Corner {
                                entry: add(it, ip, dir(it, ip)),
                                weight: w as f32,
                            };
                        }
                        px.corners[k] = c;
                        px.count[k] = 4;
                    }
                }
            }
            pixels.push(px);
        }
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
            pairs: None,
            grid: None,
        };
        if basis.data.is_empty() {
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

    /// Dot products a per-pixel relight does (pixels x terms x corners).
    fn references(&self) -> usize {
        self.pixels
            .iter()
            .map(|p| p.count.iter().map(|&c| c as usize).sum::<usize>())
            .sum()
    }

    /// Chooses the evaluation; [`Evaluation::Pairs`] needs a codebook-only basis.
    pub fn set_evaluation(&mut self, e: Evaluation) -> Result<()> {
        match e {
            Evaluation::PerPixel => self.pairs = None,
            Evaluation::Pairs => {
                let Some(cb) = self
                    .basis
                    .codebook
                    .as_ref()
                    .filter(|_| self.basis.data.is_empty())
                else {
                    return Err(Error::Input(
                        "pairwise relighting needs a basis held as a codebook only".into(),
                    ));
                };
                let mut map: HashMap<(u32, u32), u32> = HashMap::new();
                let mut list = Vec::new();
                let ids = self
                    .pixels
                    .iter()
                    .enumerate()
                    .map(|(si, px)| {
                        let k = cb.indices[si];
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
                self.pairs = Some(Pairs { list, ids });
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

    /// Distinct normals of the view.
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
            return Err(Error::Input(format!(
                "degree n = {n} is invalid: the basis was computed to N = {ns}, use 1..={ns}"
            )));
        }
        let sky = &lighting.sky;
        let sampling = &*lighting.sampling;
        if let Some(own) = sky.sampling()
            && **own != *sampling
        {
            return Err(Error::Input(format!(
                "the sky was built for spectral sampling {} but the lighting uses {}",
                own.mode, sampling.mode
            )));
        }
        let resolved: Vec<Resolved> = self
            .terms
            .iter()
            .map(|t| t.resolve(sampling))
            .collect::<Result<_>>()?;
        let quads: Vec<_> = resolved
            .iter()
            .map(|t| quadrature(n, t.reference(), self.grid))
            .collect::<Result<_>>()?;

        // Entries grouped by (normal, M): one sky grid per group, built and dropped in turn.
        let mut order: Vec<u32> = (0..self.entries.len() as u32).collect();
        let key = |e: u32| {
            let e = &self.entries[e as usize];
            (e.frame, quads[e.term as usize].m)
        };
        order.sort_by_key(|&e| key(e));
        let groups: Vec<&[u32]> = order.chunk_by(|&a, &b| key(a) == key(b)).collect();
        let nn = n * n;
        type Computed = (u32, [Vec<f64>; 3], bool);
        let per_group: Vec<Vec<Computed>> = groups
            .par_iter()
            .map(|ids| {
                let (f, m) = key(ids[0]);
                let spectral = ids
                    .iter()
                    .any(|&e| !resolved[self.entries[e as usize].term as usize].is_grey());
                let grid = ColourGrid::new(self.frames[f as usize], sky, sampling, m, spectral);
                ids.par_iter()
                    .map(|&e| {
                        let entry = &self.entries[e as usize];
                        let t = entry.term as usize;
                        compute_colour(&grid, sky, sampling, &resolved[t], entry.view, n, quads[t])
                            .map(|(w, mono)| (e, w, mono))
                    })
                    .collect::<Result<Vec<_>>>()
            })
            .collect::<Result<_>>()?;
        let mut values = vec![0f32; self.entries.len() * 3 * nn];
        let mut mono = vec![false; self.entries.len()];
        for (e, w, is_mono) in per_group.into_iter().flatten() {
            let e = e as usize;
            mono[e] = is_mono;
            for (c, wc) in w.iter().enumerate() {
                let out = &mut values[(e * 3 + c) * nn..(e * 3 + c + 1) * nn];
                for (o, x) in out.iter_mut().zip(wc) {
                    *o = *x as f32;
                }
            }
        }
        Ok(WeightTable {
            degree: n,
            values,
            mono,
        })
    }

    /// Light that does not go through the basis, per image pixel, in linear sRGB: the sky
    /// where the sky shows, and at surfaces the direct sun (one shadow ray) mixed by the
    /// pixel's colour coefficients; 0 in shadow or without a sun.
    pub fn direct(&self, lighting: &Lighting) -> Result<Vec<[f32; 3]>> {
        let g = self.gbuffer;
        let sky = &lighting.sky;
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
        let mut out = vec![[0f32; 3]; g.width * g.height];
        out.par_chunks_mut(g.width)
            .enumerate()
            .for_each(|(y, row)| {
                for (x, o) in row.iter_mut().enumerate() {
                    let i = y * g.width + x;
                    let si = g.index[i];
                    if si == SKY {
                        *o = sky.rgb(g.ray(i), sampling).map(|v| v as f32);
                        continue;
                    }
                    let Some(s) = &sun else { continue };
                    let si = si as usize;
                    let px = &self.pixels[si];
                    let surf = &g.surfaces[si];
                    let frame = &self.frames[px.frame as usize];
                    let tids = &self.material_terms[px.material as usize];
                    let terms = tids.iter().map(|&t| &resolved[t as usize]);
                    let e = sun_terms(
                        self.tracer,
                        self.offset,
                        surf,
                        frame,
                        g.view(surf),
                        terms,
                        s,
                    );
                    *o = mix(&px.coefs, &e, tids.len()).map(|v| v as f32);
                }
            });
        Ok(out)
    }

    /// The image from a weight table and the direct light: per surface pixel, term and
    /// channel `J_tc = Σ_corners c · gain · (w_c · B)`, then `rgb_c = max(Σ_t coef_ct J_tc +
    /// direct_c, 0)`.
    pub fn combine(&self, table: &WeightTable, direct: &[[f32; 3]]) -> Result<Image> {
        let g = self.gbuffer;
        let (n, ns) = (table.degree, self.basis.degree);
        if n == 0
            || n > ns
            || table.values.len() != self.entries.len() * 3 * n * n
            || table.mono.len() != self.entries.len()
        {
            return Err(Error::Input(format!(
                "weight table of degree {n} with {} values does not fit this view ({} entries, 3 channels, N = {ns})",
                table.values.len(),
                self.entries.len()
            )));
        }
        if direct.len() != g.width * g.height {
            return Err(Error::Input(format!(
                "direct light has {} pixels for a {}x{} view",
                direct.len(),
                g.width,
                g.height
            )));
        }
        let nn = n * n;
        let weights = |e: u32, c: usize| {
            let i = e as usize * 3 + c;
            &table.values[i * nn..(i + 1) * nn]
        };
        let dots = |e: u32, b: &[f32]| -> [f32; 3] {
            let d0 = dot_truncated(weights(e, 0), b, n, ns);
            if table.mono[e as usize] {
                [d0; 3]
            } else {
                [
                    d0,
                    dot_truncated(weights(e, 1), b, n, ns),
                    dot_truncated(weights(e, 2), b, n, ns),
                ]
            }
        };
        // Under pairwise evaluation, one product per distinct (codeword, entry) pair first.
        let pair_dots: Option<Vec<[f32; 3]>> = self.pairs.as_ref().map(|p| {
            let cb = self
                .basis
                .codebook
                .as_ref()
                .expect("pairs come with a codebook");
            p.list
                .par_iter()
                .map(|&(k, e)| dots(e, cb.codeword(k as usize)))
                .collect()
        });
        let mut rgb = vec![[0f32; 3]; g.width * g.height];
        let mut surface = vec![false; g.width * g.height];
        rgb.par_chunks_mut(g.width)
            .zip(surface.par_chunks_mut(g.width))
            .enumerate()
            .for_each(|(y, (row, mask))| {
                for x in 0..g.width {
                    let i = y * g.width + x;
                    let si = g.index[i];
                    if si == SKY {
                        row[x] = direct[i];
                        continue;
                    }
                    mask[x] = true;
                    let si = si as usize;
                    let px = &self.pixels[si];
                    let (b, gain) = self.basis.vector_gain(si);
                    let terms = self.material_terms[px.material as usize].len();
                    let mut j = [[0f32; 3]; 3];
                    for (k, jk) in j.iter_mut().enumerate().take(terms) {
                        for (ci, c) in px.corners[k][..px.count[k] as usize].iter().enumerate() {
                            if c.weight != 0.0 {
                                let d = match (&pair_dots, &self.pairs) {
                                    (Some(d), Some(p)) => d[p.ids[si][k * 4 + ci] as usize],
                                    _ => dots(c.entry, b),
                                };
                                for ch in 0..3 {
                                    jk[ch] += c.weight * gain * d[ch];
                                }
                            }
                        }
                    }
                    row[x] = std::array::from_fn(|ch| {
                        let v: f32 = (0..terms).map(|t| px.coefs[ch][t] * j[t][ch]).sum();
                        (v + direct[i][ch]).max(0.0)
                    });
                }
            });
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
        let quantized = self.basis.data.is_empty();
        self.pixels
            .iter()
            .enumerate()
            .map(|(si, px)| {
                let (vector, gain) = match &self.basis.codebook {
                    Some(cb) if quantized => (cb.indices[si], cb.gain(si)),
                    _ => (si as u32, 1.0),
                };
                let mut r = PixelRecord {
                    vector,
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
        for (r, ids) in records.iter_mut().zip(&p.ids) {
            for (j, e) in r.entries.iter_mut().enumerate() {
                *e = if r.weights[j] != 0.0 { ids[j] } else { 0 };
            }
        }
        Some((p.list.iter().map(|&(k, e)| [k, e]).collect(), records))
    }
}

/// The weights of every table entry of a view for one sky and degree ([`Relighter::weight_table`]).
#[derive(Clone, Debug)]
pub struct WeightTable {
    pub degree: usize,
    /// `entries x 3 channels x n^2`: entry `e`, channel `c` at `(3 e + c) n^2`, index
    /// `(l-1) n + (m-1)` within.
    pub values: Vec<f32>,
    /// Per entry: its three channels are equal (achromatic sky, grey term).
    pub mono: Vec<bool>,
}

/// How one surface pixel is relit: per term `t < terms` and channel `c`, `J_tc = Σ_k
/// weights[4t+k] · gain · (W[entries[4t+k], c] · V[vector])`, then `rgb_c = max(Σ_t
/// coefs[c][t] J_tc + direct_c, 0)`. Unused corners have weight 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelRecord {
    pub vector: u32,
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
}

impl<'s> SunColour<'s> {
    pub fn new(light: SunLight, sampling: &'s Sampling) -> Self {
        let samples = light.samples(sampling);
        Self {
            light,
            rgb: light.rgb(sampling, &samples),
            samples,
            sampling,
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
    let mut out = [[0.0; 3]; 3];
    let l = sun.light.sun.direction();
    let cos = surf.normal.as_dvec3().dot(l);
    if sun.light.sun.altitude <= 0.0 || cos <= 0.0 {
        return out;
    }
    let origin = Vec3A::from(surf.pos + surf.normal * offset);
    if !tracer.sees_sky(origin, Vec3A::from(l.as_vec3())) {
        return out;
    }
    let (ll, vl) = (frame.to_local(l), frame.to_local(view_world));
    for (o, t) in out.iter_mut().zip(terms) {
        *o = t
            .channels(sun.rgb, &sun.samples, sun.sampling, |b| b.eval(ll, vl))
            .map(|x| x * cos);
    }
    out
}

/// `Σ_{l,m <= n} w_lm b_lm` with `w` of degree `n` and `b` of degree `ns >= n`.
#[inline]
fn dot_truncated(w: &[f32], b: &[f32], n: usize, ns: usize) -> f32 {
    if n == ns {
        return dot(w, b);
    }
    (0..n)
        .map(|l| dot(&w[l * n..(l + 1) * n], &b[l * ns..l * ns + n]))
        .sum()
}

/// f32 dot product in eight independent lanes (vectorises).
#[inline]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let tail: f32 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    acc.iter().sum::<f32>() + tail
}
