//! SQP and QP solvers on problems with known solutions.
#![allow(clippy::needless_range_loop)]
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use solvers::{
    ClarabelQp, DenseQp, GoldfarbIdnani, Gradient, Iteration, Jacobian, LagrangianHessian, Nlp,
    NlpDims, PenaltyRule, QpSolver, SolverError, Sqp, SqpProblem, SqpResult, SqpSettings,
    SqpStatus,
};

type Obj = fn(&[f64]) -> f64;
type Grad = fn(&[f64], &mut [f64]);
type Cons = fn(&[f64], &mut [f64], &mut [f64]);
type Jac = fn(&[f64], &mut DMatrix<f64>, &mut DMatrix<f64>);

/// A small NLP from plain functions (full Jacobians, rows picked on request).
struct Fns {
    dims: NlpDims,
    lb: Vec<f64>,
    ub: Vec<f64>,
    f: Obj,
    g: Grad,
    c: Cons,
    j: Jac,
}

impl Nlp for Fns {
    fn dims(&self) -> NlpDims {
        self.dims
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (self.lb.clone(), self.ub.clone())
    }
    fn eval(&mut self, x: &[f64], ce: &mut [f64], ci: &mut [f64]) -> Result<f64, SolverError> {
        (self.c)(x, ce, ci);
        Ok((self.f)(x))
    }
}

impl Gradient for Fns {
    fn gradient(&mut self, x: &[f64], g: &mut [f64]) -> Result<(), SolverError> {
        (self.g)(x, g);
        Ok(())
    }
}

impl Jacobian for Fns {
    fn jacobian(
        &mut self,
        x: &[f64],
        rows: &[usize],
        je: &mut DMatrix<f64>,
        ji: &mut DMatrix<f64>,
    ) -> Result<(), SolverError> {
        let mut full = DMatrix::zeros(self.dims.m_in, self.dims.n);
        (self.j)(x, je, &mut full);
        for (k, &r) in rows.iter().enumerate() {
            ji.row_mut(k).copy_from(&full.row(r));
        }
        Ok(())
    }
}

/// A problem in two unbounded variables with `m_eq` equality and `m_in` inequality rows.
fn two_unbounded(m_eq: usize, m_in: usize, f: Obj, g: Grad, c: Cons, j: Jac) -> Fns {
    Fns {
        dims: NlpDims { n: 2, m_eq, m_in },
        lb: vec![f64::NEG_INFINITY; 2],
        ub: vec![f64::INFINITY; 2],
        f,
        g,
        c,
        j,
    }
}

/// The SQP driven step by step ([`Sqp::init`], [`Sqp::next_iter`]) with the log of every
/// iteration that solved a QP.
fn solve_logged<P: Gradient + Jacobian>(
    sqp: &mut Sqp,
    p: &mut P,
    x0: &[f64],
    hessian: Option<&[f64]>,
) -> (SqpResult, Vec<Iteration>) {
    let mut problem = SqpProblem::new(p);
    let mut state = match sqp.init(&mut problem, x0, hessian) {
        Ok(state) => state,
        Err(failed) => return (*failed, vec![]),
    };
    let mut log = Vec::new();
    let mut status = SqpStatus::MaxIterations;
    while state.iterations() < sqp.settings.max_iter {
        let end = sqp.next_iter(&mut problem, &mut state);
        log.extend(state.take_iteration());
        if let Some(end) = end {
            status = end;
            break;
        }
    }
    (state.into_result(status), log)
}

fn hs71() -> Fns {
    Fns {
        dims: NlpDims {
            n: 4,
            m_eq: 1,
            m_in: 1,
        },
        lb: vec![1.0; 4],
        ub: vec![5.0; 4],
        f: |x| x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2],
        g: |x, g| {
            g[0] = x[3] * (2.0 * x[0] + x[1] + x[2]);
            g[1] = x[0] * x[3];
            g[2] = x[0] * x[3] + 1.0;
            g[3] = x[0] * (x[0] + x[1] + x[2]);
        },
        c: |x, ce, ci| {
            ce[0] = x.iter().map(|v| v * v).sum::<f64>() - 40.0;
            ci[0] = x[0] * x[1] * x[2] * x[3] - 25.0;
        },
        j: |x, je, ji| {
            for i in 0..4 {
                je[(0, i)] = 2.0 * x[i];
                ji[(0, i)] = (0..4).filter(|&k| k != i).map(|k| x[k]).product();
            }
        },
    }
}

