//! The scene pipeline against independent answers: closed forms on open planes, a narrow
//! slot's sky fraction, exact box edges, the brute-force reference, and the demo scene and
//! Sponza end to end.

use glam::{DVec3, Vec3, Vec3A};
use skycore::basis::BandLayout;
use skycore::io::skyb::BasisFile;
use skycore::material::Shading;
use skycore::pipeline::brute::BruteParams;
use skycore::pipeline::gbuffer::GBuffer;
use skycore::pipeline::light::Lighting;
use skycore::pipeline::precompute::{
    BandSampling, LineMethod, PrecomputeParams, VisibilityParams, point_visibility, precompute,
};
use skycore::pipeline::relight::{Evaluation, LobeMode, LobeRule, Relighter};
use skycore::pipeline::sensors::{Method, Reading, Sensor, read};
use skycore::scene::{Camera, Material, Scene, Tracer};
use skycore::sky::{Sky, SkyModel, Sun};
use skycore::sun::SunLight;
use skycore::test_util::{Aabb, box_triangles};
use skycore::visibility::MarchParams;
use skycore::vq;
use skylight_tests::{
    assets, basis_of, demo_view, demo_view_antialiased, reference_image, reference_image_with,
};
use std::f64::consts::PI;

fn basis(degree: usize) -> Method {
    Method::Basis {
        degree,
        bands: 32,
        visibility: VisibilityParams::default(),
    }
}

fn scene_of(boxes: &[Aabb]) -> (Scene, Tracer) {
    let tris = boxes.iter().flat_map(box_triangles).collect();
    let scene = Scene::from_triangles(tris, Material::gltf_default());
    let tracer = Tracer::new(&scene).unwrap();
    (scene, tracer)
}

fn uniform(lz: f64) -> Sky {
    Sky::new(
        SkyModel::Uniform,
        Sun::from_degrees(45.0, 180.0).unwrap(),
        lz,
    )
    .unwrap()
}

#[test]
fn open_planes_match_closed_forms() {
    // A small box far below: nothing above the horizon of the sensors.
    let (scene, tracer) = scene_of(&[Aabb::new(DVec3::splat(-1.0), DVec3::new(1.0, -0.5, 1.0))]);
    let up = Sensor {
        pos: Vec3::ZERO,
        normal: Vec3::Y,
    };
    let south = Sensor {
        pos: Vec3::ZERO,
        normal: Vec3::Z,
    };
    let lz = 1000.0;
    for method in [
        basis(16),
        Method::Reference(BruteParams {
            k: 64,
            ..BruteParams::default()
        }),
    ] {
        let r = read(
            &tracer,
            scene.ray_offset(),
            &[up, south],
            &uniform(lz),
            None,
            method,
        )
        .unwrap();
        // Uniform sky: E = pi L on a roof, pi L / 2 on a wall (the lower half sees no sky).
        assert!(
            (r[0].sky / (PI * lz) - 1.0).abs() < 1e-3,
            "{method:?} {:?}",
            r[0]
        );
        assert!(
            (r[1].sky / (PI * lz / 2.0) - 1.0).abs() < 2e-3,
            "{method:?} {:?}",
            r[1]
        );
        // Traditional overcast: E_h = 7 pi Lz / 9 (Moon & Spencer).
        let sun = Sun::from_degrees(30.0, 180.0).unwrap();
        let overcast = Sky::new(SkyModel::Overcast, sun, lz).unwrap();
        let r = read(&tracer, scene.ray_offset(), &[up], &overcast, None, method).unwrap();
        assert!(
            (r[0].sky / (7.0 * PI * lz / 9.0) - 1.0).abs() < 1e-3,
            "{method:?} {:?}",
            r[0]
        );
    }
    // Direct sun on the roof: E_vn sin(altitude), exactly.
    let sun = Sun::from_degrees(35.0, 200.0).unwrap();
    let light = SunLight::for_sky(SkyModel::Cie(12), sun).unwrap();
    let sky = Sky::with_default_scale(SkyModel::Cie(12), sun).unwrap();
    let r = read(
        &tracer,
        scene.ray_offset(),
        &[up],
        &sky,
        Some(&light),
        basis(10),
    )
    .unwrap();
    let expected = light.illuminance * 35f64.to_radians().sin();
    assert!(
        (r[0].sun / expected - 1.0).abs() < 1e-6,
        "{} vs {expected}",
        r[0].sun
    );
}

#[test]
fn a_narrow_slot_sees_its_sky_fraction() {
    // Two 2 km walls, 10 m high, 2 m apart, along z; a sensor on the floor between them sees
    // the sky through a slot of half-angle beta, tan(beta) = 1 / 10. For an infinite slot a
    // horizontal receiver under a uniform sky gets E = pi L sin(beta) (configuration factor
    // of a strip, (sin b2 - sin b1) / 2, summed over both sides); the ends 1 km away add
    // about 1e-5 of it.
    let (scene, tracer) = scene_of(&[
        Aabb::new(
            DVec3::new(-3.0, 0.0, -1000.0),
            DVec3::new(-1.0, 10.0, 1000.0),
        ),
        Aabb::new(DVec3::new(1.0, 0.0, -1000.0), DVec3::new(3.0, 10.0, 1000.0)),
    ]);
    let sensor = Sensor {
        pos: Vec3::new(0.0, 0.0, 0.0),
        normal: Vec3::Y,
    };
    let exact = PI * 1000.0 * (0.1f64).atan().sin();
    for (method, tol) in [
        (basis(16), 0.01),
        (
            Method::Reference(BruteParams {
                k: 128,
                ..BruteParams::default()
            }),
            0.005,
        ),
    ] {
        let r = read(
            &tracer,
            scene.ray_offset(),
            &[sensor],
            &uniform(1000.0),
            None,
            method,
        )
        .unwrap();
        let rel = r[0].sky / exact - 1.0;
        assert!(
            rel.abs() < tol,
            "{method:?}: {} vs {exact} ({:+.3}%)",
            r[0].sky,
            100.0 * rel
        );
    }
}

#[test]
fn section_ends_sit_on_the_box_edge() {
    // A wall x in [2, 4], 10 m high, 100 m long, east of a roof point at the origin. On the
    // line of tilt d (frame x = east, y = north, z = up) the direction is
    // (cos a, sin a sin d, -sin a cos d): it clears the wall's top edge when
    // 2 tan a sin d = 10, so the visible section starts at a = atan(5 / sin d).
    let (scene, tracer) = scene_of(&[Aabb::new(
        DVec3::new(2.0, 0.0, -50.0),
        DVec3::new(4.0, 10.0, 50.0),
    )]);
    let layout = BandLayout::uniform(32).unwrap();
    for lines in [LineMethod::Rays, LineMethod::Planes] {
        let params = VisibilityParams {
            lines,
            march: MarchParams::default(),
            sampling: BandSampling::Centre,
        };
        let (vis, _) = point_visibility(
            &tracer,
            Vec3::ZERO,
            Vec3::Y,
            scene.ray_offset(),
            &layout,
            params,
        )
        .unwrap();
        let mut checked = 0;
        for b in &vis.bands {
            let d = 0.5 * (b.d_lo + b.d_hi);
            if !(0.3..PI - 0.3).contains(&d) {
                continue; // there the wall's ends, not its top, bound the view
            }
            let exact = (5.0 / d.sin()).atan();
            let start = b.sections[0].0;
            assert!(
                (start - exact).abs() < 1e-3,
                "{lines:?} d = {d}: {start} vs {exact}"
            );
            checked += 1;
        }
        assert!(checked > 20);
    }
}

