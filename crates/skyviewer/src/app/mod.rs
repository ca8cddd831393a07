//! The egui user interface: the relit view in the middle, the controls on the left, stage
//! progress and timings on top.
//!
//! Frame flow: a control changes [`Settings`] → the [`Worker`] computes the weight table and
//! the direct sun on the CPU → [`GpuView::relight`] runs the compute shaders into the texture
//! egui shows (or, without a usable adapter, the worker combines the image on the CPU and the
//! UI uploads it). Display-only changes (exposure, false colour) skip the worker. Dragging the
//! picture orbits (left button) or pans (right button) the camera, the wheel dollies; letting
//! go starts a new background precompute, coarse first, while the old picture stays up.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use glam::DVec3;
use skycore::display::{FalseColor, LEGEND_HEIGHT, color_at, tick_label};
use skycore::image::Image;
use skycore::io::image::tone_mapped;
use skycore::material::{ALUMINIUM_SLOPE, Shading};
use skycore::pipeline::gbuffer::SKY;
use skycore::scene::{Camera, Scene, Tracer};
use skycore::sky::SkyModel;
use skycore::solar::{Place, sun_at};
use skycore::view::{Representation, View};

use crate::gpu::{DisplayMode, GpuView};
use crate::job::{self, Event, Job};
use crate::settings::{Exposure, Presentation as Shown, Settings};
use crate::worker::{Frame, Request, Worker};

mod clock;
mod orbit;
mod panels;
pub mod study;

pub use clock::{Clock, Weather};
use orbit::Orbit;
use panels::*;

/// How the viewer starts.
#[derive(Clone, Debug)]
pub struct Options {
    /// A scene (`.glb`, `.gltf`) or a basis (`.skyb`); `None`: nothing open.
    pub input: Option<PathBuf>,
    pub width: usize,
    pub height: usize,
    /// Codebook size of the full stage (`None`: raw vectors).
    pub codebook: Option<usize>,
    /// Basis cache directory (`None`: no cache).
    pub cache: Option<PathBuf>,
    /// Relight on the CPU even when a GPU adapter is there.
    pub cpu_only: bool,
    /// Once the final stage shows, save a screenshot of the window here (PNG) and quit.
    pub screenshot: Option<PathBuf>,
    /// A weather file to open with the scene.
    pub epw: Option<PathBuf>,
    /// Reflections the full stage prepares (0: none; the slider offers up to this).
    pub bounces: usize,
}

impl Options {
    /// The defaults for `input`: 512x420, 10,000 codewords, the user's cache directory.
    pub fn new(input: Option<PathBuf>) -> Self {
        Self {
            input,
            width: 512,
            height: 420,
            codebook: Some(10_000),
            cache: Some(job::default_cache_dir()),
            cpu_only: false,
            screenshot: None,
            epw: None,
            bounces: crate::settings::MAX_VIEW_BOUNCES,
        }
    }
}

/// The scene a view is made of.
struct Source {
    scene: Arc<Scene>,
    tracer: Arc<Tracer>,
    path: PathBuf,
}

struct GpuState {
    render_state: egui_wgpu::RenderState,
    view: GpuView,
    texture: egui::TextureId,
}

/// Timings and sizes of the last frame (milliseconds, bytes).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameStats {
    pub setup_ms: f64,
    pub weights_ms: f64,
    pub direct_ms: f64,
    /// The bounces, and how many were applied.
    pub indirect_ms: f64,
    pub bounces: usize,
    /// GPU relight + display passes, upload to finish.
    pub gpu_ms: f64,
    /// CPU combine (CPU path).
    pub combine_ms: f64,
    /// Request to new pixels.
    pub frame_ms: f64,
    pub entries: usize,
    pub normals: usize,
    pub gpu_bytes: u64,
    pub basis_bytes: u64,
    /// Surfaces whose narrow lobes are still drafts (the worker traces them in full).
    pub lobes_pending: usize,
}

/// What the viewer is doing (for the status line and tests).
#[derive(Clone, Debug, PartialEq)]
pub enum Status {
    Idle,
    Precomputing {
        stage: usize,
        of: usize,
        done: f32,
        /// Seconds the stage still needs at its pace so far ([`crate::job::Job::time_left`]).
        left: Option<f64>,
    },
    /// Showing stage `stage` of `of`.
    Ready {
        stage: usize,
        of: usize,
    },
}

