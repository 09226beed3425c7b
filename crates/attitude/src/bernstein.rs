//! The cumulative Bernstein basis of Eq. 8 (corrected): `beta_{i,n}(tau) = sum_{j=i}^{n}
//! C(n,j) (1-tau)^(n-j) tau^j` (the paper prints the sum from `j = 0`, which is identically 1;
//! Eq. 10 shows it starts at `j = i`).
use flatness_core::Scalar;

/// Binomial coefficient as `f64` (exact for the orders used here).
pub fn binom(n: usize, k: usize) -> f64 {
    if k > n {
        return 0.0;
    }
    let k = k.min(n - k);
    (0..k).fold(1.0, |acc, j| acc * (n - j) as f64 / (j + 1) as f64)
}

/// All Bernstein polynomials `B_{j,m}(tau)`, `j = 0..=m`, by the de Casteljau recurrence.
fn bernstein_all<T: Scalar>(m: usize, tau: T) -> Vec<T> {
    let s = T::one() - tau;
    let mut b = vec![T::zero(); m + 1];
    b[0] = T::one();
    for deg in 1..=m {
        for j in (0..=deg).rev() {
            let left = if j > 0 { b[j - 1] * tau } else { T::zero() };
            let right = if j < deg { b[j] * s } else { T::zero() };
            b[j] = left + right;
        }
    }
    b
}

/// `beta_{i,n}` and its first three derivatives for `i = 1..=n` (index 0 of the result is
/// `i = 1`), using `beta'_{i,n} = n B_{i-1,n-1}`, `beta'' = n(n-1)(B_{i-2,n-2} - B_{i-1,n-2})`,
/// `beta''' = n(n-1)(n-2)(B_{i-3,n-3} - 2 B_{i-2,n-3} + B_{i-1,n-3})`.
pub fn cumulative<T: Scalar>(n: usize, tau: T) -> Vec<[T; 4]> {
    let get = |b: &Option<Vec<T>>, j: isize| -> T {
        match b {
            Some(v) if j >= 0 && (j as usize) < v.len() => v[j as usize],
            _ => T::zero(),
        }
    };
    let level = |d: usize| {
        if n >= d {
            Some(bernstein_all(n - d, tau))
        } else {
            None
        }
    };
    let (b0, b1, b2, b3) = (level(0), level(1), level(2), level(3));
    let nf = n as f64;
    let (c1, c2, c3) = (nf, nf * (nf - 1.0), nf * (nf - 1.0) * (nf - 2.0));
    let mut out = vec![[T::zero(); 4]; n];
    // beta_{i,n} = sum_{j >= i} B_{j,n}: suffix sums
    let mut acc = T::zero();
    for i in (1..=n).rev() {
        acc += get(&b0, i as isize);
        let ii = i as isize;
        out[i - 1] = [
            acc,
            get(&b1, ii - 1) * T::cst(c1),
            (get(&b2, ii - 2) - get(&b2, ii - 1)) * T::cst(c2),
            (get(&b3, ii - 3) - get(&b3, ii - 2) * T::cst(2.0) + get(&b3, ii - 1)) * T::cst(c3),
        ];
    }
    out
}

/// Power-basis coefficients of `beta_{i,n}(tau) = sum_k c[k] tau^k`, `k = 0..=n`.
pub fn cumulative_power_coefficients(n: usize, i: usize) -> Vec<f64> {
    let mut c = vec![0.0; n + 1];
    for l in i..=n {
        // C(n,l) tau^l (1-tau)^(n-l) = C(n,l) sum_m C(n-l,m) (-1)^m tau^(l+m)
        for m in 0..=(n - l) {
            let sign = if m % 2 == 0 { 1.0 } else { -1.0 };
            c[l + m] += binom(n, l) * binom(n - l, m) * sign;
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::third_derivative;

    #[test]
    fn reproduces_eq10() {
        let eq10 = |i: usize, t: f64| match i {
            1 => t.powi(5) - 5.0 * t.powi(4) + 10.0 * t.powi(3) - 10.0 * t * t + 5.0 * t,
            2 => -4.0 * t.powi(5) + 15.0 * t.powi(4) - 20.0 * t.powi(3) + 10.0 * t * t,
            3 => 6.0 * t.powi(5) - 15.0 * t.powi(4) + 10.0 * t.powi(3),
            4 => -4.0 * t.powi(5) + 5.0 * t.powi(4),
            _ => t.powi(5),
        };
        for &t in &[0.0f64, 0.2, 0.5, 0.9, 1.0] {
            let b = cumulative(5, t);
            for i in 1..=5 {
                assert!((b[i - 1][0] - eq10(i, t)).abs() < 1e-14);
                let c = cumulative_power_coefficients(5, i);
                let p: f64 = c
                    .iter()
                    .enumerate()
                    .map(|(k, ck)| ck * t.powi(k as i32))
                    .sum();
                assert!((p - eq10(i, t)).abs() < 1e-13);
            }
        }
        // corrected Eq. 13 signs: beta''_{1,5}(0) = -20, beta''_{2,5}(0) = +20
        let b = cumulative(5, 0.0);
        assert_eq!(b[0][2], -20.0);
        assert_eq!(b[1][2], 20.0);
        let b = cumulative(5, 1.0);
        assert_eq!(b[4][2], 20.0);
        assert_eq!(b[3][2], -20.0);
    }

    #[test]
    fn derivatives_match_num_dual() {
        for n in [1usize, 2, 3, 5, 8, 11] {
            for &t in &[0.0f64, 0.37, 1.0] {
                let b = cumulative(n, t);
                for i in 1..=n {
                    let d = third_derivative(|x| cumulative(n, x)[i - 1][0], t);
                    for (k, v) in [d.0, d.1, d.2, d.3].iter().enumerate() {
                        assert!(
                            (b[i - 1][k] - v).abs() < 1e-9 * (1.0 + v.abs()),
                            "n={n} i={i} k={k}"
                        );
                    }
                }
            }
        }
    }
}
