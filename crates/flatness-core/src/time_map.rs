//! The virtual-to-time map of derivatives, `d/dt = lambda d/dtau` (Eq. 19).
//!
//! With `'` = d/dtau and a dot = d/dt (derived here, checked against num-dual in the tests):
//!
//! * `y_t   = lambda y'` (Eq. 21, first line);
//! * `y_tt  = lambda^2 y'' + lambda lambda' y'` (Eq. 21 prints `y' lambda'`: a missing
//!   factor `lambda`, since `d lambda / dt = lambda lambda'`);
//! * `y_ttt = lambda^3 y''' + 3 lambda^2 lambda' y'' + (lambda lambda'^2 + lambda^2 lambda'') y'`
//!   (Eq. 32 prints `2 lambda lambda' y'' + lambda' lambda^2 y''`, which is not the
//!   coefficient `3 lambda^2 lambda'`).
//!
//! Higher orders (snap and beyond, for jets `Jet<V, N>` with `N > 4`) apply the operator
//! `D = lambda d/dtau` to the Taylor polynomial of `y` about the point: `d^k y / dt^k` is the
//! constant term of `D^k y`. `lambda` is taken as the cubic its four entries describe
//! (`lambda''''` enters only from the fifth time derivative on, and is zero for the
//! quadratic and cubic laws of the planner).
// (index loops over derivative orders read like the formulas)
#![allow(clippy::needless_range_loop)]
use crate::{FlatValue, Jet, Scalar};

/// The coefficients `a[k][j]` of `d^k y / dt^k = sum_j a[k][j] d^j y / dtau^j`, `k, j < n`,
/// for `lam = [lambda, lambda', lambda'', lambda''']` (`a[k][k] = lambda^k`; `a[k][0] = 0`
/// for `k > 0`).
fn chain_coefficients<T: Scalar>(lam: [T; 4], n: usize) -> Vec<Vec<T>> {
    // D acts on polynomials in s = tau - tau0 with coefficients p_i (of s^i):
    // lambda(s) = l0 + l1 s + l2 s^2 / 2 + l3 s^3 / 6, D p = lambda p'. The term
    // y^(j) s^j / j! of y contributes to D^k y through the polynomial e_j = s^j / j!.
    let [l0, l1, l2, l3] = lam;
    let (half, sixth) = (T::cst(0.5), T::cst(1.0 / 6.0));
    let mut a = vec![vec![T::zero(); n]; n];
    for j in 0..n {
        // polynomial e_j, degree j
        let fact: f64 = (1..=j).map(|x| x as f64).product();
        let mut p = vec![T::zero(); j + 1];
        p[j] = T::cst(1.0 / fact);
        a[0][j] = p[0];
        for k in 1..n {
            if p.len() <= 1 {
                break;
            }
            // p' then times lambda: degree grows by 1 and falls by 1
            let dp: Vec<T> = (1..p.len()).map(|i| p[i] * T::cst(i as f64)).collect();
            let mut q = vec![T::zero(); dp.len() + 3];
            for (i, &c) in dp.iter().enumerate() {
                q[i] += c * l0;
                q[i + 1] += c * l1;
                q[i + 2] += c * l2 * half;
                q[i + 3] += c * l3 * sixth;
            }
            // only the terms that can reach degree 0 in the remaining n - 1 - k steps count
            q.truncate((n - k).min(q.len()));
            p = q;
            a[k][j] = p[0];
        }
    }
    a
}