/// Sky illuminance of the method within `tol` (relative) of the reference at every sensor.
fn assert_agree(method: &[Reading], reference: &[Reading], tol: f64, what: &str) {
    for (i, (a, b)) in method.iter().zip(reference).enumerate() {
        let rel = a.sky / b.sky - 1.0;
        assert!(
            rel.abs() < tol,
            "{what} sensor {i}: {} vs {} ({:+.2}%)",
            a.sky,
            b.sky,
            100.0 * rel
        );
    }
}

/// The demo scene with diffuse presets (the glossy facade is reported separately).
fn diffuse(scene: &Scene) -> Vec<Shading> {
    scene
        .materials
        .iter()
        .map(|_| Shading::Lambert { albedo: 0.5 })
        .collect()
}

#[test]
fn sensors_agree_between_basis_and_reference_among_occluders() {
    let scene = Scene::load(&assets("demo.glb"), 0.0).unwrap();
    let tracer = Tracer::new(&scene).unwrap();
    // Canyon walls at several heights, the canyon floor, the courtyard, the tower's foot.
    let sensors: Vec<Sensor> = [
        ([3.01, 2.0, 25.0], [1.0, 0.0, 0.0]),
        ([3.01, 9.0, 25.0], [1.0, 0.0, 0.0]),
        ([10.99, 5.0, 10.0], [-1.0, 0.0, 0.0]),
        ([7.0, 0.0, 25.0], [0.0, 1.0, 0.0]),
        ([7.0, 0.0, 2.0], [0.0, 1.0, 0.0]),
        ([-30.0, 0.0, -10.0], [0.0, 1.0, 0.0]),
        ([-30.0, 3.0, -17.99], [0.0, 0.0, 1.0]),
        ([30.0, 0.0, -24.0], [0.0, 1.0, 0.0]),
        ([30.0, 20.0, -24.99], [0.0, 0.0, 1.0]),
    ]
    .iter()
    .map(|(p, n)| Sensor {
        pos: Vec3::from_array(*p),
        normal: Vec3::from_array(*n),
    })
    .collect();
    for model in [SkyModel::Cie(12), SkyModel::Overcast] {
        let sun = Sun::from_degrees(40.0, 200.0).unwrap();
        let sky = Sky::with_default_scale(model, sun).unwrap();
        let m = read(&tracer, scene.ray_offset(), &sensors, &sky, None, basis(16)).unwrap();
        let r = read(
            &tracer,
            scene.ray_offset(),
            &sensors,
            &sky,
            None,
            Method::Reference(BruteParams {
                k: 128,
                ..BruteParams::default()
            }),
        )
        .unwrap();
        assert_agree(&m, &r, 0.02, &model.to_string());
    }
}

#[test]
fn demo_image_matches_the_brute_force_reference() {
    let (scene, tracer, g) = demo_view(64, 52);
    let params = PrecomputeParams::new(16, 32);
    let b = precompute(&tracer, &g, scene.ray_offset(), params, &|_, _| {}).unwrap();
    let shadings = diffuse(&scene);
    let sun = Sun::from_degrees(40.0, 200.0).unwrap();
    let light = Lighting::new(
        Sky::with_default_scale(SkyModel::Cie(12), sun).unwrap(),
        None,
        16,
    );
    let relighter = Relighter::new(&g, &b, &tracer, scene.ray_offset(), &shadings).unwrap();
    let (img, _) = relighter.relight(&light).unwrap();
    let reference = reference_image(&scene, &tracer, &g, &shadings, &light);
    let mut worst: f64 = 0.0;
    for i in 0..img.rgb.len() {
        if img.surface[i] {
            let (a, r) = (img.luminance(i) as f64, reference.luminance(i) as f64);
            worst = worst.max((a / r - 1.0).abs());
        } else {
            assert_eq!(img.rgb[i], reference.rgb[i], "sky pixels show the same sky");
        }
    }
    // Diffuse target (issue 3): max relative error <= 2% at N = 16, 32 bands. The reference's
    // own error at K = 64 is below 0.6% (docs/pipeline.md).
    assert!(worst < 0.02, "max relative error {:.3}%", 100.0 * worst);
}

/// The CIE clear sky (type 12) with its sun at `alt` / `az` degrees, relit at degree `n`.
fn clear_sky(alt: f64, az: f64, n: usize) -> Lighting {
    let sun = Sun::from_degrees(alt, az).unwrap();
    Lighting::new(
        Sky::with_default_scale(SkyModel::Cie(12), sun).unwrap(),
        SunLight::for_sky(SkyModel::Cie(12), sun),
        n,
    )
}

/// A relighter of view `g` with narrow lobes as `mode` says.
fn relighter_with<'a>(
    scene: &Scene,
    tracer: &'a Tracer,
    g: &'a GBuffer,
    b: &'a skycore::pipeline::precompute::BasisImage,
    shadings: &[Shading],
    mode: LobeMode,
) -> Relighter<'a> {
    Relighter::with_lobes(g, b, tracer, scene.ray_offset(), shadings, 1.0, mode).unwrap()
}

/// Relative luminance error of `a` against `reference` over the reference's lit surface pixels
/// (at least 1% of its mean, as `skycli bench table1` reports): (max, RMS).
fn lit_errors(a: &skycore::image::Image, reference: &skycore::image::Image) -> (f64, f64) {
    let surface: Vec<usize> = (0..a.rgb.len()).filter(|&i| reference.surface[i]).collect();
    let mean = surface
        .iter()
        .map(|&i| reference.luminance(i) as f64)
        .sum::<f64>()
        / surface.len() as f64;
    let rel: Vec<f64> = surface
        .iter()
        .filter(|&&i| reference.luminance(i) as f64 >= 0.01 * mean)
        .map(|&i| {
            let (x, r) = (a.luminance(i) as f64, reference.luminance(i) as f64);
            (x - r).abs() / r
        })
        .collect();
    let max = rel.iter().copied().fold(0.0, f64::max);
    let rms = (rel.iter().map(|x| x * x).sum::<f64>() / rel.len() as f64).sqrt();
    (max, rms)
}

