//! The IDVD time-optimal slew planner (Sections IV-V and the Appendix of the paper): the
//! slew as a model of the generic planner ([`SlewProblem`], planned by
//! [`solvers::idvd`] with its hand-written Jacobian), and the wrappers a user of the
//! attitude crate calls ([`solve`], [`SlewSettings`], [`SlewSolution`]).
//!
//! Decision variables (order `n = 2k + 1`): the body-rate derivatives of orders `1..k-1`
//! (angular acceleration, jerk, ...) at both ends, unless pinned, and the speed-law
//! parameters: 11 for order 5 with Eq. 20, 17 for order 7, as in the paper. The cost is
//! `t_f = t(1)`; the constraints are `T_min <= T <= T_max` at the evaluation points (or
//! everywhere, [`Feasibility::Continuous`]) and the speed law's positivity conditions. Every
//! iterate meets the boundary conditions exactly (boundary matching), so only the bounds can
//! be violated. The paper's initial guess (`a = 1/(2 phi)`, all else zero) is an eigenaxis
//! slew and, for rest-to-rest maneuvers, a KKT point by symmetry: the planner starts from
//! seeded symmetry-breaking boundary accelerations instead (see [`solvers::idvd`] for the
//! multi-start staging and the continuous mode).
mod jacobian;
mod model;
mod verify;
pub use jacobian::SlewTangent;
pub use model::{SlewCurves, SlewProblem};
pub use solvers::idvd::{Feasibility, Objective, QpBackend};
pub use verify::{SlewCheck, ATTITUDE_TOL_DEG, BOUND_TOL, MAX_HALVINGS, RATE_TOL, SEGMENTS};

use crate::bernstein::cumulative;
use crate::rigid_body::body_rates;
use crate::{AttitudeError, Quat, QuatBezier, RigidBody, TorqueBounds};
use flatness_core::time_map::virtual_to_time;
use flatness_core::trajectory::{linspace, sample};
use flatness_core::{SpeedLaw, SpeedLawKind, Trajectory};
use serde::{Deserialize, Serialize};
use solvers::idvd::{plan_with_jacobian, PlanSettings, MAX_FREE};
use solvers::{SqpSettings, SqpStatus};

/// A maneuver: body, torque bounds and boundary attitudes and rates.
#[derive(Debug, Clone, PartialEq)]
pub struct Maneuver {
    /// Rigid body.
    pub body: RigidBody,
    /// Torque bounds (Eq. 5).
    pub bounds: TorqueBounds,
    /// Start attitude.
    pub q0: Quat<f64>,
    /// Final attitude (sign chosen for the shorter rotation from `q0`).
    pub qf: Quat<f64>,
    /// Start body rate.
    pub w0: [f64; 3],
    /// Final body rate.
    pub wf: [f64; 3],
}

impl Maneuver {
    /// Validate and build. `qf` is replaced by `-qf` when `q0 . qf < 0` (same attitude,
    /// shorter rotation); at exactly 180 deg (`q0 . qf = 0`) it is kept as given. A
    /// rest-to-rest maneuver by less than [`MIN_ANGLE`] is [`AttitudeError::ZeroManeuver`]:
    /// attitudes that close are the same within the unit-norm tolerance of the input.
    pub fn new(
        body: RigidBody,
        bounds: TorqueBounds,
        q0: [f64; 4],
        qf: [f64; 4],
        w0: [f64; 3],
        wf: [f64; 3],
    ) -> Result<Self, AttitudeError> {
        let q0 = Quat::unit(q0, "q0")?;
        let mut qf = Quat::unit(qf, "qf")?;
        if w0.iter().chain(&wf).any(|v| !v.is_finite()) {
            return Err(AttitudeError::NotFinite("boundary rate"));
        }
        if q0.dot(&qf) < 0.0 {
            qf = -qf;
        }
        let m = Self {
            body,
            bounds,
            q0,
            qf,
            w0,
            wf,
        };
        let angle = m.angle();
        if m.rest_to_rest() && angle < MIN_ANGLE {
            return Err(AttitudeError::ZeroManeuver { angle });
        }
        Ok(m)
    }

