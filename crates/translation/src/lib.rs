//! # translation
//!
//! Translational flat outputs for IDVD: a position `r(tau)` in `R^D` as a polynomial in the
//! virtual argument, matched to position and time derivatives at both ends for a given speed
//! law, and two inverse-dynamics models: a point mass in an inertial frame and the
//! Clohessy-Wiltshire (Hill) relative motion used for rendezvous.
//!
//! ```
//! use flatness_core::{speed_law::Eq36, time_map::virtual_to_time, InverseDynamics, SpeedLaw};
//! use nalgebra::Vector3;
//! use translation::{match_boundary, ClohessyWiltshire, EndPoint};
//!
//! let p = [0.2, 0.0, 0.0]; // lambda = 0.2: t_f = 5
//! let start = EndPoint { derivatives: vec![Vector3::new(-10.0, 0.0, 0.0), Vector3::zeros()] };
//! let end = EndPoint { derivatives: vec![Vector3::zeros(), Vector3::zeros()] };
//! let curve = match_boundary(&start, &end, &Eq36.taylor(&p, 0.0, 2), &Eq36.taylor(&p, 1.0, 2)).unwrap();
//! let cw = ClohessyWiltshire { mean_motion: 0.0011 };
//! let y = virtual_to_time(&curve.jet(0.5, 2), Eq36.lambda(&p, 0.5));
//! let (_x, u): (_, Vector3<f64>) = cw.inverse_dynamics(&y).unwrap();
//! assert!(u.norm().is_finite());
//! ```
#![warn(missing_docs)]
// Per-axis loops `for i in 0..3` over several arrays read like the equations.
#![allow(clippy::needless_range_loop)]
pub mod docking;
pub mod plan;
pub mod reference;
pub mod transfer;
pub use plan::{solve, TransferCheck, TransferSettings, TransferSolution};
pub use transfer::{Dynamics, KeepOut, Transfer, TransferError, TransferProblem};

use flatness_core::flat_output::check_tau;
use flatness_core::{series, CoreError, FlatOutput, InverseDynamics, Jet, Scalar};
use nalgebra::{DMatrix, SVector, Vector3};

/// `r(tau) = sum_k c_k tau^k` with vector coefficients.
#[derive(Debug, Clone, PartialEq)]
pub struct PolynomialCurve<T: Scalar, const D: usize> {
    coeffs: Vec<SVector<T, D>>,
}

impl<T: Scalar, const D: usize> PolynomialCurve<T, D> {
    /// From power-basis coefficients (at least one).
    pub fn new(coeffs: Vec<SVector<T, D>>) -> Result<Self, CoreError> {
        if coeffs.is_empty() {
            return Err(CoreError::BadGrid(
                "a polynomial needs at least one coefficient".into(),
            ));
        }
        if coeffs
            .iter()
            .flat_map(|c| c.iter())
            .any(|x| !x.re().is_finite())
        {
            return Err(CoreError::NotFinite("polynomial coefficient"));
        }
        Ok(Self { coeffs })
    }
    /// The power-basis coefficients.
    pub fn coefficients(&self) -> &[SVector<T, D>] {
        &self.coeffs
    }
    /// Value and derivatives up to `order` (<= 3) by Horner's scheme; unchecked `tau`.
    pub fn jet(&self, tau: T, order: usize) -> Jet<SVector<T, D>> {
        let order = order.min(3);
        let z = SVector::<T, D>::from_element(T::zero());
        let mut d = [z; 4];
        for c in self.coeffs.iter().rev() {
            for k in (1..=order).rev() {
                d[k] = d[k] * tau + d[k - 1] * T::cst(k as f64);
            }
            d[0] = d[0] * tau + *c;
        }
        Jet::new(d, order)
    }
}

impl<T: Scalar, const D: usize> FlatOutput<T> for PolynomialCurve<T, D> {
    type Value = SVector<T, D>;
    fn max_order(&self) -> usize {
        3
    }
    fn eval(&self, tau: T, order: usize) -> Result<Jet<Self::Value>, CoreError> {
        check_tau(tau, order, 3)?;
        Ok(self.jet(tau, order))
    }
}

/// Position and its time derivatives at one end: `derivatives[0]` the position,
/// `[1]` the velocity, `[2]` the acceleration, ...
#[derive(Debug, Clone, PartialEq)]
pub struct EndPoint<T: Scalar, const D: usize> {
    /// `d^j r / dt^j`, `j = 0..m`.
    pub derivatives: Vec<SVector<T, D>>,
}

