//! The control panels: sky and sun, materials, view, and the top bar; their small widgets.

#[allow(unused_imports)]
use super::*;

impl App {
    pub(super) fn controls(&mut self, ui: &mut egui::Ui) {
        self.weather_controls(ui);
        let weather_on = self.weather.as_ref().is_some_and(|w| w.enabled);
        ui.add_enabled_ui(!weather_on, |ui| self.sun_and_sky_controls(ui));
    }

    /// The weather file's day and hour, when one is open.
    fn weather_controls(&mut self, ui: &mut egui::Ui) {
        let Some(w) = &mut self.weather else {
            return;
        };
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
        self.study_controls(ui);
        ui.separator();
    }

    fn sun_and_sky_controls(&mut self, ui: &mut egui::Ui) {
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
        ui.separator();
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
        let max_n = self.view.as_ref().map_or(1, |v| v.file.basis.degree);
        ui.add(
            egui::Slider::new(&mut self.settings.degree, 1..=max_n.max(1))
                .text(format!("Degree n (stored N = {max_n})")),
        );
        let prepared = self.view.as_ref().map_or(0, |v| v.bounces_prepared());
        ui.add(
            egui::Slider::new(&mut self.settings.bounces, 0..=self.opts.bounces.max(1)).text(
                if prepared == 0 {
                    "Bounces (this stage prepared none)".to_string()
                } else {
                    format!("Bounces (prepared {prepared})")
                },
            ),
        );
        ui.separator();
        ui.heading("Display");
        let mut false_colour = matches!(self.settings.view, Shown::FalseColor(_));
        ui.horizontal(|ui| {
            ui.radio_value(&mut false_colour, false, "Picture");
            ui.radio_value(&mut false_colour, true, "False colour (cd/m²)");
        });
        match (&mut self.settings.view, false_colour) {
            (Shown::Picture(e), false) => {
                let mut auto = *e == Exposure::Auto;
                ui.checkbox(&mut auto, "Automatic exposure");
                let mut ev = match *e {
                    Exposure::Ev100(ev) => ev,
                    Exposure::Auto => self
                        .image
                        .as_ref()
                        .map_or(12.0, skycore::display::auto_exposure),
                };
                ui.add_enabled(!auto, egui::Slider::new(&mut ev, 0.0..=20.0).text("EV100"));
                *e = if auto {
                    Exposure::Auto
                } else {
                    Exposure::Ev100(ev)
                };
            }
            (Shown::FalseColor(f), true) => {
                let mut auto = f.is_none();
                ui.checkbox(&mut auto, "Automatic range");
                if let Some(s) = f {
                    self.false_range = (s.min, s.max);
                }
                let (mut lo, mut hi) = self.false_range;
                ui.add_enabled_ui(!auto, |ui| {
                    ui.add(
                        egui::Slider::new(&mut lo, 1.0..=1e5)
                            .logarithmic(true)
                            .text("min"),
                    );
                    ui.add(
                        egui::Slider::new(&mut hi, 10.0..=1e6)
                            .logarithmic(true)
                            .text("max"),
                    );
                });
                hi = hi.max(lo * 1.01);
                self.false_range = (lo, hi);
                *f = if auto {
                    None
                } else {
                    FalseColor::new(lo, hi).ok()
                };
            }
            (v, true) => *v = Shown::FalseColor(None),
            (v, false) => *v = Shown::Picture(Exposure::Auto),
        }
        ui.separator();
        self.material_controls(ui);
        ui.separator();
        self.view_controls(ui);
    }

