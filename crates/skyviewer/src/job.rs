//! Precompute in the background, cached on disk, coarse first and refined after.
//!
//! A view is a scene, a camera and an image size. Opening one starts a [`Job`] on its own
//! thread that runs the [`Stage`]s of [`stages`] in order: a preview (an eighth of the pixels
//! in each direction, N = 4, 8 bands, a 32-step ray march, no anti-aliasing) so a picture
//! appears within a second even on a real model (0.7 s on Sponza), a coarse basis (a quarter, N = 6, 16 bands), then the full one
//! (N = 10, 32 bands, vector-quantized). Each stage's `.skyb` is cached
//! under a key of the scene hash, the camera, the size and the parameters, so reopening a view
//! costs only the file read. A job is cancelled when the user moves on; the precompute stops
//! within one chunk of pixels.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use anyhow::{Context, Result};
use skycore::bounce::BounceParams;
use skycore::io::skyb::BasisFile;
use skycore::pipeline::indirect::ImageParams;
use skycore::pipeline::precompute::{
    Accuracy, BandSampling, LineMethod, PrecomputeParams, VisibilityParams,
};
use skycore::scene::{Camera, Fnv, Scene, Tracer};
use skycore::view::{
    BounceSpec, Progress as ViewProgress, Quantize, View, ViewSpec, precompute_view,
};
use skycore::visibility::MarchParams;
use skycore::vq;

/// Parameters of one precompute.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stage {
    pub width: usize,
    pub height: usize,
    pub degree: usize,
    pub bands: usize,
    /// Visibility accuracy (the coarse stage drafts, the full one is the CLI's default).
    pub accuracy: Accuracy,
    /// Sub-samples a pixel side on edges (the accuracy's, 1 for the preview).
    pub antialias: usize,
    /// Band lines by a 32-step ray march at band centres instead of the accuracy's exact
    /// lines: the preview's, 12x faster on Sponza, missing features narrower than 6°.
    pub march: bool,
    /// Codebook size (gain-shape LBG, the CLI's default metric), or raw vectors.
    pub codebook: Option<usize>,
    /// Bounces prepared (0: none; the bounce patches cost seconds whatever the image size,
    /// so the coarse stage has none).
    pub bounces: usize,
}

/// The preview, coarse and full stages of a `width x height` view with codebook `codebook`,
/// the full one prepared for `bounces` reflections.
pub fn stages(width: usize, height: usize, codebook: Option<usize>, bounces: usize) -> [Stage; 3] {
    [
        Stage {
            width: width.div_ceil(8).max(1),
            height: height.div_ceil(8).max(1),
            degree: 4,
            bands: 8,
            accuracy: Accuracy::Draft,
            antialias: 1,
            march: true,
            codebook: None,
            bounces: 0,
        },
        Stage {
            width: width.div_ceil(4).max(1),
            height: height.div_ceil(4).max(1),
            degree: 6,
            bands: 16,
            accuracy: Accuracy::Draft,
            antialias: Accuracy::Draft.antialias(),
            march: false,
            codebook: None,
            bounces: 0,
        },
        Stage {
            width,
            height,
            degree: 10,
            bands: 32,
            accuracy: Accuracy::Balanced,
            antialias: Accuracy::Balanced.antialias(),
            march: false,
            codebook,
            bounces,
        },
    ]
}

/// Cache file name of a stage of a view.
pub fn cache_name(scene: &Scene, camera: &Camera, stage: &Stage) -> String {
    let mut h = Fnv::new();
    h.u64(scene.hash());
    h.f64s(&camera.to_array());
    for x in [
        stage.width,
        stage.height,
        stage.degree,
        stage.bands,
        stage.codebook.unwrap_or(0),
        stage.accuracy as usize,
        stage.antialias,
        stage.march as usize,
        stage.bounces,
    ] {
        h.u64(x as u64);
    }
    // The settings behind the stage that are not in it.
    h.u64(vq::SCALE_POWER.to_bits() as u64);
    h.u64(vq::RESIDUAL_CODEWORDS as u64);
    h.u64(7); // layout version of this key (7: residual VQ; 6: pixel reuse; 5: anti-aliasing, skyb 5; 4: bounces; 3: shared frame)
    format!("{:016x}.skyb", h.finish())
}

