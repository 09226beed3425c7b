//! Planning a [`Docking`] with the generic IDVD planner, and checking the result by flying the
//! chaser and the target forward together.
use super::model::{DockingCurves, DockingProblem};
use super::reference::DockingOcp;
use super::{Docking, DockingMode};
use crate::transfer::TransferError;
use attitude::time_optimal::attitude_error_deg;
use attitude::{body_rates, Quat};
use flatness_core::integrate::{integrate, Tolerances};
use flatness_core::problem::FlatProblem;
use flatness_core::time_map::virtual_to_time;
use flatness_core::trajectory::linspace;
use flatness_core::{SpeedProfile, Trajectory};
use serde::Serialize;
use solvers::idvd::{plan_with_jacobian, Feasibility, PlanSettings};
use solvers::OptimalControlProblem;
use solvers::SqpStatus;

/// Settings of a docking plan.
#[derive(Debug, Clone, PartialEq)]
pub struct DockingSettings {
    /// Odd order of both curves, 3..=9.
    pub order: usize,
    /// The target is propagated over this many times the planner's first guess of `t_f`.
    pub span_factor: f64,
    /// From order 7 on, also start from the plan at order `order - 2` (planned the same way
    /// first, its iterations counted; skipped if it fails): its curves' end derivatives
    /// carried over, those of the extra orders taken from its curves (up to the body jerk and
    /// the position's third derivative; higher ones start at zero). The order-`n` plan then
    /// also explores the lower order's branch, which its generated starts can miss (on the
    /// literature case in port mode, order 7 ends at 180.1 s with it and 181.9 s without; in
    /// full mode at 199.2 s either way).
    pub lower_order_start: bool,
    /// The planner's settings.
    pub plan: PlanSettings,
}

impl Default for DockingSettings {
    fn default() -> Self {
        Self {
            order: 5,
            span_factor: 10.0,
            lower_order_start: true,
            plan: default_plan(),
        }
    }
}

/// The planner's defaults with an SQP limit of 1000 iterations: the coupled model's 30 to 54
/// variables need more quasi-Newton iterations than a slew's.
pub fn default_plan() -> PlanSettings {
    let d = PlanSettings::default();
    PlanSettings {
        sqp: d.sqp.clone().max_iter(1000),
        ..d
    }
}

/// A planned docking.
pub struct DockingSolution {
    /// Status of the winning SQP run.
    pub status: SqpStatus,
    /// Final time, s.
    pub tf: f64,
    /// The objective at the solution.
    pub objective: f64,
    /// Full decision vector `[boundary block, speed-law parameters]` (the user's law).
    pub decision: Vec<f64>,
    /// The speed law.
    pub law: SpeedProfile<f64>,
    /// The chaser's curves.
    pub curves: DockingCurves<f64>,
    /// Evaluation points of the final solve.
    pub taus: Vec<f64>,
    /// SQP iterations over all starts and rounds (with the lower order's of
    /// [`DockingSettings::lower_order_start`]).
    pub iterations: usize,
    /// Starts run.
    pub starts: usize,
    /// The winning start.
    pub best_start: usize,
    /// Exchange rounds of the continuous mode.
    pub refinements: usize,
    /// Largest `|F_b,i|` at the evaluation points, N.
    pub max_abs_force_nodes: [f64; 3],
    /// Largest `|T_i|` at the evaluation points, N m.
    pub max_abs_torque_nodes: [f64; 3],
    /// Largest `|F_b,i|` of the continuous force, N.
    pub max_abs_force_dense: [f64; 3],
    /// Largest `|T_i|` of the continuous torque, N m.
    pub max_abs_torque_dense: [f64; 3],
    /// Largest relative violation of any constraint on the dense grid (0 within).
    pub dense_violation: f64,
    /// The problem (with the propagated target).
    pub problem: DockingProblem,
    /// The settings used.
    pub settings: DockingSettings,
}

