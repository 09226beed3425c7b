//! A line-search SQP method for large sparse NLPs (direct transcriptions), with Clarabel's
//! sparse interior point solving the QP subproblems.
//!
//! The problem gives its exact Lagrangian Hessian as a sum of small dense *element* blocks
//! (one per collocation node, say), `H = sum_b E_b H_b E_b'`, plus an optional low-rank
//! term `G' W G` that couples many blocks ([`crate::LowRankHessian`]), and Clarabel needs a
//! convex QP. Condensed (below), the exact blocks and the low-rank term are assembled and
//! condensed, and the condensed Hessian is made positive definite off the previous QP's
//! active bounds only ([`CondensedQp::convexified`]), so a step on the right active set is
//! the exact Newton step; a whole QP takes each block projected on the positive
//! semidefinite cone (eigenvalues clamped at zero) before it is scattered, which drops the
//! curvature that couples the variables of a block (a thrust turned by the attitude, say),
//! and leaves the low-rank term out. A proximal term `rho I` (adapted from the line search,
//! like a Levenberg-Marquardt parameter) keeps early steps short where the model is poor
//! and vanishes near the solution. Steps are accepted by backtracking on the l1 merit
//! function, with up to four second-order corrections when the full step is rejected (the
//! Maratos effect), each from the last corrected point.
//!
//! A solve that is given dependent variables ([`SparseSqp::condensing`]: the states of a
//! transcription, fixed by its collocation rows) gets its QPs condensed onto the other
//! variables ([`crate::condensed`]; one dense LU per SQP iteration, and a small dense QP
//! for the interior point), which pays off where the whole KKT systems fill in almost
//! completely, as those of the Gauss pseudospectral method do (docs/reference.md). Without condensing, once the active set
//! settles each QP is first tried as an *equality* QP on the previous QP's active rows
//! ([`crate::clarabel_qp::solve_csc_active`]: a single KKT factorisation, with up to four
//! primal active-set corrections); its answer is used only when it solves the full QP
//! (dropped rows feasible, active multipliers non-negative), otherwise the full
//! interior-point QP is solved.
use crate::clarabel_qp::{solve_csc, solve_csc_active, CscSolution};
use crate::condensed::{CondensedQp, Condensing};
use crate::error::{in_unit_interval, non_negative, positive};
use crate::line_search::{Ask, Backtracking, MeritSlope, Shrink, Trial};
use crate::nlp::{BlockHessian, Gradient, LowRankHessian, NlpDims, SparseJacobian};
use crate::penalty;
use crate::sparse::{add_transpose_times, CscPattern};
use crate::sqp::{Iteration, KktResiduals, SqpResult, SqpStatus};
use crate::SolverError;
use clarabel::algebra::CscMatrix;
use nalgebra::{DMatrix, SymmetricEigen};
use serde::{Deserialize, Serialize};

/// Multipliers above this (relative to `1 + max`) mark a QP row active for the next QP.
const ACTIVE_MULTIPLIER: f64 = 1e-7;
/// Tolerance of the active-set QP's check against the full QP.
const ACTIVE_SET_TOL: f64 = 1e-8;
/// The acceptable stop waits while the stationarity falls below this fraction of its value
/// at the start of the window.
const ACCEPTABLE_PROGRESS: f64 = 0.1;
/// Largest number of second-order corrections after a rejected full step (IPOPT's
/// `max_soc`).
const SECOND_ORDER_CORRECTIONS: usize = 4;
/// Settings of [`SparseSqp`]: a setter per field (builder style, like Clarabel's settings
/// builder) and [`SparseSqpSettings::validate`], which [`SparseSqp::init`] runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SparseSqpSettings {
    /// Iteration limit.
    pub max_iter: usize,
    /// Stationarity and complementarity tolerance (scaled like IPOPT's by the multipliers).
    pub tol: f64,
    /// Feasibility tolerance (largest constraint violation).
    pub feas_tol: f64,
    /// Armijo constant.
    pub armijo: f64,
    /// Largest number of backtracking steps.
    pub max_backtracks: usize,
    /// Initial proximal weight `rho`.
    pub prox: f64,
    /// Smallest proximal weight.
    pub prox_min: f64,
    /// Try a second-order correction when the full step is rejected.
    pub second_order_correction: bool,
    /// Interior-point iteration cap of each QP (Clarabel's default when `None`).
    pub qp_max_iter: Option<u32>,
    /// Feasibility and duality-gap tolerance of each QP's interior point (Clarabel's
    /// `tol_feas`, `tol_gap_abs` and `tol_gap_rel`). The SQP's stationarity is measured
    /// with the QP's multipliers, so it cannot fall much below this; Clarabel's own 1e-8
    /// would leave it there, at the level of [`SparseSqpSettings::tol`].
    #[serde(default = "qp_tol_default")]
    pub qp_tol: f64,
    /// Acceptable stop: iterations over which the objective must not move (0: never).
    pub acceptable_window: usize,
    /// Acceptable stop: largest relative objective change over the window.
    pub acceptable_change: f64,
    /// Acceptable stop: largest scaled stationarity.
    pub acceptable_tol: f64,
    /// Acceptable stop: largest constraint violation.
    pub acceptable_feas_tol: f64,
    /// Condense the QPs when the solver is given a [`Condensing`] ([`SparseSqp::condensing`]).
    #[serde(default = "condense_default")]
    pub condense: bool,
}

fn condense_default() -> bool {
    true
}

fn qp_tol_default() -> f64 {
    1e-10
}

impl Default for SparseSqpSettings {
    fn default() -> Self {
        Self {
            max_iter: 300,
            tol: 1e-8,
            feas_tol: 1e-9,
            armijo: 1e-4,
            max_backtracks: 30,
            prox: 1.0,
            prox_min: 1e-10,
            second_order_correction: true,
            qp_max_iter: None,
            qp_tol: qp_tol_default(),
            acceptable_window: 5,
            acceptable_change: 1e-8,
            acceptable_tol: 1e-3,
            acceptable_feas_tol: 1e-6,
            condense: true,
        }
    }
}

