//! Errors of the attitude crate.
use flatness_core::CoreError;
use thiserror::Error;

/// What was wrong with an attitude input or computation.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum AttitudeError {
    /// A quaternion that must have unit norm does not (tolerance 1e-9).
    #[error("quaternion {name} has norm {norm}, expected 1")]
    NotUnit {
        /// Which quaternion.
        name: &'static str,
        /// Its norm.
        norm: f64,
    },
    /// A value that must be finite is NaN or infinite.
    #[error("{0} is not finite")]
    NotFinite(&'static str),
    /// The inertia matrix is not symmetric positive definite.
    #[error("inertia matrix is not symmetric positive definite: {0}")]
    Inertia(String),
    /// Torque bounds must satisfy `min < 0 < max` on each axis.
    #[error("torque bounds on axis {axis} must satisfy min < 0 < max, got [{min}, {max}]")]
    TorqueBounds {
        /// Axis index 0..3.
        axis: usize,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// Boundary matching needs an odd Bezier order `n = 2k + 1 >= 3`.
    #[error("Bezier order must be odd and at least 3 for boundary matching, got {0}")]
    BadOrder(usize),
    /// A curve needs at least one rotation (`n >= 1`).
    #[error("a quaternion Bezier curve needs at least two control points")]
    TooFewControlPoints,
    /// Not enough boundary rate derivatives for the order.
    #[error("order {order} needs body-rate derivatives up to order {need} at each end, got {got}")]
    MissingBoundaryRates {
        /// Bezier order.
        order: usize,
        /// Rates needed (rate, acceleration, jerk, ...).
        need: usize,
        /// Rates supplied.
        got: usize,
    },
    /// A rotation of 2 pi (q = -1) has no unique logarithm.
    #[error("logarithm of a rotation by 2 pi (q = -1) is undefined")]
    LogSingular,
    /// Start and final attitude are the same (closer than [`crate::slew::MIN_ANGLE`]) and
    /// both rates are zero: there is nothing to plan (`t_f = 0`).
    #[error("q0 and qf are the same attitude ({angle:e} rad apart, less than 1e-9) and both rates are zero: there is nothing to plan (t_f = 0)")]
    ZeroManeuver {
        /// The rotation angle between `q0` and `qf`, rad.
        angle: f64,
    },
    /// The boundary conditions cannot be met (e.g. speed law not positive at an end).
    #[error("boundary conditions cannot be matched: {0}")]
    Unmatchable(String),
    /// The generic planner failed (bad settings, or no start produced a result).
    #[error(transparent)]
    Plan(#[from] solvers::idvd::PlanError),
    /// A transcription or solver input error.
    #[error(transparent)]
    Solver(#[from] solvers::SolverError),
    /// An error of the vehicle-agnostic layer.
    #[error(transparent)]
    Core(#[from] CoreError),
}
