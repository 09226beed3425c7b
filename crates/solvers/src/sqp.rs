//! A line-search SQP method for problems with few variables and many inequalities.
//!
//! Each iteration solves the QP `min 1/2 d'Bd + g'd` s.t. `J_eq d + c_eq = 0`,
//! `J_W d + c_W >= 0` (working set `W`: every row, or those of [`crate::Screening`]),
//! `lb <= x + d <= ub`, with `B` a Powell-damped BFGS approximation of the Lagrangian
//! Hessian (or the exact one of [`crate::LagrangianHessian`], made positive definite, when
//! the [`SqpProblem`] declares it); an inconsistent QP is replaced by its elastic
//! form (SLSQP's: constraints relaxed by `(1 - xi)`, `xi in [0, 1]` penalised). The step
//! is accepted by backtracking on the l1 merit function
//! `phi = f + mu (sum |c_eq| + sum max(0, -c_in))` over **all** inequality rows, so a
//! screened working set never hides a violation.
use crate::clarabel_qp::ClarabelQp;
use crate::error::{in_unit_interval, non_negative, positive};
use crate::goldfarb_idnani::GoldfarbIdnani;
use crate::line_search::{Ask, Backtracking, MeritSlope, Shrink, Trial};
use crate::multipliers::nonnegative_least_squares;
use crate::nlp::{Gradient, Jacobian, Nlp};
use crate::penalty::{self, PenaltyRule};
use crate::qp::{DenseQp, QpSolver};
use crate::sqp_problem::SqpProblem;
use crate::SolverError;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// How a solve ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SqpStatus {
    /// KKT conditions met to the tolerances.
    Converged,
    /// Feasible, the objective stagnant and stationarity near tolerance (the sparse SQP's
    /// "acceptable" level, for degenerate problems that converge only linearly).
    Acceptable,
    /// Iteration limit reached; the best iterate is returned.
    MaxIterations,
    /// The linearised constraints stay inconsistent (locally infeasible problem).
    Infeasible,
    /// The line search found no decrease along the SQP direction.
    LineSearchFailure,
    /// The line search accepted only short steps (`alpha < 0.01`) for
    /// [`SqpSettings::stall_window`] iterations while the objective moved by less than
    /// [`SqpSettings::stall_change`] (relative): the QP model has stopped predicting the
    /// merit function (e.g. active constraints switching between neighbouring points).
    /// Only after a feasible iterate; the best feasible iterate is returned.
    Stalled,
    /// (IDVD planner) The exchange rounds of the continuous mode reached their limit with the
    /// continuous constraints still violated by more than their tolerance (the violation is
    /// reported with the result).
    RoundLimit,
    /// The QP subproblem failed.
    QpFailure(String),
    /// The problem's functions failed or returned non-finite values.
    EvaluationError(String),
}

impl SqpStatus {
    /// True for [`SqpStatus::Converged`].
    pub fn is_converged(&self) -> bool {
        matches!(self, SqpStatus::Converged)
    }

    /// True for [`SqpStatus::Converged`] and [`SqpStatus::Acceptable`].
    pub fn is_success(&self) -> bool {
        matches!(self, SqpStatus::Converged | SqpStatus::Acceptable)
    }
}

/// KKT residuals at the returned point.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct KktResiduals {
    /// `|grad f - J' y|_inf` with the QP multipliers.
    pub stationarity: f64,
    /// Largest constraint violation.
    pub feasibility: f64,
    /// Largest `|y_i c_i|`.
    pub complementarity: f64,
}

/// One line of the iteration log ([`SqpState::take_iteration`]; under argmin's `Executor`,
/// the key-value store the observers get, [`crate::argmin_sqp`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Iteration {
    /// Iteration number (from 0).
    pub k: usize,
    /// Objective.
    pub f: f64,
    /// KKT residuals at the iterate.
    pub kkt: KktResiduals,
    /// Accepted step length (NaN in an iteration that ended the solve before its line
    /// search, a converged one say).
    pub alpha: f64,
    /// `|d|_inf`.
    pub step: f64,
    /// Working-set size.
    pub working: usize,
    /// Elastic mode was used.
    pub elastic: bool,
}

/// The result of [`Sqp::solve`]: status, best iterate, residuals and counts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SqpResult {
    /// How it ended.
    pub status: SqpStatus,
    /// The returned point (the last iterate if converged, else the best one seen).
    pub x: Vec<f64>,
    /// Objective at `x`.
    pub f: f64,
    /// KKT residuals at `x`.
    pub kkt: KktResiduals,
    /// Equality multipliers.
    pub y_eq: Vec<f64>,
    /// Inequality multipliers (zero outside the working set).
    pub y_in: Vec<f64>,
    /// SQP iterations.
    pub iterations: usize,
    /// Function evaluations (including line search).
    pub evaluations: usize,
    /// Jacobian evaluations.
    pub jacobians: usize,
    /// The final quasi-Newton Hessian, row-major `n x n` (to warm-start a related solve).
    pub hessian: Vec<f64>,
    /// The last iterate (equal to `x` when converged; where [`SqpResult::hessian`] was
    /// built, so the point to continue a stopped solve from).
    #[serde(default)]
    pub last: Vec<f64>,
}

/// The least-squares multipliers are tried once the QP's stationarity is within this
/// factor of the tolerance (at a feasible iterate).
const CERTIFY_WITHIN: f64 = 100.0;

/// Accepted step lengths below this count as short for [`SqpStatus::Stalled`].
const STALL_ALPHA: f64 = 0.01;