/// Plan a docking.
pub fn solve(d: &Docking, s: &DockingSettings) -> Result<DockingSolution, TransferError> {
    // the target's span from the model's own guess of t_f
    if !(s.span_factor.is_finite() && s.span_factor >= 1.0) {
        return Err(TransferError::Invalid(format!(
            "span_factor must be at least 1, got {}",
            s.span_factor
        )));
    }
    let probe = DockingProblem::new(d, s.order, 1.0)?;
    let mut settings = s.plan.clone();
    let mut lower_iterations = 0;
    if s.lower_order_start && s.order >= 7 {
        let lower = solve(
            d,
            &DockingSettings {
                order: s.order - 2,
                // (the user's warm starts and pins are entries of the order-n block)
                plan: PlanSettings {
                    warm_starts: vec![],
                    pins: vec![],
                    ..s.plan.clone()
                },
                ..s.clone()
            },
        );
        if let Ok(lower) = lower {
            lower_iterations = lower.iterations;
            // (warm starts are tried first: the user's, then this one, polished in
            // addition to the generated starts the settings polish)
            settings.warm_starts.push(lower.raised(s.order));
            settings.polish += 1;
        }
    }
    let mut span = s.span_factor / probe.hints().speed;
    let (problem, p) = loop {
        let problem = DockingProblem::new(d, s.order, span)?;
        let p = plan_with_jacobian(&problem, &settings)?;
        // the target's motion is known only on its propagated span: a plan that ends
        // later is planned again over a span twice its t_f
        if p.tf <= problem.target().span() {
            break (problem, p);
        }
        if !(p.tf.is_finite() && p.tf < 1e3 * span) {
            return Err(TransferError::Invalid(format!(
                "the plan's t_f ({} s) is far beyond the target's propagated span ({span} s)",
                p.tf
            )));
        }
        span = 2.0 * p.tf;
    };
    let law = p.law();
    let curves = problem.curves(p.boundary(), &law)?;
    let three = |v: &[f64]| [v[0], v[1], v[2]];
    Ok(DockingSolution {
        status: p.status.clone(),
        tf: p.tf,
        objective: p.objective,
        law,
        curves,
        iterations: p.iterations + lower_iterations,
        starts: p.starts,
        best_start: p.best_start,
        refinements: p.refinements,
        max_abs_force_nodes: three(&p.max_abs_controls_nodes[..3]),
        max_abs_torque_nodes: three(&p.max_abs_controls_nodes[3..]),
        max_abs_force_dense: three(&p.max_abs_controls_dense[..3]),
        max_abs_torque_dense: three(&p.max_abs_controls_dense[3..]),
        dense_violation: p.dense_violation,
        decision: p.decision,
        taus: p.taus,
        problem,
        settings: s.clone(),
    })
}

/// The outcome of [`DockingSolution::verify`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DockingCheck {
    /// Distance between the two ports at `t_f`, flying the chaser's planned force and torque
    /// and the target's torque-free motion forward, m.
    pub port_position_error_m: f64,
    /// Difference of the ports' velocities at `t_f`, m/s.
    pub port_velocity_error_mps: f64,
    /// Full mode: the angle between the chaser's attitude and the docked one, degrees.
    pub attitude_error_deg: Option<f64>,
    /// Full mode: the relative angular velocity, deg/s.
    pub rate_error_degps: Option<f64>,
    /// Largest relative excess over a force or torque bound on the checked samples.
    pub bound_violation: f64,
    /// Smallest distance from the target centre on the samples, m.
    pub min_keep_out_distance_m: f64,
    /// Whether the ports meet within 1e-6 of the start distance (and 1e-6 of the target's
    /// port speed for the velocities), the attitude within 1e-5 deg and the rate within
    /// 1e-6 of the target's, and every bound holds to 1e-6.
    pub passed: bool,
}

/// `a x b`.
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

impl DockingSolution {
    fn lambda(&self, tau: f64) -> [f64; 4] {
        self.law.jet(tau.clamp(0.0, 1.0))
    }

    /// The decision vector of the same docking at the higher odd `order`, whose curves match
    /// these curves' end derivatives: per end, the body rate's time derivatives `1..k-1` and
    /// the position's `2..k` (`k = (order + 1) / 2`) from this solution's curves, those
    /// beyond the jets' third derivative zero; the port mode's free end and the speed law as
    /// they are. The position curve is then this one exactly (a polynomial is its own Hermite
    /// interpolant at a higher degree); the attitude curve matches it to the jerk at both
    /// ends and stays a few degrees from it in between (the cumulative form is not closed
    /// under degree elevation).
    fn raised(&self, order: usize) -> Vec<f64> {
        let per = (order - 1) / 2 - 1;
        let (mut attitude, mut position) = (vec![], vec![]);
        for tau in [0.0, 1.0] {
            // the curves' tau-jets in time (the inverse of the map of Eqs. 25-28), the body
            // rate and its derivatives from the quaternion jet (Eq. 22 and its derivative)
            let lam = self.law.jet(tau);
            let q = virtual_to_time(&self.curves.attitude.jet(tau, 3), lam);
            let r = virtual_to_time(&self.curves.position.jet(tau, 3), lam);
            let rates = body_rates(&q);
            for j in 1..=per {
                attitude.extend(match j {
                    1 => rates.alpha,
                    2 => rates.jerk,
                    _ => [0.0; 3],
                });
                // (the jet's derivatives of order 2 and 3, then zeros)
                position.extend(match j + 1 {
                    m @ (2 | 3) => [r.d[m][0], r.d[m][1], r.d[m][2]],
                    _ => [0.0; 3],
                });
            }
        }
        let own = self.problem.boundary_len();
        let free_end = 12 * self.problem.orders_per_end();
        let mut x = attitude;
        x.extend(position);
        x.extend(&self.decision[free_end..own]);
        x.extend(&self.decision[own..]);
        x
    }

