//! The SQP methods as [argmin](https://argmin-rs.org) [`Solver`]s, to run under argmin's
//! [`Executor`](argmin::core::Executor) with its observers, time-outs and iteration limits.
//!
//! Each argmin iteration is one [`Sqp::next_iter`] ([`ArgminSqp`], for any [`Gradient`] +
//! [`Jacobian`] problem: every inequality row linearised, BFGS) or one
//! [`SparseSqp::next_iter`] ([`ArgminSparseSqp`], for [`Gradient`] + [`SparseJacobian`] +
//! [`BlockHessian`] problems; the pseudospectral method runs this way), so the iterates are
//! those of the direct calls. The parameter vector is a `Vec<f64>`.
//!
//! argmin ranks iterates by cost alone, which for a constrained problem would let an
//! infeasible point with a low objective count as the best. The state's cost is therefore the
//! objective at feasible iterates (largest violation within [`SqpSettings::feas_tol`]) and
//! `+inf` at infeasible ones, so `best_param` is the best feasible iterate. The SQP's own
//! result (status, multipliers, KKT residuals, counts) is [`ArgminSqp::result`].
//!
//! Every iteration that solved a QP reports to the observers the keys `f`, `stationarity`,
//! `feasibility`, `complementarity`, `step` (`|d|_inf`), `alpha` (the accepted step length;
//! NaN where the dense SQP does not report it), `working` (working-set size) and `elastic`.
//!
//! ```
//! use argmin::core::{observers::ObserverMode, Executor, State};
//! use nalgebra::DMatrix;
//! use solvers::argmin_sqp::{ArgminSqp, SqpIterState};
//! use solvers::{Gradient, Jacobian, Nlp, NlpDims, SolverError, Sqp, SqpSettings};
//!
//! /// min (x0 - 1)^2 + (x1 - 2)^2  s.t.  x0 + x1 <= 2
//! struct P;
//! impl Nlp for P {
//!     fn dims(&self) -> NlpDims { NlpDims { n: 2, m_eq: 0, m_in: 1 } }
//!     fn bounds(&self) -> (Vec<f64>, Vec<f64>) { (vec![f64::NEG_INFINITY; 2], vec![f64::INFINITY; 2]) }
//!     fn eval(&mut self, x: &[f64], _: &mut [f64], c: &mut [f64]) -> Result<f64, SolverError> {
//!         c[0] = 2.0 - x[0] - x[1];
//!         Ok((x[0] - 1.0).powi(2) + (x[1] - 2.0).powi(2))
//!     }
//! }
//! impl Gradient for P {
//!     fn gradient(&mut self, x: &[f64], g: &mut [f64]) -> Result<(), SolverError> {
//!         g[0] = 2.0 * (x[0] - 1.0);
//!         g[1] = 2.0 * (x[1] - 2.0);
//!         Ok(())
//!     }
//! }
//! impl Jacobian for P {
//!     fn jacobian(&mut self, _: &[f64], rows: &[usize], _: &mut DMatrix<f64>, j: &mut DMatrix<f64>) -> Result<(), SolverError> {
//!         for (i, _) in rows.iter().enumerate() { j[(i, 0)] = -1.0; j[(i, 1)] = -1.0; }
//!         Ok(())
//!     }
//! }
//!
//! let solver = ArgminSqp::new(Sqp::new(SqpSettings::default()));
//! let run = Executor::new(P, solver)
//!     .configure(|state: SqpIterState| state.param(vec![0.0, 0.0]).max_iters(50))
//!     .run()
//!     .unwrap();
//! let x = run.state.get_best_param().unwrap();
//! assert!((x[0] - 0.5).abs() < 1e-8 && (x[1] - 1.5).abs() < 1e-8);
//! let result = run.solver.result().unwrap();
//! assert!(result.status.is_converged());
//! ```
use crate::goldfarb_idnani::GoldfarbIdnani;
use crate::nlp::{BlockHessian, Gradient, Jacobian, SparseJacobian};
use crate::qp::QpSolver;
use crate::sparse_sqp::{SparseSqp, SparseSqpState};
use crate::sqp::{Iteration, Sqp, SqpResult, SqpSettings, SqpState, SqpStatus};
use crate::sqp_problem::SqpProblem;
use argmin::core::{
    ArgminError, Error, IterState, Problem, Solver, State, TerminationReason, TerminationStatus, KV,
};

/// The observers of an SQP run (argmin's container: each observer with its
/// [`ObserverMode`](argmin::core::observers::ObserverMode)), as the pseudospectral solve takes
/// them.
pub type SqpObservers = argmin::core::observers::Observers<SqpIterState>;

