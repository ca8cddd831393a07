//! A stored view ready to relight: a basis file, its scene and the scene's BVH, checked to
//! belong together (shared by `skycli render` and the viewer).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use crate::bounce::BounceParams;
use crate::image::Image;
use crate::io::skyb::BasisFile;
use crate::material::Shading;
use crate::pipeline::gbuffer::GBuffer;
use crate::pipeline::indirect::{ImageBounceReport, ImageBounces, ImageParams};
use crate::pipeline::light::Lighting;
use crate::pipeline::lobes::LobeCache;
use crate::pipeline::precompute::{PrecomputeParams, precompute_cancellable};
use crate::pipeline::relight::{LobeMode, Relighter};
use crate::scene::{Camera, Scene, Tracer};
use crate::vq::LbgReport;
use crate::{Error, Result};

/// Which basis representation a view relights from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Representation {
    /// The codebook when the file holds one, else the raw vectors.
    Stored,
    /// The raw vectors (an error when the file holds only a codebook).
    Unquantized,
}

/// Seconds of the stages of [`View::relight`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RelightTimings {
    /// Sky grids and weight entries, and how many entries.
    pub weights: f64,
    pub entries: usize,
    /// Direct sun (shadow rays) and sky pixels.
    pub direct: f64,
    /// The bounces (patch sun rays, bounces, gather and links).
    pub indirect: f64,
    /// Per-pixel dot products.
    pub pixels: f64,
    pub total: f64,
}

/// What to precompute for one view ([`precompute_view`]).
#[derive(Clone)]
pub struct ViewSpec<'a> {
    pub scene: &'a Scene,
    pub tracer: &'a Tracer,
    /// Where the scene was read from (recorded in the file).
    pub scene_path: &'a Path,
    /// The model's north, as it was loaded (recorded in the file).
    pub north_deg: f64,
    pub camera: Camera,
    pub width: usize,
    pub height: usize,
    /// Sub-samples per pixel side on edges (1: none; [`GBuffer::trace_antialiased`],
    /// [`crate::pipeline::precompute::Accuracy::antialias`]).
    pub antialias: usize,
    /// Normals snapped to a grid of this spacing (degrees; 0 leaves them).
    pub normal_tolerance_deg: f64,
    pub params: PrecomputeParams,
    /// Vector-quantize the basis into this codebook (the raw vectors then dropped, and the
    /// G-buffer left out of the file: it is traced again on load).
    pub codebook: Option<Quantize>,
    /// Prepare interreflection for up to this many bounces
    /// ([`crate::pipeline::indirect::ImageBounces`]).
    pub bounces: Option<BounceSpec>,
}

/// The bounce precompute of a view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BounceSpec {
    /// Most reflections prepared (1 .. [`crate::bounce::MAX_BOUNCES`]).
    pub bounces: usize,
    pub params: BounceParams,
    pub image: ImageParams,
}

/// How a view's basis is quantized ([`crate::pipeline::precompute::BasisImage::quantize`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quantize {
    /// Codewords of the first stage.
    pub k: usize,
    /// Codewords of the residual stage ([`crate::vq::residual_stage`]; 0: none).
    pub residual: usize,
    /// Exponent of [`crate::vq::luminance_scale`].
    pub power: f32,
    pub gain_shape: bool,
    /// Keep the raw vectors beside the codebook (and the G-buffer in the file).
    pub keep_raw: bool,
}

/// Where a precompute is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Progress {
    /// Surface pixels done of all.
    Basis { done: usize, total: usize },
    /// LBG iteration of at most `max`.
    Quantize { iteration: usize, max: usize },
    /// The bounce precompute started (it reports no finer progress).
    Bounces,
}

/// What a precompute measured.
#[derive(Clone, Debug)]
pub struct PrecomputeReport {
    /// Loading done, G-buffer traced and normals snapped (seconds).
    pub setup: f64,
    /// Visibility and basis (seconds).
    pub basis: f64,
    /// Quantization, when asked for.
    pub quantize: Option<QuantizeReport>,
    /// The bounce precompute, when asked for.
    pub bounces: Option<ImageBounceReport>,
    /// Surface pixels.
    pub surfaces: usize,
}

/// What a quantization measured.
#[derive(Clone, Debug)]
pub struct QuantizeReport {
    pub seconds: f64,
    pub lbg: LbgReport,
    /// Mean squared vector error and the mean squared vector norm (the raw vectors' energy).
    pub distortion: f64,
    pub energy: f64,
    /// Codewords made (the first stage's, then the residual stage's: 0 without one) and
    /// bytes stored.
    pub codewords: usize,
    pub residual_codewords: usize,
    pub bytes: usize,
}

