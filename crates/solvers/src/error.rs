//! Errors of the solvers crate.
use thiserror::Error;

/// Problems a solver reports instead of panicking.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SolverError {
    /// Inconsistent dimensions of the problem data.
    #[error("dimension mismatch: {0}")]
    Dimension(String),
    /// The QP Hessian is not positive definite (the dense active-set method needs it).
    #[error("QP Hessian is not positive definite")]
    NotPositiveDefinite,
    /// The QP has no feasible point.
    #[error("QP is infeasible")]
    QpInfeasible,
    /// The QP backend failed (status text of the backend).
    #[error("QP backend failed: {0}")]
    QpFailed(String),
    /// A function value, gradient or Jacobian is NaN or infinite.
    #[error("non-finite {0} at the current iterate")]
    NotFinite(&'static str),
    /// Invalid settings or starting point.
    #[error("invalid input: {0}")]
    Invalid(String),
}
