//! # solvers
//!
//! Constrained nonlinear programming that knows no physics: the problem as one small trait
//! per capability ([`Nlp`]: sizes, bounds, values; [`Gradient`], [`Jacobian`],
//! [`Screening`], [`LagrangianHessian`], [`SparseJacobian`], [`BlockHessian`]), a
//! line-search [`Sqp`] method with damped BFGS and an l1 merit function, and two QP
//! backends behind [`QpSolver`]: the dense dual active-set method of Goldfarb & Idnani
//! and Clarabel's interior point. For large sparse problems: [`SparseSqp`] on Clarabel's
//! sparse QPs (sparse Jacobian, element-block Lagrangian Hessian); and the
//! direct transcription of an [`OptimalControlProblem`] by the Gauss pseudospectral method
//! ([`Pseudospectral`], with a Radau variant) built on them.
//!
//! ```
//! use nalgebra::DMatrix;
//! use solvers::{Gradient, Jacobian, Nlp, NlpDims, Sqp, SqpSettings, SolverError};
//!
//! /// min (x0 - 1)^2 + (x1 - 2)^2  s.t.  x0 + x1 <= 2
//! struct P;
//! impl Nlp for P {
//!     fn dims(&self) -> NlpDims { NlpDims { n: 2, m_eq: 0, m_in: 1 } }
//!     fn bounds(&self) -> (Vec<f64>, Vec<f64>) { (vec![f64::NEG_INFINITY; 2], vec![f64::INFINITY; 2]) }
//!     fn eval(&mut self, x: &[f64], _: &mut [f64], c: &mut [f64]) -> Result<f64, SolverError> {
//!         c[0] = 2.0 - x[0] - x[1];
//!         Ok((x[0] - 1.0).powi(2) + (x[1] - 2.0).powi(2))
//!     }
//! }
//! impl Gradient for P {
//!     fn gradient(&mut self, x: &[f64], g: &mut [f64]) -> Result<(), SolverError> {
//!         g[0] = 2.0 * (x[0] - 1.0);
//!         g[1] = 2.0 * (x[1] - 2.0);
//!         Ok(())
//!     }
//! }
//! impl Jacobian for P {
//!     fn jacobian(&mut self, _: &[f64], rows: &[usize], _: &mut DMatrix<f64>, j: &mut DMatrix<f64>) -> Result<(), SolverError> {
//!         for (i, _) in rows.iter().enumerate() { j[(i, 0)] = -1.0; j[(i, 1)] = -1.0; }
//!         Ok(())
//!     }
//! }
//! let r = Sqp::new(SqpSettings::default()).solve(&mut P, &[0.0, 0.0]);
//! assert!(r.status.is_converged());
//! assert!((r.x[0] - 0.5).abs() < 1e-8 && (r.x[1] - 1.5).abs() < 1e-8);
//! ```

#![warn(missing_docs)]

/// Builder-style setters of a settings struct, one per field: `fn field(self, v) -> Self`
/// with the field's own documentation.
macro_rules! setters {
    ($($(#[$doc:meta])* $field:ident: $ty:ty;)*) => {
        $(
            $(#[$doc])*
            pub fn $field(mut self, v: $ty) -> Self {
                self.$field = v;
                self
            }
        )*
    };
}
pub mod argmin_sqp;
mod clarabel_qp;
pub mod collocation;
mod condensed;
mod error;
mod goldfarb_idnani;
pub mod idvd;
mod line_search;
mod multipliers;
mod nlp;
mod ocp;
mod penalty;
mod pseudospectral;
mod qp;
mod scaled;
mod scaled_ocp;
mod sparse;
mod sparse_sqp;
mod sqp;
mod sqp_problem;

pub use clarabel_qp::ClarabelQp;
pub use condensed::{CondensedQp, Condensing};
pub use error::SolverError;
pub use goldfarb_idnani::GoldfarbIdnani;
pub use nlp::{
    BlockHessian, Gradient, Jacobian, LagrangianHessian, LowRankHessian, Nlp, NlpDims, Screening,
    SparseJacobian,
};
pub use ocp::OptimalControlProblem;
pub use penalty::PenaltyRule;
pub use pseudospectral::{
    Collocation, MultiplierGuess, NodeTrajectory, Pseudospectral, PseudospectralNlp,
    PseudospectralSolution, MAX_NODE_DIM,
};
pub use qp::{DenseQp, QpSolution, QpSolver};
pub use scaled::Scaled;
pub use scaled_ocp::{OcpScaling, ScaledOcp};
pub use sparse_sqp::{SparseSqp, SparseSqpSettings, SparseSqpState};
pub use sqp::{Iteration, KktResiduals, Sqp, SqpResult, SqpSettings, SqpState, SqpStatus};
pub use sqp_problem::SqpProblem;