impl SparseSqpSettings {
    /// Check every field: tolerances and weights positive and finite, the Armijo constant in
    /// `(0, 1)`, `prox_min <= prox`. The error names the field.
    pub fn validate(&self) -> Result<(), SolverError> {
        const OWNER: &str = "SparseSqpSettings";
        positive(OWNER, "tol", self.tol)?;
        positive(OWNER, "feas_tol", self.feas_tol)?;
        positive(OWNER, "qp_tol", self.qp_tol)?;
        positive(OWNER, "prox", self.prox)?;
        positive(OWNER, "prox_min", self.prox_min)?;
        positive(OWNER, "acceptable_tol", self.acceptable_tol)?;
        positive(OWNER, "acceptable_feas_tol", self.acceptable_feas_tol)?;
        in_unit_interval(OWNER, "armijo", self.armijo)?;
        non_negative(OWNER, "acceptable_change", self.acceptable_change)?;
        if self.prox_min > self.prox {
            return Err(SolverError::Invalid(format!(
                "{OWNER}::prox_min ({}) must not exceed prox ({})",
                self.prox_min, self.prox
            )));
        }
        Ok(())
    }

    setters! {
        /// Set the iteration limit.
        max_iter: usize;
        /// Set the stationarity tolerance.
        tol: f64;
        /// Set the feasibility tolerance.
        feas_tol: f64;
        /// Set the Armijo constant.
        armijo: f64;
        /// Set the largest number of backtracking steps.
        max_backtracks: usize;
        /// Set the initial proximal weight.
        prox: f64;
        /// Set the smallest proximal weight.
        prox_min: f64;
        /// Try a second-order correction when the full step is rejected, or not.
        second_order_correction: bool;
        /// Set the interior-point iteration cap of each QP (`None`: Clarabel's default).
        qp_max_iter: Option<u32>;
        /// Set the interior-point tolerance of each QP.
        qp_tol: f64;
        /// Set the acceptable stop's window (0: never).
        acceptable_window: usize;
        /// Set the acceptable stop's largest relative objective change.
        acceptable_change: f64;
        /// Set the acceptable stop's largest scaled stationarity.
        acceptable_tol: f64;
        /// Set the acceptable stop's largest constraint violation.
        acceptable_feas_tol: f64;
        /// Condense the QPs (when given a [`Condensing`]) or solve them whole.
        condense: bool;
    }
}

/// The sparse SQP solver.
#[derive(Debug, Clone, Default)]
pub struct SparseSqp {
    /// Settings.
    pub settings: SparseSqpSettings,
    /// The problem's dependent variables, to condense the QPs on.
    condensing: Option<Condensing>,
}

/// The QP data that stay fixed over a solve: patterns and bound rows.
struct Structure {
    dims: NlpDims,
    lb: Vec<f64>,
    ub: Vec<f64>,
    jac: CscPattern,
    n_jac: usize,
    blocks: Vec<Vec<usize>>,
    /// Source (into the concatenated block values) of each upper-triangle triplet.
    hess: CscPattern,
    hess_src: Vec<usize>,
    /// Constraint matrix of the QP: equalities, `-J_in`, bound rows.
    a: CscPattern,
    /// Bound rows: `(variable, +1 for upper / -1 for lower)`.
    bound_rows: Vec<(usize, f64)>,
    /// Dependent variables and rows to condense the QPs on, when declared and enabled.
    condensing: Option<Condensing>,
}

impl Structure {
    fn new<P: SparseJacobian + BlockHessian>(
        p: &P,
        condensing: Option<&Condensing>,
    ) -> Result<Self, SolverError> {
        let dims = p.dims();
        let (n, m) = (dims.n, dims.m_eq + dims.m_in);
        let (lb, ub) = p.bounds();
        if lb.len() != n || ub.len() != n {
            return Err(SolverError::Dimension(format!(
                "bounds have {} / {} entries for {n} variables",
                lb.len(),
                ub.len()
            )));
        }
        if lb
            .iter()
            .zip(&ub)
            .any(|(l, u)| l > u || l.is_nan() || u.is_nan())
        {
            return Err(SolverError::Invalid(
                "a lower bound exceeds its upper bound".into(),
            ));
        }
        let entries = p.jacobian_structure();
        if entries.iter().any(|&(r, c)| r >= m || c >= n) {
            return Err(SolverError::Dimension(
                "Jacobian structure entry out of range".into(),
            ));
        }
        let jac = CscPattern::new(m, n, &entries);
        let blocks = p.hessian_blocks();
        let mut h_entries = Vec::new();
        let mut hess_src = Vec::new();
        let mut off = 0;
        for b in &blocks {
            let nb = b.len();
            if b.iter().any(|&i| i >= n) {
                return Err(SolverError::Dimension(
                    "Hessian block index out of range".into(),
                ));
            }
            for r in 0..nb {
                for c in 0..nb {
                    if b[r] <= b[c] {
                        h_entries.push((b[r], b[c]));
                        hess_src.push(off + r * nb + c);
                    }
                }
            }
            off += nb * nb;
        }
        for i in 0..n {
            h_entries.push((i, i));
        }
        let hess = CscPattern::new(n, n, &h_entries);
        let mut bound_rows = Vec::new();
        for i in 0..n {
            if ub[i].is_finite() {
                bound_rows.push((i, 1.0));
            }
            if lb[i].is_finite() {
                bound_rows.push((i, -1.0));
            }
        }
        let mut a_entries = entries.clone();
        for (k, &(i, _)) in bound_rows.iter().enumerate() {
            a_entries.push((m + k, i));
        }
        let a = CscPattern::new(m + bound_rows.len(), n, &a_entries);
        let condensing = condensing.cloned();
        if let Some(c) = &condensing {
            c.validate(n, dims.m_eq)?;
        }
        Ok(Self {
            dims,
            lb,
            ub,
            jac,
            n_jac: entries.len(),
            blocks,
            hess,
            hess_src,
            a,
            bound_rows,
            condensing,
        })
    }

    fn block_len(&self) -> usize {
        self.blocks.iter().map(|b| b.len() * b.len()).sum()
    }

