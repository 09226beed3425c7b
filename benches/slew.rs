//! Whole-solve benchmarks of the IDVD planner, as `idvd solve` runs it (starts included).
//! `cargo bench --bench slew`
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use idvd::attitude::slew::{solve, Feasibility, SlewSettings};
use idvd::reproduce::PAPER;

fn bench(c: &mut Criterion) {
    let m = PAPER[0].maneuver();
    let mut g = c.benchmark_group("table2_case1_180deg");
    g.sample_size(10);
    for order in [5usize, 7] {
        for n in [25usize, 50, 100] {
            for feas in [Feasibility::Points, Feasibility::Continuous] {
                let s = SlewSettings {
                    order,
                    points: n,
                    feasibility: feas,
                    ..SlewSettings::default()
                };
                g.bench_with_input(
                    BenchmarkId::new(format!("order{order}_{feas:?}"), n),
                    &s,
                    |b, s| b.iter(|| solve(&m, s).unwrap().tf),
                );
            }
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
