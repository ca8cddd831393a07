//! The sun: its angles, or a date, a time and a place.

use super::super::*;

/// The sun section: altitude and azimuth sliders, or the clock that drives them.
pub(in crate::app) struct SunPanel<'a> {
    pub settings: &'a mut Settings,
    pub clock: &'a mut Clock,
}

impl SunPanel<'_> {
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        ui.heading("Sun");
        let clock_on = self.clock.enabled;
        ui.add_enabled_ui(!clock_on, |ui| {
            ui.add(
                egui::Slider::new(&mut self.settings.sun_altitude_deg, -10.0..=90.0)
                    .text("Sun altitude (°)"),
            );
            ui.add(
                egui::Slider::new(&mut self.settings.sun_azimuth_deg, 0.0..=360.0)
                    .text("Sun azimuth (°)"),
            );
        });
        ui.checkbox(&mut self.settings.direct_sun, "Direct sun");
        ui.separator();
        ui.checkbox(&mut self.clock.enabled, "Sun from date, time and place");
        if self.clock.enabled {
            ui.add(egui::Slider::new(&mut self.clock.latitude, -90.0..=90.0).text("Latitude (°N)"));
            ui.add(
                egui::Slider::new(&mut self.clock.longitude, -180.0..=180.0).text("Longitude (°E)"),
            );
            ui.add(
                egui::Slider::new(&mut self.clock.utc_offset, -12.0..=14.0)
                    .step_by(0.25)
                    .text("UTC offset (h)"),
            );
            ui.horizontal(|ui| {
                let label = ui.label("Date");
                ui.text_edit_singleline(&mut self.clock.date)
                    .labelled_by(label.id);
            });
            let label = format!("Time {}", self.clock.time());
            ui.add(egui::Slider::new(&mut self.clock.minutes, 0.0..=1439.0).text(label));
            ui.horizontal(|ui| {
                let play = if self.clock.playing {
                    "Pause"
                } else {
                    "Play day"
                };
                if ui.button(play).clicked() {
                    self.clock.playing = !self.clock.playing;
                }
                ui.add(egui::Slider::new(&mut self.clock.speed, 5.0..=240.0).text("min/s"));
            });
        }
    }
}
