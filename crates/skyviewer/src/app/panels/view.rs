//! The view: the scene's cameras, opening a file, exporting the picture.

use super::super::*;
use skycore::scene::NamedCamera;

/// The view section; what it asks for comes back as an [`Action`].
pub(in crate::app) struct ViewPanel<'a> {
    /// The open scene's cameras (`None`: no scene).
    pub cameras: Option<&'a [NamedCamera]>,
    pub camera_name: &'a str,
    pub open_path: &'a mut String,
    pub export_path: &'a mut String,
}

impl ViewPanel<'_> {
    pub fn ui(&mut self, ui: &mut egui::Ui) -> Option<Action> {
        ui.heading("View");
        let mut action = None;
        if let Some(cameras) = self.cameras {
            let mut pick = None;
            egui::ComboBox::from_label("Camera")
                .selected_text(self.camera_name)
                .show_ui(ui, |ui| {
                    for c in cameras {
                        if ui
                            .selectable_label(self.camera_name == c.name, &c.name)
                            .clicked()
                        {
                            pick = Some((c.name.clone(), c.camera));
                        }
                    }
                });
            if let Some((name, cam)) = pick {
                action = Some(Action::Camera(name, cam));
            }
            ui.label("Drag the picture: left orbits, right pans, wheel dollies.");
        }
        ui.separator();
        ui.horizontal(|ui| {
            let label = ui.label("Open");
            ui.text_edit_singleline(self.open_path)
                .labelled_by(label.id);
            if ui.button("Open").clicked() {
                action = Some(Action::Open(PathBuf::from(self.open_path.trim())));
            }
        });
        ui.horizontal(|ui| {
            let label = ui.label("Export");
            ui.text_edit_singleline(self.export_path)
                .labelled_by(label.id);
        });
        ui.horizontal(|ui| {
            for (label, ext) in [("Export PNG", "png"), ("Export EXR", "exr")] {
                if ui.button(label).clicked() {
                    let p = PathBuf::from(self.export_path.trim()).with_extension(ext);
                    action = Some(Action::Export(p));
                }
            }
        });
        action
    }
}
