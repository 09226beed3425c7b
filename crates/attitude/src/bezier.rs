//! The quaternion Bezier curve of Eq. 7 (Kim, Kim & Shin 1995), of any order `n`:
//! `q(tau) = q0 (x) prod_{i=1}^{n} exp(omega_i beta_{i,n}(tau))`, `omega_i = log(q~_{i-1}^{-1} q~_i)`.
//!
//! Derivatives are hand-derived (Eqs. 15-16 and their third-order analogue) in the form
//! the paper's own half-angle exp needs: with `W_i = [omega_i / 2, 0]` (not `[omega_i, 0]`:
//! errata item 3) and `E_i = exp(omega_i beta_i)`,
//! `E_i' = E_i W_i beta_i'`, `E_i'' = E_i (W_i^2 beta_i'^2 + W_i beta_i'')`,
//! `E_i''' = E_i (W_i^3 beta_i'^3 + 3 W_i^2 beta_i' beta_i'' + W_i beta_i''')`, where
//! `W_i^2 = -|omega_i|^2 / 4` is real. The product rule is applied along the prefix
//! product `P_k = P_{k-1} E_k` (Leibniz on jets), so one point costs O(n) quaternion
//! products per derivative order instead of the O(n^order) terms of the expanded sums.
use crate::bernstein::cumulative;
use crate::exp_log::{exp, log};
use crate::{AttitudeError, Quat};
use flatness_core::flat_output::check_tau;
use flatness_core::{CoreError, FlatOutput, Jet, Scalar};

/// A quaternion Bezier curve of order `n = omega.len()`, generic over the scalar.
#[derive(Debug, Clone, PartialEq)]
pub struct QuatBezier<T> {
    q0: Quat<T>,
    omega: Vec<[T; 3]>,
}

impl<T: Scalar> QuatBezier<T> {
    /// From the start attitude and the rotation vectors `omega_1..omega_n`.
    pub fn new(q0: Quat<T>, omega: Vec<[T; 3]>) -> Result<Self, AttitudeError> {
        if omega.is_empty() {
            return Err(AttitudeError::TooFewControlPoints);
        }
        let n0 = q0.norm_sq().re().sqrt();
        if !n0.is_finite() {
            return Err(AttitudeError::NotFinite("q0"));
        }
        if (n0 - 1.0).abs() > 1e-9 {
            return Err(AttitudeError::NotUnit {
                name: "q0",
                norm: n0,
            });
        }
        if omega.iter().flatten().any(|w| !w.re().is_finite()) {
            return Err(AttitudeError::NotFinite("omega"));
        }
        Ok(Self { q0, omega })
    }

    /// From control points `q~_0..q~_n` (unit quaternions). Consecutive points are put in
    /// one hemisphere (`q~_{i-1} . q~_i >= 0`, flipping signs) so that each `omega_i` is the
    /// short rotation; the curve is unchanged as an attitude history.
    pub fn from_control_points(points: &[Quat<T>]) -> Result<Self, AttitudeError> {
        if points.len() < 2 {
            return Err(AttitudeError::TooFewControlPoints);
        }
        let mut prev = points[0];
        let mut omega = Vec::with_capacity(points.len() - 1);
        for p in &points[1..] {
            let nn = p.norm_sq().re().sqrt();
            if !nn.is_finite() {
                return Err(AttitudeError::NotFinite("control point"));
            }
            if (nn - 1.0).abs() > 1e-9 {
                return Err(AttitudeError::NotUnit {
                    name: "control point",
                    norm: nn,
                });
            }
            let p = if prev.dot(p).re() < 0.0 { -*p } else { *p };
            omega.push(log(prev.conj() * p)?);
            prev = p;
        }
        Self::new(points[0], omega)
    }

    /// The order `n` (number of rotations).
    pub fn order(&self) -> usize {
        self.omega.len()
    }

    /// The start attitude `q~_0`.
    pub fn q0(&self) -> Quat<T> {
        self.q0
    }

    /// The rotation vectors `omega_1..omega_n` (Eq. 8).
    pub fn omega(&self) -> &[[T; 3]] {
        &self.omega
    }