    /// Rotation angle between the end attitudes, in `[0, pi]`.
    pub fn angle(&self) -> f64 {
        let d = self.q0.conj() * self.qf;
        let s = (d.x * d.x + d.y * d.y + d.z * d.z).sqrt();
        2.0 * s.atan2(d.w.abs())
    }

    /// True when both end rates are zero.
    pub fn rest_to_rest(&self) -> bool {
        self.w0.iter().chain(&self.wf).all(|&v| v == 0.0)
    }
}

/// Highest Bezier order the planner supports: order `2k + 1` varies `6 (k - 1)` boundary
/// derivatives and three speed-law coefficients, at most [`MAX_FREE`] in all.
pub const MAX_ORDER: usize = 2 * ((MAX_FREE - 3) / 6 + 1) + 1;

/// Smallest rotation of a rest-to-rest maneuver, rad: closer attitudes are the same within
/// the 1e-9 unit-norm tolerance of the input quaternions.
pub const MIN_ANGLE: f64 = 1e-9;

/// A boundary derivative held fixed instead of varied.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pin {
    /// `false` at `t = 0`, `true` at `t_f`.
    pub at_end: bool,
    /// Derivative of the body rate: 1 = angular acceleration, 2 = jerk, ...
    pub derivative: usize,
    /// Its value (body axes).
    pub value: [f64; 3],
}

/// Planner settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SlewSettings {
    /// Bezier order (odd, >= 3).
    pub order: usize,
    /// Number of evaluation points `tau = linspace(0, 1, points)`.
    pub points: usize,
    /// Speed law.
    pub speed_law: SpeedLawKind,
    /// Where the torque bound holds.
    pub feasibility: Feasibility,
    /// Number of starts (at least 1; the first is the paper's guess).
    pub starts: usize,
    /// Seed of the symmetry-breaking starts.
    pub seed: u64,
    /// Pinned boundary derivatives.
    pub pins: Vec<Pin>,
    /// Dense-grid factor of the continuous check: `factor` grid intervals per evaluation
    /// interval, and never fewer than 240 in all (nor `20 n` for order `n`).
    pub dense_factor: usize,
    /// SQP settings.
    pub sqp: SqpSettings,
    /// QP engine.
    pub qp: QpBackend,
    /// Exact Lagrangian Hessians (second-order duals) instead of BFGS when polishing.
    pub exact_hessian: bool,
    /// SQP iterations every start gets before the most promising are continued
    /// (0: every start runs to convergence).
    pub explore_iterations: usize,
    /// Number of explored starts continued to convergence.
    pub polish: usize,
    /// Also start rest-to-rest maneuvers from the paper's guess (an eigenaxis KKT point).
    pub paper_guess: bool,
    /// Extra starting points (full decision vectors, e.g. a solution at fewer points),
    /// tried before the generated ones.
    pub warm_starts: Vec<Vec<f64>>,
    /// What the planner minimises (default: `t_f`).
    pub objective: Objective,
    /// Threads the independent starts run on (0: the machine's available parallelism): the
    /// calling thread and `threads - 1` persistent helpers, which spin for up to 2 ms after a
    /// solve before they sleep (so that the next solve finds them awake). The result does
    /// not depend on it: every start is solved the same way.
    pub threads: usize,
}

impl Default for SlewSettings {
    fn default() -> Self {
        Self {
            order: 5,
            points: 100,
            speed_law: SpeedLawKind::Eq20,
            feasibility: Feasibility::Continuous,
            starts: 4,
            seed: 1,
            pins: vec![],
            dense_factor: 10,
            sqp: PlanSettings::default().sqp,
            qp: QpBackend::GoldfarbIdnani,
            exact_hessian: false,
            explore_iterations: 10,
            polish: 4,
            paper_guess: false,
            warm_starts: vec![],
            objective: Objective::Time,
            threads: 0,
        }
    }
}

