//! The eigenaxis baseline: a rest-to-rest rotation about the fixed axis of `q0^{-1} qf`
//! with a bang-bang angle profile (the paper's reference row of every table).
//!
//! About a fixed unit axis `e`, `omega = theta_t e`, `alpha = theta_tt e`, and
//! `T = I e theta_tt + theta_t^2 (e x I e)`. With `theta_tt = +-a` and `theta_t^2 <= a phi`
//! (its value at mid-slew), each torque component is `a (+-(I e)_i + s phi (e x I e)_i)`
//! for some `s in [0, 1]`, linear in `s`; so the largest admissible constant acceleration is
//! `a = min_i min over the four extreme cases of bound / coefficient`, and
//! `t_f = 2 sqrt(phi / a)`. For a principal axis `e x I e = 0` and this reduces to
//! `t_f = 2 sqrt(phi I_axis / T_max)`. (For a non-principal axis the gyroscopic term is
//! kept inside the bound; a state-dependent acceleration could be marginally faster.)
use crate::exp_log::exp;
use crate::quaternion::cross;
use crate::{AttitudeError, Quat, RigidBody, TorqueBounds};
use flatness_core::Trajectory;

/// A rest-to-rest bang-bang eigenaxis slew.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EigenaxisSlew {
    /// Start attitude.
    pub q0: Quat<f64>,
    /// Unit rotation axis (body axes, fixed in the body and in inertial space).
    pub axis: [f64; 3],
    /// Rotation angle `phi` in `[0, pi]` (the shorter of `qf` and `-qf`).
    pub angle: f64,
    /// Constant angular acceleration magnitude `a`.
    pub accel: f64,
    /// Slew time `t_f`.
    pub tf: f64,
    body: RigidBody,
}

impl EigenaxisSlew {
    /// The time-optimal constant-acceleration eigenaxis slew from `q0` to `qf` at rest
    /// ([`AttitudeError::ZeroManeuver`] when they are less than
    /// [`MIN_ANGLE`](crate::slew::MIN_ANGLE) apart).
    pub fn rest_to_rest(
        body: &RigidBody,
        bounds: &TorqueBounds,
        q0: Quat<f64>,
        qf: Quat<f64>,
    ) -> Result<Self, AttitudeError> {
        let q0 = Quat::unit(q0.to_array(), "q0")?;
        let qf = Quat::unit(qf.to_array(), "qf")?;
        let mut dq = q0.conj() * qf;
        if dq.w < 0.0 {
            dq = -dq;
        }
        let s = (dq.x * dq.x + dq.y * dq.y + dq.z * dq.z).sqrt();
        let angle = 2.0 * s.atan2(dq.w);
        if angle < crate::slew::MIN_ANGLE {
            return Err(AttitudeError::ZeroManeuver { angle });
        }
        let axis = [dq.x / s, dq.y / s, dq.z / s];
        let accel = max_acceleration(body, bounds, axis, angle);
        let tf = 2.0 * (angle / accel).sqrt();
        Ok(Self {
            q0,
            axis,
            angle,
            accel,
            tf,
            body: *body,
        })
    }

    /// Angle, rate and acceleration of the bang-bang profile at time `t`.
    pub fn angle_at(&self, t: f64) -> (f64, f64, f64) {
        let t = t.clamp(0.0, self.tf);
        let h = 0.5 * self.tf;
        if t <= h {
            (0.5 * self.accel * t * t, self.accel * t, self.accel)
        } else {
            let r = self.tf - t;
            (
                self.angle - 0.5 * self.accel * r * r,
                self.accel * r,
                -self.accel,
            )
        }
    }

    /// `(q, omega, alpha, torque)` at time `t`.
    pub fn state_at(&self, t: f64) -> (Quat<f64>, [f64; 3], [f64; 3], [f64; 3]) {
        let (th, w, a) = self.angle_at(t);
        let e = self.axis;
        let q = self.q0 * exp(e.map(|x| x * th));
        let omega = e.map(|x| x * w);
        let alpha = e.map(|x| x * a);
        (q, omega, alpha, self.body.torque(omega, alpha))
    }

    /// `n >= 2` samples equally spaced in time (`tau = t / t_f`, `lambda = 1 / t_f`).
    pub fn sample(&self, n: usize) -> Trajectory {
        let n = n.max(2);
        let taus: Vec<f64> = (0..n).map(|i| i as f64 / (n - 1) as f64).collect();
        self.trajectory_at(&taus)
    }

    /// Samples at the virtual arguments `taus = t / t_f` (clamped to `[0, 1]`).
    pub fn trajectory_at(&self, taus: &[f64]) -> Trajectory {
        let mut tr = Trajectory {
            t: vec![],
            tau: vec![],
            lambda: vec![],
            state_names: ["q1", "q2", "q3", "q4", "wx", "wy", "wz", "ax", "ay", "az"]
                .map(String::from)
                .to_vec(),
            states: vec![],
            control_names: ["Tx", "Ty", "Tz"].map(String::from).to_vec(),
            controls: vec![],
        };
        for &tau in taus {
            let t = tau.clamp(0.0, 1.0) * self.tf;
            let (q, w, a, tq) = self.state_at(t);
            tr.t.push(t);
            tr.tau.push(tau);
            tr.lambda.push(1.0 / self.tf);
            let mut s = q.to_array().to_vec();
            s.extend(w);
            s.extend(a);
            tr.states.push(s);
            tr.controls.push(tq.to_vec());
        }
        tr
    }
}

/// Largest constant angular acceleration of an eigenaxis slew by `angle` about the unit
/// `axis` that keeps every torque component within bounds (see the module docs).
pub fn max_acceleration(
    body: &RigidBody,
    bounds: &TorqueBounds,
    axis: [f64; 3],
    angle: f64,
) -> f64 {
    let ie = body.apply(axis);
    let g = cross(axis, ie);
    let mut a = f64::INFINITY;
    for i in 0..3 {
        for sign in [1.0, -1.0] {
            for s in [0.0, 1.0] {
                let c = sign * ie[i] + s * angle * g[i];
                if c > 0.0 {
                    a = a.min(bounds.max[i] / c);
                } else if c < 0.0 {
                    a = a.min(bounds.min[i] / c);
                }
            }
        }
    }
    a
}

/// Eigenaxis rest-to-rest slew time for a rotation by `angle` about `axis`.
pub fn eigenaxis_time(
    body: &RigidBody,
    bounds: &TorqueBounds,
    axis: [f64; 3],
    angle: f64,
) -> Result<f64, AttitudeError> {
    let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    if !n.is_finite() || n == 0.0 || !angle.is_finite() {
        return Err(AttitudeError::NotFinite("eigenaxis axis or angle"));
    }
    let e = axis.map(|x| x / n);
    let angle = angle.abs();
    Ok(2.0 * (angle / max_acceleration(body, bounds, e, angle)).sqrt())
}
