//! Coupled 6-DOF rendezvous and docking with a tumbling target (Boyarko, Yakimenko & Romano,
//! "Optimal Rendezvous Trajectories of a Controlled Spacecraft and a Tumbling Object", JGCD
//! 2011): a chaser in Clohessy-Wiltshire relative motion about the target, with thrusters
//! fixed in its body (the CW-frame force is `R(q) F_b`, per-axis bounds on `F_b`: the thrust
//! bound couples attitude and translation) and per-axis torque bounds; its position and
//! attitude share one speed law, so both reach the end together; the end conditions at the
//! free `t_f` depend on `t_f`, because the target turns.
//!
//! * [`DockingMode::Port`]: the two docking ports coincide and their velocities are equal
//!   (the formulation of Michael, Chudej, Gerdts & Pannek 2013); the chaser's final attitude
//!   and rate are decided by the optimiser.
//! * [`DockingMode::Full`]: in addition the chaser's final attitude is the target's composed
//!   with a fixed docking rotation, `q(t_f) = p(t_f) q_dock`, and the relative angular
//!   velocity is zero: the chaser's final state is fixed completely.
//!
//! As in the references, the attitude dynamics are written as if the CW frame were inertial
//! (its rotation at the mean motion is neglected for the attitude); `frame_rotation = true`
//! is the exact model: attitudes inertial, the CW frame turning at `n` about its z axis.
//!
//! [`solve`] plans with the model's hand-written Jacobian ([`DockingTangent`]: duals over
//! the NLP's variables only up to the curves, then the chain rule through the jets at each
//! point), tested against forward-mode duals through the generic model.
mod jacobian;
mod model;
mod plan;
pub mod reference;
mod target;

pub use jacobian::DockingTangent;
pub use model::{DockingCurves, DockingProblem, MAX_ORDER};
pub use plan::{default_plan, solve, DockingCheck, DockingSettings, DockingSolution};
pub use target::{TumblingTarget, MAX_SEGMENTS as MAX_TARGET_SEGMENTS};

use crate::transfer::{Dynamics, TransferError};
use attitude::{Quat, RigidBody, TorqueBounds};

/// What the end conditions demand.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DockingMode {
    /// Ports coincide with equal velocities, the attitude fixed relative to the target:
    /// `q(t_f) = p(t_f) q_dock`, zero relative angular velocity.
    Full {
        /// The docking rotation (chaser body relative to target body), scalar last.
        q_dock: Quat<f64>,
    },
    /// Ports coincide with equal velocities; the chaser's final attitude and rate are free.
    Port {
        /// The reference of the free final attitude (the optimiser starts there).
        q_dock: Quat<f64>,
    },
}

impl DockingMode {
    /// The docking rotation.
    pub fn q_dock(&self) -> Quat<f64> {
        match self {
            DockingMode::Full { q_dock } | DockingMode::Port { q_dock } => *q_dock,
        }
    }
}

/// A chaser docking with a tumbling target whose centre stays at the CW origin.
#[derive(Debug, Clone, PartialEq)]
pub struct Docking {
    /// Mean motion of the target's circular orbit, rad/s.
    pub mean_motion: f64,
    /// Chaser mass, kg.
    pub mass: f64,
    /// Chaser inertia.
    pub chaser_body: RigidBody,
    /// Per-axis body force bounds `|F_b,i| <= force_max_i`, N.
    pub force_max: [f64; 3],
    /// Per-axis torque bounds, N m.
    pub torque_bounds: TorqueBounds,
    /// The chaser's docking port in its body frame, m.
    pub chaser_port: [f64; 3],
    /// Start position (CW frame), m.
    pub r0: [f64; 3],
    /// Start velocity, m/s.
    pub v0: [f64; 3],
    /// Start attitude (unit, scalar last).
    pub q0: Quat<f64>,
    /// Start body rate, rad/s.
    pub w0: [f64; 3],
    /// Target inertia.
    pub target_body: RigidBody,
    /// Target start attitude.
    pub target_q0: Quat<f64>,
    /// Target start body rate, rad/s.
    pub target_w0: [f64; 3],
    /// The target's docking port in its body frame, m.
    pub target_port: [f64; 3],
    /// End conditions.
    pub mode: DockingMode,
    /// Radius of a keep-out sphere about the target centre, m.
    pub keep_out_radius: Option<f64>,
    /// The exact model: attitudes inertial, the CW frame turning at the mean motion.
    pub frame_rotation: bool,
}

