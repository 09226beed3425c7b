//! Errors of the vehicle-agnostic layer.
use thiserror::Error;

/// What went wrong in a flat output, speed law, time map or sampled trajectory.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CoreError {
    /// The virtual argument lies outside `[0, 1]` or is not finite.
    #[error("virtual argument tau = {0} lies outside [0, 1]")]
    TauOutOfRange(f64),
    /// A derivative order beyond what the curve or jet provides was requested.
    #[error("derivative order {requested} requested, at most {max} available")]
    OrderTooHigh {
        /// Requested order.
        requested: usize,
        /// Highest available order.
        max: usize,
    },
    /// The speed law is not strictly positive on `[0, 1]`.
    #[error("speed law is not positive on [0, 1]: minimum {min} at tau = {at}")]
    SpeedLawNotPositive {
        /// Smallest value found.
        min: f64,
        /// Where it is attained.
        at: f64,
    },
    /// The speed law's final time `t_f = t(1)` is not a finite positive number (a law that
    /// is positive but too large or too small for floating point).
    #[error("the speed law's final time t_f = {0:e} is not a finite positive number")]
    FinalTime(f64),
    /// The inverse dynamics (or another map) is singular at this point.
    #[error("singular point: {0}")]
    Singular(String),
    /// A parameter vector has the wrong length.
    #[error("expected {expected} parameters, got {got}")]
    ParameterCount {
        /// Number the model needs.
        expected: usize,
        /// Number supplied.
        got: usize,
    },
    /// A value that must be finite is NaN or infinite.
    #[error("{0} is not finite")]
    NotFinite(&'static str),
    /// An adaptive integrator or quadrature did not reach its tolerance.
    #[error("{what} did not converge: {detail}")]
    NoConvergence {
        /// Which routine.
        what: &'static str,
        /// Why.
        detail: String,
    },
    /// Sampling a trajectory needs at least two points, sorted in `[0, 1]`.
    #[error("invalid sampling grid: {0}")]
    BadGrid(String),
}
