//! The scene's materials: each as authored, or a preset with its parameters.

use super::super::*;

/// The materials section: a choice and its sliders per scene material.
pub(in crate::app) struct MaterialPanel<'a> {
    /// The view's scene (`None`: no view yet).
    pub scene: Option<&'a Scene>,
    /// The choice per material (`None`: as authored).
    pub materials: &'a mut [Option<Shading>],
}

impl MaterialPanel<'_> {
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        ui.heading("Materials");
        let Some(scene) = self.scene else {
            ui.label("(no scene)");
            return;
        };
        for (i, m) in scene.materials.iter().enumerate() {
            let Some(choice) = self.materials.get_mut(i) else {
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
}