/// Accepted step lengths at or below this count as cut for
/// [`SqpSettings::restart_after_cuts`].
const CUT_ALPHA: f64 = 0.05;

/// SQP settings: a setter per field (builder style, like Clarabel's settings builder) and
/// [`SqpSettings::validate`], which [`Sqp::init`] runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SqpSettings {
    /// Iteration limit.
    pub max_iter: usize,
    /// Stationarity and complementarity tolerance (relative to `1 + |f|`).
    pub tol: f64,
    /// Feasibility tolerance.
    pub feas_tol: f64,
    /// Armijo constant of the line search.
    pub armijo: f64,
    /// Largest number of backtracking steps.
    pub max_backtracks: usize,
    /// Penalty of the elastic variable.
    pub elastic_penalty: f64,
    /// Stop as [`SqpStatus::Stalled`] after this many consecutive short steps with the
    /// objective stagnant (0: never).
    #[serde(default)]
    pub stall_window: usize,
    /// Largest relative objective change over the stall window.
    #[serde(default)]
    pub stall_change: f64,
    /// Non-monotone line search (Grippo, Lampariello & Lucidi 1986): the Armijo test
    /// compares with the largest merit of the last `nonmonotone` accepted iterates instead
    /// of the current one (0 or 1: monotone).
    #[serde(default)]
    pub nonmonotone: usize,
    /// How the l1 merit's penalty follows the QP's multipliers.
    #[serde(default)]
    pub penalty: PenaltyRule,
    /// Also test the KKT conditions with least-squares multipliers (nonnegative on the
    /// inequalities; Nocedal & Wright Eq. 12.34) at a feasible iterate whose QP
    /// multipliers come within 100x of the tolerance: their residual is `B d`, which at a
    /// degenerate point (more nearly active rows than variables) can stay above the
    /// tolerance while the conditions hold. Off by default: a solve that would go on can
    /// leave such a point for a better one (multi-start branches, say).
    #[serde(default)]
    pub least_squares_kkt: bool,
    /// Restart the quasi-Newton model at the identity after this many consecutive
    /// iterations whose accepted step was cut to at most 0.05 by the line search (0:
    /// never). A model carried over from a solve with other active rows (a warm start) can
    /// be flat where the new rows curve: its QP steps then leave the region where the
    /// linearisation holds, and the short steps the merit accepts hardly correct the model.
    #[serde(default)]
    pub restart_after_cuts: usize,
}

impl Default for SqpSettings {
    fn default() -> Self {
        Self {
            max_iter: 200,
            tol: 1e-8,
            feas_tol: 1e-9,
            armijo: 1e-4,
            max_backtracks: 30,
            elastic_penalty: 1e4,
            stall_window: 0,
            stall_change: 0.0,
            nonmonotone: 0,
            penalty: PenaltyRule::Monotone,
            least_squares_kkt: false,
            restart_after_cuts: 0,
        }
    }
}

impl SqpSettings {
    /// Check every field: tolerances positive and finite, the Armijo constant in `(0, 1)`,
    /// the elastic penalty positive, the stall change not negative. The error names the field.
    pub fn validate(&self) -> Result<(), SolverError> {
        const OWNER: &str = "SqpSettings";
        positive(OWNER, "tol", self.tol)?;
        positive(OWNER, "feas_tol", self.feas_tol)?;
        positive(OWNER, "elastic_penalty", self.elastic_penalty)?;
        in_unit_interval(OWNER, "armijo", self.armijo)?;
        non_negative(OWNER, "stall_change", self.stall_change)
    }

    setters! {
        /// Set the iteration limit.
        max_iter: usize;
        /// Set the optimality tolerance.
        tol: f64;
        /// Set the feasibility tolerance.
        feas_tol: f64;
        /// Set the Armijo constant.
        armijo: f64;
        /// Set the largest number of backtracking steps.
        max_backtracks: usize;
        /// Set the penalty of the elastic variable.
        elastic_penalty: f64;
        /// Set the stall window (0: never stop as stalled).
        stall_window: usize;
        /// Set the largest relative objective change over the stall window.
        stall_change: f64;
        /// Set the non-monotone line search's memory (0 or 1: monotone).
        nonmonotone: usize;
        /// Set the rule of the merit's penalty.
        penalty: PenaltyRule;
        /// Also test the KKT conditions with least-squares multipliers, or not.
        least_squares_kkt: bool;
        /// Set the run of cut steps after which the quasi-Newton model restarts (0: never).
        restart_after_cuts: usize;
    }
}

/// The SQP solver, generic over the QP backend.
#[derive(Debug, Clone, Default)]
pub struct Sqp<Q: QpSolver = GoldfarbIdnani> {
    /// Settings.
    pub settings: SqpSettings,
    /// QP backend.
    pub qp: Q,
}

#[derive(Debug, Clone)]
struct Point {
    x: DVector<f64>,
    f: f64,
    c_eq: DVector<f64>,
    c_in: DVector<f64>,
}

fn violation(p: &Point) -> (f64, f64) {
    // (l1, max) in one pass
    let mut l1 = 0.0;
    let mut inf = 0.0f64;
    for v in p
        .c_eq
        .as_slice()
        .iter()
        .map(|v| v.abs())
        .chain(p.c_in.as_slice().iter().map(|v| (-v).max(0.0)))
    {
        l1 += v;
        inf = inf.max(v);
    }
    (l1, inf)
}

