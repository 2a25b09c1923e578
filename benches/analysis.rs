//! Criterion benchmarks of the dynamical matrix and its full eigendecomposition at N = 400
//! (`analysis::<operation>/<family>/400`, a 2400 × 2400 matrix for the general ellipsoid): a
//! random state compressed affinely from φ = 0.3 to φ = 0.62 (overlapping, every particle in
//! contact), built once outside the timed loop from a fixed seed. Target (issue 4): matrix plus
//! eigendecomposition under 10 s on the 2-core development machine.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hint::black_box;
use superjam::analysis::dynamical::dynamical_matrix;
use superjam::analysis::modes::spectrum;
use superjam::analysis::State;
use superjam::geometry::{Pose, Shape};
use superjam::io::{Packing, ProtocolRecord};
use superjam::protocol::init::random_dilute;

fn state(shape: &Shape, n: usize) -> State {
    let mut s = random_dilute(shape, n, 0.3, 7).expect("initial state");
    let l = (n as f64 * shape.volume() / 0.62).cbrt();
    s.rescale_box(l).expect("box");
    let poses: Vec<Pose> = s
        .centers
        .iter()
        .zip(&s.orient)
        .map(|(c, q)| Pose::new(*c, *q))
        .collect();
    let p = Packing::new(shape, l, 7, ProtocolRecord::new("bench"), &poses);
    State::new(&p).expect("state")
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("analysis");
    g.sample_size(10);
    for (name, shape) in [
        ("ellipsoid", Shape::new(1.0, [0.8, 1.0, 1.25]).unwrap()),
        ("sphere", Shape::sphere(1.0).unwrap()),
    ] {
        let n = 400;
        let st = state(&shape, n);
        let m = dynamical_matrix(&st, 1e-9).expect("matrix").m;
        g.bench_with_input(
            BenchmarkId::new(format!("dynamical_matrix/{name}"), n),
            &n,
            |b, _| b.iter(|| black_box(dynamical_matrix(&st, 1e-9).expect("matrix"))),
        );
        g.bench_with_input(BenchmarkId::new(format!("eigen/{name}"), n), &n, |b, _| {
            b.iter(|| black_box(spectrum(&m, st.basis.dof).expect("eigen")))
        });
        g.bench_with_input(
            BenchmarkId::new(format!("matrix_and_eigen/{name}"), n),
            &n,
            |b, _| {
                b.iter(|| {
                    let m = dynamical_matrix(&st, 1e-9).expect("matrix").m;
                    black_box(spectrum(&m, st.basis.dof).expect("eigen"))
                })
            },
        );
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
