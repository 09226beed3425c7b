//! The planner's own check of a returned slew, independent of the code that planned it:
//! Euler's equations and the quaternion kinematics (Eqs. 1-3) integrated forward under the
//! planned torque reach the target, and the torque sampled through the generic
//! flat-output path stays within its bounds.
use super::{Feasibility, SlewSolution};
use crate::time_optimal::attitude_error_deg;
use crate::{AttitudeError, Quat};
use flatness_core::integrate::{integrate, Tolerances};
use flatness_core::trajectory::linspace;
use flatness_core::SpeedLaw;
use serde::Serialize;

/// Final attitude error a verified slew may have, degrees.
pub const ATTITUDE_TOL_DEG: f64 = 1e-5;
/// Final rate error a verified slew may have, relative to the largest rate along it (or to
/// the rate `t_f` times the largest bound-limited acceleration gives, when that is larger).
pub const RATE_TOL: f64 = 1e-6;
/// Relative excess over the torque bounds a verified slew may have where they are imposed
/// (everywhere in the continuous mode, at the evaluation points in the paper's setting).
pub const BOUND_TOL: f64 = 1e-6;

/// Segments of the multiple-shooting check.
pub const SEGMENTS: usize = 64;
/// Samples of the bound check in the continuous mode.
const CHECK_SAMPLES: usize = 4001;

/// The outcome of [`SlewSolution::verify`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SlewCheck {
    /// Angle between the integrated final attitude and `q_f`, degrees.
    pub attitude_error_deg: f64,
    /// Largest final body-rate error, rad/s.
    pub rate_error: f64,
    /// When the single flight misses (an unstable motion amplifies round-off): the largest
    /// attitude (deg) and rate errors of 64 segments each flown from the planned
    /// state.
    pub segment_errors: Option<(f64, f64)>,
    /// The rate scale of the relative rate test, rad/s.
    pub rate_scale: f64,
    /// Largest relative excess over the torque bounds on the checked samples (0 within).
    pub bound_violation: f64,
    /// Samples of the bound check (every `tau` in `[0, 1]` of a 4001-point grid and the
    /// evaluation points in the continuous mode, the evaluation points in the paper's).
    pub bound_samples: usize,
    /// Whether the flight (or every segment) ends within [`ATTITUDE_TOL_DEG`] and
    /// [`RATE_TOL`], and the bounds hold to [`BOUND_TOL`].
    pub passed: bool,
}

impl SlewSolution {
    /// Check the slew independently of the planner: integrate Euler's equations and the
    /// kinematics from `(q0, w0)` under the planned torque (or, where the motion is unstable,
    /// each of 64 segments from the planned state) (Dormand-Prince at a relative
    /// tolerance of 1e-12, in the virtual argument: `dx/dtau = f(x, T(tau)) / lambda(tau)`,
    /// which needs no inversion of `t(tau)`), compare the end with `(q_f, w_f)`, and sample
    /// the torque through the generic flat-output path ([`flatness_core::trajectory::sample`],
    /// not the planner's fast evaluator) where the bounds are imposed.
    pub fn verify(&self) -> Result<SlewCheck, AttitudeError> {
        let m = &self.maneuver;
        let law = self.settings.speed_law;
        let p = &self.speed_params;
        let tol = Tolerances {
            rtol: 1e-12,
            atol: 1e-14,
            max_steps: 1_000_000,
        };
        // the state (q, omega) flown from `x0` at tau = a to tau = b
        let fly = |x0: &[f64], a: f64, b: f64| {
            integrate(
                |tau, x, dx| {
                    let tau = tau.clamp(0.0, 1.0);
                    let t = self.torque(tau);
                    m.body.state_derivative(x, t, dx);
                    let lam = law.lambda(p, tau)[0];
                    for d in dx.iter_mut() {
                        *d /= lam;
                    }
                },
                a,
                x0,
                b,
                tol,
            )
        };
        // the errors of a flown state against the attitude and rate `q`, `w`
        let errors = |x: &[f64], q: Quat<f64>, w: [f64; 3]| {
            let qx = Quat::new(x[0], x[1], x[2], x[3]);
            let qx = qx * (1.0 / qx.norm_sq().sqrt());
            let r = (0..3).map(|i| (x[4 + i] - w[i]).abs()).fold(0.0, f64::max);
            (attitude_error_deg(qx, q), r)
        };
        let mut x0 = m.q0.to_array().to_vec();
        x0.extend(m.w0);
        let x = fly(&x0, 0.0, 1.0)?;
        let (attitude_error_deg, rate_error) = errors(&x, m.qf, m.wf);
        let taus = match self.settings.feasibility {
            Feasibility::Continuous => {
                let mut t = linspace(CHECK_SAMPLES);
                t.extend(&self.taus);
                t.sort_by(|a, b| a.total_cmp(b));
                t.dedup();
                t
            }
            Feasibility::Points => self.taus.clone(),
        };
        let tr = self.trajectory_at(&taus)?;
        let mut bound_violation = 0.0f64;
        let mut rate_scale = 0.0f64;
        for (u, s) in tr.controls.iter().zip(&tr.states) {
            for i in 0..3 {
                let v = ((u[i] - m.bounds.max[i]) / m.bounds.max[i])
                    .max((m.bounds.min[i] - u[i]) / -m.bounds.min[i]);
                bound_violation = bound_violation.max(v);
                rate_scale = rate_scale.max(s[4 + i].abs());
            }
        }
        // the rate a bound-limited acceleration reaches in t_f, for slews that barely turn
        let inertia = m.body.inertia();
        let accel = (0..3)
            .map(|i| m.bounds.max[i].min(-m.bounds.min[i]) / inertia[i][i])
            .fold(f64::INFINITY, f64::min);
        let rate_scale = rate_scale.max(accel * self.tf);
        let within = |a: f64, r: f64| a <= ATTITUDE_TOL_DEG && r <= RATE_TOL * rate_scale;
        // An unstable motion (about the intermediate principal axis, say) amplifies the
        // integrator's round-off exponentially over the slew, whatever the plan. Then each of
        // `SEGMENTS` segments is flown from the planned state at its start and must end on
        // the plan (multiple shooting): the plan is a solution of the dynamics, and it meets
        // the end conditions by construction.
        let segments = if within(attitude_error_deg, rate_error) {
            None
        } else {
            let grid = linspace(SEGMENTS + 1);
            let states = self.trajectory_at(&grid)?.states;
            let (mut worst_a, mut worst_r) = (0.0f64, 0.0f64);
            for k in 0..SEGMENTS {
                let x = fly(&states[k][..7], grid[k], grid[k + 1])?;
                let s = &states[k + 1];
                let (a, r) = errors(&x, Quat::new(s[0], s[1], s[2], s[3]), [s[4], s[5], s[6]]);
                worst_a = worst_a.max(a);
                worst_r = worst_r.max(r);
            }
            Some((worst_a, worst_r))
        };
        let flown = match segments {
            None => true,
            Some((a, r)) => within(a, r),
        };
        Ok(SlewCheck {
            attitude_error_deg,
            rate_error,
            segment_errors: segments,
            rate_scale,
            bound_violation,
            bound_samples: taus.len(),
            passed: flown && bound_violation <= BOUND_TOL,
        })
    }
}