/// The one sequence every front end runs to precompute a view: G-buffer, normal snapping,
/// visibility and basis, the basis file, and an optional codebook. `progress` is called as
/// pixels and LBG iterations finish; `cancel` stops it between chunks with
/// [`Error::Cancelled`].
pub fn precompute_view(
    spec: &ViewSpec<'_>,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: Option<&AtomicBool>,
) -> Result<(BasisFile, PrecomputeReport)> {
    let t0 = Instant::now();
    spec.params.check(spec.width * spec.height)?;
    let mut g = GBuffer::trace_antialiased(
        spec.scene,
        spec.tracer,
        spec.camera,
        spec.width,
        spec.height,
        spec.antialias,
    )?;
    g.snap_normals(spec.normal_tolerance_deg.to_radians())?;
    let setup = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let offset = spec.scene.ray_offset();
    let basis = precompute_cancellable(
        spec.tracer,
        &g,
        offset,
        spec.params,
        &|done, total| progress(Progress::Basis { done, total }),
        cancel,
    )?;
    let basis_s = t1.elapsed().as_secs_f64();
    let surfaces = g.surfaces.len();
    let bounced = match spec.bounces {
        None => None,
        Some(b) => {
            if cancel.is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed)) {
                return Err(Error::Cancelled);
            }
            progress(Progress::Bounces);
            Some(ImageBounces::new(
                spec.scene,
                spec.tracer,
                &g,
                b.params,
                b.image,
                b.bounces,
            )?)
        }
    };
    let mut file = BasisFile::new(
        spec.scene,
        spec.scene_path,
        spec.north_deg,
        spec.normal_tolerance_deg,
        offset,
        g,
        basis,
    );
    let bounce_report = bounced.as_ref().map(|b| b.1);
    file.bounces = bounced.map(|b| b.0);
    let quantize = match spec.codebook {
        None => None,
        Some(q) => {
            let t2 = Instant::now();
            let stages = 1 + (q.residual > 0) as usize;
            let max = crate::vq::LbgParams::new(q.k).max_iterations * stages;
            let (cb, lbg) =
                file.basis
                    .quantize(q.k, q.residual, q.power, q.gain_shape, &|it, _| {
                        progress(Progress::Quantize { iteration: it, max })
                    })?;
            let raw = file.basis.raw().expect("quantized from raw vectors");
            let distortion = crate::vq::distortion(raw, &cb);
            let energy = raw.iter().map(|&x| (x as f64) * (x as f64)).sum::<f64>()
                / file.basis.surfaces().max(1) as f64;
            let (codewords, bytes) = (cb.first_len(), cb.bytes());
            let residual_codewords = cb.len() - cb.first_len();
            file.basis.set_codebook(cb, q.keep_raw)?;
            if !q.keep_raw {
                file.store_gbuffer = false;
            }
            Some(QuantizeReport {
                seconds: t2.elapsed().as_secs_f64(),
                lbg,
                distortion,
                energy,
                codewords,
                residual_codewords,
                bytes,
            })
        }
    };
    Ok((
        file,
        PrecomputeReport {
            setup,
            basis: basis_s,
            quantize,
            surfaces,
            bounces: bounce_report,
        },
    ))
}

/// A basis file with its scene.
pub struct View {
    pub scene: Arc<Scene>,
    pub tracer: Arc<Tracer>,
    pub file: BasisFile,
    /// Where the basis was read from.
    pub path: PathBuf,
    /// Sampled lobes traced by this view's relighters, kept for the next ones (a material
    /// change elsewhere does not trace them again).
    pub lobes: Arc<LobeCache>,
}

