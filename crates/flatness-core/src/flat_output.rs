//! Flat-output curves in the virtual argument `tau in [0, 1]`.
use crate::{CoreError, FlatValue, Jet, Scalar};

/// A flat output `y(tau)`: the value and its `tau`-derivatives up to a requested order.
///
/// Implementations are generic over the scalar `T` of their parameters, so a curve whose
/// control points depend on decision variables can be evaluated with dual numbers.
pub trait FlatOutput<T: Scalar> {
    /// The space the output lives in (quaternion, position, stacked outputs).
    type Value: FlatValue<T>;
    /// Highest derivative order [`FlatOutput::eval`] supports.
    fn max_order(&self) -> usize;
    /// `y(tau)` and `d^k y / dtau^k` for `k <= order`.
    fn eval(&self, tau: T, order: usize) -> Result<Jet<Self::Value>, CoreError>;
}

/// Typed check of a virtual argument and a requested order, shared by implementations.
pub fn check_tau<T: Scalar>(tau: T, order: usize, max: usize) -> Result<(), CoreError> {
    let t = tau.re();
    if !t.is_finite() || !(0.0..=1.0).contains(&t) {
        return Err(CoreError::TauOutOfRange(t));
    }
    if order > max {
        return Err(CoreError::OrderTooHigh {
            requested: order,
            max,
        });
    }
    Ok(())
}
