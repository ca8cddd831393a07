//! `bounce` — interreflection at sensors on the demo and in the Sponza atrium: the bounce count
//! K against the time of a move, the memory, and the indirect light's error against the path
//! tracer (`paths` a sensor and source by scene, its own standard error reported beside).

#[allow(unused_imports)]
use super::*;
use rayon::prelude::*;
use skycore::bounce::{BounceParams, Bounces, PathJudge};
use skycore::pipeline::light::default_sampling;

/// Paths of the judge a sensor and source on the demo: its standard error (reported) is then
/// 0.1–0.3% of the indirect light, below a third of the 1% median target.
const DEMO_PATHS: usize = 1_000_000;

/// The same in the Sponza atrium, whose sensors gather light that bounced off far walls: at 1M
/// paths the judge's noise was 0.4–0.6% at K 2–4 (its overcast K 2 median moved between 0.8 and
/// 1.1% with the judge's seeds); at 4M it is 0.2–0.4%.
const SPONZA_PATHS: usize = 4_000_000;

pub(super) fn bounce_study(out: &Path) -> Result<()> {
    let assets = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    let mut table = Table::new(&[
        "scene",
        "sky",
        "K",
        "sensors",
        "patches",
        "memory MB",
        "precompute s",
        "move ms",
        "indirect / direct (median)",
        "max |error|",
        "median |error|",
        "judge's noise (median / max)",
    ]);
    let demo: Vec<(Vec3, Vec3)> = vec![
        (Vec3::new(-30.0, 0.75, -10.0), Vec3::Y),
        (Vec3::new(-37.0, 0.75, -17.0), Vec3::Y),
        (Vec3::new(7.0, 0.75, 25.0), Vec3::Y),
        (Vec3::new(-30.0, 2.0, -17.95), Vec3::Z),
        (Vec3::new(3.05, 2.0, 25.0), Vec3::X),
        (Vec3::new(10.95, 2.0, 25.0), Vec3::NEG_X),
    ];
    let sponza: Vec<(Vec3, Vec3)> = vec![
        (Vec3::new(0.0, 0.4, 0.0), Vec3::Y),
        (Vec3::new(6.0, 0.4, 1.5), Vec3::Y),
        (Vec3::new(-8.0, 0.4, -1.0), Vec3::Y),
        (Vec3::new(2.0, 0.4, 4.5), Vec3::Y),
        (Vec3::new(-4.0, 0.4, -4.5), Vec3::Y),
        (Vec3::new(0.0, 6.0, 3.5), Vec3::Y),
        (Vec3::new(0.0, 2.0, 0.0), Vec3::Z),
        (Vec3::new(0.0, 2.0, 0.0), Vec3::X),
    ];
    let sampling = default_sampling();
    let sun = Sun::from_degrees(50.0, 210.0)?;
    for (name, receivers, lambert, paths) in [
        ("demo.glb", demo, false, DEMO_PATHS),
        ("sponza_lod4.glb", sponza, true, SPONZA_PATHS),
    ] {
        let scene = Scene::load(&assets.join(name), 0.0)?;
        let tracer = Tracer::new(&scene)?;
        let shadings: Vec<Shading> = if lambert {
            vec![Shading::Lambert { albedo: 0.5 }; scene.materials.len()]
        } else {
            scene.materials.iter().map(Shading::from_material).collect()
        };
        let t = Instant::now();
        let mut b = Bounces::new(&scene, &tracer, &receivers, BounceParams::default(), 4)?;
        let pre = t.elapsed().as_secs_f64();
        let memory = (b.patches.bytes() + b.gather.bytes()) as f64 / 1e6;
        for (sky_name, model) in [
            ("cie:12", SkyModel::Cie(12)),
            ("overcast", SkyModel::Overcast),
        ] {
            let sky = Sky::with_default_scale(model, sun)?;
            let light = SunLight::for_sky(model, sun);
            let sensors: Vec<skycore::pipeline::sensors::Sensor> = receivers
                .iter()
                .map(|&(pos, normal)| skycore::pipeline::sensors::Sensor { pos, normal })
                .collect();
            let direct = skycore::pipeline::sensors::read(
                &tracer,
                scene.ray_offset(),
                &sensors,
                &sky,
                light.as_ref(),
                skycore::pipeline::sensors::Method::Basis {
                    degree: 16,
                    bands: 32,
                    visibility: VisibilityParams::standard(),
                },
            )?;
            for k in 1..=4 {
                b.bounces = k;
                let t = Instant::now();
                let ind = b.indirect(&tracer, &sky, &sampling, light.as_ref(), &shadings);
                let move_ms = 1e3 * t.elapsed().as_secs_f64();
                let judge = PathJudge {
                    scene: &scene,
                    tracer: &tracer,
                    shadings: &shadings,
                    sampling: &sampling,
                    bounces: k,
                    paths,
                };
                let reference: Vec<(f64, f64)> = judge
                    .receivers(&receivers, &sky, light.as_ref())?
                    .into_iter()
                    // The two estimates' standard errors (lux) as one, relative.
                    .map(|[(a, a_se), (c, c_se)]| {
                        (
                            a + c,
                            (a_se * a_se + c_se * c_se).sqrt() / (a + c).max(1e-30),
                        )
                    })
                    .collect();
                let mut noise: Vec<f64> = reference.iter().map(|r| 100.0 * r.1).collect();
                noise.sort_by(f64::total_cmp);
                let reference: Vec<f64> = reference.iter().map(|r| r.0).collect();
                let mut errors: Vec<f64> = (0..receivers.len())
                    .map(|i| (100.0 * ((ind.sky[i] + ind.sun[i]) / reference[i] - 1.0)).abs())
                    .collect();
                errors.sort_by(f64::total_cmp);
                let mut ratio: Vec<f64> = (0..receivers.len())
                    .map(|i| (ind.sky[i] + ind.sun[i]) / direct[i].total().max(1e-9))
                    .collect();
                ratio.sort_by(f64::total_cmp);
                table.row(vec![
                    name.trim_end_matches(".glb").to_string(),
                    sky_name.to_string(),
                    k.to_string(),
                    receivers.len().to_string(),
                    b.patches.patches.len().to_string(),
                    format!("{memory:.0}"),
                    format!("{pre:.1}"),
                    format!("{move_ms:.0}"),
                    format!("{:.2}", ratio[ratio.len() / 2]),
                    format!("{:.1}%", errors[errors.len() - 1]),
                    format!("{:.1}%", errors[errors.len() / 2]),
                    format!(
                        "{:.1}% / {:.1}%",
                        noise[noise.len() / 2],
                        noise[noise.len() - 1]
                    ),
                ]);
                eprintln!(
                    "bounce {name} {sky_name} K {k}: move {move_ms:.0} ms, max error {:.1}%",
                    errors[errors.len() - 1]
                );
            }
        }
    }
    table.write(
        out,
        "bounce",
        "Interreflection at sensors: bounces K against a move's time and the indirect light's error vs path tracing (1M paths a sensor and source on the demo, 4M in the atrium), sun 50° from 210°, Sponza at albedo 0.5, the demo's own materials",
    )
}