/// The relight loop: the open view's worker and the request in flight.
#[derive(Default)]
struct Frames {
    worker: Option<Worker>,
    /// The settings last sent to the worker.
    sent: Option<Settings>,
    /// When the request in flight was sent (`None`: the worker is idle).
    in_flight: Option<Instant>,
    next_id: u64,
}

/// Where pictures are made: eframe's wgpu device and the compute passes on it, or the CPU's
/// texture.
#[derive(Default)]
struct Screen {
    render_state: Option<egui_wgpu::RenderState>,
    gpu: Option<GpuState>,
    /// Why the CPU relights (no adapter, limits), if it does.
    gpu_note: Option<String>,
    cpu_texture: Option<egui::TextureHandle>,
}

/// The viewer.
pub struct App {
    opts: Options,
    source: Option<Source>,
    orbit: Option<Orbit>,
    camera_name: String,
    job: Option<Job>,
    stage: Option<(usize, usize)>,
    view: Option<Arc<View>>,
    frames: Frames,
    screen: Screen,
    pub settings: Settings,
    image: Option<Image>,
    shown: Option<Shown>,
    pub stats: FrameStats,
    pub clock: Clock,
    /// A weather file, once one is open (`--epw`, or an `.epw` in the open field).
    pub weather: Option<Weather>,
    export_path: String,
    open_path: String,
    message: Option<String>,
    error: Option<String>,
    dragging: bool,
    /// Screen rectangle of the picture last drawn.
    picture_rect: Option<egui::Rect>,
    false_range: (f64, f64),
    wake: Arc<dyn Fn() + Send + Sync>,
    /// 0: no screenshot asked yet, 1: asked, 2: saved, 3: failed.
    screenshot_state: Arc<std::sync::atomic::AtomicU8>,
}

impl App {
    /// The app for eframe: uses eframe's wgpu device for the compute shaders.
    pub fn new(cc: &eframe::CreationContext<'_>, opts: Options) -> Self {
        let ctx = cc.egui_ctx.clone();
        let mut app = Self::headless(opts, Arc::new(move || ctx.request_repaint()));
        app.screen.render_state = if app.opts.cpu_only {
            app.screen.gpu_note = Some("CPU relighting (--cpu)".into());
            None
        } else {
            match cc.wgpu_render_state.clone() {
                Some(rs) => Some(rs),
                None => {
                    app.screen.gpu_note = Some("no wgpu device: CPU relighting".into());
                    None
                }
            }
        };
        if let Some(p) = app.opts.input.clone() {
            app.open(&p);
        }
        if let Some(p) = app.opts.epw.clone() {
            app.open(&p);
        }
        app
    }

    /// The app without a window (no GPU until [`App::new`] gives one); `wake` requests a repaint.
    pub fn headless(opts: Options, wake: Arc<dyn Fn() + Send + Sync>) -> Self {
        let open_path = opts
            .input
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_default();
        Self {
            opts,
            source: None,
            orbit: None,
            camera_name: String::new(),
            job: None,
            stage: None,
            view: None,
            frames: Frames::default(),
            screen: Screen::default(),
            settings: Settings::for_materials(0, 10),
            image: None,
            shown: None,
            stats: FrameStats::default(),
            clock: Clock::default(),
            weather: None,
            export_path: "skylight-export.png".into(),
            open_path,
            message: None,
            error: None,
            dragging: false,
            picture_rect: None,
            false_range: (100.0, 100_000.0),
            wake,
            screenshot_state: Arc::new(std::sync::atomic::AtomicU8::new(0)),
        }
    }

    /// Opens a scene or a basis file; errors go to the error dialog.
    pub fn open(&mut self, path: &Path) {
        if let Err(e) = self.try_open(path) {
            self.error = Some(format!("{e:#}"));
        }
    }

