//! Criterion benchmarks of the dynamical matrix and its full eigendecomposition at N = 400
//! (`analysis::<operation>/self_dual/400`): the jammed Protocol 1 packing of self-dual ellipsoids
//! (1, 0.8, 1.25) in `tests/fixtures/analysis/sd_n400_s1.json` (N_c = 2219, a 2400 × 2400
//! matrix), read once outside the timed loop. Target (issue 4): matrix plus eigendecomposition
//! under 10 s on the 2-core development machine.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hint::black_box;
use superjam::analysis::dynamical::dynamical_matrix;
use superjam::analysis::modes::spectrum;
use superjam::analysis::State;
use superjam::io::Packing;

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("analysis");
    g.sample_size(10);
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/analysis/sd_n400_s1.json"
    );
    let st = State::new(&Packing::read(path).expect("fixture")).expect("state");
    let n = st.full.n();
    let h = 1e-10;
    let m = dynamical_matrix(&st, h).expect("matrix").m;
    g.bench_with_input(
        BenchmarkId::new("dynamical_matrix/self_dual", n),
        &n,
        |b, _| b.iter(|| black_box(dynamical_matrix(&st, h).expect("matrix"))),
    );
    g.bench_with_input(BenchmarkId::new("eigen/self_dual", n), &n, |b, _| {
        b.iter(|| black_box(spectrum(&m, st.basis.dof).expect("eigen")))
    });
    g.bench_with_input(
        BenchmarkId::new("matrix_and_eigen/self_dual", n),
        &n,
        |b, _| {
            b.iter(|| {
                let m = dynamical_matrix(&st, h).expect("matrix").m;
                black_box(spectrum(&m, st.basis.dof).expect("eigen"))
            })
        },
    );
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
