//! The true minimum-time slew, as a reference for IDVD: the rigid body (Eqs. 1-3) as an
//! [`OptimalControlProblem`] with the torque box (Eq. 5), solved by the Gauss
//! pseudospectral method of [`solvers::Pseudospectral`] (the paper's GPOPS rows; the
//! Bilimoria-Wie optimum for Case 1).
//!
//! The state is `x = [q1, q2, q3, q4, wx, wy, wz]`, the control the body torque. The final
//! attitude is met as a quaternion, so `q_f` and `-q_f` (the same attitude) are two
//! different boundary conditions: the sign is taken from the initial guess (the one whose
//! end the guess is closer to), which is the rotation direction the guess already follows.
use crate::slew::{Maneuver, SlewSolution};
use crate::{AttitudeError, EigenaxisSlew, Quat};
use flatness_core::integrate::{integrate, Tolerances};
use flatness_core::{Scalar, Trajectory};
use serde::{Deserialize, Serialize};
use solvers::argmin_sqp::SqpObservers;
use solvers::NodeTrajectory;
use solvers::{
    Collocation, KktResiduals, OptimalControlProblem, Pseudospectral, SparseSqpSettings, SqpStatus,
};
use std::time::Instant;

/// The minimum-time attitude problem of a maneuver with a chosen final quaternion sign.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeOptimalSlew {
    maneuver: Maneuver,
    qf: Quat<f64>,
    tf_max: f64,
}

impl TimeOptimalSlew {
    /// The problem for `m` with final quaternion `qf` (`m.qf` or `-m.qf`) and `t_f` in
    /// `(0, tf_max]`.
    pub fn new(m: &Maneuver, qf: Quat<f64>, tf_max: f64) -> Result<Self, AttitudeError> {
        if (qf.dot(&m.qf).abs() - 1.0).abs() > 1e-9 {
            return Err(AttitudeError::Unmatchable(
                "the final quaternion must be q_f or -q_f of the maneuver".into(),
            ));
        }
        if !(tf_max.is_finite() && tf_max > 0.0) {
            return Err(AttitudeError::NotFinite("final-time bound"));
        }
        Ok(Self {
            maneuver: m.clone(),
            qf,
            tf_max,
        })
    }
}

impl OptimalControlProblem for TimeOptimalSlew {
    fn state_dim(&self) -> usize {
        7
    }
    fn control_dim(&self) -> usize {
        3
    }
    /// Kinematics `q' = q (omega, 0) / 2` (Eq. 3) and Euler's equations (Eq. 2).
    fn dynamics<T: Scalar>(&self, x: &[T], u: &[T], dx: &mut [T]) {
        let q = Quat::new(x[0], x[1], x[2], x[3]);
        let w = [x[4], x[5], x[6]];
        let qd = q * Quat::pure(w) * T::cst(0.5);
        dx[..4].copy_from_slice(&qd.to_array());
        let a = self.maneuver.body.euler(w, [u[0], u[1], u[2]]);
        dx[4..7].copy_from_slice(&a);
    }
    fn control_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let b = &self.maneuver.bounds;
        (b.min.to_vec(), b.max.to_vec())
    }
    fn initial_state(&self) -> Vec<f64> {
        let mut x = self.maneuver.q0.to_array().to_vec();
        x.extend(self.maneuver.w0);
        x
    }
    fn final_state(&self) -> Vec<f64> {
        let mut x = self.qf.to_array().to_vec();
        x.extend(self.maneuver.wf);
        x
    }
    /// Six conditions: the vector part of `q_f^* q` (zero for `q = q_f` and `q = -q_f`:
    /// both signs are the same attitude) and `omega - omega_f`. Four quaternion
    /// components would over-determine the end, since the kinematics conserve `|q|`.
    /// Both are affine in the state.
    fn final_dim(&self) -> usize {
        6
    }
    fn final_residual<T: Scalar>(&self, x: &[T], r: &mut [T]) {
        let q = Quat::new(x[0], x[1], x[2], x[3]);
        let e = Quat::<T>::from_f64(self.qf).conj() * q;
        r[..3].copy_from_slice(&e.vec());
        for k in 0..3 {
            r[3 + k] = x[4 + k] - T::cst(self.maneuver.wf[k]);
        }
    }
    fn final_time_bounds(&self) -> (f64, f64) {
        (1e-3 * self.tf_max, self.tf_max)
    }
    fn state_names(&self) -> Vec<String> {
        ["q1", "q2", "q3", "q4", "wx", "wy", "wz"]
            .map(String::from)
            .to_vec()
    }
    fn control_names(&self) -> Vec<String> {
        ["Tx", "Ty", "Tz"].map(String::from).to_vec()
    }
}