    fn try_open(&mut self, path: &Path) -> Result<()> {
        if !path.is_file() {
            bail!("'{}': no such file", path.display());
        }
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .unwrap_or_default();
        match ext.as_str() {
            "epw" => {
                self.weather = Some(Weather::open(path)?);
                self.clock.enabled = false;
                self.message = Some(format!("weather file {}", path.display()));
                return Ok(());
            }
            "skyb" => {
                let view = View::open(path, None, Representation::Stored)?;
                let source = Source {
                    scene: view.scene.clone(),
                    tracer: view.tracer.clone(),
                    path: PathBuf::from(&view.file.scene_path),
                };
                self.job = None;
                self.orbit = Some(Orbit::from_camera(&view.file.gbuffer.camera, &source.scene));
                self.camera_name = "stored view".into();
                self.settings = Settings::new(&source.scene, view.file.basis.degree);
                self.source = Some(source);
                self.set_view(Arc::new(view), (0, 1));
            }
            "glb" | "gltf" => {
                let (scene, tracer) = job::load_scene(path)?;
                let (name, camera) = initial_camera(&scene)?;
                self.settings = Settings::new(&scene, 10);
                self.orbit = Some(Orbit::from_camera(&camera, &scene));
                self.camera_name = name;
                self.source = Some(Source {
                    scene,
                    tracer,
                    path: path.to_path_buf(),
                });
                self.view = None;
                self.frames.worker = None;
                self.drop_gpu_view();
                self.image = None;
                self.start_job(camera);
            }
            _ => bail!(
                "'{}': not a scene or basis file (expected .glb, .gltf or .skyb)",
                path.display()
            ),
        }
        self.open_path = path.display().to_string();
        Ok(())
    }

    fn start_job(&mut self, camera: Camera) {
        let Some(src) = &self.source else { return };
        let stages = job::stages(
            self.opts.width,
            self.opts.height,
            self.opts.codebook,
            self.opts.bounces,
        );
        self.job = Some(Job::start(
            src.scene.clone(),
            src.tracer.clone(),
            src.path.clone(),
            camera,
            stages.to_vec(),
            self.opts.cache.clone(),
            self.wake.clone(),
        ));
    }

    fn set_view(&mut self, view: Arc<View>, stage: (usize, usize)) {
        let n = view.file.basis.degree;
        self.settings.degree = self.settings.degree.clamp(1, n);
        if self.stage.is_none_or(|(s, _)| s < stage.0) || stage.0 == 0 {
            // A refined basis allows its full degree.
            self.settings.degree = n;
        }
        if self.settings.materials.len() != view.scene.materials.len() {
            self.settings.materials = vec![None; view.scene.materials.len()];
        }
        self.frames.worker = Some(Worker::start(view.clone(), self.wake.clone()));
        self.drop_gpu_view();
        self.view = Some(view);
        self.stage = Some(stage);
        self.frames.sent = None;
        self.frames.in_flight = None;
    }

    /// Frees the GPU view and its egui texture.
    fn drop_gpu_view(&mut self) {
        if let Some(g) = self.screen.gpu.take() {
            g.render_state.renderer.write().free_texture(&g.texture);
        }
    }

    /// What the viewer is doing.
    pub fn status(&self) -> Status {
        if let Some(j) = &self.job
            && !j.finished()
        {
            let (stage, done) = j.progress();
            return Status::Precomputing {
                stage,
                of: j.stages(),
                done,
                left: j.time_left(),
            };
        }
        match self.stage {
            Some((stage, of)) if self.image.is_some() || self.screen.gpu.is_some() => {
                Status::Ready { stage, of }
            }
            _ => Status::Idle,
        }
    }

    /// Whether the picture shows the current settings on the final stage.
    pub fn settled(&self) -> bool {
        matches!(self.status(), Status::Ready { stage, of } if stage + 1 == of)
            && self.current()
            && self.stats.lobes_pending == 0
    }

    /// Whether the picture shows the current settings, on whichever stage is up.
    pub fn current(&self) -> bool {
        (self.image.is_some() || self.screen.gpu.is_some())
            && self.frames.in_flight.is_none()
            && self.frames.sent.as_ref() == Some(&self.settings)
            && self.shown == Some(self.settings.view)
    }

    /// The last relit image (linear cd/m^2), as the GPU or the CPU made it.
    pub fn image(&self) -> Option<&Image> {
        self.image.as_ref()
    }

    /// The view shown.
    pub fn view(&self) -> Option<&Arc<View>> {
        self.view.as_ref()
    }

    /// The error the dialog shows, if any.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    /// Whether frames are relit on the GPU.
    pub fn on_gpu(&self) -> bool {
        self.screen.gpu.is_some()
    }

    /// Screen rectangle of the picture last drawn (points).
    pub fn picture_rect(&self) -> Option<egui::Rect> {
        self.picture_rect
    }

