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
    // Roughness 0.5 (alpha 0.25): resolved by the M = 64 grid. Roughness 0.3 (alpha 0.09) needs
    // M = 70, so at M = 64 its core is sampled: the second glossy variant.
    let glossy = Brdf::Gltf(GltfPbr::new(0.9, 1.0, 0.5).unwrap());
    let sampled = Brdf::Gltf(GltfPbr::new(0.9, 1.0, 0.3).unwrap());
    let mut g = c.benchmark_group("weight_entry");
    for (n, m) in [(10usize, 64usize), (16, 64), (32, 128)] {
        let it = Integrand::new(wall, view, &sky, &lambert);
        g.bench_function(format!("lambert_N{n}_M{m}"), |b| {
            b.iter(|| compute(black_box(&it), n, Some(m)).unwrap())
        });
        let it = Integrand::new(wall, view, &sky, &glossy);
        g.bench_function(format!("gltf_r0.5_N{n}_M{m}"), |b| {
            b.iter(|| compute(black_box(&it), n, Some(m)).unwrap())
        });
        let it = Integrand::new(wall, view, &sky, &sampled);
        g.bench_function(format!("gltf_r0.3_sampled_core_N{n}_M{m}"), |b| {
            b.iter(|| compute(black_box(&it), n, Some(m)).unwrap())
        });
    }
    // Warm entries: the sky grid of the normal is shared by every view and material of a table.
    let q = skycore::weights::quadrature(10, &glossy, Some(64)).unwrap();
    let grid = skycore::weights::SkyGrid::new(&sky, 64);
    let it = Integrand::new(wall, view, &sky, &glossy);
    g.bench_function("gltf_r0.5_N10_M64_warm_sky_grid", |b| {
        b.iter(|| skycore::weights::compute_on(black_box(&grid), black_box(&it), 10, q).unwrap())
    });
    let it = Integrand::new(wall, view, &sky, &lambert);
    let ql = skycore::weights::quadrature(10, &lambert, Some(64)).unwrap();
    g.bench_function("lambert_N10_M64_warm_sky_grid", |b| {
        b.iter(|| skycore::weights::compute_on(black_box(&grid), black_box(&it), 10, ql).unwrap())
    });
    g.bench_function("sky_grid_M64_cie12", |b| {
        b.iter(|| skycore::weights::SkyGrid::new(black_box(&sky), 64))
    });
    let mirror = Brdf::Gltf(GltfPbr::new(0.9, 1.0, 0.001).unwrap());
    let it = Integrand::new(wall, view, &sky, &mirror);
    g.bench_function("gltf_mirror_N10_default", |b| {
        b.iter(|| compute(black_box(&it), 10, None).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
