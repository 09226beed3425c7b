//! The model side of an IDVD planning problem: what a vehicle tells the planner
//! (`solvers::idvd`), which knows no vehicle.
//!
//! A [`FlatProblem`] builds its flat output(s) from a *boundary block* of free variables
//! (the boundary derivatives its end conditions leave open: angular accelerations and jerks
//! of a slew, accelerations of a translation) and one speed law `lambda(tau)` (a
//! [`SpeedProfile`]: a quadratic, a Bernstein polynomial or a B-spline) that every output
//! shares, so that all of them reach the end together at `t_f = int_0^1 dtau / lambda`. At any `tau` it gives the
//! *slacks* of its constraint series (control bounds, path constraints), nonnegative where
//! the constraint holds, and its controls. Everything is generic over [`Scalar`]: the
//! planner differentiates the same code with dual numbers. A model may add a hand-written
//! Jacobian ([`SlackJacobian`]) where speed matters.
//!
//! ```
//! use flatness_core::problem::{FlatProblem, Hints};
//! use flatness_core::{CoreError, Quadratic, Scalar, SpeedProfile};
//!
//! /// A unit mass on a line from x = 0 to x = 1, at rest at both ends, |u| <= 1: the
//! /// cubic that meets position and velocity (no free boundary variables).
//! struct Line;
//!
//! impl FlatProblem for Line {
//!     type Curves<T: Scalar> = (); // the curve is fixed
//!     type Point = ();
//!     fn boundary_len(&self) -> usize { 0 }
//!     fn curves<T: Scalar>(&self, _b: &[T], _law: &SpeedProfile<T>) -> Result<(), CoreError> {
//!         Ok(())
//!     }
//!     fn point(&self, _tau: f64) {}
//!     fn n_series(&self) -> usize { 2 }
//!     fn n_control_series(&self) -> usize { 2 }
//!     fn slacks<T: Scalar>(&self, c: &(), _p: &(), tau: f64, lam: [T; 4], out: &mut [T]) -> Result<(), CoreError> {
//!         let mut u = [T::zero()];
//!         self.controls(c, &(), tau, lam, &mut u)?;
//!         out[0] = T::one() - u[0];
//!         out[1] = T::one() + u[0];
//!         Ok(())
//!     }
//!     fn n_controls(&self) -> usize { 1 }
//!     fn controls<T: Scalar>(&self, _c: &(), _p: &(), tau: f64, lam: [T; 4], out: &mut [T]) -> Result<(), CoreError> {
//!         // x = 3 tau^2 - 2 tau^3: x'' = 6 - 12 tau, u = x_tt = lambda^2 x'' + lambda lambda' x'
//!         let (x1, x2) = (6.0 * tau - 6.0 * tau * tau, 6.0 - 12.0 * tau);
//!         out[0] = lam[0] * lam[0] * T::cst(x2) + lam[0] * lam[1] * T::cst(x1);
//!         Ok(())
//!     }
//!     fn hints(&self) -> Hints {
//!         Hints { speed: 0.5, speed_scale: 0.5, boundary_scale: vec![], start_amplitude: vec![], symmetric_start: false, dense_intervals: 100 }
//!     }
//! }
//!
//! let law = SpeedProfile::from(Quadratic { c0: 0.5, c1: 0.0, c2: 0.0 }); // t_f = 2
//! let c = Line.curves::<f64>(&[], &law).unwrap();
//! let mut s = [0.0; 2];
//! Line.slacks(&c, &(), 0.0, law.jet(0.0), &mut s).unwrap();
//! assert!((s[0] - (1.0 - 1.5)).abs() < 1e-15); // u(0) = 6 / 4: the bound is violated
//! ```
use crate::rng::SplitMix64;
use crate::{CoreError, Quadratic, Scalar, SpeedProfile};
use nalgebra::{Const, U1};
use num_dual::{Derivative, DualSVec64};

/// Scaling and starting-point hints of a [`FlatProblem`].
#[derive(Debug, Clone, PartialEq)]
pub struct Hints {
    /// `lambda` of the constant-speed start (the paper's `1 / (2 phi)` for a slew by
    /// `phi`: the planner then scales the speed so that the largest control meets its bound).
    pub speed: f64,
    /// Typical magnitude of the speed-law parameters (their unit in the optimiser).
    pub speed_scale: f64,
    /// Typical magnitude of each boundary variable (its unit in the optimiser).
    pub boundary_scale: Vec<f64>,
    /// Half-width of the uniform random value of each boundary variable in the seeded
    /// symmetry-breaking starts.
    pub start_amplitude: Vec<f64>,
    /// Whether the constant-speed start with zero boundary variables is a KKT point by
    /// symmetry (a rest-to-rest eigenaxis slew: an exact-derivative solver stays on it);
    /// the planner then leaves it out of the starts unless asked for it.
    pub symmetric_start: bool,
    /// Fewest intervals of the dense grid on which the planner checks the continuous
    /// slacks (refined at their maxima): enough to separate the model's extrema in `tau`
    /// (`20 n` for a Bezier curve of order `n`, say).
    pub dense_intervals: usize,
}

/// A flat planning problem: flat outputs built from a boundary block and a shared speed
/// law, and the constraint series they must satisfy. See the [module docs](self).
///
/// Slacks are normalised (a control bound `u <= u_max` as `(u_max - u) / u_max`, say) so
/// that the planner's tolerances mean the same for every series; the first
/// [`n_control_series`](FlatProblem::n_control_series) of them bound controls (the
/// planner's starts scale the speed with them: a control grows like `lambda^2`), the rest
/// are path constraints (a keep-out sphere, say).
pub trait FlatProblem: Sync {
    /// The flat output(s) of one decision vector over the scalar `T`, ready to evaluate.
    type Curves<T: Scalar>;
    /// What the model precomputes for one evaluation point `tau` (a Bernstein basis, say),
    /// shared by every decision vector.
    type Point: Send + Sync;

