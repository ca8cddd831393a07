//! The weather file: its day and hour drive the Perez sky and the sun; the year's study.

use super::super::*;
use crate::app::study::Metric;

/// The weather section (shown once a weather file is open), with the annual study.
pub(in crate::app) struct WeatherPanel<'a> {
    pub weather: &'a mut Weather,
    /// Whether a scene is open (the study needs one).
    pub has_scene: bool,
}

impl WeatherPanel<'_> {
    /// Draws the section; `Some(Action::StartStudy)` when the year's study is asked for.
    pub fn ui(&mut self, ui: &mut egui::Ui) -> Option<Action> {
        let w = &mut *self.weather;
        ui.heading("Weather file");
        ui.label(format!(
            "{} ({:.2}° N, {:.2}° E, UTC{:+})",
            w.epw.location.city,
            w.epw.location.latitude_deg,
            w.epw.location.longitude_deg,
            w.epw.location.time_zone_h
        ));
        ui.checkbox(&mut w.enabled, "Perez sky and sun from the weather file");
        if w.enabled {
            let days = w.days();
            let date = w
                .record()
                .map(|r| format!("{:02}-{:02}", r.month, r.day))
                .unwrap_or_default();
            ui.add(egui::Slider::new(&mut w.day, 1..=days).text(format!("Day {date}")));
            let label = format!(
                "Hour {} ({}:00 to {}:00 standard time)",
                w.hour,
                w.hour - 1,
                w.hour
            );
            ui.add(egui::Slider::new(&mut w.hour, 1..=24).text(label));
            if let Some(r) = w.record() {
                ui.label(format!(
                    "direct normal {:.0} W/m², diffuse horizontal {:.0} W/m²",
                    r.direct_normal, r.diffuse_horizontal
                ));
            }
            let play = if w.playing {
                "Pause"
            } else {
                "Play the year, hour by hour"
            };
            if ui.button(play).clicked() {
                w.playing = !w.playing;
            }
        }
        let action = if self.has_scene {
            study_ui(&mut self.weather.study, ui)
        } else {
            None
        };
        ui.separator();
        action
    }
}

/// The study's controls (inside the weather section).
fn study_ui(study: &mut crate::app::study::Study, ui: &mut egui::Ui) -> Option<Action> {
    ui.label("Annual metrics on a floor grid (every horizontal surface, 0.75 m up; draft, N 10):");
    ui.add(
        egui::Slider::new(&mut study.spacing, 0.25..=10.0)
            .logarithmic(true)
            .text("Grid spacing (m)"),
    );
    let mut action = None;
    if study.running.is_some() {
        ui.label("computing the year…");
    } else if ui.button("Compute the year").clicked() {
        action = Some(Action::StartStudy);
    }
    if let Some(r) = &study.result {
        ui.label(format!("{} sensors in {:.1} s", r.sensors.len(), r.seconds));
        ui.checkbox(&mut study.show, "Show on the picture");
        egui::ComboBox::from_label("Metric")
            .selected_text(study.metric.label())
            .show_ui(ui, |ui| {
                for m in Metric::ALL {
                    ui.selectable_value(&mut study.metric, m, m.label());
                }
            });
    }
    action
}