/// The polynomial of degree `2m - 1` that meets `m` time derivatives (position included)
/// at each end, for a speed law with Taylor coefficients `lambda0` about `tau = 0` and
/// `lambda1` about `tau = 1` (each at least `m - 1` long).
pub fn match_boundary<T: Scalar, const D: usize>(
    start: &EndPoint<T, D>,
    end: &EndPoint<T, D>,
    lambda0: &[T],
    lambda1: &[T],
) -> Result<PolynomialCurve<T, D>, CoreError> {
    let m = start.derivatives.len();
    if m == 0 || end.derivatives.len() != m {
        return Err(CoreError::BadGrid(
            "both ends need the same nonzero number of derivatives".into(),
        ));
    }
    if lambda0.len() + 1 < m || lambda1.len() + 1 < m || lambda0.is_empty() || lambda1.is_empty() {
        return Err(CoreError::ParameterCount {
            expected: m.saturating_sub(1).max(1),
            got: lambda0.len().min(lambda1.len()),
        });
    }
    let positive = |x: f64| x > 0.0;
    if !positive(lambda0[0].re()) || !positive(lambda1[0].re()) {
        return Err(CoreError::SpeedLawNotPositive {
            min: lambda0[0].re().min(lambda1[0].re()),
            at: 0.0,
        });
    }
    let fact = |j: usize| (1..=j).map(|x| x as f64).product::<f64>();
    // Taylor coefficients in t, then in tau (start) and in sigma = 1 - tau (end)
    let a_t: Vec<SVector<T, D>> = (0..m)
        .map(|j| start.derivatives[j] * T::cst(1.0 / fact(j)))
        .collect();
    let b_t: Vec<SVector<T, D>> = (0..m)
        .map(|j| end.derivatives[j] * T::cst(if j % 2 == 0 { 1.0 } else { -1.0 } / fact(j)))
        .collect();
    let lam_s: Vec<T> = lambda1
        .iter()
        .enumerate()
        .map(|(j, &l)| if j % 2 == 0 { l } else { -l })
        .collect();
    let t0 = series::time_of_virtual(&lambda0[..lambda0.len().min(m)], m);
    let t1 = series::time_of_virtual(&lam_s[..lam_s.len().min(m)], m);
    let a = series::compose(&a_t, &t0, m);
    let bs = series::compose(&b_t, &t1, m);
    // coefficients in powers of (tau - 1): b_j = (-1)^j bs_j
    let b: Vec<SVector<T, D>> = bs
        .iter()
        .enumerate()
        .map(|(j, v)| if j % 2 == 0 { *v } else { -*v })
        .collect();
    // c_j = a_j (j < m); sum_{k} C(k, j) c_k = b_j for j < m
    let binom = |n: usize, k: usize| {
        if k > n {
            0.0
        } else {
            (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
        }
    };
    let mat = DMatrix::from_fn(m, m, |j, k| binom(m + k, j));
    let inv = mat
        .try_inverse()
        .ok_or_else(|| CoreError::BadGrid("singular Hermite system".into()))?;
    let rhs: Vec<SVector<T, D>> = (0..m)
        .map(|j| (0..m).fold(b[j], |acc, k| acc - a[k] * T::cst(binom(k, j))))
        .collect();
    let mut coeffs = a.clone();
    for r in 0..m {
        let z = SVector::<T, D>::from_element(T::zero());
        coeffs.push((0..m).fold(z, |acc, j| acc + rhs[j] * T::cst(inv[(r, j)])));
    }
    PolynomialCurve::new(coeffs)
}

/// State columns of the translational models.
const POSITION_VELOCITY: [&str; 6] = ["x", "y", "z", "vx", "vy", "vz"];

fn names(n: &[&str]) -> Vec<String> {
    n.iter().map(|s| s.to_string()).collect()
}

/// A point mass in an inertial frame: `F = m r_tt`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointMass {
    /// Mass.
    pub mass: f64,
}

/// Clohessy-Wiltshire (Hill) relative motion about a circular orbit of mean motion `n`
/// (x radial, y along-track, z cross-track), control = specific force:
/// `u = [x_tt - 3 n^2 x - 2 n y_t, y_tt + 2 n x_t, z_tt + n^2 z]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClohessyWiltshire {
    /// Mean motion of the reference orbit (rad/s).
    pub mean_motion: f64,
}

impl<T: Scalar> InverseDynamics<T> for PointMass {
    type Flat = Vector3<T>;
    type State = (Vector3<T>, Vector3<T>);
    type Control = Vector3<T>;
    fn required_order(&self) -> usize {
        2
    }
    fn state_names(&self) -> Vec<String> {
        names(&POSITION_VELOCITY)
    }
    fn control_names(&self) -> Vec<String> {
        names(&["Fx", "Fy", "Fz"])
    }
    fn inverse_dynamics(
        &self,
        y: &Jet<Vector3<T>>,
    ) -> Result<(Self::State, Vector3<T>), CoreError> {
        Ok(((y.d[0], y.d[1]), y.d[2] * T::cst(self.mass)))
    }
}