    /// Length of the boundary block.
    fn boundary_len(&self) -> usize;
    /// The curves of the boundary block `boundary` under the speed law `law`, meeting the
    /// end conditions exactly. `t_f = law.time(1)`: end conditions may depend on it (a
    /// target that moves).
    fn curves<T: Scalar>(
        &self,
        boundary: &[T],
        law: &SpeedProfile<T>,
    ) -> Result<Self::Curves<T>, CoreError>;
    /// The precomputation of the evaluation point `tau`.
    fn point(&self, tau: f64) -> Self::Point;
    /// Number of constraint series.
    fn n_series(&self) -> usize;
    /// How many of the series (the first ones) bound controls.
    fn n_control_series(&self) -> usize;
    /// The slacks of every series at `tau` (with its `point`), given the law's jet
    /// `lam = [lambda, lambda', lambda'', lambda''']` there; `out` has [`n_series`](Self::n_series)
    /// entries. An error where the model is singular.
    fn slacks<T: Scalar>(
        &self,
        curves: &Self::Curves<T>,
        point: &Self::Point,
        tau: f64,
        lam: [T; 4],
        out: &mut [T],
    ) -> Result<(), CoreError>;
    /// Number of controls.
    fn n_controls(&self) -> usize;
    /// The controls at `tau` (reports, and the effort objective `int |u|^2 dt`).
    fn controls<T: Scalar>(
        &self,
        curves: &Self::Curves<T>,
        point: &Self::Point,
        tau: f64,
        lam: [T; 4],
        out: &mut [T],
    ) -> Result<(), CoreError>;
    /// [`slacks`](Self::slacks) and [`controls`](Self::controls) at one point together
    /// (the planner's dense checks need both; a model whose slacks are made of its controls
    /// may compute them once).
    fn slacks_and_controls<T: Scalar>(
        &self,
        curves: &Self::Curves<T>,
        point: &Self::Point,
        tau: f64,
        lam: [T; 4],
        slacks: &mut [T],
        controls: &mut [T],
    ) -> Result<(), CoreError> {
        self.slacks(curves, point, tau, lam, slacks)?;
        self.controls(curves, point, tau, lam, controls)
    }
    /// Scaling and starting-point hints.
    fn hints(&self) -> Hints;
    /// The boundary variables of a seeded symmetry-breaking start: `out[i]` for every `i`
    /// with `free[i]`, drawn from `rng` in index order (others left as they are). By
    /// default uniform within [`Hints::start_amplitude`].
    fn random_boundary(&self, rng: &mut SplitMix64, free: &[bool], out: &mut [f64]) {
        let amp = self.hints().start_amplitude;
        for (i, o) in out.iter_mut().enumerate() {
            if free[i] {
                *o = amp[i] * rng.symmetric();
            }
        }
    }
}

/// A hand-written first derivative of the slacks, for models whose curves are expensive to
/// carry through dual numbers (the attitude planner's reverse-mode tangents). Without it the
/// planner differentiates [`FlatProblem::slacks`] with forward-mode duals.
///
/// Derivatives are with respect to the *effective variables*: the entries `free` of the
/// boundary block (in that order), then the speed law's `c0, c1, c2`; `N` is at least
/// `free.len() + 3` (the planner picks it from a few sizes; entries beyond are left zero).
pub trait SlackJacobian: FlatProblem {
    /// What one decision vector's derivatives need (curves with their tangents).
    type Tangent<const N: usize>;
    /// Prepare the derivatives at one decision vector.
    fn tangent<const N: usize>(
        &self,
        boundary: &[f64],
        free: &[usize],
        law: &Quadratic<f64>,
    ) -> Result<Self::Tangent<N>, CoreError>;
    /// `out[s]` = the derivatives of the slack of series `s` at `tau`, for every `s` with
    /// `series[s]` set (the others may be left as they are).
    fn slack_derivatives<const N: usize>(
        &self,
        tangent: &mut Self::Tangent<N>,
        point: &Self::Point,
        tau: f64,
        series: &[bool],
        out: &mut [[f64; N]],
    );
}

/// The boundary block and speed law of one decision vector with duals over the effective
/// variables of [`SlackJacobian`]: component `e` seeds the boundary entry `free[e]`, then
/// components `free.len() ..= free.len() + 2` seed the law's `c0, c1, c2` (`N` is at least
/// `free.len() + 3`).
#[allow(clippy::type_complexity)]
pub fn effective_duals<const N: usize>(
    boundary: &[f64],
    free: &[usize],
    law: &Quadratic<f64>,
) -> (Vec<DualSVec64<N>>, Quadratic<DualSVec64<N>>) {
    let seed = |v: f64, i: usize| {
        DualSVec64::<N>::new(v, Derivative::derivative_generic(Const::<N>, U1, i))
    };
    let mut b: Vec<DualSVec64<N>> = boundary.iter().map(|&v| DualSVec64::from(v)).collect();
    for (e, &i) in free.iter().enumerate() {
        b[i] = seed(boundary[i], e);
    }
    let nf = free.len();
    let q = Quadratic {
        c0: seed(law.c0, nf),
        c1: seed(law.c1, nf + 1),
        c2: seed(law.c2, nf + 2),
    };
    (b, q)
}