/// Map a `tau`-jet to a `t`-jet given `lam = [lambda, lambda', lambda'', lambda''']` at the
/// same point.
pub fn virtual_to_time<T: Scalar, V: FlatValue<T>, const N: usize>(
    y: &Jet<V, N>,
    lam: [T; 4],
) -> Jet<V, N> {
    let [l, l1, l2, _] = lam;
    let mut d = [V::zero(); N];
    d[0] = y.d[0];
    if y.order >= 1 {
        d[1] = y.d[1] * l;
    }
    if y.order >= 2 {
        d[2] = y.d[2] * (l * l) + y.d[1] * (l * l1);
    }
    if y.order >= 3 {
        d[3] = y.d[3] * (l * l * l)
            + y.d[2] * (T::cst(3.0) * l * l * l1)
            + y.d[1] * (l * l1 * l1 + l * l * l2);
    }
    if y.order >= 4 {
        let a = chain_coefficients(lam, y.order + 1);
        for (k, row) in a.iter().enumerate().skip(4) {
            let mut s = V::zero();
            for j in 1..=k {
                s = s + y.d[j] * row[j];
            }
            d[k] = s;
        }
    }
    Jet::new(d, y.order)
}

/// The inverse map: a `t`-jet to a `tau`-jet (used to turn boundary rates into
/// virtual-domain boundary derivatives, Eqs. 25-28).
pub fn time_to_virtual<T: Scalar, V: FlatValue<T>, const N: usize>(
    y: &Jet<V, N>,
    lam: [T; 4],
) -> Jet<V, N> {
    let [l, l1, l2, _] = lam;
    let mut d = [V::zero(); N];
    d[0] = y.d[0];
    if y.order >= 1 {
        d[1] = y.d[1] * l.recip();
    }
    if y.order >= 2 {
        d[2] = (y.d[2] - d[1] * (l * l1)) * (l * l).recip();
    }
    if y.order >= 3 {
        d[3] = (y.d[3] - d[2] * (T::cst(3.0) * l * l * l1) - d[1] * (l * l1 * l1 + l * l * l2))
            * (l * l * l).recip();
    }
    if y.order >= 4 {
        // forward substitution in the triangular chain rule
        let a = chain_coefficients(lam, y.order + 1);
        for k in 4..=y.order {
            let mut s = y.d[k];
            for j in 1..k {
                s = s - d[j] * a[k][j];
            }
            d[k] = s * a[k][k].recip();
        }
    }
    Jet::new(d, y.order)
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::{third_derivative, Dual3_64};

    // y(tau) = sin(2 tau) + tau^3 ; tau(t) defined implicitly by dtau/dt = lambda(tau).
    fn y<D: Scalar>(tau: D) -> D {
        (tau * 2.0).sin() + tau.powi(3)
    }
    fn lambda<D: Scalar>(tau: D) -> D {
        (tau * 0.7).exp() + tau * tau * 0.3 + 0.5
    }

    #[test]
    fn composed_function_matches_num_dual() {
        // tau(t) near t0 from its Taylor series: tau' = lambda, tau'' = lambda lambda', ...
        for &tau0 in &[0.0f64, 0.3, 0.9, 1.0] {
            let (l, l1, l2, _) = third_derivative(lambda, tau0);
            let (y0, y1, y2, y3) = third_derivative(y, tau0);
            // tau(t) Taylor: tau_t = l, tau_tt = l l1, tau_ttt = l (l1^2 + l l2)
            let tau_t = Dual3_64::new(tau0, l, l * l1, l * (l1 * l1 + l * l2));
            let comp = y(tau_t);
            let jet = Jet::new([y0, y1, y2, y3], 3);
            let tj = virtual_to_time(&jet, [l, l1, l2, 0.0]);
            for (k, (a, b)) in
                tj.d.iter()
                    .zip([comp.re, comp.v1, comp.v2, comp.v3])
                    .enumerate()
            {
                assert!(
                    (a - b).abs() < 1e-12 * (1.0 + b.abs()),
                    "order {k}: {a} vs {b}"
                );
            }
            let back = time_to_virtual(&tj, [l, l1, l2, 0.0]);
            for k in 0..4 {
                assert!((back.d[k] - jet.d[k]).abs() < 1e-12 * (1.0 + jet.d[k].abs()));
            }
        }
    }

    /// Truncated polynomial product (degree < n).
    fn mul(a: &[f64], b: &[f64], n: usize) -> Vec<f64> {
        let mut c = vec![0.0; n];
        for (i, x) in a.iter().enumerate() {
            for (j, y) in b.iter().enumerate() {
                if i + j < n {
                    c[i + j] += x * y;
                }
            }
        }
        c
    }

    /// Orders 4 and 5 (snap, crackle) against an exact Taylor-series composition: `tau(t)`
    /// solves `tau_t = lambda(tau)` as a series in `h = t - t0` (Picard iteration, exact to
    /// the truncation for a cubic `lambda`, whose `lambda'''` enters from the snap on), and
    /// `y(tau(t))` is the composition of the two series; its coefficients times `k!` are
    /// the time derivatives.
    #[test]
    fn high_orders_match_the_series_composition() {
        let n = 6;
        let (c0, c1, c2, c3) = (0.7f64, -0.4, 0.9, 0.5);
        let fact = [1.0, 1.0, 2.0, 6.0, 24.0, 120.0];
        for &tau0 in &[0.0f64, 0.35, 1.0] {
            let lam = [
                c0 + c1 * tau0 + c2 * tau0 * tau0 + c3 * tau0.powi(3),
                c1 + 2.0 * c2 * tau0 + 3.0 * c3 * tau0 * tau0,
                2.0 * c2 + 6.0 * c3 * tau0,
                6.0 * c3,
            ];
            // u(h) = tau(t0 + h) - tau0:
            // u' = lambda(tau0 + u) = lam0 + lam1 u + lam2/2 u^2 + lam3/6 u^3
            let mut u = vec![0.0; n];
            for _ in 0..n + 1 {
                let u2 = mul(&u, &u, n);
                let u3 = mul(&u2, &u, n);
                let rhs: Vec<f64> = (0..n)
                    .map(|k| {
                        (if k == 0 { lam[0] } else { 0.0 })
                            + lam[1] * u[k]
                            + 0.5 * lam[2] * u2[k]
                            + lam[3] / 6.0 * u3[k]
                    })
                    .collect();
                let mut next = vec![0.0; n];
                for k in 1..n {
                    next[k] = rhs[k - 1] / k as f64;
                }
                u = next;
            }
            // y(tau0 + u) = sum_j y_j u^j / j! with exact derivatives of sin(2 tau) + tau^3
            let (s2, c2x) = ((2.0 * tau0).sin(), (2.0 * tau0).cos());
            let yd = [
                s2 + tau0.powi(3),
                2.0 * c2x + 3.0 * tau0 * tau0,
                -4.0 * s2 + 6.0 * tau0,
                -8.0 * c2x + 6.0,
                16.0 * s2,
                32.0 * c2x,
            ];
            let mut comp = vec![0.0; n];
            let mut power = vec![0.0; n];
            power[0] = 1.0;
            for j in 0..n {
                for k in 0..n {
                    comp[k] += yd[j] / fact[j] * power[k];
                }
                power = mul(&power, &u, n);
            }
            let tj = virtual_to_time(&Jet::new(yd, 5), lam);
            for k in 0..n {
                let want = comp[k] * fact[k];
                assert!(
                    (tj.d[k] - want).abs() < 1e-12 * (1.0 + want.abs()),
                    "tau0 {tau0} order {k}: {} vs {want}",
                    tj.d[k]
                );
            }
            let back = time_to_virtual(&tj, lam);
            for k in 0..n {
                assert!(
                    (back.d[k] - yd[k]).abs() < 1e-11 * (1.0 + yd[k].abs()),
                    "k {k}"
                );
            }
        }
    }

    #[test]
    fn printed_eq21_is_wrong() {
        // the paper's y_tt = y'' l^2 + y' l' differs from the composition when l != 1
        let tau0 = 0.4f64;
        let (l, l1, l2, _) = third_derivative(lambda, tau0);
        let (y0, y1, y2, y3) = third_derivative(y, tau0);
        let tj = virtual_to_time(&Jet::new([y0, y1, y2, y3], 3), [l, l1, l2, 0.0]);
        let printed = y2 * l * l + y1 * l1;
        assert!((printed - tj.d[2]).abs() > 1e-3);
    }
}