    /// The QP Hessian: the blocks (each clamped to be PSD when `psd`) plus `rho I`.
    fn hessian(&self, values: &[f64], rho: f64, psd: bool) -> CscMatrix<f64> {
        let n = self.dims.n;
        if !psd {
            let mut v = Vec::with_capacity(self.hess_src.len() + n);
            v.extend(self.hess_src.iter().map(|&s| values[s]));
            v.extend(std::iter::repeat_n(rho, n));
            return self.hess.matrix(&v);
        }
        let mut clamped = vec![0.0; values.len()];
        let mut off = 0;
        for b in &self.blocks {
            let nb = b.len();
            let h = DMatrix::from_fn(nb, nb, |r, c| {
                0.5 * (values[off + r * nb + c] + values[off + c * nb + r])
            });
            let e = SymmetricEigen::new(h);
            let mut d = e.eigenvalues.clone();
            d.iter_mut().for_each(|v| *v = v.max(0.0));
            let psd = &e.eigenvectors * DMatrix::from_diagonal(&d) * e.eigenvectors.transpose();
            for r in 0..nb {
                for c in 0..nb {
                    clamped[off + r * nb + c] = psd[(r, c)];
                }
            }
            off += nb * nb;
        }
        let mut v = Vec::with_capacity(self.hess_src.len() + n);
        v.extend(self.hess_src.iter().map(|&s| clamped[s]));
        v.extend(std::iter::repeat_n(rho, n));
        self.hess.matrix(&v)
    }
}

/// Evaluated point.
#[derive(Clone)]
struct Point {
    x: Vec<f64>,
    f: f64,
    c_eq: Vec<f64>,
    c_in: Vec<f64>,
}

impl Point {
    fn viol1(&self) -> f64 {
        self.c_eq.iter().map(|v| v.abs()).sum::<f64>()
            + self.c_in.iter().map(|v| (-v).max(0.0)).sum::<f64>()
    }
    fn viol_inf(&self) -> f64 {
        self.c_eq
            .iter()
            .map(|v| v.abs())
            .chain(self.c_in.iter().map(|v| (-v).max(0.0)))
            .fold(0.0, f64::max)
    }
}

fn evaluate<P: SparseJacobian>(p: &mut P, x: Vec<f64>, d: NlpDims) -> Result<Point, SolverError> {
    let mut c_eq = vec![0.0; d.m_eq];
    let mut c_in = vec![0.0; d.m_in];
    let f = p.eval(&x, &mut c_eq, &mut c_in)?;
    if !f.is_finite() || c_eq.iter().chain(&c_in).any(|v| !v.is_finite()) {
        return Err(SolverError::NotFinite("objective or constraints"));
    }
    Ok(Point { x, f, c_eq, c_in })
}

impl SparseSqp {
    /// A solver with the given settings.
    pub fn new(settings: SparseSqpSettings) -> Self {
        Self {
            settings,
            condensing: None,
        }
    }

    /// Declare the problem's dependent variables and the equality rows that fix them: with
    /// [`SparseSqpSettings::condense`] the QPs are condensed onto the other variables.
    pub fn condensing(mut self, condensing: Condensing) -> Self {
        self.condensing = Some(condensing);
        self
    }

    /// Solve from `x0` (projected on the bounds). Never panics on bad problems: failures
    /// come back as a status with the best iterate seen.
    ///
    /// To watch the iterations, run the solver under argmin's `Executor` with its observers
    /// ([`crate::argmin_sqp::ArgminSparseSqp`]), or drive [`SparseSqp::init`] and
    /// [`SparseSqp::next_iter`] and read [`SparseSqpState::take_iteration`].
    pub fn solve<P: Gradient + SparseJacobian + BlockHessian>(
        &self,
        p: &mut P,
        x0: &[f64],
    ) -> SqpResult {
        self.solve_from(p, x0, None)
    }

    /// Solve from `x0` with initial constraint multipliers `y0` (`[y_eq, y_in]`), so the
    /// first QP already has a Lagrangian Hessian (a warm start from a related solve).
    pub fn solve_from<P: Gradient + SparseJacobian + BlockHessian>(
        &self,
        p: &mut P,
        x0: &[f64],
        y0: Option<&[f64]>,
    ) -> SqpResult {
        let mut state = match self.init(p, x0, y0) {
            Ok(state) => state,
            Err(failed) => return *failed,
        };
        let mut status = SqpStatus::MaxIterations;
        while state.iterations < self.settings.max_iter {
            if let Some(end) = self.next_iter(p, &mut state) {
                status = end;
                break;
            }
        }
        state.into_result(status)
    }

    /// The state at `x0` (projected on the bounds) with the multipliers `y0` (or zero).
    /// Settings that fail [`SparseSqpSettings::validate`], a bad problem structure, a start
    /// of the wrong size and a start where the problem cannot be evaluated are returned as
    /// a finished result.
    pub fn init<P: Gradient + SparseJacobian + BlockHessian>(
        &self,
        p: &mut P,
        x0: &[f64],
        y0: Option<&[f64]>,
    ) -> Result<SparseSqpState, Box<SqpResult>> {
        let s = &self.settings;
        let fail = |e: String| Box::new(failed(x0, SqpStatus::EvaluationError(e)));
        s.validate().map_err(|e| fail(e.to_string()))?;
        let condensing = self.condensing.as_ref().filter(|_| s.condense);
        let structure = Structure::new(p, condensing).map_err(|e| fail(e.to_string()))?;
        let d = structure.dims;
        if x0.len() != d.n {
            return Err(fail(format!(
                "starting point has {} entries for {} variables",
                x0.len(),
                d.n
            )));
        }
        let (n, m) = (d.n, d.m_eq + d.m_in);
        let jac_rows: Vec<usize> = p.jacobian_structure().iter().map(|e| e.0).collect();
        let x: Vec<f64> = (0..n)
            .map(|i| x0[i].clamp(structure.lb[i], structure.ub[i]))
            .collect();
        let pt = evaluate(p, x, d).map_err(|e| fail(e.to_string()))?;
        let y = match y0 {
            Some(v) if v.len() == m && v.iter().all(|x| x.is_finite()) => v.to_vec(),
            _ => vec![0.0; m],
        };
        Ok(SparseSqpState {
            jac_rows,
            best: pt.clone(),
            pt,
            evaluations: 1,
            jacobians: 0,
            y,
            rho: s.prox,
            zb: vec![0.0; structure.bound_rows.len()],
            active: None,
            stalled: 0,
            history: Vec::new(),
            mu: 1e-6,
            best_kkt: KktResiduals::default(),
            kkt: KktResiduals::default(),
            g: vec![0.0; n],
            jv: vec![0.0; structure.n_jac],
            hv: vec![0.0; structure.block_len()],
            structure,
            iterations: 0,
            feas_tol: s.feas_tol,
            end: None,
            last_iteration: None,
        })
    }

