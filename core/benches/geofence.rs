//! The per-cycle geofence query ([`Fence::clear`]: point in polygon plus distance to the edges
//! within the margin) on a 10,000-vertex fence, the largest one the stack accepts.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use obqac_core::geo::Fence;

/// A star-shaped ring of `n` vertices, radius 95 or 100 m (a jagged boundary everywhere).
fn star(n: usize) -> Vec<[f64; 2]> {
    (0..n)
        .map(|i| {
            let a = i as f64 / n as f64 * std::f64::consts::TAU;
            let r = if i % 2 == 0 { 100.0 } else { 95.0 };
            [r * a.cos(), r * a.sin()]
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let fence = Fence::new(&star(10_000), 0.5).unwrap();
    // points inside, near the edge and outside, visited in turn
    let points: Vec<[f64; 2]> = (0..1024)
        .map(|i| {
            let a = i as f64 * 0.61803;
            let r = 20.0 + (i % 90) as f64;
            [r * a.cos(), r * a.sin()]
        })
        .collect();
    let mut i = 0;
    c.bench_function("geofence clear, 10000 vertices", |b| {
        b.iter(|| {
            i = (i + 1) % points.len();
            black_box(fence.clear(black_box(points[i])))
        })
    });
    c.bench_function("geofence build, 10000 vertices", |b| {
        b.iter(|| Fence::new(black_box(&star(10_000)), 0.5))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
