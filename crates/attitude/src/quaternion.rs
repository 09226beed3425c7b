//! Quaternions in the paper's convention: `q = [q1, q2, q3, q4]`, `q4` the scalar, Hamilton
//! product, so that the kinematics of Eq. 3 read `q_t = 1/2 q (x) [omega, 0]`.
use crate::AttitudeError;
use flatness_core::{Components, FlatValue, Scalar};
use serde::{Deserialize, Serialize};
use std::ops::{Add, Mul, Neg, Sub};

/// A quaternion `x i + y j + z k + w` over a scalar `T`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quat<T> {
    /// `q1`.
    pub x: T,
    /// `q2`.
    pub y: T,
    /// `q3`.
    pub z: T,
    /// `q4`, the scalar part.
    pub w: T,
}

impl<T: Scalar> Quat<T> {
    /// From components, scalar last.
    pub fn new(x: T, y: T, z: T, w: T) -> Self {
        Self { x, y, z, w }
    }
    /// The identity rotation `[0, 0, 0, 1]`.
    pub fn identity() -> Self {
        Self::new(T::zero(), T::zero(), T::zero(), T::one())
    }
    /// The pure quaternion `[v, 0]`.
    pub fn pure(v: [T; 3]) -> Self {
        Self::new(v[0], v[1], v[2], T::zero())
    }
    /// The real quaternion `[0, 0, 0, s]`.
    pub fn real(s: T) -> Self {
        Self::new(T::zero(), T::zero(), T::zero(), s)
    }
    /// Vector part `[x, y, z]`.
    pub fn vec(&self) -> [T; 3] {
        [self.x, self.y, self.z]
    }
    /// Conjugate, the inverse of a unit quaternion.
    pub fn conj(&self) -> Self {
        Self::new(-self.x, -self.y, -self.z, self.w)
    }
    /// Squared norm.
    pub fn norm_sq(&self) -> T {
        self.x * self.x + self.y * self.y + self.z * self.z + self.w * self.w
    }
    /// 4-vector dot product.
    pub fn dot(&self, o: &Self) -> T {
        self.x * o.x + self.y * o.y + self.z * o.z + self.w * o.w
    }
    /// Components `[q1, q2, q3, q4]`.
    pub fn to_array(&self) -> [T; 4] {
        [self.x, self.y, self.z, self.w]
    }
    /// Lift an `f64` quaternion to this scalar (derivative parts zero).
    pub fn from_f64(q: Quat<f64>) -> Self {
        Self::new(T::cst(q.x), T::cst(q.y), T::cst(q.z), T::cst(q.w))
    }
    /// Real parts.
    pub fn re(&self) -> Quat<f64> {
        Quat::new(self.x.re(), self.y.re(), self.z.re(), self.w.re())
    }
    /// Rotate a vector by this unit quaternion: `vec(q (x) [v, 0] (x) q*)`.
    pub fn rotate(&self, v: [T; 3]) -> [T; 3] {
        (*self * Quat::pure(v) * self.conj()).vec()
    }
}

impl Quat<f64> {
    /// A unit quaternion from `[q1, q2, q3, q4]`, rejecting NaN and norms off 1 by > 1e-9
    /// (then renormalised to round-off).
    pub fn unit(q: [f64; 4], name: &'static str) -> Result<Self, AttitudeError> {
        if q.iter().any(|x| !x.is_finite()) {
            return Err(AttitudeError::NotFinite(name));
        }
        let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
        if (n - 1.0).abs() > 1e-9 {
            return Err(AttitudeError::NotUnit { name, norm: n });
        }
        Ok(Self::new(q[0] / n, q[1] / n, q[2] / n, q[3] / n))
    }
}

impl<T: Scalar> Mul for Quat<T> {
    type Output = Self;
    /// Hamilton product, scalar last: `[a_w b_v + b_w a_v + a_v x b_v, a_w b_w - a_v . b_v]`.
    #[inline]
    fn mul(self, b: Self) -> Self {
        let a = self;
        Self::new(
            a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
            a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
            a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w,
            a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z,
        )
    }
}

impl<T: Scalar> Mul<T> for Quat<T> {
    type Output = Self;
    #[inline]
    fn mul(self, s: T) -> Self {
        Self::new(self.x * s, self.y * s, self.z * s, self.w * s)
    }
}

impl<T: Scalar> Add for Quat<T> {
    type Output = Self;
    #[inline]
    fn add(self, b: Self) -> Self {
        Self::new(self.x + b.x, self.y + b.y, self.z + b.z, self.w + b.w)
    }
}

impl<T: Scalar> Sub for Quat<T> {
    type Output = Self;
    #[inline]
    fn sub(self, b: Self) -> Self {
        Self::new(self.x - b.x, self.y - b.y, self.z - b.z, self.w - b.w)
    }
}

impl<T: Scalar> Neg for Quat<T> {
    type Output = Self;
    fn neg(self) -> Self {
        Self::new(-self.x, -self.y, -self.z, -self.w)
    }
}

impl<T: Scalar> FlatValue<T> for Quat<T> {
    fn zero() -> Self {
        Self::new(T::zero(), T::zero(), T::zero(), T::zero())
    }
}

impl<T: Scalar> Components for Quat<T> {
    fn write(&self, out: &mut Vec<f64>) {
        out.extend([self.x.re(), self.y.re(), self.z.re(), self.w.re()]);
    }
}

/// Cross product of 3-vectors.
pub fn cross<T: Scalar>(a: [T; 3], b: [T; 3]) -> [T; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Dot product of 3-vectors.
pub fn dot3<T: Scalar>(a: [T; 3], b: [T; 3]) -> T {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn product_reproduces_eq3_matrix() {
        let q = Quat::new(0.1f64, -0.3, 0.5, 0.8);
        let w = [0.7f64, -0.2, 0.4];
        let qd = q * Quat::pure(w) * 0.5;
        // Eq. 3 written out row by row
        let (q1, q2, q3, q4) = (q.x, q.y, q.z, q.w);
        let m = [
            0.5 * (w[2] * q2 - w[1] * q3 + w[0] * q4),
            0.5 * (-w[2] * q1 + w[0] * q3 + w[1] * q4),
            0.5 * (w[1] * q1 - w[0] * q2 + w[2] * q4),
            0.5 * (-w[0] * q1 - w[1] * q2 - w[2] * q3),
        ];
        for (a, b) in qd.to_array().iter().zip(m) {
            assert!((a - b).abs() < 1e-15);
        }
    }

    #[test]
    fn unit_rejects_bad_input() {
        assert!(matches!(
            Quat::unit([0.0, 0.0, 0.0, 1.1], "q0"),
            Err(AttitudeError::NotUnit { .. })
        ));
        assert!(matches!(
            Quat::unit([f64::NAN, 0.0, 0.0, 1.0], "q0"),
            Err(AttitudeError::NotFinite(_))
        ));
        assert!(Quat::unit([0.0, 0.0, 1.0, 0.0], "qf").is_ok());
    }
}
