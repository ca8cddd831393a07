//! The sky: its model, atmosphere, wavelengths and scale, the degree and the bounces.

use super::super::*;

/// The sky section, and the relight's degree and bounce count.
pub(in crate::app) struct SkyPanel<'a> {
    pub settings: &'a mut Settings,
    /// The degree N the view's basis was computed to (1 without a view).
    pub stored_degree: usize,
    /// Bounces the view prepared.
    pub bounces_prepared: usize,
    /// Most bounces the viewer offers (`--bounces`).
    pub max_bounces: usize,
}

impl SkyPanel<'_> {
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        ui.heading("Sky");
        egui::ComboBox::from_label("Sky type")
            .selected_text(sky_name(self.settings.sky))
            .show_ui(ui, |ui| {
                for m in (1..=15).map(SkyModel::Cie).chain([
                    SkyModel::Overcast,
                    SkyModel::Uniform,
                    SkyModel::Physical,
                ]) {
                    ui.selectable_value(&mut self.settings.sky, m, sky_name(m));
                }
            });
        if self.settings.sky == SkyModel::Physical {
            let at = &mut self.settings.atmosphere;
            ui.add(
                egui::Slider::new(&mut at.aod, 0.0..=1.5).text("aerosol optical depth (550 nm)"),
            );
            ui.add(egui::Slider::new(&mut at.altitude, 0.0..=5000.0).text("site altitude (m)"));
        }
        ui.add(
            egui::Slider::new(&mut self.settings.atmosphere.albedo, 0.0..=1.0)
                .text("ground albedo"),
        )
        .on_hover_text("the ground beyond the model, and under the physical sky's atmosphere");
        let mut k = match self.settings.sampling {
            skycore::spectrum::SamplingMode::Seed => 0,
            skycore::spectrum::SamplingMode::Uniform(k) => k,
        };
        egui::ComboBox::from_label("Wavelengths")
            .selected_text(if k == 0 {
                "seed 675/520/460 nm".to_string()
            } else {
                format!("{k} samples")
            })
            .show_ui(ui, |ui| {
                ui.selectable_value(&mut k, 0, "seed 675/520/460 nm");
                for n in [5, 9, 17, 41, 81] {
                    ui.selectable_value(&mut k, n, format!("{n} samples"));
                }
            });
        self.settings.sampling = if k == 0 {
            skycore::spectrum::SamplingMode::Seed
        } else {
            skycore::spectrum::SamplingMode::Uniform(k)
        };
        optional_slider(
            ui,
            &mut self.settings.zenith_luminance,
            "Automatic zenith luminance",
            "Zenith luminance (cd/m²)",
            (100.0, 50_000.0),
            if self.settings.sky == SkyModel::Physical {
                5_000.0
            } else {
                skycore::sky::default_zenith_luminance(
                    self.settings.sky,
                    skycore::sky::Sun::from_degrees(
                        self.settings.sun_altitude_deg.clamp(-90.0, 90.0),
                        self.settings.sun_azimuth_deg,
                    )
                    .unwrap_or(skycore::sky::Sun::new(0.7, 3.9).expect("valid")),
                )
            },
        );
        if self.settings.direct_sun {
            optional_slider(
                ui,
                &mut self.settings.sun_illuminance,
                "Automatic sun illuminance",
                "Direct normal illuminance (lux)",
                (1_000.0, 150_000.0),
                100_000.0,
            );
        }
        let max_n = self.stored_degree;
        ui.add(
            egui::Slider::new(&mut self.settings.degree, 1..=max_n.max(1))
                .text(format!("Degree n (stored N = {max_n})")),
        );
        let prepared = self.bounces_prepared;
        ui.add(
            egui::Slider::new(&mut self.settings.bounces, 0..=self.max_bounces.max(1)).text(
                if prepared == 0 {
                    "Bounces (this stage prepared none)".to_string()
                } else {
                    format!("Bounces (prepared {prepared})")
                },
            ),
        );
    }
}