    /// Receives finished stages and frames, and sends the next request.
    fn pump(&mut self, ctx: &egui::Context) {
        let mut ready = None;
        if let Some(j) = &self.job {
            while let Some(e) = j.poll() {
                match e {
                    Event::Ready {
                        stage,
                        of,
                        view,
                        cached,
                        seconds,
                    } => {
                        self.message = Some(format!(
                            "stage {}/{of}: {}x{}, N = {} {} in {seconds:.1} s",
                            stage + 1,
                            view.file.gbuffer.width,
                            view.file.gbuffer.height,
                            view.file.basis.degree,
                            if cached {
                                "read from the cache"
                            } else {
                                "precomputed"
                            },
                        ));
                        ready = Some((view, (stage, of)));
                    }
                    Event::Failed(e) => self.error = Some(format!("precompute failed: {e}")),
                }
            }
        }
        if let Some((v, s)) = ready {
            self.set_view(v, s);
        }

        let frame = self.frames.worker.as_ref().and_then(Worker::poll);
        if let Some(f) = frame {
            match f {
                Ok(f) => self.take_frame(ctx, f),
                Err(e) => {
                    self.frames.in_flight = None;
                    self.error = Some(format!("{e:#}"));
                }
            }
        }

        if self.frames.in_flight.is_none()
            && self.frames.sent.as_ref() != Some(&self.settings)
            && let Some(w) = &self.frames.worker
        {
            let cpu = self.screen.render_state.is_none() || self.screen.gpu_note.is_some();
            w.request(Request {
                id: self.frames.next_id,
                settings: self.settings.clone(),
                cpu_image: cpu,
            });
            self.frames.next_id += 1;
            self.frames.sent = Some(self.settings.clone());
            self.frames.in_flight = Some(Instant::now());
        } else if self.frames.in_flight.is_none()
            && self.shown != Some(self.settings.view)
            && self.frames.sent.as_ref().is_some_and(|s| {
                let mut a = s.clone();
                a.view = self.settings.view;
                a == self.settings
            })
        {
            // Only the display changed.
            self.redisplay(ctx);
        }
    }

    fn take_frame(&mut self, ctx: &egui::Context, f: Frame) {
        // A frame of an older request (the worker refining drafted lobes while a newer one
        // was on its way; never a material change's first, which carries the recipe): only its
        // table goes back.
        if f.id + 1 < self.frames.next_id && f.recipe.is_none() {
            if let Some(w) = &self.frames.worker {
                w.recycle(f.table);
            }
            return;
        }
        let started = self.frames.in_flight.take();
        self.stats.lobes_pending = f.lobes_pending;
        self.stats.setup_ms = f.setup_s * 1e3;
        self.stats.weights_ms = f.weights_s * 1e3;
        self.stats.direct_ms = f.direct_s * 1e3;
        self.stats.indirect_ms = f.indirect_s * 1e3;
        self.stats.bounces = f.bounces;
        self.stats.entries = f.entries;
        self.stats.normals = f.normals;
        let Some(view) = self.view.clone() else {
            return;
        };
        self.stats.basis_bytes = view.file.basis.relight_vectors().len() as u64 * 4
            + view
                .file
                .basis
                .codebook()
                .map_or(0, |c| c.indices.len() as u64 * 4);
        match f.image {
            Some(img) => {
                self.stats.combine_ms = f.combine_s * 1e3;
                self.stats.gpu_ms = 0.0;
                self.image = Some(img);
                self.redisplay(ctx);
            }
            None => {
                if let Err(e) = self.gpu_frame(&view, &f) {
                    // Fall back to the CPU for this view and say why.
                    self.drop_gpu_view();
                    self.screen.gpu_note = Some(format!("{e:#}"));
                    self.frames.sent = None;
                }
            }
        }
        self.shown = Some(f.settings.view);
        if let Some(t) = started {
            self.stats.frame_ms = t.elapsed().as_secs_f64() * 1e3;
        }
        if let Some(w) = &self.frames.worker {
            w.recycle(f.table);
        }
    }