/// The demo's materials with its four wall materials (brick, concrete, plaster, the metal
/// facade) the aluminium preset: the seed's Figure 7 d-f.
fn aluminium_walls(scene: &Scene) -> Vec<Shading> {
    let walls = ["brick", "concrete", "plaster", "metal"];
    scene
        .materials
        .iter()
        .map(|m| {
            if walls.contains(&m.name.as_str()) {
                Shading::parse_preset("aluminium").unwrap()
            } else {
                Shading::from_material(m)
            }
        })
        .collect()
}

#[test]
fn aluminium_walls_match_the_brute_force_at_the_defaults() {
    // The seed's Figure 7(f) in small: the demo's four wall materials aluminium (Beckmann
    // slope 0.15, spectral), N = 10, 32 bands, CIE clear sky with the sun at 10 degrees. The
    // glossy issue's target: max <= 5%, RMS <= 0.5% over lit pixels. The walls' lobes are
    // sampled per surface (`pipeline::lobes`); the weight table alone is far off.
    let (scene, tracer, g) = demo_view(64, 52);
    let b = basis_of(&scene, &tracer, &g, 10, 32);
    let shadings = aluminium_walls(&scene);
    let light = clear_sky(10.0, 260.0, 10);
    let reference = reference_image(&scene, &tracer, &g, &shadings, &light);
    let relit = |mode| {
        let r = relighter_with(&scene, &tracer, &g, &b, &shadings, mode);
        r.relight(&light).unwrap().0
    };
    let (max, rms) = lit_errors(&relit(LobeMode::Sampled), &reference);
    let (table_max, table_rms) = lit_errors(&relit(LobeMode::Table), &reference);
    // Measured 2026-12-18: sampled 2.9% max, 0.34% RMS; the table alone 97% and 3.6%. The
    // reference at K = 64 moves by under a third of the target against K = 128
    // (docs/pipeline.md, "Narrow lobes").
    assert!(
        max < 0.05 && rms < 0.005,
        "sampled lobes: max {:.2}%, RMS {:.3}%",
        100.0 * max,
        100.0 * rms
    );
    assert!(
        table_max > 0.2 && table_rms > 0.01,
        "the weight table alone: max {:.2}%, RMS {:.3}% (it was 97% and 3.6%)",
        100.0 * table_max,
        100.0 * table_rms
    );
}

#[test]
fn glossy_dielectric_walls_match_the_brute_force_at_the_defaults() {
    // The demo's walls polished: brick and concrete as glTF dielectrics of roughness 0.3 with
    // their own base colours, plaster and the metal facade black (base 0.02), N = 10, 32
    // bands, CIE clear sky with the sun at 10 degrees. The dielectrics' lobes are sampled
    // per surface and the table keeps their smooth parts (`pipeline::lobes`); white walls seen
    // at n·v above about 0.5 take one sample a cluster (their lobe is under a tenth of the
    // light).
    let (scene, tracer, g) = demo_view(64, 52);
    let b = basis_of(&scene, &tracer, &g, 10, 32);
    let shadings: Vec<Shading> = scene
        .materials
        .iter()
        .map(|m| match m.name.as_str() {
            "brick" | "concrete" => Shading::Gltf {
                metallic: 0.0,
                roughness: 0.3,
            },
            "plaster" | "metal" => Shading::parse_preset("gltf:0.02,0,0.3").unwrap(),
            _ => Shading::from_material(m),
        })
        .collect();
    let light = clear_sky(10.0, 260.0, 10);
    // The judge with the lobe (GGX alpha 0.09) on its refined grid, converged (below).
    let params = BruteParams {
        k: 200,
        ..BruteParams::default()
    };
    let reference = reference_image_with(&scene, &tracer, &g, &shadings, &light, params);
    let relit = |mode| {
        let r = relighter_with(&scene, &tracer, &g, &b, &shadings, mode);
        r.relight(&light).unwrap().0
    };
    let (max, rms) = lit_errors(&relit(LobeMode::Sampled), &reference);
    let (table_max, table_rms) = lit_errors(&relit(LobeMode::Table), &reference);
    // Measured 2026-12-18: sampled 1.95% max, 0.28% RMS; the table alone 21% and 0.74%. The
    // judge: three wall pixels that reflect the low sun's aureole move by 20% from K = 70
    // (the lobe just on its grid) to K = 140 and by under 1 point from there to K = 200,
    // where the sampled image is within 1.95% of it (2.7% at K = 140).
    assert!(
        max < 0.03 && rms < 0.005,
        "sampled lobes: max {:.2}%, RMS {:.3}%",
        100.0 * max,
        100.0 * rms
    );
    assert!(
        table_max > 0.1,
        "the weight table alone: max {:.2}%, RMS {:.3}% (it was 21% and 0.74%)",
        100.0 * table_max,
        100.0 * table_rms
    );
}

#[test]
fn traced_lobes_are_kept_across_relighters_of_a_view() {
    // Two relighters that share a lobe cache: the second changes another material (the roof to
    // Lambert) and keeps the aluminium walls, so it reuses their traced lobes; its image equals
    // that of a relighter that traces them afresh, to the bit.
    let (scene, tracer, g) = demo_view(48, 40);
    let b = basis_of(&scene, &tracer, &g, 6, 16);
    let alu = Shading::parse_preset("aluminium").unwrap();
    let first = aluminium_walls(&scene);
    let mut second = first.clone();
    let other = (0..second.len())
        .find(|&i| second[i] != alu)
        .expect("a material that is not a wall");
    second[other] = Shading::Lambert { albedo: 0.3 };
    let light = clear_sky(30.0, 150.0, 6);
    let make =
        |shadings: &[Shading]| relighter_with(&scene, &tracer, &g, &b, shadings, LobeMode::Sampled);
    let cache = std::sync::Arc::new(skycore::pipeline::lobes::LobeCache::default());
    let mut a = make(&first);
    a.set_lobe_cache(cache.clone());
    a.relight(&light).unwrap();
    let traced = a.lobe_stats().unwrap();
    assert!(traced.surfaces > 0 && traced.reused == 0, "{traced:?}");
    let mut reuse = make(&second);
    reuse.set_lobe_cache(cache);
    let (kept, _) = reuse.relight(&light).unwrap();
    let stats = reuse.lobe_stats().unwrap();
    // Every aluminium material's lobes came from the cache.
    let alu_materials = first.iter().filter(|s| **s == alu).count();
    assert!(alu_materials > 0);
    assert_eq!(stats.reused, alu_materials);
    assert_eq!(stats.surfaces, traced.surfaces);
    let (fresh, _) = make(&second).relight(&light).unwrap();
    assert!(kept.rgb == fresh.rgb, "reused lobes changed the image");
}

