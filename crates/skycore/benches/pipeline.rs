//! The scene pipeline on the demo scene (`assets/demo.glb`, camera `overview`):
//!
//! * `relight/512x420_N10` — issue 3's relight target (CPU, unquantized, sky + sun, <= 100 ms):
//!   the weight table for a new sun and the per-pixel dot products and shadow rays.
//! * `relight/512x420_N10_aluminium` — the glossy issue's target (<= 50 ms): the same with the
//!   four wall materials aluminium (the seed's Figure 7 d-f; spectral Cook–Torrance).
//! * `precompute/128x105_N10_{planes,rays}` — band visibility and basis (the 512x420 figure,
//!   30 s target, is measured by `skycli precompute`, see docs/benchmarks.md).
//! * `precompute/sponza_32x26_N10_{draft,balanced}` — the real model (187,364 triangles) at
//!   the atrium camera with exact lines and adaptive bands (docs/visibility.md).
//! * `relight/sponza_512x420_N10_{lambert,gltf_r0.3,gltf_default}` — the shared-frame issue's
//!   targets (CPU, unquantized, sky + sun, Lambert <= 30 ms, roughness >= 0.3 <= 60 ms): a new
//!   sun every iteration on Sponza with every material Lambert 0.5, glTF dielectric roughness
//!   0.3, or glTF's default (metal, roughness 1). The basis is made with cheap visibility
//!   (rays, 8 bands): a relight's cost does not depend on how exact it is.
//! * `relight/{512x420,sponza_512x420}_N10_lambert_bounces2` — the interreflection issue's
//!   targets (CPU, sky + sun, 2 bounces, every material Lambert 0.5: demo <= 50 ms, Sponza
//!   <= 150 ms): a whole move as `View::relight` makes it (weights, direct sun, the bounces'
//!   patches, transfers and gathers, the dot products), bounce data at the defaults.
use criterion::{Criterion, criterion_group, criterion_main};
use skycore::bounce::BounceParams;
use skycore::material::Shading;
use skycore::pipeline::gbuffer::GBuffer;
use skycore::pipeline::indirect::{ImageBounces, ImageParams};
use skycore::pipeline::light::Lighting;
use skycore::pipeline::precompute::{Accuracy, LineMethod, PrecomputeParams, precompute};
use skycore::pipeline::relight::{LobeRule, Relighter};
use skycore::scene::{Scene, Tracer};
use skycore::sky::{Sky, SkyModel, Sun};
use skycore::sun::SunLight;
use std::hint::black_box;
use std::path::Path;

fn demo() -> (Scene, Tracer) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/demo.glb");
    let scene = Scene::load(&path, 0.0).expect("assets/demo.glb");
    let tracer = Tracer::new(&scene).unwrap();
    (scene, tracer)
}