/// The argmin state the SQP runs with: `Vec<f64>` parameters and an `f64` cost; no
/// gradient, Jacobian or Hessian is kept in it (the SQP keeps its own).
pub type SqpIterState = IterState<Vec<f64>, (), (), (), (), f64>;

/// [`Sqp`] as an argmin [`Solver`] (see the [module documentation](self)).
#[derive(Debug, Clone)]
pub struct ArgminSqp<Q: QpSolver = GoldfarbIdnani> {
    sqp: Sqp<Q>,
    hessian: Option<Vec<f64>>,
    state: Option<SqpState>,
    /// how the SQP ended, once it has
    end: Option<SqpStatus>,
    /// the result of a start that could not be evaluated
    failed: Option<SqpResult>,
}

impl<Q: QpSolver> ArgminSqp<Q> {
    /// The solver for argmin's `Executor`. Its iteration limit is the smaller of
    /// [`SqpSettings::max_iter`] and the executor's `max_iters`.
    pub fn new(sqp: Sqp<Q>) -> Self {
        Self {
            sqp,
            hessian: None,
            state: None,
            end: None,
            failed: None,
        }
    }

    /// Start the quasi-Newton model from `hessian` (row-major `n x n`, as
    /// [`SqpResult::hessian`]) instead of the identity.
    pub fn with_hessian(mut self, hessian: Vec<f64>) -> Self {
        self.hessian = Some(hessian);
        self
    }

    /// The SQP's settings.
    pub fn settings(&self) -> &SqpSettings {
        &self.sqp.settings
    }

    /// The SQP's result once the executor has run: the status it ended with (or
    /// [`SqpStatus::MaxIterations`] when the executor stopped it, e.g. at its `max_iters` or
    /// time-out), the returned point, multipliers and counts. `None` before a run.
    pub fn result(self) -> Option<SqpResult> {
        if let Some(failed) = self.failed {
            return Some(failed);
        }
        let end = self.end.unwrap_or(SqpStatus::MaxIterations);
        self.state.map(|state| state.into_result(end))
    }
}

/// The argmin cost of an SQP iterate: the objective when feasible to `feas_tol`, `+inf`
/// otherwise.
fn cost(f: f64, violation: f64, feas_tol: f64) -> f64 {
    if violation <= feas_tol {
        f
    } else {
        f64::INFINITY
    }
}

/// The observers' key-value store of one iteration's log line.
fn kv_of(it: &Iteration) -> KV {
    let mut kv = KV::new();
    kv.insert("f", it.f.into())
        .insert("stationarity", it.kkt.stationarity.into())
        .insert("feasibility", it.kkt.feasibility.into())
        .insert("complementarity", it.kkt.complementarity.into())
        .insert("step", it.step.into())
        .insert("alpha", it.alpha.into())
        .insert("working", (it.working as u64).into())
        .insert("elastic", it.elastic.into());
    kv
}

/// argmin's termination status for an SQP that ended with `end` (or not yet) after `iter`
/// of at most `max_iter` iterations.
fn termination(end: Option<&SqpStatus>, iter: u64, max_iter: usize) -> TerminationStatus {
    match end {
        Some(SqpStatus::Converged) => {
            TerminationStatus::Terminated(TerminationReason::SolverConverged)
        }
        Some(status) => {
            TerminationStatus::Terminated(TerminationReason::SolverExit(format!("{status:?}")))
        }
        None if iter >= max_iter as u64 => {
            TerminationStatus::Terminated(TerminationReason::MaxItersReached)
        }
        None => TerminationStatus::NotTerminated,
    }
}

/// The starting point of the executor's state, or the error that says it is missing.
fn start(state: &mut SqpIterState, solver: &str) -> Result<Vec<f64>, Error> {
    state.take_param().ok_or_else(|| -> Error {
        ArgminError::NotInitialized {
            text: format!("{solver} needs a starting point: configure the state with `param`"),
        }
        .into()
    })
}

fn no_problem() -> Error {
    ArgminError::NotInitialized {
        text: "the executor holds no problem".into(),
    }
    .into()
}

fn not_initialised(solver: &str) -> Error {
    ArgminError::NotInitialized {
        text: format!("{solver}::next_iter before init"),
    }
    .into()
}

impl<O: Gradient + Jacobian, Q: QpSolver> Solver<O, SqpIterState> for ArgminSqp<Q> {
    fn name(&self) -> &str {
        "SQP"
    }