fn evaluate<P: Nlp>(
    prob: &mut P,
    x: &DVector<f64>,
    m_eq: usize,
    m_in: usize,
) -> Result<Point, SolverError> {
    let mut c_eq = DVector::zeros(m_eq);
    let mut c_in = DVector::zeros(m_in);
    let f = prob.eval(x.as_slice(), c_eq.as_mut_slice(), c_in.as_mut_slice())?;
    if !f.is_finite()
        || c_eq
            .as_slice()
            .iter()
            .chain(c_in.as_slice())
            .any(|v| !v.is_finite())
    {
        return Err(SolverError::NotFinite("objective or constraints"));
    }
    Ok(Point {
        x: x.clone(),
        f,
        c_eq,
        c_in,
    })
}

/// `H` made positive definite: eigenvalues replaced by `max(|lambda|, rel * max |lambda|)`.
fn positive_definite(h: DMatrix<f64>, rel: f64) -> DMatrix<f64> {
    let n = h.nrows();
    let h = (&h + h.transpose()) * 0.5;
    let mut e = h.symmetric_eigen();
    let top = e.eigenvalues.amax();
    if !top.is_finite() || top <= 0.0 {
        return DMatrix::identity(n, n);
    }
    e.eigenvalues
        .iter_mut()
        .for_each(|v| *v = v.abs().max(rel * top));
    let r = e.recompose();
    (&r + r.transpose()) * 0.5
}

/// `B` with its eigenvalues raised to at least `rel` times the largest one.
fn clamp_spectrum(b: DMatrix<f64>, rel: f64) -> DMatrix<f64> {
    let n = b.nrows();
    // cheap exit: `B - rel |B|_F I` positive definite means every eigenvalue is already above
    // `rel * lambda_max` (`|B|_F >= lambda_max`), so the clamp would change nothing
    let fro = b.norm();
    if fro.is_finite() && fro > 0.0 {
        let shifted = &b - DMatrix::<f64>::identity(n, n) * (rel * fro);
        if shifted.cholesky().is_some() {
            return b;
        }
    }
    let eig = b.symmetric_eigen();
    let top = eig.eigenvalues.amax();
    if !top.is_finite() || top <= 0.0 {
        return DMatrix::identity(n, n);
    }
    let floor = rel * top;
    let mut e = eig;
    e.eigenvalues.iter_mut().for_each(|v| *v = v.max(floor));
    let r = e.recompose();
    (&r + r.transpose()) * 0.5
}

/// Iterations a row violated at a rejected full step stays in the working set.
const STICKY_ITERATIONS: usize = 5;

/// Accept a QP solution only if it is primal feasible and stationary to working accuracy
/// (an active-set method can stall on degenerate, nearly dependent rows); otherwise report
/// a failure so that the caller falls back to the interior-point backend.
fn verified(
    qp: &DenseQp,
    sol: crate::qp::QpSolution,
) -> Result<crate::qp::QpSolution, SolverError> {
    let scale = 1.0 + qp.b_in.amax() + qp.c.amax();
    let slack = (&qp.a_in * &sol.x - &qp.b_in)
        .iter()
        .fold(0.0f64, |a, &v| a.min(v));
    let eq = (&qp.a_eq * &sol.x - &qp.b_eq).amax();
    let r =
        &qp.g * &sol.x + &qp.c - qp.a_in.transpose() * &sol.y_in - qp.a_eq.transpose() * &sol.y_eq;
    let ok = slack >= -1e-9 * scale
        && eq <= 1e-9 * scale
        && r.amax() <= 1e-7 * scale * (1.0 + qp.g.amax() * sol.x.amax());
    if ok {
        Ok(sol)
    } else {
        Err(SolverError::QpFailed(format!(
            "inaccurate QP solution (slack {slack:.1e}, stationarity {:.1e})",
            r.amax()
        )))
    }
}

impl Sqp<GoldfarbIdnani> {
    /// SQP with the dense Goldfarb-Idnani QP solver and the given settings.
    pub fn new(settings: SqpSettings) -> Self {
        Self {
            settings,
            qp: GoldfarbIdnani::default(),
        }
    }
}

/// The state of an SQP solve between iterations: the iterate, the quasi-Newton model, the
/// multipliers, the merit function's penalty and the best point seen.
///
/// Made by [`Sqp::init`], advanced by [`Sqp::next_iter`] and turned into an [`SqpResult`] by
/// [`SqpState::into_result`]; [`Sqp::solve`] is that loop. Driving it yourself (as
/// [`crate::argmin_sqp`] does for argmin's `Executor`) gives the same iterates.
#[derive(Debug, Clone)]
pub struct SqpState {
    n: usize,
    m_eq: usize,
    m_in: usize,
    lb: Vec<f64>,
    ub: Vec<f64>,
    x: DVector<f64>,
    cur: Point,
    /// quasi-Newton (or convexified exact) Hessian of the Lagrangian
    b: DMatrix<f64>,
    /// penalty of the l1 merit function
    mu: f64,
    y_eq: Vec<f64>,
    /// multipliers of all inequality rows (zero outside the last working set)
    y_in: Vec<f64>,
    /// (x, grad L) of the last accepted iterate, for the BFGS update
    prev: Option<(DVector<f64>, DVector<f64>)>,
    /// (x, f, max violation, KKT residuals) of the best iterate seen
    best: Option<(Vec<f64>, f64, f64, KktResiduals)>,
    g: DVector<f64>,
    kkt: KktResiduals,
    iterations: usize,
    evaluations: usize,
    jacobians: usize,
    /// consecutive short steps and the objective before them
    short_steps: usize,
    f_before_short: f64,
    /// consecutive steps cut to at most [`CUT_ALPHA`]
    cut_steps: usize,
    /// (f, violation) of the last accepted iterates, for the non-monotone reference
    history: VecDeque<(f64, f64)>,
    /// iterations a row violated at a rejected full step stays in the working set
    sticky: Vec<usize>,
    /// (variable, sign) of every finite bound, as QP rows
    bound_rows: Vec<(usize, f64)>,
    /// bound rows active in the last QP
    bound_active: Vec<bool>,
    /// the data of the last iteration that solved a QP, until taken
    last_iteration: Option<Iteration>,
}