    /// The chaser's attitude, body rate, position, velocity, body force and torque at `tau`.
    #[allow(clippy::type_complexity)]
    pub fn chaser(
        &self,
        tau: f64,
    ) -> (Quat<f64>, [f64; 3], [f64; 3], [f64; 3], [f64; 3], [f64; 3]) {
        let basis = self.problem.point(tau);
        self.problem
            .state(&self.curves, &basis, tau, self.lambda(tau))
    }

    /// The time at `tau`.
    pub fn time(&self, tau: f64) -> f64 {
        self.law.time(tau)
    }

    /// The trajectory at `taus`: the chaser's CW position and velocity, attitude and body
    /// rate (states), its body force and torque, then the target's attitude and body rate
    /// (the CSV's column order).
    pub fn trajectory_at(&self, taus: &[f64]) -> Trajectory {
        let mut tr = Trajectory {
            t: vec![],
            tau: vec![],
            lambda: vec![],
            state_names: [
                "x", "y", "z", "vx", "vy", "vz", "q1", "q2", "q3", "q4", "wx", "wy", "wz",
            ]
            .map(String::from)
            .to_vec(),
            states: vec![],
            control_names: [
                "Fx", "Fy", "Fz", "Tx", "Ty", "Tz", "tq1", "tq2", "tq3", "tq4", "twx", "twy", "twz",
            ]
            .map(String::from)
            .to_vec(),
            controls: vec![],
        };
        for &tau in taus {
            let (q, w, r, v, f, t) = self.chaser(tau);
            let time = self.time(tau);
            let (p, wt) = self.problem.target().state(time);
            tr.t.push(time);
            tr.tau.push(tau);
            tr.lambda.push(self.lambda(tau)[0]);
            let mut s: Vec<f64> = r.iter().chain(&v).copied().collect();
            s.extend(q.to_array());
            s.extend(w);
            tr.states.push(s);
            let mut u: Vec<f64> = f.iter().chain(&t).copied().collect();
            u.extend(p.to_array());
            u.extend(wt);
            tr.controls.push(u);
        }
        tr
    }

    /// Sample at the evaluation points (`None`) or at `linspace(0, 1, samples)`.
    pub fn trajectory(&self, samples: Option<usize>) -> Trajectory {
        match samples {
            Some(m) => self.trajectory_at(&linspace(m.max(2))),
            None => self.trajectory_at(&self.taus),
        }
    }

