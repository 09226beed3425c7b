//! The IDVD time-optimal slew planner (Sections IV-V and the Appendix of the paper).
//!
//! Decision variables (order `n = 2k + 1`): the body-rate derivatives of orders `1..k-1`
//! (angular acceleration, jerk, ...) at both ends, unless pinned, and the speed-law
//! parameters: 11 for order 5 with Eq. 20, 17 for order 7, as in the paper. The cost is
//! `t_f = t(1)`; the constraints are `T_min <= T <= T_max` at the evaluation points and
//! the speed law's positivity conditions. Every iterate meets the boundary conditions
//! exactly (boundary matching), so only the bounds can be violated.
//!
//! **Starts.** The paper's initial guess (`a = 1/(2 phi)`, all else zero) is an eigenaxis
//! slew and, for rest-to-rest maneuvers, a KKT point by symmetry: an exact-derivative
//! solver stays on it. The planner therefore runs deterministic starts (see [`starts()`]):
//! seeded symmetry-breaking boundary accelerations with the speed scaled to the torque bound,
//! plus the paper's guess when the boundary rates are not zero. Every start gets
//! [`SlewSettings::explore_iterations`] SQP iterations on a 25-point grid; the
//! [`SlewSettings::polish`] most promising continue on that grid to a loose tolerance; the best
//! of them (and every branch within 0.2 % of it, one per coarse KKT point) is then solved on
//! the evaluation points from its coarse solution and quasi-Newton Hessian, and the best
//! converged one is returned with the number of starts and the winner (default 4 starts, all
//! polished: with no more starts than polished runs, each is explored and polished in one
//! task). Independent starts run on [`SlewSettings::threads`] threads (a worker done
//! polishing starts the fine solves of the runs polished so far, and in the paper's setting
//! checks them on the dense grid); the result does not depend on the thread count. The SQP works on
//! scaled variables (accelerations by `T/I`, jerks by a rise time, the speed law by
//! `1/(2 phi)`).
//!
//! **Feasibility.** [`Feasibility::Points`] is the paper's setting: the bound holds at the
//! evaluation points only, and the continuous torque overshoots between them.
//! [`Feasibility::Continuous`] finds the continuous maxima of every torque series (axis and
//! side) on a dense grid, refined by Brent's method, and gives each near-active one a
//! moving-maximum row ([`Bracket`]): the smallest slack of that series within one grid
//! spacing, re-located at every evaluation, with the partial gradient at the maximiser
//! (envelope theorem). Exchange rounds check the dense grid at the winner of the fine solve,
//! add rows (or fixed points) and re-solve from it, until it is within the bound to 1e-7
//! (when the evaluation points are the coarse grid, the coarse winner's maxima seed the rows
//! of the fine solve). A fixed added point only bounds the torque where the maximum was, and
//! the maximum moves with the solution (the exchange then converges linearly, about 4x per
//! round); a moving row follows it, so one round usually suffices.
mod extremum;
mod fast;
mod parallel;
mod problem;
mod starts;
mod tangent;
mod team;
mod verify;
pub use starts::starts;
pub use verify::{SlewCheck, ATTITUDE_TOL_DEG, BOUND_TOL, RATE_TOL};

use parallel::{par_map, pipelined};
use problem::Profile;
pub use problem::{
    curve_from_parts, curve_of, torque_with_basis, Bracket, Layout, SlewNlp, LAMBDA_MARGIN,
    MAX_FREE,
};

use crate::bernstein::{cumulative, cumulative_into};
use crate::{AttitudeError, Quat, QuatBezier, RigidBody, TorqueBounds};
use flatness_core::trajectory::{linspace, sample};
use flatness_core::{SpeedLaw, SpeedLawKind, Trajectory};
use serde::{Deserialize, Serialize};
use solvers::{ClarabelQp, HessianApproximation, Scaled, Sqp, SqpSettings, SqpStatus};
use std::sync::OnceLock;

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

/// Where the torque bound must hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Feasibility {
    /// At the evaluation points only (the paper's setting).
    Points,
    /// Everywhere, to 1e-6 relative on a dense grid.
    Continuous,
}

