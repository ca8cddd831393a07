//! The weather file's annual metrics on a floor grid, computed in the background and drawn
//! over the picture: each sensor the viewer's camera sees is a dot in the colour of its metric
//! (viridis, the scale of `skycli annual --maps`), with a legend.

#[allow(unused_imports)]
use super::*;
use skycore::annual::{self, Metrics, Occupancy};
use skycore::pipeline::precompute::Accuracy;
use skycore::pipeline::sensors::{GridSurfaces, Sensor, SensorBasis, floor_grid};
use std::sync::mpsc;

/// Which metric the dots show.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Metric {
    Da300,
    Cda300,
    UdiAutonomous,
    UdiExceeded,
    SunHours,
    DaylightFactor,
}

impl Metric {
    pub const ALL: [Metric; 6] = [
        Metric::Da300,
        Metric::Cda300,
        Metric::UdiAutonomous,
        Metric::UdiExceeded,
        Metric::SunHours,
        Metric::DaylightFactor,
    ];

    pub fn label(self) -> &'static str {
        match self {
            Metric::Da300 => "DA300 (% of occupied hours)",
            Metric::Cda300 => "cDA300 (%)",
            Metric::UdiAutonomous => "UDI 100-3000 lx (%)",
            Metric::UdiExceeded => "UDI > 3000 lx (%)",
            Metric::SunHours => "Hours of direct sun >= 1000 lx",
            Metric::DaylightFactor => "Daylight factor (%)",
        }
    }
}

/// A finished study.
#[derive(Clone, Debug)]
pub struct StudyResult {
    pub sensors: Vec<Sensor>,
    pub metrics: Vec<Metrics>,
    pub daylight_factor: Vec<f64>,
    pub seconds: f64,
}

impl StudyResult {
    /// Values of `m` per sensor and the top of the scale.
    pub fn values(&self, m: Metric) -> (Vec<f64>, f64) {
        let v: Vec<f64> = match m {
            Metric::Da300 => self.metrics.iter().map(|x| 100.0 * x.da300).collect(),
            Metric::Cda300 => self.metrics.iter().map(|x| 100.0 * x.cda300).collect(),
            Metric::UdiAutonomous => self
                .metrics
                .iter()
                .map(|x| 100.0 * x.udi_autonomous)
                .collect(),
            Metric::UdiExceeded => self
                .metrics
                .iter()
                .map(|x| 100.0 * x.udi_exceeded)
                .collect(),
            Metric::SunHours => self
                .metrics
                .iter()
                .map(|x| x.hours_ge_1000 as f64)
                .collect(),
            Metric::DaylightFactor => self.daylight_factor.clone(),
        };
        let top = match m {
            Metric::SunHours | Metric::DaylightFactor => v.iter().copied().fold(1.0, f64::max),
            _ => 100.0,
        };
        (v, top)
    }
}

/// The study of a weather file: settings, the running job and its result.
#[derive(Debug)]
pub struct Study {
    /// Grid spacing, metres.
    pub spacing: f64,
    pub metric: Metric,
    pub show: bool,
    pub running: Option<mpsc::Receiver<Result<StudyResult>>>,
    pub result: Option<Arc<StudyResult>>,
}

impl Default for Study {
    fn default() -> Self {
        Self {
            spacing: 1.0,
            metric: Metric::Da300,
            show: true,
            running: None,
            result: None,
        }
    }
}

impl Study {
    /// Starts the year on a grid over every horizontal surface of `scene` within `region`
    /// (draft visibility, N 10: a preview; `skycli annual` is the study of record).
    pub fn start(
        &mut self,
        scene: Arc<Scene>,
        tracer: Arc<Tracer>,
        epw: skycore::weather::Epw,
        region: Option<[f64; 4]>,
        wake: Arc<dyn Fn() + Send + Sync>,
    ) {
        let (tx, rx) = mpsc::channel();
        let spacing = self.spacing;
        std::thread::spawn(move || {
            let run = || -> Result<StudyResult> {
                let t = Instant::now();
                let sensors = floor_grid(
                    &scene,
                    &tracer,
                    &GridSurfaces::All,
                    spacing,
                    0.75,
                    region,
                    20_000,
                )?;
                let offset = scene.ray_offset();
                let acc = Accuracy::Draft;
                let basis =
                    SensorBasis::new(&tracer, offset, &sensors, 10, acc.bands(), acc.visibility())?;
                let hours = annual::daylight_hours(&epw, 1)?;
                let (hourly, _) = annual::run(&tracer, offset, &basis, &hours)?;
                let occ = Occupancy::default();
                let metrics =
                    annual::metrics(&hourly, &hours, occ, annual::occupied_hours(&epw, occ, 1));
                let daylight_factor = annual::daylight_factors(&basis)?;
                Ok(StudyResult {
                    sensors,
                    metrics,
                    daylight_factor,
                    seconds: t.elapsed().as_secs_f64(),
                })
            };
            let _ = tx.send(run());
            wake();
        });
        self.running = Some(rx);
    }