    /// Check the docking independently of the planner: the chaser's translation
    /// (Clohessy-Wiltshire, the body force turned by the flown attitude) and rotation (Euler's
    /// equations, with the frame's rotation where modelled) integrated forward under the planned
    /// force and torque together with the target's torque-free motion, in `tau`
    /// (Dormand-Prince, relative tolerance 1e-12; the target is not the planner's Taylor
    /// propagation but integrated anew); then the ports, attitudes and rates compared, and the bounds and the keep-out distance sampled (4001 points and the
    /// evaluation points in the continuous mode, the evaluation points in the paper's).
    pub fn verify(&self) -> Result<DockingCheck, TransferError> {
        let d = self.problem.docking();
        // chaser and target flown together, the planned body force and torque as the
        // controls of the pseudospectral model's dynamics (states [r, v, q, omega, p,
        // omega_t (, t)]), in tau: dx/dtau = f(x, u(tau)) / lambda(tau)
        let ocp = DockingOcp::new(d, self.tf.max(1e-9))?;
        let tol = Tolerances {
            rtol: 1e-12,
            atol: 1e-14,
            max_steps: 2_000_000,
        };
        let x = integrate(
            |tau, x, dx| {
                let tau = tau.clamp(0.0, 1.0);
                let (_, _, _, _, f_b, torque) = self.chaser(tau);
                let u = [f_b[0], f_b[1], f_b[2], torque[0], torque[1], torque[2]];
                ocp.dynamics(x, &u, dx);
                let lam = self.lambda(tau)[0];
                for v in dx.iter_mut() {
                    *v /= lam;
                }
            },
            0.0,
            &ocp.initial_state(),
            1.0,
            tol,
        )?;
        let unit = |a: &[f64]| {
            let q = Quat::new(a[0], a[1], a[2], a[3]);
            q * (1.0 / q.norm_sq().sqrt())
        };
        let (q, p) = (unit(&x[6..10]), unit(&x[13..17]));
        let wt_w = p.rotate([x[17], x[18], x[19]]);
        let wc_w = q.rotate([x[10], x[11], x[12]]);
        // the ports and their velocities: the model's end conditions on the flown state
        let (dp, dv) = ocp.port_mismatch(&x);
        let port_position_error_m = norm(dp);
        let port_velocity_error_mps = norm(dv);
        // (the speed scale of the relative test: the target port's)
        let port_t_v = cross(wt_w, p.rotate(d.target_port));
        let (attitude_error_deg, rate_error_degps) = match d.mode {
            DockingMode::Full { q_dock } => (
                Some(attitude_error_deg(q, p * q_dock)),
                Some(norm(sub(wc_w, wt_w)).to_degrees()),
            ),
            DockingMode::Port { .. } => (None, None),
        };
        let taus = match self.settings.plan.feasibility {
            Feasibility::Continuous => {
                let mut t = linspace(4001);
                t.extend(&self.taus);
                t.sort_by(|a, b| a.total_cmp(b));
                t.dedup();
                t
            }
            Feasibility::Points => self.taus.clone(),
        };
        let (mut bound_violation, mut min_d) = (0.0f64, f64::INFINITY);
        for &tau in &taus {
            let (_, _, r, _, f, t) = self.chaser(tau);
            for i in 0..3 {
                bound_violation = bound_violation.max(f[i].abs() / d.force_max[i] - 1.0);
                let (lo, hi) = (d.torque_bounds.min[i], d.torque_bounds.max[i]);
                bound_violation = bound_violation.max((t[i] - hi) / hi).max((lo - t[i]) / -lo);
            }
            let dist = norm(r);
            min_d = min_d.min(dist);
            if let Some(k) = d.keep_out_radius {
                bound_violation = bound_violation.max(1.0 - dist / k);
            }
        }
        let length = norm(d.r0).max(1.0);
        let speed = norm(port_t_v).max(length / self.tf);
        let rate = norm(wt_w).max(1e-6);
        let passed = port_position_error_m <= 1e-6 * length
            && port_velocity_error_mps <= 1e-6 * speed
            && attitude_error_deg.is_none_or(|a| a <= 1e-5)
            && rate_error_degps.is_none_or(|w| w.to_radians() <= 1e-6 * rate)
            && bound_violation <= 1e-6;
        Ok(DockingCheck {
            port_position_error_m,
            port_velocity_error_mps,
            attitude_error_deg,
            rate_error_degps,
            bound_violation,
            min_keep_out_distance_m: min_d,
            passed,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_raised_start_has_the_lower_orders_position_and_end_rates() {
        // (the port mode: its free end must be carried too)
        let d = Docking::literature(DockingMode::Port {
            q_dock: Quat::new(0.0, 0.0, 1.0, 0.0),
        });
        let s = DockingSettings {
            plan: PlanSettings {
                points: 25,
                ..default_plan()
            },
            ..DockingSettings::default()
        };
        let low = solve(&d, &s).unwrap();
        let x = low.raised(7);
        let high = DockingProblem::new(&d, 7, low.problem.target().span()).unwrap();
        let nb = high.boundary_len();
        assert_eq!(
            x.len(),
            nb + low.decision.len() - low.problem.boundary_len()
        );
        // the same speed law, so the same times
        let law = low.law;
        let curves = high.curves(&x[..nb], &law).unwrap();
        let mut worst_r: f64 = 0.0;
        let mut worst_q: f64 = 0.0;
        for i in 0..=100 {
            let tau = i as f64 / 100.0;
            let lam = law.jet(tau);
            let (q5, _, r5, ..) = low
                .problem
                .state(&low.curves, &low.problem.point(tau), tau, lam);
            let (q7, _, r7, ..) = high.state(&curves, &high.point(tau), tau, lam);
            for k in 0..3 {
                worst_r = worst_r.max((r7[k] - r5[k]).abs());
            }
            worst_q = worst_q.max(attitude_error_deg(q5, q7));
        }
        // a polynomial is its own Hermite interpolant at a higher degree
        assert!(worst_r < 1e-9, "position differs by {worst_r} m");
        // the attitude curve is another member of the family (the cumulative form is not
        // closed under degree elevation), a few degrees from the lower one
        assert!(worst_q < 10.0, "attitude differs by {worst_q} deg");
        // at both ends: the body rate, angular acceleration and jerk of the lower curve
        for tau in [0.0, 1.0] {
            let lam = law.jet(tau);
            let a = body_rates(&virtual_to_time(&low.curves.attitude.jet(tau, 3), lam));
            let b = body_rates(&virtual_to_time(&curves.attitude.jet(tau, 3), lam));
            // (relative to each derivative's largest component)
            let close = |u: [f64; 3], v: [f64; 3]| {
                let m = u.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                (0..3).all(|k| (u[k] - v[k]).abs() <= 1e-8 * m)
            };
            assert!(close(a.omega, b.omega), "{a:?} {b:?}");
            assert!(close(a.alpha, b.alpha), "{a:?} {b:?}");
            assert!(close(a.jerk, b.jerk), "{a:?} {b:?}");
        }
    }
}