impl<T: Scalar> InverseDynamics<T> for ClohessyWiltshire {
    type Flat = Vector3<T>;
    type State = (Vector3<T>, Vector3<T>);
    type Control = Vector3<T>;
    fn required_order(&self) -> usize {
        2
    }
    fn state_names(&self) -> Vec<String> {
        names(&POSITION_VELOCITY)
    }
    fn control_names(&self) -> Vec<String> {
        names(&["ux", "uy", "uz"])
    }
    fn inverse_dynamics(
        &self,
        y: &Jet<Vector3<T>>,
    ) -> Result<(Self::State, Vector3<T>), CoreError> {
        let n = T::cst(self.mean_motion);
        let (r, v, a) = (y.d[0], y.d[1], y.d[2]);
        let u = Vector3::new(
            a[0] - T::cst(3.0) * n * n * r[0] - T::cst(2.0) * n * v[1],
            a[1] + T::cst(2.0) * n * v[0],
            a[2] + n * n * r[2],
        );
        Ok(((r, v), u))
    }
}

impl ClohessyWiltshire {
    /// Forward CW dynamics for the state `[x, y, z, vx, vy, vz]` under control `u`.
    pub fn state_derivative(&self, x: &[f64], u: [f64; 3], dx: &mut [f64]) {
        let n = self.mean_motion;
        dx[..3].copy_from_slice(&x[3..6]);
        dx[3] = 3.0 * n * n * x[0] + 2.0 * n * x[4] + u[0];
        dx[4] = -2.0 * n * x[3] + u[1];
        dx[5] = -n * n * x[2] + u[2];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flatness_core::integrate::{integrate, Tolerances};
    use flatness_core::speed_law::Eq36;
    use flatness_core::time_map::virtual_to_time;
    use flatness_core::SpeedLaw;

    #[test]
    fn matched_polynomial_meets_boundary_and_cw_round_trip() {
        let p = [0.02, 0.01, -0.005];
        let start = EndPoint {
            derivatives: vec![
                Vector3::new(-50.0, 10.0, 5.0),
                Vector3::new(0.1, -0.2, 0.0),
                Vector3::new(0.0, 0.001, 0.0),
            ],
        };
        let end = EndPoint {
            derivatives: vec![
                Vector3::new(-1.0, 0.0, 0.0),
                Vector3::new(0.05, 0.0, 0.0),
                Vector3::zeros(),
            ],
        };
        let curve = match_boundary(
            &start,
            &end,
            &Eq36.taylor(&p, 0.0, 3),
            &Eq36.taylor(&p, 1.0, 3),
        )
        .unwrap();
        for (tau, e) in [(0.0, &start), (1.0, &end)] {
            let y = virtual_to_time(&curve.jet(tau, 3), Eq36.lambda(&p, tau));
            for j in 0..3 {
                assert!(
                    (y.d[j] - e.derivatives[j]).norm() < 1e-9 * (1.0 + e.derivatives[j].norm()),
                    "tau {tau} j {j}"
                );
            }
        }
        let cw = ClohessyWiltshire {
            mean_motion: 0.0011,
        };
        let tf = Eq36.final_time(&p);
        let tau_of = |t: f64| {
            let mut tau = t / tf;
            for _ in 0..60 {
                let f = Eq36.time(&p, tau) - t;
                tau = (tau - f * Eq36.lambda(&p, tau)[0]).clamp(0.0, 1.0);
            }
            tau
        };
        let u_at = |t: f64| {
            let tau = tau_of(t);
            let (_, u) = cw
                .inverse_dynamics(&virtual_to_time(&curve.jet(tau, 2), Eq36.lambda(&p, tau)))
                .unwrap();
            [u[0], u[1], u[2]]
        };
        let x0: Vec<f64> = start.derivatives[0]
            .iter()
            .chain(start.derivatives[1].iter())
            .copied()
            .collect();
        let xf = integrate(
            |t, x, dx| cw.state_derivative(x, u_at(t), dx),
            0.0,
            &x0,
            tf,
            Tolerances::default(),
        )
        .unwrap();
        for i in 0..3 {
            assert!((xf[i] - end.derivatives[0][i]).abs() < 1e-6);
            assert!((xf[3 + i] - end.derivatives[1][i]).abs() < 1e-8);
        }
    }
}