    fn gpu_frame(&mut self, view: &View, f: &Frame) -> Result<()> {
        let rs = self.screen.render_state.clone().context("no wgpu device")?;
        match self.screen.gpu.as_mut() {
            Some(g) => {
                if let Some(r) = &f.recipe {
                    g.view.set_recipe(r)?;
                }
            }
            None => {
                let recipe = f
                    .recipe
                    .as_ref()
                    .context("first frame of a view has its pixel records")?;
                let gv = GpuView::new(
                    rs.device.clone(),
                    rs.queue.clone(),
                    &view.file.gbuffer,
                    &view.file.basis,
                    recipe,
                )?;
                let texture = rs.renderer.write().register_native_texture(
                    &rs.device,
                    gv.texture_view(),
                    wgpu::FilterMode::Linear,
                );
                self.screen.gpu = Some(GpuState {
                    render_state: rs,
                    view: gv,
                    texture,
                });
            }
        }
        let g = self.screen.gpu.as_mut().expect("set above");
        // A first pass with a fixed exposure; the automatic modes need the image back.
        let mode = match f.settings.view {
            Shown::Picture(Exposure::Ev100(ev)) => DisplayMode::Tone { ev100: ev },
            Shown::FalseColor(Some(s)) => DisplayMode::FalseColor(s),
            _ => DisplayMode::Tone { ev100: 12.0 },
        };
        self.stats.gpu_ms = g.view.relight(&f.table, &f.direct, mode)? * 1e3;
        self.stats.gpu_bytes = g.view.bytes().total();
        self.stats.combine_ms = 0.0;
        let linear = g.view.read_linear()?;
        let (w, h) = g.view.size();
        self.image = Some(Image {
            width: w as usize,
            height: h as usize,
            rgb: linear.iter().map(|p| [p[0], p[1], p[2]]).collect(),
            surface: linear.iter().map(|p| p[3] > 0.5).collect(),
        });
        if !matches!(
            f.settings.view,
            Shown::Picture(Exposure::Ev100(_)) | Shown::FalseColor(Some(_))
        ) {
            let m = self.display_mode(f.settings.view);
            self.screen.gpu.as_ref().expect("set above").view.show(m)?;
        }
        Ok(())
    }

    fn display_mode(&self, v: Shown) -> DisplayMode {
        match &self.image {
            Some(img) => match v.false_color(img) {
                Some(f) => DisplayMode::FalseColor(f),
                None => DisplayMode::Tone {
                    ev100: v.ev100(img).unwrap_or(12.0),
                },
            },
            None => DisplayMode::Tone { ev100: 12.0 },
        }
    }

    /// Shows the last image under the current display settings.
    fn redisplay(&mut self, ctx: &egui::Context) {
        let v = self.settings.view;
        let mode = self.display_mode(v);
        if let Some(g) = &self.screen.gpu {
            if let Err(e) = g.view.show(mode) {
                self.error = Some(format!("{e:#}"));
            }
        } else if let Some(img) = &self.image {
            let px: Vec<[u8; 3]> = match mode {
                DisplayMode::Tone { ev100 } => tone_mapped(img, ev100),
                DisplayMode::FalseColor(f) => (0..img.rgb.len())
                    .map(|i| f.color(img.luminance(i)))
                    .collect(),
            };
            let rgba: Vec<u8> = px.iter().flat_map(|p| [p[0], p[1], p[2], 255]).collect();
            let ci = egui::ColorImage::from_rgba_unmultiplied([img.width, img.height], &rgba);
            match &mut self.screen.cpu_texture {
                Some(t) => t.set(ci, egui::TextureOptions::LINEAR),
                None => {
                    self.screen.cpu_texture =
                        Some(ctx.load_texture("relit view", ci, egui::TextureOptions::LINEAR))
                }
            }
        }
        self.shown = Some(v);
    }

    /// Exports the current settings as `skycli render` would (CPU relight, same writer);
    /// returns the equivalent command.
    pub fn export(&mut self, path: &Path) -> Result<String> {
        let view = self
            .view
            .clone()
            .context("nothing to export: no view is open")?;
        crate::export_view(&view, &self.settings, path)
    }