impl SqpState {
    /// Restart the quasi-Newton model at the identity (and drop the pair of the last
    /// update).
    fn restart_model(&mut self) {
        self.b = DMatrix::identity(self.n, self.n);
        self.prev = None;
    }

    /// Iterations made so far.
    pub fn iterations(&self) -> usize {
        self.iterations
    }

    /// The current iterate.
    pub fn x(&self) -> &[f64] {
        self.x.as_slice()
    }

    /// Objective at the current iterate.
    pub fn f(&self) -> f64 {
        self.cur.f
    }

    /// Largest constraint violation at the current iterate.
    pub fn violation(&self) -> f64 {
        violation(&self.cur).1
    }

    /// KKT residuals of the last iteration that solved a QP.
    pub fn kkt(&self) -> KktResiduals {
        self.kkt
    }

    /// The log line of the last iteration if it solved a QP (an iteration that restarts the
    /// quasi-Newton model has none); taking it clears it.
    pub fn take_iteration(&mut self) -> Option<Iteration> {
        self.last_iteration.take()
    }

    /// The result of a solve that ended with `status`: the last iterate when converged, else
    /// the best one seen (feasible before infeasible, then by objective).
    pub fn into_result(self, status: SqpStatus) -> SqpResult {
        let hessian = self.b.transpose().as_slice().to_vec();
        let last = self.x.as_slice().to_vec();
        let (x, f, kkt) = match self.best {
            Some((bx, bf, _, bk)) if !status.is_converged() => (bx, bf, bk),
            _ => (last.clone(), self.cur.f, self.kkt),
        };
        SqpResult {
            status,
            x,
            f,
            kkt,
            y_eq: self.y_eq,
            y_in: self.y_in,
            iterations: self.iterations,
            evaluations: self.evaluations,
            jacobians: self.jacobians,
            hessian,
            last,
        }
    }
}

fn clamp_to(lb: &[f64], ub: &[f64], x: &DVector<f64>) -> DVector<f64> {
    DVector::from_iterator(
        x.len(),
        (0..x.len()).map(|i| x[i].clamp(lb[i], ub[i].max(lb[i]))),
    )
}

/// A start that could not be evaluated, as a result with no iterations.
fn failed_start(status: SqpStatus, x0: &[f64], m_eq: usize, m_in: usize) -> Box<SqpResult> {
    Box::new(SqpResult {
        status,
        f: f64::NAN,
        kkt: KktResiduals::default(),
        y_eq: vec![0.0; m_eq],
        y_in: vec![0.0; m_in],
        x: x0.to_vec(),
        iterations: 0,
        evaluations: 0,
        jacobians: 0,
        hessian: vec![],
        last: x0.to_vec(),
    })
}

impl<Q: QpSolver> Sqp<Q> {
    /// SQP with a chosen QP backend.
    pub fn with_qp(settings: SqpSettings, qp: Q) -> Self {
        Self { settings, qp }
    }

    /// Minimise `prob` from `x0` (projected onto the bounds), linearising every inequality
    /// row, with BFGS from the identity.
    pub fn solve<P: Gradient + Jacobian>(&mut self, prob: &mut P, x0: &[f64]) -> SqpResult {
        self.solve_with(SqpProblem::new(prob), x0, None)
    }

    /// Minimise the problem with the capabilities `prob` declares (screening, exact
    /// Hessian) from `x0`, the quasi-Newton model started from `hessian` (row-major
    /// `n x n`, e.g. [`SqpResult::hessian`] of a related problem) or the identity.
    ///
    /// To watch the iterations, run the SQP under argmin's `Executor` with its observers
    /// ([`crate::argmin_sqp`]), or drive [`Sqp::init`] and [`Sqp::next_iter`] and read
    /// [`SqpState::take_iteration`].
    pub fn solve_with<P: Gradient + Jacobian>(
        &mut self,
        mut prob: SqpProblem<'_, P>,
        x0: &[f64],
        hessian: Option<&[f64]>,
    ) -> SqpResult {
        let mut state = match self.init(&mut prob, x0, hessian) {
            Ok(state) => state,
            Err(failed) => return *failed,
        };
        let mut status = SqpStatus::MaxIterations;
        while state.iterations < self.settings.max_iter {
            if let Some(end) = self.next_iter(&mut prob, &mut state) {
                status = end;
                break;
            }
        }
        state.into_result(status)
    }

