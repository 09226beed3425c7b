//! Planning a [`Transfer`] with the generic IDVD planner, and checking the result by
//! forward integration.
use crate::transfer::{Transfer, TransferError, TransferProblem};
use crate::PolynomialCurve;
use flatness_core::integrate::{integrate, Tolerances};
use flatness_core::trajectory::linspace;
use flatness_core::{SpeedLaw, Trajectory};
use serde::Serialize;
use solvers::idvd::{plan, Feasibility, PlanSettings};
use solvers::SqpStatus;

/// Settings of a transfer plan: the curve's order and the generic planner's settings
/// (pins are entries of [`TransferProblem`]'s boundary block, see
/// [`TransferProblem::boundary_index`]).
#[derive(Debug, Clone, PartialEq)]
pub struct TransferSettings {
    /// Odd order of the position polynomial, at least 3.
    pub order: usize,
    /// The planner's settings.
    pub plan: PlanSettings,
}

impl Default for TransferSettings {
    fn default() -> Self {
        Self {
            order: 5,
            plan: PlanSettings::default(),
        }
    }
}

/// A planned transfer.
#[derive(Debug, Clone, PartialEq)]
pub struct TransferSolution {
    /// Status of the winning SQP run.
    pub status: SqpStatus,
    /// Final time, s.
    pub tf: f64,
    /// The objective at the solution.
    pub objective: f64,
    /// Full decision vector `[boundary block, speed-law parameters]` (the user's law).
    pub decision: Vec<f64>,
    /// Speed-law parameters.
    pub speed_params: Vec<f64>,
    /// The position curve.
    pub curve: PolynomialCurve<f64, 3>,
    /// Evaluation points of the final solve.
    pub taus: Vec<f64>,
    /// SQP iterations over all starts and rounds.
    pub iterations: usize,
    /// Starts run.
    pub starts: usize,
    /// The winning start.
    pub best_start: usize,
    /// Exchange rounds of the continuous mode.
    pub refinements: usize,
    /// Largest `|F_i|` at the evaluation points, N.
    pub max_abs_force_nodes: [f64; 3],
    /// Largest `|F_i|` of the continuous force (dense grid refined at its maxima), N.
    pub max_abs_force_dense: [f64; 3],
    /// Largest relative violation of any constraint on the dense grid (0 within).
    pub dense_violation: f64,
    /// The problem.
    pub problem: TransferProblem,
    /// The settings used.
    pub settings: TransferSettings,
}

/// Plan a transfer.
pub fn solve(t: &Transfer, s: &TransferSettings) -> Result<TransferSolution, TransferError> {
    let problem = TransferProblem::new(t, s.order)?;
    let p = plan(&problem, &s.plan)?;
    let curve = problem.curve(p.boundary(), &p.law())?;
    let three = |v: &[f64]| [v[0], v[1], v[2]];
    let speed_params = p.speed_params().to_vec();
    Ok(TransferSolution {
        status: p.status,
        tf: p.tf,
        objective: p.objective,
        speed_params,
        curve,
        iterations: p.iterations,
        starts: p.starts,
        best_start: p.best_start,
        refinements: p.refinements,
        max_abs_force_nodes: three(&p.max_abs_controls_nodes),
        max_abs_force_dense: three(&p.max_abs_controls_dense),
        dense_violation: p.dense_violation,
        decision: p.decision,
        taus: p.taus,
        problem,
        settings: s.clone(),
    })
}

/// Final position error a verified transfer may have, relative to the transfer's length
/// scale (the largest of `|r0|`, `|rf|`, `|rf - r0|`, 1 m).
pub const POSITION_TOL: f64 = 1e-6;
/// Final velocity error, relative to the largest speed along the transfer.
pub const VELOCITY_TOL: f64 = 1e-6;
/// Relative excess over the force bounds (and into the keep-out sphere) a verified transfer
/// may have where they are imposed.
pub const BOUND_TOL: f64 = 1e-6;

/// The outcome of [`TransferSolution::verify`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TransferCheck {
    /// `|r(t_f) - r_f|` of the forward integration, m.
    pub position_error: f64,
    /// `|v(t_f) - v_f|`, m/s.
    pub velocity_error: f64,
    /// The length scale of the relative position test, m.
    pub length_scale: f64,
    /// The speed scale of the relative velocity test, m/s.
    pub speed_scale: f64,
    /// Largest relative excess over a force bound on the checked samples (0 within).
    pub bound_violation: f64,
    /// Largest `|F|` on the samples, N.
    pub max_force_norm: f64,
    /// Smallest distance from the keep-out centre on the samples, m (no keep-out: absent).
    pub min_keep_out_distance: Option<f64>,
    /// Whether every error is within its tolerance.
    pub passed: bool,
}

