//! The constrained nonlinear program, one trait per capability.
//!
//! [`Nlp`] is what every solver needs: the sizes, the bounds and the values of the objective
//! and the constraints at a point. Derivatives and structure are further traits, and each
//! solver states the ones it needs in its bounds (as argmin's solvers bound their problem
//! by `CostFunction`, `Gradient`, `Hessian`):
//!
//! | trait | what it gives | needed by |
//! |---|---|---|
//! | [`Gradient`] | the objective gradient | both SQPs |
//! | [`Jacobian`] | dense Jacobian rows of the equalities and of chosen inequalities | [`crate::Sqp`] |
//! | [`Screening`] | the inequality rows worth linearising at a point | [`crate::Sqp`], declared with [`crate::SqpProblem::screened`] |
//! | [`LagrangianHessian`] | the dense Lagrangian Hessian | [`crate::Sqp`], declared with [`crate::SqpProblem::exact_hessian`] |
//! | [`SparseJacobian`] | the Jacobian's structural nonzeros and their values | [`crate::SparseSqp`] |
//! | [`BlockHessian`] | the Lagrangian Hessian as dense element blocks (and a low-rank coupling) | [`crate::SparseSqp`] |
//!
//! Derivatives are the implementation's business (the IDVD and pseudospectral problems use
//! num-dual).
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

/// `min f(x)` subject to `c_eq(x) = 0`, `c_in(x) >= 0`, `lb <= x <= ub`: sizes, bounds
/// and values.
///
/// The objective and the constraints are evaluated together because they usually share
/// their work (the IDVD problem's objective and control bounds come from the same curves).
pub trait Nlp {
    /// Problem sizes.
    fn dims(&self) -> NlpDims;
    /// Variable bounds (`-inf`/`inf` for none).
    fn bounds(&self) -> (Vec<f64>, Vec<f64>);
    /// Objective and all constraint values at `x`.
    fn eval(&mut self, x: &[f64], c_eq: &mut [f64], c_in: &mut [f64]) -> Result<f64, SolverError>;
}

/// The objective gradient.
pub trait Gradient: Nlp {
    /// `grad f(x)` into `g`.
    fn gradient(&mut self, x: &[f64], g: &mut [f64]) -> Result<(), SolverError>;
}

/// Dense Jacobian rows.
pub trait Jacobian: Nlp {
    /// Jacobian of `c_eq` (`m_eq x n`) and of the inequality rows `rows` (`rows.len() x n`,
    /// in the order of `rows`).
    fn jacobian(
        &mut self,
        x: &[f64],
        rows: &[usize],
        j_eq: &mut DMatrix<f64>,
        j_in: &mut DMatrix<f64>,
    ) -> Result<(), SolverError>;
}

/// Semi-infinite constraint screening: of many inequalities (control bounds at every
/// evaluation point), the rows worth linearising at a point.
pub trait Screening: Nlp {
    /// Inequality rows to linearise at `x`, given all inequality values `c_in` there. The
    /// solver adds the rows that are violated or carry a multiplier.
    fn working_set(&self, x: &[f64], c_in: &[f64]) -> Vec<usize>;
}

/// The exact Lagrangian Hessian, dense.
pub trait LagrangianHessian: Nlp {
    /// `sigma grad^2 f - sum y_eq grad^2 c_eq - sum y_in grad^2 c_in` (`y_in` over all
    /// inequality rows) into `h` (`n x n`); `Ok(false)` where it cannot be formed at this
    /// `x` (the solver keeps its previous model for the step).
    fn lagrangian_hessian(
        &mut self,
        x: &[f64],
        sigma: f64,
        y_eq: &[f64],
        y_in: &[f64],
        h: &mut DMatrix<f64>,
    ) -> Result<bool, SolverError>;
}

/// A sparse constraint Jacobian.
pub trait SparseJacobian: Nlp {
    /// Structural nonzeros `(row, col)` of the constraint Jacobian: rows `0..m_eq` are the
    /// equalities, rows `m_eq..m_eq + m_in` the inequalities. Duplicates are summed.
    fn jacobian_structure(&self) -> Vec<(usize, usize)>;
    /// Jacobian values in the order of [`SparseJacobian::jacobian_structure`].
    fn jacobian_values(&mut self, x: &[f64], values: &mut [f64]) -> Result<(), SolverError>;
}

/// A term `G' W G` of a Lagrangian Hessian that couples many variables through a few
/// directions: the rows of `G` (`k x n`, sparse) and the symmetric `W` (`k x k`). The
/// curvature of final conditions imposed on a quadrature of every node has this form
/// (`G` the quadrature's Jacobian, `W` the conditions' own weighted Hessian).
#[derive(Debug, Clone, PartialEq)]
pub struct LowRankHessian {
    /// The entries of `G` as `(row, column, value)`, rows `0..k` (duplicates summed).
    pub g: Vec<(usize, usize, f64)>,
    /// `W`, `k x k`, symmetric.
    pub w: DMatrix<f64>,
}

/// The Lagrangian Hessian as a sum of small dense element blocks (one per collocation
/// node, say), `H = sum_b E_b H_b E_b' + G' W G`, the last term optional
/// ([`BlockHessian::hessian_low_rank`]).
pub trait BlockHessian: Nlp {
    /// Variable indices of each element block (no index twice in one block).
    fn hessian_blocks(&self) -> Vec<Vec<usize>>;
    /// The element blocks of `sigma grad^2 f - sum y_eq grad^2 c_eq - sum y_in grad^2 c_in`,
    /// each dense and row-major, concatenated in the order of
    /// [`BlockHessian::hessian_blocks`].
    fn hessian_values(
        &mut self,
        x: &[f64],
        sigma: f64,
        y_eq: &[f64],
        y_in: &[f64],
        values: &mut [f64],
    ) -> Result<(), SolverError>;
    /// The part of the same Lagrangian Hessian that the blocks leave out, as a
    /// [`LowRankHessian`] (`None`, the default: the blocks are the whole Hessian). The
    /// condensed QPs of [`crate::SparseSqp`] include it; its whole QPs, which take each
    /// block projected on the positive semidefinite cone, leave it out.
    fn hessian_low_rank(
        &mut self,
        _x: &[f64],
        _sigma: f64,
        _y_eq: &[f64],
        _y_in: &[f64],
    ) -> Result<Option<LowRankHessian>, SolverError> {
        Ok(None)
    }
}
