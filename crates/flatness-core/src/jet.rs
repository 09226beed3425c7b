//! A flat output's value with its first derivatives (a "jet").
use crate::Scalar;
use std::ops::{Add, Mul, Sub};

/// Highest derivative order of the default [`Jet`] (four entries: up to jerk). Jets of any
/// order are `Jet<V, N>` with `N` entries.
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

/// The product space of two flat outputs' values (a position and an attitude, say): its
/// jets and time maps are those of both components.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pair<A, B>(pub A, pub B);

impl<A: Add<Output = A>, B: Add<Output = B>> Add for Pair<A, B> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Pair(self.0 + o.0, self.1 + o.1)
    }
}

impl<A: Sub<Output = A>, B: Sub<Output = B>> Sub for Pair<A, B> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Pair(self.0 - o.0, self.1 - o.1)
    }
}

impl<T: Copy, A: Mul<T, Output = A>, B: Mul<T, Output = B>> Mul<T> for Pair<A, B> {
    type Output = Self;
    fn mul(self, s: T) -> Self {
        Pair(self.0 * s, self.1 * s)
    }
}

impl<T: Scalar, A: FlatValue<T>, B: FlatValue<T>> FlatValue<T> for Pair<A, B> {
    fn zero() -> Self {
        Pair(A::zero(), B::zero())
    }
}

/// `d[k]` is the k-th derivative (k = 0 the value) with respect to one argument, either
/// `tau` (virtual domain) or `t` (time domain), for `k <= order < N`; entries above `order`
/// are zero. The default `N = 4` carries derivatives up to the third (jerk level).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jet<V, const N: usize = 4> {
    /// Value and derivatives, `d[0] = y`, `d[1] = y'`, ...
    pub d: [V; N],
    /// Highest derivative that was computed.
    pub order: usize,
}

impl<V: Copy, const N: usize> Jet<V, N> {
    /// A jet from its entries.
    pub fn new(d: [V; N], order: usize) -> Self {
        Self { d, order }
    }
    /// The value `y`.
    pub fn value(&self) -> V {
        self.d[0]
    }
    /// The jet of each component of a product value, `f` picking the component.
    pub fn map<W: Copy>(&self, f: impl Fn(V) -> W) -> Jet<W, N> {
        Jet {
            d: self.d.map(f),
            order: self.order,
        }
    }
}

impl<A: Copy, B: Copy, const N: usize> Jet<Pair<A, B>, N> {
    /// The jets of the two components.
    pub fn split(&self) -> (Jet<A, N>, Jet<B, N>) {
        (self.map(|p| p.0), self.map(|p| p.1))
    }
}

/// The jet of a pair from the jets of its components (the lower of the two orders).
pub fn pair<A: Copy, B: Copy, const N: usize>(a: &Jet<A, N>, b: &Jet<B, N>) -> Jet<Pair<A, B>, N> {
    Jet {
        d: std::array::from_fn(|k| Pair(a.d[k], b.d[k])),
        order: a.order.min(b.order),
    }
}