#[test]
fn progressive_lobes_end_as_the_full_trace() {
    // A progressive relighter (the viewer's) starts with drafts of its aluminium walls' lobes
    // (one ray a cluster), close to the full trace; refined a run at a time, it ends with the
    // same image as a relighter that traces in full at once, to the bit, and leaves the full
    // sets in the cache.
    let (scene, tracer, g) = demo_view(96, 78);
    let b = basis_of(&scene, &tracer, &g, 6, 16);
    let shadings = aluminium_walls(&scene);
    let light = clear_sky(30.0, 150.0, 6);
    let make = || relighter_with(&scene, &tracer, &g, &b, &shadings, LobeMode::Sampled);
    let (full, _) = make().relight(&light).unwrap();
    let cache = std::sync::Arc::new(skycore::pipeline::lobes::LobeCache::default());
    let mut p = make();
    p.set_lobe_cache(cache.clone());
    p.set_progressive_lobes(true);
    let (draft, _) = p.relight(&light).unwrap();
    let pending = p.lobes_pending();
    let surfaces = p.lobe_stats().unwrap().surfaces;
    assert!(
        pending > 1024,
        "{pending} surfaces pending: too few for several runs"
    );
    // Measured 2026-12-18: the draft against the full trace max 63% (a pixel beside an edge
    // of its lobe), RMS 4.4% over lit pixels: a preview.
    let (max, rms) = lit_errors(&draft, &full);
    assert!(
        max > 0.0 && max < 1.0 && rms < 0.06,
        "draft: max {max}, RMS {rms}"
    );
    // One run at a time (a zero budget still traces one), moves in between.
    let mut steps = 0;
    while p.refine_lobes(&light, std::time::Duration::ZERO).unwrap() > 0 {
        steps += 1;
        p.relight(&light).unwrap();
    }
    assert!(steps >= 1 && p.lobes_pending() == 0);
    let (done, _) = p.relight(&light).unwrap();
    assert!(
        done.rgb == full.rgb,
        "the refined lobes differ from the full trace"
    );
    let stats = p.lobe_stats().unwrap();
    assert!(
        stats.pending == 0 && stats.surfaces >= surfaces / 2,
        "{stats:?}"
    );
    // The next relighter of the view finds them whole.
    let mut next = make();
    next.set_lobe_cache(cache);
    next.set_progressive_lobes(true);
    let (again, _) = next.relight(&light).unwrap();
    assert!(next.lobes_pending() == 0 && again.rgb == full.rgb);
}

/// A basis file of the demo scene for `g` and `b`.
fn demo_file(
    scene: &Scene,
    g: GBuffer,
    b: skycore::pipeline::precompute::BasisImage,
    store_gbuffer: bool,
) -> BasisFile {
    BasisFile {
        scene_path: "demo.glb".into(),
        scene_hash: scene.hash(),
        north_deg: 0.0,
        normal_tolerance_deg: 0.0,
        offset: scene.ray_offset(),
        gbuffer_hash: skycore::io::skyb::gbuffer_hash(&g),
        gbuffer: g,
        store_gbuffer,
        basis: b,
        bounces: None,
    }
}

/// The file's bytes, checked to read back equal to it (the ray count is not stored).
fn round_trip(file: &BasisFile) -> Vec<u8> {
    let bytes = file.to_bytes();
    let mut back = BasisFile::from_bytes(&bytes).unwrap();
    back.basis.rays = file.basis.rays;
    assert_eq!(&back, file);
    bytes
}

/// Makes a damaged file's payload checksum match again, so the damage reaches the readers.
fn recrc(b: &mut [u8]) {
    let head = u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize;
    let n = b.len();
    let crc = crc32fast::hash(&b[20 + head..n - 4]);
    b[n - 4..].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn basis_files_round_trip_and_reject_damage() {
    let (scene, tracer, g) = demo_view(24, 20);
    let b = basis_of(&scene, &tracer, &g, 6, 8);
    let file = demo_file(&scene, g, b, true);
    let bytes = round_trip(&file);
    // Truncated anywhere, a flipped byte anywhere, trailing bytes: each a clear error.
    for cut in [0, 7, 15, 40, bytes.len() / 2, bytes.len() - 1] {
        let e = BasisFile::from_bytes(&bytes[..cut]).unwrap_err();
        assert!(
            e.contains("truncated") || e.contains("magic"),
            "cut {cut}: {e}"
        );
    }
    for at in [9, 30, 200, bytes.len() / 2, bytes.len() - 2] {
        let mut bad = bytes.clone();
        bad[at] ^= 0x40;
        assert!(BasisFile::from_bytes(&bad).is_err(), "flip at {at}");
    }
    let mut long = bytes.clone();
    long.push(0);
    assert!(
        BasisFile::from_bytes(&long)
            .unwrap_err()
            .contains("unexpected bytes")
    );
    // A file of an older build (version 3: the seed's per-normal local frame) is refused by
    // name, before anything else is read.
    let mut old = bytes.clone();
    old[8..12].copy_from_slice(&3u32.to_le_bytes());
    let e = BasisFile::from_bytes(&old).unwrap_err();
    assert!(
        e.contains("format version 3 is not supported") && e.contains("run precompute again"),
        "{e}"
    );
}

/// A file with bounces reads back equal, and damage to its bounce section is one clear error
/// (never a panic), even when the checksum is made to match.
#[test]
fn basis_files_with_bounces_round_trip_and_reject_damage() {
    use skycore::bounce::BounceParams;
    use skycore::pipeline::indirect::{ImageBounces, ImageParams};
    let (scene, tracer, g) = demo_view(24, 20);
    let b = basis_of(&scene, &tracer, &g, 4, 8);
    let params = BounceParams {
        spacing: 4.0,
        rays: 32,
        ..Default::default()
    };
    let image = ImageParams {
        stride: 4,
        rays: 32,
    };
    let (ib, _) = ImageBounces::new(&scene, &tracer, &g, params, image, 2).unwrap();
    let mut file = demo_file(&scene, g, b, true);
    file.bounces = Some(ib);
    let bytes = round_trip(&file);
    let section = skycore::io::skyb::bounce_bytes(file.bounces.as_ref().unwrap()).len();
    let start = bytes.len() - 4 - section;
    // Flips through the section with a matching checksum: refused or read, never a panic; a
    // count or index made huge is refused.
    let mut refused = 0;
    for k in 0..400 {
        let at = start + (k * 7919) % section;
        let mut bad = bytes.clone();
        bad[at] ^= 0xff;
        recrc(&mut bad);
        if let Err(e) = BasisFile::from_bytes(&bad) {
            assert!(!e.is_empty());
            refused += 1;
        }
    }
    assert!(refused > 100, "{refused} of 400 damaged sections refused");
    let mut bad = bytes.clone();
    bad[start..start + 4].copy_from_slice(&99u32.to_le_bytes());
    recrc(&mut bad);
    let e = BasisFile::from_bytes(&bad).unwrap_err();
    assert!(e.contains("bounces"), "{e}");

    // The open-sky flags end the section, a byte a patch: some patches of the demo's ground
    // see open sky; a flag that is neither 0 nor 1 is refused.
    let ib = file.bounces.as_ref().unwrap();
    let n = ib.patches.patches.len();
    let open = (0..n).filter(|&i| ib.patches.is_open(i)).count();
    assert!(
        open > 0 && open < n,
        "{open} of {n} patches keep their blocked rays"
    );
    let mut bad = bytes.clone();
    bad[start + section - 1] = 2;
    recrc(&mut bad);
    let e = BasisFile::from_bytes(&bad).unwrap_err();
    assert!(e.contains("bounces") && e.contains("open-sky flag"), "{e}");
    // A file from before the flags (header flag 32 clear, no flag bytes) still reads: every
    // row then lists what escaped.
    let head = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let at = 16 + 184;
    let flags = u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap());
    assert_eq!(flags & (16 | 32), 16 | 32, "flags {flags} at byte {at}");
    let mut old = bytes[..start + section - n].to_vec();
    old.extend_from_slice(&bytes[bytes.len() - 4..]);
    old[at..at + 4].copy_from_slice(&(flags & !32).to_le_bytes());
    old[start - 8..start].copy_from_slice(&((section - n) as u64).to_le_bytes());
    let crc = crc32fast::hash(&old[..16 + head]);
    old[16 + head..20 + head].copy_from_slice(&crc.to_le_bytes());
    recrc(&mut old);
    let read = BasisFile::from_bytes(&old).unwrap();
    let rb = read.bounces.as_ref().unwrap();
    assert!((0..n).all(|i| !rb.patches.is_open(i)));
    assert_eq!(rb.patches.sky, ib.patches.sky);
}