#[test]
fn hock_schittkowski_71() {
    for qp in ["gi", "clarabel"] {
        let mut p = hs71();
        let r = if qp == "gi" {
            Sqp::new(SqpSettings::default()).solve(&mut p, &[1.0, 5.0, 5.0, 1.0])
        } else {
            Sqp::with_qp(SqpSettings::default().tol(1e-7), ClarabelQp::default())
                .solve(&mut p, &[1.0, 5.0, 5.0, 1.0])
        };
        assert!(r.status.is_converged(), "{qp}: {:?}", r.status);
        assert!((r.f - 17.014_017_3).abs() < 1e-6, "{qp}: f = {}", r.f);
        let want = [1.0, 4.742_999_4, 3.821_150_3, 1.379_408_2];
        for i in 0..4 {
            assert!((r.x[i] - want[i]).abs() < 1e-5, "{qp}: x = {:?}", r.x);
        }
        assert!(r.kkt.feasibility < 1e-8);
    }
}

#[test]
fn hock_schittkowski_35() {
    let mut p = Fns {
        dims: NlpDims {
            n: 3,
            m_eq: 0,
            m_in: 1,
        },
        lb: vec![0.0; 3],
        ub: vec![f64::INFINITY; 3],
        f: |x| {
            9.0 - 8.0 * x[0] - 6.0 * x[1] - 4.0 * x[2]
                + 2.0 * x[0] * x[0]
                + 2.0 * x[1] * x[1]
                + x[2] * x[2]
                + 2.0 * x[0] * x[1]
                + 2.0 * x[0] * x[2]
        },
        g: |x, g| {
            g[0] = -8.0 + 4.0 * x[0] + 2.0 * x[1] + 2.0 * x[2];
            g[1] = -6.0 + 4.0 * x[1] + 2.0 * x[0];
            g[2] = -4.0 + 2.0 * x[2] + 2.0 * x[0];
        },
        c: |x, _, ci| ci[0] = 3.0 - x[0] - x[1] - 2.0 * x[2],
        j: |_, _, ji| {
            ji[(0, 0)] = -1.0;
            ji[(0, 1)] = -1.0;
            ji[(0, 2)] = -2.0;
        },
    };
    let r = Sqp::new(SqpSettings::default()).solve(&mut p, &[0.5, 0.5, 0.5]);
    assert!(r.status.is_converged());
    assert!((r.f - 1.0 / 9.0).abs() < 1e-9);
    assert!(
        (r.x[0] - 4.0 / 3.0).abs() < 1e-6
            && (r.x[1] - 7.0 / 9.0).abs() < 1e-6
            && (r.x[2] - 4.0 / 9.0).abs() < 1e-6
    );
}

#[test]
fn infeasible_problem_is_reported() {
    // x^2 + y^2 <= 1 and x + y >= 3 have no common point
    let mut p = Fns {
        dims: NlpDims {
            n: 2,
            m_eq: 0,
            m_in: 2,
        },
        lb: vec![-10.0; 2],
        ub: vec![10.0; 2],
        f: |x| x[0] + 2.0 * x[1],
        g: |_, g| {
            g[0] = 1.0;
            g[1] = 2.0;
        },
        c: |x, _, ci| {
            ci[0] = 1.0 - x[0] * x[0] - x[1] * x[1];
            ci[1] = x[0] + x[1] - 3.0;
        },
        j: |x, _, ji| {
            ji[(0, 0)] = -2.0 * x[0];
            ji[(0, 1)] = -2.0 * x[1];
            ji[(1, 0)] = 1.0;
            ji[(1, 1)] = 1.0;
        },
    };
    let r = Sqp::new(SqpSettings::default().max_iter(100)).solve(&mut p, &[0.0, 0.0]);
    assert!(!r.status.is_converged(), "{:?}", r.status);
    assert!(matches!(
        r.status,
        SqpStatus::Infeasible | SqpStatus::LineSearchFailure | SqpStatus::MaxIterations
    ));
    assert!(r.kkt.feasibility > 0.1);
}

