//! The docking model as a [`FlatProblem`]: a chaser whose position (a polynomial curve) and
//! attitude (a quaternion Bezier curve) share one speed law, docking with a tumbling target
//! at the free final time.
use super::target::TumblingTarget;
use super::{Docking, DockingMode};
use crate::transfer::TransferError;
use crate::{match_boundary as match_position, EndPoint, PolynomialCurve};
use attitude::bernstein::cumulative_into;
use attitude::boundary::{match_boundary as match_attitude, BoundaryCondition};
use attitude::exp_log::exp;
use attitude::prepared::PreparedCurve;
use attitude::{body_rates, Quat, QuatBezier};
use flatness_core::problem::{FlatProblem, Hints};
use flatness_core::time_map::virtual_to_time;
use flatness_core::{CoreError, Scalar, SpeedProfile};
use nalgebra::Vector3;

/// The chaser's curves of one decision vector.
pub struct DockingCurves<T: Scalar> {
    /// Attitude (chaser body to CW frame; with `frame_rotation`, to inertial).
    pub attitude: QuatBezier<T>,
    /// The same prepared for evaluation.
    prepared: PreparedCurve<T>,
    /// Centre of mass in the CW frame, m.
    pub position: PolynomialCurve<T, 3>,
    /// The speed law (the time at `tau` turns the CW frame with `frame_rotation`).
    pub law: SpeedProfile<T>,
}

/// The docking of [`Docking`] with curves of odd order `n` for both outputs.
///
/// Boundary block: the attitude's body-rate derivatives of orders `1..k-1` at the start and
/// at the end (3 each), the position's time derivatives of orders `2..k` at the start and at
/// the end; in [`DockingMode::Port`] then the chaser's final attitude relative to the docked
/// one (a rotation vector `theta`: `q(t_f) = p(t_f) q_dock exp(theta)`) and its final body
/// rate relative to the docked one. Series: `2 i`, `2 i + 1` the body force bounds, `6 + 2 i`,
/// `7 + 2 i` the torque bounds, then the keep-out sphere if any.
#[derive(Debug, Clone, PartialEq)]
pub struct DockingProblem {
    docking: Docking,
    target: TumblingTarget,
    order: usize,
    /// `+1` or `-1`: the sign of the docked quaternion the attitude curve ends on. It is fixed
    /// per problem (not chosen per `t_f` as the shorter rotation) so that the end condition is
    /// smooth in `t_f` while the target turns through half-turns relative to the start.
    sign: f64,
}

fn v3<T: Scalar>(a: [f64; 3]) -> [T; 3] {
    a.map(T::cst)
}