/// `bounce-image` (module docs of `bench`).
pub(super) fn image_study(out: &Path) -> Result<()> {
    use skycore::pipeline::gbuffer::SKY;
    use skycore::pipeline::indirect::ImageParams;
    use skycore::view::{BounceSpec, View, ViewSpec, precompute_view};
    let assets = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    let mut table = Table::new(&[
        "scene",
        "K",
        "pixels",
        "gather points",
        "patches",
        "basis precompute s (draft)",
        "bounce precompute s",
        "bounce MB",
        "bytes / pixel",
        "move ms (indirect ms)",
        "indirect / direct (median)",
        "median |error|",
        "p90 |error|",
        "max |error|",
    ]);
    let (w, h) = (512, 420);
    let sun = Sun::from_degrees(50.0, 210.0)?;
    let sampling = default_sampling();
    for (name, camera, lambert) in [
        ("demo.glb", None, false),
        ("sponza_lod4.glb", Some(Camera::sponza_atrium()), true),
    ] {
        let path = assets.join(name);
        let scene = std::sync::Arc::new(Scene::load(&path, 0.0)?);
        let tracer = std::sync::Arc::new(Tracer::new(&scene)?);
        let camera = match camera {
            Some(c) => c,
            None => *scene.camera("overview").context("the demo's overview")?,
        };
        let shadings: Vec<Shading> = if lambert {
            vec![Shading::Lambert { albedo: 0.5 }; scene.materials.len()]
        } else {
            scene.materials.iter().map(Shading::from_material).collect()
        };
        let spec = ViewSpec {
            scene: &scene,
            tracer: &tracer,
            scene_path: &path,
            north_deg: 0.0,
            camera,
            width: w,
            height: h,
            antialias: skycore::pipeline::precompute::Accuracy::Draft.antialias(),
            normal_tolerance_deg: 0.0,
            // The draft visibility: a move's time does not depend on it, and Sponza's
            // balanced basis at this size takes half an hour on two cores.
            params: {
                let mut p = PrecomputeParams::new(10, 16);
                p.visibility = skycore::pipeline::precompute::Accuracy::Draft.visibility();
                p
            },
            codebook: None,
            bounces: Some(BounceSpec {
                bounces: 4,
                params: BounceParams::default(),
                image: ImageParams::default(),
            }),
        };
        let (file, report) = precompute_view(&spec, &|_| {}, None)?;
        let br = report.bounces.context("bounces were asked for")?;
        let bounce_s = br.sample_s + br.gather_s + br.transfer_s;
        let bytes = file.bounces.as_ref().map_or(0, |b| b.bytes());
        let view = View::from_parts(scene.clone(), tracer.clone(), file, path.clone())?;
        let g = &view.file.gbuffer;
        let relighter = view.relighter(&shadings)?;
        let sky = Sky::with_default_scale(SkyModel::Cie(12), sun)?;
        let light = SunLight::for_sky(SkyModel::Cie(12), sun);
        let lighting = Lighting::new(sky.clone(), light, 10);
        let b = view.file.bounces.as_ref().expect("prepared");
        // Sample pixels: an 8 x 6 lattice of surface pixels.
        let samples: Vec<usize> = (0..6)
            .flat_map(|yy| {
                (0..8).map(move |xx| ((yy * 2 + 1) * h / 12) * w + (xx * 2 + 1) * w / 16)
            })
            .filter(|&i| g.index[i] != SKY)
            .collect();
        let direct = skycore::pipeline::sensors::read(
            &tracer,
            scene.ray_offset(),
            &samples
                .iter()
                .map(|&i| {
                    let s = &g.surfaces[g.index[i] as usize];
                    skycore::pipeline::sensors::Sensor {
                        pos: s.pos,
                        normal: s.normal,
                    }
                })
                .collect::<Vec<_>>(),
            &sky,
            light.as_ref(),
            skycore::pipeline::sensors::Method::Basis {
                degree: 16,
                bands: 32,
                visibility: VisibilityParams::standard(),
            },
        )?;
        for k in [0usize, 1, 2, 4] {
            let mut runs: Vec<(f64, f64)> = (0..3)
                .map(|_| {
                    view.relight(&relighter, &lighting, &shadings, k)
                        .map(|(_, t)| (t.total * 1e3, t.indirect * 1e3))
                })
                .collect::<skycore::Result<_>>()?;
            runs.sort_by(|a, b| a.0.total_cmp(&b.0));
            let (move_ms, indirect_ms) = runs[1];
            let (mut errors, mut ratio) = (Vec::new(), Vec::new());
            if k > 0 {
                let e = b.irradiance(&tracer, &lighting, &shadings, k)?;
                let judge = PathJudge {
                    scene: &scene,
                    tracer: &tracer,
                    shadings: &shadings,
                    sampling: &sampling,
                    bounces: k,
                    paths: 100_000,
                };
                let found: Vec<(f64, f64)> = samples
                    .par_iter()
                    .map(|&i| {
                        let si = g.index[i] as usize;
                        let s = &g.surfaces[si];
                        let (r, _) =
                            judge.indirect((s.pos, s.normal), &sky, light.as_ref(), si as u64);
                        (skycore::bounce::luminance(e[si]), r)
                    })
                    .collect();
                let floor = 0.05 * found.iter().map(|f| f.1).sum::<f64>() / found.len() as f64;
                for (j, (m, r)) in found.iter().enumerate() {
                    errors.push(100.0 * (m - r).abs() / r.max(floor));
                    ratio.push(r / direct[j].total().max(1e-9));
                }
                errors.sort_by(f64::total_cmp);
                ratio.sort_by(f64::total_cmp);
            }
            let q = |v: &[f64], f: f64| {
                v.get(((v.len() as f64 * f) as usize).min(v.len().max(1) - 1))
                    .copied()
            };
            let pct = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.1}%"));
            table.row(vec![
                name.trim_end_matches(".glb").to_string(),
                k.to_string(),
                g.surfaces.len().to_string(),
                (br.grid_points + br.own_points).to_string(),
                br.patches.to_string(),
                format!("{:.1}", report.basis),
                format!("{bounce_s:.1}"),
                format!("{:.0}", bytes as f64 / 1e6),
                format!("{:.0}", bytes as f64 / g.surfaces.len() as f64),
                format!("{move_ms:.0} ({indirect_ms:.0})"),
                q(&ratio, 0.5).map_or("-".into(), |x| format!("{x:.2}")),
                pct(q(&errors, 0.5)),
                pct(q(&errors, 0.9)),
                pct(errors.last().copied()),
            ]);
            eprintln!(
                "bounce-image {name} K {k}: move {move_ms:.0} ms (indirect {indirect_ms:.0} ms), median error {}",
                pct(q(&errors, 0.5))
            );
        }
    }
    table.write(
        out,
        "bounce_image",
        "Interreflection in images, 512 x 420: the bounce precompute (4 bounces prepared) against the basis, a move's time (sky + sun, CPU, median of 3) and the bounced light at 48 sample pixels vs path tracing (100k paths; a pixel judged against 5% of the samples' mean when dimmer), CIE clear sky, sun 50° from 210°; the demo's overview with its own materials, the Sponza atrium at albedo 0.5",
    )
}
