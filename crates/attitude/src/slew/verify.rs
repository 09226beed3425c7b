//! The planner's own check of a returned slew, independent of the code that planned it:
//! Euler's equations and the quaternion kinematics (Eqs. 1-3) integrated forward under the
//! planned torque reach the target, and the torque sampled through the generic
//! flat-output path stays within its bounds.
use super::{Feasibility, SlewSolution};
use crate::time_optimal::attitude_error_deg;
use crate::{AttitudeError, Quat};
use flatness_core::integrate::{integrate, Tolerances};
use flatness_core::trajectory::linspace;
use flatness_core::{CoreError, SpeedLaw};
use serde::Serialize;

/// Final attitude error a verified slew may have, degrees.
pub const ATTITUDE_TOL_DEG: f64 = 1e-5;
/// Final rate error a verified slew may have, relative to the largest rate along it (or to
/// the rate `t_f` times the largest bound-limited acceleration gives, when that is larger).
pub const RATE_TOL: f64 = 1e-6;
/// Relative excess over the torque bounds a verified slew may have where they are imposed
/// (everywhere in the continuous mode, at the evaluation points in the paper's setting).
pub const BOUND_TOL: f64 = 1e-6;

/// Segments of the multiple-shooting check (before any halving).
pub const SEGMENTS: usize = 64;
/// Times a multiple-shooting segment that misses the plan is halved, at most.
pub const MAX_HALVINGS: u32 = 6;
/// Integrator steps of the single flight; a flight that needs more has diverged from the
/// plan (an unstable motion) and the check falls back to multiple shooting.
const FLIGHT_STEPS: usize = 1_000_000;
/// Integrator steps of one multiple-shooting piece; a piece that needs more is halved.
const PIECE_STEPS: usize = 20_000;
/// Samples of the bound check in the continuous mode.
const CHECK_SAMPLES: usize = 4001;