/// QP engine of the SQP subproblems.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum QpBackend {
    /// Dense dual active set (Goldfarb-Idnani); the default, chosen by measurement.
    GoldfarbIdnani,
    /// Clarabel's interior point.
    Clarabel,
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
            sqp: SqpSettings {
                nonmonotone: NONMONOTONE_WINDOW,
                ..SqpSettings::default().max_iter(300).tol(1e-9)
            },
            qp: QpBackend::GoldfarbIdnani,
            exact_hessian: false,
            explore_iterations: 10,
            polish: 4,
            paper_guess: false,
            warm_starts: vec![],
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
    /// [`starts()`]).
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

    /// Torque at `tau`.
    pub fn torque(&self, tau: f64) -> [f64; 3] {
        torque_with_basis(
            &self.maneuver,
            self.settings.speed_law,
            &self.speed_params,
            &self.curve,
            tau,
            &cumulative(self.settings.order, tau),
        )
    }
}

/// Relative violation of the torque bounds (positive outside, `max` over the axes).
fn violation(m: &Maneuver, t: [f64; 3]) -> f64 {
    (0..3)
        .map(|i| {
            ((t[i] - m.bounds.max[i]) / m.bounds.max[i])
                .max((m.bounds.min[i] - t[i]) / -m.bounds.min[i])
        })
        .fold(f64::NEG_INFINITY, f64::max)
}

/// Per-axis max `|T|`, the largest relative violation of the bounds (0 when within) and the
/// violation at every point of `taus` (with their cumulative bases when given: `order`
/// entries per point in one slice).
fn torque_stats(
    m: &Maneuver,
    profile: &Profile,
    taus: &[f64],
    bases: Option<(&[[f64; 4]], usize)>,
) -> ([f64; 3], f64, Vec<f64>) {
    let mut mx = [0.0f64; 3];
    let mut worst = 0.0f64;
    let mut viol = Vec::with_capacity(taus.len());
    for (j, &tau) in taus.iter().enumerate() {
        let t = match bases {
            Some((b, n)) => profile.torque_with_basis(tau, &b[j * n..(j + 1) * n]),
            None => profile.torque(tau),
        };
        for i in 0..3 {
            mx[i] = mx[i].max(t[i].abs());
        }
        let v = violation(m, t);
        worst = worst.max(v);
        viol.push(v);
    }
    (mx, worst.max(0.0), viol)
}

#[derive(Clone)]
struct Run {
    violation: f64,
    /// The last iterate (where `hessian` belongs).
    last: Vec<f64>,
    hessian: Vec<f64>,
    status: SqpStatus,
    x: Vec<f64>,
    f: f64,
    iterations: usize,
}

fn run_sqp(
    m: &Maneuver,
    layout: &Layout,
    taus: &[f64],
    x0: &[f64],
    settings: &SqpSettings,
    qp: QpBackend,
) -> Run {
    run_sqp_from(m, layout, (taus, &[]), x0, None, settings, qp)
}

/// One SQP solve on the grid `rows.0` with the moving-maximum rows `rows.1`.
fn run_sqp_from(
    m: &Maneuver,
    layout: &Layout,
    rows: (&[f64], &[Bracket]),
    x0: &[f64],
    hessian: Option<&[f64]>,
    settings: &SqpSettings,
    qp: QpBackend,
) -> Run {
    let mut nlp = SlewNlp::new(m, layout, rows.0.to_vec()).with_brackets(rows.1.to_vec());
    let scale = variable_scale(m, layout);
    let mut scaled = Scaled {
        inner: &mut nlp,
        scale,
    };
    let z0 = scaled.rescale(x0);
    let r =
        match qp {
            QpBackend::GoldfarbIdnani => {
                Sqp::new(settings.clone()).solve_from(&mut scaled, &z0, hessian, None)
            }
            QpBackend::Clarabel => Sqp::with_qp(settings.clone(), ClarabelQp::default())
                .solve_from(&mut scaled, &z0, hessian, None),
        };
    Run {
        status: r.status,
        x: scaled.unscale(&r.x),
        f: r.f,
        iterations: r.iterations,
        violation: r.kkt.feasibility,
        last: scaled.unscale(&r.last),
        hessian: r.hessian,
    }
}