    pub(super) fn material_controls(&mut self, ui: &mut egui::Ui) {
        ui.heading("Materials");
        let Some(view) = self.view.clone() else {
            ui.label("(no scene)");
            return;
        };
        for (i, m) in view.scene.materials.iter().enumerate() {
            let Some(choice) = self.settings.materials.get_mut(i) else {
                continue;
            };
            ui.push_id(i, |ui| {
                let kind = match choice {
                    None => "as authored",
                    Some(Shading::Lambert { .. }) => "Lambert",
                    Some(
                        Shading::GltfColor { .. } | Shading::GltfGrey { .. } | Shading::Gltf { .. },
                    ) => "glTF colour",
                    Some(Shading::Aluminium { .. }) => "aluminium",
                    Some(Shading::Glass { .. }) => "glass",
                    Some(Shading::Measured { index }) => {
                        skycore::material::REFLECTANCES[(*index).min(2)].0
                    }
                };
                egui::ComboBox::from_label(m.name.as_str())
                    .selected_text(kind)
                    .show_ui(ui, |ui| {
                        if ui
                            .selectable_label(choice.is_none(), "as authored")
                            .clicked()
                        {
                            *choice = None;
                        }
                        if ui.selectable_label(kind == "Lambert", "Lambert").clicked()
                            && kind != "Lambert"
                        {
                            *choice = Some(Shading::Lambert { albedo: 0.5 });
                        }
                        if ui
                            .selectable_label(kind == "glTF colour", "glTF colour")
                            .clicked()
                            && kind != "glTF colour"
                        {
                            let b = m.base_color.map(|x| x as f64);
                            *choice = Some(Shading::GltfColor {
                                base: [b[0], b[1], b[2]],
                                metallic: m.metallic as f64,
                                roughness: m.roughness as f64,
                            });
                        }
                        if ui
                            .selectable_label(kind == "aluminium", "aluminium")
                            .clicked()
                            && kind != "aluminium"
                        {
                            *choice = Some(Shading::Aluminium {
                                slope: ALUMINIUM_SLOPE,
                            });
                        }
                        if ui.selectable_label(kind == "glass", "glass").clicked()
                            && kind != "glass"
                        {
                            *choice = Some(Shading::Glass {
                                roughness: skycore::material::GLASS_ROUGHNESS,
                            });
                        }
                        for (index, (name, _)) in skycore::material::REFLECTANCES.iter().enumerate()
                        {
                            if ui.selectable_label(kind == *name, *name).clicked() && kind != *name
                            {
                                *choice = Some(Shading::Measured { index });
                            }
                        }
                    });
                match choice {
                    Some(Shading::Lambert { albedo }) => {
                        ui.add(egui::Slider::new(albedo, 0.0..=1.0).text("albedo"));
                    }
                    Some(Shading::GltfColor {
                        base,
                        metallic,
                        roughness,
                    }) => {
                        let mut c = base.map(|x| x as f32);
                        ui.horizontal(|ui| {
                            ui.label("base colour (linear)");
                            egui::color_picker::color_edit_button_rgb(ui, &mut c);
                        });
                        *base = c.map(|x| x as f64);
                        ui.add(egui::Slider::new(metallic, 0.0..=1.0).text("metallic"));
                        ui.add(egui::Slider::new(roughness, 0.05..=1.0).text("roughness"));
                    }
                    Some(Shading::Aluminium { slope }) => {
                        ui.add(egui::Slider::new(slope, 0.05..=0.5).text("slope"));
                    }
                    Some(Shading::Glass { roughness }) => {
                        ui.add(egui::Slider::new(roughness, 0.001..=0.3).text("roughness"));
                    }
                    _ => {}
                }
            });
        }
    }

    pub(super) fn view_controls(&mut self, ui: &mut egui::Ui) {
        ui.heading("View");
        if let Some(src) = &self.source {
            let mut pick = None;
            egui::ComboBox::from_label("Camera")
                .selected_text(self.camera_name.clone())
                .show_ui(ui, |ui| {
                    for c in &src.scene.cameras {
                        if ui
                            .selectable_label(self.camera_name == c.name, &c.name)
                            .clicked()
                        {
                            pick = Some((c.name.clone(), c.camera));
                        }
                    }
                });
            if let Some((name, cam)) = pick {
                self.orbit = Some(Orbit::from_camera(&cam, &src.scene));
                self.camera_name = name;
                self.start_job(cam);
            }
            ui.label("Drag the picture: left orbits, right pans, wheel dollies.");
        }
        ui.separator();
        ui.horizontal(|ui| {
            let label = ui.label("Open");
            ui.text_edit_singleline(&mut self.open_path)
                .labelled_by(label.id);
            if ui.button("Open").clicked() {
                let p = PathBuf::from(self.open_path.trim());
                self.open(&p);
            }
        });
        ui.horizontal(|ui| {
            let label = ui.label("Export");
            ui.text_edit_singleline(&mut self.export_path)
                .labelled_by(label.id);
        });
        ui.horizontal(|ui| {
            for (label, ext) in [("Export PNG", "png"), ("Export EXR", "exr")] {
                if ui.button(label).clicked() {
                    let p = PathBuf::from(self.export_path.trim()).with_extension(ext);
                    match self.export(&p) {
                        Ok(cmd) => {
                            self.message = Some(format!("wrote {} (same as: {cmd})", p.display()))
                        }
                        Err(e) => self.error = Some(format!("export failed: {e:#}")),
                    }
                }
            }
        });
    }