#[test]
fn degenerate_dependent_active_constraints() {
    // min x^2 + y^2 s.t. x >= 1, 2x >= 2 (same), x + y >= 1: three active rows at (1, 0)
    let mut p = two_unbounded(
        0,
        3,
        |x| x[0] * x[0] + x[1] * x[1],
        |x, g| {
            g[0] = 2.0 * x[0];
            g[1] = 2.0 * x[1];
        },
        |x, _, ci| {
            ci[0] = x[0] - 1.0;
            ci[1] = 2.0 * x[0] - 2.0;
            ci[2] = x[0] + x[1] - 1.0;
        },
        |_, _, ji| {
            ji[(0, 0)] = 1.0;
            ji[(1, 0)] = 2.0;
            ji[(2, 0)] = 1.0;
            ji[(2, 1)] = 1.0;
        },
    );
    let r = Sqp::new(SqpSettings::default()).solve(&mut p, &[3.0, 2.0]);
    assert!(r.status.is_converged(), "{:?}", r.status);
    assert!((r.x[0] - 1.0).abs() < 1e-8 && r.x[1].abs() < 1e-8);
}

#[test]
fn active_set_changes_along_the_path() {
    // min (x-2)^2 + (y-1)^2 s.t. x^2 <= y, x + y <= 2: solution (1, 1), both active;
    // the start (0, 3) has the second row violated and the first inactive.
    let mut p = two_unbounded(
        0,
        2,
        |x| (x[0] - 2.0).powi(2) + (x[1] - 1.0).powi(2),
        |x, g| {
            g[0] = 2.0 * (x[0] - 2.0);
            g[1] = 2.0 * (x[1] - 1.0);
        },
        |x, _, ci| {
            ci[0] = x[1] - x[0] * x[0];
            ci[1] = 2.0 - x[0] - x[1];
        },
        |x, _, ji| {
            ji[(0, 0)] = -2.0 * x[0];
            ji[(0, 1)] = 1.0;
            ji[(1, 0)] = -1.0;
            ji[(1, 1)] = -1.0;
        },
    );
    let (r, log) = solve_logged(
        &mut Sqp::new(SqpSettings::default()),
        &mut p,
        &[0.0, 3.0],
        None,
    );
    assert!(r.status.is_converged(), "{:?}", r.status);
    assert!(
        (r.x[0] - 1.0).abs() < 1e-7 && (r.x[1] - 1.0).abs() < 1e-7,
        "{:?}",
        r.x
    );
    assert!(r.y_in.iter().all(|&y| y > 0.0));
    assert_eq!(log.len(), r.iterations);
}

