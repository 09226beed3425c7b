//! A fast evaluator of `q, q', q''` of a [`QuatBezier`] at many points with precomputed
//! cumulative bases ([`PreparedCurve`]): the inner loop of the planners' evaluations (the
//! slew's torque at every evaluation point; over dual numbers for the Jacobians and
//! Hessians that differentiate through it).
//!
//! Same mathematics as [`QuatBezier::jet`] (and tested against it), arranged for speed:
//! each factor's unit axis `u_i` and half angle rate `h_i = |omega_i| / 2` are computed once
//! per curve, so a factor costs one `sin_cos` per point (`E = [s u, c]`,
//! `E W = [c h u, -s h]`); the Leibniz recurrence of the prefix jet is written with five
//! quaternion products instead of six (`E' = b1 E W`, `E'' = b2 E W - h^2 b1^2 E`); and
//! factors that are structurally the identity (`omega_1 = 0` when `w0 = 0`, `omega_n = 0`
//! when `wf = 0`) are skipped.
use crate::exp_log::exp;
use crate::{Quat, QuatBezier};
use flatness_core::Scalar;

struct Factor<T> {
    index: usize,
    omega: [T; 3],
    /// `(u, h)` when `|omega|` is not tiny.
    axis: Option<([T; 3], T)>,
    rho: T,
}

/// A curve prepared for repeated order-2 evaluation.
pub struct PreparedCurve<T> {
    q0: Quat<T>,
    factors: Vec<Factor<T>>,
}

impl<T: Scalar> PreparedCurve<T> {
    /// Prepare `curve`, skipping the factors flagged in `identity` (which must be exactly
    /// the identity rotation with zero derivatives).
    pub fn new(curve: &QuatBezier<T>, identity: &[bool]) -> Self {
        let factors = curve
            .omega()
            .iter()
            .enumerate()
            .filter(|(i, _)| !identity.get(*i).copied().unwrap_or(false))
            .map(|(index, &w)| {
                let n2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
                let rho = n2 * T::cst(0.25);
                let axis = if n2.re() > 1e-12 {
                    let n = n2.sqrt();
                    Some(([w[0] / n, w[1] / n, w[2] / n], n * T::cst(0.5)))
                } else {
                    None
                };
                Factor {
                    index,
                    omega: w,
                    axis,
                    rho,
                }
            })
            .collect();
        Self {
            q0: curve.q0(),
            factors,
        }
    }

    /// `[q, q', q'']` with the cumulative basis of one grid point.
    pub fn jet2(&self, basis: &[[f64; 4]]) -> [Quat<T>; 3] {
        let zero = Quat::new(T::zero(), T::zero(), T::zero(), T::zero());
        let (mut p0, mut p1, mut p2) = (self.q0, zero, zero);
        let mut first = true;
        for f in &self.factors {
            let [b0, b1, b2, _] = basis[f.index];
            let (e, ew) = match f.axis {
                Some((u, h)) => {
                    let (s, c) = (h * T::cst(b0)).sin_cos();
                    (
                        Quat::new(u[0] * s, u[1] * s, u[2] * s, c),
                        Quat::new(u[0] * (c * h), u[1] * (c * h), u[2] * (c * h), -(s * h)),
                    )
                }
                None => {
                    let w = f.omega;
                    let e = exp([w[0] * T::cst(b0), w[1] * T::cst(b0), w[2] * T::cst(b0)]);
                    let half = T::cst(0.5);
                    (e, e * Quat::pure([w[0] * half, w[1] * half, w[2] * half]))
                }
            };
            let n0 = p0 * e;
            let a = p0 * ew;
            let (n1, n2) = if first {
                // (the prefix is the constant q0: its derivatives are zero)
                (
                    a * T::cst(b1),
                    a * T::cst(b2) - n0 * (f.rho * T::cst(b1 * b1)),
                )
            } else {
                (
                    p1 * e + a * T::cst(b1),
                    p2 * e + p1 * ew * T::cst(2.0 * b1) + a * T::cst(b2)
                        - n0 * (f.rho * T::cst(b1 * b1)),
                )
            };
            first = false;
            p0 = n0;
            p1 = n1;
            p2 = n2;
        }
        [p0, p1, p2]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bernstein::cumulative;
    use nalgebra::{Const, U1};
    use num_dual::{Derivative, DualSVec64};

    #[test]
    fn prepared_jet_equals_the_reference_jet() {
        let omega = vec![
            [0.0, 0.0, 0.0],
            [0.3, -0.2, 1.1],
            [1e-8, 0.0, 0.0],
            [-0.5, 0.9, 0.2],
            [0.0, 0.0, 0.0],
        ];
        let q0 = crate::exp_log::exp([0.2, 0.1, -0.3]);
        let curve = QuatBezier::new(q0, omega).unwrap();
        let prep = PreparedCurve::new(&curve, &[true, false, false, false, true]);
        for &tau in &[0.0, 0.13, 0.5, 0.97, 1.0] {
            let b = cumulative(5, tau);
            let got = prep.jet2(&b);
            let want = curve.jet(tau, 2);
            for k in 0..3 {
                assert!(
                    (got[k] - want.d[k]).norm_sq().sqrt() < 1e-14,
                    "tau {tau} order {k}"
                );
            }
        }
        // with dual numbers: derivatives w.r.t. a parameter of the control points agree
        let x = DualSVec64::<1>::new(0.7, Derivative::derivative_generic(Const::<1>, U1, 0));
        let w = vec![
            [x * 0.0; 3],
            [x, x * 0.5, -x],
            [x * 0.0 + 0.2, x * 0.1, x * 0.0],
            [x * x, x * 0.0, x * 0.3],
            [x * 0.0; 3],
        ];
        let curve = QuatBezier::new(Quat::identity(), w).unwrap();
        let prep = PreparedCurve::new(&curve, &[true, false, false, false, true]);
        let b = cumulative(5, 0.4);
        let got = prep.jet2(&b);
        let want = curve.jet_with_basis(&b, 2);
        for k in 0..3 {
            let d = got[k] - want.d[k];
            for c in d.to_array() {
                assert!(c.re.abs() < 1e-14);
                assert!(c.eps.unwrap_generic(Const::<1>, U1)[0].abs() < 1e-13);
            }
        }
    }
}
