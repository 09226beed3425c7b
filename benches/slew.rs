//! Whole-solve benchmarks of the IDVD planner as `idvd solve` runs it (starts and, in the
//! default continuous mode, the exchange rounds included), on Table 2's maneuver (Case 1,
//! 180 deg about z, rest to rest). The Clarabel-QP rows are the baseline the dense
//! active-set QP is measured against in the same run, the exact-Hessian rows the baseline of
//! the BFGS default, the one-thread rows the baseline of the starts run on every core.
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
    // baselines of the same 100-point solves: Clarabel QP subproblems, exact Hessians
    for order in [5usize, 7] {
        let base = SlewSettings {
            order,
            points: 100,
            feasibility: Feasibility::Points,
            ..SlewSettings::default()
        };
        let variants = [
            (
                "clarabel_qp",
                SlewSettings {
                    qp: QpBackend::Clarabel,
                    ..base.clone()
                },
            ),
            (
                "exact_hessian",
                SlewSettings {
                    exact_hessian: true,
                    ..base.clone()
                },
            ),
            ("one_thread", SlewSettings { threads: 1, ..base }),
        ];
        for (name, s) in variants {
            g.bench_with_input(
                BenchmarkId::new(format!("order{order}_points_{name}"), 100),
                &s,
                |b, s| b.iter(|| solve(&m, s).unwrap().tf),
            );
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
