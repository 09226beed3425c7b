//! # attitude
//!
//! The attitude implementation of IDVD (Boyarko, Romano & Yakimenko, JGCD 2011):
//!
//! * [`Quat`]: quaternions in the paper's convention (scalar last, Hamilton product, Eq. 3);
//! * [`exp_log`]: the half-angle exp/log maps of Eq. 9, exact to third order at zero;
//! * [`bernstein`]: the cumulative Bernstein basis (Eq. 8 corrected);
//! * [`QuatBezier`]: the quaternion Bezier curve of Eq. 7 of any order with hand-derived
//!   `q'`, `q''`, `q'''` (checked against num-dual in the tests);
//! * [`boundary`]: boundary matching for any odd order (Eqs. 24-31 and Section IV.E);
//! * [`RigidBody`]: inverse dynamics (Eqs. 22-23 corrected) and Euler's equations;
//! * [`curve_tangent`]: reverse-mode derivatives of the curve's jet and the torque's
//!   linearisation, for the hand-written Jacobians of models built on the curve;
//! * [`eigenaxis`]: the bang-bang eigenaxis baseline.
//!
//! ```
//! use attitude::{boundary::{match_boundary, BoundaryCondition}, Quat, RigidBody};
//! use flatness_core::{speed_law::Eq36, time_map::virtual_to_time, InverseDynamics, SpeedLaw};
//!
//! // 180 deg about z, rest to rest, order 5, lambda(tau) = 0.3 + 0.2 tau - 0.2 tau^2
//! let p = [0.3f64, 0.2, -0.2];
//! let rest = vec![[0.0; 3], [0.0; 3]];
//! let start = BoundaryCondition { q: Quat::identity(), rates: rest.clone() };
//! let end = BoundaryCondition { q: Quat::new(0.0, 0.0, 1.0, 0.0), rates: rest };
//! let curve = match_boundary(5, &start, &end, &Eq36.taylor(&p, 0.0, 2), &Eq36.taylor(&p, 1.0, 2)).unwrap();
//! assert!((curve.value(1.0).z - 1.0).abs() < 1e-12);
//!
//! // torque at mid-slew from inverse dynamics
//! let body = RigidBody::principal([1.0, 1.0, 1.0]).unwrap();
//! let y = virtual_to_time(&curve.jet(0.5, 2), Eq36.lambda(&p, 0.5));
//! let (_state, torque) = body.inverse_dynamics(&y).unwrap();
//! assert!(torque.iter().all(|t| t.is_finite()));
//! println!("t_f = {:.4} s", Eq36.final_time(&p));
//! ```

#![warn(missing_docs)]
// Per-axis loops `for i in 0..3` over several arrays read like the equations.
#![allow(clippy::needless_range_loop)]

pub mod bernstein;
pub mod bezier;
pub mod boundary;
pub mod closed_loop;
pub mod curve_tangent;
pub mod eigenaxis;
pub mod error;
pub mod exp_log;
pub mod prepared;
pub mod quaternion;
pub mod rigid_body;
pub mod slew;
pub mod time_optimal;

pub use bezier::QuatBezier;
pub use eigenaxis::EigenaxisSlew;
pub use error::AttitudeError;
pub use quaternion::Quat;
pub use rigid_body::{body_rates, AttitudeState, BodyRates, RigidBody, TorqueBounds};
