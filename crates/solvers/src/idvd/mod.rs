//! The IDVD planner for any
//! [`FlatProblem`](flatness_core::problem::FlatProblem): the transcription of the paper's Sections IV-V
//! and Appendix, with no vehicle in it.
//!
//! The decision vector ([`Layout`]) is the model's boundary block (the boundary derivatives
//! its end conditions leave open), unless pinned, and the speed-law parameters. The cost is
//! `t_f = t(1)` ([`Objective::Time`]), the effort `int |u|^2 dt` at a fixed `t_f`, or their
//! weighted sum; the constraints are the model's slacks at the evaluation points (and, in the
//! continuous mode, on moving rows between them) and the speed law's positivity. Every
//! iterate meets the boundary conditions exactly (the model's matching), so only the slacks
//! can be violated.
//!
//! **Starts.** A constant-speed start with zero boundary variables is the paper's guess;
//! for a symmetric maneuver it is a KKT point by symmetry, and the planner then runs seeded
//! symmetry-breaking starts instead ([`starts()`]). Every start gets
//! [`PlanSettings::explore_iterations`] SQP iterations on a 25-point grid; the
//! [`PlanSettings::polish`] most promising continue on that grid to a loose tolerance; the
//! best of them (and every branch within 0.2 % of it, one per coarse KKT point) is then solved
//! on the evaluation points from its coarse solution and quasi-Newton Hessian, and the best
//! converged one is returned with the number of starts and the winner (with no more starts
//! than polished runs, each is explored and polished in one task). Independent starts run on
//! [`PlanSettings::threads`] threads (a worker done polishing starts the fine solves of the
//! runs polished so far, and in the paper's setting checks them on the dense grid); the
//! result does not depend on the thread count. The SQP works on variables scaled by the
//! model's [`Hints`](flatness_core::problem::Hints).
//!
//! **Feasibility.** [`Feasibility::Points`] is the paper's setting: the slacks are imposed at
//! the evaluation points only, and the continuous trajectory may violate them between.
//! [`Feasibility::Continuous`] finds the continuous minima of every slack series on a dense
//! grid, refined by Brent's method, and gives each near-active one a moving row
//! ([`MovingRow`]): the smallest slack of that series within one grid spacing, re-located at
//! every evaluation, with the partial gradient at the minimiser (envelope theorem). Exchange
//! rounds check the dense grid at the winner of the fine solve, add rows (or fixed points) and
//! re-solve from it, until it is within the bounds to 1e-7.
//!
//! ```
//! use flatness_core::problem::{FlatProblem, Hints};
//! use flatness_core::{CoreError, Scalar, SpeedProfile};
//! use solvers::idvd::{plan, PlanSettings};
//!
//! /// A unit mass on a line from x = 0 to x = 1, at rest at both ends, |u| <= 1, along the
//! /// cubic x = 3 tau^2 - 2 tau^3 (which meets the ends for every speed law: no boundary
//! /// block). The planner chooses the speed law.
//! struct Line;
//!
//! impl FlatProblem for Line {
//!     type Curves<T: Scalar> = ();
//!     type Point = ();
//!     fn boundary_len(&self) -> usize { 0 }
//!     fn curves<T: Scalar>(&self, _b: &[T], _law: &SpeedProfile<T>) -> Result<(), CoreError> { Ok(()) }
//!     fn point(&self, _tau: f64) {}
//!     fn n_series(&self) -> usize { 2 }
//!     fn n_control_series(&self) -> usize { 2 }
//!     fn slacks<T: Scalar>(&self, c: &(), p: &(), tau: f64, lam: [T; 4], out: &mut [T]) -> Result<(), CoreError> {
//!         let mut u = [T::zero()];
//!         self.controls(c, p, tau, lam, &mut u)?;
//!         out[0] = T::one() - u[0];
//!         out[1] = T::one() + u[0];
//!         Ok(())
//!     }
//!     fn n_controls(&self) -> usize { 1 }
//!     fn controls<T: Scalar>(&self, _c: &(), _p: &(), tau: f64, lam: [T; 4], out: &mut [T]) -> Result<(), CoreError> {
//!         // u = x_tt = lambda^2 x'' + lambda lambda' x' (Eq. 21 corrected)
//!         let (x1, x2) = (6.0 * tau - 6.0 * tau * tau, 6.0 - 12.0 * tau);
//!         out[0] = lam[0] * lam[0] * T::cst(x2) + lam[0] * lam[1] * T::cst(x1);
//!         Ok(())
//!     }
//!     fn hints(&self) -> Hints {
//!         Hints { speed: 0.5, speed_scale: 0.5, boundary_scale: vec![], start_amplitude: vec![],
//!                 symmetric_start: false, dense_intervals: 100 }
//!     }
//! }
//!
//! let p = plan(&Line, &PlanSettings { points: 50, ..PlanSettings::default() }).unwrap();
//! assert!(p.status.is_converged());
//! // no faster than the bang-bang 2 s, and the bound holds everywhere
//! assert!(p.tf > 2.0 && p.tf < 2.6, "{}", p.tf);
//! assert!(p.dense_violation <= 1e-7);
//! ```
mod dense;
mod extremum;
mod layout;
mod nlp;
mod parallel;
mod planner;
mod starts;
mod team;