    /// The state at `x0` (projected onto the bounds), with the quasi-Newton model started
    /// from `hessian` (row-major `n x n`) or the identity. A start of the wrong size, not
    /// finite, or where the problem cannot be evaluated, and settings that fail
    /// [`SqpSettings::validate`], are returned as a finished result.
    pub fn init<P: Gradient + Jacobian>(
        &self,
        prob: &mut SqpProblem<'_, P>,
        x0: &[f64],
        hessian: Option<&[f64]>,
    ) -> Result<SqpState, Box<SqpResult>> {
        let dims = prob.inner().dims();
        let (n, m_eq, m_in) = (dims.n, dims.m_eq, dims.m_in);
        let (lb, ub) = prob.inner().bounds();
        if let Err(e) = self.settings.validate() {
            let status = SqpStatus::EvaluationError(e.to_string());
            return Err(failed_start(status, x0, m_eq, m_in));
        }
        if x0.len() != n || lb.len() != n || ub.len() != n {
            let msg = format!("x0 has {} entries, problem has {n}", x0.len());
            return Err(failed_start(
                SqpStatus::EvaluationError(msg),
                x0,
                m_eq,
                m_in,
            ));
        }
        if x0.iter().any(|v| !v.is_finite()) {
            let msg = "non-finite starting point".to_string();
            return Err(failed_start(
                SqpStatus::EvaluationError(msg),
                x0,
                m_eq,
                m_in,
            ));
        }
        let x = clamp_to(&lb, &ub, &DVector::from_column_slice(x0));
        let cur = evaluate(prob.inner(), &x, m_eq, m_in)
            .map_err(|e| failed_start(SqpStatus::EvaluationError(e.to_string()), x0, m_eq, m_in))?;
        let b = match hessian {
            Some(h) if h.len() == n * n && h.iter().all(|v| v.is_finite()) => {
                clamp_spectrum(DMatrix::from_row_slice(n, n, h), 1e-8)
            }
            _ => DMatrix::<f64>::identity(n, n),
        };
        let mut bound_rows = Vec::new();
        for i in 0..n {
            if lb[i].is_finite() {
                bound_rows.push((i, 1.0));
            }
            if ub[i].is_finite() {
                bound_rows.push((i, -1.0));
            }
        }
        let bound_active = vec![false; bound_rows.len()];
        Ok(SqpState {
            n,
            m_eq,
            m_in,
            lb,
            ub,
            x,
            cur,
            b,
            mu: 1.0,
            y_eq: vec![0.0; m_eq],
            y_in: vec![0.0; m_in],
            prev: None,
            best: None,
            g: DVector::zeros(n),
            kkt: KktResiduals::default(),
            iterations: 0,
            evaluations: 1,
            jacobians: 0,
            short_steps: 0,
            f_before_short: f64::INFINITY,
            cut_steps: 0,
            history: VecDeque::new(),
            sticky: vec![0; m_in],
            bound_rows,
            bound_active,
            last_iteration: None,
        })
    }