/// Typical magnitudes of the free variables: angular accelerations `T_max / I`, higher
/// derivatives that over a rise time of a tenth of the eigenaxis half-slew, speed-law
/// parameters the paper's guess `1 / (2 phi)`.
fn variable_scale(m: &Maneuver, layout: &Layout) -> Vec<f64> {
    let per_end = layout.orders_per_end();
    let nb = 6 * per_end;
    let inertia = m.body.inertia();
    let phi = m.angle().max(1e-2);
    let acc: Vec<f64> = (0..3)
        .map(|i| m.bounds.max[i].min(-m.bounds.min[i]) / inertia[i][i])
        .collect();
    let amin = acc.iter().copied().fold(f64::INFINITY, f64::min);
    let t_rise = JERK_RISE * (phi / amin).sqrt();
    layout
        .free
        .iter()
        .map(|&i| {
            if i < nb {
                let d = (i % (3 * per_end)) / 3 + 1;
                acc[i % 3] / t_rise.powi(d as i32 - 1)
            } else {
                LAW_SCALE / (2.0 * phi)
            }
        })
        .collect()
}

/// Window of the planner's non-monotone line search (`SqpSettings::nonmonotone`). With the
/// monotone search the polish spends long runs at `alpha = 0.1`: the full QP step raises the
/// l1 merit (the active torque points shift between neighbours) and each iteration keeps a
/// tenth of it. Comparing with the worst merit of the last 8 iterates lets those steps
/// through: 25 % fewer SQP iterations over Tables 2-6 at 100 points (order 7: Table 2
/// 225 -> 171, Table 5 716 -> 225), every reproduce row at the same `t_f`.
pub const NONMONOTONE_WINDOW: usize = 8;

/// Evaluation points of the exploration stage.
const EXPLORE_POINTS: usize = 25;

/// Relative violation of the torque bound the continuous mode accepts on its dense grid
/// (refined at the maxima).
const CONTINUOUS_TOL: f64 = 1e-7;
/// Fewest intervals of the dense grid of the continuous check (its spacing in `tau` at most
/// 1/240, what `dense_factor = 10` gives at 25 evaluation points).
const MIN_DENSE_INTERVALS: usize = 240;
/// Maxima within this relative slack of the bound get a moving-maximum row.
const NEAR_ACTIVE: f64 = 1e-3;
/// Exchange rounds of the continuous mode.
const MAX_ROUNDS: usize = 12;

/// Optimality tolerance of the coarse polish.
const COARSE_TOL: f64 = 1e-6;
/// Iteration limit of the coarse polish.
const COARSE_MAX_ITER: usize = 200;

/// The coarse polish stops as stalled after this many consecutive short line-search steps
/// with `t_f` stagnant to [`COARSE_STALL_CHANGE`] (a creep along the torque bound as the
/// active points switch between neighbours: the fine solve on the evaluation points takes
/// over from the best feasible iterate).
const COARSE_STALL_WINDOW: usize = 5;
/// Relative `t_f` change below which the coarse polish counts as stagnant.
const COARSE_STALL_CHANGE: f64 = 1e-6;

/// Coarse-grid branches within this relative `t_f` of the coarse winner are also solved on
/// the evaluation points.
const REFINE_MARGIN: f64 = 2e-3;

/// Rise time of the boundary jerk, as a fraction of the eigenaxis half-slew time.
const JERK_RISE: f64 = 0.1;
/// Scale of the speed-law parameters relative to the paper's guess.
const LAW_SCALE: f64 = 1.0;

/// Converged runs closer than this in every scaled variable are the same KKT point. (Runs
/// at the same `t_f` but elsewhere, e.g. mirror images of a symmetric maneuver, are all
/// kept: their fine solves can differ, Table 5 order 7 at 50 points with Eq. 36.)
const SAME_POINT: f64 = 1e-7;

