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

/// `Ok` when the setting `owner::name` is positive and finite; otherwise the error naming it.
pub(crate) fn positive(owner: &str, name: &str, v: f64) -> Result<(), SolverError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(SolverError::Invalid(format!(
            "{owner}::{name} must be positive and finite, got {v}"
        )))
    }
}

/// `Ok` when the setting `owner::name` is finite and not negative.
pub(crate) fn non_negative(owner: &str, name: &str, v: f64) -> Result<(), SolverError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(SolverError::Invalid(format!(
            "{owner}::{name} must be finite and >= 0, got {v}"
        )))
    }
}

/// `Ok` when the setting `owner::name` is in the open interval `(0, 1)`.
pub(crate) fn in_unit_interval(owner: &str, name: &str, v: f64) -> Result<(), SolverError> {
    if v > 0.0 && v < 1.0 {
        Ok(())
    } else {
        Err(SolverError::Invalid(format!(
            "{owner}::{name} must be in (0, 1), got {v}"
        )))
    }
}
