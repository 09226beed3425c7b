//! A problem as the dense [`Sqp`](crate::Sqp) uses it: the capabilities it needs
//! ([`Gradient`], [`Jacobian`]) and the optional ones the caller declares, each checked at
//! compile time by its trait bound.
use crate::nlp::{Gradient, Jacobian, LagrangianHessian, Screening};
use crate::SolverError;
use nalgebra::DMatrix;

type WorkingSet<P> = fn(&P, &[f64], &[f64]) -> Vec<usize>;
type Hessian<P> =
    fn(&mut P, &[f64], f64, &[f64], &[f64], &mut DMatrix<f64>) -> Result<bool, SolverError>;

/// `prob` with the optional capabilities the SQP should use.
///
/// ```
/// # use nalgebra::DMatrix;
/// # use solvers::{Gradient, Jacobian, LagrangianHessian, Nlp, NlpDims, SolverError};
/// use solvers::{Sqp, SqpProblem, SqpSettings};
/// # struct P;
/// # impl Nlp for P {
/// #     fn dims(&self) -> NlpDims { NlpDims { n: 1, m_eq: 0, m_in: 0 } }
/// #     fn bounds(&self) -> (Vec<f64>, Vec<f64>) { (vec![f64::NEG_INFINITY], vec![f64::INFINITY]) }
/// #     fn eval(&mut self, x: &[f64], _: &mut [f64], _: &mut [f64]) -> Result<f64, SolverError> { Ok((x[0] - 3.0).powi(2)) }
/// # }
/// # impl Gradient for P {
/// #     fn gradient(&mut self, x: &[f64], g: &mut [f64]) -> Result<(), SolverError> { g[0] = 2.0 * (x[0] - 3.0); Ok(()) }
/// # }
/// # impl Jacobian for P {
/// #     fn jacobian(&mut self, _: &[f64], _: &[usize], _: &mut DMatrix<f64>, _: &mut DMatrix<f64>) -> Result<(), SolverError> { Ok(()) }
/// # }
/// impl LagrangianHessian for P {
///     fn lagrangian_hessian(&mut self, _: &[f64], sigma: f64, _: &[f64], _: &[f64], h: &mut DMatrix<f64>) -> Result<bool, SolverError> {
///         h[(0, 0)] = 2.0 * sigma;
///         Ok(true)
///     }
/// }
/// let mut p = P;
/// let r = Sqp::new(SqpSettings::default()).solve_with(SqpProblem::new(&mut p).exact_hessian(), &[0.0], None);
/// assert!(r.status.is_converged() && (r.x[0] - 3.0).abs() < 1e-10);
/// ```
pub struct SqpProblem<'a, P> {
    prob: &'a mut P,
    working_set: Option<WorkingSet<P>>,
    hessian: Option<Hessian<P>>,
}

impl<'a, P: Gradient + Jacobian> SqpProblem<'a, P> {
    /// The problem with no optional capability: every inequality row is linearised, and
    /// the QP Hessian is Powell-damped BFGS.
    pub fn new(prob: &'a mut P) -> Self {
        Self {
            prob,
            working_set: None,
            hessian: None,
        }
    }

    /// Linearise the rows of [`Screening::working_set`] (plus violated rows and rows with
    /// multipliers) instead of all.
    pub fn screened(mut self) -> Self
    where
        P: Screening,
    {
        self.working_set = Some(<P as Screening>::working_set);
        self
    }

    /// Use [`LagrangianHessian::lagrangian_hessian`] (made positive definite) as the QP
    /// Hessian instead of BFGS.
    pub fn exact_hessian(mut self) -> Self
    where
        P: LagrangianHessian,
    {
        self.hessian = Some(<P as LagrangianHessian>::lagrangian_hessian);
        self
    }

    /// The problem.
    pub(crate) fn inner(&mut self) -> &mut P {
        self.prob
    }

    /// Whether the Hessian is exact.
    pub(crate) fn has_exact_hessian(&self) -> bool {
        self.hessian.is_some()
    }

    /// The inequality rows to linearise at `x` (all without screening).
    pub(crate) fn working_set(&self, x: &[f64], c_in: &[f64]) -> Vec<usize> {
        match self.working_set {
            Some(f) => f(self.prob, x, c_in),
            None => (0..c_in.len()).collect(),
        }
    }

    /// The exact Lagrangian Hessian into `h`; `Ok(false)` without one (or where the problem
    /// cannot form it).
    pub(crate) fn lagrangian_hessian(
        &mut self,
        x: &[f64],
        y_eq: &[f64],
        y_in: &[f64],
        h: &mut DMatrix<f64>,
    ) -> Result<bool, SolverError> {
        match self.hessian {
            Some(f) => f(self.prob, x, 1.0, y_eq, y_in, h),
            None => Ok(false),
        }
    }
}

impl<'a, P: Gradient + Jacobian> From<&'a mut P> for SqpProblem<'a, P> {
    fn from(prob: &'a mut P) -> Self {
        Self::new(prob)
    }
}