/// Where the viewer caches bases: `$XDG_CACHE_HOME/skylight`, else `~/.cache/skylight`, else
/// the system's temporary directory.
pub fn default_cache_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("XDG_CACHE_HOME").filter(|d| !d.is_empty()) {
        return PathBuf::from(d).join("skylight");
    }
    if let Some(h) = std::env::var_os("HOME").filter(|d| !d.is_empty()) {
        return PathBuf::from(h).join(".cache").join("skylight");
    }
    std::env::temp_dir().join("skylight")
}

/// Computes the basis file of a stage (no cache).
pub fn compute(
    scene: &Scene,
    tracer: &Tracer,
    scene_path: &Path,
    camera: Camera,
    stage: &Stage,
    cancel: Option<&AtomicBool>,
    progress: &(dyn Fn(f32) + Sync),
) -> Result<BasisFile> {
    // The defaults of `skycli precompute` at the stage's accuracy.
    let mut params = PrecomputeParams::new(stage.degree, stage.bands);
    params.visibility = if stage.march {
        VisibilityParams {
            lines: LineMethod::Rays,
            march: MarchParams {
                steps: 32,
                ..MarchParams::default()
            },
            sampling: BandSampling::from_strips(0),
        }
    } else {
        params.reuse = stage.accuracy.reuse();
        stage.accuracy.visibility()
    };
    let spec = ViewSpec {
        scene,
        tracer,
        scene_path,
        north_deg: 0.0,
        camera,
        width: stage.width,
        height: stage.height,
        antialias: stage.antialias,
        normal_tolerance_deg: 0.0,
        params,
        // Small files: the G-buffer is traced again on load.
        codebook: stage.codebook.map(|k| Quantize {
            k,
            residual: vq::default_residual(k),
            power: vq::SCALE_POWER,
            gain_shape: true,
            keep_raw: false,
        }),
        bounces: (stage.bounces > 0).then(|| BounceSpec {
            bounces: stage.bounces,
            params: BounceParams::default(),
            image: ImageParams::default(),
        }),
    };
    // Precompute to 90% of the bar, the codebook the rest.
    let share = if stage.codebook.is_some() { 0.9 } else { 1.0 };
    let (file, _) = precompute_view(
        &spec,
        &|p| match p {
            ViewProgress::Basis { done, total } => {
                progress(share * done as f32 / total.max(1) as f32)
            }
            ViewProgress::Quantize { iteration, max } => {
                progress(share + (1.0 - share) * (iteration as f32 / max.max(1) as f32).min(1.0))
            }
            ViewProgress::Bounces => {}
        },
        cancel,
    )?;
    progress(1.0);
    Ok(file)
}

/// The view of a stage: from the cache when a valid file is there, else computed and cached
/// (a cache that cannot be written is not an error: the view is still returned).
#[allow(clippy::too_many_arguments)]
pub fn load_or_compute(
    cache: Option<&Path>,
    scene: &Arc<Scene>,
    tracer: &Arc<Tracer>,
    scene_path: &Path,
    camera: Camera,
    stage: &Stage,
    cancel: Option<&AtomicBool>,
    progress: &(dyn Fn(f32) + Sync),
) -> Result<(View, bool)> {
    let path = cache.map(|d| d.join(cache_name(scene, &camera, stage)));
    if let Some(p) = path.as_ref().filter(|p| p.is_file()) {
        // A corrupt or stale cache file is recomputed, never trusted (`from_parts` checks the
        // scene hash).
        if let Ok(file) = BasisFile::read(p)
            && file.gbuffer.camera.to_array() == camera.to_array()
            && let Ok(v) = View::from_parts(scene.clone(), tracer.clone(), file, p.clone())
        {
            progress(1.0);
            return Ok((v, true));
        }
    }
    let file = compute(scene, tracer, scene_path, camera, stage, cancel, progress)?;
    let mut cached_at = PathBuf::from(scene_path);
    if let Some(p) = &path {
        let written = std::fs::create_dir_all(p.parent().expect("cache file has a directory"))
            .map_err(anyhow::Error::from)
            .and_then(|()| file.write(p).map_err(anyhow::Error::from));
        if written.is_ok() {
            cached_at = p.clone();
        }
    }
    let v = View::from_parts(scene.clone(), tracer.clone(), file, cached_at)?;
    Ok((v, false))
}

/// What a job reports.
pub enum Event {
    /// Stage `stage` of `of` is ready (`cached`: read from the cache).
    Ready {
        stage: usize,
        of: usize,
        view: Arc<View>,
        cached: bool,
        seconds: f64,
    },
    Failed(String),
}

