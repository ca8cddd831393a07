//! Small widgets the panels share.

use super::super::*;

/// A checkbox "automatic" and, when off, a logarithmic slider for the value.
pub(in crate::app) fn optional_slider(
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

pub(in crate::app) fn legend_bar(ui: &mut egui::Ui, s: &FalseColor, width: f32) {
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

pub(in crate::app) fn sky_name(m: SkyModel) -> String {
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