/// An anti-aliased view's edges read back equal; damage to them, checksum made to match, is
/// one clear error or a consistent read (never a panic); a version 4 file (no edges) is
/// refused by name.
#[test]
fn basis_files_with_edges_round_trip_and_reject_damage() {
    let (scene, tracer, g) = demo_view_antialiased(32, 26, 3);
    assert!(!g.edges.is_empty(), "the overview has edges");
    let edges_bytes: usize = 4 + g
        .edges
        .iter()
        .map(|e| 4 * (2 + 2 * e.parts.len() + 4))
        .sum::<usize>();
    let b = basis_of(&scene, &tracer, &g, 4, 8);
    let file = demo_file(&scene, g, b, true);
    let bytes = round_trip(&file);
    // The edges sit right after the surfaces.
    let head = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let g = &file.gbuffer;
    let start = 20 + head + 4 * g.index.len() + 40 * g.surfaces.len();
    let mut refused = 0;
    for k in 0..300 {
        let at = start + (k * 7919) % edges_bytes;
        let mut bad = bytes.clone();
        bad[at] ^= 0xff;
        recrc(&mut bad);
        match BasisFile::from_bytes(&bad) {
            Err(e) => {
                assert!(e.contains("edges"), "{e}");
                refused += 1;
            }
            // A flip that keeps the edges consistent (a direction's low bits) still reads.
            Ok(f) => assert_eq!(f.gbuffer.edges.len(), file.gbuffer.edges.len()),
        }
    }
    assert!(
        refused > 100,
        "{refused} of 300 damaged edge sections refused"
    );
    let mut old = bytes.clone();
    old[8..12].copy_from_slice(&4u32.to_le_bytes());
    let e = BasisFile::from_bytes(&old).unwrap_err();
    assert!(
        e.contains("format version 4 is not supported") && e.contains("run precompute again"),
        "{e}"
    );
}

#[test]
fn north_rotation_turns_the_scene() {
    let a = Scene::load(&assets("demo.glb"), 0.0).unwrap();
    let b = Scene::load(&assets("demo.glb"), 90.0).unwrap();
    // True north 90 degrees clockwise of the model's -Z is the model's +X: it becomes -Z.
    let (lo_a, hi_a) = a.bounds();
    let (lo_b, hi_b) = b.bounds();
    assert!(
        (hi_a.x - (-lo_b.z)).abs() < 1e-3 && (lo_a.x - (-hi_b.z)).abs() < 1e-3,
        "{lo_b} {hi_b}"
    );
    assert_ne!(a.hash(), b.hash());
    let cam = b.camera("overview").unwrap();
    assert!((cam.eye.z - (-40.0)).abs() < 1e-3, "{}", cam.eye);
}

#[test]
fn sponza_runs_end_to_end() {
    let scene = Scene::load(&assets("sponza_lod4.glb"), 0.0).unwrap();
    assert_eq!(scene.triangles.len(), 187_364);
    let tracer = Tracer::new(&scene).unwrap();
    // Inside the atrium, looking along its long axis and up at the opening.
    let camera =
        Camera::look_at(DVec3::new(-12.0, 2.0, 0.0), DVec3::new(8.0, 8.0, 0.0), 70.0).unwrap();
    let g = GBuffer::trace(&scene, &tracer, camera, 40, 30).unwrap();
    assert!(g.surfaces.len() > 600, "{} surfaces", g.surfaces.len());
    let b = basis_of(&scene, &tracer, &g, 10, 16);
    let shadings: Vec<Shading> = scene.materials.iter().map(Shading::from_material).collect();
    let sun = Sun::from_degrees(60.0, 150.0).unwrap();
    let light = Lighting::new(
        Sky::with_default_scale(SkyModel::Cie(12), sun).unwrap(),
        SunLight::for_sky(SkyModel::Cie(12), sun),
        10,
    );
    let r = Relighter::new(&g, &b, &tracer, scene.ray_offset(), &shadings).unwrap();
    let (img, _) = r.relight(&light).unwrap();
    assert!(img.rgb.iter().flatten().all(|x| x.is_finite() && *x >= 0.0));

    // Points that see the opening: the floor at the centre, a plane 6 m up, an upper wall.
    // Their thin-featured sky (columns, arches, decimation holes) is where band sources are
    // weakest (docs/pipeline.md); at the defaults they agree with the reference within 3%.
    let sensors: Vec<Sensor> = [
        ([0.0, 0.01, 0.0], [0.0, 1.0, 0.0]),
        ([0.0, 6.0, 0.0], [0.0, 1.0, 0.0]),
        ([8.105_804, 13.237_355, 0.262_425], [-1.0, 0.0, 0.0]),
    ]
    .iter()
    .map(|(p, n)| Sensor {
        pos: Vec3::from_array(*p),
        normal: Vec3::from_array(*n),
    })
    .collect();
    // The defaults a user gets: exact lines, balanced adaptive bands.
    let method = Method::Basis {
        degree: 16,
        bands: 32,
        visibility: VisibilityParams::standard(),
    };
    let m = read(
        &tracer,
        scene.ray_offset(),
        &sensors,
        &light.sky,
        None,
        method,
    )
    .unwrap();
    let reference = Method::Reference(BruteParams {
        k: 128,
        ..BruteParams::default()
    });
    let r = read(
        &tracer,
        scene.ray_offset(),
        &sensors,
        &light.sky,
        None,
        reference,
    )
    .unwrap();
    assert_agree(&m, &r, 0.03, "sponza");
}