    /// One SQP iteration: derivatives at the iterate, the QP (condensed, or first as an
    /// equality QP on the last active set), the KKT and acceptable tests, and a step
    /// accepted on the l1 merit function. `Some(status)` when the solve has ended; the
    /// iteration limit is the caller's.
    pub fn next_iter<P: Gradient + SparseJacobian + BlockHessian>(
        &self,
        p: &mut P,
        st: &mut SparseSqpState,
    ) -> Option<SqpStatus> {
        let s = &self.settings;
        let d = st.structure.dims;
        let (n, me, mi) = (d.n, d.m_eq, d.m_in);
        let m = me + mi;
        let k = st.iterations;
        st.iterations += 1;
        // the result of a solve that ends here: point, residuals, multipliers, iterations
        macro_rules! finish {
            ($status:expr, $pt:expr, $kkt:expr, $y:expr, $it:expr $(,)?) => {{
                st.end = Some(Finish {
                    x: $pt.x.clone(),
                    f: $pt.f,
                    kkt: $kkt,
                    y: $y.to_vec(),
                    iterations: $it,
                });
                return Some($status);
            }};
        }
        // derivatives at the iterate
        let derivs = p
            .gradient(&st.pt.x, &mut st.g)
            .and_then(|_| p.jacobian_values(&st.pt.x, &mut st.jv))
            .and_then(|_| p.hessian_values(&st.pt.x, 1.0, &st.y[..me], &st.y[me..], &mut st.hv))
            .and_then(|_| p.hessian_low_rank(&st.pt.x, 1.0, &st.y[..me], &st.y[me..]));
        st.jacobians += 1;
        let low_rank = match derivs {
            Ok(term) => term,
            Err(e) => finish!(
                SqpStatus::EvaluationError(e.to_string()),
                &st.best,
                st.best_kkt,
                &st.y,
                k
            ),
        };
        let low_rank_values = low_rank
            .iter()
            .flat_map(|t| t.g.iter().map(|e| e.2).chain(t.w.iter().copied()));
        if st
            .g
            .iter()
            .chain(&st.jv)
            .chain(&st.hv)
            .copied()
            .chain(low_rank_values)
            .any(|v| !v.is_finite())
        {
            finish!(
                SqpStatus::EvaluationError("non-finite derivatives".into()),
                &st.best,
                st.best_kkt,
                &st.y,
                k
            );
        }
        // converged with the last QP's multipliers? (saves the final QP solve)
        if k > 0 {
            let jmat = st.structure.jac.matrix(&st.jv);
            let pre = residuals(&st.structure, &jmat, &st.g, &st.pt, &st.y, &st.zb);
            if pre.feasibility <= s.feas_tol
                && pre.stationarity <= s.tol
                && pre.complementarity <= s.tol
            {
                st.last_iteration = Some(Iteration {
                    k,
                    f: st.pt.f,
                    kkt: pre,
                    alpha: 0.0,
                    step: 0.0,
                    working: 0,
                    elastic: false,
                });
                finish!(SqpStatus::Converged, &st.pt, pre, &st.y, k);
            }
        }
        let mut av = Vec::with_capacity(st.jv.len() + st.structure.bound_rows.len());
        for (i, &v) in st.jv.iter().enumerate() {
            av.push(if st.jac_rows[i] >= me { -v } else { v });
        }
        av.extend(st.structure.bound_rows.iter().map(|&(_, sg)| sg));
        let amat = st.structure.a.matrix(&av);
        let rhs = |at: &Point, shift: Option<&[f64]>| -> Vec<f64> {
            let mut b = Vec::with_capacity(amat.m);
            b.extend(at.c_eq.iter().map(|v| -v));
            b.extend(at.c_in.iter().copied());
            if let Some(jd) = shift {
                for (i, bi) in b.iter_mut().enumerate() {
                    // SOC: linearise at x with c(x + d) - J d
                    *bi += if i < me { jd[i] } else { -jd[i] };
                }
            }
            for &(i, sg) in &st.structure.bound_rows {
                b.push(if sg > 0.0 {
                    st.structure.ub[i] - at.x[i]
                } else {
                    at.x[i] - st.structure.lb[i]
                });
            }
            b
        };
        // A QP the interior point cannot finish (nearly an LP when rho is tiny) is
        // retried with a stronger proximal term.
        let mut attempt = 0;
        // the previous QP's active set first (one small equality QP once it settles)
        let guessed = st
            .active
            .as_ref()
            .filter(|_| st.structure.condensing.is_none());
        let guessed = guessed.and_then(|act: &Vec<usize>| {
            let hmat = st.structure.hessian(&st.hv, st.rho, true);
            let b = rhs(&st.pt, None);
            solve_csc_active(&hmat, &st.g, &amat, &b, me, act, ACTIVE_SET_TOL).map(|v| (hmat, v))
        });
        let (qp, sol) = if let Some((hmat, v)) = guessed {
            (Qp::Full(hmat), v)
        } else {
            loop {
                let at_bound: Vec<usize> = st
                    .active
                    .iter()
                    .flatten()
                    .filter(|&&r| r >= mi)
                    .map(|&r| st.structure.bound_rows[r - mi].0)
                    .collect();
                // (the previous QP's active inequality rows, as rows of the full QP)
                let active_rows: Vec<usize> = st
                    .active
                    .iter()
                    .flatten()
                    .filter(|&&r| r < mi)
                    .map(|&r| me + r)
                    .collect();
                let qp = Qp::new(
                    &st.structure,
                    &st.hv,
                    low_rank.as_ref(),
                    st.rho,
                    &amat,
                    &at_bound,
                    &active_rows,
                );
                match qp.solve(&st.g, &amat, &rhs(&st.pt, None), me, s) {
                    Ok(v) => break (qp, v),
                    Err(SolverError::QpInfeasible) => {
                        finish!(SqpStatus::Infeasible, &st.best, st.best_kkt, &st.y, k)
                    }
                    Err(e) => {
                        attempt += 1;
                        if attempt > 4 {
                            finish!(
                                SqpStatus::QpFailure(e.to_string()),
                                &st.best,
                                st.best_kkt,
                                &st.y,
                                k
                            );
                        }
                        st.rho = (st.rho * 100.0).max(1e-4);
                    }
                }
            }
        };
        let ymax = sol.y_in.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        st.active = Some(
            (0..sol.y_in.len())
                .filter(|&r| sol.y_in[r] > ACTIVE_MULTIPLIER * (1.0 + ymax))
                .collect(),
        );
        let dvec = sol.x;
        let y_new = sol
            .y_eq
            .iter()
            .chain(&sol.y_in[..mi])
            .copied()
            .collect::<Vec<_>>();
        let z_new = sol.y_in[mi..].to_vec();
        // KKT residuals at x with the QP multipliers
        let jmat = st.structure.jac.matrix(&st.jv);
        st.kkt = residuals(&st.structure, &jmat, &st.g, &st.pt, &y_new, &z_new);
        let step = dvec.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let xnorm = st.pt.x.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        if better(&st.pt, &st.best, s.feas_tol) || k == 0 {
            st.best = st.pt.clone();
            st.best_kkt = st.kkt;
        }
        let converged = st.kkt.feasibility <= s.feas_tol
            && ((st.kkt.stationarity <= s.tol && st.kkt.complementarity <= s.tol)
                || step <= 1e-13 * (1.0 + xnorm));
        // IPOPT's "acceptable" level: feasible to `acceptable_feas_tol`, nearly
        // stationary, and neither the objective nor the stationarity moving (degenerate
        // problems, e.g. singular arcs, converge only linearly); reported as its own
        // status. A stationarity still falling tenfold over the window is a solve that
        // converges, whose objective has merely settled first.
        st.history.push((st.pt.f, st.kkt.stationarity));
        let window = s.acceptable_window;
        let stagnant = window > 0 && st.history.len() > window && {
            let (f_then, stat_then) = st.history[st.history.len() - 1 - window];
            (f_then - st.pt.f).abs() <= s.acceptable_change * (1.0 + st.pt.f.abs())
                && st.kkt.stationarity > ACCEPTABLE_PROGRESS * stat_then
        };
        if !converged
            && stagnant
            && st.kkt.feasibility <= s.acceptable_feas_tol
            && st.kkt.stationarity <= s.acceptable_tol
        {
            finish!(SqpStatus::Acceptable, &st.pt, st.kkt, &y_new, k);
        }
        if converged {
            st.last_iteration = Some(Iteration {
                k,
                f: st.pt.f,
                kkt: st.kkt,
                alpha: 0.0,
                step,
                working: 0,
                elastic: false,
            });
            finish!(SqpStatus::Converged, &st.pt, st.kkt, &y_new, k);
        }
        // penalty and directional derivative of the l1 merit function
        let gd: f64 = st.g.iter().zip(&dvec).map(|(a, b)| a * b).sum();
        let dpd = qp.curvature(&dvec);
        let y_max = y_new.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        st.mu = penalty::descent_bound(st.mu, gd, dpd, st.pt.viol1(), st.pt.viol_inf(), y_max);
        let phi0 = st.pt.f + st.mu * st.pt.viol1();
        let dphi = gd - st.mu * st.pt.viol1();
        let backtracking = Backtracking {
            armijo: s.armijo,
            max_trials: s.max_backtracks,
            shrink: Shrink::Halve,
            on_failure: 0.5,
            corrections: SECOND_ORDER_CORRECTIONS,
        };
        let slope = MeritSlope {
            phi0,
            phi_ref: phi0,
            dd: dphi,
        };
        let merit = |t: Point| {
            let phi = t.f + st.mu * t.viol1();

            Trial { point: t, phi }
        };
        let clamped = |step: &[f64]| -> Vec<f64> {
            (0..n)
                .map(|i| (st.pt.x[i] + step[i]).clamp(st.structure.lb[i], st.structure.ub[i]))
                .collect()
        };
        let points = |ask: Ask<'_, Point>| match ask {
            Ask::Step(alpha) => {
                let step: Vec<f64> = dvec.iter().map(|v| alpha * v).collect();
                st.evaluations += 1;
                evaluate(p, clamped(&step), d).ok().map(merit)
            }
            Ask::Correction(_) if !(s.second_order_correction && m > 0) => None,
            Ask::Correction(from) => {
                // the same QP, constraints linearised with c(x + d) - J d, d the step from
                // x to the rejected point
                let d_from: Vec<f64> = from.x.iter().zip(&st.pt.x).map(|(a, b)| a - b).collect();
                let mut jd = vec![0.0; m];
                crate::sparse::add_times(&jmat, &d_from, &mut jd);
                let shifted = Point {
                    x: st.pt.x.clone(),
                    f: st.pt.f,
                    c_eq: from.c_eq.clone(),
                    c_in: from.c_in.clone(),
                };
                let b = rhs(&shifted, Some(&jd));
                let soc = qp.solve(&st.g, &amat, &b, me, s).ok()?;
                st.evaluations += 1;
                evaluate(p, clamped(&soc.x), d).ok().map(merit)
            }
        };
        let (accepted, alpha) = backtracking.search(&slope, points);
        st.last_iteration = Some(Iteration {
            k,
            f: st.pt.f,
            kkt: st.kkt,
            alpha: if accepted.is_some() { alpha } else { 0.0 },
            step,
            working: 0,
            elastic: false,
        });
        if accepted.is_some() && alpha >= 1e-3 {
            st.stalled = 0;
        } else {
            st.stalled += 1;
        }
        if st.stalled > 10 {
            finish!(
                SqpStatus::LineSearchFailure,
                &st.best,
                st.best_kkt,
                &st.y,
                k + 1
            );
        }
        match accepted {
            Some(t) => {
                st.pt = t;
                st.y = y_new;
                st.zb = z_new;
                st.rho = if alpha >= 1.0 {
                    (st.rho * 0.1).max(s.prox_min)
                } else if alpha < 0.25 {
                    (st.rho * 10.0).min(1e8)
                } else {
                    st.rho
                };
            }
            None => {
                if st.rho >= 1e8 {
                    finish!(
                        SqpStatus::LineSearchFailure,
                        &st.best,
                        st.best_kkt,
                        &st.y,
                        k + 1
                    );
                }
                st.rho = (st.rho * 100.0).min(1e8);
            }
        }
        None
    }
}