fn bench(c: &mut Criterion) {
    // As the CLI and the viewer run (a move's freed vectors kept for the next).
    skycore::memory::keep_freed_memory();
    let (scene, tracer) = demo();
    let camera = *scene.camera("overview").unwrap();

    let mut g = c.benchmark_group("precompute");
    g.sample_size(10);
    let small = GBuffer::trace(&scene, &tracer, camera, 128, 105).unwrap();
    for (name, lines) in [("planes", LineMethod::Planes), ("rays", LineMethod::Rays)] {
        let mut p = PrecomputeParams::new(10, 32);
        p.visibility.lines = lines;
        g.bench_function(format!("128x105_N10_{name}"), |b| {
            b.iter(|| {
                precompute(
                    &tracer,
                    black_box(&small),
                    scene.ray_offset(),
                    p,
                    &|_, _| {},
                )
                .unwrap()
            })
        });
    }
    // Sponza atrium (187,364 triangles) at the defaults: exact lines, balanced adaptive bands.
    let sponza_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/sponza_lod4.glb");
    let sponza = Scene::load(&sponza_path, 0.0).expect("assets/sponza_lod4.glb");
    let sponza_tracer = Tracer::new(&sponza).unwrap();
    let atrium = skycore::scene::Camera::sponza_atrium();
    let sg = GBuffer::trace(&sponza, &sponza_tracer, atrium, 32, 26).unwrap();
    for acc in [Accuracy::Draft, Accuracy::Balanced] {
        let mut p = PrecomputeParams::new(10, acc.bands());
        p.visibility = acc.visibility();
        g.bench_function(format!("sponza_32x26_N10_{}", acc.name()), |b| {
            b.iter(|| {
                precompute(
                    &sponza_tracer,
                    black_box(&sg),
                    sponza.ray_offset(),
                    p,
                    &|_, _| {},
                )
                .unwrap()
            })
        });
    }
    g.finish();

    let full = GBuffer::trace(&scene, &tracer, camera, 512, 420).unwrap();
    let mut p = PrecomputeParams::new(10, 32);
    p.visibility.lines = LineMethod::Planes;
    let basis = precompute(&tracer, &full, scene.ray_offset(), p, &|_, _| {}).unwrap();
    let shadings: Vec<Shading> = scene.materials.iter().map(Shading::from_material).collect();
    let mut relighter =
        Relighter::new(&full, &basis, &tracer, scene.ray_offset(), &shadings).unwrap();
    let mut g = c.benchmark_group("relight");
    g.sample_size(20);
    relight_bench(&mut g, "512x420_N10", &relighter);
    // The same with every glossy entry on the sky grid (the node tables' baseline).
    relighter.set_lobe_rule(LobeRule::Direct);
    relight_bench(&mut g, "512x420_N10_direct", &relighter);
    // The seed's Figure 7 d-f: the four wall materials aluminium (spectral Cook–Torrance).
    let aluminium: Vec<Shading> = scene
        .materials
        .iter()
        .map(|m| match m.name.as_str() {
            "brick" | "concrete" | "plaster" | "metal" => {
                Shading::parse_preset("aluminium").expect("the aluminium preset")
            }
            _ => Shading::from_material(m),
        })
        .collect();
    let r = Relighter::new(&full, &basis, &tracer, scene.ray_offset(), &aluminium).unwrap();
    relight_bench(&mut g, "512x420_N10_aluminium", &r);
    drop(r);

    // The demo with two bounces, every material Lambert 0.5.
    let lambert = vec![Shading::Lambert { albedo: 0.5 }; scene.materials.len().max(1)];
    let (bounces, _) = ImageBounces::new(
        &scene,
        &tracer,
        &full,
        BounceParams::default(),
        ImageParams::default(),
        2,
    )
    .unwrap();
    let r = Relighter::new(&full, &basis, &tracer, scene.ray_offset(), &lambert).unwrap();
    bounce_bench(
        &mut g,
        "512x420_N10_lambert_bounces2",
        &r,
        &bounces,
        &full,
        &tracer,
        &lambert,
    );

    // Sponza, 512 x 420.
    let big = GBuffer::trace(&sponza, &sponza_tracer, atrium, 512, 420).unwrap();
    let mut p = PrecomputeParams::new(10, 8);
    p.visibility.lines = LineMethod::Rays;
    p.visibility.march.steps = 8;
    p.visibility.sampling = skycore::pipeline::precompute::BandSampling::Interpolated(1);
    let sb = precompute(&sponza_tracer, &big, sponza.ray_offset(), p, &|_, _| {}).unwrap();
    g.sample_size(10);
    for (name, shading) in [
        ("lambert", Shading::Lambert { albedo: 0.5 }),
        (
            "gltf_r0.3",
            Shading::GltfGrey {
                base: 0.5,
                metallic: 0.0,
                roughness: 0.3,
            },
        ),
        (
            "gltf_default",
            Shading::Gltf {
                metallic: 1.0,
                roughness: 1.0,
            },
        ),
    ] {
        let shadings = vec![shading; sponza.materials.len().max(1)];
        let mut r =
            Relighter::new(&big, &sb, &sponza_tracer, sponza.ray_offset(), &shadings).unwrap();
        // The first relight traces the narrow lobes (roughness 0.3): a material change's
        // cost, not a move's.
        r.relight(&next_sun(&mut 150.0)).unwrap();
        relight_bench(&mut g, &format!("sponza_512x420_N10_{name}"), &r);
        if name == "gltf_default" {
            r.set_lobe_rule(LobeRule::Direct);
            relight_bench(&mut g, "sponza_512x420_N10_gltf_default_direct", &r);
        }
        if name == "lambert" {
            let (bounces, _) = ImageBounces::new(
                &sponza,
                &sponza_tracer,
                &big,
                BounceParams::default(),
                ImageParams::default(),
                2,
            )
            .unwrap();
            bounce_bench(
                &mut g,
                "sponza_512x420_N10_lambert_bounces2",
                &r,
                &bounces,
                &big,
                &sponza_tracer,
                &shadings,
            );
        }
    }
    g.finish();
}

/// A whole move with `bounces` reflections added, as `View::relight` makes it, a new sun
/// every iteration.
fn bounce_bench(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    relighter: &Relighter<'_>,
    bounces: &ImageBounces,
    gbuffer: &GBuffer,
    tracer: &Tracer,
    shadings: &[Shading],
) {
    let mut az = 150.0;
    g.bench_function(name, |b| {
        b.iter(|| {
            let light = next_sun(&mut az);
            let table = relighter.weight_table(&light).unwrap();
            let mut direct = relighter.direct(&light).unwrap();
            let extra = bounces
                .radiance(gbuffer, tracer, &light, shadings, 2)
                .unwrap();
            skycore::pipeline::indirect::add(&mut direct, &extra);
            let image = relighter.combine(&table, &direct).unwrap();
            relighter.recycle(table);
            black_box(image)
        })
    });
}

/// A relight with a new sun every iteration, as a slider drag gives.
fn relight_bench(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    relighter: &Relighter<'_>,
) {
    let mut az = 150.0;
    g.bench_function(name, |b| {
        b.iter(|| {
            let light = next_sun(&mut az);
            relighter.relight(black_box(&light)).unwrap()
        })
    });
}

/// The next position of a dragged sun (40° up, a degree further round from 150° to 250°) and
/// its CIE clear sky, N = 10.
fn next_sun(az: &mut f64) -> Lighting {
    *az = if *az > 250.0 { 150.0 } else { *az + 1.0 };
    let sun = Sun::from_degrees(40.0, *az).unwrap();
    Lighting::new(
        Sky::with_default_scale(SkyModel::Cie(12), sun).unwrap(),
        SunLight::for_sky(SkyModel::Cie(12), sun),
        10,
    )
}

criterion_group!(benches, bench);
criterion_main!(benches);