#[test]
fn qp_infeasible_and_not_convex_are_errors() {
    let qp = DenseQp {
        g: DMatrix::identity(2, 2),
        c: DVector::zeros(2),
        a_eq: DMatrix::zeros(0, 2),
        b_eq: DVector::zeros(0),
        a_in: DMatrix::from_row_slice(2, 2, &[1.0, 0.0, -1.0, 0.0]),
        b_in: DVector::from_row_slice(&[1.0, 0.0]), // x >= 1 and x <= 0
    };
    assert_eq!(
        GoldfarbIdnani::default().solve(&qp),
        Err(SolverError::QpInfeasible)
    );
    assert_eq!(
        ClarabelQp::default().solve(&qp),
        Err(SolverError::QpInfeasible)
    );
    let mut bad = qp.clone();
    bad.g = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
    assert_eq!(
        GoldfarbIdnani::default().solve(&bad),
        Err(SolverError::NotPositiveDefinite)
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(40))]
    /// Random strictly convex QPs: Goldfarb-Idnani and Clarabel agree.
    #[test]
    fn dense_active_set_agrees_with_clarabel(seed in 0u64..10_000, n in 2usize..8, m in 0usize..20, me in 0usize..2) {
        let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let mut rnd = || { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0 };
        let l = DMatrix::from_fn(n, n, |_, _| rnd());
        let g = &l * l.transpose() + DMatrix::identity(n, n) * 0.1;
        let c = DVector::from_fn(n, |_, _| rnd() * 3.0);
        let x0 = DVector::from_fn(n, |_, _| rnd()); // a feasible point
        let a_in = DMatrix::from_fn(m, n, |_, _| rnd());
        let b_in = &a_in * &x0 - DVector::from_fn(m, |_, _| rnd().abs());
        let a_eq = DMatrix::from_fn(me, n, |_, _| rnd());
        let b_eq = &a_eq * &x0;
        let qp = DenseQp { g, c, a_eq, b_eq, a_in, b_in };
        let a = GoldfarbIdnani::default().solve(&qp).unwrap();
        let b = ClarabelQp::default().solve(&qp).unwrap();
        // a warm-start hint (here: the true active set with every third row flipped) changes
        // the order rows enter, not the solution
        let likely: Vec<bool> = (0..m).map(|i| (a.y_in[i] > 0.0) != (i % 3 == 0)).collect();
        let h = GoldfarbIdnani::default().solve_hinted(&qp, &likely).unwrap();
        prop_assert!((&h.x - &a.x).amax() < 1e-9 * (1.0 + a.x.amax()), "hinted {} vs {}", h.x, a.x);
        prop_assert!((h.objective - a.objective).abs() < 1e-9 * (1.0 + a.objective.abs()));
        // the interior point stops at ~1e-8 duality gap; the active-set solution is exact
        prop_assert!((a.objective - b.objective).abs() < 1e-6 * (1.0 + b.objective.abs()), "{} vs {}", a.objective, b.objective);
        // ... and not above it beyond that: Clarabel's iterate may violate a bound by its
        // ~1e-8 feasibility tolerance, which puts its objective below the optimum by about as
        // much (seed 503, n 3, m 11: 8e-9 below, which failed the earlier 1e-9 margin)
        prop_assert!(a.objective <= b.objective + 1e-7 * (1.0 + b.objective.abs()));
        prop_assert!((&a.x - &b.x).amax() < 1e-3, "{} vs {} (obj {} {})", a.x, b.x, a.objective, b.objective);
        // KKT of the active-set solution
        let r = &qp.g * &a.x + &qp.c - qp.a_eq.transpose() * &a.y_eq - qp.a_in.transpose() * &a.y_in;
        prop_assert!(r.amax() < 1e-9);
        prop_assert!(a.y_in.iter().all(|&y| y >= -1e-12));
        let slack = &qp.a_in * &a.x - &qp.b_in;
        prop_assert!(slack.iter().all(|&v| v >= -1e-9));
    }
}

/// HS71 with its exact Lagrangian Hessian.
struct Hs71Exact(Fns);

impl Nlp for Hs71Exact {
    fn dims(&self) -> NlpDims {
        self.0.dims()
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.0.bounds()
    }
    fn eval(&mut self, x: &[f64], ce: &mut [f64], ci: &mut [f64]) -> Result<f64, SolverError> {
        self.0.eval(x, ce, ci)
    }
}

impl Gradient for Hs71Exact {
    fn gradient(&mut self, x: &[f64], g: &mut [f64]) -> Result<(), SolverError> {
        self.0.gradient(x, g)
    }
}

impl Jacobian for Hs71Exact {
    fn jacobian(
        &mut self,
        x: &[f64],
        rows: &[usize],
        je: &mut DMatrix<f64>,
        ji: &mut DMatrix<f64>,
    ) -> Result<(), SolverError> {
        self.0.jacobian(x, rows, je, ji)
    }
}