/// Whether two converged runs ended at the same point (within [`SAME_POINT`] in the
/// variables scaled by `scale`).
fn same_point(a: &Run, b: &Run, scale: &[f64]) -> bool {
    a.status.is_converged()
        && b.status.is_converged()
        && a.x.len() == b.x.len()
        && a.x
            .iter()
            .zip(&b.x)
            .zip(scale)
            .all(|((u, v), s)| (u - v).abs() <= SAME_POINT * s)
}

/// The polished runs (positions in `done`, which is in start order) that get a fine solve,
/// best first: the runs ranked by [`rank`] (feasible ones by `t_f`, converged or not: a
/// loose polish may stop short on the best branch), the winner and every feasible one within
/// [`REFINE_MARGIN`] of it, without repeats of a converged point ([`same_point`]: traced
/// over Tables 2-6, Eq. 20, both orders, 10 of 32 such runs, 1e-12..1e-9 apart in scaled
/// variables, would repeat the same fine solve).
fn refine_set(done: &[(usize, &(usize, Run))], scale: &[f64]) -> Vec<usize> {
    let mut order: Vec<(usize, &Run)> = done.iter().map(|(j, c)| (*j, &c.1)).collect();
    // (stable: ties stay in start order)
    order.sort_by(|a, b| rank(a.1).total_cmp(&rank(b.1)));
    let Some(lead) = order.first().map(|c| c.1.f) else {
        return vec![];
    };
    let mut keep: Vec<(usize, &Run)> = Vec::with_capacity(order.len());
    for (k, (j, run)) in order.into_iter().enumerate() {
        let close = run.violation <= 1e-6 && run.f <= lead * (1.0 + REFINE_MARGIN);
        if (k == 0 || close) && !keep.iter().any(|d| same_point(run, d.1, scale)) {
            keep.push((j, run));
        }
    }
    keep.into_iter().map(|c| c.0).collect()
}

/// Ranking of explored starts: feasible ones by `t_f`, then infeasible ones by violation.
fn rank(r: &Run) -> f64 {
    if r.violation <= 1e-6 {
        r.f
    } else {
        1e6 + r.violation
    }
}

fn better(a: &Run, b: &Run) -> bool {
    // converged beats not converged; then lower t_f
    match (a.status.is_converged(), b.status.is_converged()) {
        (true, false) => true,
        (false, true) => false,
        _ => a.f < b.f,
    }
}

