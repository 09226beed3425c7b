//! Running a spec: the planners behind `idvd solve`, timed, with a JSON-ready summary.
use crate::spec::{MethodName, Spec, SpecError};
use attitude::slew::{solve, SlewSolution};
use attitude::EigenaxisSlew;
use flatness_core::{SpeedLaw, Trajectory};
use serde::Serialize;
use std::time::Instant;

/// Why a run failed: a bad spec (exit code 2) or a solver that did not converge (1).
#[derive(Debug)]
pub enum RunError {
    /// The spec is invalid.
    Spec(SpecError),
    /// The planner failed outright.
    Planner(String),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Spec(e) => write!(f, "{e}"),
            RunError::Planner(e) => write!(f, "planner failed: {e}"),
        }
    }
}

impl std::error::Error for RunError {}

/// The JSON summary of `idvd solve`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// `"idvd"` or `"eigenaxis"`.
    pub method: String,
    /// Bezier order (IDVD).
    pub order: Option<usize>,
    /// Evaluation points requested.
    pub points: Option<usize>,
    /// Speed law (IDVD).
    pub speed_law: Option<String>,
    /// `"continuous"` or `"points"` (IDVD).
    pub feasibility: Option<String>,
    /// Final time.
    pub tf: f64,
    /// Solver status (`Converged`, `MaxIterations`, ...; `ClosedForm` for eigenaxis).
    pub status: String,
    /// True when the status is a success.
    pub converged: bool,
    /// SQP iterations over all starts.
    pub iterations: usize,
    /// Starts run.
    pub starts: usize,
    /// Winning start.
    pub best_start: usize,
    /// Exchange rounds of the continuous mode.
    pub refinements: usize,
    /// Median solve time over `--repeat` runs, seconds, timed around the solve alone.
    pub solve_time_s: f64,
    /// Every run's time.
    pub solve_times_s: Vec<f64>,
    /// Largest `|T_i|` at the evaluation points.
    pub max_abs_torque_nodes: [f64; 3],
    /// Largest `|T_i|` on the 10x dense grid.
    pub max_abs_torque_dense: [f64; 3],
    /// Largest relative violation of the bound on the dense grid.
    pub dense_violation: f64,
    /// Full decision vector `[start derivs, end derivs, speed-law params]`.
    pub decision: Vec<f64>,
    /// Evaluation points actually used (the continuous mode adds some).
    pub evaluation_points: usize,
}

/// The result of a run: summary and the trajectory to write.
pub struct Outcome {
    /// Summary.
    pub summary: Summary,
    /// Sampled trajectory.
    pub trajectory: Trajectory,
    /// The IDVD solution, when the method was IDVD.
    pub solution: Option<SlewSolution>,
}

/// Median of a non-empty slice.
pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let n = s.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// Solve a spec `repeat` times (median time), sampling `samples` points (or the
/// evaluation points when `None`).
pub fn run(spec: &Spec, samples: Option<usize>, repeat: usize) -> Result<Outcome, RunError> {
    let m = spec.maneuver().map_err(RunError::Spec)?;
    let repeat = repeat.max(1);
    match spec.method.name {
        MethodName::Eigenaxis => {
            if !m.rest_to_rest() {
                return Err(RunError::Spec(SpecError {
                    key: "method.name".into(),
                    message: "the eigenaxis baseline is rest-to-rest: set w0 = wf = 0".into(),
                }));
            }
            let mut times = Vec::new();
            let mut slew = None;
            for _ in 0..repeat {
                let t = Instant::now();
                let s = EigenaxisSlew::rest_to_rest(&m.body, &m.bounds, m.q0, m.qf)
                    .map_err(|e| RunError::Planner(e.to_string()))?;
                times.push(t.elapsed().as_secs_f64());
                slew = Some(s);
            }
            let slew = slew.ok_or_else(|| RunError::Planner("no run".into()))?;
            let tr = slew.sample(samples.unwrap_or(spec.method.points).max(2));
            let dense = slew.sample(10 * spec.method.points.max(2));
            let mx = |t: &Trajectory| {
                let v = t.max_abs_control();
                [v[0], v[1], v[2]]
            };
            Ok(Outcome {
                summary: Summary {
                    method: "eigenaxis".into(),
                    order: None,
                    points: Some(spec.method.points),
                    speed_law: None,
                    feasibility: None,
                    tf: slew.tf,
                    status: "ClosedForm".into(),
                    converged: true,
                    iterations: 0,
                    starts: 0,
                    best_start: 0,
                    refinements: 0,
                    solve_time_s: median(&times),
                    solve_times_s: times,
                    max_abs_torque_nodes: mx(&tr),
                    max_abs_torque_dense: mx(&dense),
                    dense_violation: 0.0,
                    decision: vec![slew.angle, slew.accel],
                    evaluation_points: tr.len(),
                },
                trajectory: tr,
                solution: None,
            })
        }
        MethodName::Idvd => {
            let settings = spec.settings().map_err(RunError::Spec)?;
            let mut times = Vec::new();
            let mut sol = None;
            for _ in 0..repeat {
                let t = Instant::now();
                let s = solve(&m, &settings).map_err(|e| RunError::Planner(e.to_string()))?;
                times.push(t.elapsed().as_secs_f64());
                sol = Some(s);
            }
            let sol = sol.ok_or_else(|| RunError::Planner("no run".into()))?;
            let tr = sol
                .trajectory(samples)
                .map_err(|e| RunError::Planner(e.to_string()))?;
            Ok(Outcome {
                summary: Summary {
                    method: "idvd".into(),
                    order: Some(settings.order),
                    points: Some(settings.points),
                    speed_law: Some(settings.speed_law.name().into()),
                    feasibility: Some(format!("{:?}", settings.feasibility).to_lowercase()),
                    tf: sol.tf,
                    status: format!("{:?}", sol.status),
                    converged: sol.status.is_converged(),
                    iterations: sol.iterations,
                    starts: sol.starts,
                    best_start: sol.best_start,
                    refinements: sol.refinements,
                    solve_time_s: median(&times),
                    solve_times_s: times,
                    max_abs_torque_nodes: sol.max_abs_torque_nodes,
                    max_abs_torque_dense: sol.max_abs_torque_dense,
                    dense_violation: sol.dense_violation,
                    decision: sol.decision.clone(),
                    evaluation_points: sol.taus.len(),
                },
                trajectory: tr,
                solution: Some(sol),
            })
        }
    }
}