pub use nlp::Derivatives;
pub use planner::{plan, plan_with_jacobian};
// The planner's NLP and its parts: public for models that write their own Jacobian (the
// attitude crate's tangent Jacobian) and for the benches; not a stable API.
#[doc(hidden)]
pub use layout::Layout;
#[doc(hidden)]
pub use nlp::{Duals, HandWritten, IdvdNlp, MovingRow, LAMBDA_MARGIN, MAX_FREE};
#[doc(hidden)]
pub use starts::starts;

use crate::{SqpSettings, SqpStatus};
use flatness_core::{CoreError, SpeedLawKind};
use serde::{Deserialize, Serialize};

/// Why a plan could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// The settings are inconsistent (the message names the field).
    #[error("planner settings: {0}")]
    Settings(String),
    /// The model could not build or evaluate its curves.
    #[error(transparent)]
    Model(#[from] CoreError),
    /// No start produced a result.
    #[error("no start produced a result")]
    NoStart,
}

/// What the planner minimises.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Objective {
    /// The final time `t_f` (the paper's problem).
    Time,
    /// The effort `int_0^tf |u|^2 dt` at the fixed final time `tf`.
    Effort {
        /// The final time, s.
        tf: f64,
    },
    /// `t_f + effort_weight int_0^tf |u|^2 dt`.
    TimeAndEffort {
        /// The weight of the effort.
        effort_weight: f64,
    },
}

/// Where the slacks must hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Feasibility {
    /// At the evaluation points only (the paper's setting).
    Points,
    /// Everywhere, to 1e-7 on a dense grid refined at its extrema.
    Continuous,
}

/// QP engine of the SQP subproblems.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum QpBackend {
    /// Dense dual active set (Goldfarb-Idnani); the default, chosen by measurement.
    GoldfarbIdnani,
    /// Clarabel's interior point.
    Clarabel,
}

/// Window of the planner's non-monotone line search (`SqpSettings::nonmonotone`): the
/// polish compares the l1 merit of a step with the worst of the last 8 iterates, so that
/// steps along the bound that shift the active points between neighbours are not cut to a
/// tenth.
pub const NONMONOTONE_WINDOW: usize = 8;