/// The state of a [`SparseSqp`] solve: made by [`SparseSqp::init`], advanced by
/// [`SparseSqp::next_iter`], turned into an [`SqpResult`] by [`SparseSqpState::into_result`].
pub struct SparseSqpState {
    structure: Structure,
    /// the row of each Jacobian entry
    jac_rows: Vec<usize>,
    pt: Point,
    evaluations: usize,
    jacobians: usize,
    /// multipliers `[y_eq, y_in]` of the last accepted step
    y: Vec<f64>,
    /// proximal weight
    rho: f64,
    /// multipliers of the bound rows
    zb: Vec<f64>,
    /// inequality rows (constraints, then bounds) active at the last QP solution
    active: Option<Vec<usize>>,
    /// consecutive iterations without an acceptable step
    stalled: usize,
    /// objective and stationarity of every iterate, for the acceptable test
    history: Vec<(f64, f64)>,
    /// penalty of the l1 merit function
    mu: f64,
    best: Point,
    best_kkt: KktResiduals,
    kkt: KktResiduals,
    g: Vec<f64>,
    jv: Vec<f64>,
    hv: Vec<f64>,
    iterations: usize,
    /// the feasibility tolerance that ranks the iterates
    feas_tol: f64,
    /// how the solve ended, once it has
    end: Option<Finish>,
    last_iteration: Option<Iteration>,
}

