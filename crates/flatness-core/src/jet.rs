//! A flat output's value with its first derivatives (a "jet").
use crate::Scalar;
use std::ops::{Add, Mul, Sub};

/// Highest derivative order a [`Jet`] carries: third order (jerk level).
pub const MAX_JET_ORDER: usize = 3;

/// The value space of a flat output: a real vector space over the scalar `T`
/// (a quaternion, a position vector, a stacked vector of several outputs).
pub trait FlatValue<T: Scalar>:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<T, Output = Self>
{
    /// The additive identity.
    fn zero() -> Self;
}

impl<T: Scalar, const D: usize> FlatValue<T> for nalgebra::SVector<T, D> {
    fn zero() -> Self {
        Self::from_element(T::zero())
    }
}

impl<T: Scalar> FlatValue<T> for T {
    fn zero() -> Self {
        T::zero()
    }
}

/// `d[k]` is the k-th derivative (k = 0 the value) with respect to one argument, either
/// `tau` (virtual domain) or `t` (time domain); entries above `order` are zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jet<V> {
    /// Value and derivatives, `d[0] = y`, `d[1] = y'`, ...
    pub d: [V; MAX_JET_ORDER + 1],
    /// Highest derivative that was computed.
    pub order: usize,
}

impl<V: Copy> Jet<V> {
    /// A jet from its entries.
    pub fn new(d: [V; MAX_JET_ORDER + 1], order: usize) -> Self {
        Self { d, order }
    }
    /// The value `y`.
    pub fn value(&self) -> V {
        self.d[0]
    }
}
