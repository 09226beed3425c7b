//! The exponential and logarithm maps of Eq. 9 (half angle): `exp(v) = [sin(|v|/2) v/|v|,
//! cos(|v|/2)]` rotates by `|v|` about `v/|v|`; `log` is its inverse on `|v| < 2 pi`.
//!
//! Both are evaluated through functions of `|v|^2` with power series near zero, so that the
//! value and dual-number derivatives of every order are exact at the zero rotation (the
//! printed forms `sin(|v|/2)/|v|` and `arccos(q4)/|q_v|` are 0/0 there).
use crate::{AttitudeError, Quat};
use flatness_core::special::atan_sqrt_ratio;
use flatness_core::Scalar;

/// `sin(theta/2)/theta` and `cos(theta/2)` as functions of `theta^2`.
fn half_angle<T: Scalar>(theta_sq: T) -> (T, T) {
    if theta_sq.re() < 1e-2 {
        // u = theta^2/4 < 2.5e-3: eight terms leave < 1e-25.
        let u = theta_sq * T::cst(0.25);
        let (mut s, mut c) = (T::zero(), T::zero());
        let mut fact = [1.0f64; 17];
        for k in 1..17 {
            fact[k] = fact[k - 1] * k as f64;
        }
        for k in (0..8).rev() {
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            s = s * u + T::cst(sign / fact[2 * k + 1]);
            c = c * u + T::cst(sign / fact[2 * k]);
        }
        (s * T::cst(0.5), c)
    } else {
        let th = theta_sq.sqrt();
        let (s, c) = (th * T::cst(0.5)).sin_cos();
        (s / th, c)
    }
}

/// `exp(v)` of Eq. 9: the unit quaternion of a rotation by `|v|` about `v/|v|`.
pub fn exp<T: Scalar>(v: [T; 3]) -> Quat<T> {
    let th2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    let (s, c) = half_angle(th2);
    Quat::new(v[0] * s, v[1] * s, v[2] * s, c)
}

/// `log(q)` of Eq. 9: `2 atan2(|q_v|, q4) q_v / |q_v|`, the rotation vector of angle in
/// `[0, 2 pi)`. No sign flip to the shortest rotation is made (`q` and `-q` give different
/// vectors), so the map is smooth through 180 deg rotations. `q` need not be exactly unit.
pub fn log<T: Scalar>(q: Quat<T>) -> Result<[T; 3], AttitudeError> {
    let s2 = q.x * q.x + q.y * q.y + q.z * q.z;
    let w = q.w;
    let (s2r, wr) = (s2.re(), w.re());
    if !s2r.is_finite() || !wr.is_finite() {
        return Err(AttitudeError::NotFinite("quaternion"));
    }
    let f = if wr > 0.0 {
        // atan(s/w)/s = G(s^2/w^2)/w, exact through s = 0
        atan_sqrt_ratio(s2 / (w * w)) / w
    } else {
        if s2r < 1e-24 {
            return Err(AttitudeError::LogSingular);
        }
        let s = s2.sqrt();
        (T::cst(std::f64::consts::FRAC_PI_2) - (w / s).atan()) / s
    };
    let f = f * T::cst(2.0);
    Ok([q.x * f, q.y * f, q.z * f])
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::{third_derivative, Dual3_64};
    use proptest::prelude::*;

    #[test]
    fn exp_is_differentiable_through_zero() {
        // d^k/ds^k exp(s a) at s = 0 equals [a/2,0]^k
        let a = [0.3, -1.2, 0.5];
        let d = third_derivative(
            |s: Dual3_64| {
                let q = exp([s * a[0], s * a[1], s * a[2]]);
                q.x
            },
            0.0,
        );
        let n2 = a.iter().map(|x| x * x).sum::<f64>();
        assert!((d.1 - 0.15).abs() < 1e-15);
        assert!(d.2.abs() < 1e-15);
        assert!((d.3 - 0.15 * (-n2 / 4.0)).abs() < 1e-15);
        assert!(d.0 == 0.0 && d.1.is_finite() && d.3.is_finite());
    }

    #[test]
    fn log_is_differentiable_through_identity() {
        let a = [0.3, -1.2, 0.5];
        let d = third_derivative(
            |s: Dual3_64| log(exp([s * a[0], s * a[1], s * a[2]])).unwrap()[1],
            0.0,
        );
        assert!((d.1 - a[1]).abs() < 1e-14 && d.2.abs() < 1e-13 && d.3.abs() < 1e-12);
    }

    #[test]
    fn log_of_minus_one_is_an_error() {
        assert_eq!(
            log(Quat::new(0.0, 0.0, 0.0, -1.0)),
            Err(AttitudeError::LogSingular)
        );
    }

    proptest! {
        #[test]
        fn exp_log_round_trip(x in -1.0f64..1.0, y in -1.0f64..1.0, z in -1.0f64..1.0, ang in 0.0f64..6.2) {
            let n = (x * x + y * y + z * z).sqrt();
            prop_assume!(n > 1e-3);
            let v = [x / n * ang, y / n * ang, z / n * ang];
            let q = exp(v);
            prop_assert!((q.norm_sq() - 1.0).abs() < 1e-14);
            let back = log(q).unwrap();
            for i in 0..3 { prop_assert!((back[i] - v[i]).abs() < 1e-9); }
            // exp(log(q)) = q, and log(-q) is the complementary rotation, exp of which is -q... = same attitude
            let q2 = exp(log(-q).unwrap());
            let d = q2.dot(&q).abs();
            prop_assert!((d - 1.0).abs() < 1e-12);
        }
    }
}
