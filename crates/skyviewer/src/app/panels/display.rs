//! How the relit image is shown: a tone-mapped picture or false colour.

use super::super::*;

/// The display section: exposure, or the false-colour range.
pub(in crate::app) struct DisplayPanel<'a> {
    pub shown: &'a mut Shown,
    /// The false-colour range last set, kept while the range is automatic.
    pub false_range: &'a mut (f64, f64),
    /// The image shown, for the automatic exposure's value.
    pub image: Option<&'a Image>,
}

impl DisplayPanel<'_> {
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        ui.heading("Display");
        let mut false_colour = matches!(self.shown, Shown::FalseColor(_));
        ui.horizontal(|ui| {
            ui.radio_value(&mut false_colour, false, "Picture");
            ui.radio_value(&mut false_colour, true, "False colour (cd/m²)");
        });
        match (&mut *self.shown, false_colour) {
            (Shown::Picture(e), false) => {
                let mut auto = *e == Exposure::Auto;
                ui.checkbox(&mut auto, "Automatic exposure");
                let mut ev = match *e {
                    Exposure::Ev100(ev) => ev,
                    Exposure::Auto => self.image.map_or(12.0, skycore::display::auto_exposure),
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
                    *self.false_range = (s.min, s.max);
                }
                let (mut lo, mut hi) = *self.false_range;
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
                *self.false_range = (lo, hi);
                *f = if auto {
                    None
                } else {
                    FalseColor::new(lo, hi).ok()
                };
            }
            (v, true) => *v = Shown::FalseColor(None),
            (v, false) => *v = Shown::Picture(Exposure::Auto),
        }
    }
}