    fn init(
        &mut self,
        problem: &mut Problem<O>,
        mut state: SqpIterState,
    ) -> Result<(SqpIterState, Option<KV>), Error> {
        let x0 = start(&mut state, "ArgminSqp")?;
        let prob = problem.problem.as_mut().ok_or_else(no_problem)?;
        self.end = None;
        self.failed = None;
        match self
            .sqp
            .init(&mut SqpProblem::new(prob), &x0, self.hessian.as_deref())
        {
            Ok(st) => {
                let c = cost(st.f(), st.violation(), self.sqp.settings.feas_tol);
                state = state.param(st.x().to_vec()).cost(c);
                self.state = Some(st);
            }
            Err(failed) => {
                self.end = Some(failed.status.clone());
                self.failed = Some(*failed);
                state = state.param(x0);
            }
        }
        Ok((state, None))
    }

    fn next_iter(
        &mut self,
        problem: &mut Problem<O>,
        state: SqpIterState,
    ) -> Result<(SqpIterState, Option<KV>), Error> {
        let (Some(prob), Some(st)) = (problem.problem.as_mut(), self.state.as_mut()) else {
            return Err(not_initialised("ArgminSqp"));
        };
        self.end = self.sqp.next_iter(&mut SqpProblem::new(prob), st);
        let kv = st.take_iteration().map(|it| kv_of(&it));
        let c = cost(st.f(), st.violation(), self.sqp.settings.feas_tol);
        Ok((state.param(st.x().to_vec()).cost(c), kv))
    }

    fn terminate(&mut self, state: &SqpIterState) -> TerminationStatus {
        termination(
            self.end.as_ref(),
            state.get_iter(),
            self.sqp.settings.max_iter,
        )
    }
}

/// [`SparseSqp`] as an argmin [`Solver`] (see the [module documentation](self)).
pub struct ArgminSparseSqp {
    sqp: SparseSqp,
    multipliers: Option<Vec<f64>>,
    state: Option<SparseSqpState>,
    /// how the SQP ended, once it has
    end: Option<SqpStatus>,
    /// the result of a start that could not be evaluated
    failed: Option<SqpResult>,
}

impl ArgminSparseSqp {
    /// The solver for argmin's `Executor`. Its iteration limit is the smaller of
    /// [`SparseSqpSettings::max_iter`](crate::SparseSqpSettings::max_iter) and the
    /// executor's `max_iters`.
    pub fn new(sqp: SparseSqp) -> Self {
        Self {
            sqp,
            multipliers: None,
            state: None,
            end: None,
            failed: None,
        }
    }

    /// Start from the constraint multipliers `y0` (`[y_eq, y_in]`, as
    /// [`SparseSqp::solve_from`]) instead of zero.
    pub fn with_multipliers(mut self, y0: Vec<f64>) -> Self {
        self.multipliers = Some(y0);
        self
    }

    /// The SQP's result once the executor has run (as [`ArgminSqp::result`]).
    pub fn result(self) -> Option<SqpResult> {
        if let Some(failed) = self.failed {
            return Some(failed);
        }
        let end = self.end.unwrap_or(SqpStatus::MaxIterations);
        self.state.map(|state| state.into_result(end))
    }
}

impl<O: Gradient + SparseJacobian + BlockHessian> Solver<O, SqpIterState> for ArgminSparseSqp {
    fn name(&self) -> &str {
        "sparse SQP"
    }

    fn init(
        &mut self,
        problem: &mut Problem<O>,
        mut state: SqpIterState,
    ) -> Result<(SqpIterState, Option<KV>), Error> {
        let x0 = start(&mut state, "ArgminSparseSqp")?;
        let prob = problem.problem.as_mut().ok_or_else(no_problem)?;
        self.end = None;
        self.failed = None;
        match self.sqp.init(prob, &x0, self.multipliers.as_deref()) {
            Ok(st) => {
                let c = cost(st.f(), st.violation(), self.sqp.settings.feas_tol);
                state = state.param(st.x().to_vec()).cost(c);
                self.state = Some(st);
            }
            Err(failed) => {
                self.end = Some(failed.status.clone());
                self.failed = Some(*failed);
                state = state.param(x0);
            }
        }
        Ok((state, None))
    }

    fn next_iter(
        &mut self,
        problem: &mut Problem<O>,
        state: SqpIterState,
    ) -> Result<(SqpIterState, Option<KV>), Error> {
        let (Some(prob), Some(st)) = (problem.problem.as_mut(), self.state.as_mut()) else {
            return Err(not_initialised("ArgminSparseSqp"));
        };
        self.end = self.sqp.next_iter(prob, st);
        let kv = st.take_iteration().map(|it| kv_of(&it));
        let c = cost(st.f(), st.violation(), self.sqp.settings.feas_tol);
        Ok((state.param(st.x().to_vec()).cost(c), kv))
    }

    fn terminate(&mut self, state: &SqpIterState) -> TerminationStatus {
        termination(
            self.end.as_ref(),
            state.get_iter(),
            self.sqp.settings.max_iter,
        )
    }
}
