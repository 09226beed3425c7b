//! Whole-solve benchmarks of the IDVD planner as `idvd solve` runs it (starts and, in the
//! default continuous mode, the exchange rounds included), on Table 2's maneuver (Case 1,
//! 180 deg about z, rest to rest). The Clarabel-QP rows are the baseline the dense
//! active-set QP is measured against in the same run, the exact-Hessian rows the baseline of
//! the BFGS default.
//!
//! `cargo bench --bench slew`
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use idvd::attitude::slew::{solve, Feasibility, QpBackend, SlewSettings};
use idvd::reproduce::PAPER;

fn bench(c: &mut Criterion) {
    let m = PAPER[0].maneuver();
    let mut g = c.benchmark_group("idvd_solve");
    g.sample_size(10);
    for order in [5usize, 7] {
        for n in [25usize, 50, 100] {
            let s = SlewSettings {
                order,
                points: n,
                ..SlewSettings::default()
            };
            g.bench_with_input(
                BenchmarkId::new(format!("order{order}_continuous"), n),
                &s,
                |b, s| b.iter(|| solve(&m, s).unwrap().tf),
            );
            let p = SlewSettings {
                feasibility: Feasibility::Points,
                ..s.clone()
            };
            g.bench_with_input(
                BenchmarkId::new(format!("order{order}_points"), n),
                &p,
                |b, s| b.iter(|| solve(&m, s).unwrap().tf),
            );
        }
    }
    // QP engine baseline: the same solves with Clarabel subproblems
    for order in [5usize, 7] {
        let s = SlewSettings {
            order,
            points: 100,
            feasibility: Feasibility::Points,
            qp: QpBackend::Clarabel,
            ..SlewSettings::default()
        };
        g.bench_with_input(
            BenchmarkId::new(format!("order{order}_points_clarabel_qp"), 100),
            &s,
            |b, s| b.iter(|| solve(&m, s).unwrap().tf),
        );
    }
    // Hessian baseline: exact Lagrangian Hessians (second-order duals) when polishing
    for order in [5usize, 7] {
        let s = SlewSettings {
            order,
            points: 100,
            feasibility: Feasibility::Points,
            exact_hessian: true,
            ..SlewSettings::default()
        };
        g.bench_with_input(
            BenchmarkId::new(format!("order{order}_points_exact_hessian"), 100),
            &s,
            |b, s| b.iter(|| solve(&m, s).unwrap().tf),
        );
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
