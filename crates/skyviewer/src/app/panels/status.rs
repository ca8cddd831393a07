//! The status bar: the precompute's stage and progress, the last frame's timings and sizes.

use super::super::*;

/// The top bar.
pub(in crate::app) struct StatusBar<'a> {
    pub status: Status,
    pub stats: &'a FrameStats,
    /// Whether the GPU relights (else the CPU combines).
    pub on_gpu: bool,
    /// Why the CPU relights, if it does.
    pub gpu_note: Option<&'a str>,
    /// The last message (an export written ...).
    pub message: Option<&'a str>,
}

impl StatusBar<'_> {
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            match self.status.clone() {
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
            let s = self.stats;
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
                if self.on_gpu { "GPU" } else { "CPU combine" },
                if self.on_gpu { s.gpu_ms } else { s.combine_ms },
            ));
            if s.lobes_pending > 0 {
                ui.separator();
                ui.label(format!(
                    "narrow lobes: drafts, {} surfaces to trace",
                    s.lobes_pending
                ));
            }
            ui.separator();
            ui.label(format!(
                "basis {:.1} MB · GPU {:.1} MB",
                s.basis_bytes as f64 / 1e6,
                s.gpu_bytes as f64 / 1e6
            ));
        });
        if let Some(n) = self.gpu_note {
            ui.label(format!("Relighting on the CPU: {n}"));
        }
        if let Some(m) = self.message {
            ui.label(m);
        }
    }
}