impl LagrangianHessian for Hs71Exact {
    fn lagrangian_hessian(
        &mut self,
        x: &[f64],
        sigma: f64,
        y_eq: &[f64],
        y_in: &[f64],
        h: &mut DMatrix<f64>,
    ) -> Result<bool, SolverError> {
        let mut f = DMatrix::zeros(4, 4);
        f[(0, 0)] = 2.0 * x[3];
        for (i, j, v) in [
            (0, 1, x[3]),
            (0, 2, x[3]),
            (0, 3, 2.0 * x[0] + x[1] + x[2]),
            (1, 3, x[0]),
            (2, 3, x[0]),
        ] {
            f[(i, j)] = v;
            f[(j, i)] = v;
        }
        let mut c = DMatrix::zeros(4, 4);
        for i in 0..4 {
            for j in 0..4 {
                if i != j {
                    c[(i, j)] = (0..4).filter(|&k| k != i && k != j).map(|k| x[k]).product();
                }
            }
        }
        *h = f * sigma - DMatrix::identity(4, 4) * (2.0 * y_eq[0]) - c * y_in[0];
        Ok(true)
    }
}

#[test]
fn exact_hessian() {
    let mut p = Hs71Exact(hs71());
    let exact = Sqp::new(SqpSettings::default()).solve_with(
        SqpProblem::new(&mut p).exact_hessian(),
        &[1.0, 5.0, 5.0, 1.0],
        None,
    );
    assert!(exact.status.is_converged(), "{:?}", exact.status);
    assert!((exact.f - 17.014_017_3).abs() < 1e-6);
    assert!(exact.iterations <= 20, "{} iterations", exact.iterations);
    assert!(exact.kkt.stationarity < 1e-6 && exact.kkt.feasibility < 1e-9);
}

#[test]
fn short_steps_with_a_stagnant_objective_stop_as_stalled() {
    // min x^2 + y^2 with an Armijo constant of nearly 1: only steps of about 1e-6 pass the
    // line search, so the objective creeps (the pattern the stall test is for)
    let problem = || {
        two_unbounded(
            0,
            0,
            |x| x[0] * x[0] + x[1] * x[1],
            |x, g| {
                g[0] = 2.0 * x[0];
                g[1] = 2.0 * x[1];
            },
            |_, _, _| {},
            |_, _, _| {},
        )
    };
    let settings = SqpSettings {
        armijo: 1.0 - 1e-6,
        max_iter: 40,
        ..SqpSettings::default()
    };
    let stalled = Sqp::new(SqpSettings {
        stall_window: 5,
        stall_change: 1e-2,
        ..settings.clone()
    })
    .solve(&mut problem(), &[1.0, 1.0]);
    assert_eq!(stalled.status, SqpStatus::Stalled);
    assert!(stalled.iterations < 10, "{} iterations", stalled.iterations);
    assert!(stalled.f < 2.0, "no progress: f = {}", stalled.f);
    // without a stall window the same creep runs to the iteration limit
    let creeping = Sqp::new(settings).solve(&mut problem(), &[1.0, 1.0]);
    assert_eq!(creeping.status, SqpStatus::MaxIterations);
    assert!(creeping.f > 1.0, "f = {}", creeping.f);
}

/// Maratos' example: `min 2 (x1^2 + x2^2 - 1) - x1` on the unit circle, solution `(1, 0)`,
/// where full SQP steps raise the l1 merit near the solution.
fn maratos() -> Fns {
    on_unit_circle(
        |x| 2.0 * (x[0] * x[0] + x[1] * x[1] - 1.0) - x[0],
        |x, g| {
            g[0] = 4.0 * x[0] - 1.0;
            g[1] = 4.0 * x[1];
        },
    )
}

/// `min f(x)` in two unbounded variables on the unit circle `x1^2 + x2^2 = 1`.
fn on_unit_circle(f: Obj, g: Grad) -> Fns {
    two_unbounded(
        1,
        0,
        f,
        g,
        |x, ce, _| ce[0] = x[0] * x[0] + x[1] * x[1] - 1.0,
        |x, je, _| {
            je[(0, 0)] = 2.0 * x[0];
            je[(0, 1)] = 2.0 * x[1];
        },
    )
}