/// Plan a time-optimal IDVD slew.
pub fn solve(m: &Maneuver, s: &SlewSettings) -> Result<SlewSolution, AttitudeError> {
    if s.points < 2 {
        return Err(AttitudeError::Unmatchable(
            "need at least 2 evaluation points".into(),
        ));
    }
    let layout = Layout::new(s.order, s.speed_law, &s.pins)?;
    if layout.free.len() > MAX_FREE {
        return Err(AttitudeError::Unmatchable(format!(
            "{} free variables, at most {MAX_FREE} supported",
            layout.free.len()
        )));
    }
    check_pinned_torques(m, s)?;
    let mut taus = linspace(s.points);
    let mut start_points: Vec<Vec<f64>> = Vec::new();
    for w in &s.warm_starts {
        if w.iter().any(|v| !v.is_finite()) {
            return Err(AttitudeError::NotFinite("warm start"));
        }
        match layout.from_user(w) {
            Some(full) => start_points.push(layout.reduce(&full)),
            None => {
                return Err(AttitudeError::Unmatchable(format!(
                    "warm start of {} entries is not an admissible {} decision vector",
                    w.len(),
                    s.speed_law.name()
                )))
            }
        }
    }
    start_points.extend(starts::starts(
        m,
        &layout,
        s.starts.max(1),
        s.seed,
        s.paper_guess,
    )?);
    // stage 1: every start for a few SQP iterations; stage 2: the most promising ones to
    // convergence (all of them when `explore_iterations == 0`)
    let mut iterations = 0;
    let polish_sqp = SqpSettings {
        hessian: if s.exact_hessian {
            HessianApproximation::Exact
        } else {
            HessianApproximation::Bfgs
        },
        ..s.sqp.clone()
    };
    let explore = SqpSettings {
        max_iter: if s.explore_iterations == 0 {
            s.sqp.max_iter
        } else {
            s.explore_iterations
        },
        ..s.sqp.clone()
    };
    // the coarse polish only ranks branches and warm-starts the fine solve
    let coarse_sqp = SqpSettings {
        tol: s.sqp.tol.max(COARSE_TOL),
        max_iter: polish_sqp.max_iter.min(COARSE_MAX_ITER),
        // (on the evaluation points themselves the polish is the fine solve's start)
        stall_window: if s.points > EXPLORE_POINTS && s.explore_iterations > 0 {
            COARSE_STALL_WINDOW
        } else {
            0
        },
        stall_change: COARSE_STALL_CHANGE,
        ..polish_sqp.clone()
    };
    // exploration on a coarse grid (the ranking barely depends on N), polishing on `taus`
    // (in the continuous mode never on fewer than `EXPLORE_POINTS`: on a handful of points
    // the bound holds at those points only, and the coarse problem is unbounded below)
    let coarse = if s.explore_iterations > 0 {
        let continuous = s.feasibility == Feasibility::Continuous;
        linspace(if continuous {
            EXPLORE_POINTS
        } else {
            s.points.min(EXPLORE_POINTS)
        })
    } else {
        taus.clone()
    };
    let threads = s.threads;
    let explore_start = |x0: &[f64]| run_sqp(m, &layout, &coarse, x0, &explore, s.qp);
    // The starts to polish, with their explored runs. When every start is polished the
    // ranking is not needed: each is explored and polished in one task (`None` below),
    // without waiting for the other explorations.
    let cands: Vec<(usize, Option<Run>)> = if s.polish.max(1) >= start_points.len() {
        (0..start_points.len()).map(|i| (i, None)).collect()
    } else {
        let explored = par_map(threads, &start_points, |x0| explore_start(x0));
        let mut ranked: Vec<(usize, Run)> = explored.into_iter().enumerate().collect();
        ranked.sort_by(|a, b| rank(&a.1).total_cmp(&rank(&b.1)));
        iterations += ranked.iter().map(|c| c.1.iterations).sum::<usize>();
        ranked.truncate(s.polish.max(1));
        ranked.into_iter().map(|(i, r)| (i, Some(r))).collect()
    };
    // polish the most promising to convergence on the coarse grid (warm quasi-Newton model)
    let polish = |(i, explored): &(usize, Option<Run>)| -> (usize, Run) {
        let fresh;
        let run = match explored {
            Some(r) => r,
            None => {
                fresh = explore_start(&start_points[*i]);
                &fresh
            }
        };
        if run.status.is_converged() {
            return (*i, run.clone());
        }
        let mut r = run_sqp_from(
            m,
            &layout,
            (&coarse, &[]),
            &run.last,
            Some(&run.hessian),
            &coarse_sqp,
            s.qp,
        );
        r.iterations += run.iterations;
        (*i, r)
    };
    // then on the evaluation points: the coarse winner and every branch within
    // `REFINE_MARGIN` of it (the ranking of close branches can change with the grid), one
    // per coarse KKT point
    let scale = variable_scale(m, &layout);
    let select = |done: &[(usize, &(usize, Run))]| refine_set(done, &scale);
    let refine = |brackets: &[Bracket], (i, run): &(usize, Run)| -> (usize, Run) {
        let r = run_sqp_from(
            m,
            &layout,
            (&taus, brackets),
            &run.x,
            Some(&run.hessian),
            &polish_sqp,
            s.qp,
        );
        (*i, r)
    };
    // the dense grid, built on first use (in the paper's setting by the first fine solve's
    // worker, while the other may still be polishing)
    let grid_cell: OnceLock<DenseGrid> = OnceLock::new();
    let grid = || grid_cell.get_or_init(|| DenseGrid::for_settings(s));
    // the dense check of a fine result (`None` if its curve cannot be built: then the
    // final report below gives the error)
    let check = |run: &Run| -> Option<DenseCheck> {
        let full = layout.full(&run.x);
        let profile = Profile::new(m, &layout, &full).ok()?;
        Some(dense_check(m, &profile, grid()))
    };
    // Continuous mode: when the evaluation points are the coarse grid (or coarser), the
    // coarse winner's near-active maxima seed the moving rows of the fine solve. On a finer grid they are
    // not seeded: the fine solves are on the evaluation points alone and the rows come
    // from the fine winner's maxima in the exchange rounds below (seeds from the coarse
    // grid found only some of them, e.g. 10 of 16 on Table 2 order 7, every branch's fine
    // solve then paid for the Brent searches and the round still re-solved for the rest;
    // over Tables 2-6 at 50 and 100 points: same t_f on every row, about 25 % less time).
    let mut brackets: Vec<Bracket> = Vec::new();
    let (polished, fine) = if s.feasibility == Feasibility::Continuous && coarse.len() >= taus.len()
    {
        let polished = par_map(threads, &cands, polish);
        let done: Vec<_> = polished.iter().enumerate().collect();
        let keep = select(&done);
        if let Some(&j) = keep.first() {
            let mut none = taus.clone();
            exchange(
                m,
                &layout,
                &polished[j].1.x,
                grid(),
                &mut none,
                &mut brackets,
            )?;
        }
        let kept: Vec<(usize, Run)> = keep.iter().map(|&j| polished[j].clone()).collect();
        let fine = par_map(threads, &kept, |c| (refine(&brackets, c), None));
        (polished, fine)
    } else {
        // (an idle worker starts the fine solves of the runs polished so far; in the
        // paper's setting a fine result is returned as is, so its worker also checks it on
        // the dense grid: the winner's check is then often done before the last polish)
        let points = s.feasibility == Feasibility::Points;
        let (polished, kept) = pipelined(threads, &cands, polish, select, |c| {
            let r = refine(&[], c);
            let checked = if points { check(&r.1) } else { None };
            (r, checked)
        });
        (polished, kept.into_iter().map(|(_, r)| r).collect())
    };
    // (the explored iterations are counted again inside the polished runs)
    let explored: usize = cands.iter().flat_map(|c| &c.1).map(|r| r.iterations).sum();
    iterations = iterations + polished.iter().map(|c| c.1.iterations).sum::<usize>() - explored
        + fine.iter().map(|c| c.0 .1.iterations).sum::<usize>();
    let mut best: Option<((usize, Run), Option<DenseCheck>)> = None;
    for c in fine {
        if best.as_ref().is_none_or(|b| better(&c.0 .1, &b.0 .1)) {
            best = Some(c);
        }
    }
    let ((best_start, mut run), mut checked) =
        best.ok_or_else(|| AttitudeError::Unmatchable("no start".into()))?;
    let mut refinements = 0;
    if s.feasibility == Feasibility::Continuous {
        for _ in 0..MAX_ROUNDS {
            if !exchange(m, &layout, &run.x, grid(), &mut taus, &mut brackets)? {
                break;
            }
            refinements += 1;
            checked = None;
            // warm start: the previous solution and its quasi-Newton Hessian
            let next = run_sqp_from(
                m,
                &layout,
                (&taus, &brackets),
                &run.x.clone(),
                Some(&run.hessian),
                &s.sqp,
                s.qp,
            );
            iterations += next.iterations;
            run = next;
        }
    }
    let full = layout.full(&run.x);
    let p = layout.law_params(&full).to_vec();
    let curve = curve_of(m, &layout, &full)?;
    let profile = Profile::new(m, &layout, &full)?;
    // the maximisers of the moving rows are evaluation points of the returned solution
    for b in &brackets {
        let t = profile.min_slack(b).0;
        if !taus.iter().any(|&x| (x - t).abs() < 1e-12) {
            taus.push(t);
        }
    }
    taus.sort_by(|a, b| a.total_cmp(b));
    let (nodes, _, _) = torque_stats(m, &profile, &taus, None);
    let DenseCheck {
        max_abs: dense_max,
        worst,
    } = checked.unwrap_or_else(|| dense_check(m, &profile, grid()));
    let tf = layout.law.final_time(&p);
    let decision = layout.to_user(&full);
    let speed_params = decision[6 * layout.orders_per_end()..].to_vec();
    Ok(SlewSolution {
        status: run.status,
        tf,
        decision,
        speed_params,
        curve,
        taus,
        iterations,
        starts: start_points.len(),
        best_start,
        refinements,
        max_abs_torque_nodes: nodes,
        max_abs_torque_dense: dense_max,
        dense_violation: worst,
        maneuver: m.clone(),
        settings: s.clone(),
    })
}