/// The point a finished solve returns.
struct Finish {
    x: Vec<f64>,
    f: f64,
    kkt: KktResiduals,
    y: Vec<f64>,
    iterations: usize,
}

impl SparseSqpState {
    /// Iterations made so far.
    pub fn iterations(&self) -> usize {
        self.iterations
    }

    /// The current iterate.
    pub fn x(&self) -> &[f64] {
        &self.pt.x
    }

    /// Objective at the current iterate.
    pub fn f(&self) -> f64 {
        self.pt.f
    }

    /// Largest constraint violation at the current iterate.
    pub fn violation(&self) -> f64 {
        self.pt.viol_inf()
    }

    /// The log line of the last iteration that reported one; taking it clears it.
    pub fn take_iteration(&mut self) -> Option<Iteration> {
        self.last_iteration.take()
    }

    /// The result of a solve that ended with `status`: the point [`SparseSqp::next_iter`]
    /// ended on, or (stopped from outside, e.g. at the iteration limit) the best iterate
    /// seen (feasible before infeasible, then by objective).
    pub fn into_result(mut self, status: SqpStatus) -> SqpResult {
        let me = self.structure.dims.m_eq;
        let end = self.end.take().unwrap_or_else(|| {
            let (pt, kkt) = if better(&self.pt, &self.best, self.feas_tol) {
                (&self.pt, self.kkt)
            } else {
                (&self.best, self.best_kkt)
            };
            Finish {
                x: pt.x.clone(),
                f: pt.f,
                kkt,
                y: self.y.clone(),
                iterations: self.iterations,
            }
        });
        SqpResult {
            status,
            last: end.x.clone(),
            x: end.x,
            f: end.f,
            kkt: end.kkt,
            y_eq: end.y[..me].to_vec(),
            y_in: end.y[me..].to_vec(),
            iterations: end.iterations,
            evaluations: self.evaluations,
            jacobians: self.jacobians,
            hessian: Vec::new(),
        }
    }
}

/// Whether `a` is a better point than `b`: both feasible to `tol` and a lower objective,
/// or less violated.
fn better(a: &Point, b: &Point, tol: f64) -> bool {
    let (va, vb) = (a.viol_inf(), b.viol_inf());
    if va <= tol && vb <= tol {
        a.f < b.f
    } else {
        va < vb
    }
}

/// One SQP iteration's QP: whole, or condensed onto the free variables (the condensing
/// is computed once and serves the step and its second-order correction).
enum Qp {
    Full(CscMatrix<f64>),
    Condensed(Box<CondensedQp>),
}

impl Qp {
    /// The QP of Hessian blocks `values`, the problem's `low_rank` term and proximal weight
    /// `rho`. Condensed, the exact blocks and the low-rank term are condensed and the
    /// condensed Hessian is made positive definite (its eigenvalues at least `rho`): the
    /// curvature that couples states and controls (the thrust turned by the attitude, say)
    /// survives, where clamping each block first would drop it. The whole QP takes the
    /// blocks clamped one by one, without the low-rank term.
    fn new(
        structure: &Structure,
        values: &[f64],
        low_rank: Option<&LowRankHessian>,
        rho: f64,
        amat: &CscMatrix<f64>,
        at_bound: &[usize],
        active_rows: &[usize],
    ) -> Self {
        let condensed = structure.condensing.as_ref().and_then(|c| {
            let exact = structure.hessian(values, rho, false);
            CondensedQp::new(&exact, amat, structure.dims.m_eq, c)
                .and_then(|cq| match low_rank {
                    Some(term) => cq.with_low_rank(term),
                    None => Ok(cq),
                })
                .and_then(|cq| cq.convexified(rho, at_bound, active_rows))
                .ok()
        });
        match condensed {
            Some(cq) => Qp::Condensed(Box::new(cq)),
            // no condensing, or a singular dependent block: the whole QP
            None => Qp::Full(structure.hessian(values, rho, true)),
        }
    }