#[test]
fn nonmonotone_line_search_reaches_the_same_solutions() {
    for window in [0usize, 8] {
        let settings = SqpSettings {
            nonmonotone: window,
            ..SqpSettings::default()
        };
        let r = Sqp::new(settings.clone()).solve(&mut hs71(), &[1.0, 5.0, 5.0, 1.0]);
        assert!(r.status.is_converged(), "window {window}: {:?}", r.status);
        assert!(
            (r.f - 17.014_017_3).abs() < 1e-6,
            "window {window}: f = {}",
            r.f
        );
        let r = Sqp::new(settings).solve(&mut maratos(), &[0.8f64.cos(), 0.8f64.sin()]);
        assert!(r.status.is_converged(), "window {window}: {:?}", r.status);
        assert!(
            (r.x[0] - 1.0).abs() < 1e-7 && r.x[1].abs() < 1e-7,
            "window {window}: x = {:?}",
            r.x
        );
        assert!(
            r.iterations < 30,
            "window {window}: {} iterations",
            r.iterations
        );
    }
}

/// Hock-Schittkowski 71 under argmin's `Executor`, with an observer: the same iterates and
/// solution as the direct call, and every iteration observed.
#[test]
fn hs71_under_argmin_executor_matches_the_direct_call() {
    use argmin::core::observers::{Observe, ObserverMode};
    use argmin::core::{Error, Executor, State, KV};
    use solvers::argmin_sqp::{ArgminSqp, SqpIterState};
    use std::sync::{Arc, Mutex};

    /// Records the objective each iteration reports.
    struct Log(Arc<Mutex<Vec<f64>>>);
    impl Observe<SqpIterState> for Log {
        fn observe_iter(&mut self, _: &SqpIterState, kv: &KV) -> Result<(), Error> {
            if let Some(f) = kv.get("f").and_then(|v| v.get_float()) {
                self.0.lock().unwrap().push(f);
            }
            Ok(())
        }
    }

    let x0 = [1.0, 5.0, 5.0, 1.0];
    let (direct, logged) = solve_logged(
        &mut Sqp::new(SqpSettings::default()),
        &mut hs71(),
        &x0,
        None,
    );
    let direct_f: Vec<f64> = logged.iter().map(|it| it.f).collect();
    assert!(direct.status.is_converged(), "{:?}", direct.status);
    // each step's accepted length is logged; the converged iteration took none
    let (last, steps) = logged.split_last().unwrap();
    assert!(last.alpha.is_nan(), "{last:?}");
    assert!(!steps.is_empty());
    for it in steps {
        assert!(it.alpha > 0.0 && it.alpha <= 1.0, "{it:?}");
    }

    let log = Arc::new(Mutex::new(Vec::new()));
    let run = Executor::new(hs71(), ArgminSqp::new(Sqp::new(SqpSettings::default())))
        .configure(|s: SqpIterState| s.param(x0.to_vec()).max_iters(100))
        .add_observer(Log(log.clone()), ObserverMode::Always)
        .run()
        .unwrap();
    let best = run.state.get_best_param().unwrap().clone();
    let iterations = run.state.get_iter();
    let result = run.solver.result().unwrap();
    assert!(result.status.is_converged(), "{:?}", result.status);
    assert_eq!(result.iterations, direct.iterations);
    assert_eq!(iterations as usize, direct.iterations);
    assert_eq!(result.x, direct.x, "the same iterates as the direct call");
    // the known optimum, f* = 17.0140173
    assert!((result.f - 17.014_017_3).abs() < 1e-6, "{}", result.f);
    for (b, x) in best.iter().zip(&direct.x) {
        assert!(
            (b - x).abs() < 1e-9,
            "argmin's best {best:?} vs {:?}",
            direct.x
        );
    }
    assert_eq!(*log.lock().unwrap(), direct_f, "every iteration observed");

    // the executor's iteration limit stops the SQP, reported as such
    let short = Executor::new(hs71(), ArgminSqp::new(Sqp::new(SqpSettings::default())))
        .configure(|s: SqpIterState| s.param(x0.to_vec()).max_iters(2))
        .run()
        .unwrap();
    assert_eq!(short.state.get_iter(), 2);
    assert_eq!(
        short.solver.result().unwrap().status,
        SqpStatus::MaxIterations
    );
}

