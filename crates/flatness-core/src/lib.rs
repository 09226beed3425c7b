//! # flatness-core
//!
//! The vehicle-agnostic half of *Inverse Dynamics in the Virtual Domain* (IDVD,
//! Boyarko, Romano & Yakimenko, JGCD 2011). A differentially flat system is planned by
//!
//! 1. a **flat output** `y(tau)`, a curve in the virtual argument `tau in [0, 1]`
//!    built to meet the boundary conditions exactly ([`FlatOutput`]);
//! 2. a **speed law** `lambda(tau) = dtau/dt > 0` that maps it to time ([`SpeedLaw`],
//!    Eq. 19), with `t_f = t(1)` the cost of a minimum-time problem;
//! 3. the **virtual-to-time map** of derivatives ([`time_map`], Eqs. 21 and 32 corrected);
//! 4. **inverse dynamics** from the time derivatives of the output to states and controls
//!    ([`InverseDynamics`]).
//!
//! Every numeric routine is generic over [`Scalar`] (`f64` or any `num-dual` number), so
//! the same code gives values and exact derivatives.
//!
//! ```
//! use flatness_core::{SpeedLaw, speed_law::Eq36};
//! // lambda(tau) = 0.5 + 0.2 tau - 0.1 tau^2, strictly positive on [0, 1]
//! let p = [0.5, 0.2, -0.1];
//! Eq36.check(&p).unwrap();
//! let tf = Eq36.final_time(&p);
//! // compare with a numerical quadrature of 1/lambda
//! let q = flatness_core::quadrature::integrate(|s| 1.0 / (0.5 + 0.2 * s - 0.1 * s * s), 0.0, 1.0, 1e-13).unwrap();
//! assert!((tf - q).abs() < 1e-12);
//! ```

#![warn(missing_docs)]
pub mod error;
pub mod flat_output;
pub mod integrate;
pub mod inverse_dynamics;
pub mod jet;
pub mod problem;
pub mod quadrature;
pub mod rng;
pub mod scalar;
pub mod series;
pub mod special;
pub mod speed_law;
pub mod speed_profile;
pub mod time_map;
pub mod trajectory;

pub use error::CoreError;
pub use flat_output::FlatOutput;
pub use inverse_dynamics::{Components, InverseDynamics};
pub use jet::{pair, FlatValue, Jet, Pair, MAX_JET_ORDER};
pub use problem::{FlatProblem, Hints, SlackJacobian};
pub use scalar::Scalar;
pub use speed_law::{Quadratic, SpeedLaw, SpeedLawKind};
pub use speed_profile::SpeedProfile;
pub use trajectory::Trajectory;