/// The continuous torque of a solution on the dense grid, refined at its local maxima.
struct DenseCheck {
    /// Largest `|T_i|`.
    max_abs: [f64; 3],
    /// Largest relative violation of the bound (0 when within).
    worst: f64,
}

/// Check the continuous torque of `profile`: the dense grid, refined at the local maxima of
/// the violation.
fn dense_check(m: &Maneuver, profile: &Profile, grid: &DenseGrid) -> DenseCheck {
    let (mut max_abs, _, viol) =
        torque_stats(m, profile, &grid.taus, Some((&grid.basis, grid.order)));
    let mut worst = viol.iter().copied().fold(0.0, f64::max);
    for (t, v) in continuous_maxima(&viol, &grid.taus, |tau| violation(m, profile.torque(tau))) {
        worst = worst.max(v);
        let tq = profile.torque(t);
        for i in 0..3 {
            max_abs[i] = max_abs[i].max(tq[i].abs());
        }
    }
    DenseCheck { max_abs, worst }
}

/// The dense grid of the continuous check and the spacing of the evaluation points.
struct DenseGrid {
    taus: Vec<f64>,
    /// The cumulative bases of all `taus`, `order` entries each, in one vector.
    basis: Vec<[f64; 4]>,
    order: usize,
    spacing: f64,
}