/// Settings out of range are refused before any evaluation, naming the field.
#[test]
fn invalid_settings_name_the_field() {
    for (settings, field) in [
        (SqpSettings::default().tol(0.0), "tol"),
        (SqpSettings::default().feas_tol(f64::NAN), "feas_tol"),
        (
            SqpSettings {
                armijo: 1.0,
                ..SqpSettings::default()
            },
            "armijo",
        ),
    ] {
        let e = settings.validate().unwrap_err().to_string();
        assert!(e.contains(field), "{e}");
        let r = Sqp::new(settings).solve(&mut hs71(), &[1.0, 5.0, 5.0, 1.0]);
        assert_eq!(r.evaluations, 0);
        match r.status {
            SqpStatus::EvaluationError(msg) => assert!(msg.contains(field), "{msg}"),
            s => panic!("{s:?}"),
        }
    }
    assert!(SqpSettings::default().validate().is_ok());
    let sparse = solvers::SparseSqpSettings::default();
    assert!(sparse.validate().is_ok());
    let e = sparse.clone().prox(0.0).validate().unwrap_err().to_string();
    assert!(e.contains("SparseSqpSettings::prox"), "{e}");
    let e = sparse
        .tol(f64::INFINITY)
        .validate()
        .unwrap_err()
        .to_string();
    assert!(e.contains("SparseSqpSettings::tol"), "{e}");
}

#[test]
fn a_descent_bound_penalty_leaves_an_early_multiplier_spike_behind() {
    // min x1 + x2 on the unit circle (solution -(1, 1) / sqrt(2), multiplier -1/sqrt(2)),
    // started near the centre, where the constraint's gradient is small and the first QP's
    // multiplier is about 5e2
    let problem = || {
        on_unit_circle(
            |x| x[0] + x[1],
            |_, g| {
                g[0] = 1.0;
                g[1] = 1.0;
            },
        )
    };
    let x0 = [0.01, 0.02];
    let run = |penalty| {
        let mut sqp = Sqp::new(SqpSettings::default().max_iter(500).penalty(penalty));
        solve_logged(&mut sqp, &mut problem(), &x0, None)
    };
    let (descent, log) = run(PenaltyRule::DescentBound);
    assert!(descent.status.is_converged(), "{:?}", descent.status);
    assert!(
        descent.iterations <= 40,
        "{} iterations",
        descent.iterations
    );
    for v in &descent.x {
        assert!((v + 0.5f64.sqrt()).abs() < 1e-6, "{:?}", descent.x);
    }
    assert!(log.iter().all(|it| !it.elastic));
    // the monotone penalty keeps the spike (8e2): on the circle a step along it violates
    // the constraint to second order at that price, and the iterates creep along the
    // circle, far from the solution after 500 iterations
    let (monotone, _) = run(PenaltyRule::Monotone);
    assert_eq!(monotone.status, SqpStatus::MaxIterations);
    assert!(monotone.x[1] > 0.0, "{:?}", monotone.x);
}

