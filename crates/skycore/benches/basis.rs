//! One basis vector from 32 bands with three visible sections each, N = 10, 16, 32.
use criterion::{Criterion, criterion_group, criterion_main};
use skycore::basis::{BandLayout, Visibility, basis_vector};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let layout = BandLayout::uniform(32).unwrap();
    let mut vis = Visibility::open(&layout);
    for (i, b) in vis.bands.iter_mut().enumerate() {
        let s = 0.01 * i as f64;
        b.sections = vec![(0.1 + s, 0.8), (1.0, 1.9 - s), (2.2, 3.0)];
    }
    let mut g = c.benchmark_group("basis_vector_32_bands");
    for n in [10usize, 16, 32] {
        g.bench_function(format!("N{n}"), |b| {
            b.iter(|| basis_vector(black_box(&vis), n).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
