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
    // faer's supernodal LDL for the large transcription QPs (their dense collocation
    // blocks fill in: 3x faster than QDLDL at 100 nodes), QDLDL for small dense ones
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