/// A point within tolerance of a KKT point whose QP multipliers miss it: min
/// `x1^2 / 2 + c x1 x2` on `x2 = 0` at `x1 = 5e-7` (stationary to `|g1| = 5e-7`, within the
/// tolerance 1e-6), with the Hessian hint `[[1, c], [c, c^2 + 1]]`, `c = 100`. The QP's
/// step `d1 = -g1` leaves the residual `B d = (g1, c g1)`, 5e-5; the least-squares
/// multiplier `y = g2` leaves `g1`, so with `SqpSettings::least_squares_kkt` the first
/// iteration certifies the point (the QP multipliers alone take a second iteration, at
/// `x1 = 0`).
#[test]
fn least_squares_multipliers_certify_a_point_the_qp_multipliers_miss() {
    const C: f64 = 100.0;
    let mut p = two_unbounded(
        1,
        0,
        |x| 0.5 * x[0] * x[0] + C * x[0] * x[1],
        |x, g| {
            g[0] = x[0] + C * x[1];
            g[1] = C * x[0];
        },
        |x, ce, _| ce[0] = x[1],
        |_, je, _| je[(0, 1)] = 1.0,
    );
    let hint = [1.0, C, C, C * C + 1.0];
    let x0 = [5e-7, 0.0];
    let mut solve = |least_squares: bool| {
        let s = SqpSettings::default()
            .tol(1e-6)
            .least_squares_kkt(least_squares);
        Sqp::new(s).solve_with(SqpProblem::new(&mut p), &x0, Some(&hint))
    };
    let qp_only = solve(false);
    assert_eq!(qp_only.status, SqpStatus::Converged);
    assert_eq!(qp_only.iterations, 2, "{qp_only:?}");
    let r = solve(true);
    assert_eq!(r.status, SqpStatus::Converged);
    assert_eq!(r.iterations, 1, "{r:?}");
    assert_eq!(r.x, x0);
    assert!(r.kkt.stationarity <= 1e-6, "{:?}", r.kkt);
    // the multiplier of x2 = 0 is g2 = c x1
    assert!((r.y_eq[0] - C * x0[0]).abs() < 1e-12, "{:?}", r.y_eq);
}

/// A flat warm-start model (Hessian hint `1e-6 I`) on `min -x1` in the band
/// `0.01 - (x2 - x1^2)^2 >= 0` along a parabola, `x1 <= 10`, from the origin: the QP steps
/// head for `x1 = 10` at once and the line search cuts them to the band. With
/// `SqpSettings::restart_after_cuts(3)` the iterates are those of the kept model up to the
/// third consecutive step cut to 0.05 or less, and the next QP step (on the restarted
/// model) differs; both solves reach the corner `x1 = 10` inside the band.
#[test]
fn a_run_of_cut_steps_restarts_the_quasi_newton_model() {
    let mut p = two_unbounded(
        0,
        1,
        |x| -x[0],
        |_, g| {
            g[0] = -1.0;
            g[1] = 0.0;
        },
        |x, _, ci| ci[0] = 0.01 - (x[1] - x[0] * x[0]).powi(2),
        |x, _, ji| {
            let e = x[1] - x[0] * x[0];
            ji[(0, 0)] = 4.0 * e * x[0];
            ji[(0, 1)] = -2.0 * e;
        },
    );
    p.ub[0] = 10.0;
    let hint = [1e-6, 0.0, 0.0, 1e-6];
    let mut solve = |restart: usize| {
        let mut sqp = Sqp::new(SqpSettings::default().restart_after_cuts(restart));
        solve_logged(&mut sqp, &mut p, &[0.0, 0.0], Some(&hint))
    };
    let (kept, kept_log) = solve(0);
    let (restarted, restarted_log) = solve(3);
    for r in [&kept, &restarted] {
        assert_eq!(r.status, SqpStatus::Converged, "{r:?}");
        assert!((r.x[0] - 10.0).abs() < 1e-9, "{:?}", r.x);
        assert!((r.x[1] - 100.0).abs() <= 0.1 + 1e-9, "{:?}", r.x);
    }
    // the third of the first three consecutive cut steps
    let third = kept_log
        .windows(3)
        .position(|w| w.iter().all(|it| it.alpha <= 0.05))
        .expect("a run of three cut steps")
        + 2;
    let same = |a: &Iteration, b: &Iteration| a.f == b.f && a.step == b.step && a.alpha == b.alpha;
    for k in 0..=third {
        assert!(same(&kept_log[k], &restarted_log[k]), "iteration {k}");
    }
    assert_ne!(kept_log[third + 1].step, restarted_log[third + 1].step);
}
