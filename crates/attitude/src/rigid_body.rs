//! Rigid-body attitude dynamics (Eqs. 1-3) and their inverse (Eqs. 22-23 corrected).
use crate::quaternion::{cross, dot3};
use crate::{AttitudeError, Quat};
use flatness_core::{Components, CoreError, InverseDynamics, Jet, Scalar};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// A rigid body with a symmetric positive-definite inertia matrix (body axes).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RigidBody {
    inertia: [[f64; 3]; 3],
    inverse: [[f64; 3]; 3],
}

impl RigidBody {
    /// From a full inertia matrix; rejects NaN, asymmetry (> 1e-12 relative) and
    /// matrices that are not positive definite.
    pub fn new(inertia: [[f64; 3]; 3]) -> Result<Self, AttitudeError> {
        if inertia.iter().flatten().any(|x| !x.is_finite()) {
            return Err(AttitudeError::NotFinite("inertia"));
        }
        let m = Matrix3::from_fn(|i, j| inertia[i][j]);
        let scale = m.abs().max();
        if (m - m.transpose()).abs().max() > 1e-12 * scale {
            return Err(AttitudeError::Inertia("not symmetric".into()));
        }
        let Some(ch) = m.cholesky() else {
            return Err(AttitudeError::Inertia("not positive definite".into()));
        };
        let inv = ch.inverse();
        Ok(Self {
            inertia,
            inverse: std::array::from_fn(|i| std::array::from_fn(|j| inv[(i, j)])),
        })
    }

    /// Principal-axis body `diag(Ixx, Iyy, Izz)` (the paper's case).
    pub fn principal(d: [f64; 3]) -> Result<Self, AttitudeError> {
        if d.iter().any(|x| !x.is_finite()) {
            return Err(AttitudeError::NotFinite("inertia"));
        }
        if d.iter().any(|&x| x <= 0.0) {
            return Err(AttitudeError::Inertia(format!(
                "principal moments must be positive, got {d:?}"
            )));
        }
        Self::new([[d[0], 0.0, 0.0], [0.0, d[1], 0.0], [0.0, 0.0, d[2]]])
    }

    /// The inertia matrix.
    pub fn inertia(&self) -> [[f64; 3]; 3] {
        self.inertia
    }

    /// `I v` for a vector over any scalar.
    pub fn apply<T: Scalar>(&self, v: [T; 3]) -> [T; 3] {
        std::array::from_fn(|i| {
            v[0] * T::cst(self.inertia[i][0])
                + v[1] * T::cst(self.inertia[i][1])
                + v[2] * T::cst(self.inertia[i][2])
        })
    }

    /// Torque for a rate and angular acceleration, `T = I alpha + omega x I omega` (Eq. 1).
    /// Eq. 23 prints `T_x = alpha_x + ...`; the factor `I_xx` (etc.) is needed for Case 2.
    pub fn torque<T: Scalar>(&self, omega: [T; 3], alpha: [T; 3]) -> [T; 3] {
        let ia = self.apply(alpha);
        let g = cross(omega, self.apply(omega));
        [ia[0] + g[0], ia[1] + g[1], ia[2] + g[2]]
    }

    /// Torque rate `dT/dt = I jerk + alpha x I omega + omega x I alpha`.
    pub fn torque_rate<T: Scalar>(&self, omega: [T; 3], alpha: [T; 3], jerk: [T; 3]) -> [T; 3] {
        let ij = self.apply(jerk);
        let a = cross(alpha, self.apply(omega));
        let b = cross(omega, self.apply(alpha));
        [
            ij[0] + a[0] + b[0],
            ij[1] + a[1] + b[1],
            ij[2] + a[2] + b[2],
        ]
    }

    /// Euler's equations (Eq. 2) over any scalar (for the transcriptions' dual numbers).
    pub fn euler<T: Scalar>(&self, omega: [T; 3], torque: [T; 3]) -> [T; 3] {
        let g = cross(omega, self.apply(omega));
        let r = [torque[0] - g[0], torque[1] - g[1], torque[2] - g[2]];
        std::array::from_fn(|i| {
            r[0] * T::cst(self.inverse[i][0])
                + r[1] * T::cst(self.inverse[i][1])
                + r[2] * T::cst(self.inverse[i][2])
        })
    }

    /// Euler's equations (Eq. 2): `omega_t = I^{-1} (T - omega x I omega)`.
    pub fn angular_acceleration(&self, omega: [f64; 3], torque: [f64; 3]) -> [f64; 3] {
        let g = cross(omega, self.apply(omega));
        let r = [torque[0] - g[0], torque[1] - g[1], torque[2] - g[2]];
        std::array::from_fn(|i| dot3(self.inverse[i], r))
    }

