//! Gauss pseudospectral reference solves (the paper's GPOPS rows of Tables 2-6 at 100 nodes,
//! and Table 2 also at 25 and 50), from the IDVD warm start
//! (order 5, 25 points, computed once outside the timing). The default 100-node solve goes
//! through a 25-node solve and carries its costates over; the cold 100-node solve from the
//! IDVD guess is one baseline measured in the same run; the other solves Tables 2 and 3
//! with whole (not condensed) QPs, as before the condensing (`SparseSqpSettings::condense`).
//!
//! `cargo bench --bench reference`
// the allocator `idvd` runs with (the `mimalloc` feature; `--no-default-features` for the
// system allocator)
#[cfg(feature = "mimalloc")]
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use idvd::attitude::time_optimal::{self, Guess, ReferenceSettings};
use idvd::solvers::argmin_sqp::SqpObservers;
use idvd::{cli::reproduce::COARSE_NODES, paper::PAPER};

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("gauss_ps");
    g.sample_size(10);
    for case in PAPER.iter() {
        let m = case.maneuver();
        let guess = Guess::idvd_default(&m).unwrap();
        let nodes: &[usize] = if case.table == 2 {
            &[25, 50, 100]
        } else {
            &[100]
        };
        for &n in nodes {
            let s = ReferenceSettings {
                nodes: n,
                coarse_nodes: (n > COARSE_NODES).then_some(COARSE_NODES),
                ..ReferenceSettings::default()
            };
            g.bench_with_input(
                BenchmarkId::new(format!("table{}", case.table), n),
                &s,
                |b, s| {
                    b.iter(|| {
                        time_optimal::solve(&m, &guess, s, &SqpObservers::new())
                            .unwrap()
                            .tf
                    })
                },
            );
        }
        if case.table <= 3 {
            let mut whole = ReferenceSettings {
                nodes: 100,
                coarse_nodes: Some(COARSE_NODES),
                ..ReferenceSettings::default()
            };
            whole.sqp.condense = false;
            g.bench_with_input(
                BenchmarkId::new(format!("table{}_whole_qp", case.table), 100),
                &whole,
                |b, s| {
                    b.iter(|| {
                        time_optimal::solve(&m, &guess, s, &SqpObservers::new())
                            .unwrap()
                            .tf
                    })
                },
            );
        }
        if case.table == 2 {
            let cold = ReferenceSettings {
                nodes: 100,
                ..ReferenceSettings::default()
            };
            g.bench_with_input(BenchmarkId::new("table2_cold", 100), &cold, |b, s| {
                b.iter(|| {
                    time_optimal::solve(&m, &guess, s, &SqpObservers::new())
                        .unwrap()
                        .tf
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
