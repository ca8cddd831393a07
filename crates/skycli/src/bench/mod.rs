//! `skycli bench`: the speed / accuracy / memory trade, measured (docs/tradeoff.md).
//!
//! Parts (all by default), each writing `OUT/<part>.csv`, `OUT/<part>.md` and SVG plots:
//!
//! * `fig5` — the seed's Figure 5: RMS error of the truncated cosine series of the sky light
//!   luminance function `F(a, d)` at a horizontal point, CIE clear sky, sun 20 / 50 / 80°,
//!   diffuse and aluminium (Cook–Torrance at 675 nm), against N.
//! * `table1` — the seed's Table 1 in spirit: one basis precompute, then per-image times of the
//!   basis method and of the brute-force reference for tiles / aluminium walls under suns at
//!   20, 50 and 10°, with the speed-up and the error, measured in one run.
//! * `sweep` — N, bands, weight grid M, view-grid step and codebook size against precompute
//!   time, relight time, memory and max / RMS / p99 error against the reference.
//! * `scaling` — precompute and relight time against pixel count, triangle count (a generated
//!   city of 1k .. 1M triangles) and N.
//! * `annual` — a year of the bundled weather file at 250 .. 4000 sensors on the demo and in
//!   Sponza, stage by stage (not in `all`: run it by name).
//! * `bounce` — interreflection at sensors: K = 1..4 against a move's time and the error vs
//!   path tracing (not in `all`).
//! * `bounce-image` — interreflection in images: the demo's overview and the Sponza atrium at
//!   512 x 420, the bounce precompute against the direct one, memory per pixel and patch, a
//!   move's time for K = 0..4, the error at sample pixels vs path tracing (not in `all`).
//! * `antialias` — sub-samples a pixel side against the error vs a 4 x 4 supersampled render
//!   and the precompute, memory and relight costs, on the demo and in Sponza (not in `all`).

use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use glam::{DVec3, Vec3};
use skycore::brdf::{Brdf, CookTorrance};
use skycore::frame::LocalFrame;
use skycore::image::Image;
use skycore::material::{ALUMINIUM_SLOPE, Shading};
use skycore::pipeline::brute::{self, BruteParams};
use skycore::pipeline::gbuffer::GBuffer;
use skycore::pipeline::light::Lighting;
use skycore::pipeline::precompute::{
    BasisImage, LineMethod, PrecomputeParams, VisibilityParams, precompute,
};
use skycore::pipeline::relight::{LobeMode, Relighter};
use skycore::scene::{Camera, Material, Scene, Tracer};
use skycore::sky::{Sky, SkyModel, Sun};
use skycore::sun::SunLight;
use skycore::vq;
use skycore::weights::Integrand;

use crate::args::{BenchArgs, BenchPart};
use crate::commands::{ErrorStats, stats};
use crate::image_io::Luminance;

/// The machine and date, for every table.
fn stamp() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|x| x.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() as i64);
    let date = chrono::DateTime::from_timestamp(secs, 0)
        .map(|d| d.format("%Y-%m-%d").to_string())
        .unwrap_or_default();
    format!(
        "{cpu}, {cores} cores, {date}, skycli {}",
        env!("CARGO_PKG_VERSION")
    )
}

pub fn bench_cmd(a: BenchArgs) -> Result<()> {
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create output directory '{}'", a.out.display()))?;
    let parts = if a.parts.is_empty() || a.parts.contains(&BenchPart::All) {
        vec![
            BenchPart::Fig5,
            BenchPart::Sweep,
            BenchPart::Scaling,
            BenchPart::Table1,
            BenchPart::Colour,
        ]
    } else {
        a.parts.clone()
    };
    let scene_path = a
        .scene
        .clone()
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/demo.glb"));
    for p in parts {
        let t0 = Instant::now();
        match p {
            BenchPart::Fig5 => fig5(&a.out)?,
            BenchPart::Table1 => table1(&a.out, &scene_path, a.table_width, a.table_height)?,
            BenchPart::Sweep => sweep(&a.out, &scene_path, a.width, a.height)?,
            BenchPart::Scaling => scaling(&a.out, &scene_path)?,
            BenchPart::Colour => colour(&a.out, &scene_path)?,
            BenchPart::Annual => annual_study(&a.out)?,
            BenchPart::Bounce => bounce_study(&a.out)?,
            BenchPart::BounceImage => bounce::image_study(&a.out)?,
            BenchPart::Antialias => antialias::antialias_study(&a.out)?,
            BenchPart::All => unreachable!("expanded above"),
        }
        eprintln!("bench {p:?}: {:.1} s", t0.elapsed().as_secs_f64());
    }
    Ok(())
}

mod annual;
mod antialias;
mod bounce;
mod colour;
mod fig5;
mod report;
mod scaling;
mod shared;
mod sweep;
mod table1;

use annual::*;
use bounce::*;
use colour::*;
use fig5::*;
use report::*;
use scaling::*;
use shared::*;
use sweep::*;
use table1::*;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_error_falls_with_degree_and_is_small_for_a_smooth_function() {
        // Uniform sky on a Lambert surface: F is smooth, the error must fall monotonically
        // and be small by N = 8.
        let frame = LocalFrame::new(DVec3::Y).unwrap();
        let sky = Sky::new(
            SkyModel::Uniform,
            Sun::from_degrees(45.0, 0.0).unwrap(),
            1000.0,
        )
        .unwrap();
        let brdf = Brdf::lambert(1.0).unwrap();
        let it = Integrand::new(frame, DVec3::Y, &sky, &brdf);
        let e = series_rms(&it, 128, 10);
        for w in e.windows(2) {
            assert!(w[1] <= w[0] * 1.0001, "{e:?}");
        }
        assert!(e[7] < 0.01, "{e:?}");
    }

    #[test]
    fn city_has_the_promised_triangle_count() {
        assert_eq!(city(2, 3).triangles.len(), 2 + 10 * 4 * 9);
    }

    #[test]
    fn svg_chart_draws_every_series() {
        let s = svg_chart(
            "t",
            "x",
            "y",
            (false, true),
            &[
                ("a".into(), vec![(1.0, 1.0), (2.0, 0.1)]),
                ("b".into(), vec![(1.0, 2.0)]),
            ],
        );
        assert_eq!(s.matches("<polyline").count(), 2);
        assert!(s.starts_with("<svg") && s.trim_end().ends_with("</svg>"));
    }
}
