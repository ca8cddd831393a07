//! Interreflection: the patch method and the path tracer against the closed form of a sphere
//! open to a uniform sky, and against each other in real scenes.

use glam::Vec3;
use skycore::bounce::{BounceParams, Bounces, PathJudge, luminance};
use skycore::material::Shading;
use skycore::pipeline::light::default_sampling;
use skycore::scene::{Material, Scene, Tracer};
use skycore::sky::{Sky, SkyModel, Sun};
use std::f64::consts::PI;

/// A sphere of radius `r` about the origin, tessellated in `rings` x `2 rings` cells, with the
/// cap within `cap_deg` of the zenith left open.
fn open_sphere(r: f32, rings: usize, cap_deg: f64) -> Scene {
    let at = |i: usize, j: usize| {
        let t = i as f64 * PI / rings as f64;
        let p = j as f64 * PI / rings as f64;
        Vec3::new(
            (t.sin() * p.cos()) as f32,
            t.cos() as f32,
            (t.sin() * p.sin()) as f32,
        ) * r
    };
    let mut tris = Vec::new();
    for i in 0..rings {
        if ((i as f64 + 0.5) * 180.0 / rings as f64) < cap_deg {
            continue;
        }
        for j in 0..2 * rings {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            tris.push([a, b, c]);
            tris.push([a, c, d]);
        }
    }
    Scene::from_triangles(tris, Material::gltf_default())
}