#[test]
fn sponza_culled_lines_equal_every_cut_triangle() {
    // The exact line query on a real model: with occlusion culling and occluder hints carried
    // from line to line (as the precompute runs it), every section equals what slicing every
    // triangle the plane cuts gives, at points all over the atrium.
    // And with coplanar faces merged into polygons (the default) they equal what every
    // triangle cut on its own gives.
    let scene = Scene::load(&assets("sponza_lod4.glb"), 0.0).unwrap();
    let tracer = Tracer::new(&scene).unwrap();
    let each = Tracer::unmerged(&scene).unwrap();
    assert!(tracer.fan_occluders() < each.fan_occluders());
    let camera = Camera::sponza_atrium();
    let g = GBuffer::trace(&scene, &tracer, camera, 16, 13).unwrap();
    let offset = scene.ray_offset();
    let (mut lines, mut open, mut blocked) = (0, 0, 0);
    for s in g.surfaces.iter().step_by(3) {
        // Shared-frame lines, the part behind the surface blocked before the traversal.
        let frame = skycore::frame::SHARED;
        let ns = skycore::frame::shared(s.normal.as_dvec3().normalize());
        let origin = Vec3A::from(s.pos + s.normal * offset);
        let x = Vec3A::from(frame.x.as_vec3());
        let mut hint = Vec::new();
        for k in 0..12 {
            let d = (k as f64 + 0.5) * std::f64::consts::PI / 12.0;
            let u = Vec3A::from((frame.y * d.cos() + frame.z * d.sin()).as_vec3());
            let keep = skycore::basis::tangent_section(ns, d);
            let (culled, _) = tracer.slice_sections_hinted(origin, x, u, keep, &mut hint);
            let culled = skycore::visibility::clip(&culled, keep);
            let all =
                skycore::visibility::clip(&tracer.slice_sections_unculled(origin, x, u), keep);
            skycore::test_util::assert_same_sections(
                &culled,
                &all,
                1e-12,
                &format!("{origin} d {d}"),
            );
            let triangles = skycore::visibility::clip(&each.slice_sections(origin, x, u).0, keep);
            skycore::test_util::assert_same_sections(
                &culled,
                &triangles,
                1e-12,
                &format!("{origin} d {d}, every triangle its own occluder"),
            );
            lines += 1;
            open += !all.is_empty() as usize;
            blocked += (all.len() != 1 || all[0] != (0.0, std::f64::consts::PI)) as usize;
        }
    }
    assert!(
        lines > 500 && open > 50 && blocked > 400,
        "{lines} {open} {blocked}"
    );
}

/// A demo view's basis held as a gain-shape codebook only (weighted metric, f16 codewords
/// and gains as stored), with a residual stage of `residual` codewords when not 0.
fn quantized_demo(
    w: usize,
    h: usize,
    n: usize,
    bands: usize,
    k: usize,
    residual: usize,
) -> (
    Scene,
    Tracer,
    GBuffer,
    skycore::pipeline::precompute::BasisImage,
) {
    let (scene, tracer, g) = demo_view(w, h);
    let params = PrecomputeParams::new(n, bands);
    let mut b = precompute(&tracer, &g, scene.ray_offset(), params, &|_, _| {}).unwrap();
    let (cb, _) = b
        .quantize(k, residual, vq::SCALE_POWER, true, &|_, _| {})
        .unwrap();
    assert_eq!(cb.len() - cb.first_len(), residual);
    b.set_codebook(cb, false).unwrap();
    (scene, tracer, g, b)
}

#[test]
fn codebook_relighting_equals_per_pixel_relighting_of_the_codewords() {
    codebook_relighting_equals_per_pixel_relighting(0);
}

/// With a residual stage the pairs hold both stages' codewords, and a pixel adds its
/// residual's products to its first codeword's; per pixel, and the raw vectors the codebook
/// reproduces, agree.
#[test]
fn two_stage_codebook_relighting_equals_per_pixel_and_the_reproduced_vectors() {
    codebook_relighting_equals_per_pixel_relighting(24);
}

fn codebook_relighting_equals_per_pixel_relighting(residual: usize) {
    let (scene, tracer, g, b) = quantized_demo(48, 40, 6, 16, 60, residual);
    let shadings: Vec<Shading> = scene.materials.iter().map(Shading::from_material).collect();
    let sun = Sun::from_degrees(30.0, 120.0).unwrap();
    let light = Lighting::new(
        Sky::with_default_scale(SkyModel::Cie(12), sun).unwrap(),
        SunLight::for_sky(SkyModel::Cie(12), sun),
        6,
    );
    let mut r = Relighter::new(&g, &b, &tracer, scene.ray_offset(), &shadings).unwrap();
    r.set_evaluation(Evaluation::Pairs).unwrap();
    let (pairs, count) = r.evaluation();
    assert_eq!(pairs, Evaluation::Pairs);
    let (a, _) = r.relight(&light).unwrap();
    r.set_evaluation(Evaluation::PerPixel).unwrap();
    let (_, per_pixel) = r.evaluation();
    assert!(
        count < per_pixel,
        "{count} pairs vs {per_pixel} per-pixel dot products"
    );
    let (p, _) = r.relight(&light).unwrap();
    for (x, y) in a.rgb.iter().flatten().zip(p.rgb.iter().flatten()) {
        assert!((x - y).abs() <= 1e-6 * y.abs().max(1.0), "{x} vs {y}");
    }
    // The same vectors held raw (each the gain times its codewords' sum) relight alike.
    let cb = b.codebook().unwrap();
    let dim = skycore::basis::coefficients(6);
    let mut raw = vec![0f32; b.surfaces() * dim];
    for (i, v) in raw.chunks_mut(dim).enumerate() {
        cb.reconstruct(i, v);
    }
    let raw_basis = skycore::pipeline::precompute::BasisImage::new(
        b.degree,
        b.bands,
        b.visibility,
        b.surfaces(),
        skycore::pipeline::precompute::Storage::Raw(raw),
    )
    .unwrap();
    let r = Relighter::new(&g, &raw_basis, &tracer, scene.ray_offset(), &shadings).unwrap();
    let (q, _) = r.relight(&light).unwrap();
    for (x, y) in a.rgb.iter().flatten().zip(q.rgb.iter().flatten()) {
        assert!((x - y).abs() <= 1e-5 * y.abs().max(1.0), "{x} vs {y}");
    }
}