impl DenseGrid {
    /// The grid of the settings: `dense_factor` points per evaluation interval, but never
    /// coarser than [`MIN_DENSE_INTERVALS`] (nor `20 n` intervals for order `n`), so that the
    /// check does not depend on how few evaluation points were asked for: the torque is a
    /// smooth function of `tau` whose extrema are no closer than about `1 / n`, and each
    /// local maximum of the grid is refined to the continuous one. Moving-maximum rows span
    /// one evaluation interval, at most ten grid intervals.
    fn for_settings(s: &SlewSettings) -> Self {
        let intervals = (s.dense_factor.max(1) * (s.points - 1))
            .max(MIN_DENSE_INTERVALS)
            .max(20 * s.order);
        let spacing = (1.0 / (s.points - 1) as f64).min(10.0 / intervals as f64);
        Self::new(s.order, linspace(intervals + 1), spacing)
    }

    fn new(order: usize, taus: Vec<f64>, spacing: f64) -> Self {
        let mut basis = vec![[0.0; 4]; order * taus.len()];
        for (b, &t) in basis.chunks_exact_mut(order).zip(&taus) {
            cumulative_into(order, t, b);
        }
        Self {
            taus,
            basis,
            order,
            spacing,
        }
    }

    /// The bases of the grid points, in order.
    fn bases(&self) -> std::slice::ChunksExact<'_, [f64; 4]> {
        self.basis.chunks_exact(self.order)
    }
}