/// The sphere's closed form: every interior point sees the opening with view factor
/// `F = (1 - cos cap) / 2` and the walls with `1 - F`, so a uniform sky of luminance `L` gives
/// the same direct irradiance `E_d = pi L F` everywhere, and `K` reflections off walls of
/// albedo `a` add `E_d Σ_{k=1..K} (a (1 - F))^k`.
#[test]
fn an_open_sphere_under_a_uniform_sky_bounces_as_its_closed_form() {
    let (cap, a, l) = (40.0f64, 0.8f64, 1000.0f64);
    let rings = 60;
    let scene = open_sphere(5.0, rings, cap);
    let tracer = Tracer::new(&scene).unwrap();
    // The open cap of the tessellation: the first kept ring's upper edge.
    let first = (0..rings)
        .find(|&i| (i as f64 + 0.5) * 180.0 / rings as f64 >= cap)
        .unwrap();
    let cap_t = first as f64 * PI / rings as f64;
    let f = (1.0 - cap_t.cos()) / 2.0;
    let e_d = PI * l * f;
    let sky = Sky::new(SkyModel::Uniform, Sun::from_degrees(45.0, 0.0).unwrap(), l).unwrap();
    let sampling = default_sampling();
    let shadings = [Shading::Lambert { albedo: a }];
    // Receivers on the inside of the lower half, facing the centre.
    let receivers: Vec<(Vec3, Vec3)> = [
        (180.0f64, 0.0f64),
        (150.0, 30.0),
        (120.0, 200.0),
        (100.0, 290.0),
    ]
    .iter()
    .map(|&(t, p)| {
        let (t, p) = (t.to_radians(), p.to_radians());
        let d = Vec3::new(
            (t.sin() * p.cos()) as f32,
            t.cos() as f32,
            (t.sin() * p.sin()) as f32,
        );
        (d * 4.99, -d)
    })
    .collect();
    let params = BounceParams {
        spacing: 0.25,
        rays: 512,
        gather_rays: 4096,
        ..Default::default()
    };
    let mut last = 0.0;
    for k in 1..=4 {
        let want = e_d * (1..=k).map(|j| (a * (1.0 - f)).powi(j as i32)).sum::<f64>();
        let b = Bounces::new(&scene, &tracer, &receivers, params, k).unwrap();
        let ind = b.indirect(&tracer, &sky, &sampling, None, &shadings);
        for (i, (&got, rec)) in ind.sky.iter().zip(&receivers).enumerate() {
            let judge = PathJudge {
                scene: &scene,
                tracer: &tracer,
                shadings: &shadings,
                sampling: &sampling,
                bounces: k,
                paths: 20_000,
            };
            let (pt, se) = judge.indirect(*rec, &sky, None, 11 + i as u64);
            println!(
                "K {k} receiver {i}: closed form {want:.2}, patches {got:.2} ({:+.2}%), path traced {pt:.2} ± {se:.2} ({:+.2}%)",
                100.0 * (got / want - 1.0),
                100.0 * (pt / want - 1.0)
            );
            assert!(
                (got - want).abs() < 0.03 * want,
                "patches: K {k} receiver {i}: {got} vs {want}"
            );
            assert!(
                (pt - want).abs() < 0.02 * want + 3.0 * se,
                "path tracer: K {k} receiver {i}: {pt} ± {se} vs {want}"
            );
            assert!(ind.sun[i] == 0.0);
        }
        let mean = ind.sky.iter().sum::<f64>() / ind.sky.len() as f64;
        // More bounces add light, by less each time (a (1 - F) < 1: energy never grows).
        assert!(mean > last);
        last = mean;
    }
}
/// Sensors in the Sponza atrium (grey albedo 0.5, CIE clear sky, sun at 50° from 210°, two
/// reflections): the patch method's indirect illuminance within the 3% of the path
/// tracer, plus three of the path tracer's standard errors (100,000 paths a part); and both see
/// the same ordering of bright and dim sensors. Measured: -0.7% .. +1.3% (docs/bounce.md).
#[test]
fn sponza_bounces_follow_the_path_tracer() {
    let scene = Scene::load(&skylight_tests::assets("sponza_lod4.glb"), 0.0).unwrap();
    let tracer = Tracer::new(&scene).unwrap();
    let sh = vec![Shading::Lambert { albedo: 0.5 }; scene.materials.len()];
    let sun = Sun::from_degrees(50.0, 210.0).unwrap();
    let sky = Sky::with_default_scale(SkyModel::Cie(12), sun).unwrap();
    let light = skycore::sun::SunLight::for_sky(SkyModel::Cie(12), sun).unwrap();
    let sampling = default_sampling();
    let receivers = [
        (Vec3::new(0.0, 0.4, 0.0), Vec3::Y),
        (Vec3::new(-8.0, 0.4, -1.0), Vec3::Y),
        (Vec3::new(2.0, 0.4, 4.5), Vec3::Y),
        (Vec3::new(0.0, 6.0, 3.5), Vec3::Y),
        (Vec3::new(0.0, 2.0, 0.0), Vec3::X),
    ];
    let b = Bounces::new(&scene, &tracer, &receivers, BounceParams::default(), 2).unwrap();
    let ind = b.indirect(&tracer, &sky, &sampling, Some(&light), &sh);
    let mut ours = Vec::new();
    let mut theirs = Vec::new();
    let judge = PathJudge {
        scene: &scene,
        tracer: &tracer,
        shadings: &sh,
        sampling: &sampling,
        bounces: 2,
        paths: 100_000,
    };
    for (i, r) in receivers.iter().enumerate() {
        let (a, ea) = judge.indirect(*r, &sky, None, 40 + i as u64);
        let dark = Sky::new(SkyModel::Uniform, sun, 0.0).unwrap();
        let (c, ec) = judge.indirect(*r, &dark, Some(&light), 80 + i as u64);
        let (x, y) = (ind.sky[i] + ind.sun[i], a + c);
        println!(
            "receiver {i}: patches {x:.1} lx vs paths {y:.1} ± {:.1} lx ({:+.1}%)",
            (ea * ea + ec * ec).sqrt(),
            100.0 * (x / y - 1.0)
        );
        let se = (ea * ea + ec * ec).sqrt();
        assert!(
            (x - y).abs() <= 0.03 * y + 3.0 * se,
            "receiver {i}: {x} vs {y} ± {se}"
        );
        ours.push(x);
        theirs.push(y);
    }
    for i in 0..ours.len() {
        for j in 0..ours.len() {
            if theirs[i] > 1.5 * theirs[j] {
                assert!(ours[i] > ours[j], "{i} vs {j}: {ours:?} / {theirs:?}");
            }
        }
    }
}