    /// Control points `q~_i = q~_{i-1} exp(omega_i)`, `i = 0..=n`.
    pub fn control_points(&self) -> Vec<Quat<T>> {
        let mut out = vec![self.q0];
        for w in &self.omega {
            let last = *out.last().unwrap_or(&self.q0);
            out.push(last * exp(*w));
        }
        out
    }

    /// `q(tau)` by the product of Eq. 7 alone (no derivative formulas): with a dual `tau`
    /// this is what num-dual differentiates to check [`QuatBezier::jet`].
    pub fn value(&self, tau: T) -> Quat<T> {
        let b = cumulative(self.order(), tau);
        let mut q = self.q0;
        for (w, bi) in self.omega.iter().zip(&b) {
            q = q * exp([w[0] * bi[0], w[1] * bi[0], w[2] * bi[0]]);
        }
        q
    }

    /// `q, q', q'', q'''` at `tau` (derivatives above `order` are left zero). Unchecked
    /// variant of [`FlatOutput::eval`] for hot loops: `tau` should lie in `[0, 1]`.
    pub fn jet(&self, tau: T, order: usize) -> Jet<Quat<T>> {
        let b = cumulative(self.order(), tau);
        self.jet_from_basis(order, |i| b[i])
    }

    /// Like [`QuatBezier::jet`] with a precomputed cumulative basis
    /// (`beta_i, beta_i', beta_i'', beta_i'''` of [`crate::bernstein::cumulative`]) at a fixed
    /// `tau`: planners evaluate many curves on one grid.
    pub fn jet_with_basis(&self, basis: &[[f64; 4]], order: usize) -> Jet<Quat<T>> {
        self.jet_from_basis(order, |i| basis[i].map(T::cst))
    }

    fn jet_from_basis(&self, order: usize, basis: impl Fn(usize) -> [T; 4]) -> Jet<Quat<T>> {
        let order = order.min(3);
        let zero = Quat::new(T::zero(), T::zero(), T::zero(), T::zero());
        let mut p = [self.q0, zero, zero, zero];
        for (i, w) in self.omega.iter().enumerate() {
            let bi = basis(i);
            let [_, b1, b2, b3] = bi;
            let e = exp([w[0] * bi[0], w[1] * bi[0], w[2] * bi[0]]);
            if order == 0 {
                p[0] = p[0] * e;
                continue;
            }
            let half = T::cst(0.5);
            let ew = e * Quat::pure([w[0] * half, w[1] * half, w[2] * half]);
            let rho = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]) * T::cst(0.25);
            // E^(k) = a_k (E W) + b_k E
            let e1 = ew * b1;
            let e2 = ew * b2 - e * (rho * b1 * b1);
            let three = T::cst(3.0);
            let two = T::cst(2.0);
            let n3 = if order >= 3 {
                let e3 = ew * (b3 - rho * b1 * b1 * b1) - e * (three * rho * b1 * b2);
                p[3] * e + p[2] * e1 * three + p[1] * e2 * three + p[0] * e3
            } else {
                zero
            };
            let n2 = if order >= 2 {
                p[2] * e + p[1] * e1 * two + p[0] * e2
            } else {
                zero
            };
            let n1 = p[1] * e + p[0] * e1;
            p = [p[0] * e, n1, n2, n3];
        }
        Jet::new(p, order)
    }

    /// Lift an `f64` curve to another scalar (constant derivative parts).
    pub fn lift<D: Scalar>(&self) -> QuatBezier<D> {
        QuatBezier {
            q0: Quat::from_f64(self.q0.re()),
            omega: self
                .omega
                .iter()
                .map(|w| [D::cst(w[0].re()), D::cst(w[1].re()), D::cst(w[2].re())])
                .collect(),
        }
    }
}

impl<T: Scalar> FlatOutput<T> for QuatBezier<T> {
    type Value = Quat<T>;
    fn max_order(&self) -> usize {
        3
    }
    fn eval(&self, tau: T, order: usize) -> Result<Jet<Quat<T>>, CoreError> {
        check_tau(tau, order, 3)?;
        Ok(self.jet(tau, order))
    }
}