impl TransferSolution {
    /// The speed law's `lambda` at `tau`.
    fn lambda(&self, tau: f64) -> [f64; 4] {
        self.settings
            .plan
            .speed_law
            .lambda(&self.speed_params, tau.clamp(0.0, 1.0))
    }

    /// Position, velocity, acceleration and force at `tau`.
    pub fn state(&self, tau: f64) -> [[f64; 3]; 4] {
        let s = self.problem.state(&self.curve, tau, self.lambda(tau));
        s.map(|v| [v[0], v[1], v[2]])
    }

    /// The trajectory at `taus`: columns `x,y,z,vx,vy,vz,ax,ay,az` and `Fx,Fy,Fz`.
    pub fn trajectory_at(&self, taus: &[f64]) -> Trajectory {
        let law = self.settings.plan.speed_law;
        let mut tr = Trajectory {
            t: vec![],
            tau: vec![],
            lambda: vec![],
            state_names: ["x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az"]
                .map(String::from)
                .to_vec(),
            states: vec![],
            control_names: ["Fx", "Fy", "Fz"].map(String::from).to_vec(),
            controls: vec![],
        };
        for &tau in taus {
            let [r, v, a, f] = self.state(tau);
            tr.t.push(law.time(&self.speed_params, tau));
            tr.tau.push(tau);
            tr.lambda.push(self.lambda(tau)[0]);
            tr.states
                .push(r.iter().chain(&v).chain(&a).copied().collect());
            tr.controls.push(f.to_vec());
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

    /// Check the transfer independently of the planner: the dynamics integrated forward
    /// under the planned force from `(r0, v0)` (Dormand-Prince at a relative tolerance of
    /// 1e-12, in the virtual argument: `dx/dtau = f(x, F(tau)) / lambda(tau)`), compared with
    /// `(rf, vf)`; the force and the keep-out distance on 4001 samples and the evaluation
    /// points (in the paper's setting: the evaluation points only).
    pub fn verify(&self) -> Result<TransferCheck, TransferError> {
        let t = self.problem.transfer();
        let mut x0 = t.r0.to_vec();
        x0.extend(t.v0);
        let tol = Tolerances {
            rtol: 1e-12,
            atol: 1e-14,
            max_steps: 1_000_000,
        };
        let x = integrate(
            |tau, x, dx| {
                let tau = tau.clamp(0.0, 1.0);
                let f = self.state(tau)[3];
                let r = nalgebra::Vector3::new(x[0], x[1], x[2]);
                let v = nalgebra::Vector3::new(x[3], x[4], x[5]);
                let drift = t.dynamics.drift(&r, &v);
                let lam = self.lambda(tau)[0];
                for i in 0..3 {
                    dx[i] = x[3 + i] / lam;
                    dx[3 + i] = (drift[i] + f[i] / t.mass) / lam;
                }
            },
            0.0,
            &x0,
            1.0,
            tol,
        )?;
        let norm = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let diff = |a: &[f64], b: [f64; 3]| norm([a[0] - b[0], a[1] - b[1], a[2] - b[2]]);
        let position_error = diff(&x[..3], t.rf);
        let velocity_error = diff(&x[3..], t.vf);
        let taus = match self.settings.plan.feasibility {
            Feasibility::Continuous => {
                let mut v = linspace(4001);
                v.extend(&self.taus);
                v.sort_by(|a, b| a.total_cmp(b));
                v.dedup();
                v
            }
            Feasibility::Points => self.taus.clone(),
        };
        let (mut bound_violation, mut max_force_norm, mut speed_scale) = (0.0f64, 0.0f64, 0.0f64);
        let mut min_d = f64::INFINITY;
        for &tau in &taus {
            let [r, v, _, f] = self.state(tau);
            for (fi, b) in f.iter().zip(&t.force_max) {
                bound_violation = bound_violation.max(fi.abs() / b - 1.0);
            }
            if let Some(n) = t.force_norm_max {
                bound_violation = bound_violation.max(norm(f) / n - 1.0);
            }
            if let Some(k) = &t.keep_out {
                let d = diff(&r, k.center);
                min_d = min_d.min(d);
                bound_violation = bound_violation.max(1.0 - d / k.radius);
            }
            max_force_norm = max_force_norm.max(norm(f));
            speed_scale = speed_scale.max(norm(v));
        }
        let length_scale = norm(t.r0).max(norm(t.rf)).max(diff(&t.r0, t.rf)).max(1.0);
        let speed_scale = speed_scale.max(length_scale / self.tf);
        let passed = position_error <= POSITION_TOL * length_scale
            && velocity_error <= VELOCITY_TOL * speed_scale
            && bound_violation <= BOUND_TOL;
        Ok(TransferCheck {
            position_error,
            velocity_error,
            length_scale,
            speed_scale,
            bound_violation,
            max_force_norm,
            min_keep_out_distance: t.keep_out.map(|_| min_d),
            passed,
        })
    }
}
