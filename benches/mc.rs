//! Criterion benchmark of hard-particle Monte Carlo (`mc::sweep/<family>`): trial moves per
//! second at N = 400, φ = 0.55, one core, for hard spheres, superballs p = 1.5 and the
//! (0.85, 0.7, 2) superellipsoid. Each chain is compressed to φ = 0.55 and run through
//! its tuning phase first, so the timed sweeps are production sweeps with frozen steps (one
//! sweep is N = 400 trial moves; the throughput is in trial moves).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use superjam::geometry::Shape;
use superjam::protocol::mc::McParams;
use superjam::protocol::params::JamParams;
use superjam::protocol::thermal::start_at;

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("mc::sweep");
    g.sample_size(20);
    let n = 400;
    for (name, shape) in [
        ("sphere", Shape::sphere(1.0).unwrap()),
        ("superball_p1.5", Shape::new(1.5, [1.0; 3]).unwrap()),
        ("p0.85_0.7_1_2", Shape::new(0.85, [0.7, 1.0, 2.0]).unwrap()),
    ] {
        let p1 = JamParams::for_shape(&shape);
        let params = McParams::for_shape(&shape);
        let mut mc = start_at(&shape, n, 0.55, 1, &p1, params).expect("chain");
        mc.run_to(params.tune_sweeps, |_| {});
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| b.iter(|| mc.sweep()));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