/// What the planner returns: the best trajectory found and how it was found.
#[derive(Debug, Clone, PartialEq)]
pub struct SlewSolution {
    /// Status of the winning SQP run.
    pub status: SqpStatus,
    /// Final time `t_f`.
    pub tf: f64,
    /// Full decision vector `[start derivs, end derivs, speed-law params]`.
    pub decision: Vec<f64>,
    /// Speed-law parameters.
    pub speed_params: Vec<f64>,
    /// The matched quaternion curve.
    pub curve: QuatBezier<f64>,
    /// Evaluation points of the final solve.
    pub taus: Vec<f64>,
    /// SQP iterations summed over all starts and rounds.
    pub iterations: usize,
    /// Starts run.
    pub starts: usize,
    /// Index of the winning start (warm starts first, then the generated ones in the order of
    /// [`solvers::idvd::starts`]).
    pub best_start: usize,
    /// Exchange rounds of the continuous mode (0 in points mode).
    pub refinements: usize,
    /// Largest `|T_i|` at the evaluation points.
    pub max_abs_torque_nodes: [f64; 3],
    /// Largest `|T_i|` on the dense grid.
    pub max_abs_torque_dense: [f64; 3],
    /// Largest relative violation of the bound on the dense grid (0 when within).
    pub dense_violation: f64,
    /// The maneuver.
    pub maneuver: Maneuver,
    /// The settings used.
    pub settings: SlewSettings,
}

impl SlewSolution {
    /// The decision vector of the same slew at the higher odd `order`: per end the body-rate
    /// derivatives this plan's block holds (its curve's, exactly), the higher ones zero, and
    /// the speed law as it is. The raised curve meets the same end conditions to this
    /// plan's order and stays close to it in between (the cumulative form has no exact
    /// degree elevation: its exponentials do not commute).
    pub fn raised(&self, order: usize) -> Vec<f64> {
        let per = (self.settings.order - 1) / 2 - 1;
        let per_new = (order.max(self.settings.order) - 1) / 2 - 1;
        let nb = 6 * per;
        let mut x = Vec::with_capacity(6 * per_new + self.speed_params.len());
        for end in 0..2 {
            x.extend(&self.decision[end * 3 * per..(end + 1) * 3 * per]);
            x.extend(std::iter::repeat_n(0.0, 3 * (per_new - per)));
        }
        x.extend(&self.decision[nb..]);
        x
    }

    /// Sample the trajectory at `taus`.
    pub fn trajectory_at(&self, taus: &[f64]) -> Result<Trajectory, AttitudeError> {
        Ok(sample(
            &self.curve,
            &self.settings.speed_law,
            &self.speed_params,
            &self.maneuver.body,
            taus,
        )?)
    }

    /// Sample at the evaluation points (`samples = None`) or at `linspace(0, 1, samples)`.
    pub fn trajectory(&self, samples: Option<usize>) -> Result<Trajectory, AttitudeError> {
        match samples {
            Some(m) => self.trajectory_at(&linspace(m.max(2))),
            None => self.trajectory_at(&self.taus),
        }
    }

    /// Torque at `tau`, from the curve's generic jet (Eqs. 21-23 corrected; independent of
    /// the planner's fast evaluator).
    pub fn torque(&self, tau: f64) -> [f64; 3] {
        let jet = self
            .curve
            .jet_with_basis(&cumulative(self.settings.order, tau), 2);
        let y = virtual_to_time(
            &jet,
            self.settings.speed_law.lambda(&self.speed_params, tau),
        );
        let r = body_rates(&y);
        self.maneuver.body.torque(r.omega, r.alpha)
    }
}

impl SlewSettings {
    /// The generic planner's settings for the slew `problem` (pins become entries of its
    /// boundary block).
    pub fn plan_settings(&self, problem: &SlewProblem) -> PlanSettings {
        let pins = self
            .pins
            .iter()
            .flat_map(|p| {
                (0..3).map(move |i| {
                    (
                        problem.boundary_index(p.at_end, p.derivative, i),
                        p.value[i],
                    )
                })
            })
            .collect();
        PlanSettings {
            points: self.points,
            speed_law: self.speed_law,
            feasibility: self.feasibility,
            objective: self.objective,
            starts: self.starts,
            seed: self.seed,
            pins,
            dense_factor: self.dense_factor,
            sqp: self.sqp.clone(),
            qp: self.qp,
            exact_hessian: self.exact_hessian,
            explore_iterations: self.explore_iterations,
            polish: self.polish,
            paper_guess: self.paper_guess,
            warm_starts: self.warm_starts.clone(),
            threads: self.threads,
        }
    }
}