    fn picture(&mut self, ui: &mut egui::Ui) {
        let tex = match (&self.screen.gpu, &self.screen.cpu_texture) {
            (Some(g), _) => Some(g.texture),
            (None, Some(t)) => Some(t.id()),
            _ => None,
        };
        let Some(tex) = tex else {
            self.picture_rect = None;
            ui.centered_and_justified(|ui| {
                ui.label("The picture appears when the first stage is ready.")
            });
            return;
        };
        let (w, h) = self
            .image
            .as_ref()
            .map_or((self.opts.width, self.opts.height), |i| (i.width, i.height));
        let legend = matches!(self.settings.view, Shown::FalseColor(_));
        let avail = ui.available_size() - egui::vec2(0.0, if legend { 48.0 } else { 0.0 });
        let scale = (avail.x / w as f32).min(avail.y / h as f32).max(0.01);
        let size = egui::vec2(w as f32 * scale, h as f32 * scale);
        let resp = ui.add(egui::Image::new((tex, size)).sense(egui::Sense::click_and_drag()));
        self.picture_rect = Some(resp.rect);
        self.study_overlay(ui, resp.rect, w, h);
        if legend && let Some(img) = &self.image {
            let s = self.settings.false_color(img).unwrap_or(FalseColor {
                min: 1.0,
                max: 10.0,
            });
            legend_bar(ui, &s, size.x);
        }
        self.navigate(ui, &resp);
    }

    fn navigate(&mut self, ui: &egui::Ui, resp: &egui::Response) {
        let Some(orbit) = self.orbit.as_mut() else {
            return;
        };
        let before = *orbit;
        let d = resp.drag_delta();
        if resp.dragged_by(egui::PointerButton::Primary) {
            orbit.yaw -= d.x as f64 * 0.01;
            orbit.pitch = (orbit.pitch + d.y as f64 * 0.01).clamp(-1.45, 1.45);
        } else if resp.dragged_by(egui::PointerButton::Secondary) {
            let c = orbit.camera();
            if let Ok(c) = c {
                let right = c.forward.cross(c.up);
                let k = orbit.distance * 0.002;
                orbit.target += (-right * d.x as f64 + c.up * d.y as f64) * k;
            }
        }
        if resp.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y) as f64;
            if scroll != 0.0 {
                orbit.distance = (orbit.distance * (-scroll * 0.002).exp()).max(0.05);
                self.dragging = true;
            }
        }
        if *orbit != before {
            self.dragging = true;
            self.camera_name = "orbit".into();
        }
        let released = resp.drag_stopped()
            || (!resp.dragged() && ui.input(|i| i.smooth_scroll_delta.y == 0.0));
        if self.dragging && released {
            self.dragging = false;
            match self.orbit.map(|o| o.camera()) {
                Some(Ok(c)) => self.start_job(c),
                Some(Err(e)) => self.error = Some(format!("{e:#}")),
                None => {}
            }
        }
    }

    fn error_dialog(&mut self, ctx: &egui::Context) {
        let Some(msg) = self.error.clone() else {
            return;
        };
        egui::Modal::new(egui::Id::unique("skyviewer error dialog")).show(ctx, |ui| {
            ui.heading("Error");
            ui.label(msg);
            if ui.button("OK").clicked() {
                self.error = None;
            }
        });
    }

    /// `--screenshot`: once settled, saves the window and closes it (exit status 1 through
    /// the error path when it cannot).
    fn screenshot(&mut self, ctx: &egui::Context) {
        use std::sync::atomic::Ordering;
        let Some(path) = self.opts.screenshot.clone() else {
            return;
        };
        match self.screenshot_state.load(Ordering::Relaxed) {
            0 if self.settled() || self.error.is_some() => {
                self.screenshot_state.store(1, Ordering::Relaxed);
                let (state, ctx2) = (self.screenshot_state.clone(), ctx.clone());
                ctx.request_screenshot(move |img| {
                    let rgb: Vec<[u8; 3]> =
                        img.pixels.iter().map(|c| [c.r(), c.g(), c.b()]).collect();
                    let ok = skycore::io::image::write_png(&path, img.size[0], img.size[1], &rgb);
                    if let Err(e) = &ok {
                        eprintln!("skyviewer: screenshot: {e}");
                    }
                    state.store(if ok.is_ok() { 2 } else { 3 }, Ordering::Relaxed);
                    ctx2.request_repaint();
                });
            }
            2 | 3 => ctx.send_viewport_cmd(egui::ViewportCommand::Close),
            _ => ctx.request_repaint_after(std::time::Duration::from_millis(50)),
        }
    }

    /// Whether a `--screenshot` was saved.
    pub fn screenshot_saved(&self) -> bool {
        self.screenshot_state
            .load(std::sync::atomic::Ordering::Relaxed)
            == 2
    }

    fn advance_clock(&mut self, ctx: &egui::Context) {
        if let Some(w) = &mut self.weather
            && let Err(e) = w.study.poll()
        {
            self.error = Some(format!("{e:#}"));
        }
        match &mut self.weather {
            Some(w) if w.enabled => {
                self.clock.enabled = false;
                if w.playing {
                    // An hour a frame, daylight hours only.
                    loop {
                        w.hour += 1;
                        if w.hour > 24 {
                            w.hour = 1;
                            w.day = w.day % w.days() + 1;
                        }
                        if w.record().is_none_or(|r| r.diffuse_horizontal > 0.0) {
                            break;
                        }
                    }
                    ctx.request_repaint();
                }
                match w.hour_settings() {
                    Ok((hour, alt, az)) => {
                        self.settings.weather = Some(hour);
                        self.settings.sun_altitude_deg = alt.max(-10.0);
                        self.settings.sun_azimuth_deg = az;
                    }
                    Err(e) => {
                        w.enabled = false;
                        self.settings.weather = None;
                        self.error = Some(format!("{e:#}"));
                    }
                }
                return;
            }
            _ => self.settings.weather = None,
        }
        if !self.clock.enabled {
            self.clock.playing = false;
            return;
        }
        if self.clock.playing {
            let dt = ctx.input(|i| i.stable_dt).min(0.1) as f64;
            self.clock.minutes = (self.clock.minutes + dt * self.clock.speed).rem_euclid(1440.0);
            ctx.request_repaint();
        }
        match self.clock.sun() {
            Ok((alt, az)) => {
                self.settings.sun_altitude_deg = alt.max(-10.0);
                self.settings.sun_azimuth_deg = az;
            }
            Err(e) => {
                self.clock.enabled = false;
                self.error = Some(format!("{e:#}"));
            }
        }
    }
}

