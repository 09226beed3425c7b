//! The constrained nonlinear program interface.
use crate::SolverError;
use nalgebra::DMatrix;

/// Sizes of an NLP.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NlpDims {
    /// Variables.
    pub n: usize,
    /// Equality constraints `c_eq(x) = 0`.
    pub m_eq: usize,
    /// Inequality constraints `c_in(x) >= 0`.
    pub m_in: usize,
}

/// `min f(x)` subject to `c_eq(x) = 0`, `c_in(x) >= 0`, `lb <= x <= ub`.
///
/// Derivatives are the implementation's business (the IDVD and pseudospectral problems use
/// num-dual). Inequalities may be many (torque bounds at every evaluation point): the
/// solver asks for Jacobian rows of a working set only, which
/// [`Nlp::working_set`] may choose (semi-infinite "constraint screening").
pub trait Nlp {
    /// Problem sizes.
    fn dims(&self) -> NlpDims;
    /// Variable bounds (`-inf`/`inf` for none).
    fn bounds(&self) -> (Vec<f64>, Vec<f64>);
    /// Objective and all constraint values at `x`.
    fn eval(&mut self, x: &[f64], c_eq: &mut [f64], c_in: &mut [f64]) -> Result<f64, SolverError>;
    /// Objective gradient.
    fn gradient(&mut self, x: &[f64], g: &mut [f64]) -> Result<(), SolverError>;
    /// Jacobian of `c_eq` (`m_eq x n`) and of the inequality rows `rows` (`rows.len() x n`).
    fn jacobian(
        &mut self,
        x: &[f64],
        rows: &[usize],
        j_eq: &mut DMatrix<f64>,
        j_in: &mut DMatrix<f64>,
    ) -> Result<(), SolverError>;
    /// Structural nonzeros `(row, col)` of the full constraint Jacobian (rows `0..m_eq` the
    /// equalities, then the inequalities), for sparse solvers; `None` (the default): dense.
    fn jacobian_structure(&self) -> Option<Vec<(usize, usize)>> {
        None
    }
    /// Values of the structural nonzeros at `x`, in the order of
    /// [`Nlp::jacobian_structure`].
    fn jacobian_values(&mut self, _x: &[f64], _values: &mut [f64]) -> Result<(), SolverError> {
        Err(SolverError::Invalid(
            "this problem has no sparse Jacobian".into(),
        ))
    }
    /// The Lagrangian Hessian `sigma grad^2 f - sum y_eq grad^2 c_eq - sum y_in grad^2 c_in`
    /// (`y_in` over all inequality rows) into `h`; `Ok(false)` (the default) when the problem
    /// does not provide it.
    fn lagrangian_hessian(
        &mut self,
        _x: &[f64],
        _sigma: f64,
        _y_eq: &[f64],
        _y_in: &[f64],
        _h: &mut DMatrix<f64>,
    ) -> Result<bool, SolverError> {
        Ok(false)
    }
    /// Inequality rows to linearise at `x` (all by default). Rows that are violated or
    /// carry a multiplier are always added by the solver.
    fn working_set(&self, _x: &[f64], c_in: &[f64]) -> Vec<usize> {
        (0..c_in.len()).collect()
    }
}