    pub(super) fn top_bar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            match self.status() {
                Status::Precomputing {
                    stage,
                    of,
                    done,
                    left,
                } => {
                    ui.label(format!("Precomputing stage {}/{of}", stage + 1));
                    let text = match left {
                        Some(s) if s >= 90.0 => {
                            format!("{:.0}% · {:.0} min left", 100.0 * done, s / 60.0)
                        }
                        Some(s) => format!("{:.0}% · {:.0} s left", 100.0 * done, s.ceil()),
                        None => format!("{:.0}%", 100.0 * done),
                    };
                    ui.add(egui::ProgressBar::new(done).desired_width(200.0).text(text));
                }
                Status::Ready { stage, of } => {
                    ui.label(format!("Stage {}/{of}", stage + 1));
                }
                Status::Idle => {
                    ui.label("No view: open a scene (.glb) or a basis (.skyb)");
                }
            }
            let s = &self.stats;
            ui.separator();
            ui.label(format!(
                "frame {:.1} ms · weights {:.1} ms ({} entries, {} normals) · direct sun {:.1} ms · indirect {:.1} ms ({} bounces) · {} {:.1} ms",
                s.frame_ms,
                s.weights_ms,
                s.entries,
                s.normals,
                s.direct_ms,
                s.indirect_ms,
                s.bounces,
                if self.gpu.is_some() { "GPU" } else { "CPU combine" },
                if self.gpu.is_some() { s.gpu_ms } else { s.combine_ms },
            ));
            ui.separator();
            ui.label(format!(
                "basis {:.1} MB · GPU {:.1} MB",
                s.basis_bytes as f64 / 1e6,
                s.gpu_bytes as f64 / 1e6
            ));
        });
        if let Some(n) = &self.gpu_note {
            ui.label(format!("Relighting on the CPU: {n}"));
        }
        if let Some(m) = &self.message {
            ui.label(m);
        }
    }
}

/// A checkbox "automatic" and, when off, a logarithmic slider for the value.
pub(super) fn optional_slider(
    ui: &mut egui::Ui,
    value: &mut Option<f64>,
    auto_label: &str,
    label: &str,
    range: (f64, f64),
    fallback: f64,
) {
    let mut auto = value.is_none();
    ui.checkbox(&mut auto, auto_label);
    if auto {
        *value = None;
    } else {
        let mut v = value.unwrap_or(fallback.clamp(range.0, range.1));
        ui.add(
            egui::Slider::new(&mut v, range.0..=range.1)
                .logarithmic(true)
                .text(label),
        );
        *value = Some(v);
    }
}

pub(super) fn legend_bar(ui: &mut egui::Ui, s: &FalseColor, width: f32) {
    let (rect, _) = ui.allocate_exact_size(
        egui::vec2(width, LEGEND_HEIGHT as f32),
        egui::Sense::hover(),
    );
    let painter = ui.painter_at(rect.expand(20.0));
    let steps = 64;
    for k in 0..steps {
        let t0 = k as f32 / steps as f32;
        let c = color_at((k as f32 + 0.5) / steps as f32);
        let r = egui::Rect::from_min_max(
            egui::pos2(rect.left() + t0 * width, rect.top()),
            egui::pos2(
                rect.left() + (k + 1) as f32 / steps as f32 * width,
                rect.top() + 12.0,
            ),
        );
        painter.rect_filled(r, 0.0, egui::Color32::from_rgb(c[0], c[1], c[2]));
    }
    for v in s.ticks() {
        let x = rect.left() + s.position(v as f32) * width;
        painter.line_segment(
            [egui::pos2(x, rect.top()), egui::pos2(x, rect.top() + 14.0)],
            egui::Stroke::new(1.0, ui.visuals().text_color()),
        );
        painter.text(
            egui::pos2(x, rect.top() + 14.0),
            egui::Align2::CENTER_TOP,
            tick_label(v),
            egui::FontId::proportional(11.0),
            ui.visuals().text_color(),
        );
    }
    ui.label("luminance, cd/m² (log scale)");
}

pub(super) fn sky_name(m: SkyModel) -> String {
    match m {
        SkyModel::Physical => "physical: spectral clear sky".into(),
        SkyModel::Cie(k) => {
            let what = match k {
                1 => "overcast, steep gradation",
                2 => "overcast, steep, brighter towards the sun",
                3 => "overcast, moderate gradation",
                4 => "overcast, moderate, brighter towards the sun",
                5 => "uniform luminance",
                6 => "partly cloudy, no sun gradation",
                7 => "partly cloudy, brighter circumsolar",
                8 => "partly cloudy, rather uniform, distinct corona",
                9 => "partly cloudy, obscured sun",
                10 => "partly cloudy, brighter circumsolar",
                11 => "white-blue, distinct corona",
                12 => "clear, low turbidity (CIE standard)",
                13 => "clear, polluted atmosphere",
                14 => "cloudless turbid, broad corona",
                _ => "white-blue turbid, wide corona",
            };
            format!("CIE {k}: {what}")
        }
        SkyModel::Overcast => "overcast (Moon & Spencer)".into(),
        SkyModel::Uniform => "uniform".into(),
    }
}