impl View {
    /// Reads `basis` and its scene (`scene`, or the path recorded in the file), checks the
    /// scene hash, and traces the G-buffer again when the file left it out.
    pub fn open(basis: &Path, scene: Option<&Path>, repr: Representation) -> Result<Self> {
        let mut file = BasisFile::read(basis)?;
        match repr {
            Representation::Unquantized => {
                if file.basis.keep_raw_only().is_err() {
                    return Err(Error::Mismatch(format!(
                        "basis file '{}' holds only a codebook (quantize with --keep-raw to keep both)",
                        basis.display()
                    )));
                }
            }
            Representation::Stored => file.basis.keep_codebook_only(),
        }
        let scene_path = scene
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from(&file.scene_path));
        let scene = Scene::load(&scene_path, file.north_deg)?;
        let tracer = Tracer::new(&scene)?;
        Self::from_parts(Arc::new(scene), Arc::new(tracer), file, basis.to_path_buf())
    }

    /// A view from a scene and a basis file made for it (re-tracing a left-out G-buffer).
    pub fn from_parts(
        scene: Arc<Scene>,
        tracer: Arc<Tracer>,
        mut file: BasisFile,
        path: PathBuf,
    ) -> Result<Self> {
        if scene.hash() != file.scene_hash {
            return Err(Error::Mismatch(format!(
                "basis file '{}' was computed for another scene than '{}' (scene hash differs): precompute it again",
                path.display(),
                scene.source
            )));
        }
        if !file.has_gbuffer() {
            let g = &file.gbuffer;
            let mut fresh = GBuffer::trace_antialiased(
                &scene,
                &tracer,
                g.camera,
                g.width,
                g.height,
                g.antialias,
            )?;
            fresh.snap_normals(file.normal_tolerance_deg.to_radians())?;
            file.attach_gbuffer(fresh)?;
        }
        Ok(Self {
            scene,
            tracer,
            file,
            path,
            lobes: Arc::default(),
        })
    }

    /// A relighter of this view with `shadings[i]` for scene material `i`.
    pub fn relighter(&self, shadings: &[Shading]) -> Result<Relighter<'_>> {
        self.relighter_scaled(shadings, 1.0)
    }

    /// [`View::relighter`] with glossy entries grouped on a lattice `scale` times the default
    /// ([`Relighter::with_lobes`]).
    pub fn relighter_scaled(&self, shadings: &[Shading], scale: f64) -> Result<Relighter<'_>> {
        self.relighter_with(shadings, scale, LobeMode::Sampled)
    }

    /// [`View::relighter_scaled`] with narrow lobes integrated as `lobes` says
    /// ([`Relighter::with_lobes`]).
    pub fn relighter_with(
        &self,
        shadings: &[Shading],
        scale: f64,
        lobes: LobeMode,
    ) -> Result<Relighter<'_>> {
        let mut r = Relighter::with_lobes(
            &self.file.gbuffer,
            &self.file.basis,
            &self.tracer,
            self.file.offset,
            shadings,
            scale,
            lobes,
        )?;
        r.set_lobe_cache(self.lobes.clone());
        Ok(r)
    }

    /// Reflections the file prepared (0: none).
    pub fn bounces_prepared(&self) -> usize {
        self.file.bounces.as_ref().map_or(0, |b| b.bounces)
    }

    /// The bounce count to apply: `asked` (default: all prepared), checked against what the
    /// file prepared.
    pub fn bounces(&self, asked: Option<usize>) -> Result<usize> {
        let have = self.bounces_prepared();
        match asked {
            None => Ok(have),
            Some(k) if k <= have => Ok(k),
            Some(k) => Err(Error::Mismatch(format!(
                "--bounces {k} is more than the basis file '{}' prepared ({have}): precompute it with --bounces {k}",
                self.path.display()
            ))),
        }
    }

    /// The bounced light of every pixel (cd/m^2, linear sRGB) after `bounces` reflections,
    /// `None` for none.
    pub fn indirect(
        &self,
        lighting: &Lighting,
        shadings: &[Shading],
        bounces: usize,
    ) -> Result<Option<Vec<[f32; 3]>>> {
        if bounces == 0 {
            return Ok(None);
        }
        let b = self.file.bounces.as_ref().ok_or_else(|| {
            Error::Mismatch(format!(
                "the basis file '{}' prepared no bounces: precompute it with --bounces K",
                self.path.display()
            ))
        })?;
        b.radiance(
            &self.file.gbuffer,
            &self.tracer,
            lighting,
            shadings,
            bounces,
        )
        .map(Some)
    }

    /// One relight with `bounces` reflections added, timed by stage.
    pub fn relight(
        &self,
        relighter: &Relighter<'_>,
        lighting: &Lighting,
        shadings: &[Shading],
        bounces: usize,
    ) -> Result<(Image, RelightTimings)> {
        let t0 = Instant::now();
        let table = relighter.weight_table(lighting)?;
        let weights = t0.elapsed().as_secs_f64();
        let t = Instant::now();
        let mut light = relighter.direct(lighting)?;
        let direct = t.elapsed().as_secs_f64();
        let t = Instant::now();
        if let Some(extra) = self.indirect(lighting, shadings, bounces)? {
            crate::pipeline::indirect::add(&mut light, &extra);
        }
        let indirect = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let image = relighter.combine(&table, &light)?;
        relighter.recycle(table);
        let pixels = t.elapsed().as_secs_f64();
        Ok((
            image,
            RelightTimings {
                weights,
                entries: relighter.entries(),
                direct,
                indirect,
                pixels,
                total: t0.elapsed().as_secs_f64(),
            },
        ))
    }

    /// The shadings the scene's materials ask for.
    pub fn scene_shadings(&self) -> Vec<Shading> {
        self.scene
            .materials
            .iter()
            .map(Shading::from_material)
            .collect()
    }
}
