//! Truncated Taylor series: the algebra behind boundary matching of any order.
//!
//! A series is a slice `c` with `f(x) = sum_k c[k] x^k + O(x^len)`. Boundary conditions
//! in time (rates, accelerations, jerks, ...) become Taylor coefficients in `t`; composing
//! with `t(tau)` (from the speed law) gives the coefficients in `tau` that a flat output
//! must reproduce. All routines are generic over the scalar and the value space.
use crate::{FlatValue, Scalar};

/// Cauchy product of two scalar series, truncated to `len` terms.
pub fn mul<T: Scalar>(a: &[T], b: &[T], len: usize) -> Vec<T> {
    let mut out = vec![T::zero(); len];
    for (i, &ai) in a.iter().enumerate().take(len) {
        for (j, &bj) in b.iter().enumerate().take(len - i) {
            out[i + j] += ai * bj;
        }
    }
    out
}

/// Product of a scalar series and a series with values in `V`, truncated to `len` terms.
pub fn scale<T: Scalar, V: FlatValue<T>>(a: &[T], v: &[V], len: usize) -> Vec<V> {
    let mut out = vec![V::zero(); len];
    for (i, &ai) in a.iter().enumerate().take(len) {
        for (j, &vj) in v.iter().enumerate().take(len - i) {
            out[i + j] = out[i + j] + vj * ai;
        }
    }
    out
}

/// Reciprocal `1/a` of a series with `a[0] != 0`, `len` terms.
pub fn recip<T: Scalar>(a: &[T], len: usize) -> Vec<T> {
    let mut out = vec![T::zero(); len];
    let inv0 = a[0].recip();
    out[0] = inv0;
    for k in 1..len {
        let mut s = T::zero();
        for j in 1..=k.min(a.len() - 1) {
            s += a[j] * out[k - j];
        }
        out[k] = -s * inv0;
    }
    out
}

/// Antiderivative vanishing at 0: `c[k+1] = a[k] / (k+1)`, `len` terms.
pub fn integrate<T: Scalar>(a: &[T], len: usize) -> Vec<T> {
    let mut out = vec![T::zero(); len];
    for k in 1..len {
        if k - 1 < a.len() {
            out[k] = a[k - 1] * T::cst(1.0 / k as f64);
        }
    }
    out
}

/// `outer(inner(x))` for an inner series with `inner[0] = 0`, `len` terms.
pub fn compose<T: Scalar, V: FlatValue<T>>(outer: &[V], inner: &[T], len: usize) -> Vec<V> {
    debug_assert!(inner.is_empty() || inner[0].re() == 0.0);
    let mut out = vec![V::zero(); len];
    let mut power = vec![T::zero(); len];
    power[0] = T::one();
    for (p, &op) in outer.iter().enumerate().take(len) {
        if p > 0 {
            power = mul(&power, inner, len);
        }
        for k in p..len {
            out[k] = out[k] + op * power[k];
        }
    }
    out
}

/// Taylor series of `t(u)` with `dt/du = 1 / lambda(u)`, `t(0) = 0`, from the Taylor
/// coefficients of `lambda` (Eq. 19 expanded about a boundary), `len` terms.
pub fn time_of_virtual<T: Scalar>(lambda: &[T], len: usize) -> Vec<T> {
    integrate(&recip(lambda, len), len)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_composed_with_sin_series() {
        // exp(sin x) = 1 + x + x^2/2 - x^4/8 - x^5/15 + ...
        let e: Vec<f64> = (0..7)
            .map(|k| 1.0 / (1..=k).product::<usize>() as f64)
            .collect();
        let s = [0.0f64, 1.0, 0.0, -1.0 / 6.0, 0.0, 1.0 / 120.0, 0.0];
        let c = compose(&e, &s, 6);
        let want = [1.0, 1.0, 0.5, 0.0, -1.0 / 8.0, -1.0 / 15.0];
        for k in 0..6 {
            assert!(
                (c[k] - want[k]).abs() < 1e-15,
                "{k}: {} vs {}",
                c[k],
                want[k]
            );
        }
    }

    #[test]
    fn time_series_of_linear_speed_law() {
        // lambda = 2 + u  ->  t = ln(1 + u/2) = u/2 - u^2/8 + u^3/24
        let t = time_of_virtual(&[2.0f64, 1.0], 4);
        let want = [0.0, 0.5, -0.125, 1.0 / 24.0];
        for k in 0..4 {
            assert!((t[k] - want[k]).abs() < 1e-15);
        }
    }
}
