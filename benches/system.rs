//! Criterion benchmarks of the total energy and gradient (`system::energy_grad/<family>/<N>`):
//! a random state compressed affinely from φ = 0.3 to φ = 0.62 (overlapping, as in a minimiser
//! near jamming), evaluated repeatedly so that every pair is warm-started, as in a minimisation.
//! N from 100 to 10⁴ shows the scaling (it must be linear). `system::energy_grad_jammed`
//! evaluates a jammed N = 400 packing (the self-dual ellipsoid fixture of the analysis tests,
//! `tests/fixtures/analysis/sd_n400_s1.json`, Protocol 1 at U/N ≈ 1e-10).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::hint::black_box;
use superjam::energy::System;
use superjam::geometry::Shape;
use superjam::protocol::init::random_dilute;

fn dense(shape: &Shape, n: usize) -> System {
    let mut s = random_dilute(shape, n, 0.3, 7).expect("initial state");
    let l = (n as f64 * shape.volume() / 0.62).cbrt();
    s.rescale_box(l).expect("box");
    s
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("system::energy_grad");
    for (name, shape) in [
        ("sphere", Shape::sphere(1.0).unwrap()),
        ("ellipsoid", Shape::new(1.0, [0.8, 1.0, 1.25]).unwrap()),
        ("superball_p1.5", Shape::new(1.5, [1.0; 3]).unwrap()),
        // general exponents (q = 2.43, 2p = 1.7): the support form with anchored powers
        ("p0.85_0.7_1_2", Shape::new(0.85, [0.7, 1.0, 2.0]).unwrap()),
    ] {
        for n in [100usize, 400, 1600, 3200, 10_000] {
            let mut s = dense(&shape, n);
            let mut grad = vec![0.0; n * s.coords_per_particle()];
            s.energy_grad(&mut grad).expect("first evaluation");
            g.throughput(Throughput::Elements(n as u64));
            g.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| {
                b.iter(|| black_box(s.energy_grad(&mut grad).expect("evaluation")))
            });
        }
    }
    g.finish();
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/analysis/sd_n400_s1.json"
    );
    let packing = superjam::io::Packing::read(path).expect("jammed fixture");
    let mut s = superjam::analysis::system_from_packing(&packing).expect("system");
    let mut grad = vec![0.0; s.n() * s.coords_per_particle()];
    s.energy_grad(&mut grad).expect("first evaluation");
    let mut g = c.benchmark_group("system::energy_grad_jammed");
    g.throughput(Throughput::Elements(s.n() as u64));
    g.bench_function("self_dual/400", |b| {
        b.iter(|| black_box(s.energy_grad(&mut grad).expect("evaluation")))
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).warm_up_time(std::time::Duration::from_millis(300)).measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