/// One exchange step of the continuous mode at `x`: every near-active continuous maximum of
/// a torque series not yet inside a bracket of its series gets a moving-maximum row over
/// +-1 grid spacing (which then tracks the maximum as the solution moves); where brackets
/// exist but a maximum still violates, it joins `taus` as a fixed point. Returns whether
/// anything was added (`false`: within [`CONTINUOUS_TOL`] on the refined dense grid).
fn exchange(
    m: &Maneuver,
    layout: &Layout,
    x: &[f64],
    grid: &DenseGrid,
    taus: &mut Vec<f64>,
    brackets: &mut Vec<Bracket>,
) -> Result<bool, AttitudeError> {
    let profile = Profile::new(m, layout, &layout.full(x))?;
    let slacks: Vec<[f64; 6]> = grid
        .taus
        .iter()
        .zip(grid.bases())
        .map(|(&tau, b)| profile.slacks_with_basis(tau, b))
        .collect();
    let mut maxima = Vec::new();
    for series in 0..6 {
        let viol: Vec<f64> = slacks.iter().map(|v| -v[series]).collect();
        for (t, v) in continuous_maxima(&viol, &grid.taus, |tau| -profile.slacks(tau)[series]) {
            maxima.push((series, t, v));
        }
    }
    let worst = maxima.iter().map(|c| c.2).fold(0.0f64, f64::max);
    if worst <= CONTINUOUS_TOL {
        return Ok(false);
    }
    let mut added = false;
    for &(series, t, v) in &maxima {
        let covered = brackets
            .iter()
            .any(|b| b.series == series && b.a <= t && t <= b.b);
        if v > -NEAR_ACTIVE && !covered {
            brackets.push(Bracket {
                a: (t - grid.spacing).max(0.0),
                b: (t + grid.spacing).min(1.0),
                series,
            });
            added = true;
        }
    }
    if !added {
        for &(_, t, v) in &maxima {
            if v > CONTINUOUS_TOL && !taus.iter().any(|&x| (x - t).abs() < 1e-9) {
                taus.push(t);
                added = true;
            }
        }
        taus.sort_by(|a, b| a.total_cmp(b));
    }
    Ok(added)
}

/// Local maxima of the bound violation between dense-grid points, refined by golden
/// section to the continuous maximum: `(tau, violation)` for each candidate within 1e-2 of
/// the bound, plus the end points when they violate.
fn continuous_maxima(viol: &[f64], dense: &[f64], f: impl Fn(f64) -> f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let n = dense.len();
    for j in 0..n {
        let left = j == 0 || viol[j] >= viol[j - 1];
        let right = j + 1 == n || viol[j] >= viol[j + 1];
        if !(left && right) || viol[j] < -1e-2 {
            continue;
        }
        let (a, b) = (dense[j.saturating_sub(1)], dense[(j + 1).min(n - 1)]);
        let t = refine_max(&f, a, b);
        let v = f(t);
        if v >= viol[j] {
            out.push((t, v));
        } else {
            out.push((dense[j], viol[j]));
        }
    }
    out
}

/// The maximum of `f` on `[a, b]` (Brent's method on `-f`).
fn refine_max(f: impl Fn(f64) -> f64, a: f64, b: f64) -> f64 {
    extremum::brent_min(|t| -f(t), a, b, 1e-11).0
}

/// A pinned boundary acceleration fixes the boundary torque: reject unreachable ones early.
fn check_pinned_torques(m: &Maneuver, s: &SlewSettings) -> Result<(), AttitudeError> {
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

#[cfg(test)]
mod tests {
    use super::{same_point, Run, SAME_POINT};
    use solvers::SqpStatus;

    fn run(x: Vec<f64>, status: SqpStatus) -> Run {
        Run {
            violation: 0.0,
            last: x.clone(),
            hessian: vec![],
            status,
            x,
            f: 1.0,
            iterations: 1,
        }
    }

    #[test]
    fn only_converged_runs_at_one_scaled_point_are_the_same() {
        let scale = [10.0, 0.01];
        let a = run(vec![1.0, 0.5], SqpStatus::Converged);
        let near = run(
            vec![1.0 + 0.5 * SAME_POINT * 10.0, 0.5],
            SqpStatus::Converged,
        );
        // the same absolute distance is far in the second (small-scale) variable
        let far = run(
            vec![1.0, 0.5 + 0.5 * SAME_POINT * 10.0],
            SqpStatus::Converged,
        );
        let stopped = run(vec![1.0, 0.5], SqpStatus::MaxIterations);
        assert!(same_point(&a, &near, &scale));
        assert!(!same_point(&a, &far, &scale));
        assert!(!same_point(&a, &stopped, &scale));
        assert!(!same_point(
            &a,
            &run(vec![1.0], SqpStatus::Converged),
            &scale
        ));
    }
}
