//! Whole-solve benchmarks of the IDVD planner as `idvd solve` runs it (starts and, in the
//! default continuous mode, the exchange rounds included), on Table 2's maneuver (Case 1,
//! 180 deg about z, rest to rest). The Clarabel-QP rows are the baseline the dense
//! active-set QP is measured against in the same run, the exact-Hessian rows the baseline of
//! the BFGS default, the one-thread rows the baseline of the starts run on every core.
//!
//! The `jacobian` group times one NLP Jacobian at a start point, of all torque rows and of
//! the screened working set: the planner's f64 reverse-mode tangents against the dual-number
//! reference in the same run.
//!
//! The `argmin` group runs one SQP solve of the order-5 and order-7 planner NLPs (50 points,
//! the first start) directly and under argmin's `Executor`: the direct call is the baseline
//! of the executor's overhead.
//!
//! `cargo bench --bench slew`
// the allocator `idvd` runs with (the `mimalloc` feature; `--no-default-features` for the
// system allocator)
#[cfg(feature = "mimalloc")]
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use idvd::attitude::slew::{solve, Feasibility, QpBackend, SlewProblem, SlewSettings};
use idvd::core::trajectory::linspace;
use idvd::core::{FlatProblem, SpeedLawKind};
use idvd::paper::PAPER;
use idvd::solvers::argmin_sqp::{ArgminSqp, SqpIterState};
use idvd::solvers::idvd::{starts, HandWritten, IdvdNlp, Layout, Objective};
use idvd::solvers::{Jacobian, Nlp, Screening, Sqp, SqpSettings};
use nalgebra::DMatrix;

fn jacobian(c: &mut Criterion) {
    let m = PAPER[0].maneuver();
    let mut g = c.benchmark_group("jacobian");
    for order in [5usize, 7] {
        let problem = SlewProblem::new(&m, order).unwrap();
        let layout = Layout::new(problem.boundary_len(), SpeedLawKind::Eq20, &[]).unwrap();
        let x = starts(&problem, &layout, 1, 1, false).unwrap()[0].clone();
        let hand = HandWritten(&problem);
        for n in [25usize, 100] {
            let mut nlp = IdvdNlp::new(&hand, &layout, Objective::Time, linspace(n));
            let d = nlp.dims();
            let rows: Vec<usize> = (0..6 * n).collect();
            let mut je = DMatrix::zeros(0, d.n);
            let mut j = DMatrix::zeros(rows.len(), d.n);
            g.bench_function(BenchmarkId::new(format!("order{order}_tangent"), n), |b| {
                b.iter(|| nlp.jacobian(&x, &rows, &mut je, &mut j).unwrap())
            });
            g.bench_function(BenchmarkId::new(format!("order{order}_duals"), n), |b| {
                b.iter(|| nlp.jacobian_with_duals(&x, &rows, &mut j).unwrap())
            });
            // the screened working set at the start point (the rows an SQP iteration needs)
            let mut c = vec![0.0; d.m_in];
            nlp.eval(&x, &mut [], &mut c).unwrap();
            let work: Vec<usize> = nlp
                .working_set(&x, &c)
                .into_iter()
                .filter(|&r| r < 6 * n)
                .collect();
            let mut jw = DMatrix::zeros(work.len(), d.n);
            let id = |kind: &str| BenchmarkId::new(format!("order{order}_{kind}_working_set"), n);
            g.bench_function(id("tangent"), |b| {
                b.iter(|| nlp.jacobian(&x, &work, &mut je, &mut jw).unwrap())
            });
            g.bench_function(id("duals"), |b| {
                b.iter(|| nlp.jacobian_with_duals(&x, &work, &mut jw).unwrap())
            });
        }
    }
    g.finish();
}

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

fn argmin_overhead(c: &mut Criterion) {
    use argmin::core::Executor;
    let m = PAPER[0].maneuver();
    let mut g = c.benchmark_group("argmin");
    for order in [5usize, 7] {
        let problem = SlewProblem::new(&m, order).unwrap();
        let layout = Layout::new(problem.boundary_len(), SpeedLawKind::Eq20, &[]).unwrap();
        let x0 = starts(&problem, &layout, 1, 1, false).unwrap()[0].clone();
        let hand = HandWritten(&problem);
        let nlp = || IdvdNlp::new(&hand, &layout, Objective::Time, linspace(50));
        let settings = SqpSettings::default();
        let direct = || Sqp::new(settings.clone()).solve(&mut nlp(), &x0);
        let executor = || {
            Executor::new(nlp(), ArgminSqp::new(Sqp::new(settings.clone())))
                .configure(|s: SqpIterState| s.param(x0.clone()))
                .run()
                .unwrap()
                .solver
                .result()
                .unwrap()
        };
        // the two paths make the same iterations
        assert_eq!(direct().x, executor().x);
        g.bench_function(BenchmarkId::new(format!("order{order}_direct"), 50), |b| {
            b.iter(|| direct().f)
        });
        g.bench_function(
            BenchmarkId::new(format!("order{order}_executor"), 50),
            |b| b.iter(|| executor().f),
        );
    }
    g.finish();
}

criterion_group!(benches, jacobian, bench, argmin_overhead);
criterion_main!(benches);