/// Image bounces (skycore::pipeline::indirect) on the demo's overview: the bounced light of
/// sample pixels against the path tracer at the same points (20,000 paths each), clear sky with
/// its sun and overcast, 2 and 4 bounces; and energy that grows with every bounce by less each
/// time (albedo < 1).
#[test]
fn demo_image_bounces_follow_the_path_tracer() {
    use skycore::pipeline::gbuffer::{GBuffer, SKY};
    use skycore::pipeline::indirect::{ImageBounces, ImageParams};
    use skycore::pipeline::light::Lighting;
    use skycore::sun::SunLight;
    let scene = Scene::load(&skylight_tests::assets("demo.glb"), 0.0).unwrap();
    let tracer = Tracer::new(&scene).unwrap();
    let cam = *scene.camera("overview").unwrap();
    let (w, h) = (160, 130);
    let g = GBuffer::trace(&scene, &tracer, cam, w, h).unwrap();
    let shadings: Vec<Shading> = scene.materials.iter().map(Shading::from_material).collect();
    let (ib, rep) = ImageBounces::new(
        &scene,
        &tracer,
        &g,
        // 2 m patches: the overview sees 2 km of paving (the default 0.5 m makes 312,000
        // patches and 25 s of transfers here).
        BounceParams {
            spacing: 2.0,
            ..Default::default()
        },
        ImageParams::default(),
        4,
    )
    .unwrap();
    eprintln!("{rep:?}");
    assert!(rep.grid_points > 0 && rep.patches > 0, "{rep:?}");
    let sun = Sun::from_degrees(50.0, 210.0).unwrap();
    let sampling = default_sampling();
    if std::env::var("PROBE").is_ok() {
        let sl = SunLight::for_sky(SkyModel::Cie(12), sun);
        let bins = skycore::bounce::bin_luminance(
            &Sky::with_default_scale(SkyModel::Cie(12), sun).unwrap(),
            &sampling,
        );
        let direct = ib.patches.direct(&tracer, &bins, sl.as_ref());
        for z in [50.2f32, 50.7, 51.5, 53.0] {
            let id = ib
                .patches
                .patch_at(Vec3::new(-3.1, 0.0, z), Vec3::Y)
                .unwrap() as usize;
            let p = &ib.patches.patches[id];
            eprintln!(
                "ground z {z}: patch {id} points {:?} normal {:?} E0 {:?}",
                p.points, p.normal, direct[id]
            );
        }
    }
    let mut errors = Vec::new();
    for model in [SkyModel::Cie(12), SkyModel::Cie(1)] {
        let sky = Sky::with_default_scale(model, sun).unwrap();
        let sl = SunLight::for_sky(model, sun);
        let lighting = Lighting::new(sky.clone(), sl, 10);
        let per_k: Vec<Vec<[f32; 3]>> = (0..=4)
            .map(|k| ib.irradiance(&tracer, &lighting, &shadings, k).unwrap())
            .collect();
        // Energy: every surface gains with each bounce, the image by less each time.
        let sums: Vec<f64> = per_k
            .iter()
            .map(|e| e.iter().map(|&x| luminance(x)).sum())
            .collect();
        for k in 1..=4 {
            for (a, b) in per_k[k - 1].iter().zip(&per_k[k]) {
                assert!(luminance(*b) >= luminance(*a) - 1e-6);
            }
        }
        for k in 2..=4 {
            assert!(
                sums[k] - sums[k - 1] < sums[k - 1] - sums[k - 2],
                "bounce {k} adds more than bounce {}: {sums:?}",
                k - 1
            );
        }
        for k in [2usize, 4] {
            let judge = PathJudge {
                scene: &scene,
                tracer: &tracer,
                shadings: &shadings,
                sampling: &sampling,
                bounces: k,
                paths: 20_000,
            };
            let mut found = Vec::new();
            for yy in 0..4 {
                for xx in 0..6 {
                    let (x, y) = ((xx * 2 + 1) * w / 12, (yy * 2 + 1) * h / 8);
                    let s = g.index[y * w + x];
                    if s == SKY {
                        continue;
                    }
                    let surf = &g.surfaces[s as usize];
                    let (r, se) =
                        judge.indirect((surf.pos, surf.normal), &sky, sl.as_ref(), s as u64);
                    let m = luminance(per_k[k][s as usize]);
                    if std::env::var("VERBOSE").is_ok() {
                        eprintln!(
                            "    ({x}, {y}) at {:?} n {:?}: {m:.1} vs {r:.1} lx",
                            surf.pos, surf.normal
                        );
                    }
                    found.push((m, r, se, x, y));
                }
            }
            // A pixel that gets little bounced light (a roof, the far paving) is judged
            // against 5% of the samples' mean, not its own value.
            let floor = 0.05 * found.iter().map(|f| f.1).sum::<f64>() / found.len() as f64;
            for (m, r, se, x, y) in found {
                let judge = r.max(floor);
                errors.push(((m - r) / judge, se / judge, model, k, x, y));
            }
        }
    }
    let mut abs: Vec<f64> = errors.iter().map(|e| e.0.abs()).collect();
    abs.sort_by(f64::total_cmp);
    let (median, p90, max) = (
        abs[abs.len() / 2],
        abs[abs.len() * 9 / 10],
        *abs.last().unwrap(),
    );
    eprintln!(
        "demo image bounces: {} pixels, median {:.2}%, p90 {:.2}%, max {:.2}%",
        abs.len(),
        100.0 * median,
        100.0 * p90,
        100.0 * max
    );
    if std::env::var("VERBOSE").is_ok() {
        for e in &errors {
            eprintln!(
                "  {:?} K {} ({}, {}): {:+.2}% ±{:.2}%",
                e.2,
                e.3,
                e.4,
                e.5,
                100.0 * e.0,
                100.0 * e.1
            );
        }
    }
    // Measured (docs/bounce.md): median 2.1%, p90 about 15%, max 37%. The worst are the far
    // paving, 100-200 m from the buildings whose walls light it: a few percent of 512 gather
    // rays (and of the path tracer's 20,000 paths, ±7-9%) reach them, and they get 2% of the
    // light of the courtyard.
    assert!(median < 0.03, "median {:.2}%", 100.0 * median);
    assert!(p90 < 0.2, "p90 {:.2}%", 100.0 * p90);
    assert!(max < 0.45, "max {:.2}%", 100.0 * max);
}

