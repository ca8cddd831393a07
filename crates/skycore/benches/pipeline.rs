//! The scene pipeline on the demo scene (`assets/demo.glb`, camera `overview`):
//!
//! * `relight/512x420_N10` — issue 3's relight target (CPU, unquantized, sky + sun, <= 100 ms):
//!   the weight table for a new sun and the per-pixel dot products and shadow rays.
//! * `precompute/128x105_N10_{planes,rays}` — band visibility and basis (the 512x420 figure,
//!   30 s target, is measured by `skycli precompute`, see docs/benchmarks.md).
use criterion::{Criterion, criterion_group, criterion_main};
use skycore::pipeline::gbuffer::GBuffer;
use skycore::pipeline::precompute::{LineMethod, PrecomputeParams, precompute};
use skycore::pipeline::relight::{Lighting, Relighter};
use skycore::pipeline::shading::Shading;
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
    g.finish();

    let full = GBuffer::trace(&scene, &tracer, camera, 512, 420).unwrap();
    let mut p = PrecomputeParams::new(10, 32);
    p.visibility.lines = LineMethod::Planes;
    let basis = precompute(&tracer, &full, scene.ray_offset(), p, &|_, _| {}).unwrap();
    let shadings: Vec<Shading> = scene.materials.iter().map(Shading::from_material).collect();
    let relighter = Relighter::new(&full, &basis, &tracer, scene.ray_offset(), &shadings).unwrap();
    let mut g = c.benchmark_group("relight");
    g.sample_size(20);
    let mut az = 150.0;
    g.bench_function("512x420_N10", |b| {
        b.iter(|| {
            // A new sun position every iteration, as a slider drag gives.
            az = if az > 250.0 { 150.0 } else { az + 1.0 };
            let sun = Sun::from_degrees(40.0, az).unwrap();
            let light = Lighting::new(
                Sky::with_default_scale(SkyModel::Cie(12), sun).unwrap(),
                SunLight::for_sky(SkyModel::Cie(12), sun),
                10,
            );
            relighter.relight(black_box(&light)).unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