impl Docking {
    /// The case of Boyarko, Yakimenko & Romano (2011), as in `examples/docking.toml`, with the
    /// given end conditions (`q_dock` a half turn about body z in the examples): circular
    /// orbit `a = 7071 km` (`mu = 3.986e14 m^3/s^2`); a 100 kg chaser with `|F_b,i| <= 0.1 N`
    /// and `|T_i| <= 1 N m`, at rest at `(0, -10, 0) m` with the identity attitude; both bodies
    /// `diag(1000, 2000, 1000) kg m^2` with ports at `(0, 1.01, 0) m`; the target at
    /// `(0.05, 0, 0, sqrt(1 - 0.05^2))` (scalar last) turning torque-free from
    /// `(0, 0.0349, 0.017453) rad/s`; a 2 m keep-out sphere; the CW frame's rotation neglected
    /// for the attitude.
    pub fn literature(mode: DockingMode) -> Self {
        // (positive moments: `principal` cannot fail here)
        let body = RigidBody::principal([1000.0, 2000.0, 1000.0]).expect("positive moments");
        Docking {
            mean_motion: (3.986e14f64 / 7071e3f64.powi(3)).sqrt(),
            mass: 100.0,
            chaser_body: body,
            force_max: [0.1; 3],
            torque_bounds: TorqueBounds {
                min: [-1.0; 3],
                max: [1.0; 3],
            },
            chaser_port: [0.0, 1.01, 0.0],
            r0: [0.0, -10.0, 0.0],
            v0: [0.0; 3],
            q0: Quat::identity(),
            w0: [0.0; 3],
            target_body: body,
            target_q0: Quat::new(0.05, 0.0, 0.0, (1.0f64 - 0.05 * 0.05).sqrt()),
            target_w0: [0.0, 0.0349, 0.017453],
            target_port: [0.0, 1.01, 0.0],
            mode,
            keep_out_radius: Some(2.0),
            frame_rotation: false,
        }
    }

    /// The chaser's translational dynamics.
    pub fn dynamics(&self) -> Dynamics {
        Dynamics::ClohessyWiltshire {
            mean_motion: self.mean_motion,
        }
    }

    /// Full mode: the distance between the centres when docked, `|rho_t - R(q_dock) rho_c|`
    /// (fixed by the docking rotation); `None` in port mode, where it varies.
    pub fn docked_centre_distance(&self) -> Option<f64> {
        match self.mode {
            DockingMode::Full { q_dock } => {
                let rc = q_dock.rotate(self.chaser_port);
                Some(
                    (0..3)
                        .map(|i| (self.target_port[i] - rc[i]).powi(2))
                        .sum::<f64>()
                        .sqrt(),
                )
            }
            DockingMode::Port { .. } => None,
        }
    }

    /// Validate: positive mass and bounds, finite states, unit quaternions, a start and (full
    /// mode) a docked position apart from the target's centre, the chaser outside the
    /// keep-out sphere at the start and at its docked position, and (port mode) a keep-out
    /// radius some docked geometry is outside of.
    pub fn validate(&self) -> Result<(), TransferError> {
        let bad = |m: String| Err(TransferError::Invalid(m));
        if !(self.mass.is_finite() && self.mass > 0.0) {
            return bad(format!(
                "mass must be finite and positive, got {}",
                self.mass
            ));
        }
        if self.force_max.iter().any(|f| !(f.is_finite() && *f > 0.0)) {
            return bad(format!(
                "force_max must be positive, got {:?}",
                self.force_max
            ));
        }
        if !(self.mean_motion.is_finite() && self.mean_motion >= 0.0) {
            return bad(format!(
                "mean motion must be nonnegative, got {}",
                self.mean_motion
            ));
        }
        for (name, v) in [
            ("r0", self.r0),
            ("v0", self.v0),
            ("w0", self.w0),
            ("target w0", self.target_w0),
            ("chaser port", self.chaser_port),
            ("target port", self.target_port),
        ] {
            if v.iter().any(|x| !x.is_finite()) {
                return bad(format!("{name} must be finite, got {v:?}"));
            }
        }
        for (name, q) in [
            ("q0", self.q0),
            ("target q0", self.target_q0),
            ("q_dock", self.mode.q_dock()),
        ] {
            if (q.norm_sq().sqrt() - 1.0).abs() > 1e-9 {
                return bad(format!("{name} must be a unit quaternion, got {q:?}"));
            }
        }
        let norm = |v: [f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        // (lengths below this fraction of the ports' reach count as coincident centres)
        let coincident = 1e-3 * (norm(self.chaser_port) + norm(self.target_port)).max(1e-3);
        if norm(self.r0) < coincident {
            return bad(format!(
                "r0 = {:?} starts the chaser at the target's centre",
                self.r0
            ));
        }
        if let Some(d) = self.docked_centre_distance() {
            if d < coincident {
                return bad(format!(
                    "q_dock docks the chaser's centre {d:.3e} m from the target's: the bodies would coincide (ports facing each other need q_dock to turn one port onto the other's opposite direction)"
                ));
            }
        }
        if let Some(r) = self.keep_out_radius {
            if !(r.is_finite() && r > 0.0) {
                return bad(format!("keep-out radius must be positive, got {r}"));
            }
            let d0 = norm(self.r0);
            if d0 <= r {
                return bad(format!(
                    "r0 lies inside the keep-out sphere ({d0} m from the target, radius {r})"
                ));
            }
            if let Some(d) = self.docked_centre_distance() {
                if d <= r {
                    return bad(format!(
                        "docked, the chaser's centre lies {d} m from the target's, inside the keep-out radius {r}"
                    ));
                }
            }
            // port mode: docked, the chaser's centre is at most |rho_t| + |rho_c| away
            let reach = norm(self.chaser_port) + norm(self.target_port);
            if r >= reach {
                return bad(format!(
                    "keep-out radius {r} m: docked, the chaser's centre lies at most |port| + |target port| = {reach} m from the target's, so no docked geometry is outside the sphere"
                ));
            }
        }
        Ok(())
    }
}
