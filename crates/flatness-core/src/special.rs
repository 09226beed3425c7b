//! Special functions that stay exact and differentiable where the textbook form is 0/0.
use crate::Scalar;

/// `atan(sqrt(z)) / sqrt(z)` for `z > 0`, `atanh(sqrt(-z)) / sqrt(-z)` for `z < 0`, 1 at 0.
///
/// One analytic function of `z` (the series `sum (-z)^k / (2k+1)`); near zero it is
/// evaluated by that series so that values and dual-number derivatives of every order are
/// exact where `sqrt` would divide by zero. Used by the closed-form time integral of a
/// quadratic speed law (all discriminants) and by the quaternion log map near the identity.
pub fn atan_sqrt_ratio<T: Scalar>(z: T) -> T {
    let zr = z.re();
    if zr.abs() < 0.05 {
        // 0.05^16 / 33 < 1e-22: truncation below round-off for the value and its derivatives.
        let mut sum = T::zero();
        for k in (0..16).rev() {
            sum = sum * (-z) + T::cst(1.0 / (2 * k + 1) as f64);
        }
        sum
    } else if zr > 0.0 {
        let s = z.sqrt();
        s.atan() / s
    } else {
        let s = (-z).sqrt();
        s.atanh() / s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::third_derivative;

    #[test]
    fn matches_closed_form_on_both_sides_of_the_switch() {
        for &z in &[
            0.0499999f64,
            0.0500001,
            -0.0499999,
            -0.0500001,
            0.3,
            -0.7,
            3.0,
        ] {
            let exact = if z > 0.0 {
                z.sqrt().atan() / z.sqrt()
            } else {
                (-z).sqrt().atanh() / (-z).sqrt()
            };
            assert!((atan_sqrt_ratio(z) - exact).abs() < 1e-15, "z = {z}");
        }
        assert_eq!(atan_sqrt_ratio(0.0), 1.0);
    }

    #[test]
    fn derivatives_are_continuous_across_the_switch() {
        let a = third_derivative(atan_sqrt_ratio, 0.0499999999f64);
        let b = third_derivative(atan_sqrt_ratio, 0.0500000001f64);
        assert!((a.1 - b.1).abs() < 1e-8 && (a.2 - b.2).abs() < 1e-8 && (a.3 - b.3).abs() < 1e-7);
        // at zero: f = 1 - z/3 + z^2/5 - z^3/7
        let c = third_derivative(atan_sqrt_ratio, 0.0f64);
        assert!((c.1 + 1.0 / 3.0).abs() < 1e-15);
        assert!((c.2 - 2.0 / 5.0).abs() < 1e-15);
        assert!((c.3 + 6.0 / 7.0).abs() < 1e-15);
    }
}
