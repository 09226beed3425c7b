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

/// `beta_{i,n}` and its first three derivatives for `i = 1..=n` (index 0 of the result is
/// `i = 1`), using `beta'_{i,n} = n B_{i-1,n-1}`, `beta'' = n(n-1)(B_{i-2,n-2} - B_{i-1,n-2})`,
/// `beta''' = n(n-1)(n-2)(B_{i-3,n-3} - 2 B_{i-2,n-3} + B_{i-1,n-3})`. The Bernstein
/// polynomials of degrees `n-3..=n` are consecutive stages of one de Casteljau recurrence,
/// read off as it passes them (one work vector; this runs for every evaluation point).
pub fn cumulative<T: Scalar>(n: usize, tau: T) -> Vec<[T; 4]> {
    let s = T::one() - tau;
    let nf = n as f64;
    let scale = [1.0, nf, nf * (nf - 1.0), nf * (nf - 1.0) * (nf - 2.0)];
    let mut out = vec![[T::zero(); 4]; n];
    // b[j] = B_{j,deg}(tau) after the stage of degree `deg`
    let mut b = vec![T::zero(); n + 1];
    b[0] = T::one();
    let get = |b: &[T], j: isize| -> T {
        if j >= 0 {
            b.get(j as usize).copied().unwrap_or(T::zero())
        } else {
            T::zero()
        }
    };
    for deg in 0..=n {
        if deg > 0 {
            for j in (0..=deg).rev() {
                let left = if j > 0 { b[j - 1] * tau } else { T::zero() };
                let right = if j < deg { b[j] * s } else { T::zero() };
                b[j] = left + right;
            }
        }
        let level = n - deg;
        if level > 3 {
            continue;
        }
        let bd = &b[..=deg];
        let c = T::cst(scale[level]);
        let mut acc = T::zero();
        for i in (1..=n).rev() {
            let ii = i as isize;
            out[i - 1][level] = match level {
                // beta_{i,n} = sum_{j >= i} B_{j,n}: suffix sums
                0 => {
                    acc += get(bd, ii);
                    acc
                }
                1 => get(bd, ii - 1) * c,
                2 => (get(bd, ii - 2) - get(bd, ii - 1)) * c,
                _ => (get(bd, ii - 3) - get(bd, ii - 2) * T::cst(2.0) + get(bd, ii - 1)) * c,
            };
        }
    }
    out
}

/// Largest order [`cumulative_into`] evaluates without allocating.
pub const STACK_ORDER: usize = 16;

/// [`cumulative`] for `f64` into `out` (`out.len() == n`), without allocating for
/// `n <= STACK_ORDER`: the same de Casteljau stages, read off with direct indexing (the
/// continuous mode's maximum searches evaluate the basis at thousands of arguments).
pub fn cumulative_into(n: usize, tau: f64, out: &mut [[f64; 4]]) {
    assert_eq!(out.len(), n, "basis of order {n}");
    if n > STACK_ORDER {
        out.copy_from_slice(&cumulative(n, tau));
        return;
    }
    let s = 1.0 - tau;
    let nf = n as f64;
    out.iter_mut().for_each(|o| *o = [0.0; 4]);
    let mut b = [0.0f64; STACK_ORDER + 1];
    b[0] = 1.0;
    for deg in 0..=n {
        // b[0..=deg] = B_{j,deg}(tau)
        if deg > 0 {
            b[deg] = b[deg - 1] * tau;
            for j in (1..deg).rev() {
                b[j] = b[j - 1] * tau + b[j] * s;
            }
            b[0] *= s;
        }
        match n - deg {
            3 => {
                let c = nf * (nf - 1.0) * (nf - 2.0);
                for i in 1..=n {
                    let at = |j: usize| if j <= deg { b[j] } else { 0.0 };
                    let m3 = if i >= 3 { b[i - 3] } else { 0.0 };
                    let m2 = if i >= 2 { at(i - 2) } else { 0.0 };
                    out[i - 1][3] = (m3 - 2.0 * m2 + at(i - 1)) * c;
                }
            }
            2 => {
                let c = nf * (nf - 1.0);
                for i in 1..=n {
                    let m2 = if i >= 2 { b[i - 2] } else { 0.0 };
                    let m1 = if i - 1 <= deg { b[i - 1] } else { 0.0 };
                    out[i - 1][2] = (m2 - m1) * c;
                }
            }
            1 => {
                for i in 1..=n {
                    out[i - 1][1] = b[i - 1] * nf;
                }
            }
            0 => {
                let mut acc = 0.0;
                for i in (1..=n).rev() {
                    acc += b[i];
                    out[i - 1][0] = acc;
                }
            }
            _ => {}
        }
    }
}

/// Power-basis coefficients of `beta_{i,n}(tau) = sum_k c[k] tau^k`, `k = 0..=n`.
pub fn cumulative_power_coefficients(n: usize, i: usize) -> Vec<f64> {
    low_power_coefficients(n, i, n + 1)
}

/// The first `len` power-basis coefficients of `beta_{i,n}`:
/// `C(n,l) tau^l (1-tau)^(n-l) = C(n,l) sum_m C(n-l,m) (-1)^m tau^(l+m)` summed over `l >= i`,
/// with the binomials from one Pascal triangle (the boundary matching needs them at every
/// evaluation of the NLP).
pub fn low_power_coefficients(n: usize, i: usize, len: usize) -> Vec<f64> {
    // Pascal's triangle, row r at r (r + 1) / 2
    let at = |r: usize, j: usize| r * (r + 1) / 2 + j;
    let mut pascal = vec![1.0; at(n + 1, 0)];
    for r in 2..=n {
        for j in 1..r {
            pascal[at(r, j)] = pascal[at(r - 1, j - 1)] + pascal[at(r - 1, j)];
        }
    }
    (0..len)
        .map(|k| {
            (i..=k.min(n))
                .map(|l| {
                    let m = k - l;
                    let sign = if m % 2 == 0 { 1.0 } else { -1.0 };
                    pascal[at(n, l)] * pascal[at(n - l, m)] * sign
                })
                .sum()
        })
        .collect()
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
    fn cumulative_into_equals_cumulative() {
        for n in 1..=STACK_ORDER + 2 {
            for &t in &[0.0, 0.05, 0.3, 0.5, 0.77, 1.0] {
                let want = cumulative(n, t);
                let mut got = vec![[f64::NAN; 4]; n];
                cumulative_into(n, t, &mut got);
                for (g, w) in got.iter().zip(&want) {
                    for l in 0..4 {
                        assert!(
                            (g[l] - w[l]).abs() <= 1e-12 * (1.0 + w[l].abs()),
                            "n {n} tau {t} level {l}: {} vs {}",
                            g[l],
                            w[l]
                        );
                    }
                }
            }
        }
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