    /// One SQP iteration: linearise at the iterate, solve the QP (elastic if inconsistent),
    /// test the KKT conditions, and take a step accepted by the merit function (with a
    /// second-order correction). `Some(status)` when the solve has ended; the iteration
    /// limit is the caller's.
    pub fn next_iter<P: Gradient + Jacobian>(
        &mut self,
        prob: &mut SqpProblem<'_, P>,
        st: &mut SqpState,
    ) -> Option<SqpStatus> {
        let s = &self.settings;
        let (n, m_eq, m_in) = (st.n, st.m_eq, st.m_in);
        let k = st.iterations;
        st.iterations += 1;
        // working set: screened rows, plus violated rows and rows with multipliers
        let mut work = prob.working_set(st.x.as_slice(), st.cur.c_in.as_slice());
        let mut inw = vec![false; m_in];
        for &r in &work {
            if r < m_in {
                inw[r] = true;
            }
        }
        work.retain(|&r| r < m_in);
        for (r, in_work) in inw.iter_mut().enumerate() {
            if !*in_work && (st.y_in[r] > 0.0 || st.cur.c_in[r] < 0.0 || st.sticky[r] > 0) {
                *in_work = true;
                work.push(r);
            }
        }
        st.sticky.iter_mut().for_each(|v| *v = v.saturating_sub(1));
        work.sort_unstable();
        work.dedup();
        let mw = work.len();
        let mut j_eq = DMatrix::zeros(m_eq, n);
        let mut j_w = DMatrix::zeros(mw, n);
        let x = st.x.as_slice();
        let jac = prob.inner().jacobian(x, &work, &mut j_eq, &mut j_w);
        if let Err(e) = prob.inner().gradient(x, st.g.as_mut_slice()).and(jac) {
            return Some(SqpStatus::EvaluationError(e.to_string()));
        }
        st.jacobians += 1;
        if st
            .g
            .as_slice()
            .iter()
            .chain(j_eq.as_slice())
            .chain(j_w.as_slice())
            .any(|v| !v.is_finite())
        {
            return Some(SqpStatus::EvaluationError(
                "non-finite gradient or Jacobian".into(),
            ));
        }
        let g = &st.g;
        // BFGS update with the multipliers of the last QP (Powell damping)
        let y_w_prev = DVector::from_iterator(mw, work.iter().map(|&r| st.y_in[r]));
        let grad_l = g
            - j_eq.transpose() * DVector::from_column_slice(&st.y_eq)
            - j_w.transpose() * &y_w_prev;
        let exact = prob.has_exact_hessian();
        if let (Some((xp, glp)), false) = (&st.prev, exact) {
            let sv = &st.x - xp;
            let yv = &grad_l - glp;
            let bs = &st.b * &sv;
            let sbs = sv.dot(&bs);
            let sy = sv.dot(&yv);
            if sbs > 1e-300 && sv.norm() > 0.0 {
                let theta = if sy >= 0.2 * sbs {
                    1.0
                } else {
                    0.8 * sbs / (sbs - sy)
                };
                let r = &yv * theta + &bs * (1.0 - theta);
                let sr = sv.dot(&r);
                if sr > 1e-300 {
                    let b = &st.b - (&bs * bs.transpose()) / sbs + (&r * r.transpose()) / sr;
                    let b = (&b + b.transpose()) * 0.5;
                    // repeated damping shrinks the curvature of flat directions
                    // geometrically until rounding makes B indefinite: keep
                    // cond(B) <= 1e8 by clamping its eigenvalues
                    st.b = clamp_spectrum(b, 1e-8);
                }
            }
        }
        // the exact Lagrangian Hessian when declared, made positive definite by reflecting
        // negative eigenvalues (|lambda|) and flooring small ones
        if exact {
            let mut h = DMatrix::zeros(n, n);
            match prob.lagrangian_hessian(st.x.as_slice(), &st.y_eq, &st.y_in, &mut h) {
                Ok(true) if h.iter().all(|v| v.is_finite()) => st.b = positive_definite(h, 1e-8),
                Ok(_) => {}
                Err(e) => return Some(SqpStatus::EvaluationError(e.to_string())),
            }
        }
        // QP: working rows, then bound rows
        let nb = st.bound_rows.len();
        let build = |elastic: bool, rhs: Option<&[f64]>| -> DenseQp {
            let nv = if elastic { n + 1 } else { n };
            let mut gq = DMatrix::zeros(nv, nv);
            gq.view_mut((0, 0), (n, n)).copy_from(&st.b);
            let mut c = DVector::zeros(nv);
            c.rows_mut(0, n).copy_from(g);
            let extra = if elastic { 2 } else { 0 };
            let mut a_in = DMatrix::zeros(mw + nb + extra, nv);
            let mut b_in = DVector::zeros(mw + nb + extra);
            let mut a_eq = DMatrix::zeros(m_eq, nv);
            a_eq.view_mut((0, 0), (m_eq, n)).copy_from(&j_eq);
            let mut b_eq = -&st.cur.c_eq;
            for (i, &r) in work.iter().enumerate() {
                a_in.view_mut((i, 0), (1, n)).copy_from(&j_w.row(i));
                b_in[i] = match rhs {
                    Some(v) => v[i],
                    None => -st.cur.c_in[r],
                };
                if elastic && st.cur.c_in[r] < 0.0 {
                    // J d + c (1 - xi) >= 0
                    a_in[(i, n)] = -st.cur.c_in[r];
                }
            }
            for (i, &(v, sg)) in st.bound_rows.iter().enumerate() {
                a_in[(mw + i, v)] = sg;
                b_in[mw + i] = if sg > 0.0 {
                    st.lb[v] - st.x[v]
                } else {
                    st.x[v] - st.ub[v]
                };
            }
            if elastic {
                gq[(n, n)] = s.elastic_penalty;
                // J d + c (1 - xi) = 0
                for i in 0..m_eq {
                    a_eq[(i, n)] = -st.cur.c_eq[i];
                }
                b_eq = -&st.cur.c_eq;
                a_in[(mw + nb, n)] = 1.0;
                b_in[mw + nb] = 0.0;
                a_in[(mw + nb + 1, n)] = -1.0;
                b_in[mw + nb + 1] = -1.0;
                c[n] = 0.0;
            }
            DenseQp {
                g: gq,
                c,
                a_eq,
                b_eq,
                a_in,
                b_in,
            }
        };
        let mut elastic = false;
        let qp0 = build(false, None);
        // rows active in the last QP are likely active again (a warm start of the order
        // in which an active-set method adds them)
        let likely: Vec<bool> = work
            .iter()
            .map(|&r| st.y_in[r] > 0.0)
            .chain(st.bound_active.iter().copied())
            .collect();
        let first = self
            .qp
            .solve_hinted(&qp0, &likely)
            .and_then(|sol| verified(&qp0, sol));
        let first = match first {
            Err(SolverError::QpFailed(_)) => ClarabelQp::default().solve(&qp0),
            r => r,
        };
        let identity = DMatrix::identity(n, n);
        let sol = match first {
            Ok(sol) => sol,
            Err(SolverError::NotPositiveDefinite) if st.b != identity => {
                // rounding destroyed positive definiteness: restart the quasi-Newton model
                st.restart_model();
                return None;
            }
            Err(SolverError::QpInfeasible) | Err(SolverError::QpFailed(_)) => {
                elastic = true;
                let qe = build(true, None);
                let r = self.qp.solve(&qe).and_then(|sol| verified(&qe, sol));
                let r = match r {
                    Err(SolverError::QpFailed(_)) => ClarabelQp::default().solve(&qe),
                    r => r,
                };
                match r {
                    Ok(sol) => sol,
                    Err(_) if st.b != identity => {
                        // an ill-conditioned quasi-Newton model can make even the elastic
                        // QP fail numerically: restart the model and try again
                        st.restart_model();
                        return None;
                    }
                    Err(e) => return Some(SqpStatus::QpFailure(e.to_string())),
                }
            }
            Err(e) => return Some(SqpStatus::QpFailure(e.to_string())),
        };
        let d = sol.x.rows(0, n).into_owned();
        let xi = if elastic { sol.x[n] } else { 0.0 };
        // KKT residuals at x with the new multipliers
        let mut res = g - j_eq.transpose() * &sol.y_eq - j_w.transpose() * sol.y_in.rows(0, mw);
        for (i, &(v, sg)) in st.bound_rows.iter().enumerate() {
            res[v] -= sg * sol.y_in[mw + i];
        }
        let (_, feas) = violation(&st.cur);
        let mut compl = 0.0f64;
        for (i, &r) in work.iter().enumerate() {
            compl = compl.max((sol.y_in[i] * st.cur.c_in[r]).abs());
        }
        for (i, &(v, sg)) in st.bound_rows.iter().enumerate() {
            let slack = if sg > 0.0 {
                st.x[v] - st.lb[v]
            } else {
                st.ub[v] - st.x[v]
            };
            compl = compl.max((sol.y_in[mw + i] * slack).abs());
        }
        let mut kkt = KktResiduals {
            stationarity: res.amax(),
            feasibility: feas,
            complementarity: compl,
        };
        let scale = 1.0 + st.cur.f.abs();
        // At a degenerate point the QP's residual, B d, can stay above tolerance while the
        // KKT conditions hold: test them with the least-squares multipliers
        // (crate::multipliers) as well.
        let mut certified = None;
        let qp_stationary =
            kkt.stationarity <= s.tol * scale && kkt.complementarity <= s.tol * scale;
        if feas <= s.feas_tol
            && !elastic
            && !qp_stationary
            && kkt.stationarity <= CERTIFY_WITHIN * s.tol * scale
            && s.least_squares_kkt
        {
            let c_w: Vec<f64> = work.iter().map(|&r| st.cur.c_in[r]).collect();
            if let Some(c) = least_squares_kkt(g, &j_eq, &j_w, &c_w, st, s.tol * scale) {
                kkt.stationarity = c.stationarity;
                kkt.complementarity = c.complementarity;
                certified = Some(c);
            }
        }
        let step = d.amax();
        let better = st.best.as_ref().is_none_or(|bst| {
            if feas <= s.feas_tol {
                bst.2 > s.feas_tol || st.cur.f < bst.1
            } else {
                bst.2 > s.feas_tol && feas < bst.2
            }
        });
        if better {
            st.best = Some((st.x.as_slice().to_vec(), st.cur.f, feas, kkt));
        }
        st.kkt = kkt;
        st.y_eq = sol.y_eq.iter().copied().collect();
        st.y_in.iter_mut().for_each(|v| *v = 0.0);
        for (i, &r) in work.iter().enumerate() {
            st.y_in[r] = sol.y_in[i];
        }
        for (i, b) in st.bound_active.iter_mut().enumerate() {
            *b = sol.y_in[mw + i] > 0.0;
        }
        if let Some(c) = &certified {
            st.y_eq.copy_from_slice(&c.y_eq);
            for (i, &r) in work.iter().enumerate() {
                st.y_in[r] = c.y_work[i];
            }
        }
        st.last_iteration = Some(Iteration {
            k,
            f: st.cur.f,
            kkt,
            alpha: f64::NAN,
            step,
            working: mw,
            elastic,
        });
        let converged = feas <= s.feas_tol
            && !elastic
            && (qp_stationary || certified.is_some() || step <= 1e-14 * (1.0 + st.x.amax()));
        if converged {
            return Some(SqpStatus::Converged);
        }
        if elastic && xi > 1.0 - 1e-9 && step <= 1e-12 * (1.0 + st.x.amax()) {
            return Some(SqpStatus::Infeasible);
        }
        // penalty parameter for the l1 merit function
        let ymax = sol
            .y_eq
            .iter()
            .chain(&sol.y_in.as_slice()[..mw])
            .fold(0.0f64, |a, v| a.max(v.abs()));
        let (v1, v_inf) = violation(&st.cur);
        st.mu = match s.penalty {
            PenaltyRule::Monotone => penalty::monotone(st.mu, ymax),
            // (an elastic step predicts the violation to fall by the fraction 1 - xi)
            PenaltyRule::DescentBound => penalty::descent_bound(
                st.mu,
                g.dot(&d),
                d.dot(&(&st.b * &d)),
                v1 * (1.0 - xi),
                v_inf,
                ymax,
            ),
        };
        let mu = st.mu;
        let phi0 = st.cur.f + mu * v1;
        if st.history.len() >= s.nonmonotone.max(1) {
            st.history.pop_front();
        }
        st.history.push_back((st.cur.f, v1));
        let phi_ref = st
            .history
            .iter()
            .map(|&(f, v)| f + mu * v)
            .fold(phi0, f64::max);
        let dd = g.dot(&d) - mu * v1 * (1.0 - xi);
        if feas <= s.feas_tol && !elastic && -dd <= 1e-14 * (1.0 + phi0.abs()) {
            // the QP model predicts no decrease beyond round-off: a KKT point to working
            // precision
            return Some(SqpStatus::Converged);
        }
        // Lagrangian gradient at x with the new multipliers (for the next BFGS update)
        let grad_l_new = g - j_eq.transpose() * &sol.y_eq - j_w.transpose() * sol.y_in.rows(0, mw);
        let backtracking = Backtracking {
            armijo: s.armijo,
            max_trials: s.max_backtracks,
            shrink: Shrink::Interpolate,
            on_failure: 0.1,
            corrections: 1,
        };
        let slope = MeritSlope { phi0, phi_ref, dd };
        let merit = |pt: Point| {
            let phi = pt.f + mu * violation(&pt).0;
            Trial { point: pt, phi }
        };
        let (lb, ub) = (&st.lb, &st.ub);
        let (x, sticky, evaluations) = (&st.x, &mut st.sticky, &mut st.evaluations);
        let qp = &mut self.qp;
        let points = |ask: Ask<'_, Point>| match ask {
            Ask::Step(alpha) => {
                let xt = clamp_to(lb, ub, &(x + &d * alpha));
                *evaluations += 1;
                let pt = evaluate(prob.inner(), &xt, m_eq, m_in).ok()?;
                if alpha == 1.0 {
                    // rows violated at the full step stay in the working set for a while
                    for (r, &in_work) in inw.iter().enumerate() {
                        if pt.c_in[r] < 0.0 && !in_work {
                            sticky[r] = STICKY_ITERATIONS;
                        }
                    }
                }
                Some(merit(pt))
            }
            // second-order correction: re-solve the QP with the constraint values at x + d,
            // c(x + d) - J d, and try x + d_soc
            Ask::Correction(_) if elastic => None,
            Ask::Correction(full) => {
                let jd = &j_w * &d;
                let rhs: Vec<f64> = work
                    .iter()
                    .enumerate()
                    .map(|(i, &r)| -(full.c_in[r] - jd[i]))
                    .collect();
                let active: Vec<bool> = sol.y_in.as_slice().iter().map(|&y| y > 0.0).collect();
                let soc = qp.solve_hinted(&build(false, Some(&rhs)), &active).ok()?;
                let xs = clamp_to(lb, ub, &(x + soc.x.rows(0, n)));
                let ps = evaluate(prob.inner(), &xs, m_eq, m_in).ok()?;
                *evaluations += 1;
                Some(merit(ps))
            }
        };
        let (accepted, alpha) = backtracking.search(&slope, points);
        let Some(pt) = accepted else {
            if st.b != identity {
                st.restart_model();
                return None;
            }
            return Some(SqpStatus::LineSearchFailure);
        };
        st.prev = Some((st.x.clone(), grad_l_new));
        st.x = pt.x.clone();
        if let Some(it) = st.last_iteration.as_mut() {
            it.alpha = alpha;
        }
        if alpha < STALL_ALPHA {
            if st.short_steps == 0 {
                st.f_before_short = st.cur.f;
            }
            st.short_steps += 1;
        } else {
            st.short_steps = 0;
        }
        st.cur = pt;
        st.cut_steps = if alpha <= CUT_ALPHA {
            st.cut_steps + 1
        } else {
            0
        };
        if s.restart_after_cuts > 0 && st.cut_steps >= s.restart_after_cuts {
            st.restart_model();
            st.cut_steps = 0;
        }
        if s.stall_window > 0
            && st.short_steps >= s.stall_window
            && (st.f_before_short - st.cur.f).abs() <= s.stall_change * (1.0 + st.cur.f.abs())
            && st.best.as_ref().is_some_and(|b| b.2 <= s.feas_tol)
        {
            return Some(SqpStatus::Stalled);
        }
        None
    }
}