#[test]
fn quantized_files_without_gbuffer_round_trip_and_check_the_view() {
    let (scene, tracer, g, b) = quantized_demo(24, 20, 4, 8, 20, 0);
    let file = demo_file(&scene, g.clone(), b, false);
    let bytes = file.to_bytes();
    let mut back = BasisFile::from_bytes(&bytes).unwrap();
    assert!(!back.has_gbuffer());
    assert_eq!(
        back.basis.codebook(),
        file.basis.codebook(),
        "f16 codewords read back exactly"
    );
    // Another view is refused; the same one, traced again, is accepted.
    let other = GBuffer::trace(&scene, &tracer, *scene.camera("street").unwrap(), 24, 20).unwrap();
    assert!(back.attach_gbuffer(other).is_err());
    let again = GBuffer::trace(&scene, &tracer, g.camera, 24, 20).unwrap();
    back.attach_gbuffer(again).unwrap();
    assert!(back.has_gbuffer());
    // Damage is still caught.
    let mut bad = bytes.clone();
    let at = bad.len() - 10;
    bad[at] ^= 0x10;
    assert!(
        BasisFile::from_bytes(&bad)
            .unwrap_err()
            .contains("checksum")
    );
}

/// The demo's overview at `w x h` (3 x 3 anti-aliasing, as the balanced defaults), N = 10, 32
/// bands, its four wall materials aluminium, relit at the suns of docs/vq.md (10/260, 20/100,
/// 50/180 degrees, CIE clear) from the raw vectors and from a codebook of `k` codewords and a
/// residual stage of `residual`: per sun the worst lit pixel's relative error of the quantized
/// image against the unquantized one, and the codebook's bytes as stored.
fn quantized_aluminium_errors(w: usize, h: usize, k: usize, residual: usize) -> (Vec<f64>, usize) {
    let (scene, tracer, g) = skylight_tests::demo_view_antialiased(w, h, 3);
    let raw = basis_of(&scene, &tracer, &g, 10, 32);
    let mut quantized = raw.clone();
    let (cb, _) = quantized
        .quantize(k, residual, vq::SCALE_POWER, true, &|_, _| {})
        .unwrap();
    let bytes = cb.bytes();
    quantized.set_codebook(cb, false).unwrap();
    let shadings = aluminium_walls(&scene);
    let a = Relighter::new(&g, &raw, &tracer, scene.ray_offset(), &shadings).unwrap();
    let b = Relighter::new(&g, &quantized, &tracer, scene.ray_offset(), &shadings).unwrap();
    let errors = [(10.0, 260.0), (20.0, 100.0), (50.0, 180.0)]
        .iter()
        .map(|&(alt, az)| {
            let light = clear_sky(alt, az, 10);
            let (exact, _) = a.relight(&light).unwrap();
            let (q, _) = b.relight(&light).unwrap();
            lit_errors(&q, &exact).0
        })
        .collect();
    (errors, bytes)
}

/// The glossy issue's VQ row on a smaller view (181 x 148, 1/8 of the surfaces): a quarter of
/// the default codewords in two stages, 2,500 + 512, keep every aluminium-walls image within 2%
/// of the unquantized one; one stage of 4,000 codewords, more bytes, does not. (A codebook
/// shrunk in proportion to the view, 1,250 + 256, does not reach 2% here: 4.75% at the low sun;
/// a small view has fewer pixels alike.)
#[test]
fn two_stage_codebooks_keep_glossy_walls_within_two_percent() {
    let pct = |e: &[f64]| {
        e.iter()
            .map(|x| format!("{:.2}%", 100.0 * x))
            .collect::<Vec<_>>()
    };
    let (two, two_bytes) = quantized_aluminium_errors(181, 148, 2500, 512);
    let (one, one_bytes) = quantized_aluminium_errors(181, 148, 4000, 0);
    // Measured 2026-12-18: two stages 1.58 / 1.91 / 1.60% (819 kB), one stage 1.84 / 2.37 /
    // 2.24% (984 kB).
    eprintln!(
        "two stages {:?} ({two_bytes} bytes), one {:?} ({one_bytes} bytes)",
        pct(&two),
        pct(&one)
    );
    assert!(two_bytes < one_bytes);
    assert!(
        two.iter().all(|&e| e <= 0.02),
        "two stages: {:?}",
        pct(&two)
    );
    assert!(
        one.iter().any(|&e| e > 0.02),
        "one stage: {:?} (the residual stage is needed)",
        pct(&one)
    );
}

/// The glossy issue's VQ row itself: the 512 x 420 view, 10,000 + 2,048 codewords (the
/// defaults), max <= 2% at every sun within 5 MB. Measured 2026-12-18: 1.63 / 1.87 / 1.46%,
/// 3.88 MB (57 s in a release build on two cores; 1.57 / 1.48 / 1.72% with the residual stage
/// trained on every vector instead of every third).
#[test]
#[ignore]
fn the_default_codebook_keeps_glossy_walls_within_two_percent() {
    let (errors, bytes) = quantized_aluminium_errors(512, 420, 10_000, vq::RESIDUAL_CODEWORDS);
    let pct: Vec<String> = errors
        .iter()
        .map(|x| format!("{:.2}%", 100.0 * x))
        .collect();
    eprintln!("max {pct:?}, {bytes} bytes");
    assert!(errors.iter().all(|&e| e <= 0.02), "{pct:?}");
    assert!(bytes <= 5_000_000, "{bytes} bytes");
}

/// A two-stage codebook reads back equal; a residual index pointed outside its stage (the
/// checksum made to match) is one clear error, and so is a residual stage the reader cannot
/// place.
#[test]
fn two_stage_codebook_files_round_trip_and_reject_damage() {
    let (scene, _tracer, g, b) = quantized_demo(24, 20, 4, 8, 20, 8);
    let surfaces = b.surfaces();
    let k1 = b.codebook().unwrap().first_len();
    let file = demo_file(&scene, g, b, false);
    let bytes = file.to_bytes();
    let back = BasisFile::from_bytes(&bytes).unwrap();
    assert!(
        back.basis.codebook() == file.basis.codebook(),
        "both stages read back exactly"
    );
    assert!(back.basis.codebook().unwrap().residual.is_some());
    // The payload ends: ... gains (2 a surface), the stage's first index (u32), its indices
    // (u16 each), the CRC.
    let n = bytes.len();
    let indices_at = n - 4 - 2 * surfaces;
    let first_at = indices_at - 4;
    let mut bad = bytes.clone();
    bad[indices_at..indices_at + 2].copy_from_slice(&3u16.to_le_bytes());
    recrc(&mut bad);
    let e = BasisFile::from_bytes(&bad).unwrap_err();
    assert!(e.contains("residual codeword index 3 out of range"), "{e}");
    let mut bad = bytes.clone();
    bad[first_at..first_at + 4].copy_from_slice(&0u32.to_le_bytes());
    recrc(&mut bad);
    let e = BasisFile::from_bytes(&bad).unwrap_err();
    assert!(e.contains("residual stage from codeword 0"), "{e}");
    // A first-stage index into the residual stage's codewords.
    let mut bad = bytes.clone();
    let first_indices = indices_at - 4 - 2 * surfaces - 2 * surfaces;
    bad[first_indices..first_indices + 2].copy_from_slice(&(k1 as u16 + 1).to_le_bytes());
    recrc(&mut bad);
    let e = BasisFile::from_bytes(&bad).unwrap_err();
    assert!(
        e.contains(&format!(
            "codeword index {} out of range (K = {k1})",
            k1 + 1
        )),
        "{e}"
    );
}