/// An initial guess: a sampled trajectory (states `q, omega`, controls `T`) interpolated
/// linearly in time.
#[derive(Debug, Clone, PartialEq)]
pub struct Guess {
    /// Where it comes from (`"eigenaxis"`, `"idvd"`, ...).
    pub name: String,
    /// Samples; `t` from 0 to the guessed `t_f`.
    pub samples: Trajectory,
}

impl Guess {
    /// The bang-bang eigenaxis slew (rest to rest; with nonzero end rates the rates are
    /// blended in linearly). `perturbation > 0` adds a smooth torque and rate about the
    /// axes normal to the eigenaxis: the eigenaxis path is a symmetric KKT point of the
    /// transcribed problem, so an exact-derivative solver started on it may stay there.
    pub fn eigenaxis(m: &Maneuver, perturbation: f64) -> Result<Self, AttitudeError> {
        let e = EigenaxisSlew::rest_to_rest(&m.body, &m.bounds, m.q0, m.qf)?;
        let mut tr = e.sample(201);
        let tf = tr.final_time().max(1e-3);
        let n1 = normal_to(e.axis);
        let n2 = crate::quaternion::cross(e.axis, n1);
        for i in 0..tr.len() {
            let s = tr.t[i] / tf;
            let bump = perturbation * (std::f64::consts::PI * s).sin();
            let wave = perturbation * (2.0 * std::f64::consts::PI * s).sin();
            let st = &mut tr.states[i];
            for k in 0..3 {
                st[4 + k] += (1.0 - s) * m.w0[k] + s * m.wf[k] + bump * n1[k] * 0.5;
                tr.controls[i][k] += wave * (n1[k] + 0.5 * n2[k]);
            }
            st.truncate(7);
        }
        Ok(Self {
            name: if perturbation > 0.0 {
                format!("eigenaxis+{perturbation}")
            } else {
                "eigenaxis".into()
            },
            samples: tr,
        })
    }

    /// An IDVD solution resampled on a dense grid.
    pub fn idvd(s: &SlewSolution, samples: usize) -> Result<Self, AttitudeError> {
        let mut tr = s.trajectory(Some(samples.max(2)))?;
        tr.states.iter_mut().for_each(|v| v.truncate(7));
        Ok(Self {
            name: "idvd".into(),
            samples: tr,
        })
    }

    /// The default warm start: the IDVD solution (order 5, Eq. 20, 25 points, the paper's
    /// setting) of `m`, resampled at 400 points.
    pub fn idvd_default(m: &Maneuver) -> Result<Self, AttitudeError> {
        let s = crate::slew::solve(
            m,
            &crate::slew::SlewSettings {
                points: 25,
                feasibility: crate::slew::Feasibility::Points,
                ..crate::slew::SlewSettings::default()
            },
        )?;
        Self::idvd(&s, 400)
    }

    /// Guessed final time.
    pub fn tf(&self) -> f64 {
        self.samples.final_time()
    }

    fn at(&self, t: f64) -> (Vec<f64>, Vec<f64>) {
        let tr = &self.samples;
        let n = tr.len();
        let j = tr.t.partition_point(|&v| v <= t).clamp(1, n - 1);
        let s = ((t - tr.t[j - 1]) / (tr.t[j] - tr.t[j - 1]).max(1e-300)).clamp(0.0, 1.0);
        let lerp = |a: &[f64], b: &[f64]| -> Vec<f64> {
            a.iter().zip(b).map(|(x, y)| x + s * (y - x)).collect()
        };
        let mut x = lerp(&tr.states[j - 1], &tr.states[j]);
        let nq = x[..4].iter().map(|v| v * v).sum::<f64>().sqrt();
        x[..4].iter_mut().for_each(|v| *v /= nq);
        (x, lerp(&tr.controls[j - 1], &tr.controls[j]))
    }
}