/// Multipliers that certify a KKT point (see [`least_squares_kkt`]).
struct Certificate {
    y_eq: Vec<f64>,
    y_work: Vec<f64>,
    stationarity: f64,
    complementarity: f64,
}

/// The KKT conditions at the iterate with the least-squares multipliers instead of the
/// QP's: `min |g - J_eq' y_eq - J_w' y_w - sum_b s_b e_b y_b|` with `y_w, y_b >= 0`
/// (Nocedal & Wright Eq. 12.34), over the equality rows and the working rows and bounds
/// nearly active at the iterate (slack at most `tol / (1 + max|y|)`, so that their
/// complementarity can meet `tol`). `Some` only when stationarity and complementarity are
/// both within `tol`.
fn least_squares_kkt(
    g: &DVector<f64>,
    j_eq: &DMatrix<f64>,
    j_w: &DMatrix<f64>,
    c_w: &[f64],
    st: &SqpState,
    tol: f64,
) -> Option<Certificate> {
    let n = g.len();
    let ymax = st
        .y_in
        .iter()
        .chain(&st.y_eq)
        .fold(0.0f64, |a, v| a.max(v.abs()));
    let near = tol / (1.0 + ymax);
    let rows: Vec<usize> = (0..c_w.len()).filter(|&i| c_w[i] <= near).collect();
    let bounds: Vec<(usize, f64, f64)> = st
        .bound_rows
        .iter()
        .filter_map(|&(v, sg)| {
            let slack = if sg > 0.0 {
                st.x[v] - st.lb[v]
            } else {
                st.ub[v] - st.x[v]
            };
            (slack <= near).then_some((v, sg, slack))
        })
        .collect();
    let m_eq = j_eq.nrows();
    let cols = m_eq + rows.len() + bounds.len();
    let mut a = DMatrix::zeros(n, cols);
    for i in 0..m_eq {
        a.column_mut(i).copy_from(&j_eq.row(i).transpose());
    }
    for (k, &i) in rows.iter().enumerate() {
        a.column_mut(m_eq + k).copy_from(&j_w.row(i).transpose());
    }
    for (k, &(v, sg, _)) in bounds.iter().enumerate() {
        a[(v, m_eq + rows.len() + k)] = sg;
    }
    let free: Vec<bool> = (0..cols).map(|j| j < m_eq).collect();
    let y = nonnegative_least_squares(&a, g, &free)?;
    let stationarity = (g - &a * &y).amax();
    let mut complementarity = 0.0f64;
    for (k, &i) in rows.iter().enumerate() {
        complementarity = complementarity.max((y[m_eq + k] * c_w[i]).abs());
    }
    for (k, &(_, _, slack)) in bounds.iter().enumerate() {
        complementarity = complementarity.max((y[m_eq + rows.len() + k] * slack).abs());
    }
    if stationarity > tol || complementarity > tol {
        return None;
    }
    let mut y_work = vec![0.0; c_w.len()];
    for (k, &i) in rows.iter().enumerate() {
        y_work[i] = y[m_eq + k];
    }
    Some(Certificate {
        y_eq: y.rows(0, m_eq).iter().copied().collect(),
        y_work,
        stationarity,
        complementarity,
    })
}