/// A background precompute of the stages of one view.
pub struct Job {
    /// Number of stages.
    stages: usize,
    cancel: Arc<AtomicBool>,
    /// Stage, fraction of it done, and when it started.
    progress: Arc<Mutex<(usize, f32, std::time::Instant)>>,
    events: Receiver<Event>,
    handle: Option<JoinHandle<()>>,
}

impl Job {
    /// Starts the stages on a new thread; `wake` is called after each event (a repaint).
    pub fn start(
        scene: Arc<Scene>,
        tracer: Arc<Tracer>,
        scene_path: PathBuf,
        camera: Camera,
        stages: Vec<Stage>,
        cache: Option<PathBuf>,
        wake: Arc<dyn Fn() + Send + Sync>,
    ) -> Self {
        let cancel = Arc::new(AtomicBool::new(false));
        let progress = Arc::new(Mutex::new((0usize, 0f32, std::time::Instant::now())));
        let (tx, events): (Sender<Event>, Receiver<Event>) = channel();
        let (c, p) = (cancel.clone(), progress.clone());
        let count = stages.len();
        let handle = std::thread::Builder::new()
            .name("precompute".into())
            .spawn(move || {
                let of = stages.len();
                for (i, stage) in stages.iter().enumerate() {
                    if c.load(Ordering::Relaxed) {
                        return;
                    }
                    let t0 = std::time::Instant::now();
                    if let Ok(mut g) = p.lock() {
                        *g = (i, 0.0, t0);
                    }
                    let report = |f: f32| {
                        if let Ok(mut g) = p.lock() {
                            *g = (i, f, t0);
                        }
                        wake();
                    };
                    let r = load_or_compute(
                        cache.as_deref(),
                        &scene,
                        &tracer,
                        &scene_path,
                        camera,
                        stage,
                        Some(&c),
                        &report,
                    );
                    let event = match r {
                        Ok((view, cached)) => Event::Ready {
                            stage: i,
                            of,
                            view: Arc::new(view),
                            cached,
                            seconds: t0.elapsed().as_secs_f64(),
                        },
                        Err(_) if c.load(Ordering::Relaxed) => return,
                        Err(e) => Event::Failed(format!("{e:#}")),
                    };
                    let failed = matches!(event, Event::Failed(_));
                    if tx.send(event).is_err() || failed {
                        wake();
                        return;
                    }
                    wake();
                }
            })
            .expect("spawn the precompute thread");
        Self {
            stages: count,
            cancel,
            progress,
            events,
            handle: Some(handle),
        }
    }

    /// (stage, fraction done) of the running stage.
    pub fn progress(&self) -> (usize, f32) {
        self.progress.lock().map(|g| (g.0, g.1)).unwrap_or((0, 0.0))
    }

    /// Seconds the current stage still needs, from its pace so far (`None` until 2% of it
    /// is done: a pace from less says little).
    pub fn time_left(&self) -> Option<f64> {
        let (_, f, t0) = *self.progress.lock().ok()?;
        (0.02..1.0)
            .contains(&f)
            .then(|| t0.elapsed().as_secs_f64() * f64::from(1.0 - f) / f64::from(f))
    }

    /// Number of stages the job runs.
    pub fn stages(&self) -> usize {
        self.stages
    }

    /// The next event, if one is waiting.
    pub fn poll(&self) -> Option<Event> {
        self.events.try_recv().ok()
    }

    /// Waits for the next event (tests, the CLI).
    pub fn wait(&self) -> Option<Event> {
        self.events.recv().ok()
    }

    /// Whether the thread has ended.
    pub fn finished(&self) -> bool {
        self.handle.as_ref().is_none_or(|h| h.is_finished())
    }
}

impl Drop for Job {
    fn drop(&mut self) {
        // Stop soon; the thread ends on its own (no join: the UI never waits for it).
        self.cancel.store(true, Ordering::Relaxed);
    }
}

/// Loads a scene and its BVH, naming the file in errors.
pub fn load_scene(path: &Path) -> Result<(Arc<Scene>, Arc<Tracer>)> {
    let scene = Scene::load(path, 0.0)?;
    let tracer = Tracer::new(&scene).with_context(|| format!("scene '{}'", path.display()))?;
    Ok((Arc::new(scene), Arc::new(tracer)))
}