/// Planner settings (the model's own choices, a Bezier order say, are the model's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanSettings {
    /// Number of evaluation points `tau = linspace(0, 1, points)`, at least 2.
    pub points: usize,
    /// Speed law.
    pub speed_law: SpeedLawKind,
    /// Where the slacks must hold.
    pub feasibility: Feasibility,
    /// What is minimised.
    pub objective: Objective,
    /// Number of generated starts (at least 1).
    pub starts: usize,
    /// Seed of the symmetry-breaking starts.
    pub seed: u64,
    /// Pinned entries of the boundary block, `(index, value)`.
    pub pins: Vec<(usize, f64)>,
    /// Dense-grid factor of the continuous check: `factor` grid intervals per evaluation
    /// interval, and never fewer than 240 in all (nor the model's `dense_intervals`).
    pub dense_factor: usize,
    /// SQP settings.
    pub sqp: SqpSettings,
    /// QP engine.
    pub qp: QpBackend,
    /// Exact Lagrangian Hessians (second-order duals) instead of BFGS when polishing.
    pub exact_hessian: bool,
    /// SQP iterations every start gets before the most promising are continued
    /// (0: every start runs to convergence).
    pub explore_iterations: usize,
    /// Number of explored starts continued to convergence.
    pub polish: usize,
    /// Also start from the constant-speed guess when it is a symmetric KKT point.
    pub paper_guess: bool,
    /// Extra starting points (full decision vectors in the user's speed law, e.g. a solution
    /// at fewer points), tried before the generated ones.
    pub warm_starts: Vec<Vec<f64>>,
    /// Threads the independent starts run on (0: the machine's available parallelism): the
    /// calling thread and `threads - 1` persistent helpers, which spin for up to 2 ms after a
    /// solve before they sleep (so that the next solve finds them awake). The result does
    /// not depend on it: every start is solved the same way.
    pub threads: usize,
}

impl Default for PlanSettings {
    fn default() -> Self {
        Self {
            points: 100,
            speed_law: SpeedLawKind::Eq20,
            feasibility: Feasibility::Continuous,
            objective: Objective::Time,
            starts: 4,
            seed: 1,
            pins: vec![],
            dense_factor: 10,
            sqp: SqpSettings {
                nonmonotone: NONMONOTONE_WINDOW,
                ..SqpSettings::default().max_iter(300).tol(1e-9)
            },
            qp: QpBackend::GoldfarbIdnani,
            exact_hessian: false,
            explore_iterations: 10,
            polish: 4,
            paper_guess: false,
            warm_starts: vec![],
            threads: 0,
        }
    }
}

/// The planner's result: the best decision vector found and how it was found.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Status of the winning SQP run.
    pub status: SqpStatus,
    /// Final time `t_f`.
    pub tf: f64,
    /// The objective at the solution (`t_f` for [`Objective::Time`]).
    pub objective: f64,
    /// Full decision vector `[boundary block, speed-law parameters]` in the user's law.
    pub decision: Vec<f64>,
    /// The same in the optimiser's law (what the model's curves are built from).
    pub full: Vec<f64>,
    /// The decision layout.
    pub layout: Layout,
    /// Evaluation points of the final solve (the continuous mode adds the maximisers of its
    /// moving rows).
    pub taus: Vec<f64>,
    /// SQP iterations summed over all starts and rounds.
    pub iterations: usize,
    /// Starts run (for a Bernstein or B-spline law, with those of the quadratic plan it
    /// starts from).
    pub starts: usize,
    /// Index of the winning start (warm starts first, then the generated ones in the order of
    /// [`starts()`]; for a Bernstein or B-spline law, among the starts of its own run, whose
    /// first is the embedded quadratic plan).
    pub best_start: usize,
    /// Exchange rounds of the continuous mode (0 in points mode).
    pub refinements: usize,
    /// Largest `|u_i|` at the evaluation points, per control.
    pub max_abs_controls_nodes: Vec<f64>,
    /// Largest `|u_i|` on the dense grid refined at the maxima of the violation.
    pub max_abs_controls_dense: Vec<f64>,
    /// Largest violation of any series on the dense grid, refined (0 when within).
    pub dense_violation: f64,
}

impl Plan {
    /// The speed-law parameters in the user's law.
    pub fn speed_params(&self) -> &[f64] {
        &self.decision[self.layout.boundary_len()..]
    }

    /// The boundary block.
    pub fn boundary(&self) -> &[f64] {
        &self.full[..self.layout.boundary_len()]
    }

    /// The speed law, ready to evaluate.
    pub fn law(&self) -> flatness_core::SpeedProfile<f64> {
        self.layout
            .law()
            .profile(self.layout.law_params(&self.full))
    }
}