#[test]
fn sensors_with_almost_vertical_normals_use_their_own_frames() {
    // (0, 1, 0) and (1e-7, 1, 0) round alike, but the second's frame has x turned 90 degrees
    // (normalize(up x n) instead of the east fallback); sharing weights between them read the
    // second one's basis in the wrong frame under an asymmetric sky.
    let scene = Scene::load(&assets("demo.glb"), 0.0).unwrap();
    let tracer = Tracer::new(&scene).unwrap();
    let sensors: Vec<Sensor> = [Vec3::Y, Vec3::new(1e-7, 1.0, 0.0)]
        .iter()
        .map(|&normal| Sensor {
            pos: Vec3::new(7.0, 0.0, 25.0),
            normal,
        })
        .collect();
    let sun = Sun::from_degrees(30.0, 100.0).unwrap();
    let sky = Sky::with_default_scale(SkyModel::Cie(12), sun).unwrap();
    let r = read(&tracer, scene.ray_offset(), &sensors, &sky, None, basis(16)).unwrap();
    // Sharing weights gave 2586 lx against 1397 (+85%). What remains is the bands laid out in
    // a frame turned 90 degrees about the normal (0.28% measured, inside the 2% target).
    assert!((r[1].sky / r[0].sky - 1.0).abs() < 0.01, "{:?}", r);
}

#[test]
fn a_dielectrics_smooth_part_on_node_tables_follows_the_grid() {
    // A glTF dielectric whose lobe is too narrow for node tables has its base-1 term computed
    // as its base-0 term (the lobe, on the grid) plus its smooth part (on node tables). Against
    // the grid rule for both (LobeRule::Direct), the image may differ only by the node tables'
    // interpolation of the smooth part and its continuation behind the tangent plane.
    let (scene, tracer, g) = demo_view(96, 78);
    let b = basis_of(&scene, &tracer, &g, 10, 32);
    let sun = Sun::from_degrees(40.0, 200.0).unwrap();
    let light = Lighting::new(
        Sky::with_default_scale(SkyModel::Cie(12), sun).unwrap(),
        None,
        10,
    );
    for roughness in [0.05, 0.3, 0.6] {
        let shadings = vec![
            Shading::Gltf {
                metallic: 0.0,
                roughness,
            };
            scene.materials.len()
        ];
        // The lobes in the table (by default those narrower than roughness 0.45 are sampled
        // per surface, and the table keeps the smooth part alone).
        let split = relighter_with(&scene, &tracer, &g, &b, &shadings, LobeMode::Table);
        let mut grid = relighter_with(&scene, &tracer, &g, &b, &shadings, LobeMode::Table);
        grid.set_lobe_rule(LobeRule::Direct);
        let (a, _) = split.relight(&light).unwrap();
        let (d, _) = grid.relight(&light).unwrap();
        let lum = |p: &[f32; 3]| 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
        let mean = d.rgb.iter().map(lum).sum::<f32>() / d.rgb.len() as f32;
        let mut errs: Vec<f32> = a
            .rgb
            .iter()
            .zip(&d.rgb)
            .filter(|(_, q)| lum(q) > 0.05 * mean)
            .map(|(p, q)| (lum(p) / lum(q) - 1.0).abs())
            .collect();
        errs.sort_by(f32::total_cmp);
        let (median, max) = (errs[errs.len() / 2], errs[errs.len() - 1]);
        // Measured 2026-12-18: median 6e-7 .. 4e-6, max 2.7e-4 .. 2.8e-4 (of the pixel). The
        // images are not the same: the smooth part really is on node tables (were it not,
        // both rules would integrate the same grid, to the bit).
        assert!(
            median < 1e-4 && max < 2e-3 && max > 0.0,
            "roughness {roughness}: median {median}, max {max}"
        );
    }
}

#[test]
fn kept_brdf_kernels_relight_to_the_bit() {
    // A relighter keeps the BRDF side of its direct-rule entries' sky grids and its node-table
    // entries' node values after the first relight, and refills the weight table's buffer it
    // recycles (same size, then another degree's); later relights (another sun, another
    // degree) must equal those of a relighter that keeps none, to the bit. The scene's
    // materials put the roughness-0.3 facade on whole-BRDF facet entries, roughness 0.3
    // everywhere puts the small facets on cosine groups.
    let (scene, tracer, g) = demo_view(64, 52);
    let b = basis_of(&scene, &tracer, &g, 8, 16);
    let rough = vec![
        Shading::GltfGrey {
            base: 0.6,
            metallic: 0.0,
            roughness: 0.3,
        };
        scene.materials.len()
    ];
    // A dielectric of roughness 0.3 with its base colour live: the lobe on the grid, the
    // smooth part on node tables (split).
    let dielectric = vec![
        Shading::Gltf {
            metallic: 0.0,
            roughness: 0.3,
        };
        scene.materials.len()
    ];
    let own: Vec<Shading> = scene.materials.iter().map(Shading::from_material).collect();
    // Aluminium everywhere, its lobes in the weight table (as sampled per surface they take no
    // entries): a bare conductor's two kept values a grid point (facets' whole-BRDF entries and
    // cosine groups).
    let aluminium = vec![Shading::parse_preset("aluminium").unwrap(); scene.materials.len()];
    let light = clear_sky;
    let relighter =
        |shadings: &[Shading]| relighter_with(&scene, &tracer, &g, &b, shadings, LobeMode::Table);
    for shadings in [&own, &rough, &dielectric, &aluminium] {
        let kept = relighter(shadings);
        kept.relight(&light(35.0, 120.0, 8)).unwrap();
        for (alt, az, n) in [(20.0, 250.0, 8), (60.0, 180.0, 5)] {
            let (a, _) = kept.relight(&light(alt, az, n)).unwrap();
            // A relighter that keeps none evaluates every BRDF on the grid.
            let mut fresh = relighter(shadings);
            fresh.set_kernel_budget(0);
            let (f, _) = fresh.relight(&light(alt, az, n)).unwrap();
            assert!(
                a.rgb == f.rgb,
                "sun {alt}/{az}, n = {n}: a kept kernel changed the image"
            );
        }
    }
}
