//! One weight entry: N = 10, 16, 32, one channel, CIE clear sky; Lambert and glossy.
use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec3;
use skycore::brdf::{Brdf, GltfPbr};
use skycore::frame::LocalFrame;
use skycore::sky::{Sky, SkyModel, Sun};
use skycore::weights::{Integrand, compute};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let sky = Sky::new(
        SkyModel::Cie(12),
        Sun::from_degrees(35.0, 200.0).unwrap(),
        6000.0,
    )
    .unwrap();
    let wall = LocalFrame::new(DVec3::new(0.3, 0.0, 1.0)).unwrap();
    let view = DVec3::new(-0.2, 0.3, 1.0);
    let lambert = Brdf::lambert(0.6).unwrap();
    let glossy = Brdf::Gltf(GltfPbr::new(0.9, 1.0, 0.3).unwrap());
    let mut g = c.benchmark_group("weight_entry");
    for (n, m) in [(10usize, 64usize), (16, 64), (32, 128)] {
        let it = Integrand::new(wall, view, &sky, &lambert);
        g.bench_function(format!("lambert_N{n}_M{m}"), |b| {
            b.iter(|| compute(black_box(&it), n, Some(m)).unwrap())
        });
        let it = Integrand::new(wall, view, &sky, &glossy);
        g.bench_function(format!("gltf_r0.3_N{n}_M{m}"), |b| {
            b.iter(|| compute(black_box(&it), n, Some(m)).unwrap())
        });
    }
    let mirror = Brdf::Gltf(GltfPbr::new(0.9, 1.0, 0.001).unwrap());
    let it = Integrand::new(wall, view, &sky, &mirror);
    g.bench_function("gltf_mirror_N10_default", |b| {
        b.iter(|| compute(black_box(&it), 10, None).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