/// The outcome of [`SlewSolution::verify`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SlewCheck {
    /// Angle between the integrated final attitude and `q_f`, degrees (`None` when the
    /// single flight diverged beyond the integrator's step budget).
    pub attitude_error_deg: Option<f64>,
    /// Largest final body-rate error, rad/s (`None` as for `attitude_error_deg`).
    pub rate_error: Option<f64>,
    /// When the single flight misses (an unstable motion amplifies round-off): the largest
    /// attitude (deg) and rate errors of the multiple-shooting pieces, each flown from the
    /// planned state.
    pub segment_errors: Option<(f64, f64)>,
    /// Pieces of the multiple-shooting check: [`SEGMENTS`] segments, each halved (at most
    /// [`MAX_HALVINGS`] times) until its flight ends on the plan; 0 when the single flight
    /// passed.
    pub segments: usize,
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
    /// by multiple shooting from the planned state) (Dormand-Prince at a relative tolerance
    /// of 1e-12, in the virtual argument: `dx/dtau = f(x, T(tau)) / lambda(tau)`, which
    /// needs no inversion of `t(tau)`), compare the end with `(q_f, w_f)`, and sample the
    /// torque through the generic flat-output path ([`flatness_core::trajectory::sample`],
    /// not the planner's fast evaluator) where the bounds are imposed.
    pub fn verify(&self) -> Result<SlewCheck, AttitudeError> {
        let m = &self.maneuver;
        let mut x0 = m.q0.to_array().to_vec();
        x0.extend(m.w0);
        let single = self.flown_errors(&x0, 0.0, 1.0, m.qf, m.wf, FLIGHT_STEPS)?;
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
        let within = |(a, r): (f64, f64)| a <= ATTITUDE_TOL_DEG && r <= RATE_TOL * rate_scale;
        // An unstable motion (about the intermediate principal axis, say) amplifies the
        // integrator's round-off exponentially over the slew, whatever the plan. Then the
        // slew is checked by multiple shooting: each of `SEGMENTS` segments is flown from the
        // planned state at its start and must end on the plan; a segment that misses is
        // halved (a fast instability needs short pieces). The plan is then a solution of the
        // dynamics, and it meets the end conditions by construction.
        let shooting = match single {
            Some(e) if within(e) => None,
            _ => {
                let grid = linspace(SEGMENTS + 1);
                let mut shooting = Shooting::default();
                for k in 0..SEGMENTS {
                    shooting.check(self, grid[k], grid[k + 1], MAX_HALVINGS, &within)?;
                }
                Some(shooting)
            }
        };
        let flown = shooting.as_ref().is_none_or(|s| within(s.worst));
        Ok(SlewCheck {
            attitude_error_deg: single.map(|e| e.0),
            rate_error: single.map(|e| e.1),
            segment_errors: shooting.as_ref().map(|s| s.worst),
            segments: shooting.map_or(0, |s| s.pieces),
            rate_scale,
            bound_violation,
            bound_samples: taus.len(),
            passed: flown && bound_violation <= BOUND_TOL,
        })
    }

    /// The attitude (deg) and rate errors against `(q, w)` of the state flown from `x0` at
    /// `tau = a` to `tau = b`; `None` when the flight needs more than `steps` integrator
    /// steps (it has diverged).
    fn flown_errors(
        &self,
        x0: &[f64],
        a: f64,
        b: f64,
        q: Quat<f64>,
        w: [f64; 3],
        steps: usize,
    ) -> Result<Option<(f64, f64)>, AttitudeError> {
        let (m, law, p) = (&self.maneuver, self.settings.speed_law, &self.speed_params);
        let tol = Tolerances {
            rtol: 1e-12,
            atol: 1e-14,
            max_steps: steps,
        };
        let rhs = |tau: f64, x: &[f64], dx: &mut [f64]| {
            let tau = tau.clamp(0.0, 1.0);
            m.body.state_derivative(x, self.torque(tau), dx);
            let lam = law.lambda(p, tau)[0];
            for d in dx.iter_mut() {
                *d /= lam;
            }
        };
        let x = match integrate(rhs, a, x0, b, tol) {
            Ok(x) => x,
            Err(CoreError::NoConvergence { .. }) => return Ok(None),
            Err(e) => return Err(e.into()),
        };
        let qx = Quat::new(x[0], x[1], x[2], x[3]);
        let qx = qx * (1.0 / qx.norm_sq().sqrt());
        let r = (0..3).map(|i| (x[4 + i] - w[i]).abs()).fold(0.0, f64::max);
        Ok(Some((attitude_error_deg(qx, q), r)))
    }
}

/// The running result of the multiple-shooting check.
#[derive(Default)]
struct Shooting {
    /// Largest attitude (deg) and rate errors of the pieces kept.
    worst: (f64, f64),
    /// Pieces kept.
    pieces: usize,
}

impl Shooting {
    /// Fly `[a, b]` from the planned state at `a` and compare with the plan at `b`; when
    /// the piece misses (or diverges) and `halvings` remain, check both halves instead.
    fn check(
        &mut self,
        sol: &SlewSolution,
        a: f64,
        b: f64,
        halvings: u32,
        within: &impl Fn((f64, f64)) -> bool,
    ) -> Result<(), AttitudeError> {
        let s = sol.trajectory_at(&[a, b])?.states;
        let (x0, x1) = (&s[0][..7], &s[1]);
        let qb = Quat::new(x1[0], x1[1], x1[2], x1[3]);
        let e = sol.flown_errors(x0, a, b, qb, [x1[4], x1[5], x1[6]], PIECE_STEPS)?;
        match e {
            Some(e) if within(e) || halvings == 0 => self.keep(e),
            None if halvings == 0 => self.keep((f64::INFINITY, f64::INFINITY)),
            _ => {
                let mid = 0.5 * (a + b);
                self.check(sol, a, mid, halvings - 1, within)?;
                self.check(sol, mid, b, halvings - 1, within)?;
            }
        }
        Ok(())
    }

    fn keep(&mut self, (a, r): (f64, f64)) {
        self.worst = (self.worst.0.max(a), self.worst.1.max(r));
        self.pieces += 1;
    }
}