    /// Takes a finished result; `Err` if the study failed.
    pub fn poll(&mut self) -> Result<bool> {
        let Some(rx) = &self.running else {
            return Ok(false);
        };
        match rx.try_recv() {
            Ok(r) => {
                self.running = None;
                self.result = Some(Arc::new(r?));
                Ok(true)
            }
            Err(mpsc::TryRecvError::Empty) => Ok(false),
            Err(mpsc::TryRecvError::Disconnected) => {
                self.running = None;
                Err(anyhow::anyhow!("the annual study stopped"))
            }
        }
    }
}

/// The plan rectangle the view shows most of: the 5th to 95th percentiles of its surface
/// points' x and z (a ground that runs to the horizon does not make the grid endless).
pub fn seen_region(g: &skycore::pipeline::gbuffer::GBuffer) -> Option<[f64; 4]> {
    if g.surfaces.len() < 20 {
        return None;
    }
    let mut xs: Vec<f32> = g.surfaces.iter().map(|s| s.pos.x).collect();
    let mut zs: Vec<f32> = g.surfaces.iter().map(|s| s.pos.z).collect();
    xs.sort_by(f32::total_cmp);
    zs.sort_by(f32::total_cmp);
    let q = |v: &[f32], f: f64| v[((v.len() - 1) as f64 * f) as usize] as f64;
    let r = [q(&xs, 0.05), q(&zs, 0.05), q(&xs, 0.95), q(&zs, 0.95)];
    (r[0] < r[2] && r[1] < r[3]).then_some(r)
}

/// Viridis (the maps' scale, [`skycore::display::viridis`]) at `t` in `[0, 1]`.
pub fn viridis(t: f64) -> egui::Color32 {
    let [r, g, b] = skycore::display::viridis(t);
    egui::Color32::from_rgb(r, g, b)
}

/// Where a world point falls in a `width x height` picture of `camera` (pixels), if in front.
pub fn project(camera: &Camera, p: DVec3, width: usize, height: usize) -> Option<(f64, f64)> {
    let d = p - camera.eye;
    let z = d.dot(camera.forward);
    if z <= 1e-6 {
        return None;
    }
    let t = (0.5 * camera.yfov).tan();
    let aspect = width as f64 / height as f64;
    let right = camera.forward.cross(camera.up);
    let sx = d.dot(right) / (z * t * aspect);
    let sy = d.dot(camera.up) / (z * t);
    if sx.abs() > 1.0 || sy.abs() > 1.0 {
        return None;
    }
    Some((
        (sx + 1.0) / 2.0 * width as f64,
        (1.0 - sy) / 2.0 * height as f64,
    ))
}

impl App {
    /// Starts the year's study on a grid over the part of the scene the view sees.
    pub(super) fn start_study(&mut self) {
        let (Some(w), Some(src)) = (&mut self.weather, &self.source) else {
            return;
        };
        let region = self
            .view
            .as_ref()
            .and_then(|v| seen_region(&v.file.gbuffer));
        w.study.start(
            src.scene.clone(),
            src.tracer.clone(),
            w.epw.clone(),
            region,
            self.wake.clone(),
        );
    }

    /// Draws the study's sensors over the picture in `rect` (a `w x h` image of the view).
    pub(super) fn study_overlay(&self, ui: &egui::Ui, rect: egui::Rect, w: usize, h: usize) {
        let (Some(weather), Some(view), Some(src)) = (&self.weather, &self.view, &self.source)
        else {
            return;
        };
        let Some(r) = weather.study.result.as_ref().filter(|_| weather.study.show) else {
            return;
        };
        let camera = view.file.gbuffer.camera;
        let (values, top) = r.values(weather.study.metric);
        let painter = ui.painter_at(rect);
        let radius = (rect.width() / 160.0).clamp(1.5, 5.0);
        for (s, v) in r.sensors.iter().zip(&values) {
            let p = s.pos.as_dvec3();
            let Some((x, y)) = project(&camera, p, w, h) else {
                continue;
            };
            // Only sensors the camera sees.
            let to = p - camera.eye;
            let dist = to.length();
            let dir = (to / dist).as_vec3();
            if src.tracer.occluded(
                glam::Vec3A::from(camera.eye.as_vec3()),
                glam::Vec3A::from(dir),
                (dist as f32) * 0.999,
            ) {
                continue;
            }
            let at = rect.min
                + egui::vec2(
                    (x / w as f64) as f32 * rect.width(),
                    (y / h as f64) as f32 * rect.height(),
                );
            painter.circle_filled(at, radius, viridis(v / top));
        }
        // Legend.
        let bar = egui::Rect::from_min_size(
            rect.left_bottom() + egui::vec2(8.0, -26.0),
            egui::vec2(160.0, 10.0),
        );
        for i in 0..32 {
            let seg = egui::Rect::from_min_size(
                bar.min + egui::vec2(i as f32 * 5.0, 0.0),
                egui::vec2(5.5, 10.0),
            );
            painter.rect_filled(seg, 0.0, viridis((i as f64 + 0.5) / 32.0));
        }
        painter.text(
            bar.left_top() - egui::vec2(0.0, 2.0),
            egui::Align2::LEFT_BOTTOM,
            format!("{} 0 .. {:.0}", weather.study.metric.label(), top),
            egui::FontId::proportional(12.0),
            egui::Color32::WHITE,
        );
    }
}