    /// Right-hand side of kinematics (Eq. 3) and dynamics (Eq. 2) for the state
    /// `x = [q1, q2, q3, q4, wx, wy, wz]`.
    pub fn state_derivative(&self, x: &[f64], torque: [f64; 3], dx: &mut [f64]) {
        let q = Quat::new(x[0], x[1], x[2], x[3]);
        let w = [x[4], x[5], x[6]];
        let qd = q * Quat::pure(w) * 0.5;
        dx[..4].copy_from_slice(&qd.to_array());
        dx[4..7].copy_from_slice(&self.angular_acceleration(w, torque));
    }
}

/// Body rate, angular acceleration and jerk recovered from a time-domain quaternion jet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyRates<T> {
    /// `omega = 2 vec(q^{-1} q_t)` (Eq. 22).
    pub omega: [T; 3],
    /// `alpha = 2 vec(q^{-1} q_tt)` (Eq. 22; the real part is `-|omega|^2 / 2`).
    pub alpha: [T; 3],
    /// `jerk = 2 vec(q^{-1} q_ttt - W A / 2 - A W / 4 - W^3 / 8)`, `W, A` = `[omega,0], [alpha,0]`
    /// (zero when the jet is of order < 3).
    pub jerk: [T; 3],
}

/// Invert the kinematics (Eq. 3) along a time-domain jet `q, q_t, q_tt, q_ttt`.
pub fn body_rates<T: Scalar>(y: &Jet<Quat<T>>) -> BodyRates<T> {
    let qi = y.d[0].conj();
    let two = T::cst(2.0);
    let omega = (qi * y.d[1]).vec().map(|x| x * two);
    let alpha = (qi * y.d[2]).vec().map(|x| x * two);
    let jerk = if y.order >= 3 {
        let w = Quat::pure(omega);
        let a = Quat::pure(alpha);
        let r =
            qi * y.d[3] - w * a * T::cst(0.5) - a * w * T::cst(0.25) - w * w * w * T::cst(0.125);
        r.vec().map(|x| x * two)
    } else {
        [T::zero(); 3]
    };
    BodyRates { omega, alpha, jerk }
}

/// Attitude state at one instant: `q`, `omega`, and `alpha` (reported with the state).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeState<T> {
    /// Attitude quaternion.
    pub q: Quat<T>,
    /// Body rate.
    pub omega: [T; 3],
    /// Angular acceleration.
    pub alpha: [T; 3],
}

impl<T: Scalar> Components for AttitudeState<T> {
    fn write(&self, out: &mut Vec<f64>) {
        self.q.write(out);
        out.extend(self.omega.iter().chain(&self.alpha).map(|x| x.re()));
    }
}

impl<T: Scalar> InverseDynamics<T> for RigidBody {
    type Flat = Quat<T>;
    type State = AttitudeState<T>;
    type Control = Vector3<T>;
    fn required_order(&self) -> usize {
        2
    }
    fn state_names(&self) -> Vec<String> {
        ["q1", "q2", "q3", "q4", "wx", "wy", "wz", "ax", "ay", "az"]
            .map(String::from)
            .to_vec()
    }
    fn control_names(&self) -> Vec<String> {
        ["Tx", "Ty", "Tz"].map(String::from).to_vec()
    }
    fn inverse_dynamics(
        &self,
        y: &Jet<Quat<T>>,
    ) -> Result<(AttitudeState<T>, Vector3<T>), CoreError> {
        let r = body_rates(y);
        let t = self.torque(r.omega, r.alpha);
        Ok((
            AttitudeState {
                q: y.d[0],
                omega: r.omega,
                alpha: r.alpha,
            },
            Vector3::new(t[0], t[1], t[2]),
        ))
    }
}

/// Per-axis torque bounds `min_i <= T_i <= max_i` (Eq. 5), with `min_i < 0 < max_i`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TorqueBounds {
    /// Lower bounds.
    pub min: [f64; 3],
    /// Upper bounds.
    pub max: [f64; 3],
}

impl TorqueBounds {
    /// General bounds, validated.
    pub fn new(min: [f64; 3], max: [f64; 3]) -> Result<Self, AttitudeError> {
        for axis in 0..3 {
            let (lo, hi) = (min[axis], max[axis]);
            if !lo.is_finite() || !hi.is_finite() {
                return Err(AttitudeError::NotFinite("torque bound"));
            }
            if !(lo < 0.0 && hi > 0.0) {
                return Err(AttitudeError::TorqueBounds {
                    axis,
                    min: lo,
                    max: hi,
                });
            }
        }
        Ok(Self { min, max })
    }
    /// `|T_i| <= max_i`.
    pub fn symmetric(max: [f64; 3]) -> Result<Self, AttitudeError> {
        Self::new(max.map(|m| -m), max)
    }
}
