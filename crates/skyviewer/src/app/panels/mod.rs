//! The control panels, one type per section. Each borrows only the state it edits and draws
//! itself with `ui`; what needs the whole app (another camera, opening a file, an export, the
//! year's study) comes back as an [`Action`] that [`App::act`] carries out.

use super::*;

mod display;
mod materials;
mod sky;
mod status;
mod sun;
mod view;
mod weather;
mod widgets;

use display::DisplayPanel;
use materials::MaterialPanel;
use sky::SkyPanel;
use status::StatusBar;
use sun::SunPanel;
use view::ViewPanel;
use weather::WeatherPanel;
pub(super) use widgets::*;

/// What a panel asks of the app.
pub(super) enum Action {
    /// Look through the scene's camera of this name.
    Camera(String, Camera),
    /// Open a scene, a basis or a weather file.
    Open(PathBuf),
    /// Export the picture (.png or .exr).
    Export(PathBuf),
    /// Compute the year's study on the weather file.
    StartStudy,
}

impl App {
    /// The left panel: weather, sun, sky, display, materials and view, top to bottom.
    pub(super) fn controls(&mut self, ui: &mut egui::Ui) {
        let mut actions = Vec::new();
        if let Some(w) = &mut self.weather {
            actions.extend(
                WeatherPanel {
                    weather: w,
                    has_scene: self.source.is_some(),
                }
                .ui(ui),
            );
        }
        // The weather file drives the sun and the sky while it is on.
        let weather_on = self.weather.as_ref().is_some_and(|w| w.enabled);
        ui.add_enabled_ui(!weather_on, |ui| {
            SunPanel {
                settings: &mut self.settings,
                clock: &mut self.clock,
            }
            .ui(ui);
            ui.separator();
            SkyPanel {
                settings: &mut self.settings,
                stored_degree: self.view.as_ref().map_or(1, |v| v.file.basis.degree),
                bounces_prepared: self.view.as_ref().map_or(0, |v| v.bounces_prepared()),
                max_bounces: self.opts.bounces,
            }
            .ui(ui);
        });
        ui.separator();
        DisplayPanel {
            shown: &mut self.settings.view,
            false_range: &mut self.false_range,
            image: self.image.as_ref(),
        }
        .ui(ui);
        ui.separator();
        MaterialPanel {
            scene: self.view.as_ref().map(|v| &*v.scene),
            materials: &mut self.settings.materials,
        }
        .ui(ui);
        ui.separator();
        actions.extend(
            ViewPanel {
                cameras: self.source.as_ref().map(|s| s.scene.cameras.as_slice()),
                camera_name: &self.camera_name,
                open_path: &mut self.open_path,
                export_path: &mut self.export_path,
            }
            .ui(ui),
        );
        for a in actions {
            self.act(a);
        }
    }

    /// The status bar.
    pub(super) fn top_bar(&mut self, ui: &mut egui::Ui) {
        StatusBar {
            status: self.status(),
            stats: &self.stats,
            on_gpu: self.screen.gpu.is_some(),
            gpu_note: self.screen.gpu_note.as_deref(),
            message: self.message.as_deref(),
        }
        .ui(ui);
    }

    /// Carries out what a panel asked for.
    pub(super) fn act(&mut self, action: Action) {
        match action {
            Action::Camera(name, cam) => {
                if let Some(src) = &self.source {
                    self.orbit = Some(Orbit::from_camera(&cam, &src.scene));
                }
                self.camera_name = name;
                self.start_job(cam);
            }
            Action::Open(p) => self.open(&p),
            Action::Export(p) => match self.export(&p) {
                Ok(cmd) => self.message = Some(format!("wrote {} (same as: {cmd})", p.display())),
                Err(e) => self.error = Some(format!("export failed: {e:#}")),
            },
            Action::StartStudy => self.start_study(),
        }
    }
}
