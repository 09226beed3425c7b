//! Dense convex quadratic programs and the interface of their solvers.
use crate::SolverError;
use nalgebra::{DMatrix, DVector};

/// `min 1/2 x' G x + c' x` subject to `A_eq x = b_eq`, `A_in x >= b_in`.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseQp {
    /// Hessian (symmetric positive definite for the active-set method).
    pub g: DMatrix<f64>,
    /// Linear term.
    pub c: DVector<f64>,
    /// Equality rows.
    pub a_eq: DMatrix<f64>,
    /// Equality right-hand side.
    pub b_eq: DVector<f64>,
    /// Inequality rows.
    pub a_in: DMatrix<f64>,
    /// Inequality right-hand side.
    pub b_in: DVector<f64>,
}

impl DenseQp {
    /// Number of variables.
    pub fn n(&self) -> usize {
        self.c.len()
    }

    /// Check that the blocks have consistent sizes.
    pub fn check(&self) -> Result<(), SolverError> {
        let n = self.n();
        let ok = self.g.nrows() == n
            && self.g.ncols() == n
            && self.a_eq.ncols() == n
            && self.a_in.ncols() == n
            && self.a_eq.nrows() == self.b_eq.len()
            && self.a_in.nrows() == self.b_in.len();
        if ok {
            Ok(())
        } else {
            Err(SolverError::Dimension(format!(
                "n = {n}, G {}x{}, A_eq {}x{} (b {}), A_in {}x{} (b {})",
                self.g.nrows(),
                self.g.ncols(),
                self.a_eq.nrows(),
                self.a_eq.ncols(),
                self.b_eq.len(),
                self.a_in.nrows(),
                self.a_in.ncols(),
                self.b_in.len()
            )))
        }
    }
}

/// Primal solution and multipliers: `G x + c = A_eq' y_eq + A_in' y_in`, `y_in >= 0`.
#[derive(Debug, Clone, PartialEq)]
pub struct QpSolution {
    /// Minimiser.
    pub x: DVector<f64>,
    /// Equality multipliers.
    pub y_eq: DVector<f64>,
    /// Inequality multipliers (zero for inactive rows).
    pub y_in: DVector<f64>,
    /// Objective value.
    pub objective: f64,
    /// Iterations of the QP method.
    pub iterations: usize,
}

/// A convex QP solver.
pub trait QpSolver {
    /// Short name for logs and benchmarks.
    fn name(&self) -> &'static str;
    /// Solve `qp`; an infeasible QP is [`SolverError::QpInfeasible`].
    fn solve(&mut self, qp: &DenseQp) -> Result<QpSolution, SolverError>;
    /// Solve `qp` given inequality rows that are likely active at its solution (e.g. those
    /// of the previous SQP iteration's QP). The hint only guides the method: the solution
    /// is that of [`QpSolver::solve`] (the default ignores it).
    fn solve_hinted(&mut self, qp: &DenseQp, _likely: &[bool]) -> Result<QpSolution, SolverError> {
        self.solve(qp)
    }
}