fn normal_to(a: [f64; 3]) -> [f64; 3] {
    let t = if a[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let c = crate::quaternion::cross(a, t);
    let n = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
    c.map(|v| v / n)
}

/// Settings of [`solve`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReferenceSettings {
    /// Collocation points (Gauss: the paper's GPOPS).
    pub collocation: Collocation,
    /// Number of collocation nodes.
    pub nodes: usize,
    /// Sparse SQP settings.
    pub sqp: SparseSqpSettings,
    /// Upper bound on `t_f` as a multiple of the guess's `t_f`.
    pub tf_max_factor: f64,
    /// Solve first with this many nodes and start the full solve from that solution
    /// (mesh continuation: the coarse solve is cheap and fixes the switching structure).
    pub coarse_nodes: Option<usize>,
}

impl Default for ReferenceSettings {
    fn default() -> Self {
        Self {
            collocation: Collocation::Gauss,
            nodes: 100,
            sqp: SparseSqpSettings::default(),
            tf_max_factor: 5.0,
            coarse_nodes: None,
        }
    }
}

/// A reference (pseudospectral) solution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReferenceSolution {
    /// The guess it started from.
    pub start: String,
    /// SQP status.
    pub status: SqpStatus,
    /// Final time.
    pub tf: f64,
    /// Node values and interpolants.
    pub trajectory: NodeTrajectory,
    /// SQP iterations.
    pub iterations: usize,
    /// KKT residuals.
    pub kkt: KktResiduals,
    /// Wall-clock seconds of the solve (transcription included).
    pub solve_time_s: f64,
    /// The final quaternion used (`q_f` or `-q_f`).
    pub qf: [f64; 4],
}

/// Solve the minimum-time problem of `m` from `guess`, the SQP's iterations reported to
/// `observers` (argmin's; [`SqpObservers::new`] for none).
pub fn solve(
    m: &Maneuver,
    guess: &Guess,
    settings: &ReferenceSettings,
    observers: &SqpObservers,
) -> Result<ReferenceSolution, AttitudeError> {
    let start = Instant::now();
    let last = guess
        .samples
        .states
        .last()
        .ok_or(AttitudeError::Unmatchable("empty guess".into()))?;
    let qg = Quat::new(last[0], last[1], last[2], last[3]);
    let qf = if qg.dot(&m.qf) < 0.0 { -m.qf } else { m.qf };
    let tf0 = guess.tf();
    if !(tf0.is_finite() && tf0 > 0.0) {
        return Err(AttitudeError::NotFinite("guess final time"));
    }
    let problem = TimeOptimalSlew::new(m, qf, settings.tf_max_factor * tf0)?;
    let ps = Pseudospectral {
        collocation: settings.collocation,
        nodes: settings.nodes,
        sqp: settings.sqp.clone(),
    };
    let state = |t: f64| guess.at(t * guess.tf() / tf0).0;
    let control = |t: f64| guess.at(t * guess.tf() / tf0).1;
    let s = ps.solve_continued(
        &problem,
        tf0,
        &state,
        &control,
        settings.coarse_nodes,
        observers,
    )?;
    Ok(ReferenceSolution {
        start: guess.name.clone(),
        status: s.status,
        tf: s.tf,
        trajectory: s.trajectory,
        iterations: s.iterations,
        kkt: s.kkt,
        solve_time_s: start.elapsed().as_secs_f64(),
        qf: qf.to_array(),
    })
}