/// A pinned boundary acceleration fixes the boundary torque: reject unreachable ones early;
/// and a pin must name a derivative the order varies.
fn check_pins(m: &Maneuver, s: &SlewSettings, per_end: usize) -> Result<(), AttitudeError> {
    for pin in &s.pins {
        if pin.derivative == 0 || pin.derivative > per_end {
            return Err(AttitudeError::Unmatchable(format!(
                "order {} varies body-rate derivatives 1..={per_end} at each end; cannot pin derivative {}",
                s.order, pin.derivative
            )));
        }
        if pin.value.iter().any(|v| !v.is_finite()) {
            return Err(AttitudeError::NotFinite("pinned boundary derivative"));
        }
    }
    for pin in s.pins.iter().filter(|p| p.derivative == 1) {
        let w = if pin.at_end { m.wf } else { m.w0 };
        let t = m.body.torque(w, pin.value);
        for i in 0..3 {
            if t[i] > m.bounds.max[i] || t[i] < m.bounds.min[i] {
                return Err(AttitudeError::Unmatchable(format!(
                    "pinned {} acceleration needs torque {:?}, outside the bounds",
                    if pin.at_end { "final" } else { "initial" },
                    t
                )));
            }
        }
    }
    Ok(())
}

/// From this order on, a slew is started from the converged plan of order `n - 2`
/// ([`SlewSolution::raised`]), and the multi-start that finds the maneuver's branch runs at
/// the lower order only: the generated starts of orders 9 and above converge slowly or not at
/// all (order 13 on Table 2: 3038 SQP iterations over 50 s; order 15: none within the limit).
pub const LADDER_FROM: usize = 9;

/// Plan a time-optimal IDVD slew.
///
/// Orders from [`LADDER_FROM`] on are planned up a ladder: the order `n - 2` plan (itself on
/// the ladder) raised to order `n` is the first start, with the constant-speed start beside
/// it; when the lower order does not converge, order `n` runs the full multi-start.
pub fn solve(m: &Maneuver, s: &SlewSettings) -> Result<SlewSolution, AttitudeError> {
    let problem = SlewProblem::new(m, s.order)?;
    check_pins(m, s, problem.orders_per_end())?;
    let mut settings = s.plan_settings(&problem);
    let mut lower_iterations = 0;
    let mut lower_starts = 0;
    if s.order >= LADDER_FROM {
        let lower_per_end = problem.orders_per_end() - 1;
        let lower = solve(
            m,
            &SlewSettings {
                order: s.order - 2,
                // (the user's warm starts are entries of the order-n block)
                warm_starts: vec![],
                pins: s
                    .pins
                    .iter()
                    .filter(|p| p.derivative <= lower_per_end)
                    .copied()
                    .collect(),
                ..s.clone()
            },
        );
        if let Some(lower) = lower.ok().filter(|l| l.status.is_converged()) {
            lower_iterations = lower.iterations;
            lower_starts = lower.starts;
            let mut x = lower.raised(s.order);
            for pin in &s.pins {
                for axis in 0..3 {
                    x[problem.boundary_index(pin.at_end, pin.derivative, axis)] = pin.value[axis];
                }
            }
            settings.warm_starts.insert(0, x);
            settings.starts = 1;
            settings.polish = 2;
        }
    }
    let plan = plan_with_jacobian(&problem, &settings)?;
    let curve = problem.curve(plan.boundary(), &plan.law())?;
    let speed_params = plan.speed_params().to_vec();
    let three = |v: &[f64]| [v[0], v[1], v[2]];
    Ok(SlewSolution {
        status: plan.status,
        tf: plan.tf,
        speed_params,
        curve,
        iterations: plan.iterations + lower_iterations,
        starts: plan.starts + lower_starts,
        best_start: plan.best_start,
        refinements: plan.refinements,
        max_abs_torque_nodes: three(&plan.max_abs_controls_nodes),
        max_abs_torque_dense: three(&plan.max_abs_controls_dense),
        dense_violation: plan.dense_violation,
        decision: plan.decision,
        taus: plan.taus,
        maneuver: m.clone(),
        settings: s.clone(),
    })
}