    /// `d' H d` for the Hessian `H` of the QP solved.
    fn curvature(&self, d: &[f64]) -> f64 {
        match self {
            Qp::Full(h) => {
                // h stores the upper triangle
                let mut c = 0.0;
                for j in 0..h.n {
                    for k in h.colptr[j]..h.colptr[j + 1] {
                        let i = h.rowval[k];
                        let v = h.nzval[k] * d[i] * d[j];
                        c += if i == j { v } else { 2.0 * v };
                    }
                }
                c
            }
            Qp::Condensed(c) => c.curvature(d),
        }
    }

    fn solve(
        &self,
        g: &[f64],
        amat: &CscMatrix<f64>,
        b: &[f64],
        me: usize,
        s: &SparseSqpSettings,
    ) -> Result<CscSolution, SolverError> {
        let tol = Some(s.qp_tol);
        match self {
            Qp::Full(h) => solve_csc(h, g, amat, b, me, s.qp_max_iter, tol),
            Qp::Condensed(c) => c.solve(g, b, s.qp_max_iter, tol),
        }
    }
}

/// KKT residuals at `pt` with multipliers `y` (constraints) and `z` (bound rows), scaled
/// like IPOPT's (`s_d = max(100, mean |multiplier|) / 100`).
fn residuals(
    st: &Structure,
    jmat: &CscMatrix<f64>,
    g: &[f64],
    pt: &Point,
    y: &[f64],
    z: &[f64],
) -> KktResiduals {
    let (n, me) = (st.dims.n, st.dims.m_eq);
    let m = me + st.dims.m_in;
    let mut r = g.to_vec();
    let neg_y: Vec<f64> = y.iter().map(|v| -v).collect();
    add_transpose_times(jmat, &neg_y, &mut r);
    let mut comp = 0.0f64;
    for (kr, &(i, sg)) in st.bound_rows.iter().enumerate() {
        // a bound multiplier enters grad L as +z (upper) or -z (lower)
        r[i] += sg * z[kr];
        let slack = if sg > 0.0 {
            st.ub[i] - pt.x[i]
        } else {
            pt.x[i] - st.lb[i]
        };
        comp = comp.max((z[kr] * slack).abs());
    }
    for (i, &c) in pt.c_in.iter().enumerate() {
        comp = comp.max((y[me + i] * c).abs());
    }
    let stationarity = r.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let mult_sum: f64 = y.iter().chain(z).map(|v| v.abs()).sum::<f64>() / ((m + n) as f64);
    let sd = mult_sum.max(100.0) / 100.0;
    KktResiduals {
        stationarity: stationarity / sd,
        feasibility: pt.viol_inf(),
        complementarity: comp / sd,
    }
}