impl eframe::App for App {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        if self.screen.render_state.is_none() && self.screen.gpu_note.is_none() {
            self.screen.render_state = frame.wgpu_render_state().cloned();
            if self.screen.render_state.is_none() {
                self.screen.gpu_note = Some("no wgpu device".into());
            }
        }
        let ctx = ui.ctx().clone();
        self.advance_clock(&ctx);
        self.pump(&ctx);
        egui::Panel::top("status").show(ui, |ui| self.top_bar(ui));
        egui::Panel::left("controls")
            .resizable(true)
            .default_size(300.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| self.controls(ui));
            });
        egui::CentralPanel::default_margins().show(ui, |ui| self.picture(ui));
        self.error_dialog(&ctx);
        self.screenshot(&ctx);
        // Keep polling while background work runs.
        if self.frames.in_flight.is_some() || self.job.as_ref().is_some_and(|j| !j.finished()) {
            ctx.request_repaint_after(std::time::Duration::from_millis(30));
        }
    }
}

/// The camera a scene opens with: one named "overview" (the demo's), else the scene's first,
/// else an orbit view of the whole model from above its south-east corner.
pub fn initial_camera(scene: &skycore::scene::Scene) -> Result<(String, Camera)> {
    let first = scene
        .cameras
        .iter()
        .find(|c| c.name == "overview")
        .or(scene.cameras.first());
    Ok(match first {
        Some(c) => (c.name.clone(), c.camera),
        None => {
            let (lo, hi) = scene.bounds();
            let (lo, hi) = (lo.as_dvec3(), hi.as_dvec3());
            let c = (lo + hi) * 0.5;
            let d = (hi - lo).length().max(1.0);
            (
                "orbit".to_string(),
                Camera::look_at(c + DVec3::new(0.6, 0.5, 0.8) * d, c, 50.0)?,
            )
        }
    })
}

/// Pixels of scene material `m` in a view (tests: a material switch must change only these).
pub fn material_mask(view: &View, m: u32) -> Vec<bool> {
    let g = &view.file.gbuffer;
    let mut mask: Vec<bool> = g
        .index
        .iter()
        .map(|&s| s != SKY && g.surfaces[s as usize].material == m)
        .collect();
    // An anti-aliased edge pixel shows every part it covers.
    for e in &g.edges {
        if e.parts
            .iter()
            .any(|&(s, _)| g.surfaces[s as usize].material == m)
        {
            mask[e.pixel as usize] = true;
        }
    }
    mask
}