/// How well a reference solution's controls fly: forward integrations from `q_0`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Verification {
    /// Largest `|T_i| / bound_i - 1` of the global Lagrange control polynomial on a dense
    /// grid (positive: overshoot).
    pub lagrange_overshoot: f64,
    /// Final attitude error (degrees) flying the Lagrange polynomial controls.
    pub lagrange_attitude_error_deg: f64,
    /// Final rate error (rad/s, inf-norm) flying the Lagrange polynomial controls.
    pub lagrange_rate_error: f64,
    /// Final attitude error (degrees) flying the clipped piecewise-linear controls.
    pub linear_attitude_error_deg: f64,
    /// Final rate error (rad/s) flying the clipped piecewise-linear controls.
    pub linear_rate_error: f64,
    /// Largest body rate at the nodes, rad/s (the scale of the relative rate test).
    pub rate_scale: f64,
    /// Whether the Lagrange controls, the method's own interpolant, reach the target:
    /// within [`REFERENCE_ATTITUDE_TOL_DEG`] and [`REFERENCE_RATE_TOL`] `* rate_scale`.
    /// (Their overshoot between the nodes is reported, not judged: it is the method's.)
    pub passed: bool,
}

/// Final attitude error of the flown Lagrange controls a verified pseudospectral solution
/// may have, degrees.
pub const REFERENCE_ATTITUDE_TOL_DEG: f64 = 1e-2;
/// Final rate error of the flown Lagrange controls, relative to the largest node rate.
pub const REFERENCE_RATE_TOL: f64 = 1e-3;

/// Angle (degrees) between two attitudes, sign-insensitive.
pub fn attitude_error_deg(a: Quat<f64>, b: Quat<f64>) -> f64 {
    let d = a.conj() * b;
    let s = (d.x * d.x + d.y * d.y + d.z * d.z).sqrt();
    (2.0 * s.atan2(d.w.abs())).to_degrees()
}

/// Fly a control law `u(t)` from the maneuver's start for `tf`; returns the final state.
pub fn fly(
    m: &Maneuver,
    tf: f64,
    control: &dyn Fn(f64) -> Vec<f64>,
) -> Result<Vec<f64>, AttitudeError> {
    let mut x0 = m.q0.to_array().to_vec();
    x0.extend(m.w0);
    let tol = Tolerances {
        rtol: 1e-11,
        atol: 1e-11,
        max_steps: 2_000_000,
    };
    Ok(integrate(
        |t, x, dx| {
            let u = control(t);
            m.body.state_derivative(x, [u[0], u[1], u[2]], dx)
        },
        0.0,
        &x0,
        tf,
        tol,
    )?)
}

/// Overshoot of the Lagrange controls (on `dense` points) and forward-integration errors
/// of both control interpolants.
pub fn verify(
    m: &Maneuver,
    s: &ReferenceSolution,
    dense: usize,
) -> Result<Verification, AttitudeError> {
    let tr = &s.trajectory;
    let mut over = f64::NEG_INFINITY;
    for i in 0..dense.max(2) {
        let t = s.tf * i as f64 / (dense.max(2) - 1) as f64;
        let u = tr.control_lagrange(t);
        for k in 0..3 {
            let b = if u[k] >= 0.0 {
                m.bounds.max[k]
            } else {
                -m.bounds.min[k]
            };
            over = over.max(u[k].abs() / b - 1.0);
        }
    }
    let errors = |x: Vec<f64>| {
        let q = Quat::new(x[0], x[1], x[2], x[3]);
        let qn = q * (1.0 / q.norm_sq().sqrt());
        let we = (0..3)
            .map(|k| (x[4 + k] - m.wf[k]).abs())
            .fold(0.0, f64::max);
        (attitude_error_deg(qn, m.qf), we)
    };
    let (la, lr) = errors(fly(m, s.tf, &|t| tr.control_lagrange(t))?);
    let (pa, pr) = errors(fly(m, s.tf, &|t| tr.control_linear(t))?);
    let rate_scale = tr
        .node_states
        .iter()
        .flat_map(|x| x[4..7].iter().map(|w| w.abs()))
        .fold(0.0, f64::max);
    Ok(Verification {
        lagrange_overshoot: over,
        lagrange_attitude_error_deg: la,
        lagrange_rate_error: lr,
        linear_attitude_error_deg: pa,
        linear_rate_error: pr,
        rate_scale,
        passed: la <= REFERENCE_ATTITUDE_TOL_DEG && lr <= REFERENCE_RATE_TOL * rate_scale,
    })
}
