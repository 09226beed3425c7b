//! A plan as a reference in time: attitude, body rate, angular acceleration and the
//! feed-forward torque of a [`SlewSolution`] started at a given simulation time.
use crate::bernstein::cumulative;
use crate::exp_log::exp;
use crate::rigid_body::body_rates;
use crate::slew::SlewSolution;
use crate::Quat;
use flatness_core::time_map::virtual_to_time;
use flatness_core::SpeedLaw;

/// The reference at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceState {
    /// Attitude.
    pub q: Quat<f64>,
    /// Body rate, rad/s.
    pub omega: [f64; 3],
    /// Angular acceleration, rad/s^2.
    pub alpha: [f64; 3],
    /// Feed-forward torque of the plan's (nominal) body, N m.
    pub torque: [f64; 3],
}

/// A plan flown from simulation time `start`.
pub struct Track {
    /// The plan.
    pub plan: SlewSolution,
    /// Simulation time of its `t = 0`, s.
    pub start: f64,
}

impl Track {
    /// Simulation time at which the plan ends.
    pub fn end(&self) -> f64 {
        self.start + self.plan.tf
    }

    /// The virtual argument at plan time `t` (bisection on the monotone `t(tau)`).
    fn tau_at(&self, t: f64) -> f64 {
        let law = &self.plan.settings.speed_law;
        let p = &self.plan.speed_params;
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if law.time(p, mid) < t {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// The final state carried on past the plan's end at simulation time `t`: the final
    /// body rate held constant, so the attitude turns on as `q_f exp(omega_f (t - end))`
    /// (the kinematics `q' = q [omega, 0] / 2` at a constant body rate; `q_f` at rest).
    pub fn final_attitude_at(&self, t: f64) -> Quat<f64> {
        let m = &self.plan.maneuver;
        let dt = (t - self.end()).max(0.0);
        m.qf * exp(m.wf.map(|w| w * dt))
    }

    /// The reference at simulation time `t`; after the plan's end, its final state carried
    /// on at the final rate ([`Track::final_attitude_at`]) at rest acceleration (the torque
    /// that holds the final rate, `omega x I omega`).
    pub fn at(&self, t: f64) -> ReferenceState {
        let m = &self.plan.maneuver;
        let local = t - self.start;
        if local >= self.plan.tf {
            let w = m.wf;
            return ReferenceState {
                q: self.final_attitude_at(t),
                omega: w,
                alpha: [0.0; 3],
                torque: m.body.torque(w, [0.0; 3]),
            };
        }
        let tau = self.tau_at(local.max(0.0));
        let s = &self.plan.settings;
        let jet = self.plan.curve.jet_with_basis(&cumulative(s.order, tau), 2);
        let y = virtual_to_time(&jet, s.speed_law.lambda(&self.plan.speed_params, tau));
        let r = body_rates(&y);
        let q = y.d[0];
        let q = q * (1.0 / q.norm_sq().sqrt());
        ReferenceState {
            q,
            omega: r.omega,
            alpha: r.alpha,
            torque: m.body.torque(r.omega, r.alpha),
        }
    }
}
