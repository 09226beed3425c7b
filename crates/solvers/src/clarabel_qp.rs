//! Clarabel (interior point, sparse LDL) as a QP backend, for the same [`DenseQp`] form and
//! for sparse problems (pseudospectral transcriptions).
use crate::qp::{DenseQp, QpSolution, QpSolver};
use crate::SolverError;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};

/// Clarabel QP backend with its default settings (quiet).
#[derive(Debug, Clone, Default)]
pub struct ClarabelQp {
    /// Interior-point iteration cap (Clarabel's default when `None`).
    pub max_iter: Option<u32>,
}

/// Primal-dual solution of [`solve_csc`].
#[derive(Debug, Clone, PartialEq)]
pub struct CscSolution {
    /// Minimiser.
    pub x: Vec<f64>,
    /// Equality multipliers.
    pub y_eq: Vec<f64>,
    /// Inequality multipliers.
    pub y_in: Vec<f64>,
    /// Interior-point iterations.
    pub iterations: usize,
}

/// Dense matrix to CSC, dropping exact zeros; `upper` keeps the upper triangle only.
pub fn dense_to_csc(m: &DMatrix<f64>, upper: bool) -> CscMatrix<f64> {
    let (nr, nc) = m.shape();
    let mut colptr = Vec::with_capacity(nc + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for j in 0..nc {
        for i in 0..nr {
            if upper && i > j {
                break;
            }
            let v = m[(i, j)];
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(nr, nc, colptr, rowval, nzval)
}

/// KKT dimension (variables + constraint rows) above which [`solve_csc`] factors with
/// faer instead of QDLDL.
pub const FAER_THRESHOLD: usize = 600;

/// Solve `min 1/2 x'Px + q'x`, `A_eq x = b_eq` (first `m_eq` rows of `a`), `A_in x >= b_in`
/// (the remaining rows, given as `-A_in x + s = -b_in`), with `P` upper-triangular CSC.
/// Returns the solution in the sign convention of [`QpSolution`].
pub fn solve_csc(
    p: &CscMatrix<f64>,
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    m_eq: usize,
    max_iter: Option<u32>,
    tol: Option<f64>,
) -> Result<CscSolution, SolverError> {
    let m_in = a.m - m_eq;
    let mut cones = Vec::new();
    if m_eq > 0 {
        cones.push(SupportedConeT::ZeroConeT(m_eq));
    }
    if m_in > 0 {
        cones.push(SupportedConeT::NonnegativeConeT(m_in));
    }
    let mut sb = DefaultSettingsBuilder::default();
    sb.verbose(false);
    if let Some(it) = max_iter {
        sb.max_iter(it);
    }
    if let Some(t) = tol {
        sb.tol_feas(t).tol_gap_abs(t).tol_gap_rel(t);
    }
    // faer's supernodal LDL for the large transcription QPs (their dense collocation
    // blocks fill in, where a supernodal factorisation wins), QDLDL for small dense ones
    let kkt_dim = p.n + a.m;
    sb.direct_solve_method(
        if kkt_dim > FAER_THRESHOLD {
            "faer"
        } else {
            "qdldl"
        }
        .into(),
    );
    let settings = sb
        .build()
        .map_err(|e| SolverError::Invalid(format!("{e:?}")))?;
    let mut solver = DefaultSolver::new(p, q, a, b, &cones, settings)
        .map_err(|e| SolverError::QpFailed(e.to_string()))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            return Err(SolverError::QpInfeasible)
        }
        s => return Err(SolverError::QpFailed(format!("{s:?}"))),
    }
    let z = &solver.solution.z;
    let y_eq = z[..m_eq].iter().map(|v| -v).collect();
    let y_in = z[m_eq..].to_vec();
    Ok(CscSolution {
        x: solver.solution.x.clone(),
        y_eq,
        y_in,
        iterations: solver.info.iterations as usize,
    })
}

/// The QP of [`solve_csc`] with a guessed active set: the inequality rows `active` (indices
/// among the inequality rows) held as equalities and the other inequality rows dropped. The
/// result is returned only when it solves the full QP -- every dropped row satisfied and
/// every active multiplier non-negative, to `tol` -- and `None` otherwise (the caller then
/// solves the full QP). Near an SQP solution the active set settles, and Clarabel solves this
/// equality QP at its initial factorisation of a smaller KKT system, instead of the about
/// eleven factorisations of a full interior-point solve.
pub fn solve_csc_active(
    p: &CscMatrix<f64>,
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    m_eq: usize,
    active: &[usize],
    tol: f64,
) -> Option<CscSolution> {
    let m_in = a.m - m_eq;
    if active.iter().any(|&r| r >= m_in) {
        return None;
    }
    let mut active: Vec<usize> = active.to_vec();
    active.sort_unstable();
    active.dedup();
    let scale = 1.0 + b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut iterations = 0;
    // a few primal active-set corrections: release rows with negative multipliers, take in
    // violated ones, re-solve (each round is one equality QP)
    for _ in 0..ACTIVE_SET_ROUNDS {
        let (sol, map) = equality_qp(p, q, a, b, m_eq, &active)?;
        iterations += sol.iterations;
        let mut ax = vec![0.0; a.m];
        crate::sparse::add_times(a, &sol.x, &mut ax);
        let mut y_in = vec![0.0; m_in];
        let mut release = Vec::new();
        for (k, &r) in active.iter().enumerate() {
            // zero-cone multipliers come back negated as equality multipliers
            let z = -sol.y_eq[m_eq + k];
            if z < -tol * (1.0 + z.abs()) {
                release.push(r);
            }
            y_in[r] = z.max(0.0);
        }
        let violated: Vec<usize> = (0..m_in)
            .filter(|&r| map[m_eq + r] == usize::MAX && b[m_eq + r] - ax[m_eq + r] < -tol * scale)
            .collect();
        if release.is_empty() && violated.is_empty() {
            return Some(CscSolution {
                x: sol.x,
                y_eq: sol.y_eq[..m_eq].to_vec(),
                y_in,
                iterations,
            });
        }
        // a large change means the active set has not settled: the full QP is cheaper
        if release.len() + violated.len() > ACTIVE_SET_CHANGE.max(active.len() / 20) {
            return None;
        }
        active.retain(|r| !release.contains(r));
        active.extend(violated);
        active.sort_unstable();
    }
    None
}

/// Equality rounds of [`solve_csc_active`] before it gives up.
const ACTIVE_SET_ROUNDS: usize = 4;
/// Changes of the active set (rows released plus rows taken in) beyond which
/// [`solve_csc_active`] gives up at once (or 5 % of the active rows when more).
const ACTIVE_SET_CHANGE: usize = 8;

/// The equality QP of [`solve_csc_active`]: equality rows and the (sorted) `active`
/// inequality rows in the zero cone; also returns the row map (full row -> QP row).
fn equality_qp(
    p: &CscMatrix<f64>,
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    m_eq: usize,
    active: &[usize],
) -> Option<(CscSolution, Vec<usize>)> {
    let mut map = vec![usize::MAX; a.m];
    for (i, slot) in map.iter_mut().enumerate().take(m_eq) {
        *slot = i;
    }
    for (k, &r) in active.iter().enumerate() {
        map[m_eq + r] = m_eq + k;
    }
    let rows = m_eq + active.len();
    let mut colptr = Vec::with_capacity(a.n + 1);
    let (mut rowval, mut nzval) = (Vec::new(), Vec::new());
    colptr.push(0);
    for j in 0..a.n {
        for idx in a.colptr[j]..a.colptr[j + 1] {
            let r = map[a.rowval[idx]];
            if r != usize::MAX {
                rowval.push(r);
                nzval.push(a.nzval[idx]);
            }
        }
        colptr.push(rowval.len());
    }
    let sub = CscMatrix::new(rows, a.n, colptr, rowval, nzval);
    let mut bs: Vec<f64> = b[..m_eq].to_vec();
    bs.extend(active.iter().map(|&r| b[m_eq + r]));
    let sol = solve_csc(p, q, &sub, &bs, rows, None, None).ok()?;
    Some((sol, map))
}

impl QpSolver for ClarabelQp {
    fn name(&self) -> &'static str {
        "clarabel"
    }

    fn solve(&mut self, qp: &DenseQp) -> Result<QpSolution, SolverError> {
        qp.check()?;
        let n = qp.n();
        let (me, mi) = (qp.a_eq.nrows(), qp.a_in.nrows());
        let mut a = DMatrix::zeros(me + mi, n);
        a.rows_mut(0, me).copy_from(&qp.a_eq);
        a.rows_mut(me, mi).copy_from(&(-&qp.a_in));
        let mut b = Vec::with_capacity(me + mi);
        b.extend(qp.b_eq.iter());
        b.extend(qp.b_in.iter().map(|v| -v));
        let p = dense_to_csc(&qp.g, true);
        let CscSolution {
            x,
            y_eq,
            y_in,
            iterations: it,
        } = solve_csc(
            &p,
            qp.c.as_slice(),
            &dense_to_csc(&a, false),
            &b,
            me,
            self.max_iter,
            None,
        )?;
        let x = DVector::from_vec(x);
        let objective = 0.5 * x.dot(&(&qp.g * &x)) + qp.c.dot(&x);
        Ok(QpSolution {
            x,
            y_eq: DVector::from_vec(y_eq),
            y_in: DVector::from_vec(y_in),
            objective,
            iterations: it,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `min 1/2 |x - c|^2` subject to `x_i >= l_i` (as rows of `A_in x >= b_in`, in the
    /// `-A_in x + s = -b_in` form of [`solve_csc`]).
    fn boxed(c: &[f64], l: &[f64]) -> (CscMatrix<f64>, Vec<f64>, CscMatrix<f64>, Vec<f64>) {
        let n = c.len();
        let p = dense_to_csc(&DMatrix::identity(n, n), true);
        let q: Vec<f64> = c.iter().map(|v| -v).collect();
        let a = dense_to_csc(&(-DMatrix::<f64>::identity(n, n)), false);
        let b: Vec<f64> = l.iter().map(|v| -v).collect();
        (p, q, a, b)
    }

    #[test]
    fn active_set_qp_equals_the_full_qp_and_corrects_a_near_guess() {
        // optimum x = max(c, l): rows 0 and 2 active
        let c = [0.0, 2.0, -1.0, 3.0];
        let l = [1.0, 0.0, 0.5, 0.0];
        let (p, q, a, b) = boxed(&c, &l);
        let full = solve_csc(&p, &q, &a, &b, 0, None, None).unwrap();
        for guess in [vec![0, 2], vec![0, 1, 2], vec![0]] {
            let sol = solve_csc_active(&p, &q, &a, &b, 0, &guess, 1e-8)
                .unwrap_or_else(|| panic!("guess {guess:?} not corrected"));
            for i in 0..4 {
                assert!(
                    (sol.x[i] - full.x[i]).abs() < 1e-7,
                    "{guess:?}: x {:?}",
                    sol.x
                );
                assert!(
                    (sol.y_in[i] - full.y_in[i]).abs() < 1e-6,
                    "{guess:?}: y {:?}",
                    sol.y_in
                );
            }
        }
        // far from the active set: no answer rather than a wrong one
        let mut c = [0.0; 40];
        let l = [1.0; 40];
        c[0] = 2.0;
        let (p, q, a, b) = boxed(&c, &l);
        assert!(solve_csc_active(&p, &q, &a, &b, 0, &[0], 1e-8).is_none());
    }
}