fn failed(x0: &[f64], status: SqpStatus) -> SqpResult {
    SqpResult {
        status,
        x: x0.to_vec(),
        f: f64::NAN,
        kkt: KktResiduals::default(),
        y_eq: Vec::new(),
        y_in: Vec::new(),
        iterations: 0,
        evaluations: 0,
        jacobians: 0,
        hessian: Vec::new(),
        last: x0.to_vec(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nlp::Nlp;

    /// Hock-Schittkowski 71 in sparse form (one dense Hessian block).
    struct Hs71;
    impl Nlp for Hs71 {
        fn dims(&self) -> NlpDims {
            NlpDims {
                n: 4,
                m_eq: 1,
                m_in: 1,
            }
        }
        fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
            (vec![1.0; 4], vec![5.0; 4])
        }
        fn eval(&mut self, x: &[f64], ce: &mut [f64], ci: &mut [f64]) -> Result<f64, SolverError> {
            ce[0] = x.iter().map(|v| v * v).sum::<f64>() - 40.0;
            ci[0] = x[0] * x[1] * x[2] * x[3] - 25.0;
            Ok(x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2])
        }
    }

    impl Gradient for Hs71 {
        fn gradient(&mut self, x: &[f64], g: &mut [f64]) -> Result<(), SolverError> {
            g[0] = x[3] * (2.0 * x[0] + x[1] + x[2]);
            g[1] = x[0] * x[3];
            g[2] = x[0] * x[3] + 1.0;
            g[3] = x[0] * (x[0] + x[1] + x[2]);
            Ok(())
        }
    }

    impl SparseJacobian for Hs71 {
        fn jacobian_structure(&self) -> Vec<(usize, usize)> {
            (0..2).flat_map(|r| (0..4).map(move |c| (r, c))).collect()
        }
        fn jacobian_values(&mut self, x: &[f64], v: &mut [f64]) -> Result<(), SolverError> {
            for c in 0..4 {
                v[c] = 2.0 * x[c];
                v[4 + c] = (0..4).filter(|&k| k != c).map(|k| x[k]).product();
            }
            Ok(())
        }
    }

    impl BlockHessian for Hs71 {
        fn hessian_blocks(&self) -> Vec<Vec<usize>> {
            vec![vec![0, 1, 2, 3]]
        }
        fn hessian_values(
            &mut self,
            x: &[f64],
            sigma: f64,
            y_eq: &[f64],
            y_in: &[f64],
            v: &mut [f64],
        ) -> Result<(), SolverError> {
            let hf = [
                [2.0 * x[3], x[3], x[3], 2.0 * x[0] + x[1] + x[2]],
                [x[3], 0.0, 0.0, x[0]],
                [x[3], 0.0, 0.0, x[0]],
                [2.0 * x[0] + x[1] + x[2], x[0], x[0], 0.0],
            ];
            for r in 0..4 {
                for c in 0..4 {
                    let ceq = if r == c { 2.0 } else { 0.0 };
                    let cin = if r == c {
                        0.0
                    } else {
                        (0..4).filter(|&k| k != r && k != c).map(|k| x[k]).product()
                    };
                    v[r * 4 + c] = sigma * hf[r][c] - y_eq[0] * ceq - y_in[0] * cin;
                }
            }
            Ok(())
        }
    }

    #[test]
    fn hs71_reaches_the_known_optimum() {
        let r = SparseSqp::default().solve(&mut Hs71, &[1.0, 5.0, 5.0, 1.0]);
        assert!(r.status.is_success(), "{:?}", r.status);
        assert!((r.f - 17.014_017_3).abs() < 1e-5, "f = {}", r.f);
        let want = [1.0, 4.742_999_6, 3.821_150_2, 1.379_408_3];
        for (a, b) in r.x.iter().zip(want) {
            assert!((a - b).abs() < 1e-4, "{:?}", r.x);
        }
    }

    /// Under argmin's `Executor` the sparse SQP makes the direct call's iterates, and its
    /// observers see every iteration that solved a QP.
    #[test]
    fn hs71_under_argmin_executor_matches_the_direct_call() {
        use crate::argmin_sqp::{ArgminSparseSqp, SqpIterState};
        use argmin::core::observers::{Observe, ObserverMode};
        use argmin::core::{Error, Executor, KV};
        use std::sync::{Arc, Mutex};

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
        let sqp = SparseSqp::default();
        // the direct loop, logging what the observers should see
        let mut state = sqp.init(&mut Hs71, &x0, None).unwrap();
        let (mut direct_f, mut status) = (Vec::new(), SqpStatus::MaxIterations);
        while state.iterations() < sqp.settings.max_iter {
            let end = sqp.next_iter(&mut Hs71, &mut state);
            direct_f.extend(state.take_iteration().map(|it| it.f));
            if let Some(end) = end {
                status = end;
                break;
            }
        }
        let direct = state.into_result(status);
        assert_eq!(direct, SparseSqp::default().solve(&mut Hs71, &x0));
        let log = Arc::new(Mutex::new(Vec::new()));
        let run = Executor::new(Hs71, ArgminSparseSqp::new(SparseSqp::default()))
            .configure(|s: SqpIterState| s.param(x0.to_vec()).max_iters(100))
            .add_observer(Log(log.clone()), ObserverMode::Always)
            .run()
            .unwrap();
        let result = run.solver.result().unwrap();
        assert_eq!(result, direct, "the same iterates, result and counts");
        assert!(!direct_f.is_empty());
        assert_eq!(*log.lock().unwrap(), direct_f, "every iteration observed");
    }

    /// `x0 + x1 = 1` and `x0 + x1 = 3`: the linearisation is inconsistent.
    struct Inconsistent;
    impl Nlp for Inconsistent {
        fn dims(&self) -> NlpDims {
            NlpDims {
                n: 2,
                m_eq: 2,
                m_in: 0,
            }
        }
        fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
            (vec![-10.0; 2], vec![10.0; 2])
        }
        fn eval(&mut self, x: &[f64], ce: &mut [f64], _: &mut [f64]) -> Result<f64, SolverError> {
            ce[0] = x[0] + x[1] - 1.0;
            ce[1] = x[0] + x[1] - 3.0;
            Ok(x[0] * x[0] + x[1] * x[1])
        }
    }

    impl Gradient for Inconsistent {
        fn gradient(&mut self, x: &[f64], g: &mut [f64]) -> Result<(), SolverError> {
            g[0] = 2.0 * x[0];
            g[1] = 2.0 * x[1];
            Ok(())
        }
    }

    impl SparseJacobian for Inconsistent {
        fn jacobian_structure(&self) -> Vec<(usize, usize)> {
            vec![(0, 0), (0, 1), (1, 0), (1, 1)]
        }
        fn jacobian_values(&mut self, _: &[f64], v: &mut [f64]) -> Result<(), SolverError> {
            v.iter_mut().for_each(|x| *x = 1.0);
            Ok(())
        }
    }

    impl BlockHessian for Inconsistent {
        fn hessian_blocks(&self) -> Vec<Vec<usize>> {
            vec![vec![0], vec![1]]
        }
        fn hessian_values(
            &mut self,
            _: &[f64],
            sigma: f64,
            _: &[f64],
            _: &[f64],
            v: &mut [f64],
        ) -> Result<(), SolverError> {
            v[0] = 2.0 * sigma;
            v[1] = 2.0 * sigma;
            Ok(())
        }
    }

    #[test]
    fn inconsistent_constraints_are_reported_not_converged() {
        let r = SparseSqp::default().solve(&mut Inconsistent, &[0.0, 0.0]);
        assert!(
            matches!(r.status, SqpStatus::Infeasible | SqpStatus::QpFailure(_)),
            "{:?}",
            r.status
        );
    }

    #[test]
    fn bad_structure_is_an_error_status() {
        struct Bad;
        impl Nlp for Bad {
            fn dims(&self) -> NlpDims {
                NlpDims {
                    n: 1,
                    m_eq: 1,
                    m_in: 0,
                }
            }
            fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
                (vec![0.0], vec![1.0])
            }
            fn eval(
                &mut self,
                _: &[f64],
                c: &mut [f64],
                _: &mut [f64],
            ) -> Result<f64, SolverError> {
                c[0] = 0.0;
                Ok(0.0)
            }
        }

        impl Gradient for Bad {
            fn gradient(&mut self, _: &[f64], g: &mut [f64]) -> Result<(), SolverError> {
                g[0] = 0.0;
                Ok(())
            }
        }

        impl SparseJacobian for Bad {
            fn jacobian_structure(&self) -> Vec<(usize, usize)> {
                vec![(3, 0)]
            }
            fn jacobian_values(&mut self, _: &[f64], _: &mut [f64]) -> Result<(), SolverError> {
                Ok(())
            }
        }

        impl BlockHessian for Bad {
            fn hessian_blocks(&self) -> Vec<Vec<usize>> {
                vec![]
            }
            fn hessian_values(
                &mut self,
                _: &[f64],
                _: f64,
                _: &[f64],
                _: &[f64],
                _: &mut [f64],
            ) -> Result<(), SolverError> {
                Ok(())
            }
        }
        let r = SparseSqp::default().solve(&mut Bad, &[0.5]);
        assert!(
            matches!(r.status, SqpStatus::EvaluationError(_)),
            "{:?}",
            r.status
        );
    }
}