fn cross<T: Scalar>(a: [T; 3], b: [T; 3]) -> [T; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// The rotation of the CW frame relative to inertial space at time `t` (about z at the mean
/// motion `n`), for `frame_rotation`.
fn frame<T: Scalar>(n: f64, t: T) -> Quat<T> {
    exp([T::zero(), T::zero(), t * T::cst(n)])
}

impl DockingProblem {
    /// The docking with curves of order `order` (odd, 3..=9), the target propagated over
    /// `span` seconds.
    pub fn new(docking: &Docking, order: usize, span: f64) -> Result<Self, TransferError> {
        docking.validate()?;
        if !(3..=MAX_ORDER).contains(&order) || order % 2 == 0 {
            return Err(TransferError::Invalid(format!(
                "the curves' order must be odd, 3..={MAX_ORDER}, got {order}"
            )));
        }
        let target = TumblingTarget::new(
            &docking.target_body,
            docking.target_q0,
            docking.target_w0,
            span,
        )?;
        let mut p = Self {
            docking: docking.clone(),
            target,
            order,
            sign: 1.0,
        };
        // the shorter rotation at the first guess of t_f
        let free = vec![0.0; p.n_free_end()];
        let (qf, ..) = p.end_state(1.0 / p.hints().speed, &free);
        if Quat::from_f64(docking.q0).dot(&qf) < 0.0 {
            p.sign = -1.0;
        }
        Ok(p)
    }

    /// The same problem ending on the other sign of the docked quaternion (the rotation the
    /// other way round).
    pub fn other_way(&self) -> Self {
        Self {
            sign: -self.sign,
            ..self.clone()
        }
    }

    /// The docking.
    pub fn docking(&self) -> &Docking {
        &self.docking
    }

    /// The propagated target.
    pub fn target(&self) -> &TumblingTarget {
        &self.target
    }

    /// The curves' order.
    pub fn order(&self) -> usize {
        self.order
    }

    /// Boundary derivative orders varied per end and output, `k - 1`.
    pub fn orders_per_end(&self) -> usize {
        (self.order - 1) / 2 - 1
    }

    fn n_free_end(&self) -> usize {
        match self.docking.mode {
            DockingMode::Full { .. } => 0,
            DockingMode::Port { .. } => 6,
        }
    }

    /// The target's attitude (in the CW frame, or inertial with `frame_rotation`) and its
    /// world-frame angular velocity at `t`.
    pub fn target_at<T: Scalar>(&self, t: T) -> (Quat<T>, [T; 3]) {
        let (p, w) = self.target.state(t);
        (p, p.rotate(w))
    }

    /// The chaser's attitude and body rate docked to the target at `t` (with the relative
    /// attitude `theta` and rate `dw` of the port mode).
    fn docked<T: Scalar>(&self, t: T, theta: [T; 3], dw: [T; 3]) -> (Quat<T>, [T; 3]) {
        let (p, w_world) = self.target_at(t);
        let q_dock = Quat::from_f64(self.docking.mode.q_dock());
        let q = p * q_dock * exp(theta);
        let w_body = q.conj().rotate(w_world);
        (q, [w_body[0] + dw[0], w_body[1] + dw[1], w_body[2] + dw[2]])
    }

    /// The chaser's end state at `t_f`: attitude, body rate, position and velocity (CW frame).
    #[allow(clippy::type_complexity)]
    pub fn end_state<T: Scalar>(&self, tf: T, free_end: &[T]) -> (Quat<T>, [T; 3], [T; 3], [T; 3]) {
        let d = &self.docking;
        let (theta, dw) = match d.mode {
            DockingMode::Full { .. } => ([T::zero(); 3], [T::zero(); 3]),
            DockingMode::Port { .. } => (
                [free_end[0], free_end[1], free_end[2]],
                [free_end[3], free_end[4], free_end[5]],
            ),
        };
        let (q, w) = self.docked(tf, theta, dw);
        let (p, wt) = self.target_at(tf);
        // ports coincide, and their velocities are equal
        let pt = p.rotate(v3(d.target_port));
        let pc = q.rotate(v3(d.chaser_port));
        let wc = q.rotate(w);
        let mut r: [T; 3] = std::array::from_fn(|i| pt[i] - pc[i]);
        let (vt, vc) = (cross(wt, pt), cross(wc, pc));
        let mut v: [T; 3] = std::array::from_fn(|i| vt[i] - vc[i]);
        if d.frame_rotation {
            // inertial vectors into the CW frame, which turns at n about z
            let f = frame(d.mean_motion, tf).conj();
            let (ri, vi) = (r, v);
            r = f.rotate(ri);
            let nz = [T::zero(), T::zero(), T::cst(d.mean_motion)];
            let vr = f.rotate(vi);
            let c = cross(nz, r);
            v = std::array::from_fn(|i| vr[i] - c[i]);
        }
        (q, w, r, v)
    }

    /// The attitude factors that are structurally the identity: the start factor when the
    /// chaser starts at rest (`omega_1` is proportional to `w0`).
    pub(crate) fn identity(&self) -> Vec<bool> {
        let mut identity = vec![false; self.order];
        identity[0] = self.docking.w0 == [0.0; 3];
        identity
    }

    /// The rotation of the CW frame relative to inertial space at `t` with
    /// `frame_rotation`, the identity without.
    pub(crate) fn frame_at(&self, t: f64) -> Quat<f64> {
        if self.docking.frame_rotation {
            frame(self.docking.mean_motion, t)
        } else {
            Quat::identity()
        }
    }

    /// The curves of a boundary block and speed law.
    pub fn curves_of<T: Scalar>(
        &self,
        b: &[T],
        law: &SpeedProfile<T>,
    ) -> Result<DockingCurves<T>, CoreError> {
        let d = &self.docking;
        let per = self.orders_per_end();
        let k = per + 1;
        let half = 3 * per;
        let tf = law.time(T::one());
        let (mut qf, wf, rf, vf) = self.end_state(tf, &b[4 * half..]);
        let q0 = Quat::from_f64(d.q0);
        if self.sign < 0.0 {
            qf = -qf;
        }
        let rates = |w: [T; 3], off: usize| {
            let mut r = vec![w];
            for j in 0..per {
                r.push([b[off + 3 * j], b[off + 3 * j + 1], b[off + 3 * j + 2]]);
            }
            r
        };
        let attitude = match_attitude(
            self.order,
            &BoundaryCondition {
                q: q0,
                rates: rates(v3(d.w0), 0),
            },
            &BoundaryCondition {
                q: qf,
                rates: rates(wf, half),
            },
            &law.taylor(T::zero(), k),
            &law.taylor(T::one(), k),
        )
        .map_err(|e| CoreError::Singular(e.to_string()))?;
        let vec3 = |a: [T; 3]| Vector3::new(a[0], a[1], a[2]);
        let end = |r: [T; 3], v: [T; 3], off: usize| {
            let mut dd = vec![vec3(r), vec3(v)];
            for j in 0..per {
                dd.push(Vector3::new(
                    b[off + 3 * j],
                    b[off + 3 * j + 1],
                    b[off + 3 * j + 2],
                ));
            }
            EndPoint { derivatives: dd }
        };
        let position = match_position(
            &end(v3(d.r0), v3(d.v0), 2 * half),
            &end(rf, vf, 3 * half),
            &law.taylor(T::zero(), k),
            &law.taylor(T::one(), k),
        )?;
        let prepared = PreparedCurve::new(&attitude, &self.identity());
        Ok(DockingCurves {
            attitude,
            prepared,
            position,
            law: law.clone(),
        })
    }

    /// Attitude, body rate, position, velocity, body force and torque at `tau`.
    #[allow(clippy::type_complexity)]
    pub fn state<T: Scalar>(
        &self,
        c: &DockingCurves<T>,
        basis: &[[f64; 4]],
        tau: f64,
        lam: [T; 4],
    ) -> (Quat<T>, [T; 3], [T; 3], [T; 3], [T; 3], [T; 3]) {
        let attitude = c.prepared.jet2(basis);
        let p = c.position.jet(T::cst(tau), 2);
        let time = if self.docking.frame_rotation {
            c.law.time(T::cst(tau))
        } else {
            T::zero()
        };
        self.state_of_jets(attitude, [p.d[0], p.d[1], p.d[2]], lam, time)
    }

    /// [`DockingProblem::state`] from the curves' `tau`-jets at one point: the attitude
    /// `[q, q', q'']`, the position `[r, r', r'']` and the speed law `lam`, with the time
    /// at the point (read only with `frame_rotation`). The hand-written Jacobian
    /// differentiates this with respect to the jets.
    #[allow(clippy::type_complexity)]
    pub(crate) fn state_of_jets<T: Scalar>(
        &self,
        attitude: [Quat<T>; 3],
        position: [Vector3<T>; 3],
        lam: [T; 4],
        time: T,
    ) -> (Quat<T>, [T; 3], [T; 3], [T; 3], [T; 3], [T; 3]) {
        let d = &self.docking;
        let [q0, q1, q2] = attitude;
        let zero = Quat::new(T::zero(), T::zero(), T::zero(), T::zero());
        let ya = virtual_to_time(&flatness_core::Jet::new([q0, q1, q2, zero], 2), lam);
        let rates = body_rates(&ya);
        let torque = d.chaser_body.torque(rates.omega, rates.alpha);
        let q = ya.d[0];
        let zv = Vector3::from_element(T::zero());
        let yp = virtual_to_time(
            &flatness_core::Jet::new([position[0], position[1], position[2], zv], 2),
            lam,
        );
        let (r, v, a) = (yp.d[0], yp.d[1], yp.d[2]);
        let drift = d.dynamics().drift(&r, &v);
        let m = T::cst(d.mass);
        let f_cw = [
            (a[0] - drift[0]) * m,
            (a[1] - drift[1]) * m,
            (a[2] - drift[2]) * m,
        ];
        // the thrusters are fixed in the body: F_b = R(q)^T F (with frame_rotation the
        // CW-frame force is turned into the inertial frame first, at t(tau))
        let f_b = if d.frame_rotation {
            let f_i = frame(d.mean_motion, time).rotate(f_cw);
            q.conj().rotate(f_i)
        } else {
            q.conj().rotate(f_cw)
        };
        (
            q,
            rates.omega,
            [r[0], r[1], r[2]],
            [v[0], v[1], v[2]],
            f_b,
            torque,
        )
    }

    /// The slacks of the series (see [`DockingProblem`]) at a point with position `r`,
    /// body force `f` and torque `t`: the bounds scaled to 1, and the keep-out sphere
    /// `|r|^2 / r_k^2 - 1`.
    pub(crate) fn slack_values<T: Scalar>(&self, r: [T; 3], f: [T; 3], t: [T; 3], out: &mut [T]) {
        let d = &self.docking;
        for i in 0..3 {
            let b = d.force_max[i];
            out[2 * i] = (T::cst(b) - f[i]) * T::cst(1.0 / b);
            out[2 * i + 1] = (f[i] + T::cst(b)) * T::cst(1.0 / b);
            let (lo, hi) = (d.torque_bounds.min[i], d.torque_bounds.max[i]);
            out[6 + 2 * i] = (T::cst(hi) - t[i]) * T::cst(1.0 / hi);
            out[7 + 2 * i] = (t[i] - T::cst(lo)) * T::cst(-1.0 / lo);
        }
        if let Some(rk) = d.keep_out_radius {
            let rr = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
            out[12] = rr * T::cst(1.0 / (rk * rk)) - T::one();
        }
    }
}

/// Highest order of the docking's curves (the planner's 48 free variables).
pub const MAX_ORDER: usize = 9;

impl FlatProblem for DockingProblem {
    type Curves<T: Scalar> = DockingCurves<T>;
    type Point = Vec<[f64; 4]>;

    fn boundary_len(&self) -> usize {
        12 * self.orders_per_end() + self.n_free_end()
    }

    fn curves<T: Scalar>(
        &self,
        b: &[T],
        law: &SpeedProfile<T>,
    ) -> Result<DockingCurves<T>, CoreError> {
        self.curves_of(b, law)
    }

    fn point(&self, tau: f64) -> Vec<[f64; 4]> {
        let mut b = vec![[0.0; 4]; self.order];
        cumulative_into(self.order, tau, &mut b);
        b
    }

    fn n_series(&self) -> usize {
        12 + usize::from(self.docking.keep_out_radius.is_some())
    }

    fn n_control_series(&self) -> usize {
        12
    }

    fn slacks<T: Scalar>(
        &self,
        c: &DockingCurves<T>,
        basis: &Vec<[f64; 4]>,
        tau: f64,
        lam: [T; 4],
        out: &mut [T],
    ) -> Result<(), CoreError> {
        let mut u = [T::zero(); 6];
        self.slacks_and_controls(c, basis, tau, lam, out, &mut u)
    }

    fn n_controls(&self) -> usize {
        6
    }

    fn controls<T: Scalar>(
        &self,
        c: &DockingCurves<T>,
        basis: &Vec<[f64; 4]>,
        tau: f64,
        lam: [T; 4],
        out: &mut [T],
    ) -> Result<(), CoreError> {
        let (_, _, _, _, f, t) = self.state(c, basis, tau, lam);
        out[..3].copy_from_slice(&f);
        out[3..].copy_from_slice(&t);
        Ok(())
    }

    fn slacks_and_controls<T: Scalar>(
        &self,
        c: &DockingCurves<T>,
        basis: &Vec<[f64; 4]>,
        tau: f64,
        lam: [T; 4],
        slacks: &mut [T],
        controls: &mut [T],
    ) -> Result<(), CoreError> {
        let (_, _, r, _, f, t) = self.state(c, basis, tau, lam);
        self.slack_values(r, f, t, slacks);
        controls[..3].copy_from_slice(&f);
        controls[3..].copy_from_slice(&t);
        Ok(())
    }

    /// The longer of a bang-bang translation over the start distance and a bang-bang
    /// half-turn with the spin-up to the target's rate; accelerations scaled by the bounds,
    /// higher derivatives by a tenth of the half transfer; the port mode's relative attitude
    /// by 0.1 rad and relative rate by the target's rate.
    fn hints(&self) -> Hints {
        let d = &self.docking;
        let norm = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let a_t = d.force_max.iter().copied().fold(f64::INFINITY, f64::min) / d.mass;
        let inertia = d.chaser_body.inertia();
        let acc: Vec<f64> = (0..3)
            .map(|i| d.torque_bounds.max[i].min(-d.torque_bounds.min[i]) / inertia[i][i])
            .collect();
        let a_r = acc.iter().copied().fold(f64::INFINITY, f64::min);
        let dist = norm(d.r0) + 2.0 * norm(d.chaser_port).max(norm(d.target_port));
        let wt = norm(d.target_w0);
        let tf = (2.0 * (dist / a_t).sqrt())
            .max(2.0 * (std::f64::consts::PI / a_r).sqrt() + wt / a_r)
            * 1.2;
        let per = self.orders_per_end();
        let t_rise = 0.05 * tf;
        let mut scale = Vec::with_capacity(self.boundary_len());
        let mut amp = Vec::with_capacity(self.boundary_len());
        for _end in 0..2 {
            for j in 0..per {
                for i in 0..3 {
                    let s = acc[i] / t_rise.powi(j as i32);
                    scale.push(s);
                    amp.push(0.5 / (1.0 + j as f64) * s);
                }
            }
        }
        for _end in 0..2 {
            for j in 0..per {
                for _ in 0..3 {
                    let s = a_t / t_rise.powi(j as i32);
                    scale.push(s);
                    amp.push(0.5 / (1.0 + j as f64) * s);
                }
            }
        }
        if self.n_free_end() > 0 {
            scale.extend([0.1; 3]);
            scale.extend([wt.max(1e-3); 3]);
            amp.extend([0.0; 6]);
        }
        Hints {
            speed: 1.0 / tf,
            speed_scale: 1.0 / tf,
            boundary_scale: scale,
            start_amplitude: amp,
            symmetric_start: false,
            dense_intervals: 20 * self.order,
        }
    }
}
