//! Criterion benchmark of `superjam render` (`render::iso/<shape>`): one jammed N = 400 packing
//! (Protocol 1, seed 1) drawn at 1200 × 1200, iso view, periodic images cut at the box, on one
//! core. The target of issue 26 is ≤ 2 s per picture. Shapes: spheres (the quadratic hit),
//! superballs p = 1.5 and the flat p = 0.75 (0.3, 1, 1) superellipsoid (Newton on the gauge).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use superjam::geometry::Shape;
use superjam::protocol::params::JamParams;
use superjam::protocol::run::{pack, PackRequest};
use superjam::render::{render, Coloring, Options};

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("render::iso");
    g.sample_size(10);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    for (name, shape) in [
        ("sphere", Shape::sphere(1.0).unwrap()),
        ("superball_p1.5", Shape::new(1.5, [1.0; 3]).unwrap()),
        ("p0.75_0.3_1_1", Shape::new(0.75, [0.3, 1.0, 1.0]).unwrap()),
    ] {
        let req = PackRequest {
            shape: shape.spec(),
            n: 400,
            seed: 1,
            params: JamParams::for_shape(&shape),
            thermal: None,
        };
        let packing = pack(&req, |_| {}).expect("packing");
        let opts = Options::default();
        g.bench_with_input(BenchmarkId::new(name, 400), &packing, |b, p| {
            b.iter(|| pool.install(|| render(p, &Coloring::Uniform, &opts).expect("render")))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