/// Image bounces (skycore::pipeline::indirect) at sample pixels against the path tracer.
/// Prints a table; run with `--ignored --nocapture` (measurement for docs/bounce.md).
#[test]
#[ignore]
fn image_bounces_measurement() {
    use skycore::pipeline::gbuffer::GBuffer;
    use skycore::pipeline::indirect::{ImageBounces, ImageParams};
    use skycore::pipeline::light::Lighting;
    use skycore::scene::Camera;
    use skycore::sun::SunLight;
    for (name, cam, albedo) in [
        ("demo.glb", None, None),
        ("sponza_lod4.glb", Some(Camera::sponza_atrium()), Some(0.5)),
    ] {
        if std::env::var("ONLY").is_ok_and(|o| !name.starts_with(&o)) {
            continue;
        }
        let scene = Scene::load(&skylight_tests::assets(name), 0.0).unwrap();
        let tracer = Tracer::new(&scene).unwrap();
        let cam = cam.unwrap_or_else(|| match std::env::var("CAM") {
            Ok(c) => *scene.camera(&c).unwrap(),
            Err(_) => scene.cameras[0].camera,
        });
        let (w, h) = (
            std::env::var("W").map_or(256, |v| v.parse().unwrap()),
            std::env::var("H").map_or(210, |v| v.parse().unwrap()),
        );
        let g = GBuffer::trace(&scene, &tracer, cam, w, h).unwrap();
        let shadings: Vec<Shading> = match albedo {
            Some(a) => vec![Shading::Lambert { albedo: a }; scene.materials.len()],
            None => scene.materials.iter().map(Shading::from_material).collect(),
        };
        let stride = std::env::var("STRIDE").map_or(4, |v| v.parse().unwrap());
        let rays = std::env::var("RAYS").map_or(512, |v| v.parse().unwrap());
        let t = std::time::Instant::now();
        let (ib, rep) = ImageBounces::new(
            &scene,
            &tracer,
            &g,
            BounceParams {
                spacing: std::env::var("SPACING").map_or(0.5, |v| v.parse().unwrap()),
                ..Default::default()
            },
            ImageParams { stride, rays },
            4,
        )
        .unwrap();
        eprintln!(
            "{name}: {w}x{h}, {} surfaces, {rep:?}, {:.1} MB, {:.2} s",
            g.surfaces.len(),
            ib.bytes() as f64 / 1e6,
            t.elapsed().as_secs_f64()
        );
        eprintln!(
            "  bytes: {:.0} a patch (with its transfers), {:.0} a gather point (its row), {:.0} a surface (links)",
            ib.patches.bytes() as f64 / ib.patches.patches.len() as f64,
            ib.gather.bytes() as f64 / ib.points.len() as f64,
            ib.links.bytes() as f64 / g.surfaces.len() as f64
        );
        let sun = Sun::from_degrees(50.0, 210.0).unwrap();
        let sky = Sky::new(SkyModel::Cie(12), sun, 8000.0).unwrap();
        let sl =
            SunLight::for_sky(SkyModel::Cie(12), sun).filter(|_| std::env::var("NOSUN").is_err());
        let lighting = Lighting::new(sky.clone(), sl, 10);
        for k in std::env::var("KS").map_or(vec![2usize, 4], |v| {
            v.split(',').map(|x| x.parse().unwrap()).collect()
        }) {
            let t = std::time::Instant::now();
            let e = ib.irradiance(&tracer, &lighting, &shadings, k).unwrap();
            let dt = t.elapsed().as_secs_f64();
            // Sample pixels: a 7 x 6 lattice of surface pixels.
            let mut errs = Vec::new();
            for yy in 0..6 {
                for xx in 0..7 {
                    let (x, y) = ((xx * 2 + 1) * w / 14, (yy * 2 + 1) * h / 12);
                    let s = g.index[y * w + x];
                    if s == skycore::pipeline::gbuffer::SKY {
                        continue;
                    }
                    let surf = &g.surfaces[s as usize];
                    let judge = PathJudge {
                        scene: &scene,
                        tracer: &tracer,
                        shadings: &shadings,
                        sampling: &default_sampling(),
                        bounces: k,
                        paths: std::env::var("PATHS").map_or(20_000, |v| v.parse().unwrap()),
                    };
                    let (r, se) =
                        judge.indirect((surf.pos, surf.normal), &sky, sl.as_ref(), s as u64);
                    let m = skycore::bounce::luminance(e[s as usize]);
                    errs.push(((m - r) / r, se / r, r));
                }
            }
            let mut abs: Vec<f64> = errs.iter().map(|e| e.0.abs()).collect();
            abs.sort_by(f64::total_cmp);
            eprintln!(
                "  K {k}: move {:.1} ms, {} pixels, median {:.1}%, p90 {:.1}%, max {:.1}%, mean signed {:+.1}%, ref noise median {:.1}%",
                dt * 1e3,
                abs.len(),
                100.0 * abs[abs.len() / 2],
                100.0 * abs[abs.len() * 9 / 10],
                100.0 * abs.last().unwrap(),
                100.0 * errs.iter().map(|e| e.0).sum::<f64>() / errs.len() as f64,
                100.0 * {
                    let mut n: Vec<f64> = errs.iter().map(|e| e.1).collect();
                    n.sort_by(f64::total_cmp);
                    n[n.len() / 2]
                }
            );
            if std::env::var("VERBOSE").is_ok() {
                for e in &errs {
                    eprintln!(
                        "    {:+.1}% ±{:.1}% of {:.0} lx",
                        100.0 * e.0,
                        100.0 * e.1,
                        e.2
                    );
                }
            }
        }
    }
}
