//! `bounce` — interreflection at sensors on the demo and in the Sponza atrium: the bounce count
//! K against the time of a move, the memory, and the indirect light's error against the path
//! tracer (200,000 paths a sensor and source).

#[allow(unused_imports)]
use super::*;
use rayon::prelude::*;
use skycore::bounce::{BounceParams, Bounces, path_traced_indirect};
use skycore::pipeline::light::default_sampling;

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
    for (name, receivers, lambert) in [("demo.glb", demo, false), ("sponza_lod4.glb", sponza, true)]
    {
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
                let dark = Sky::new(SkyModel::Uniform, sun, 0.0)?;
                let reference: Vec<f64> = receivers
                    .par_iter()
                    .enumerate()
                    .map(|(i, r)| {
                        let (a, _) = path_traced_indirect(
                            &scene,
                            &tracer,
                            &shadings,
                            *r,
                            &sky,
                            &sampling,
                            None,
                            k,
                            200_000,
                            7 * i as u64,
                        );
                        let (c, _) = match &light {
                            Some(l) => path_traced_indirect(
                                &scene,
                                &tracer,
                                &shadings,
                                *r,
                                &dark,
                                &sampling,
                                Some(l),
                                k,
                                200_000,
                                7 * i as u64 + 3,
                            ),
                            None => (0.0, 0.0),
                        };
                        a + c
                    })
                    .collect();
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
        "Interreflection at sensors: bounces K against a move's time and the indirect light's error vs path tracing (200k paths), sun 50° from 210°, Sponza at albedo 0.5, the demo's own materials",
    )
}
