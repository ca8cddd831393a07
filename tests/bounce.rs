//! Interreflection: the patch method and the path tracer against the closed form of a sphere
//! open to a uniform sky, and against each other in real scenes.

use glam::Vec3;
use skycore::bounce::{BounceParams, Bounces, path_traced_indirect};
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
            let (pt, se) = path_traced_indirect(
                &scene,
                &tracer,
                &shadings,
                *rec,
                &sky,
                &sampling,
                None,
                k,
                20_000,
                11 + i as u64,
            );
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
/// the same ordering of bright and dim sensors. Measured: -3.8% .. -1.0% (docs/bounce.md).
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
    let params = BounceParams {
        gather_rays: 16_384,
        ..Default::default()
    };
    let b = Bounces::new(&scene, &tracer, &receivers, params, 2).unwrap();
    let ind = b.indirect(&tracer, &sky, &sampling, Some(&light), &sh);
    let mut ours = Vec::new();
    let mut theirs = Vec::new();
    for (i, r) in receivers.iter().enumerate() {
        let (a, ea) = path_traced_indirect(
            &scene,
            &tracer,
            &sh,
            *r,
            &sky,
            &sampling,
            None,
            2,
            100_000,
            40 + i as u64,
        );
        let dark = Sky::new(SkyModel::Uniform, sun, 0.0).unwrap();
        let (c, ec) = path_traced_indirect(
            &scene,
            &tracer,
            &sh,
            *r,
            &dark,
            &sampling,
            Some(&light),
            2,
            100_000,
            80 + i as u64,
        );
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
