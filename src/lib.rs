//! # idvd
//!
//! Facade of the IDVD workspace: trajectory optimisation of differentially flat systems by
//! *Inverse Dynamics in the Virtual Domain* (Boyarko, Romano & Yakimenko, JGCD 2011).
//!
//! * [`core`] (`flatness-core`): flat outputs, speed laws, the virtual-to-time map, inverse
//!   dynamics, sampled trajectories;
//! * [`attitude`]: quaternion Bezier curves of any order, boundary matching, rigid-body
//!   inverse dynamics, the eigenaxis baseline;
//! * [`translation`]: polynomial position outputs, point-mass and Clohessy-Wiltshire models;
//! * [`solvers`]: constrained nonlinear programming.
//!
//! ```
//! use idvd::attitude::{boundary::{match_boundary, BoundaryCondition}, Quat, RigidBody};
//! use idvd::core::{speed_law::Eq20, trajectory::{linspace, sample}, SpeedLaw};
//!
//! // 90 deg about z, rest to rest, with the paper's initial speed law a = 1/(2 phi)
//! let phi = std::f64::consts::FRAC_PI_2;
//! let p = [1.0 / (2.0 * phi), 0.0, 0.0, 0.0, 0.0];
//! let h = phi / 2.0;
//! let rest = vec![[0.0; 3]; 2];
//! let curve = match_boundary(
//!     5,
//!     &BoundaryCondition { q: Quat::identity(), rates: rest.clone() },
//!     &BoundaryCondition { q: Quat::new(0.0, 0.0, h.sin(), h.cos()), rates: rest },
//!     &Eq20.taylor(&p, 0.0, 2),
//!     &Eq20.taylor(&p, 1.0, 2),
//! ).unwrap();
//! let body = RigidBody::principal([1.0, 1.0, 1.0]).unwrap();
//! let tr = sample(&curve, &Eq20, &p, &body, &linspace(25)).unwrap();
//! assert!((tr.final_time() - 2.0 * phi).abs() < 1e-12); // t_f = 1/a
//! assert_eq!(tr.control_names, ["Tx", "Ty", "Tz"]);
//! ```

#![warn(missing_docs)]
pub use attitude;
pub use flatness_core as core;
pub use solvers;
pub use translation;

pub mod campaign;
pub mod cli;
pub mod paper;

/// The README's Rust examples, run as doc tests.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
