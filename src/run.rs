//! Running a spec: the planners behind `idvd solve`, timed, with a JSON-ready summary.
use crate::spec::{MethodName, Spec, SpecError};
use attitude::slew::{solve, SlewSolution};
use attitude::time_optimal::{self, Guess, ReferenceSolution, Verification};
use attitude::EigenaxisSlew;
use flatness_core::{SpeedLaw, Trajectory};
use serde::Serialize;
use solvers::Iteration;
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
    /// Pseudospectral: collocation nodes.
    pub nodes: Option<usize>,
    /// Pseudospectral: `"gauss"` or `"radau"`.
    pub collocation: Option<String>,
    /// Pseudospectral: the initial guess.
    pub start: Option<String>,
    /// Pseudospectral: `t_f` of the IDVD warm start.
    pub warm_start_tf: Option<f64>,
    /// Pseudospectral: time of the IDVD warm start (not in `solve_time_s`).
    pub warm_start_time_s: Option<f64>,
    /// Pseudospectral: overshoot of the Lagrange controls and forward-integration errors.
    pub verification: Option<Verification>,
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
pub fn run(
    spec: &Spec,
    samples: Option<usize>,
    repeat: usize,
    progress: bool,
) -> Result<Outcome, RunError> {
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
                    nodes: None,
                    collocation: None,
                    start: None,
                    warm_start_tf: None,
                    warm_start_time_s: None,
                    verification: None,
                },
                trajectory: tr,
                solution: None,
            })
        }
        MethodName::Pseudospectral => pseudospectral(spec, &m, samples, repeat, progress),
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
                    nodes: None,
                    collocation: None,
                    start: None,
                    warm_start_tf: None,
                    warm_start_time_s: None,
                    verification: None,
                },
                trajectory: tr,
                solution: Some(sol),
            })
        }
    }
}

fn planner<E: std::fmt::Display>(e: E) -> RunError {
    RunError::Planner(e.to_string())
}

/// Rows at `t = 0`, the nodes and `t_f` (or `samples` equally spaced times): states from
/// the node values (the state polynomial between them), the Lagrange-interpolated
/// controls `Tx..Tz` (the node values at the nodes) and the clipped piecewise-linear ones.
fn node_table(r: &ReferenceSolution, samples: Option<usize>) -> Trajectory {
    let tr = &r.trajectory;
    let tf = r.tf;
    let mut rows: Vec<(f64, Vec<f64>, Vec<f64>)> = Vec::new();
    match samples {
        Some(n) => {
            for i in 0..n {
                let t = tf * i as f64 / (n - 1) as f64;
                let x = if i + 1 == n {
                    tr.final_state.clone()
                } else {
                    tr.state(t)
                };
                rows.push((t, x, tr.control_lagrange(t)));
            }
        }
        None => {
            rows.push((0.0, tr.support_states[0].clone(), tr.control_lagrange(0.0)));
            for k in 0..tr.node_t.len() {
                rows.push((
                    tr.node_t[k],
                    tr.node_states[k].clone(),
                    tr.node_controls[k].clone(),
                ));
            }
            if tr.node_t.last().is_some_and(|&t| t < tf) {
                rows.push((tf, tr.final_state.clone(), tr.control_lagrange(tf)));
            }
        }
    }
    let mut out = Trajectory {
        t: vec![],
        tau: vec![],
        lambda: vec![],
        state_names: ["q1", "q2", "q3", "q4", "wx", "wy", "wz"]
            .map(String::from)
            .to_vec(),
        states: vec![],
        control_names: ["Tx", "Ty", "Tz", "Tx_linear", "Ty_linear", "Tz_linear"]
            .map(String::from)
            .to_vec(),
        controls: vec![],
    };
    for (t, x, u) in rows {
        out.t.push(t);
        out.tau.push(t / tf);
        out.lambda.push(1.0 / tf);
        out.states.push(x);
        let mut c = u;
        c.extend(tr.control_linear(t));
        out.controls.push(c);
    }
    out
}

fn pseudospectral(
    spec: &Spec,
    m: &attitude::slew::Maneuver,
    samples: Option<usize>,
    repeat: usize,
    progress: bool,
) -> Result<Outcome, RunError> {
    let (rs, start) = spec.reference_settings().map_err(RunError::Spec)?;
    let t0 = Instant::now();
    let (guess, warm_tf) = if start == "idvd" {
        let settings = spec.settings().map_err(RunError::Spec)?;
        let s = solve(m, &settings).map_err(planner)?;
        (Guess::idvd(&s, 400).map_err(planner)?, Some(s.tf))
    } else {
        (Guess::eigenaxis(m, 0.2).map_err(planner)?, None)
    };
    let warm_time = t0.elapsed().as_secs_f64();
    if progress {
        eprintln!(
            "pseudospectral: {} nodes ({:?}), start {} (t_f {:.4}){}",
            rs.nodes,
            rs.collocation,
            guess.name,
            guess.tf(),
            rs.coarse_nodes
                .map(|c| format!(", via a {c}-node solve"))
                .unwrap_or_default()
        );
    }
    let mut times = Vec::new();
    let mut sol = None;
    for _ in 0..repeat {
        let mut obs = |it: &Iteration| {
            if progress {
                eprintln!(
                    "  iter {:4}  t_f {:.6}  infeasibility {:.2e}  stationarity {:.2e}",
                    it.k, it.f, it.kkt.feasibility, it.kkt.stationarity
                );
            }
        };
        let t = Instant::now();
        let r = time_optimal::solve(m, &guess, &rs, Some(&mut obs)).map_err(planner)?;
        times.push(t.elapsed().as_secs_f64());
        sol = Some(r);
    }
    let sol = sol.ok_or_else(|| RunError::Planner("no run".into()))?;
    let dense_n = 10 * rs.nodes;
    let v = time_optimal::verify(m, &sol, dense_n).map_err(planner)?;
    let mut nodes_max = [0.0f64; 3];
    for u in &sol.trajectory.node_controls {
        for k in 0..3 {
            nodes_max[k] = nodes_max[k].max(u[k].abs());
        }
    }
    let mut dense_max = [0.0f64; 3];
    for i in 0..dense_n {
        let u = sol
            .trajectory
            .control_lagrange(sol.tf * i as f64 / (dense_n - 1) as f64);
        for k in 0..3 {
            dense_max[k] = dense_max[k].max(u[k].abs());
        }
    }
    let tr = node_table(&sol, samples);
    Ok(Outcome {
        summary: Summary {
            method: "pseudospectral".into(),
            order: None,
            points: None,
            speed_law: None,
            feasibility: None,
            tf: sol.tf,
            status: format!("{:?}", sol.status),
            converged: sol.status.is_success(),
            iterations: sol.iterations,
            starts: 1,
            best_start: 0,
            refinements: 0,
            solve_time_s: median(&times),
            solve_times_s: times,
            max_abs_torque_nodes: nodes_max,
            max_abs_torque_dense: dense_max,
            dense_violation: v.lagrange_overshoot.max(0.0),
            decision: vec![sol.tf],
            evaluation_points: sol.trajectory.node_t.len(),
            nodes: Some(rs.nodes),
            collocation: Some(format!("{:?}", rs.collocation).to_lowercase()),
            start: Some(guess.name.clone()),
            warm_start_tf: warm_tf,
            warm_start_time_s: Some(warm_time),
            verification: Some(v),
        },
        trajectory: tr,
        solution: None,
    })
}
